//! Synthetic photos like real ones (`synthetic::photograph_shot`): the exact points agree
//! with what is rendered, perspective and head turns behave as documented, left profiles
//! mirror right ones, backgrounds are not flat, shots are reproducible, and face fit reads
//! the points.

use omokage_face_fit::{FitOptions, PointsFile, fit};
use omokage_generic_model::GenericModel;
use omokage_person::Texture;
use omokage_person::synthetic::{
    BackgroundKind, CameraShot, MAX_HAIR_M, ShotView, background_rgb, hair_weights, photograph_shot,
};

fn generic_texture(model: &GenericModel) -> Texture {
    omokage_person::generic_texture(model).unwrap()
}

/// `shot` at a smaller size with the same aspect ratio (and so the same framing): its long
/// side `long` px.
fn small(shot: CameraShot, long: u32) -> CameraShot {
    let k = long as f32 / shot.width.max(shot.height) as f32;
    let (w, h) = (shot.width as f32 * k, shot.height as f32 * k);
    shot.with_size(w.round() as u32, h.round() as u32)
}

/// A clean shot: no noise, blur or JPEG, so two renders differ only where their inputs do.
fn clean(view: ShotView, w: u32, h: u32) -> CameraShot {
    let mut s = CameraShot::new(view).with_size(w, h);
    s.background = BackgroundKind::Wall;
    s.background_seed = 3;
    s
}

/// The generic texture with a green disc of `radius` texels around each vertex's UV.
fn marked(model: &GenericModel, vertices: &[u32], radius: f32) -> Texture {
    let (w, h) = (model.texture.width as usize, model.texture.height as usize);
    let mut rgba = model.texture.rgba.clone();
    for &v in vertices {
        let uv = model.uvs[v as usize];
        let (cx, cy) = (uv[0] * w as f32, uv[1] * h as f32);
        for y in 0..h {
            for x in 0..w {
                let d = ((x as f32 + 0.5 - cx).powi(2) + (y as f32 + 0.5 - cy).powi(2)).sqrt();
                if d <= radius {
                    rgba[(y * w + x) * 4..(y * w + x) * 4 + 3].copy_from_slice(&[0, 255, 0]);
                }
            }
        }
    }
    Texture::new(w as u32, h as u32, rgba).unwrap()
}

/// Centroid (pixel centres at half-integers) of the pixels within `r` px of `near` where
/// the two photos differ, weighted by the difference.
fn diff_centroid(
    a: &[u8],
    b: &[u8],
    w: usize,
    near: [f64; 2],
    r: f64,
) -> Option<([f64; 2], usize)> {
    let (mut sx, mut sy, mut sw, mut n) = (0.0, 0.0, 0.0, 0);
    let h = a.len() / 3 / w;
    for y in 0..h {
        for x in 0..w {
            let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
            if (px - near[0]).hypot(py - near[1]) > r {
                continue;
            }
            let i = (y * w + x) * 3;
            let d: f64 = (0..3)
                .map(|k| (a[i + k] as f64 - b[i + k] as f64).abs())
                .sum();
            if d > 6.0 {
                sx += d * px;
                sy += d * py;
                sw += d;
                n += 1;
            }
        }
    }
    (sw > 0.0).then(|| ([sx / sw, sy / sw], n))
}

