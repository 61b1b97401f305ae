//! Hostile points files: repeated point names, non-finite and out-of-photo coordinates,
//! unknown names, the wrong view, a wrong image size, huge, non-UTF-8 and special files, and
//! random mutations of a valid file. No panic, and every refusal names the file (and the
//! point when one is at fault).

use std::path::{Path, PathBuf};

use omokage_face_fit::PointsFile;
use omokage_generic_model::{GenericModel, View};
use omokage_person::{ViewPaths, build_person, read_points, synthetic};

/// A small deterministic random generator (xorshift64*).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "omokage-hostile-points-{name}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The exact front points of the generic head photographed at 256 px.
fn valid(model: &GenericModel) -> PointsFile {
    let tex = omokage_person::generic_texture(model).unwrap();
    synthetic::photograph(model, &model.positions, &tex, View::Front, 256)
        .unwrap()
        .1
}

/// Reads and checks `text` as a front points file at `dir/name`: Ok, or the message.
fn read_front(model: &GenericModel, dir: &Path, name: &str, text: &[u8]) -> Result<(), String> {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    let r = read_points(&path).and_then(|p| {
        p.validate_for(model, View::Front)
            .map_err(|source| omokage_person::PersonError::Points {
                path: path.clone(),
                source,
            })
    });
    match r {
        Ok(()) => Ok(()),
        Err(e) => {
            let msg = e.to_string();
            assert!(
                msg.contains(path.to_str().unwrap()),
                "{msg} does not name {name}"
            );
            Err(msg)
        }
    }
}

