//! Face fidelity from photos as people take them (issue 12): the synthetic people of
//! `crates/face-fit/tests/fixtures/people.bin` photographed by
//! [`photograph_shot`] at 0.6, 1.0 and 1.5 m (perspective, the head turned up to 5 degrees
//! in each photo, a real-looking background), one front and one side shot each, with the
//! exact feature points (every point's vertex projected, as a careful person marks them)
//! and with the same points moved by up to +-3 px of click noise (at 1024 px).
//!
//! Per person and distance: the face region's mean and median vertex distance to the true
//! head after the best similarity (rotation, uniform scale, translation) for the generic
//! head, today's fit (weak perspective, [`Projection::Orthographic`]) and the camera fit
//! ([`Projection::Perspective`]). The table is printed; what is asserted is what the camera
//! fit reaches today (regression bars), not the target, which is reported.
//!
//! The face region: skin vertices in front of the ears (1 cm ahead of the tragus) from
//! 1 cm under the chin to 4 cm over the brows.

use omokage_face_fit::FittedHead;
use omokage_face_fit::{FitOptions, Method, PointsFile, Projection, fit};
use omokage_generic_model::{GenericModel, Material, Variant};
use omokage_person::synthetic::{CameraShot, ShotView, photograph_shot};

/// Long side of every shot, pixels (the points are exact floats; the size only sets the
/// scale of the click noise, given for 1024 px).
const LONG_SIDE_PX: u32 = 512;
/// Click noise at 1024 px, pixels (uniform, each axis).
const CLICK_NOISE_PX: f64 = 3.0;
/// The camera distances, metres.
const DISTANCES_M: [f32; 3] = [0.6, 1.0, 1.5];

/// The fits compared per person and distance (indices into a row): the paper's weak
/// perspective with the paper's exact RBF, the camera per photo with the exact RBF, the
/// camera with the shape space and the smoothed RBF (the default), the same with the true
/// and with a 2x crop's focal length;
/// then with click noise: the first three again.
const RUNS: usize = 14;
const ORTHO: usize = 0;
const RBF: usize = 1;
const SMOOTH: usize = 2;
const FOCAL: usize = 3;
const CROP: usize = 4;
const ORTHO_N: usize = 5;
const RBF_N: usize = 6;
const SMOOTH_N: usize = 7;
/// The smoothed camera fit with the side photo's exact outline, without and with noise.
const OUTLINE: usize = 8;
const OUTLINE_N: usize = 9;
/// The same with the front photo's exact face outline too (temples, cheeks, jaw: see
/// `ShotTruth::face_outline_px`), without and with noise.
const FACE: usize = 10;
const FACE_N: usize = 11;
/// The smoothed camera fit without the shape space (the default fit before it), without
/// and with noise.
const PLAIN: usize = 12;
const PLAIN_N: usize = 13;

/// The 20 MakeHuman people, and 8 heads made outside that generator: the generic head
/// stretched or squeezed 4-8 % per axis about the nose tip's height, plus three smooth
/// bumps of up to 4 mm (Gaussian, 3-6 cm wide) at random places. The last 4 were added
/// after face fit's shape-space gate was chosen (on the others) and never used to choose
/// anything: [`HELD_OUT`].
fn people(model: &GenericModel) -> Vec<Variant> {
    let mut out = model
        .read_variants(include_bytes!("../../face-fit/tests/fixtures/people.bin"))
        .expect("the people fixture matches the generic head");
    let mut state = 0x5EED_u64;
    let mut next = || {
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f32 / (1u64 << 53) as f32
    };
    let nose = model.positions[model.feature_point("nose_tip").unwrap().vertex as usize];
    for k in 0..OUTSIDE {
        let scale: [f32; 3] = std::array::from_fn(|_| {
            1.0 + (0.04 + 0.04 * next()) * if next() < 0.5 { -1.0 } else { 1.0 }
        });
        let bumps: Vec<([f32; 3], f32, f32)> = (0..3)
            .map(|_| {
                let v = model.positions
                    [(next() * model.positions.len() as f32) as usize % model.positions.len()];
                (v, 0.03 + 0.03 * next(), 0.004 * (2.0 * next() - 1.0))
            })
            .collect();
        let positions = model
            .positions
            .iter()
            .map(|p| {
                let mut q: [f32; 3] = std::array::from_fn(|i| {
                    let c = if i == 1 { nose[1] } else { 0.0 };
                    c + (p[i] - c) * scale[i]
                });
                let len = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt().max(1e-6);
                for (c, width, height) in &bumps {
                    let d2: f32 = (0..3).map(|i| (p[i] - c[i]).powi(2)).sum();
                    let h = height * (-d2 / (2.0 * width * width)).exp();
                    for i in 0..3 {
                        q[i] += h * p[i] / len;
                    }
                }
                q
            })
            .collect();
        out.push(Variant {
            name: format!("outside_{}", k + 1),
            positions,
        });
    }
    out
}

