//! Hostile person directories: random byte flips, truncations and padding of every file,
//! special files in place of files, wrong types in person.toml, stray files, degenerate
//! meshes, and 16 concurrent writers of one directory. No panic, no hang, every refusal
//! names the file and the problem, nothing half-written, no leftover temporaries.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use omokage_generic_model::{GenericModel, View};
use omokage_person::{
    BuildOptions, HeadMesh, MarkedPhoto, Person, PersonError, build_person_from, glb, synthetic,
};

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

/// One person, built once per test binary from a synthetic photo whose files lived in a
/// user's private folder.
fn person() -> &'static Person {
    static P: OnceLock<Person> = OnceLock::new();
    P.get_or_init(|| {
        let model = GenericModel::load().unwrap();
        let tex = omokage_person::generic_texture(&model).unwrap();
        let (fp, fpts) =
            synthetic::photograph(&model, &model.positions, &tex, View::Front, 256).unwrap();
        let front = MarkedPhoto {
            photo: &fp,
            points: &fpts,
            photo_path: "/home/someone/private/holiday/front.png".into(),
            points_path: "/home/someone/private/holiday/front.points.json".into(),
        };
        let options = BuildOptions {
            texture_size: 64,
            ..BuildOptions::default()
        };
        build_person_from(&model, &front, None, &options, &mut |_| {}).unwrap()
    })
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "omokage-hostile-dirs-{name}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Loads `dir`, expecting a refusal that names `file`; returns the message.
fn refused(dir: &Path, file: &Path) -> String {
    let t0 = std::time::Instant::now();
    let e = match Person::load(dir) {
        Ok(_) => panic!("{} was accepted", file.display()),
        Err(e) => e.to_string(),
    };
    assert!(t0.elapsed().as_secs() < 10, "took {:?}", t0.elapsed());
    assert!(
        e.contains(file.to_str().unwrap()),
        "{e} does not name {}",
        file.display()
    );
    e
}

#[test]
fn person_toml_records_file_names_only() {
    let p = person();
    assert_eq!(p.info.front.photo, "front.png");
    assert_eq!(p.info.front.points, "front.points.json");
    let dir = scratch("portable").join("p");
    p.save(&dir).unwrap();
    let text = std::fs::read_to_string(dir.join("person.toml")).unwrap();
    assert!(!text.contains('/') && !text.contains("private"), "{text}");
    std::fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}

#[test]
fn random_damage_to_every_file_is_refused_naming_it() {
    let base = scratch("damage");
    let good = base.join("good");
    person().save(&good).unwrap();
    let mut rng = Rng(0x00c0_ffee);
    let mut stats = Vec::new();
    for file in ["person.toml", "mesh.bin", "texture.png"] {
        let orig = std::fs::read(good.join(file)).unwrap();
        let (mut refused_n, mut accepted) = (0, 0);
        for round in 0..70 {
            let mut b = orig.clone();
            match round % 5 {
                // flip 1-4 bytes
                0 | 1 => {
                    for _ in 0..1 + rng.below(4) {
                        let i = rng.below(b.len());
                        b[i] ^= 1 << rng.below(8);
                    }
                }
                // truncate anywhere
                2 => b.truncate(rng.below(b.len())),
                // pad with junk
                3 => b.extend((0..1 + rng.below(64)).map(|_| rng.next() as u8)),
                // splice: repeat a random span
                _ => {
                    let i = rng.below(b.len());
                    let n = rng.below(b.len() - i).min(256);
                    let span = b[i..i + n].to_vec();
                    b.splice(i..i, span);
                }
            }
            let dir = base.join(format!("case-{file}-{round}"));
            std::fs::create_dir(&dir).unwrap();
            for f in ["person.toml", "mesh.bin", "texture.png"] {
                std::fs::copy(good.join(f), dir.join(f)).unwrap();
            }
            std::fs::write(dir.join(file), &b).unwrap();
            match Person::load(&dir) {
                Ok(p) => {
                    // only harmless changes get through (a changed name, trailing text
                    // that is still valid TOML), and what loads is usable
                    assert_ne!(file, "mesh.bin", "round {round}: a damaged mesh loaded");
                    glb::glb_bytes(&p).unwrap();
                    accepted += 1;
                }
                Err(e) => {
                    let msg = e.to_string();
                    let named = dir.join(file);
                    assert!(
                        msg.contains(named.to_str().unwrap()),
                        "round {round}: {msg} does not name {}",
                        named.display()
                    );
                    refused_n += 1;
                }
            }
            std::fs::remove_dir_all(&dir).unwrap();
        }
        stats.push(format!("{file}: {refused_n} refused, {accepted} harmless"));
    }
    println!("{}", stats.join("; "));
    std::fs::remove_dir_all(&base).unwrap();
}

