//! The front points on a real photo (scikit-image's astronaut, 512 x 512) against points
//! placed by hand, and the same photo mirrored, shrunk, doubled, or replaced by nothing.

mod common;

use common::{astronaut, astronaut_points, models, view};
use omokage_landmarks::{FRONT_POINT_NAMES, LandmarkError, Source, Warning};

/// Largest accepted median error over all front points, as a fraction of the distance
/// between the outer eye corners of the hand-placed points (66.5 px here). The hand-placed
/// chin, jaw_*_1/2 and neck points lie on the neck's outline and the collar, 5-15 px below
/// the jaw line visible in the photo, which bounds what any detector can reach here.
const MAX_MEDIAN_ERROR_IOD: f64 = 0.1;
/// Largest accepted 90th-percentile error, same unit.
const MAX_P90_ERROR_IOD: f64 = 0.25;
/// Largest accepted median error of the mesh points (eyes, brows, nose, mouth), same unit.
const MAX_MESH_MEDIAN_ERROR_IOD: f64 = 0.07;

fn percentile(sorted: &[f64], q: f64) -> f64 {
    let k = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[k]
}

#[test]
fn astronaut_points_are_near_the_hand_placed_ones() {
    let Some(models) = models() else { return };
    let img = astronaut();
    let found = models.front(view(&img)).unwrap();
    let hand = astronaut_points();
    assert_eq!(found.image_size, [512, 512]);
    assert_eq!(found.faces, 1);
    // The neck is inside the space suit's silhouette here: placed by proportions.
    assert!(
        found.warnings.iter().all(|w| matches!(
            w,
            Warning::NoSilhouette {
                point: "neck_l" | "neck_r"
            }
        )),
        "{:?}",
        found.warnings
    );
    for name in FRONT_POINT_NAMES {
        assert!(found.points.contains_key(name), "{name} missing");
    }
    assert_eq!(found.points.len(), FRONT_POINT_NAMES.len());
    let iod = {
        let (r, l) = (hand["eye_r_outer"], hand["eye_l_outer"]);
        (l[0] - r[0]).hypot(l[1] - r[1])
    };
    let mut errors = Vec::new();
    let mut mesh_errors = Vec::new();
    eprintln!(
        "{:<15} {:>15} {:>15} {:>6} {:>6} {:>5} source",
        "point", "found", "hand", "px", "/IOD", "conf"
    );
    for name in FRONT_POINT_NAMES {
        let p = found.points[name];
        let h = hand[name];
        let e = (p.x - h[0]).hypot(p.y - h[1]);
        eprintln!(
            "{name:<15} ({:6.1}, {:6.1}) ({:6.1}, {:6.1}) {e:6.1} {:6.3} {:5.2} {:?}",
            p.x,
            p.y,
            h[0],
            h[1],
            e / iod,
            p.confidence,
            p.source
        );
        assert!((0.0..=1.0).contains(&p.confidence), "{name}");
        if matches!(p.source, Source::Silhouette | Source::Proportions) {
            assert!(p.confidence <= 0.5, "{name}: {}", p.confidence);
        }
        errors.push(e);
        if p.source == Source::Mesh {
            mesh_errors.push(e);
        }
    }
    errors.sort_by(f64::total_cmp);
    mesh_errors.sort_by(f64::total_cmp);
    let mesh_median = percentile(&mesh_errors, 0.5);
    eprintln!(
        "mesh points ({}): median {mesh_median:.2} px ({:.3} IOD), 90th percentile {:.2} px",
        mesh_errors.len(),
        mesh_median / iod,
        percentile(&mesh_errors, 0.9)
    );
    let (median, p90) = (percentile(&errors, 0.5), percentile(&errors, 0.9));
    eprintln!(
        "median {median:.2} px ({:.3} IOD), 90th percentile {p90:.2} px ({:.3} IOD), \
         max {:.2} px; IOD (outer eye corners) {iod:.1} px; detection {:.3}, presence {:.3}",
        median / iod,
        p90 / iod,
        errors[errors.len() - 1],
        found.detection_score,
        found.presence_score
    );
    assert!(median / iod < MAX_MEDIAN_ERROR_IOD, "median {median:.2} px");
    assert!(p90 / iod < MAX_P90_ERROR_IOD, "90th percentile {p90:.2} px");
    assert!(
        mesh_median / iod < MAX_MESH_MEDIAN_ERROR_IOD,
        "mesh median {mesh_median:.2} px"
    );
}

