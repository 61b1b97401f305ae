//! `omokage face` with hostile inputs and outputs, through the real binary: a phone photo
//! stored sideways with EXIF Orientation 6, 16 concurrent `face fit -o same/`, outputs that
//! are inputs, special files as inputs. No panic, clear errors, no leftovers.

mod common;

use std::path::{Path, PathBuf};

use common::{run, tempdir};

use image::{ExtendedColorType, ImageEncoder};
use omokage_generic_model::{GenericModel, View};
use omokage_person::{Person, synthetic};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Hidden temporaries (ours start with a dot) in `dir`.
fn hidden(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect()
}

/// A synthetic front photo of the generic head, 320 x 256 (not square), with its exact
/// points, written as `IMG_0001.jpg`: stored rotated with EXIF Orientation 6 as a phone held
/// upright writes it, and its points file (in the upright photo's pixels).
fn phone_photo(dir: &Path) -> (PathBuf, PathBuf) {
    let model = GenericModel::load().unwrap();
    let tex = omokage_person::generic_texture(&model).unwrap();
    let (sq, mut points) =
        synthetic::photograph(&model, &model.positions, &tex, View::Front, 256).unwrap();
    let (w, h) = (320usize, 256usize);
    let mut up = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        for x in 0..w {
            if x < 256 {
                let i = (y * 256 + x) * 3;
                up.extend_from_slice(&sq.rgb[i..i + 3]);
            } else {
                up.extend_from_slice(&synthetic::PHOTO_BACKGROUND[..3]);
            }
        }
    }
    points.image_size = [w as u32, h as u32];
    // stored: the upright picture turned a quarter counter-clockwise (EXIF 6 turns it back)
    let (sw, sh) = (h, w);
    let mut stored = vec![0u8; sw * sh * 3];
    for y in 0..sh {
        for x in 0..sw {
            let (ux, uy) = (w - 1 - y, x);
            let (d, u) = ((y * sw + x) * 3, (uy * w + ux) * 3);
            stored[d..d + 3].copy_from_slice(&up[u..u + 3]);
        }
    }
    let mut exif = b"II*\0\x08\0\0\0\x01\0\x12\x01\x03\0\x01\0\0\0".to_vec();
    exif.extend_from_slice(&[6, 0, 0, 0, 0, 0, 0, 0]);
    let mut jpg = Vec::new();
    let mut enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpg, 95);
    enc.set_exif_metadata(exif).unwrap();
    enc.write_image(&stored, sw as u32, sh as u32, ExtendedColorType::Rgb8)
        .unwrap();
    let photo = dir.join("IMG_0001.jpg");
    std::fs::write(&photo, &jpg).unwrap();
    let pts = dir.join("IMG_0001.points.json");
    std::fs::write(&pts, points.to_json()).unwrap();
    (photo, pts)
}

