//! `omokage face` end to end: a real photo (scikit-image's astronaut, hand-placed points),
//! synthetic front + side photos, the person directory, the glTF export checked by the
//! Khronos validator, the template, and clear errors on bad input.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{run, tempdir};

use omokage_face_fit::PointsFile;
use omokage_generic_model::{GenericModel, View};
use omokage_person::{Person, Photo, Texture, preview, synthetic};
use omokage_render::Light;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// Runs `omokage face ARGS`; (success, stderr).
fn face(args: &[&str]) -> (bool, String) {
    let all: Vec<&str> = std::iter::once("face")
        .chain(args.iter().copied())
        .collect();
    run(&all)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Mean absolute difference (sRGB levels, RGB) between two RGBA / RGB images over pixels
/// within `r` px of any of `centres`.
fn region_diff(a_rgba: &[u8], b_rgb: &[u8], w: usize, centres: &[[f64; 2]], r: f64) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for c in centres {
        let (x0, x1) = ((c[0] - r).max(0.0) as usize, (c[0] + r) as usize);
        let (y0, y1) = ((c[1] - r).max(0.0) as usize, (c[1] + r) as usize);
        for y in y0..y1.min(a_rgba.len() / 4 / w) {
            for x in x0..x1.min(w) {
                if (x as f64 + 0.5 - c[0]).hypot(y as f64 + 0.5 - c[1]) > r {
                    continue;
                }
                let i = y * w + x;
                for k in 0..3 {
                    sum += (a_rgba[i * 4 + k] as f64 - b_rgb[i * 3 + k] as f64).abs();
                }
                n += 3;
            }
        }
    }
    sum / n.max(1) as f64
}

fn flat_light() -> Light {
    Light::new([0.0, 0.0, 1.0], 0.0, 1.0)
}