#[test]
fn projected_points_land_on_their_rendered_vertices() {
    // End to end: a small green disc painted into the texture around a vertex's UV shows up
    // in the photo centred on the vertex's projected point. (Points away from the outline
    // and off very curved spots: a disc on a curved, unevenly mapped surface has its
    // centroid a little off its centre.)
    let model = GenericModel::load().unwrap();
    let tex = generic_texture(&model);
    let vertex = |name: &str| model.feature_point(name).unwrap().vertex;
    let mut errors = Vec::new();
    for (view, names, pose) in [
        (
            ShotView::Front,
            &[
                "chin",
                "brow_l_top",
                "brow_r_top",
                "mouth_l_corner",
                "nose_l_wing",
            ][..],
            [4.0, -3.0, 2.5],
        ),
        (
            ShotView::SideRight,
            &["jaw_r_3", "tragus"][..],
            [-3.0, 2.0, -4.0],
        ),
        (
            ShotView::SideLeft,
            &["jaw_r_3", "eye_r_outer"][..],
            [2.0, -1.0, 3.0],
        ),
    ] {
        let mut shot = clean(view, 480, 640);
        shot.distance_m = 0.7;
        shot.focal_35mm = 40.0;
        [shot.yaw_deg, shot.pitch_deg, shot.roll_deg] = pose;
        shot.head_centre = [0.46, 0.4];
        let (plain, _, truth) = photograph_shot(&model, &model.positions, &tex, &shot).unwrap();
        // the vertices photographed (mirror vertices in a left profile)
        let vs: Vec<u32> = names
            .iter()
            .map(|n| truth.point(n).map_or(vertex(n), |p| p.vertex))
            .collect();
        let (mark, _, _) =
            photograph_shot(&model, &model.positions, &marked(&model, &vs, 1.5), &shot).unwrap();
        for (name, &v) in names.iter().zip(&vs) {
            let (p, _) = truth.project(model.positions[v as usize]);
            let (c, n) = diff_centroid(&plain.rgb, &mark.rgb, 480, p, 12.0)
                .unwrap_or_else(|| panic!("{view:?} {name}: no marker rendered near {p:?}"));
            let e = (c[0] - p[0]).hypot(c[1] - p[1]);
            eprintln!("{view:?} {name}: marker of {n} px at {c:.2?}, projected {p:.2?}: {e:.3} px");
            assert!(e < 0.5, "{view:?} {name}: projected {p:?}, rendered {c:?}");
            errors.push(e);
        }
    }
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    eprintln!("mean {mean:.3} px");
    assert!(mean < 0.25, "mean error {mean} px");
}

#[test]
fn projection_matches_the_rasterizer_to_hundredths_of_a_pixel() {
    // Precise: tiny squares facing the camera at the world positions of feature points,
    // rendered with the shot's own camera at 16 times the photo's size; the centroid of
    // their coverage (in photo pixels, centres at half-integers) is the projected point.
    use omokage_render::{Background, DrawOptions, Light, Mesh, Renderer, transform};
    let model = GenericModel::load().unwrap();
    let tex = generic_texture(&model);
    let mut shot = clean(ShotView::Front, 60, 80);
    [shot.yaw_deg, shot.pitch_deg, shot.roll_deg] = [3.0, -2.0, 4.0];
    shot.head_centre = [0.43, 0.45];
    shot.distance_m = 0.8;
    let (_, _, truth) = photograph_shot(&model, &model.positions, &tex, &shot).unwrap();
    let k = 16usize;
    let (w, h) = (60 * k, 80 * k);
    let cam = truth.camera;
    let f: [f32; 3] = std::array::from_fn(|i| cam.target[i] - cam.eye[i]);
    let fl = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
    let f = f.map(|v| v / fl);
    let right = [-f[2], 0.0, f[0]]; // f x up for up = +y
    let up = [0.0f32, 1.0, 0.0];
    let mut worst: f64 = 0.0;
    let mut r = Renderer::new(w as u32, h as u32).unwrap();
    for p in &truth.points {
        let q = truth
            .world(model.positions[p.vertex as usize])
            .map(|v| v as f32);
        let a = (2.0 * p.distance_m / truth.focal_px) as f32; // 2 photo pixels
        let corner = |sr: f32, su: f32| -> [f32; 3] {
            std::array::from_fn(|i| q[i] + a * (sr * right[i] + su * up[i]))
        };
        let positions = [
            corner(-1.0, -1.0),
            corner(1.0, -1.0),
            corner(1.0, 1.0),
            corner(-1.0, 1.0),
        ];
        let uvs = [[0.5f32; 2]; 4];
        let triangles = [[0u32, 1, 2], [0, 2, 3]];
        let mesh = Mesh {
            positions: &positions,
            normals: None,
            uvs: &uvs,
            triangles: &triangles,
            material: None,
            occlusion: None,
            specular: None,
        };
        r.clear(&Background::Color([0, 0, 0, 255]));
        let white = Texture::solid([255, 255, 255, 255]);
        let options = DrawOptions {
            cull_back_faces: false,
        };
        r.draw_with(
            &mesh,
            &[&white],
            &cam,
            &Light::new([0.0, 0.0, 1.0], 0.0, 1.0),
            transform::identity(),
            &options,
        )
        .unwrap();
        let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
        for (i, px) in r.image().chunks_exact(4).enumerate() {
            if px[0] > 128 {
                sx += (i % w) as f64 + 0.5;
                sy += (i / w) as f64 + 0.5;
                n += 1.0;
            }
        }
        assert!(n > 100.0, "{}: {n} px", p.name);
        let c = [sx / n / k as f64, sy / n / k as f64];
        let e = (c[0] - p.pixel[0]).hypot(c[1] - p.pixel[1]);
        worst = worst.max(e);
    }
    // (binary coverage at 1/16 px quantises the centroid to about 0.03 px per axis)
    eprintln!("largest offset {worst:.4} px");
    assert!(worst < 0.05, "{worst}");
}