#[test]
fn each_kind_of_bad_points_file_is_named() {
    let model = GenericModel::load().unwrap();
    let dir = scratch("kinds");
    let good = valid(&model);
    let json = good.to_json();
    read_front(&model, &dir, "good.json", json.as_bytes()).unwrap();
    let (name, at) = good
        .points
        .iter()
        .nth(3)
        .map(|(n, p)| (n.clone(), *p))
        .unwrap();
    let num = |x: f64| serde_json::to_string(&x).unwrap();
    let entry = format!(
        "\"{name}\": [\n      {},\n      {}\n    ]",
        num(at[0]),
        num(at[1])
    );
    assert!(json.contains(&entry), "{json}");
    let with = |replacement: &str| json.replacen(&entry, replacement, 1);
    let cases: Vec<(&str, String, Vec<String>)> = vec![
        (
            "repeated name",
            with(&format!("{entry}, \"{name}\": [10.0, 20.0]")),
            vec![name.clone(), "twice".into()],
        ),
        (
            "repeated name, same place",
            with(&format!("{entry}, {entry}")),
            vec![name.clone(), "twice".into()],
        ),
        (
            "outside the photo",
            with(&format!("\"{name}\": [300.0, 20.0]")),
            vec![name.clone(), "outside the 256 x 256 image".into()],
        ),
        (
            "negative",
            with(&format!("\"{name}\": [-1.0, 20.0]")),
            vec![name.clone(), "outside".into()],
        ),
        (
            "too big a number",
            with(&format!("\"{name}\": [1e999, 20.0]")),
            vec![name.clone(), "number out of range".into()],
        ),
        (
            "not a number",
            with(&format!("\"{name}\": [\"left\", 20.0]")),
            vec![name.clone(), "invalid type".into()],
        ),
        (
            "three coordinates",
            with(&format!("\"{name}\": [1.0, 2.0, 3.0]")),
            vec![name.clone(), "3 coordinates".into()],
        ),
        (
            "unknown name",
            with(&format!("{entry}, \"third_eye\": [100.0, 50.0]")),
            vec!["third_eye".into(), "unknown".into()],
        ),
        (
            "a side point in a front file",
            with(&format!("{entry}, \"tragus\": [100.0, 50.0]")),
            vec!["tragus".into()],
        ),
        (
            "missing point",
            with("").replace(",\n    ,", ",").replace("{\n    ,", "{"),
            vec![name.clone(), "lacks".into()],
        ),
        (
            "wrong view",
            json.replacen("\"front\"", "\"side\"", 1),
            vec!["expected a Front points file".into()],
        ),
        (
            "no such view",
            json.replacen("\"front\"", "\"top\"", 1),
            vec!["top".into()],
        ),
        (
            "zero image size",
            json.replacen(
                "\"image_size\": [\n    256,",
                "\"image_size\": [\n    0,",
                1,
            ),
            vec!["image size 0 x 256".into()],
        ),
        ("empty", String::new(), vec!["EOF".into()]),
        (
            "not JSON",
            "photo = front.jpg".into(),
            vec!["not valid JSON".into()],
        ),
        ("an array", "[1, 2]".into(), vec!["invalid type".into()]),
        (
            "unknown field",
            json.replacen("{", "{ \"rotation\": 90,", 1),
            vec!["rotation".into()],
        ),
    ];
    for (i, (what, text, needles)) in cases.into_iter().enumerate() {
        let msg =
            read_front(&model, &dir, &format!("case-{i}.json"), text.as_bytes()).expect_err(what);
        for n in needles {
            assert!(msg.contains(&n), "{what}: {n:?} not in {msg}");
        }
    }
    // not UTF-8
    let mut latin1 = json.clone().into_bytes();
    latin1.splice(2..2, [0xe9]);
    let msg = read_front(&model, &dir, "latin1.json", &latin1).unwrap_err();
    assert!(msg.contains("UTF-8"), "{msg}");
    // a huge file is refused from its size (a sparse 17 MiB file, nothing read)
    let huge = dir.join("huge.json");
    std::fs::File::create(&huge)
        .unwrap()
        .set_len(17 << 20)
        .unwrap();
    let msg = read_points(&huge).unwrap_err().to_string();
    assert!(
        msg.contains("huge.json") && msg.contains("too large"),
        "{msg}"
    );
    // special files
    let fifo = dir.join("fifo.json");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let zero = dir.join("zero.json");
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    for p in [&fifo, &zero, &dir] {
        let msg = read_points(p).unwrap_err().to_string();
        assert!(
            msg.contains(p.to_str().unwrap()) && msg.contains("not a regular file"),
            "{msg}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_points_file_for_another_size_of_photo_names_both_files() {
    let model = GenericModel::load().unwrap();
    let dir = scratch("size");
    let mut pts = valid(&model);
    let photo = dir.join("front.png");
    // a 200 x 256 photo (what the points file says is 256 x 256)
    let rgba = vec![128u8; 200 * 256 * 4];
    std::fs::write(&photo, omokage_render::encode_png(200, 256, &rgba).unwrap()).unwrap();
    pts.image_size = [256, 256];
    let points = dir.join("front.json");
    std::fs::write(&points, pts.to_json()).unwrap();
    let e = build_person(
        &model,
        &ViewPaths {
            photo: photo.clone(),
            points: points.clone(),
        },
        None,
        &Default::default(),
        &mut |_| {},
    )
    .expect_err("a size mismatch is refused")
    .to_string();
    assert!(
        e.contains("front.json") && e.contains("front.png") && e.contains("[200, 256]"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn random_mutations_of_a_points_file_never_panic() {
    let model = GenericModel::load().unwrap();
    let dir = scratch("random");
    let json = valid(&model).to_json().into_bytes();
    let alphabet = b"{}[],:\"0123456789.-+eE \n\\ntrufalsx_";
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let (mut accepted, mut refused) = (0, 0);
    for round in 0..400 {
        let mut b = json.clone();
        for _ in 0..1 + rng.below(4) {
            let i = rng.below(b.len());
            match rng.below(4) {
                0 => b[i] = alphabet[rng.below(alphabet.len())],
                1 => {
                    b.remove(i);
                }
                2 => b.insert(i, alphabet[rng.below(alphabet.len())]),
                _ => {
                    // repeat a line (often a point: a repeated name)
                    let start = b[..i]
                        .iter()
                        .rposition(|&c| c == b'\n')
                        .map_or(0, |p| p + 1);
                    let end = b[i..]
                        .iter()
                        .position(|&c| c == b'\n')
                        .map_or(b.len(), |p| i + p + 1);
                    let line = b[start..end].to_vec();
                    b.splice(start..start, line);
                }
            }
        }
        match read_front(&model, &dir, &format!("m{round}.json"), &b) {
            Ok(()) => {
                // what is accepted is a valid file: every point finite and in the photo
                let p = read_points(&dir.join(format!("m{round}.json"))).unwrap();
                for (n, q) in &p.points {
                    assert!(q.iter().all(|x| x.is_finite()), "{n}");
                    assert!(
                        (0.0..=256.0).contains(&q[0]) && (0.0..=256.0).contains(&q[1]),
                        "{n}"
                    );
                }
                accepted += 1;
            }
            Err(_) => refused += 1,
        }
    }
    println!("random mutations: {refused} refused, {accepted} still valid (a digit changed)");
    assert!(refused > 200, "{refused}");
    std::fs::remove_dir_all(&dir).unwrap();
}