#[test]
fn special_files_in_place_of_files_neither_block_nor_flood() {
    let base = scratch("special");
    let good = base.join("good");
    person().save(&good).unwrap();
    for file in ["person.toml", "mesh.bin", "texture.png"] {
        for kind in ["fifo", "dev-zero", "folder", "dangling", "missing"] {
            let dir = base.join(format!("{kind}-{file}"));
            std::fs::create_dir(&dir).unwrap();
            for f in ["person.toml", "mesh.bin", "texture.png"] {
                if f != file {
                    std::fs::copy(good.join(f), dir.join(f)).unwrap();
                }
            }
            let target = dir.join(file);
            match kind {
                "fifo" => {
                    let c = std::ffi::CString::new(target.to_str().unwrap()).unwrap();
                    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
                }
                "dev-zero" => std::os::unix::fs::symlink("/dev/zero", &target).unwrap(),
                "folder" => std::fs::create_dir(&target).unwrap(),
                "dangling" => std::os::unix::fs::symlink(base.join("nowhere"), &target).unwrap(),
                _ => {}
            }
            let msg = refused(&dir, &target);
            println!("{kind} {file}: {msg}");
        }
    }
    // a person directory that is itself a file or a FIFO
    let f = base.join("plain-file");
    std::fs::write(&f, "x").unwrap();
    refused(&f, &f);
    std::fs::remove_dir_all(&base).unwrap();
}