#[test]
fn the_points_file_is_the_projected_vertices_and_face_fit_reads_it() {
    let model = GenericModel::load().unwrap();
    let tex = generic_texture(&model);
    let mut files = Vec::new();
    for view in [ShotView::Front, ShotView::SideLeft] {
        let shot = small(CameraShot::random(11, view), 400);
        let (photo, points, truth) =
            photograph_shot(&model, &model.positions, &tex, &shot).unwrap();
        assert_eq!([photo.width, photo.height], [shot.width, shot.height]);
        assert_eq!(points.image_size, [shot.width, shot.height]);
        points.validate_for(&model, view.view()).unwrap();
        // the format is unchanged: a JSON round trip gives the same file
        let back = PointsFile::from_json(&points.to_json()).unwrap();
        assert_eq!(
            (back.view, back.image_size),
            (points.view, points.image_size)
        );
        for (name, p) in &points.points {
            let q = back.points[name];
            assert!((p[0] - q[0]).abs() < 1e-9 && (p[1] - q[1]).abs() < 1e-9);
        }
        assert_eq!(points.points.len(), truth.points.len());
        for p in &truth.points {
            assert_eq!(points.points[&p.name], p.pixel, "{}", p.name);
            let (q, _) = truth.project(model.positions[p.vertex as usize]);
            assert_eq!(q, p.pixel);
        }
        files.push(points);
    }
    // a left profile: its named points are the mirror vertices, face toward the left
    let side = &files[1];
    assert!(side.points["nose_tip"][0] < side.points["back_of_head"][0]);
    let head = fit(&model, &files[0], Some(&files[1]), &FitOptions::default()).unwrap();
    assert!(head.side.unwrap().mirrored);
}

#[test]
fn short_distances_magnify_the_nose_against_the_ears() {
    let model = GenericModel::load().unwrap();
    let tex = generic_texture(&model);
    let fp = |n: &str| model.feature_point(n).unwrap();
    let tragus = fp("tragus");
    let ear = [tragus.vertex, tragus.mirror_vertex.unwrap()];
    let wings = [fp("nose_l_wing").vertex, fp("nose_r_wing").vertex];
    let mut ratios = Vec::new();
    let mut heights = Vec::new();
    for d in [0.6f32, 1.5] {
        let mut shot = clean(ShotView::Front, 240, 320);
        shot.distance_m = d;
        // the same head size in the frame: focal length in proportion to the distance
        shot.focal_35mm = 26.0 * d / 0.6;
        let (_, points, truth) = photograph_shot(&model, &model.positions, &tex, &shot).unwrap();
        let width = |vs: [u32; 2]| {
            let a = truth.project(model.positions[vs[0] as usize]).0;
            let b = truth.project(model.positions[vs[1] as usize]).0;
            (a[0] - b[0]).abs()
        };
        ratios.push(width(wings) / width(ear));
        heights.push(points.points["chin"][1] - points.points["head_top"][1]);
    }
    eprintln!("nose / ear width: {ratios:.4?}; chin to head top: {heights:.2?} px");
    assert!((heights[0] / heights[1] - 1.0).abs() < 0.05, "{heights:?}");
    // pinhole prediction: a width at depth z in front of the pivot grows as d / (d - z)
    let z = |v: u32| model.positions[v as usize][2] as f64;
    let (zw, ze) = (z(wings[0]), z(ear[0]));
    // (the ears are at the pivot's depth, the distance is the pivot's)
    let predict = |d: f64| d / (d - (zw - ze));
    let expected = predict(0.6) / predict(1.5);
    let got = ratios[0] / ratios[1];
    assert!(got > 1.05, "nose not magnified at 0.6 m: {got}");
    assert!((got / expected - 1.0).abs() < 0.01, "{got} vs {expected}");
}