/// The name with the subject's sides swapped.
fn mirror_name(name: &str) -> String {
    if name.contains("_l_") || name.ends_with("_l") {
        name.replacen("_l", "_r", 1)
    } else if name.contains("_r_") || name.ends_with("_r") {
        name.replacen("_r", "_l", 1)
    } else {
        name.to_string()
    }
}

#[test]
fn mirrored_photo_gives_mirrored_points() {
    let Some(models) = models() else { return };
    let img = astronaut();
    let flipped = image::imageops::flip_horizontal(&img);
    let a = models.front(view(&img)).unwrap();
    let b = models.front(view(&flipped)).unwrap();
    let w = img.width() as f64;
    let iod = {
        let (r, l) = (a.points["eye_r_outer"], a.points["eye_l_outer"]);
        (l.x - r.x).hypot(l.y - r.y)
    };
    let mut errors = Vec::new();
    for name in FRONT_POINT_NAMES {
        let p = a.points[name];
        let q = b.points[mirror_name(name).as_str()];
        let e = (w - q.x - p.x).hypot(q.y - p.y);
        eprintln!("{name:<15} mirrored differs by {e:5.2} px");
        errors.push((e, name));
    }
    // The subject's left eye is on the image's right in the photo, on its left mirrored.
    assert!(a.points["eye_l_outer"].x > a.points["eye_r_outer"].x);
    assert!(b.points["eye_l_outer"].x > b.points["eye_r_outer"].x);
    errors.sort_by(|x, y| x.0.total_cmp(&y.0));
    let median = errors[errors.len() / 2].0;
    let worst = errors[errors.len() - 1];
    eprintln!(
        "median {median:.2} px, worst {:.2} px ({})",
        worst.0, worst.1
    );
    assert!(median < 0.05 * iod, "median {median:.2} px");
    assert!(
        worst.0 < 0.2 * iod,
        "{} differs by {:.2} px",
        worst.1,
        worst.0
    );
}

#[test]
fn blank_and_noise_images_have_no_face() {
    let Some(models) = models() else { return };
    let grey = image::RgbImage::from_pixel(320, 240, image::Rgb([128, 128, 128]));
    // A fixed xorshift noise picture.
    let mut s = 0x2545_f491_4f6c_dd1du64;
    let noise = image::RgbImage::from_fn(400, 300, |_, _| {
        let mut px = [0u8; 3];
        for c in &mut px {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            *c = (s >> 56) as u8;
        }
        image::Rgb(px)
    });
    for (what, img) in [("grey", grey), ("noise", noise)] {
        match models.front(view(&img)) {
            Err(e @ LandmarkError::NoFace { .. }) => {
                let msg = e.to_string();
                eprintln!("{what}: {msg}");
                assert!(
                    msg.contains(&format!("{} x {}", img.width(), img.height())),
                    "{msg}"
                );
                assert!(msg.contains("best detector score"), "{msg}");
            }
            other => panic!("{what}: expected NoFace, got {other:?}"),
        }
    }
}