#[test]
fn a_phone_photo_stored_sideways_is_fitted_upright() {
    let dir = tempdir("hostile-face-exif");
    let (photo, pts) = phone_photo(&dir);
    // check: the points (for the upright 320 x 256 photo) fit the photo as shown
    let overlay = dir.join("check.png");
    let out = common::bin()
        .args([
            "face",
            "check",
            s(&photo),
            "--points",
            s(&pts),
            "-o",
            s(&overlay),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    // exact points: the farthest point is on the aligned generic one
    let worst: f64 = stdout
        .lines()
        .nth(1)
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("{stdout}"));
    assert!(worst < 0.05, "{stdout}");
    // fit: the person directory's texture comes from the upright face, and records the
    // photo's file name only
    let person = dir.join("me");
    let (ok, err) = run(&[
        "face",
        "fit",
        "--front",
        s(&photo),
        "--front-points",
        s(&pts),
        "--texture-size",
        "128",
        "-o",
        s(&person),
    ]);
    assert!(ok, "{err}");
    let p = Person::load(&person).unwrap();
    assert_eq!(p.info.front.photo, "IMG_0001.jpg");
    assert_eq!(p.info.front.image_size, [320, 256]);
    assert!(
        p.info.front.rms_residual_px < 0.05,
        "{}",
        p.info.front.rms_residual_px
    );
    let toml = std::fs::read_to_string(person.join("person.toml")).unwrap();
    assert!(!toml.contains(s(&dir)), "{toml}");
    assert!(hidden(&dir).is_empty(), "{:?}", hidden(&dir));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sixteen_concurrent_fits_to_one_directory_all_succeed() {
    let dir = tempdir("hostile-face-concurrent");
    let (photo, pts) = phone_photo(&dir);
    let same = dir.join("same");
    let children: Vec<_> = (0..16)
        .map(|i| {
            common::bin()
                .args([
                    "face",
                    "fit",
                    "--front",
                    s(&photo),
                    "--front-points",
                    s(&pts),
                    "--texture-size",
                    "32",
                    "--name",
                    &format!("run-{i}"),
                    "-o",
                    s(&same),
                ])
                .stderr(std::process::Stdio::piped())
                .stdout(std::process::Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    let mut failed = Vec::new();
    for c in children {
        let out = c.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(!err.contains("panicked"), "{err}");
        if !out.status.success() {
            failed.push(err);
        }
    }
    assert!(
        failed.is_empty(),
        "{} of 16 failed: {failed:?}",
        failed.len()
    );
    let p = Person::load(&same).unwrap();
    assert!(p.info.name.starts_with("run-"));
    assert!(hidden(&dir).is_empty(), "{:?}", hidden(&dir));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn outputs_never_overwrite_inputs_and_special_inputs_are_refused() {
    let dir = tempdir("hostile-face-io");
    let (photo, pts) = phone_photo(&dir);
    let before = std::fs::read(&photo).unwrap();
    // the check overlay may not replace its own photo or points
    for target in [&photo, &pts] {
        let (ok, err) = run(&[
            "face",
            "check",
            s(&photo),
            "--points",
            s(&pts),
            "-o",
            s(target),
        ]);
        assert!(!ok && err.contains("same file"), "{err}");
    }
    assert_eq!(std::fs::read(&photo).unwrap(), before);
    // nor may a render or an export replace a file of the person directory
    let person = dir.join("p");
    let (ok, err) = run(&[
        "face",
        "fit",
        "--front",
        s(&photo),
        "--front-points",
        s(&pts),
        "--texture-size",
        "32",
        "-o",
        s(&person),
    ]);
    assert!(ok, "{err}");
    for f in ["mesh.bin", "texture.png"] {
        let target = person.join(f);
        let (ok, err) = run(&["face", "export", s(&person), "-o", s(&target)]);
        assert!(!ok && err.contains("same file"), "{err}");
        let (ok, err) = run(&[
            "face",
            "render",
            s(&person),
            "--size",
            "16",
            "-o",
            s(&target),
        ]);
        assert!(!ok && err.contains("same file"), "{err}");
    }
    Person::load(&person).unwrap();
    // a template written to /dev/null is written through: /dev/null stays a device
    let (ok, err) = run(&[
        "face",
        "template",
        "--view",
        "side",
        "--size",
        "200",
        "-o",
        "/dev/null",
    ]);
    assert!(ok, "{err}");
    assert!(!Path::new("/dev/null").is_file());
    // special files as inputs are refused, not waited on or read without end
    let fifo = dir.join("fifo.jpg");
    let c = std::ffi::CString::new(s(&fifo)).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let overlay = dir.join("overlay.png");
    for (ph, js) in [
        (fifo.as_path(), pts.as_path()),
        (photo.as_path(), Path::new("/dev/zero")),
    ] {
        let (ok, err) = run(&["face", "check", s(ph), "--points", s(js), "-o", s(&overlay)]);
        assert!(!ok && err.contains("not a regular file"), "{err}");
        assert!(!overlay.exists());
    }
    // a mesh.bin that is /dev/zero
    std::fs::remove_file(person.join("mesh.bin")).unwrap();
    std::os::unix::fs::symlink("/dev/zero", person.join("mesh.bin")).unwrap();
    let glb = dir.join("x.glb");
    let (ok, err) = run(&["face", "export", s(&person), "-o", s(&glb)]);
    assert!(
        !ok && err.contains("mesh.bin") && err.contains("character device"),
        "{err}"
    );
    assert!(!glb.exists());
    assert!(hidden(&dir).is_empty(), "{:?}", hidden(&dir));
    std::fs::remove_dir_all(&dir).unwrap();
}