#[test]
fn head_turns_move_the_face_as_documented() {
    let model = GenericModel::load().unwrap();
    let tex = generic_texture(&model);
    let shoot = |view: ShotView, pose: [f32; 3]| {
        let mut s = clean(view, 240, 320);
        [s.yaw_deg, s.pitch_deg, s.roll_deg] = pose;
        photograph_shot(&model, &model.positions, &tex, &s)
            .unwrap()
            .1
    };
    let front = shoot(ShotView::Front, [0.0; 3]);
    let nose = |p: &PointsFile| p.points["nose_tip"];
    // yaw > 0: the face turns toward the subject's left, the image's right in a front photo
    let yawed = shoot(ShotView::Front, [5.0, 0.0, 0.0]);
    assert!(
        nose(&yawed)[0] > nose(&front)[0] + 2.0,
        "{:?} {:?}",
        nose(&yawed),
        nose(&front)
    );
    let yawed = shoot(ShotView::Front, [-5.0, 0.0, 0.0]);
    assert!(nose(&yawed)[0] < nose(&front)[0] - 2.0);
    // pitch > 0: the chin goes up, the nose tip (in front of the ears) moves up
    let pitched = shoot(ShotView::Front, [0.0, 5.0, 0.0]);
    assert!(nose(&pitched)[1] < nose(&front)[1] - 2.0);
    let chin = |p: &PointsFile| p.points["chin"];
    assert!(chin(&pitched)[1] < chin(&front)[1]);
    // roll > 0: toward the subject's right shoulder, counter-clockwise in a front photo:
    // the subject's left eye (image right) rises above the right one
    let rolled = shoot(ShotView::Front, [0.0, 0.0, 5.0]);
    let tilt = |p: &PointsFile| p.points["eye_r_outer"][1] - p.points["eye_l_outer"][1];
    assert!(tilt(&front).abs() < 0.5, "upright: {}", tilt(&front));
    assert!(tilt(&rolled) > 2.0, "rolled: {}", tilt(&rolled));
    // side right: yaw > 0 turns the face away from the camera, the nose tip moves back
    // (toward the image's left)
    let side = shoot(ShotView::SideRight, [0.0; 3]);
    let side_yawed = shoot(ShotView::SideRight, [5.0, 0.0, 0.0]);
    assert!(nose(&side_yawed)[0] < nose(&side)[0] - 0.2);
    // and the head's pivot (between the ears) stays where the shot puts it
    let shot = clean(ShotView::Front, 240, 320);
    let (_, _, truth) = photograph_shot(&model, &model.positions, &tex, &shot).unwrap();
    let (p, d) = truth.project(truth.pivot);
    assert!(
        (p[0] - 120.0).abs() < 1e-3 && (p[1] - 0.42 * 320.0).abs() < 1e-3,
        "{p:?}"
    );
    assert!((d - 1.0).abs() < 1e-6);
}

#[test]
fn a_left_profile_is_the_mirror_of_a_right_profile() {
    let model = GenericModel::load().unwrap();
    let tex = generic_texture(&model);
    let mut right = clean(ShotView::SideRight, 240, 320);
    [right.yaw_deg, right.pitch_deg, right.roll_deg] = [3.0, 2.0, -4.0];
    right.head_centre = [0.45, 0.4];
    right.light.azimuth_deg = 20.0;
    // the mirror image (x -> -x) of the turned head: yaw and roll change sign
    let mut left = right.clone();
    left.view = ShotView::SideLeft;
    [left.yaw_deg, left.roll_deg] = [-3.0, 4.0];
    left.head_centre = [0.55, 0.4];
    left.light.azimuth_deg = -20.0;
    let (_, pr, tr) = photograph_shot(&model, &model.positions, &tex, &right).unwrap();
    let (_, pl, tl) = photograph_shot(&model, &model.positions, &tex, &left).unwrap();
    let mut worst: f64 = 0.0;
    for (name, a) in &pr.points {
        let b = pl.points[name];
        worst = worst
            .max((240.0 - a[0] - b[0]).abs())
            .max((a[1] - b[1]).abs());
    }
    eprintln!("largest mirror mismatch {worst:.4} px");
    assert!(worst < 0.1, "{worst}");
    for (a, b) in tr.points.iter().zip(&tl.points) {
        assert_eq!(a.visible, b.visible, "{}", a.name);
    }
    // the silhouettes (head, and head with neck and clothes) mirror each other
    for (ma, mb) in [
        (&tr.head_mask, &tl.head_mask),
        (&tr.person_mask, &tl.person_mask),
    ] {
        let (mut differ, mut area) = (0, 0);
        for y in 0..320 {
            for x in 0..240 {
                let a = ma[y * 240 + x] as i32;
                let b = mb[y * 240 + 239 - x] as i32;
                area += (a > 127) as usize;
                differ += ((a - b).abs() > 127) as usize;
            }
        }
        assert!(area > 1000, "area {area}");
        assert!(differ * 200 < area, "{differ} of {area} px differ");
    }
}