#[test]
fn a_face_60_px_wide_is_too_small() {
    let Some(models) = models() else { return };
    let img = astronaut();
    let full = models.front(view(&img)).unwrap();
    let face_w = full.face_box[2] - full.face_box[0];
    let k = 60.0 / face_w;
    let side = (img.width() as f64 * k).round() as u32;
    let small = image::imageops::resize(&img, side, side, image::imageops::FilterType::Triangle);
    match models.front(view(&small)) {
        Err(LandmarkError::FaceTooSmall { width_px }) => {
            eprintln!("{side} px photo: face {width_px:.1} px wide");
            assert!((width_px - 60.0).abs() < 6.0, "{width_px}");
        }
        other => panic!("expected FaceTooSmall, got {other:?}"),
    }
}

#[test]
fn of_two_faces_the_larger_is_used() {
    let Some(models) = models() else { return };
    let img = astronaut();
    let single = models.front(view(&img)).unwrap();
    // The head (256 x 256 around the face) on the right, a 0.7 copy of it on the left.
    let head = image::imageops::crop_imm(&img, 97, 0, 256, 256).to_image();
    let small = image::imageops::resize(&head, 179, 179, image::imageops::FilterType::Triangle);
    let mut canvas = image::RgbImage::from_pixel(440, 256, image::Rgb([90, 90, 90]));
    image::imageops::replace(&mut canvas, &small, 0, 40);
    image::imageops::replace(&mut canvas, &head, 184, 0);
    let (dx, dy) = (184.0 - 97.0, 0.0);
    let both = models.front(view(&canvas)).unwrap();
    eprintln!("warnings: {:?}", both.warnings);
    assert_eq!(both.faces, 2);
    assert!(
        both.warnings
            .iter()
            .any(|w| matches!(w, Warning::SeveralFaces { faces: 2 }))
    );
    // The points are the single photo's, shifted.
    for name in [
        "eye_l_outer",
        "eye_r_outer",
        "nose_tip",
        "chin",
        "mouth_l_corner",
    ] {
        let (p, q) = (single.points[name], both.points[name]);
        let e = (q.x - dx - p.x).hypot(q.y - dy - p.y);
        assert!(e < 2.0, "{name}: {e:.2} px from the single photo's");
    }
}

#[test]
fn the_points_json_is_a_front_points_file_for_face_fit() {
    let Some(models) = models() else { return };
    let img = astronaut();
    let found = models.front(view(&img)).unwrap();
    let json = found.to_points_json("astronaut.jpg");
    let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["view"], "front");
    assert_eq!(v["image_size"], serde_json::json!([512, 512]));
    let conf = v["confidence"].as_object().unwrap();
    assert_eq!(conf.len(), FRONT_POINT_NAMES.len());
    // face fit reads the file, confidences and all, as a front points file with every
    // front point
    let file = omokage_face_fit::PointsFile::from_json(&json).unwrap();
    let model = omokage_generic_model::GenericModel::load().unwrap();
    file.validate_for(&model, omokage_face_fit::View::Front)
        .unwrap();
    for name in FRONT_POINT_NAMES {
        let c = found.points[name].confidence;
        assert!((file.confidence[name] - c).abs() < 1e-3, "{name}");
    }
    // and the same without them
    v.as_object_mut().unwrap().remove("confidence");
    let bare = omokage_face_fit::PointsFile::from_json(&v.to_string()).unwrap();
    assert_eq!(bare.points, file.points);
    assert!(bare.confidence.is_empty());
}