/// The heads made outside MakeHuman (the last of [`people`]).
const OUTSIDE: usize = 8;
/// The last of those, held out from every choice of the fit's constants.
const HELD_OUT: usize = 4;

/// The face region's vertices (see the module documentation).
fn face_region(model: &GenericModel) -> Vec<usize> {
    let at = |n: &str| model.positions[model.feature_point(n).unwrap().vertex as usize];
    let (tragus, chin, brow) = (at("tragus"), at("chin"), at("brow_l_top"));
    let mut skin = vec![false; model.positions.len()];
    for t in &model.triangles[model.part(Material::Skin)] {
        for &v in t {
            skin[v as usize] = true;
        }
    }
    (0..model.positions.len())
        .filter(|&v| {
            let p = model.positions[v];
            skin[v] && p[2] > tragus[2] + 0.01 && p[1] > chin[1] - 0.01 && p[1] < brow[1] + 0.04
        })
        .collect()
}

/// Rotation (as a unit quaternion) that best turns the centred `a` onto the centred `b`
/// (Horn's method: the top eigenvector of a 4 x 4 symmetric matrix, by Jacobi sweeps).
fn best_rotation(a: &[[f64; 3]], b: &[[f64; 3]]) -> [[f64; 3]; 3] {
    let mut s = [[0.0; 3]; 3];
    for (p, q) in a.iter().zip(b) {
        for i in 0..3 {
            for j in 0..3 {
                s[i][j] += p[i] * q[j];
            }
        }
    }
    let [[sxx, sxy, sxz], [syx, syy, syz], [szx, szy, szz]] = s;
    let mut n = [
        [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
        [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
        [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
        [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
    ];
    let mut v = [[0.0; 4]; 4];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _ in 0..50 {
        for p in 0..4 {
            for q in p + 1..4 {
                if n[p][q].abs() < 1e-18 {
                    continue;
                }
                let theta = (n[q][q] - n[p][p]) / (2.0 * n[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for row in n.iter_mut() {
                    let (a, b) = (row[p], row[q]);
                    row[p] = c * a - s * b;
                    row[q] = s * a + c * b;
                }
                let (rp, rq) = (n[p], n[q]);
                for k in 0..4 {
                    n[p][k] = c * rp[k] - s * rq[k];
                    n[q][k] = s * rp[k] + c * rq[k];
                }
                for row in v.iter_mut() {
                    let (a, b) = (row[p], row[q]);
                    row[p] = c * a - s * b;
                    row[q] = s * a + c * b;
                }
            }
        }
    }
    let top = (0..4).max_by(|&i, &j| n[i][i].total_cmp(&n[j][j])).unwrap();
    let [w, x, y, z] = [v[0][top], v[1][top], v[2][top], v[3][top]];
    [
        [
            w * w + x * x - y * y - z * z,
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            w * w - x * x + y * y - z * z,
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            w * w - x * x - y * y + z * z,
        ],
    ]
}

/// Mean and median distance (metres) between `a` and `b` over `region` after the best
/// similarity of `a` onto `b` (rotation, uniform scale, translation) over that region.
fn face_distance(a: &[[f32; 3]], b: &[[f32; 3]], region: &[usize]) -> (f64, f64) {
    let n = region.len() as f64;
    let pa: Vec<[f64; 3]> = region.iter().map(|&v| a[v].map(f64::from)).collect();
    let pb: Vec<[f64; 3]> = region.iter().map(|&v| b[v].map(f64::from)).collect();
    let mean = |p: &[[f64; 3]]| -> [f64; 3] {
        std::array::from_fn(|k| p.iter().map(|x| x[k]).sum::<f64>() / n)
    };
    let (ma, mb) = (mean(&pa), mean(&pb));
    let ca: Vec<[f64; 3]> = pa
        .iter()
        .map(|p| std::array::from_fn(|k| p[k] - ma[k]))
        .collect();
    let cb: Vec<[f64; 3]> = pb
        .iter()
        .map(|p| std::array::from_fn(|k| p[k] - mb[k]))
        .collect();
    let r = best_rotation(&ca, &cb);
    let ra: Vec<[f64; 3]> = ca
        .iter()
        .map(|p| std::array::from_fn(|i| (0..3).map(|k| r[i][k] * p[k]).sum()))
        .collect();
    let (mut num, mut den) = (0.0, 0.0);
    for (p, q) in ra.iter().zip(&cb) {
        for k in 0..3 {
            num += p[k] * q[k];
            den += p[k] * p[k];
        }
    }
    let s = num / den;
    let mut d: Vec<f64> = ra
        .iter()
        .zip(&cb)
        .map(|(p, q)| {
            (0..3)
                .map(|k| (s * p[k] - q[k]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    let mean_d = d.iter().sum::<f64>() / n;
    d.sort_by(f64::total_cmp);
    (mean_d, d[d.len() / 2])
}

/// Triangles of `head` turned over against the generic one's, neutral and in each mouth
/// shape at full weight (face-fit's own count: a triangle that a generic shape collapses
/// itself does not count).
fn flipped_triangles(model: &GenericModel, head: &FittedHead) -> usize {
    omokage_face_fit::turned_triangles(model, head)
}

/// The exact points of a shot of `positions` taken from `distance` metres, the head framed
/// at about 45 % of the image height whatever the distance (a zoom or a crop), and the
/// shot's focal length, pixels.
fn shot_points(
    model: &GenericModel,
    positions: &[[f32; 3]],
    seed: u64,
    view: ShotView,
    distance: f32,
) -> (PointsFile, f64, Vec<[f64; 2]>) {
    let mut shot = CameraShot::random(seed, view);
    let (w, h) = if shot.width >= shot.height {
        (LONG_SIDE_PX, LONG_SIDE_PX * shot.height / shot.width)
    } else {
        (LONG_SIDE_PX * shot.width / shot.height, LONG_SIDE_PX)
    };
    shot = shot.with_size(w, h);
    shot.distance_m = distance;
    let diagonal = (w as f32).hypot(h as f32);
    let focal_px = 0.45 * h as f32 * distance / 0.23;
    shot.focal_35mm = focal_px / diagonal * 43.266_615;
    shot.head_centre = [0.5, 0.45];
    let tex = omokage_person::generic_texture(model).unwrap();
    let (_, points, truth) = photograph_shot(model, positions, &tex, &shot)
        .unwrap_or_else(|e| panic!("shot {seed} {view:?} at {distance} m: {e}"));
    let outline = match view {
        ShotView::Front => truth.face_outline_px(model, positions),
        _ => truth.outline_px(),
    };
    (points, truth.focal_px, outline)
}

/// The points moved by uniform noise of `amplitude` pixels (each axis), deterministically.
fn with_noise(points: &PointsFile, amplitude: f64, seed: u64) -> PointsFile {
    let mut out = points.clone();
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = || {
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let [w, h] = out.image_size.map(f64::from);
    for p in out.points.values_mut() {
        p[0] = (p[0] + amplitude * next()).clamp(0.0, w);
        p[1] = (p[1] + amplitude * next()).clamp(0.0, h);
    }
    out
}

#[test]
fn the_camera_fit_undoes_perspective_and_a_turned_head() {
    let model = GenericModel::load().unwrap();
    let people = people(&model);
    let region = face_region(&model);
    assert!(
        region.len() > 300,
        "face region of {} vertices",
        region.len()
    );
    let ortho = FitOptions {
        projection: Projection::Orthographic,
        method: Method::Rbf,
        ..FitOptions::default()
    };
    let rbf = FitOptions {
        method: Method::Rbf,
        ..FitOptions::default()
    };
    let smooth = FitOptions::default();
    let plain = FitOptions {
        shape_space: false,
        ..FitOptions::default()
    };
    let noise = CLICK_NOISE_PX * LONG_SIDE_PX as f64 / 1024.0;
    let mut table = String::new();
    use std::fmt::Write as _;
    writeln!(
        table,
        "face region, mean / median mm after the best similarity ({} vertices); \
         exact points | +-{CLICK_NOISE_PX} px click noise",
        region.len()
    )
    .unwrap();
    writeln!(
        table,
        "{:>14} {:>5} {:>11} {:>11} {:>11} {:>11} {:>11} {:>11} | {:>11} {:>11} {:>11} | {:>11} {:>11} {:>11} {:>11} | {:>11} {:>11}",
        "person",
        "m",
        "generic",
        "ortho rbf",
        "camera rbf",
        "cam smooth",
        "+focal",
        "+crop 2x",
        "ortho rbf",
        "camera rbf",
        "cam smooth",
        "+outline",
        "noise+outl",
        "+face",
        "noise+face",
        "no space",
        "noise+nosp"
    )
    .unwrap();
    // lower than generic (%), per distance, by Run
    let mut gains: Vec<[Vec<f64>; RUNS]> = (0..3).map(|_| Default::default()).collect();
    let mut worse_than_today = Vec::new();
    let mut worse_than_plain = Vec::new();
    let mut flips = Vec::new();
    for (i, person) in people.iter().enumerate() {
        let seed = 4000 + i as u64;
        let generic = face_distance(&model.positions, &person.positions, &region);
        for (d, &distance) in DISTANCES_M.iter().enumerate() {
            let side_view = if i % 2 == 0 {
                ShotView::SideRight
            } else {
                ShotView::SideLeft
            };
            let (front, front_focal, front_outline) =
                shot_points(&model, &person.positions, seed, ShotView::Front, distance);
            let (side, side_focal, side_outline) =
                shot_points(&model, &person.positions, seed, side_view, distance);
            let outlined = |p: &PointsFile| PointsFile {
                outline: side_outline.clone(),
                ..p.clone()
            };
            let faced = |p: &PointsFile| PointsFile {
                outline: front_outline.clone(),
                ..p.clone()
            };
            let focal = |p: &PointsFile, f: f64| PointsFile {
                focal_px: Some(f),
                ..p.clone()
            };
            let mut run = |f: &PointsFile, s: &PointsFile, o: &FitOptions| {
                let head = fit(&model, f, Some(s), o)
                    .unwrap_or_else(|e| panic!("{} at {distance} m: {e}", person.name));
                let flipped = flipped_triangles(&model, &head);
                if flipped > 0 {
                    flips.push(format!(
                        "{} at {distance} m ({:?}, {:?}): {flipped}",
                        person.name, o.projection, o.method
                    ));
                }
                face_distance(&head.positions, &person.positions, &region)
            };
            let (nf, ns) = (
                with_noise(&front, noise, seed * 7 + d as u64),
                with_noise(&side, noise, seed * 11 + d as u64),
            );
            let mut r = [(0.0, 0.0); RUNS];
            r[ORTHO] = run(&front, &side, &ortho);
            r[RBF] = run(&front, &side, &rbf);
            r[SMOOTH] = run(&front, &side, &smooth);
            r[FOCAL] = run(
                &focal(&front, front_focal),
                &focal(&side, side_focal),
                &smooth,
            );
            r[CROP] = run(
                &focal(&front, front_focal / 2.0),
                &focal(&side, side_focal / 2.0),
                &smooth,
            );
            r[ORTHO_N] = run(&nf, &ns, &ortho);
            r[RBF_N] = run(&nf, &ns, &rbf);
            r[SMOOTH_N] = run(&nf, &ns, &smooth);
            r[OUTLINE] = run(&front, &outlined(&side), &smooth);
            r[OUTLINE_N] = run(&nf, &outlined(&ns), &smooth);
            r[FACE] = run(&faced(&front), &outlined(&side), &smooth);
            r[FACE_N] = run(&faced(&nf), &outlined(&ns), &smooth);
            r[PLAIN] = run(&front, &side, &plain);
            r[PLAIN_N] = run(&nf, &ns, &plain);
            let mm = |x: (f64, f64)| format!("{:.2}/{:.2}", 1e3 * x.0, 1e3 * x.1);
            writeln!(
                table,
                "{:>14} {distance:>5.1} {:>11} {}",
                person.name,
                mm(generic),
                r.iter()
                    .enumerate()
                    .map(|(k, &x)| {
                        let bar = if k == ORTHO_N || k == OUTLINE || k == PLAIN {
                            "| "
                        } else {
                            ""
                        };
                        format!("{bar}{:>11}", mm(x))
                    })
                    .collect::<Vec<_>>()
                    .join(" ")
            )
            .unwrap();
            for (g, x) in gains[d].iter_mut().zip(r) {
                g.push(100.0 * (1.0 - x.0 / generic.0));
            }
            if r[SMOOTH].0 >= r[ORTHO].0 {
                worse_than_today.push(format!("{} at {distance} m", person.name));
            }
            if r[SMOOTH].0 >= r[PLAIN].0 {
                worse_than_plain.push(format!(
                    "{} at {distance} m ({:.2} / {:.2} mm)",
                    person.name,
                    1e3 * r[SMOOTH].0,
                    1e3 * r[PLAIN].0
                ));
            }
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    let outside = people.len() - OUTSIDE;
    let held_out = people.len() - HELD_OUT;
    for (d, g) in gains.iter().enumerate() {
        let count = |k: usize| g[k].iter().filter(|&&x| x >= 50.0).count();
        writeln!(
            table,
            "at {} m, lower than the generic head, mean (worst; how many of {} at least 50 %): \
             ortho rbf {:.0} % ({:.0} %), camera rbf {:.0} % ({:.0} %; {}), camera smooth \
             {:.0} % ({:.0} %; {}); the 8 heads outside MakeHuman: camera rbf {:.0} %, camera \
             smooth {:.0} %; camera smooth with the focal length {:.0} % (a 2x crop's {:.0} %); \
             with click noise: ortho rbf {:.0} %, camera rbf {:.0} %, camera smooth {:.0} %; \
             with the side photo's outline {:.0} % ({:.0} %; {}), with click noise {:.0} %, the 8 \
             outside MakeHuman {:.0} %; with the front photo's face outline too {:.0} % ({:.0} %; \
             {}), with click noise {:.0} %, the 8 outside MakeHuman {:.0} %; without the shape \
             space {:.0} % ({:.0} %; {}), with click noise {:.0} %, the 8 outside MakeHuman \
             {:.0} %; the 4 held out (outside MakeHuman too): camera smooth {:.0} % (with click \
             noise {:.0} %), without the shape space {:.0} % ({:.0} %)",
            DISTANCES_M[d],
            g[0].len(),
            mean(&g[ORTHO]),
            min(&g[ORTHO]),
            mean(&g[RBF]),
            min(&g[RBF]),
            count(RBF),
            mean(&g[SMOOTH]),
            min(&g[SMOOTH]),
            count(SMOOTH),
            mean(&g[RBF][outside..]),
            mean(&g[SMOOTH][outside..]),
            mean(&g[FOCAL]),
            mean(&g[CROP]),
            mean(&g[ORTHO_N]),
            mean(&g[RBF_N]),
            mean(&g[SMOOTH_N]),
            mean(&g[OUTLINE]),
            min(&g[OUTLINE]),
            count(OUTLINE),
            mean(&g[OUTLINE_N]),
            mean(&g[OUTLINE][outside..]),
            mean(&g[FACE]),
            min(&g[FACE]),
            count(FACE),
            mean(&g[FACE_N]),
            mean(&g[FACE][outside..]),
            mean(&g[PLAIN]),
            min(&g[PLAIN]),
            count(PLAIN),
            mean(&g[PLAIN_N]),
            mean(&g[PLAIN][outside..]),
            mean(&g[SMOOTH][held_out..]),
            mean(&g[SMOOTH_N][held_out..]),
            mean(&g[PLAIN][held_out..]),
            mean(&g[PLAIN_N][held_out..]),
        )
        .unwrap();
    }
    writeln!(
        table,
        "camera smooth fit not better than the paper's (ortho rbf): {} of {} ({:?}); not \
         better than without the shape space: {} ({:?}); flipped triangles: {} fits ({:?})",
        worse_than_today.len(),
        people.len() * DISTANCES_M.len(),
        worse_than_today,
        worse_than_plain.len(),
        worse_than_plain,
        flips.len(),
        flips.iter().take(4).collect::<Vec<_>>()
    )
    .unwrap();
    println!("{table}");
    assert!(flips.is_empty(), "flipped triangles");
    assert!(
        worse_than_today.len() <= 1,
        "not better than the paper's fit: {worse_than_today:?}"
    );
    // A focal length (from EXIF) does little harm when it is right or a cropped photo's
    // (half the true one): measured with the smoothed fit 23 / 25 / 25 % and 22 / 22 / 22 %
    // against 24 / 25 / 24 % without.
    for (d, g) in gains.iter().enumerate() {
        assert!(
            mean(&g[FOCAL]) > mean(&g[SMOOTH]) - 3.0 && mean(&g[CROP]) > mean(&g[SMOOTH]) - 10.0,
            "at {} m: the fit gains {:.0} %, with the focal length {:.0} %, with a 2x \
             crop's {:.0} %",
            DISTANCES_M[d],
            mean(&g[SMOOTH]),
            mean(&g[FOCAL]),
            mean(&g[CROP])
        );
    }
    // Regression bars: what the fits reach now (see the table), not the target of
    // 50 % for every person, which is reported above. The camera fit with the exact RBF:
    // 14 / 23 / 21 % (the paper's weak perspective -113 / -57 / -33 %); smoothed 24 / 25 /
    // 24 %, and with click noise 13 / 19 / 17 % against -12 / 0 / -6 % exact.
    for (d, g) in gains.iter().enumerate() {
        assert!(
            mean(&g[RBF]) > mean(&g[ORTHO]) + 40.0 && mean(&g[RBF]) > 0.0,
            "at {} m the camera fit gains {:.0} % on average, the paper's {:.0} %",
            DISTANCES_M[d],
            mean(&g[RBF]),
            mean(&g[ORTHO])
        );
        assert!(
            mean(&g[SMOOTH]) > mean(&g[RBF]) && mean(&g[SMOOTH_N]) > mean(&g[RBF_N]) + 10.0,
            "at {} m the smoothed fit gains {:.0} % ({:.0} % with click noise), the exact one \
             {:.0} % ({:.0} %)",
            DISTANCES_M[d],
            mean(&g[SMOOTH]),
            mean(&g[SMOOTH_N]),
            mean(&g[RBF]),
            mean(&g[RBF_N])
        );
        // The side camera's magnification held to the front camera's heights of the shared
        // points (face fit's `camera::SHARED_HEIGHT_WEIGHT`): 62 / 62 / 60 %, with click
        // noise 40 / 43 / 41 %; with the side scale fixed from the pixel heights, as before,
        // 44 / 50 / 49 % and 33 / 38 / 37 %.
        assert!(
            mean(&g[SMOOTH]) > 55.0 && mean(&g[SMOOTH_N]) > 36.0,
            "at {} m the fit gains {:.0} % ({:.0} % with click noise)",
            DISTANCES_M[d],
            mean(&g[SMOOTH]),
            mean(&g[SMOOTH_N])
        );
        // The shape space: 62 / 62 / 60 % against 33 / 34 / 34 % without (with click noise
        // 40 / 43 / 41 % against 21 / 24 / 23 %); the 8 heads made outside MakeHuman as good
        // with it as without (68 / 68 / 68 % against 67 %), the 4 held out 61 / 62 / 62 %
        // against 59 / 60 / 60 %.
        assert!(
            mean(&g[SMOOTH]) > mean(&g[PLAIN]) + 20.0
                && mean(&g[SMOOTH_N]) > mean(&g[PLAIN_N]) + 12.0
                && mean(&g[SMOOTH][outside..]) > mean(&g[PLAIN][outside..]) - 2.0
                && mean(&g[SMOOTH][held_out..]) > mean(&g[PLAIN][held_out..]) - 2.0,
            "at {} m the fit gains {:.0} % with the shape space ({:.0} % with click noise, {:.0} \
             % on the heads outside MakeHuman), {:.0} % without ({:.0} %, {:.0} %)",
            DISTANCES_M[d],
            mean(&g[SMOOTH]),
            mean(&g[SMOOTH_N]),
            mean(&g[SMOOTH][outside..]),
            mean(&g[PLAIN]),
            mean(&g[PLAIN_N]),
            mean(&g[PLAIN][outside..])
        );
        // The outlines add little once the points are exact: with the shape space, side
        // 62 / 62 / 60 %, and the front's face outline too 62 / 62 / 59 % (with click noise
        // 42 / 44 / 42 %).
        assert!(
            mean(&g[OUTLINE]) > mean(&g[SMOOTH]) - 0.5
                && mean(&g[FACE]) > mean(&g[OUTLINE]) - 0.5
                && mean(&g[FACE_N]) > mean(&g[SMOOTH_N]) - 0.5,
            "at {} m with the outlines the fit gains {:.0} % (side) and {:.0} % (and front; \
             {:.0} % with click noise), without {:.0} % ({:.0} %)",
            DISTANCES_M[d],
            mean(&g[OUTLINE]),
            mean(&g[FACE]),
            mean(&g[FACE_N]),
            mean(&g[SMOOTH]),
            mean(&g[SMOOTH_N])
        );
    }
}

#[test]
fn photos_from_different_distances_and_zooms_make_one_head() {
    // The front photo from 0.6 m and the side one from 1.5 m, each framed by its own zoom (the
    // head 45 % of the image height in both): the side photo's scale comes from the heights
    // the two share, each camera is solved on its own, and the head is as good as from two
    // photos taken at one distance. Measured on 8 of the people: 54 % against 58 % lower
    // than the generic head on average (34 % and 37 % before the shape space), within a few
    // points for all but `muscular` (within 0.35 mm of the generic head, where any difference
    // is a large percentage).
    let model = GenericModel::load().unwrap();
    let people = people(&model);
    let region = face_region(&model);
    let persp = FitOptions::default();
    let mut mixed = Vec::new();
    let mut same = Vec::new();
    for (i, person) in people.iter().enumerate().step_by(3) {
        let seed = 4000 + i as u64;
        let generic = face_distance(&model.positions, &person.positions, &region).0;
        let side_view = if i % 2 == 0 {
            ShotView::SideRight
        } else {
            ShotView::SideLeft
        };
        let lower = |front_m: f32, side_m: f32| {
            let (f, ..) = shot_points(&model, &person.positions, seed, ShotView::Front, front_m);
            let (s, ..) = shot_points(&model, &person.positions, seed, side_view, side_m);
            let head = fit(&model, &f, Some(&s), &persp)
                .unwrap_or_else(|e| panic!("{} at {front_m} / {side_m} m: {e}", person.name));
            assert_eq!(flipped_triangles(&model, &head), 0, "{}", person.name);
            100.0 * (1.0 - face_distance(&head.positions, &person.positions, &region).0 / generic)
        };
        let (m, s) = (lower(0.6, 1.5), lower(1.0, 1.0));
        println!(
            "{:>14}: front 0.6 m + side 1.5 m {m:.0} %, both 1.0 m {s:.0} % lower than the generic head",
            person.name
        );
        mixed.push(m);
        same.push(s);
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    println!(
        "mean: mixed distances {:.0} %, one distance {:.0} %",
        mean(&mixed),
        mean(&same)
    );
    assert!(
        mean(&mixed) > mean(&same) - MIXED_MARGIN_PCT && mean(&mixed) > 0.0,
        "mixed distances {:.0} %, one distance {:.0} %",
        mean(&mixed),
        mean(&same)
    );
}

/// How much worse (percentage points of the gain over the generic head) a fit from photos
/// taken at different distances may be than one from photos taken at one distance.
const MIXED_MARGIN_PCT: f64 = 10.0;