#[test]
fn in_a_profile_the_far_eye_is_hidden_and_the_near_one_seen() {
    let model = GenericModel::load().unwrap();
    let tex = generic_texture(&model);
    let at = |n: &str| model.positions[model.feature_point(n).unwrap().vertex as usize];
    let shot = clean(ShotView::SideRight, 240, 320);
    let (_, _, truth) = photograph_shot(&model, &model.positions, &tex, &shot).unwrap();
    assert!(truth.point("eye_r_outer").unwrap().visible);
    assert!(truth.point("nose_tip").unwrap().visible);
    assert!(truth.point("tragus").unwrap().visible);
    assert!(
        truth.occluded(at("eye_l_outer")),
        "the far eye's outer corner"
    );
    assert!(!truth.occluded(at("eye_r_outer")));
    let far_ear = model.positions[model
        .feature_point("tragus")
        .unwrap()
        .mirror_vertex
        .unwrap() as usize];
    assert!(truth.occluded(far_ear), "the far ear");
    // in front photos turned up to 5 degrees every point of the face is seen
    for seed in 0..4 {
        let shot = small(CameraShot::random(seed, ShotView::Front), 320);
        let (_, _, truth) = photograph_shot(&model, &model.positions, &tex, &shot).unwrap();
        for p in &truth.points {
            let face = ["eye", "brow", "nose", "mouth", "lip", "chin", "subnasale"]
                .iter()
                .any(|k| p.name.contains(k));
            if face {
                assert!(
                    p.visible,
                    "seed {seed}: {} hidden ({:.2} px)",
                    p.name, p.clear_px
                );
            }
        }
    }
}

#[test]
fn hair_raises_the_photos_outline_and_leaves_the_skull_points() {
    let model = GenericModel::load().unwrap();
    let tex = generic_texture(&model);
    let vertex = |n: &str| model.feature_point(n).unwrap().vertex as usize;
    let weights = hair_weights(&model, &tex);
    assert!(
        weights[vertex("head_top")] > 0.9,
        "{}",
        weights[vertex("head_top")]
    );
    assert!(weights[vertex("back_of_head")] > 0.9);
    for face in ["nose_tip", "brow_r_top", "eye_r_outer", "chin", "tragus"] {
        assert_eq!(weights[vertex(face)], 0.0, "{face}");
    }
    let hair_m = 0.02;
    for view in [ShotView::Front, ShotView::SideRight] {
        let bald = clean(view, 300, 400);
        let haired = CameraShot {
            hair_m,
            ..bald.clone()
        };
        let (_, p0, t0) = photograph_shot(&model, &model.positions, &tex, &bald).unwrap();
        let (_, p1, t1) = photograph_shot(&model, &model.positions, &tex, &haired).unwrap();
        // the points are the skull's, and count as seen as before
        assert_eq!(p0.points, p1.points);
        for (a, b) in t0.points.iter().zip(&t1.points) {
            assert_eq!(a.visible, b.visible, "{view:?} {}", a.name);
        }
        // the photo's top rises by the hair (seen at the head's distance)
        let top = |mask: &[u8]| mask.iter().position(|&m| m >= 128).unwrap() / 300;
        let rise = top(&t0.person_mask) as f64 - top(&t1.person_mask) as f64;
        let expected = hair_m as f64 * t1.focal_px / bald.distance_m as f64;
        assert!(
            (0.6 * expected..1.4 * expected).contains(&rise),
            "{view:?}: the top rose {rise} px, the hair is {expected:.1} px"
        );
        // (the head's own mask is where its skin is seen: under the hair, not at all)
        assert!(top(&t1.head_mask) >= top(&t0.head_mask), "{view:?}");
    }
    let too_much = CameraShot {
        hair_m: MAX_HAIR_M + 0.01,
        ..clean(ShotView::Front, 300, 400)
    };
    assert!(photograph_shot(&model, &model.positions, &tex, &too_much).is_err());
}