/// `img` turned by `deg` degrees clockwise on screen about its centre (bilinear, grey
/// outside), and the map of photo positions into the turned image.
fn rotate(img: &image::RgbImage, deg: f64) -> (image::RgbImage, impl Fn(f64, f64) -> (f64, f64)) {
    let (w, h) = (img.width() as f64, img.height() as f64);
    let (s, c) = deg.to_radians().sin_cos();
    let (cx, cy) = (w / 2.0, h / 2.0);
    let sample = |x: f64, y: f64, ch: usize| -> f64 {
        let (fx, fy) = (x - 0.5, y - 0.5);
        if fx < 0.0 || fy < 0.0 || fx > w - 1.0 || fy > h - 1.0 {
            return 128.0;
        }
        let (x0, y0) = (fx.floor() as u32, fy.floor() as u32);
        let (x1, y1) = (
            (x0 + 1).min(img.width() - 1),
            (y0 + 1).min(img.height() - 1),
        );
        let (tx, ty) = (fx - x0 as f64, fy - y0 as f64);
        let p = |x: u32, y: u32| img.get_pixel(x, y)[ch] as f64;
        (p(x0, y0) * (1.0 - tx) + p(x1, y0) * tx) * (1.0 - ty)
            + (p(x0, y1) * (1.0 - tx) + p(x1, y1) * tx) * ty
    };
    let out = image::RgbImage::from_fn(img.width(), img.height(), |i, j| {
        // Inverse rotation of the output pixel's centre.
        let (dx, dy) = (i as f64 + 0.5 - cx, j as f64 + 0.5 - cy);
        let (x, y) = (cx + c * dx + s * dy, cy - s * dx + c * dy);
        image::Rgb([0, 1, 2].map(|ch| sample(x, y, ch).round() as u8))
    });
    let forward = move |x: f64, y: f64| {
        let (dx, dy) = (x - cx, y - cy);
        (cx + c * dx - s * dy, cy + s * dx + c * dy)
    };
    (out, forward)
}

#[test]
fn a_tilted_photo_gives_turned_points_and_a_warning() {
    let Some(models) = models() else { return };
    let img = astronaut();
    let a = models.front(view(&img)).unwrap();
    let (turned, forward) = rotate(&img, 20.0);
    let b = models.front(view(&turned)).unwrap();
    let roll = b.warnings.iter().find_map(|w| match w {
        Warning::Tilted { roll_deg } => Some(*roll_deg),
        _ => None,
    });
    eprintln!("warnings {:?}", b.warnings);
    let roll = roll.expect("a Tilted warning");
    assert!((roll - 23.0).abs() < 4.0, "roll {roll:.1}"); // 20 + the face's own ~3
    let iod = {
        let (r, l) = (a.points["eye_r_outer"], a.points["eye_l_outer"]);
        (l.x - r.x).hypot(l.y - r.y)
    };
    let mut errors: Vec<(f64, &str)> = FRONT_POINT_NAMES
        .iter()
        .map(|&name| {
            let (p, q) = (a.points[name], b.points[name]);
            let (x, y) = forward(p.x, p.y);
            ((q.x - x).hypot(q.y - y), name)
        })
        .collect();
    errors.sort_by(|x, y| x.0.total_cmp(&y.0));
    let median = errors[errors.len() / 2].0;
    let (worst, name) = errors[errors.len() - 1];
    eprintln!("turned by 20 degrees: median {median:.2} px, worst {worst:.2} px ({name})");
    assert!(median < 0.04 * iod, "median {median:.2} px");
    assert!(worst < 0.15 * iod, "{name}: {worst:.2} px");
}

#[test]
fn a_head_cut_off_at_the_top_gets_a_head_top_on_the_border_with_low_confidence() {
    let Some(models) = models() else { return };
    let img = astronaut();
    let cut = image::imageops::crop_imm(&img, 0, 30, 512, 482).to_image();
    let found = models.front(view(&cut)).unwrap();
    let top = found.points["head_top"];
    eprintln!("head_top {top:?}, warnings {:?}", found.warnings);
    assert_eq!(top.source, Source::Proportions);
    assert_eq!(top.y, 0.0);
    assert!(top.confidence <= 0.1);
    assert!(
        found
            .warnings
            .contains(&Warning::NoSilhouette { point: "head_top" })
    );
    assert!(
        found
            .warnings
            .contains(&Warning::OutsidePhoto { point: "head_top" })
    );
    let json = found.to_points_json("cut.jpg");
    let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
    v.as_object_mut().unwrap().remove("confidence");
    omokage_face_fit::PointsFile::from_json(&v.to_string()).unwrap();
}