#[test]
fn wrong_types_and_values_in_person_toml_name_the_field() {
    let base = scratch("toml");
    let good = base.join("good");
    person().save(&good).unwrap();
    let text = std::fs::read_to_string(good.join("person.toml")).unwrap();
    let table: toml::Table = toml::from_str(&text).unwrap();
    // person.toml with the field at `path` set to `v` (or removed when `None`)
    let set = |path: &[&str], v: Option<toml::Value>| {
        let mut t = table.clone();
        let mut at = &mut t;
        for k in &path[..path.len() - 1] {
            at = at.get_mut(*k).and_then(|x| x.as_table_mut()).unwrap();
        }
        let last = path[path.len() - 1];
        assert!(at.contains_key(last), "{last}");
        match v {
            Some(v) => {
                at.insert(last.into(), v);
            }
            None => {
                at.remove(last);
            }
        }
        toml::to_string(&t).unwrap()
    };
    use toml::Value as V;
    let arr = |xs: &[i64]| V::Array(xs.iter().map(|&x| V::Integer(x)).collect());
    let cases = vec![
        (
            set(&["fit", "texture_size"], Some(V::String("big".into()))),
            "texture_size",
        ),
        (
            set(&["format_version"], Some(V::Integer(7))),
            "format_version",
        ),
        (
            set(&["format_version"], Some(V::Integer(-7))),
            "format_version",
        ),
        (
            set(&["fit", "k_per_metre"], Some(V::Float(-1.0))),
            "k_per_metre",
        ),
        (
            set(&["fit", "k_per_metre"], Some(V::Float(f64::NAN))),
            "k_per_metre",
        ),
        (
            set(&["fit", "smoothing"], Some(V::Float(-0.5))),
            "smoothing",
        ),
        (
            set(&["front", "scale_px_per_m"], Some(V::Float(f64::INFINITY))),
            "scale_px_per_m",
        ),
        (set(&["front", "image_size"], Some(arr(&[1]))), "image_size"),
        (
            set(&["front", "image_size"], Some(arr(&[0, 5]))),
            "image_size",
        ),
        (
            set(&["front", "image_size"], Some(arr(&[-3, 5]))),
            "image_size",
        ),
        (set(&["views"], Some(V::String("front".into()))), "views"),
        (
            set(
                &["views"],
                Some(V::Array(vec![
                    V::String("front".into()),
                    V::String("side".into()),
                ])),
            ),
            "views",
        ),
        (
            set(&["fit", "photo_coverage"], Some(V::Float(4.0))),
            "photo_coverage",
        ),
        (
            set(
                &["fit", "shape_space"],
                Some(V::Array(vec![V::Float(0.5), V::Float(f64::NAN)])),
            ),
            "shape_space",
        ),
        (
            set(&["mesh"], Some(V::String("../../etc/passwd".into()))),
            "mesh",
        ),
        (set(&["name"], Some(V::Integer(3))), "name"),
        (
            set(&["front", "translation_px"], Some(V::String("here".into()))),
            "translation_px",
        ),
        (set(&["texture"], None), "texture"),
        (format!("{text}\nsurprise = 1\n"), "surprise"),
        (String::new(), "missing field"),
    ];
    for (i, (bad, needle)) in cases.into_iter().enumerate() {
        let dir = base.join(format!("case-{i}"));
        std::fs::create_dir(&dir).unwrap();
        for f in ["mesh.bin", "texture.png"] {
            std::fs::copy(good.join(f), dir.join(f)).unwrap();
        }
        std::fs::write(dir.join("person.toml"), &bad).unwrap();
        let msg = refused(&dir, &dir.join("person.toml"));
        assert!(msg.contains(needle), "case {i}: {needle:?} not in {msg}");
    }
    // a texture_size that the texture does not have: the texture is named
    let dir = base.join("size");
    std::fs::create_dir(&dir).unwrap();
    for f in ["mesh.bin", "texture.png"] {
        std::fs::copy(good.join(f), dir.join(f)).unwrap();
    }
    std::fs::write(
        dir.join("person.toml"),
        set(&["fit", "texture_size"], Some(V::Integer(128))),
    )
    .unwrap();
    let msg = refused(&dir, &dir.join("texture.png"));
    assert!(msg.contains("128"), "{msg}");
    // not UTF-8
    let dir = base.join("latin1");
    std::fs::create_dir(&dir).unwrap();
    std::fs::write(dir.join("person.toml"), b"name = \"\xe9\"\n").unwrap();
    let msg = refused(&dir, &dir.join("person.toml"));
    assert!(msg.contains("UTF-8"), "{msg}");
    // a stray file: named, and the folder is not a person directory
    let dir = base.join("stray");
    std::fs::create_dir(&dir).unwrap();
    for f in ["person.toml", "mesh.bin", "texture.png"] {
        std::fs::copy(good.join(f), dir.join(f)).unwrap();
    }
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();
    let msg = refused(&dir, &dir.join("notes.txt"));
    assert!(msg.contains("not part of a person directory"), "{msg}");
    std::fs::remove_dir_all(&base).unwrap();
}