#[test]
fn astronaut_fits_renders_and_looks_like_the_photo() {
    let dir = tempdir("astronaut");
    let person_dir = dir.join("astronaut");
    let photo_path = data("astronaut.jpg");
    let points_path = data("astronaut.points.json");
    let (ok, err) = face(&[
        "fit",
        "--front",
        s(&photo_path),
        "--front-points",
        s(&points_path),
        "-o",
        s(&person_dir),
    ]);
    assert!(ok, "{err}");
    assert!(
        err.contains("fitting the generic head"),
        "progress on stderr: {err}"
    );
    let person = Person::load(&person_dir).unwrap();
    assert_eq!(person.info.views, ["front"]);
    assert!(person.info.side.is_none());

    // every fitted feature point projects near its marked point: the default fit is
    // smoothed (`--method smooth`), so a point is met as far as its neighbours agree
    // (measured: median 2.0 px, worst 5.8 px on this 512 px photo; the exact interpolation
    // is tested in face-fit)
    let model = GenericModel::load().unwrap();
    let points = PointsFile::from_json(&std::fs::read_to_string(&points_path).unwrap()).unwrap();
    let f = &person.info.front;
    assert!((person.info.fit.smoothing - omokage_face_fit::DEFAULT_SMOOTHING).abs() < 1e-12);
    // The fit solved the photo's perspective camera (the default) and recorded it.
    let camera = f
        .camera
        .expect("no camera in person.toml")
        .camera(View::Front);
    let mut errors: Vec<f64> = model
        .feature_points_in(View::Front)
        .map(|fp| {
            let p = person.mesh.positions[fp.vertex as usize].map(f64::from);
            let q = camera
                .project(p)
                .expect("a feature point behind the camera");
            let m = points.points[&fp.name];
            (q[0] - m[0]).hypot(q[1] - m[1])
        })
        .collect();
    errors.sort_by(f64::total_cmp);
    let (median, worst) = (errors[errors.len() / 2], errors[errors.len() - 1]);
    println!("feature-point reprojection error: median {median:.2} px, worst {worst:.2} px");
    assert!(
        median < 3.5 && worst < 9.0,
        "median {median} px, worst {worst} px"
    );

    // rendered with the photo's alignment (flat light: texture colours as they are), the
    // head looks like the photo around the eyes, the mouth and on the cheeks -- and much
    // more so than the same head with the generic skin
    let photo = Photo::read(&photo_path).unwrap();
    let rendered = preview::render_as_photo(&person, f, View::Front, &flat_light()).unwrap();
    let mut generic = person.clone();
    generic.texture = omokage_person::generic_texture(&model).unwrap();
    let rendered_generic =
        preview::render_as_photo(&generic, f, View::Front, &flat_light()).unwrap();
    let p = |n: &str| points.points[n];
    let mid = |a: [f64; 2], b: [f64; 2]| [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
    let regions = [
        (
            "eyes",
            vec![
                mid(p("eye_l_inner"), p("eye_l_outer")),
                mid(p("eye_r_inner"), p("eye_r_outer")),
            ],
            7.0,
        ),
        (
            "mouth",
            vec![mid(p("mouth_l_corner"), p("mouth_r_corner"))],
            9.0,
        ),
        (
            "cheeks",
            vec![
                mid(p("cheekbone_l"), p("nose_l_wing")),
                mid(p("cheekbone_r"), p("nose_r_wing")),
            ],
            8.0,
        ),
    ];
    for (name, centres, r) in &regions {
        let d = region_diff(&rendered, &photo.rgb, 512, centres, *r);
        let g = region_diff(&rendered_generic, &photo.rgb, 512, centres, *r);
        println!("{name}: person vs photo {d:.1} levels, generic skin vs photo {g:.1}");
        assert!(d < 14.0, "{name}: {d}");
        assert!(d < 0.5 * g, "{name}: {d} vs generic {g}");
    }

    // the preview: four views, each mostly head, and the mouth shape changes the mouth
    let preview_path = dir.join("preview.png");
    let (ok, err) = face(&[
        "render",
        s(&person_dir),
        "-o",
        s(&preview_path),
        "--size",
        "256",
    ]);
    assert!(ok, "{err}");
    let img = omokage_render::read_png(&preview_path).unwrap();
    assert_eq!((img.width(), img.height()), (512, 512));
    let bg = preview::BACKGROUND;
    let px = img.rgba();
    for (qx, qy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
        let mut head = 0;
        for y in qy * 256..qy * 256 + 256 {
            for x in qx * 256..qx * 256 + 256 {
                let i = (y * 512 + x) * 4;
                if px[i..i + 3] != bg[..3] {
                    head += 1;
                }
            }
        }
        let frac = head as f64 / 65536.0;
        assert!(frac > 0.25, "quadrant {qx},{qy}: {frac}");
    }
    let neutral = preview::render_view(&person, View::Front, None, 256).unwrap();
    let open = preview::render_view(&person, View::Front, Some("a"), 256).unwrap();
    let changed = neutral
        .chunks_exact(4)
        .zip(open.chunks_exact(4))
        .filter(|(a, b)| a != b)
        .count();
    assert!(changed > 300, "mouth a changed {changed} pixels");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Synthetic person: the generic head widened and tinted green, photographed front and
/// side (the side as a *left* profile, so it must be detected and mirrored).
#[test]
fn front_and_side_photos_texture_the_sides_of_the_head() {
    let dir = tempdir("synthetic");
    let model = GenericModel::load().unwrap();
    let positions: Vec<[f32; 3]> = model
        .positions
        .iter()
        .map(|p| [p[0] * 1.06, p[1], p[2] * 0.97])
        .collect();
    let green: Vec<u8> = model
        .texture
        .rgba
        .chunks_exact(4)
        .flat_map(|c| [c[0] / 2, c[1].saturating_add(60), c[2] / 2, 255])
        .collect();
    let tex = Texture::new(model.texture.width, model.texture.height, green).unwrap();
    let (fp, fpts) = synthetic::photograph(&model, &positions, &tex, View::Front, 512).unwrap();
    let (sp, spts) = synthetic::photograph(&model, &positions, &tex, View::Side, 512).unwrap();
    // as a left profile: mirror the photo and the points
    let sp = sp.mirrored();
    let mut spts = spts;
    for q in spts.points.values_mut() {
        q[0] = 512.0 - q[0];
    }
    let write_photo = |p: &Photo, name: &str| {
        let rgba: Vec<u8> = p
            .rgb
            .chunks_exact(3)
            .flat_map(|c| [c[0], c[1], c[2], 255])
            .collect();
        let path = dir.join(name);
        omokage_render::write_png(&path, p.width, p.height, &rgba).unwrap();
        path
    };
    let write_points = |p: &PointsFile, name: &str| {
        let path = dir.join(name);
        std::fs::write(&path, p.to_json()).unwrap();
        path
    };
    let (f_png, s_png) = (write_photo(&fp, "front.png"), write_photo(&sp, "side.png"));
    let (f_js, s_js) = (
        write_points(&fpts, "front.json"),
        write_points(&spts, "side.json"),
    );
    let both = dir.join("both");
    let front_only = dir.join("front_only");
    let (ok, err) = face(&[
        "fit",
        "--front",
        s(&f_png),
        "--front-points",
        s(&f_js),
        "--side",
        s(&s_png),
        "--side-points",
        s(&s_js),
        "--texture-size",
        "512",
        "-o",
        s(&both),
    ]);
    assert!(ok, "{err}");
    let (ok, err) = face(&[
        "fit",
        "--front",
        s(&f_png),
        "--front-points",
        s(&f_js),
        "--texture-size",
        "512",
        "-o",
        s(&front_only),
    ]);
    assert!(ok, "{err}");
    let both = Person::load(&both).unwrap();
    let front_only = Person::load(&front_only).unwrap();
    let side = both.info.side.as_ref().unwrap();
    assert!(side.mirrored, "left profile detected");
    println!(
        "skin from the photos: front + side {:.0} %, front only {:.0} %",
        100.0 * both.info.fit.photo_coverage,
        100.0 * front_only.info.fit.photo_coverage
    );
    assert!(both.info.fit.photo_coverage > front_only.info.fit.photo_coverage + 0.1);

    // seen as the side photo saw it, the person looks like the side photo (the greenish
    // tint included) on the cheek and in front of the ear
    let rendered = preview::render_as_photo(&both, side, View::Side, &flat_light()).unwrap();
    let rendered_fo =
        preview::render_as_photo(&front_only, side, View::Side, &flat_light()).unwrap();
    let p = |n: &str| spts.points[n];
    let mid = |a: [f64; 2], b: [f64; 2]| [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
    let centres = [
        mid(p("tragus"), p("nose_tip")),
        mid(p("tragus"), p("jaw_r_3")),
    ];
    let d = region_diff(&rendered, &sp.rgb, 512, &centres, 10.0);
    let d_fo = region_diff(&rendered_fo, &sp.rgb, 512, &centres, 10.0);
    println!("side cheek vs side photo: front + side {d:.1} levels, front only {d_fo:.1}");
    assert!(d < 25.0, "{d}");
    assert!(d < d_fo, "{d} vs {d_fo}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Installs the npm `gltf-validator` package (once per cache folder) and returns the folder;
/// `None` (the check skipped) only outside CI.
fn gltf_validator() -> Option<PathBuf> {
    let found = install_gltf_validator();
    let install = "needs node and npm, which install gltf-validator from the npm registry";
    if common::tool_available("gltf-validator", found.is_some(), install) {
        found
    } else {
        None
    }
}

fn install_gltf_validator() -> Option<PathBuf> {
    let dir = std::env::temp_dir().join("omokage-gltf-validator");
    if dir
        .join("node_modules/gltf-validator/package.json")
        .is_file()
    {
        return Some(dir);
    }
    std::fs::create_dir_all(&dir).ok()?;
    let out = Command::new("npm")
        .args(["install", "--silent", "--no-audit", "--no-fund", "--prefix"])
        .arg(&dir)
        .arg("gltf-validator@2.0.0-dev.3.10")
        .output();
    match out {
        Ok(o) if o.status.success() => Some(dir),
        Ok(o) => {
            eprintln!(
                "SKIPPED glTF validation: npm install gltf-validator failed: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            None
        }
        Err(e) => {
            eprintln!("SKIPPED glTF validation: npm not available: {e}");
            None
        }
    }
}

#[test]
fn glb_export_has_morph_targets_and_passes_the_khronos_validator() {
    let dir = tempdir("glb");
    let person_dir = dir.join("p");
    let (ok, err) = face(&[
        "fit",
        "--front",
        s(&data("astronaut.jpg")),
        "--front-points",
        s(&data("astronaut.points.json")),
        "--texture-size",
        "256",
        "-o",
        s(&person_dir),
    ]);
    assert!(ok, "{err}");
    let glb = dir.join("head.glb");
    let (ok, err) = face(&["export", s(&person_dir), "-o", s(&glb)]);
    assert!(ok, "{err}");
    let bytes = std::fs::read(&glb).unwrap();
    assert_eq!(&bytes[..4], b"glTF");
    assert_eq!(
        u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize,
        bytes.len()
    );
    let jl = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    assert_eq!(&bytes[16..20], b"JSON");
    let doc: serde_json::Value = serde_json::from_slice(&bytes[20..20 + jl]).unwrap();
    let names: Vec<&str> = doc["meshes"][0]["extras"]["targetNames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    for n in ["a", "i", "u", "e", "o", "m", "N", "blink"] {
        assert!(names.contains(&n), "{n} in {names:?}");
    }
    let targets = doc["meshes"][0]["primitives"][0]["targets"]
        .as_array()
        .unwrap();
    assert_eq!(targets.len(), names.len());
    // the bust (the default) is a second primitive with its own material and texture,
    // sharing the head's vertices and morph targets
    let prims = doc["meshes"][0]["primitives"].as_array().unwrap();
    assert_eq!(prims.len(), 2, "{prims:?}");
    assert_eq!(doc["materials"][1]["name"], "bust");
    assert_eq!(prims[1]["targets"].as_array().unwrap().len(), names.len());
    assert_eq!(doc["images"].as_array().unwrap().len(), 2);
    // the "a" target opens the jaw: its POSITION accessor reaches at least 1 cm down
    let ia = names.iter().position(|&n| n == "a").unwrap();
    let acc = &doc["accessors"][targets[ia]["POSITION"].as_u64().unwrap() as usize];
    assert!(acc["min"][1].as_f64().unwrap() < -0.01, "{acc}");

    let Some(vdir) = gltf_validator() else { return };
    let script = r#"
const v = require('gltf-validator'); const fs = require('fs');
const data = new Uint8Array(fs.readFileSync(process.argv[process.argv.length - 1]));
v.validateBytes(data, {maxIssues: 50}).then(r => {
  console.log(JSON.stringify({errors: r.issues.numErrors, warnings: r.issues.numWarnings,
    messages: r.issues.messages.slice(0, 20)}));
}).catch(e => { console.error(e); process.exit(2); });
"#;
    let validate = |path: &Path| -> serde_json::Value {
        let out = Command::new("node")
            .arg("-e")
            .arg(script)
            .arg(path)
            .env("NODE_PATH", vdir.join("node_modules"))
            .output()
            .expect("node");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let report = validate(&glb);
    println!("gltf-validator: {report}");
    assert_eq!(report["errors"], 0, "{report}");
    // the check can fail: a wrong POSITION bound is an error
    let text = String::from_utf8(bytes[20..20 + jl].to_vec()).unwrap();
    let max = doc["accessors"][0]["max"][0].as_f64().unwrap();
    let bad_text = text.replacen(
        &format!("\"max\":[{}", serde_json::json!(max)),
        "\"max\":[9.5",
        1,
    );
    assert_ne!(bad_text, text);
    let mut bad = bytes[..20].to_vec();
    let mut js = bad_text.into_bytes();
    js.resize(js.len().next_multiple_of(4), b' ');
    bad[12..16].copy_from_slice(&(js.len() as u32).to_le_bytes());
    bad.extend_from_slice(&js);
    bad.extend_from_slice(&bytes[20 + jl..]);
    let total = bad.len() as u32;
    bad[8..12].copy_from_slice(&total.to_le_bytes());
    let bad_path = dir.join("bad.glb");
    std::fs::write(&bad_path, &bad).unwrap();
    let report = validate(&bad_path);
    assert!(report["errors"].as_u64().unwrap() > 0, "{report}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn check_shows_a_misplaced_point_first() {
    let dir = tempdir("check");
    let photo = data("astronaut.jpg");
    let check = |points: &Path, out: &Path| {
        let o = common::bin()
            .args([
                "face",
                "check",
                s(&photo),
                "--points",
                s(points),
                "-o",
                s(out),
            ])
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
        let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(!stderr.contains("panicked"), "{stderr}");
        (o.status.success(), stdout, stderr)
    };
    // the hand-placed points: an overlay zoomed on the face, five farthest points listed
    let out = dir.join("check.png");
    let (ok, stdout, err) = check(&data("astronaut.points.json"), &out);
    assert!(ok, "{err}");
    println!("{stdout}");
    let img = omokage_render::read_png(&out).unwrap();
    assert!(
        (850..=950).contains(&img.height()),
        "{} px high",
        img.height()
    );
    let listed: Vec<(String, f64)> = stdout
        .lines()
        .skip(1)
        .filter_map(|l| {
            let mut it = l.split_whitespace();
            Some((it.next()?.to_string(), it.next()?.parse().ok()?))
        })
        .collect();
    assert_eq!(listed.len(), 5, "{stdout}");
    assert!(listed.iter().all(|(_, d)| *d < 20.0), "{stdout}");
    // the chin marked 40 px off to the side: it heads the list
    let mut points: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data("astronaut.points.json")).unwrap())
            .unwrap();
    let x = points["points"]["chin"][0].as_f64().unwrap();
    points["points"]["chin"][0] = (x + 40.0).into();
    let moved = dir.join("moved.json");
    std::fs::write(&moved, points.to_string()).unwrap();
    let (ok, stdout, err) = check(&moved, &dir.join("moved.png"));
    assert!(ok, "{err}");
    let first = stdout.lines().nth(1).unwrap_or_default();
    assert!(first.starts_with("chin"), "{stdout}");
    // points of another image size: a clear error, nothing written
    points["image_size"] = serde_json::json!([640, 480]);
    std::fs::write(&moved, points.to_string()).unwrap();
    let bad = dir.join("bad.png");
    let (ok, _, err) = check(&moved, &bad);
    assert!(!ok && err.contains("512 x 512") && !bad.exists(), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn template_draws_every_point_of_the_view() {
    let dir = tempdir("template");
    let model = GenericModel::load().unwrap();
    for (view, v) in [("front", View::Front), ("side", View::Side)] {
        let out = dir.join(format!("{view}.png"));
        let (ok, err) = face(&["template", "--view", view, "-o", s(&out)]);
        assert!(ok, "{err}");
        let n = model.feature_points_in(v).count();
        assert!(err.contains(&format!("{n} points")), "{err}");
        let img = omokage_render::read_png(&out).unwrap();
        // the red dots: at least a few pixels per point
        let red = img
            .rgba()
            .chunks_exact(4)
            .filter(|p| p[0] == 220 && p[1] == 30 && p[2] == 40)
            .count();
        assert!(red >= 8 * n, "{view}: {red} red pixels for {n} points");
        // dark label text on the light margins
        let w = img.width() as usize;
        let ink = img
            .rgba()
            .chunks_exact(4)
            .enumerate()
            .filter(|(i, p)| i % w < 100 && p[0] < 40 && p[1] < 40)
            .count();
        assert!(ink > 200, "{view}: labels");
    }
    let (ok, err) = face(&["template", "--view", "top", "-o", s(&dir.join("x.png"))]);
    assert!(!ok && err.contains("top"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A valid 10,000 x 10,000 PNG (1-bit grey, a few kB): must be refused from its header.
fn huge_png(path: &Path) {
    let f = std::fs::File::create(path).unwrap();
    let mut e = png::Encoder::new(std::io::BufWriter::new(f), 10_000, 10_000);
    e.set_color(png::ColorType::Grayscale);
    e.set_depth(png::BitDepth::One);
    let mut w = e.write_header().unwrap();
    w.write_image_data(&vec![0u8; 1250 * 10_000]).unwrap();
    w.finish().unwrap();
}

#[test]
fn bad_input_gives_clear_errors_and_no_output() {
    let dir = tempdir("bad");
    let photo = data("astronaut.jpg");
    let points_path = data("astronaut.points.json");
    let points: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&points_path).unwrap()).unwrap();
    let out = dir.join("person");
    let fit = |photo: &Path, pts: &Path| {
        face(&[
            "fit",
            "--front",
            s(photo),
            "--front-points",
            s(pts),
            "-o",
            s(&out),
        ])
    };
    let write_points = |name: &str, v: &serde_json::Value| {
        let p = dir.join(name);
        std::fs::write(&p, v.to_string()).unwrap();
        p
    };
    let not_image = dir.join("notes.jpg");
    std::fs::write(&not_image, "these are not pixels").unwrap();
    let huge = dir.join("huge.png");
    huge_png(&huge);
    let mut outside = points.clone();
    outside["points"]["chin"] = serde_json::json!([226.0, 530.0]);
    // (a file lacking points is no longer an error: the rest are found automatically)
    let mut unknown = points.clone();
    unknown["points"]["nasion"] = serde_json::json!([220.0, 100.0]);
    let mut wrong_view = points.clone();
    wrong_view["view"] = serde_json::json!("side");
    let mut dup = points.clone();
    dup["points"]["nose_tip"] = dup["points"]["subnasale"].clone();
    let mut wrong_size = points.clone();
    wrong_size["image_size"] = serde_json::json!([1024, 1024]);
    let cases: Vec<(&str, PathBuf, PathBuf, Vec<&str>)> = vec![
        (
            "missing photo",
            dir.join("nope.jpg"),
            points_path.clone(),
            vec!["nope.jpg", "cannot read"],
        ),
        (
            "missing points",
            photo.clone(),
            dir.join("nope.json"),
            vec!["nope.json", "cannot read"],
        ),
        (
            "not an image",
            not_image.clone(),
            points_path.clone(),
            vec!["notes.jpg", "not a PNG or JPEG"],
        ),
        (
            "huge image",
            huge.clone(),
            points_path.clone(),
            vec!["huge.png", "10000 x 10000", "too large"],
        ),
        (
            "point outside",
            photo.clone(),
            write_points("outside.json", &outside),
            vec!["outside.json", "chin", "outside the 512 x 512 image"],
        ),
        (
            "unknown point",
            photo.clone(),
            write_points("unknown.json", &unknown),
            vec!["unknown.json", "unknown point nasion"],
        ),
        (
            "side points for the front",
            photo.clone(),
            write_points("view.json", &wrong_view),
            vec!["view.json", "expected a Front points file"],
        ),
        (
            "duplicate point",
            photo.clone(),
            write_points("dup.json", &dup),
            vec!["dup.json", "coincide"],
        ),
        (
            "size mismatch",
            photo.clone(),
            write_points("size.json", &wrong_size),
            vec!["size.json", "[1024, 1024]", "[512, 512]"],
        ),
    ];
    for (what, ph, pts, needles) in cases {
        let t0 = std::time::Instant::now();
        let (ok, err) = fit(&ph, &pts);
        assert!(!ok, "{what} was accepted");
        for n in needles {
            assert!(err.contains(n), "{what}: {n:?} not in {err}");
        }
        assert!(t0.elapsed().as_secs_f64() < 5.0, "{what} took long");
        assert!(!out.exists(), "{what} left an output");
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
            .collect();
        assert!(leftovers.is_empty(), "{what}: {leftovers:?}");
    }

    // a corrupt or incomplete person directory
    let (ok, err) = fit(&photo, &points_path);
    assert!(ok, "{err}");
    let preview = dir.join("preview.png");
    let mesh = out.join("mesh.bin");
    let mut bytes = std::fs::read(&mesh).unwrap();
    bytes[1000] ^= 0x55;
    std::fs::write(&mesh, &bytes).unwrap();
    let (ok, err) = face(&["render", s(&out), "-o", s(&preview)]);
    assert!(
        !ok && err.contains("mesh.bin") && err.contains("checksum"),
        "{err}"
    );
    std::fs::remove_file(&mesh).unwrap();
    let (ok, err) = face(&["export", s(&out), "-o", s(&dir.join("x.glb"))]);
    assert!(
        !ok && err.contains("mesh.bin") && err.contains("missing"),
        "{err}"
    );
    std::fs::write(out.join("person.toml"), "format_version = 1\nname = 3\n").unwrap();
    let (ok, err) = face(&["render", s(&out), "-o", s(&preview)]);
    assert!(!ok && err.contains("person.toml"), "{err}");
    assert!(!preview.exists());
    // a non-person directory is never replaced
    let other = dir.join("other");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("keep.txt"), "mine").unwrap();
    let (ok, err) = face(&[
        "fit",
        "--front",
        s(&photo),
        "--front-points",
        s(&points_path),
        "-o",
        s(&other),
    ]);
    assert!(!ok && err.contains("not a person directory"), "{err}");
    assert!(other.join("keep.txt").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

// ---- feature points found automatically (issue 10) ----

/// Makes sure the face models are in the user's cache (fetched and converted on first use,
/// as `omokage fetch` does) before the binary is run, so parallel tests do not each wait on
/// the fetch. Without pip and the PyPI registry this fails: these tests never skip.
fn face_models() {
    static READY: std::sync::OnceLock<()> = std::sync::OnceLock::new();
    READY.get_or_init(|| {
        common::cache()
            .face_models(&omokage_data::StderrProgress::new())
            .unwrap_or_else(|e| panic!("fetching the face models: {e}"));
    });
}

/// Runs `omokage ARGS`: (success, stdout, stderr), failing on a panic.
fn run_out(args: &[&str]) -> (bool, String, String) {
    let o = common::bin().args(args).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    (o.status.success(), stdout, stderr)
}

/// Writes an RGB photo as PNG.
fn write_photo(p: &Photo, path: &Path) {
    let rgba: Vec<u8> = p
        .rgb
        .chunks_exact(3)
        .flat_map(|c| [c[0], c[1], c[2], 255])
        .collect();
    omokage_render::write_png(path, p.width, p.height, &rgba).unwrap();
}

fn read_points_file(path: &Path) -> PointsFile {
    PointsFile::from_json(&std::fs::read_to_string(path).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Hidden temporary files left in `dir`.
fn leftovers(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect()
}

/// A synthetic phone-like photo of the generic head (`photograph_shot`), 480 x 640.
fn shot(view: synthetic::ShotView) -> Photo {
    let model = GenericModel::load().unwrap();
    let tex = omokage_person::generic_texture(&model).unwrap();
    let mut shot = synthetic::CameraShot::new(view).with_size(480, 640);
    shot.distance_m = 0.7;
    shot.focal_35mm = 40.0;
    let (photo, _, _) = synthetic::photograph_shot(&model, &model.positions, &tex, &shot).unwrap();
    photo
}

#[test]
fn face_points_finds_every_front_point_near_the_hand_placed_ones() {
    face_models();
    let dir = tempdir("points");
    let model = GenericModel::load().unwrap();
    let hand = read_points_file(&data("astronaut.points.json"));
    let iod = {
        let (r, l) = (hand.points["eye_r_outer"], hand.points["eye_l_outer"]);
        (l[0] - r[0]).hypot(l[1] - r[1])
    };
    let photo = data("astronaut.jpg");
    // the view judged from the photo, and given
    for view in [None, Some("front")] {
        let out = dir.join(format!("{}.json", view.unwrap_or("auto")));
        let mut args = vec!["face", "points", s(&photo), "-o", s(&out)];
        if let Some(v) = view {
            args.extend(["--view", v]);
        }
        let (ok, stdout, err) = run_out(&args);
        assert!(ok, "{err}");
        println!("{stdout}{err}");
        if view.is_none() {
            assert!(err.contains("a front photo"), "the view decided: {err}");
        }
        assert!(err.contains("finding the feature points of"), "{err}");
        assert!(err.contains("face check"), "the hint: {err}");
        let found = read_points_file(&out);
        assert_eq!(found.view, View::Front);
        assert_eq!(found.image_size, [512, 512]);
        found.validate_for(&model, View::Front).unwrap();
        assert_eq!(
            found.points.len(),
            model.required_points_in(View::Front).count()
        );
        assert_eq!(
            found.confidence.keys().collect::<Vec<_>>(),
            found.points.keys().collect::<Vec<_>>(),
            "a confidence per point"
        );
        // the photo is named so that it can be found from the points file's folder
        assert!(dir.join(&found.photo).is_file(), "{}", found.photo);
        let mut errors: Vec<f64> = found
            .points
            .iter()
            .map(|(n, p)| {
                let h = hand.points[n];
                (p[0] - h[0]).hypot(p[1] - h[1])
            })
            .collect();
        errors.sort_by(f64::total_cmp);
        let median = errors[errors.len() / 2];
        println!("median distance to the hand-placed points: {median:.1} px (IOD {iod:.1} px)");
        assert!(median < 0.1 * iod, "{median} px");
        // the doubtful points are listed on stdout, least confident first
        let low: Vec<(&String, &f64)> =
            found.confidence.iter().filter(|(_, c)| **c < 0.5).collect();
        if low.is_empty() {
            assert!(!stdout.contains("to check by hand"), "{stdout}");
        } else {
            assert!(stdout.contains("to check by hand"), "{stdout}");
            for (n, _) in &low {
                assert!(stdout.contains(n.as_str()), "{n} not listed: {stdout}");
            }
        }
    }
    // a photo beside the output is named by its file name; one folder up, with ..
    std::fs::copy(data("astronaut.jpg"), dir.join("me.jpg")).unwrap();
    std::fs::create_dir(dir.join("sub")).unwrap();
    for (out, name) in [
        (dir.join("beside.json"), "me.jpg"),
        (dir.join("sub/up.json"), "../me.jpg"),
    ] {
        let (ok, _, err) = run_out(&[
            "face",
            "points",
            s(&dir.join("me.jpg")),
            "--view",
            "front",
            "-o",
            s(&out),
        ]);
        assert!(ok, "{err}");
        assert_eq!(read_points_file(&out).photo, name);
    }
    assert!(leftovers(&dir).is_empty(), "{:?}", leftovers(&dir));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn fit_finds_the_points_itself_and_a_partial_file_corrects_them() {
    face_models();
    let dir = tempdir("fit-auto");
    let photo = data("astronaut.jpg");
    // no points file at all
    let person_dir = dir.join("auto");
    let used = dir.join("used.json");
    let (ok, err) = face(&[
        "fit",
        "--front",
        s(&photo),
        "--texture-size",
        "256",
        "--save-front-points",
        s(&used),
        "-o",
        s(&person_dir),
    ]);
    assert!(ok, "{err}");
    println!("{err}");
    assert!(
        err.contains(&format!(
            "finding the feature points of {}",
            photo.display()
        )),
        "{err}"
    );
    // the photo's person matte weighs its texture (the landmarks crate's `matte` test
    // measures what it keeps out)
    assert!(
        err.contains(&format!(
            "told the person from the background in {}",
            photo.display()
        )),
        "{err}"
    );
    let person = Person::load(&person_dir).unwrap();
    assert_eq!(person.info.views, ["front"]);
    assert_eq!(person.info.front.points, "used.json");
    let found = read_points_file(&used);
    assert_eq!(found.points.len(), 32);
    assert_eq!(found.confidence.len(), 32);

    // a file with one point, the nose tip moved 5 px to the right: exactly that point is
    // the file's, every other the one found
    let nose = found.points["nose_tip"];
    let moved = [nose[0] + 5.0, nose[1]];
    let partial = dir.join("nose.json");
    std::fs::write(
        &partial,
        serde_json::json!({
            "photo": "astronaut.jpg", "image_size": [512, 512], "view": "front",
            "points": { "nose_tip": moved }
        })
        .to_string(),
    )
    .unwrap();
    let merged_path = dir.join("merged.json");
    let (ok, err) = face(&[
        "fit",
        "--front",
        s(&photo),
        "--front-points",
        s(&partial),
        "--texture-size",
        "256",
        "--save-front-points",
        s(&merged_path),
        "-o",
        s(&dir.join("corrected")),
    ]);
    assert!(ok, "{err}");
    assert!(
        err.contains("1 point from") && err.contains("(nose_tip), 31 found automatically"),
        "which points came from the file: {err}"
    );
    let merged = read_points_file(&merged_path);
    assert_eq!(merged.points["nose_tip"], moved);
    assert!(
        !merged.confidence.contains_key("nose_tip"),
        "a point from the file has no confidence"
    );
    for (name, p) in &found.points {
        if name != "nose_tip" {
            assert_eq!(merged.points[name], *p, "{name}");
            assert_eq!(merged.confidence[name], found.confidence[name], "{name}");
        }
    }
    let fit_merged = |out: &str, extra: &[&str]| {
        let out = dir.join(out);
        let mut args = vec![
            "fit",
            "--front",
            s(&photo),
            "--front-points",
            s(&merged_path),
            "--texture-size",
            "256",
            "-o",
            s(&out),
        ];
        args.extend(extra);
        face(&args)
    };
    // the merged file is a complete points file: given back, no detection runs
    let (ok, err) = fit_merged("again", &[]);
    assert!(ok, "{err}");
    assert!(!err.contains("finding the feature points"), "{err}");
    // without the matte: the same head, another texture
    let (ok, err) = fit_merged("no-matte", &["--no-matte"]);
    assert!(ok && !err.contains("told the person"), "{err}");
    let [with, without] = ["again", "no-matte"].map(|d| Person::load(&dir.join(d)).unwrap());
    assert_eq!(with.mesh.positions, without.mesh.positions);
    assert_ne!(with.texture.rgba(), without.texture.rgba());
    // a partial file with an unknown or misplaced point: refused before any detection,
    // naming the file
    for (points, needle) in [
        (serde_json::json!({ "nasion": [220.0, 100.0] }), "nasion"),
        (serde_json::json!({ "chin": [220.0, 600.0] }), "outside"),
    ] {
        let bad = dir.join("bad.json");
        std::fs::write(
            &bad,
            serde_json::json!({
                "photo": "astronaut.jpg", "image_size": [512, 512], "view": "front",
                "points": points
            })
            .to_string(),
        )
        .unwrap();
        let out = dir.join("bad");
        let (ok, err) = face(&[
            "fit",
            "--front",
            s(&photo),
            "--front-points",
            s(&bad),
            "-o",
            s(&out),
        ]);
        assert!(
            !ok && err.contains("bad.json") && err.contains(needle),
            "{err}"
        );
        assert!(!err.contains("finding the feature points"), "{err}");
        assert!(!out.exists());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn complete_points_files_and_no_matte_need_no_face_models() {
    // an empty cache folder: fetching the models would take minutes (or fail offline);
    // with complete points files and no person matte nothing is fetched
    let dir = tempdir("no-models");
    let cache = dir.join("cache");
    std::fs::create_dir(&cache).unwrap();
    let photo = data("astronaut.jpg");
    let points = data("astronaut.points.json");
    let t0 = std::time::Instant::now();
    let (ok, err) = run(&[
        "--cache-dir",
        s(&cache),
        "face",
        "fit",
        "--front",
        s(&photo),
        "--front-points",
        s(&points),
        "--texture-size",
        "256",
        "--no-matte",
        "-o",
        s(&dir.join("p")),
    ]);
    assert!(ok, "{err}");
    let (ok, _, err) = run_out(&[
        "--cache-dir",
        s(&cache),
        "face",
        "check",
        s(&photo),
        "--points",
        s(&points),
        "-o",
        s(&dir.join("check.png")),
    ]);
    assert!(ok, "{err}");
    // the points used may be saved, but not into the person directory (replaced whole)
    let inside = dir.join("p/used.json");
    let (ok, err) = run(&[
        "--cache-dir",
        s(&cache),
        "face",
        "fit",
        "--front",
        s(&photo),
        "--front-points",
        s(&points),
        "--save-front-points",
        s(&inside),
        "--no-matte",
        "-o",
        s(&dir.join("p")),
    ]);
    assert!(!ok && err.contains("outside the person directory"), "{err}");
    assert!(!inside.exists());
    assert!(t0.elapsed().as_secs_f64() < 60.0);
    let in_cache: Vec<_> = std::fs::read_dir(&cache)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name())
        .collect();
    assert!(
        !in_cache
            .iter()
            .any(|n| n.to_string_lossy().contains("face")),
        "{in_cache:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn check_without_points_finds_them_and_colours_them_by_confidence() {
    face_models();
    let dir = tempdir("check-auto");
    let out = dir.join("check.png");
    let (ok, stdout, err) = run_out(&["face", "check", s(&data("astronaut.jpg")), "-o", s(&out)]);
    assert!(ok, "{err}");
    println!("{stdout}{err}");
    assert!(stdout.contains("least confident"), "{stdout}");
    assert!(stdout.contains("green"), "the colours explained: {stdout}");
    let img = omokage_render::read_png(&out).unwrap();
    let colour = |c: [u8; 4]| img.rgba().chunks_exact(4).filter(|p| *p == c).count();
    let green = colour(omokage_person::check::confidence_colour(Some(0.9)));
    let red = colour(omokage_person::check::confidence_colour(Some(0.1)));
    println!("green {green} px, red {red} px");
    assert!(green > 300, "{green}");
    // the same through a points file written by `face points`: the same overlay
    let points = dir.join("a.json");
    let (ok, err) = face(&[
        "points",
        s(&data("astronaut.jpg")),
        "--view",
        "front",
        "-o",
        s(&points),
    ]);
    assert!(ok, "{err}");
    let out2 = dir.join("check2.png");
    let (ok, stdout2, err) = run_out(&[
        "face",
        "check",
        s(&data("astronaut.jpg")),
        "--points",
        s(&points),
        "-o",
        s(&out2),
    ]);
    assert!(ok, "{err}");
    assert_eq!(stdout, stdout2);
    assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&out2).unwrap());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `face points` on a profile (the view judged from the photo), then `face fit` with a
/// front and that side photo and no points files.
fn two_photos_alone_make_a_person(name: &str, view: synthetic::ShotView, facing: &str) {
    face_models();
    let dir = tempdir(name);
    let front = dir.join("front.png");
    let side = dir.join("side.png");
    write_photo(&shot(synthetic::ShotView::Front), &front);
    write_photo(&shot(view), &side);
    let side_json = dir.join("side.json");
    let (ok, err) = face(&["points", s(&side), "-o", s(&side_json)]);
    assert!(ok, "{err}");
    println!("{err}");
    assert!(err.contains(&format!("a profile facing {facing}")), "{err}");
    let model = GenericModel::load().unwrap();
    let sp = read_points_file(&side_json);
    assert_eq!(sp.view, View::Side);
    sp.validate_for(&model, View::Side).unwrap();
    assert_eq!(sp.confidence.len(), sp.points.len());
    let person_dir = dir.join("me");
    let (ok, err) = face(&[
        "fit",
        "--front",
        s(&front),
        "--side",
        s(&side),
        "--texture-size",
        "256",
        "-o",
        s(&person_dir),
    ]);
    assert!(ok, "{err}");
    println!("{err}");
    let person = Person::load(&person_dir).unwrap();
    assert_eq!(person.info.views, ["front", "side"]);
    assert_eq!(
        person.info.side.as_ref().unwrap().mirrored,
        facing == "left",
        "a left profile is mirrored"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn front_and_right_profile_photos_alone_make_a_person() {
    two_photos_alone_make_a_person("two-right", synthetic::ShotView::SideRight, "right");
}

#[test]
fn front_and_left_profile_photos_alone_make_a_person() {
    two_photos_alone_make_a_person("two-left", synthetic::ShotView::SideLeft, "left");
}

#[test]
fn photos_without_a_usable_face_are_refused_by_name() {
    face_models();
    let dir = tempdir("no-face");
    // a plain grey picture, the astronaut shrunk to 100 px, a profile given as the front
    let plain = dir.join("plain.png");
    omokage_render::write_png(&plain, 320, 240, &[128u8; 320 * 240 * 4]).unwrap();
    let tiny = dir.join("tiny.png");
    image::open(data("astronaut.jpg"))
        .unwrap()
        .resize(100, 100, image::imageops::FilterType::Triangle)
        .to_rgb8()
        .save(&tiny)
        .unwrap();
    let profile = dir.join("profile.png");
    write_photo(&shot(synthetic::ShotView::SideRight), &profile);
    let out = dir.join("out.json");
    let person = dir.join("person");
    let astronaut = data("astronaut.jpg");
    let cat = data("chelsea.jpg");
    let cases: Vec<(Vec<&str>, &Path, &[&str], &Path)> = vec![
        (
            vec!["fit", "--front", s(&cat), "-o", s(&person)],
            &cat,
            &["does not see a front face", "a real face"],
            &person,
        ),
        (
            vec!["points", s(&plain), "-o", s(&out)],
            &plain,
            &["no face"],
            &out,
        ),
        (
            vec!["fit", "--front", s(&plain), "-o", s(&person)],
            &plain,
            &["no face"],
            &person,
        ),
        (
            vec!["points", s(&tiny), "--view", "front", "-o", s(&out)],
            &tiny,
            &["less than 80 px"],
            &out,
        ),
        (
            vec!["fit", "--front", s(&tiny), "-o", s(&person)],
            &tiny,
            &["less than 80 px"],
            &person,
        ),
        (
            vec!["points", s(&profile), "--view", "front", "-o", s(&out)],
            &profile,
            &["looks like a profile", "--view side"],
            &out,
        ),
        (
            vec!["fit", "--front", s(&profile), "-o", s(&person)],
            &profile,
            &["looks like a profile", "--side"],
            &person,
        ),
        (
            vec!["points", s(&astronaut), "--view", "side", "-o", s(&out)],
            &astronaut,
            &["looks like a front photo"],
            &out,
        ),
        (
            vec![
                "fit",
                "--front",
                s(&astronaut),
                "--side",
                s(&astronaut),
                "-o",
                s(&person),
            ],
            &astronaut,
            &["looks like a front photo", "--front"],
            &person,
        ),
        (
            vec!["check", s(&plain), "-o", s(&out)],
            &plain,
            &["no face"],
            &out,
        ),
    ];
    for (args, photo, needles, output) in cases {
        let (ok, err) = face(&args);
        println!("{args:?}: {err}");
        assert!(!ok, "{args:?} was accepted");
        assert!(
            err.contains(s(photo)),
            "{args:?}: the photo not named: {err}"
        );
        for n in needles {
            assert!(err.contains(n), "{args:?}: {n:?} not in {err}");
        }
        assert!(!output.exists(), "{args:?} left {}", output.display());
        assert!(
            leftovers(&dir).is_empty(),
            "{args:?}: {:?}",
            leftovers(&dir)
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