#[test]
fn backgrounds_are_not_flat_grey() {
    let (w, h) = (160usize, 120usize);
    for kind in BackgroundKind::ALL {
        let mut coloured = 0;
        for seed in 0..6 {
            let rgb = background_rgb(kind, seed, w as u32, h as u32);
            let luma: Vec<f64> = rgb
                .chunks_exact(3)
                .map(|p| 0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64)
                .collect();
            let mean = luma.iter().sum::<f64>() / luma.len() as f64;
            let sd =
                (luma.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / luma.len() as f64).sqrt();
            // texture: the mean step between neighbours, beyond a smooth gradient
            let mut rough = 0.0;
            for y in 0..h {
                for x in 1..w - 1 {
                    let i = y * w + x;
                    rough += (2.0 * luma[i] - luma[i - 1] - luma[i + 1]).abs();
                }
            }
            rough /= (h * (w - 2)) as f64;
            let mut c = [0.0f64; 3];
            for p in rgb.chunks_exact(3) {
                for k in 0..3 {
                    c[k] += p[k] as f64 / (w * h) as f64;
                }
            }
            let chroma =
                c.iter().cloned().fold(0.0, f64::max) - c.iter().cloned().fold(255.0, f64::min);
            eprintln!("{kind:?} {seed}: luma sd {sd:.1}, roughness {rough:.3}, mean {c:.0?}");
            assert!(sd > 8.0, "{kind:?} {seed}: luma sd {sd}");
            assert!(rough > 0.2, "{kind:?} {seed}: roughness {rough}");
            coloured += (chroma > 4.0) as usize;
        }
        assert!(
            coloured >= 4,
            "{kind:?}: {coloured} of 6 backgrounds have a colour"
        );
        // different seeds, different backgrounds
        assert_ne!(
            background_rgb(kind, 1, 32, 24),
            background_rgb(kind, 2, 32, 24)
        );
    }
    // and a shot's background (outside the person) varies across the frame too
    let model = GenericModel::load().unwrap();
    let tex = generic_texture(&model);
    let shot = small(CameraShot::random(5, ShotView::Front), 320);
    let (photo, _, truth) = photograph_shot(&model, &model.positions, &tex, &shot).unwrap();
    let bg: Vec<f64> = photo
        .rgb
        .chunks_exact(3)
        .zip(&truth.person_mask)
        .filter(|(_, m)| **m == 0)
        .map(|(p, _)| (p[0] as f64 + p[1] as f64 + p[2] as f64) / 3.0)
        .collect();
    let mean = bg.iter().sum::<f64>() / bg.len() as f64;
    let sd = (bg.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / bg.len() as f64).sqrt();
    let area = (shot.width * shot.height) as usize;
    assert!(bg.len() > area / 3 && sd > 4.0, "{} px, sd {sd}", bg.len());
}

#[test]
fn seeded_shots_are_reproducible() {
    let model = GenericModel::load().unwrap();
    let tex = generic_texture(&model);
    assert_eq!(
        CameraShot::random(7, ShotView::SideRight),
        CameraShot::random(7, ShotView::SideRight)
    );
    assert_ne!(
        CameraShot::random(7, ShotView::SideRight),
        CameraShot::random(8, ShotView::SideRight)
    );
    // one session: the same person, clothes, room and light in both views
    let (f, s) = (
        CameraShot::random(7, ShotView::Front),
        CameraShot::random(7, ShotView::SideLeft),
    );
    assert_eq!(
        (f.skin_tone, f.body, f.background, f.light),
        (s.skin_tone, s.body, s.background, s.light)
    );
    let shot = small(CameraShot::random(7, ShotView::Front), 260);
    let (a, pa, ta) = photograph_shot(&model, &model.positions, &tex, &shot).unwrap();
    let (b, pb, tb) = photograph_shot(&model, &model.positions, &tex, &shot).unwrap();
    assert!(a.rgb == b.rgb, "photos differ");
    assert_eq!(pa, pb);
    assert_eq!(ta.points, tb.points);
    assert!(ta.head_mask == tb.head_mask && ta.person_mask == tb.person_mask);
    let other = small(CameraShot::random(8, ShotView::Front), 260);
    let (c, _, _) = photograph_shot(&model, &model.positions, &tex, &other).unwrap();
    assert!(a.rgb != c.rgb);
}