#[test]
fn degenerate_meshes_are_refused_on_save_load_and_export() {
    let base = scratch("mesh");
    let good = base.join("good");
    let p = person();
    p.save(&good).unwrap();
    let mut cases: Vec<(&str, HeadMesh, &str)> = Vec::new();
    let mut m = p.mesh.clone();
    m.positions.clear();
    m.uvs.clear();
    m.triangles.clear();
    m.materials.clear();
    m.shapes.clear();
    cases.push(("no vertices", m, "at least one triangle"));
    let mut m = p.mesh.clone();
    m.triangles.clear();
    m.materials.clear();
    cases.push(("no triangles", m, "at least one triangle"));
    let mut m = p.mesh.clone();
    m.positions[7] = [1e30, 0.0, 0.0];
    cases.push(("huge vertex", m, "vertex 7"));
    let mut m = p.mesh.clone();
    m.positions[9][1] = f32::NAN;
    cases.push(("NaN vertex", m, "vertex 9"));
    let mut m = p.mesh.clone();
    m.triangles[3][1] = 4_000_000;
    cases.push(("index out of range", m, "missing vertex"));
    let mut m = p.mesh.clone();
    m.uvs.pop();
    cases.push(("uv count", m, "uvs"));
    let mut m = p.mesh.clone();
    let shape = m.shapes.iter_mut().find(|s| !s.deltas.is_empty()).unwrap();
    shape.deltas[0].1 = [0.0, f32::INFINITY, 0.0];
    cases.push(("infinite shape", m, "moves by"));
    for (what, mesh, needle) in cases {
        // save refuses and writes nothing
        let mut q = p.clone();
        q.mesh = mesh.clone();
        let out = base.join("out");
        let e = q.save(&out).unwrap_err();
        assert!(e.to_string().contains(needle), "{what}: {e}");
        assert!(!out.exists());
        // export refuses (an empty mesh would be an invalid glTF)
        let e = glb::glb_bytes(&q).unwrap_err();
        assert!(e.to_string().contains(needle), "{what}: {e}");
        let glb = base.join("x.glb");
        assert!(glb::export_glb(&q, &glb).is_err());
        assert!(!glb.exists());
        // a mesh.bin written by something else (with a correct checksum) is refused too
        std::fs::write(good.join("mesh.bin"), mesh.to_bytes()).unwrap();
        let msg = refused(&good, &good.join("mesh.bin"));
        // (the file format has one uv per vertex: a short uv list misreads the rest)
        assert!(msg.contains(needle) || what == "uv count", "{what}: {msg}");
        assert!(matches!(
            Person::load(&good),
            Err(PersonError::Corrupt { .. })
        ));
    }
    assert_eq!(names(&base), ["good"], "no temporaries");
    std::fs::remove_dir_all(&base).unwrap();
}

#[test]
fn saving_replaces_only_person_directories() {
    let base = scratch("replace");
    let p = person();
    // a folder of the user's own files is never replaced
    let mine = base.join("mine");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("photo.jpg"), "precious").unwrap();
    let e = p.save(&mine).unwrap_err().to_string();
    assert!(
        e.contains("not a person directory") && e.contains("mine"),
        "{e}"
    );
    assert_eq!(
        std::fs::read_to_string(mine.join("photo.jpg")).unwrap(),
        "precious"
    );
    // nor a person directory with the user's file added
    let mixed = base.join("mixed");
    p.save(&mixed).unwrap();
    std::fs::write(mixed.join("notes.txt"), "mine").unwrap();
    assert!(p.save(&mixed).is_err());
    assert!(mixed.join("notes.txt").is_file());
    // a file in its place is refused
    let file = base.join("file");
    std::fs::write(&file, "x").unwrap();
    assert!(p.save(&file).is_err());
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "x");
    // an empty folder and a person directory are replaced
    let empty = base.join("empty");
    std::fs::create_dir(&empty).unwrap();
    p.save(&empty).unwrap();
    p.save(&empty).unwrap();
    Person::load(&empty).unwrap();
    // a missing parent folder is named
    let e = p.save(&base.join("no/such/p")).unwrap_err().to_string();
    assert!(e.contains("does not exist"), "{e}");
    assert_eq!(
        names(&base),
        ["empty", "file", "mine", "mixed"],
        "no temporaries"
    );
    std::fs::remove_dir_all(&base).unwrap();
}

#[test]
fn sixteen_concurrent_writers_of_one_directory_all_succeed() {
    let base = scratch("concurrent");
    let dir = base.join("same");
    let p = person();
    let results: Vec<Result<(), String>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..16)
            .map(|i| {
                let dir = &dir;
                s.spawn(move || {
                    let mut q = p.clone();
                    q.info.name = format!("writer-{i}");
                    q.save(dir).map_err(|e| e.to_string())
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let failed: Vec<_> = results.iter().filter_map(|r| r.as_ref().err()).collect();
    assert!(
        failed.is_empty(),
        "{} of 16 failed: {failed:?}",
        failed.len()
    );
    // one complete directory from one of the writers, and nothing else
    let back = Person::load(&dir).unwrap();
    assert!(back.info.name.starts_with("writer-"));
    assert_eq!(back.mesh, p.mesh);
    assert_eq!(names(&base), ["same"]);
    assert_eq!(names(&dir), ["mesh.bin", "person.toml", "texture.png"]);
    std::fs::remove_dir_all(&base).unwrap();
}