#[test]
fn random_shots_stay_realistic_and_keep_every_point_in_the_frame() {
    for seed in 0..200 {
        for view in ShotView::ALL {
            let s = CameraShot::random(seed, view);
            assert!((0.6..=1.5).contains(&s.distance_m), "{s:?}");
            for a in [s.yaw_deg, s.pitch_deg, s.roll_deg] {
                assert!(a.abs() <= 5.0, "{s:?}");
            }
            // the head's height in the frame
            let hf = 0.23 * s.focal_px() as f32 / (s.distance_m * s.height as f32);
            assert!((0.17..=0.61).contains(&hf), "{seed} {view:?}: head {hf}");
            assert!(s.noise_sigma > 0.0 && s.jpeg_quality.is_some());
        }
    }
    // a sample rendered: every point inside the frame (photograph_shot refuses otherwise)
    let model = GenericModel::load().unwrap();
    let tex = generic_texture(&model);
    for seed in 20..26 {
        for view in ShotView::ALL {
            let shot = small(CameraShot::random(seed, view), 160);
            let (_, p, _) = photograph_shot(&model, &model.positions, &tex, &shot).unwrap();
            p.validate_for(&model, view.view()).unwrap();
        }
    }
}

#[test]
fn invalid_shots_are_refused() {
    let model = GenericModel::load().unwrap();
    let tex = generic_texture(&model);
    let bad = |f: &dyn Fn(&mut CameraShot)| {
        let mut s = clean(ShotView::Front, 64, 64);
        f(&mut s);
        photograph_shot(&model, &model.positions, &tex, &s).is_err()
    };
    assert!(bad(&|s| s.width = 0));
    assert!(bad(&|s| s.distance_m = f32::NAN));
    assert!(bad(&|s| s.focal_35mm = -1.0));
    assert!(bad(&|s| s.jpeg_quality = Some(0)));
    // the head pushed out of the frame
    assert!(bad(&|s| s.head_centre = [1.2, 0.5]));
    assert!(!bad(&|_| {}));
    assert!(
        photograph_shot(
            &model,
            &model.positions[1..],
            &tex,
            &clean(ShotView::Front, 64, 64)
        )
        .is_err()
    );
}

/// The fit reads the clothing's colour off the front photo below the chin: in shots of
/// people in tops of many colours, the colour found is the top's as the photo shows it
/// (lit by the shot's light).
#[test]
fn the_clothing_colour_is_read_below_the_chin() {
    let model = GenericModel::load().unwrap();
    let tex = generic_texture(&model);
    let mut checked = 0;
    for seed in 1..=8u64 {
        let shot = small(CameraShot::random(seed, ShotView::Front), 512);
        let Some(body) = shot.body else {
            continue;
        };
        let (photo, points, _) = photograph_shot(&model, &model.positions, &tex, &shot).unwrap();
        let head = fit(&model, &points, None, &FitOptions::default()).unwrap();
        let found =
            omokage_person::clothing::chest_colour(&model, &head.positions, &photo, &head.front);
        let Some(c) = found else {
            eprintln!("seed {seed}: the photo does not reach the chest");
            continue;
        };
        let d = |a: [u8; 3], b: [u8; 3]| {
            (0..3)
                .map(|k| (a[k] as i32 - b[k] as i32).abs())
                .max()
                .unwrap_or(0)
        };
        eprintln!(
            "seed {seed}: clothing {:?}, found {c:?} ({} apart)",
            body.clothing,
            d(c, body.clothing)
        );
        // lit and shaded, the top's colour moves by a few tens at most
        assert!(
            d(c, body.clothing) <= 40,
            "seed {seed}: clothing {:?}, found {c:?}",
            body.clothing
        );
        checked += 1;
    }
    assert!(checked >= 6, "only {checked} shots reach the chest");
}
