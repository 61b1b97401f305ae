mod common;

use common::{IMAGE, Rng, flipped_triangles, mean_distance_after_similarity, photos, reshape};
use omokage_face_fit::{
    FitError, FitOptions, FittedHead, Method, PointsFile, Rbf, View, default_k, fit,
};
use omokage_generic_model::GenericModel;

fn model() -> GenericModel {
    GenericModel::load().unwrap()
}

#[test]
fn interpolation_reproduces_feature_displacements_exactly() {
    let m = model();
    let mut rng = Rng(7);
    for view in [View::Front, View::Side] {
        let centres: Vec<[f64; 3]> = m
            .feature_points_in(view)
            .map(|f| m.positions[f.vertex as usize].map(|x| x as f64))
            .collect();
        let values: Vec<[f64; 2]> = centres
            .iter()
            .map(|_| [rng.sym() * 0.01, rng.sym() * 0.01])
            .collect();
        let names: Vec<String> = (0..centres.len()).map(|i| i.to_string()).collect();
        let rbf = Rbf::new(
            centres.clone(),
            &values,
            default_k(&m),
            Some(view),
            &names,
            &[],
        )
        .unwrap();
        let worst = centres
            .iter()
            .zip(&values)
            .map(|(c, v)| {
                let e = rbf.eval(*c);
                (e[0] - v[0]).abs().max((e[1] - v[1]).abs())
            })
            .fold(0.0, f64::max);
        println!(
            "{view:?}: {} centres, condition {:.1}, worst residual {worst:.2e} m",
            centres.len(),
            rbf.condition()
        );
        assert!(worst < 1e-9);
    }
    // and through a whole fit: the fitted feature vertices land on the marked points
    let person = reshape(&m.positions, &mut Rng(11));
    let (front, _) = photos(&m, &person);
    let exact = FitOptions {
        method: Method::Rbf,
        ..common::ortho()
    };
    let head = fit(&m, &front, None, &exact).unwrap();
    let (s, t) = (head.front.scale, head.front.translation);
    let mut worst = 0.0f64;
    for f in m.feature_points_in(View::Front) {
        let q = front.points[&f.name];
        let target = [(q[0] - t[0]) / s, -(q[1] - t[1]) / s];
        let p = head.positions[f.vertex as usize];
        worst = worst
            .max((p[0] as f64 - target[0]).abs())
            .max((p[1] as f64 - target[1]).abs());
    }
    println!("front fit: worst feature residual {worst:.2e} m");
    assert!(worst < 1e-6);
}

#[test]
fn the_generic_model_fits_itself() {
    let m = model();
    let (front, side) = photos(&m, &m.positions);
    let head = fit(&m, &front, Some(&side), &common::ortho()).unwrap();
    let worst = head
        .positions
        .iter()
        .zip(&m.positions)
        .flat_map(|(a, b)| (0..3).map(move |k| (a[k] - b[k]).abs()))
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-6, "{worst}");
    assert!(head.front.rms_residual_px < 1e-6 && !head.side.as_ref().unwrap().mirrored);
}

#[test]
fn the_side_photo_takes_its_scale_from_the_shared_heights() {
    // A deeper head (z x 1.12), its side photo taken at 0.9 x the front photo's scale: the
    // side alignment must not normalise the deeper profile back to the generic one.
    let m = model();
    let person: Vec<[f32; 3]> = m
        .positions
        .iter()
        .map(|p| [p[0], p[1], p[2] * 1.12])
        .collect();
    let (front, side) = photos(&m, &person);
    let head = fit(&m, &front, Some(&side), &common::ortho()).unwrap();
    let ratio = head.side.as_ref().unwrap().scale / head.front.scale;
    let generic = mean_distance_after_similarity(&m.positions, &person) * 1e3;
    let fitted = mean_distance_after_similarity(&head.positions, &person) * 1e3;
    println!("side/front scale {ratio:.6}; generic {generic:.2} mm, fitted {fitted:.3} mm");
    assert!((ratio - 0.9).abs() < 1e-6, "{ratio}");
    assert!(fitted < 0.05 * generic, "{fitted} mm vs {generic} mm");
}

#[test]
fn a_side_photo_with_the_head_pitched_is_accepted() {
    let m = model();
    let a = 15f64.to_radians();
    let pitched: Vec<[f32; 3]> = m
        .positions
        .iter()
        .map(|p| {
            let (y, z) = (p[1] as f64, p[2] as f64);
            [
                p[0],
                (a.cos() * y - a.sin() * z) as f32,
                (a.sin() * y + a.cos() * z) as f32,
            ]
        })
        .collect();
    let (front, _) = photos(&m, &m.positions);
    let (_, side) = photos(&m, &pitched);
    assert!(fit(&m, &front, Some(&side), &common::ortho()).is_ok());
}

#[test]
fn a_front_photo_alone_keeps_the_generic_depth() {
    let m = model();
    let person = reshape(&m.positions, &mut Rng(3));
    let (front, _) = photos(&m, &person);
    let head = fit(&m, &front, None, &common::ortho()).unwrap();
    for (a, b) in head.positions.iter().zip(&m.positions) {
        assert_eq!(a[2], b[2]);
    }
    assert!(head.side.is_none());
}

#[test]
fn plausible_fits_flip_no_triangle() {
    let m = model();
    let mut rng = Rng(0x5eed);
    for i in 0..12 {
        let person = reshape(&m.positions, &mut rng);
        let (front, side) = photos(&m, &person);
        let head = fit(&m, &front, Some(&side), &common::ortho()).unwrap();
        let n = flipped_triangles(&m, &head);
        println!(
            "reshape {i}: {n} flipped triangles, front residual {:.1} px, side residual {:.1} px",
            head.front.rms_residual_px,
            head.side.as_ref().unwrap().rms_residual_px
        );
        assert_eq!(n, 0, "reshape {i}");
    }
}

#[test]
fn eyeballs_move_rigidly() {
    // A wider, shorter, deeper head: the skin follows, each eyeball only moves.
    let m = model();
    let person: Vec<[f32; 3]> = m
        .positions
        .iter()
        .map(|p| [p[0] * 1.1, p[1] * 0.93, p[2] * 1.05])
        .collect();
    let (front, side) = photos(&m, &person);
    let head = fit(&m, &front, Some(&side), &common::ortho()).unwrap();
    let mut eye_vertices = std::collections::BTreeSet::new();
    for t in &m.triangles[m.part(omokage_generic_model::Material::Eyes)] {
        eye_vertices.extend(t.iter().copied());
    }
    assert!(eye_vertices.len() > 20);
    for side in [1.0f32, -1.0] {
        let moves: Vec<[f32; 3]> = eye_vertices
            .iter()
            .filter(|&&v| m.positions[v as usize][0] * side > 0.0)
            .map(|&v| {
                let (a, b) = (head.positions[v as usize], m.positions[v as usize]);
                [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
            })
            .collect();
        let first = moves[0];
        let spread = moves
            .iter()
            .flat_map(|d| (0..3).map(move |k| (d[k] - first[k]).abs()))
            .fold(0.0f32, f32::max);
        println!(
            "eye {side}: moved by {:?} m, spread {spread:.1e} m",
            moves[0]
        );
        assert!(spread < 1e-6, "eyeball deformed by {spread} m");
    }
}

#[test]
fn a_left_profile_is_mirrored() {
    let m = model();
    let person = reshape(&m.positions, &mut Rng(5));
    let (front, side) = photos(&m, &person);
    let mut left = side.clone();
    for p in left.points.values_mut() {
        p[0] = IMAGE[0] as f64 - p[0];
    }
    let a = fit(&m, &front, Some(&side), &common::ortho()).unwrap();
    let b = fit(&m, &front, Some(&left), &common::ortho()).unwrap();
    assert!(b.side.as_ref().unwrap().mirrored);
    for (p, q) in a.positions.iter().zip(&b.positions) {
        for k in 0..3 {
            assert!((p[k] - q[k]).abs() < 1e-6);
        }
    }
}

fn err(front: &PointsFile, side: Option<&PointsFile>) -> FitError {
    fit(&model(), front, side, &common::ortho()).unwrap_err()
}

#[test]
fn bad_points_give_clear_errors() {
    let m = model();
    let (front, side) = photos(&m, &m.positions);
    // mirrored front photo: left and right swapped
    let mut mirrored = front.clone();
    for p in mirrored.points.values_mut() {
        p[0] = IMAGE[0] as f64 - p[0];
    }
    let e = err(&mirrored, None);
    println!("{e}");
    assert!(matches!(e, FitError::Contradictory(_)));
    // upside down
    let mut flipped = front.clone();
    for p in flipped.points.values_mut() {
        p[1] = IMAGE[1] as f64 - p[1];
    }
    assert!(matches!(err(&flipped, None), FitError::Contradictory(_)));
    // a point thrown far away (but inside the image): still a plausible layout check
    let mut wild = front.clone();
    wild.points.insert("chin".into(), [1000.0, 20.0]);
    let e = err(&wild, None);
    println!("{e}");
    assert!(matches!(e, FitError::Contradictory(_)));
    // missing, unknown, coincident, outside
    let mut missing = front.clone();
    missing.points.remove("nose_tip");
    assert!(matches!(err(&missing, None), FitError::MissingPoint { .. }));
    let mut unknown = front.clone();
    unknown.points.insert("nose_tipp".into(), [10.0, 10.0]);
    assert!(matches!(err(&unknown, None), FitError::UnknownPoint { .. }));
    let mut same = front.clone();
    let p = same.points["eye_l_inner"];
    same.points.insert("eye_l_outer".into(), [p[0] + 0.1, p[1]]);
    let e = err(&same, None);
    println!("{e}");
    assert!(matches!(e, FitError::Coincident { .. }));
    let mut outside = front.clone();
    outside.points.insert("chin".into(), [512.0, 1500.0]);
    assert!(matches!(err(&outside, None), FitError::OutsideImage { .. }));
    let mut nan = front.clone();
    nan.points.insert("chin".into(), [f64::NAN, 3.0]);
    assert!(matches!(err(&nan, None), FitError::NotFinite { .. }));
    // a side file given as front
    assert!(matches!(err(&side, None), FitError::WrongView { .. }));
    // side photo with the ear in front of the nose
    let mut bad_side = side.clone();
    let t = bad_side.points["tragus"];
    bad_side
        .points
        .insert("tragus".into(), [t[0] + 200.0, t[1]]);
    assert!(matches!(
        err(&front, Some(&bad_side)),
        FitError::Contradictory(_)
    ));
    // front and side photos that disagree: in the side photo the face below the nose is
    // 2.5 x as long as in the front photo
    let mut other = side.clone();
    let nose_y = other.points["nose_tip"][1];
    for p in other.points.values_mut() {
        if p[1] > nose_y {
            p[1] = nose_y + 2.5 * (p[1] - nose_y);
        }
    }
    let e = err(&front, Some(&other));
    println!("{e}");
    assert!(
        matches!(e, FitError::Contradictory(ref s) if s.contains("disagree") && !s.contains("  ")),
        "{e}"
    );
    // K
    for k in [0.0, -1.0, f64::NAN] {
        let e = fit(
            &m,
            &front,
            None,
            &FitOptions {
                k: Some(k),
                ..Default::default()
            },
        )
        .unwrap_err();
        assert!(matches!(e, FitError::BadK(_)));
    }
    // a tiny K makes the system numerically singular: an error, never NaNs
    match fit(
        &m,
        &front,
        None,
        &FitOptions {
            k: Some(1e-9),
            ..Default::default()
        },
    ) {
        Err(FitError::IllConditioned(_) | FitError::Singular) => {}
        Err(e) => panic!("{e}"),
        Ok(h) => assert!(h.positions.iter().flatten().all(|x| x.is_finite())),
    }
}

#[test]
fn coincident_model_points_are_refused() {
    let e = Rbf::new(
        vec![[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
        &[[0.0, 0.0], [1.0, 0.0]],
        40.0,
        None,
        &["a".into(), "b".into()],
        &[],
    )
    .unwrap_err();
    assert!(matches!(e, FitError::CoincidentModelPoints { .. }));
}

/// The largest distance between two heads' vertices, metres.
fn largest_gap(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| {
            (0..3)
                .map(|k| (p[k] as f64 - q[k] as f64).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max)
}

#[test]
fn an_unsure_point_pulls_the_head_less_and_a_sure_one_fully() {
    let m = model();
    let people = common::people(&m);
    let (front, side) = photos(&m, &people[0].positions);
    let fit_with = |nose_dx: f64, confidence: Option<f64>, use_confidence: bool| {
        let mut f = front.clone();
        f.points.get_mut("nose_tip").unwrap()[0] += nose_dx;
        if let Some(c) = confidence {
            for name in f.points.keys() {
                f.confidence.insert(name.clone(), 0.9);
            }
            f.confidence.insert("nose_tip".into(), c);
        }
        let options = FitOptions {
            use_confidence,
            method: Method::Rbf,
            ..common::ortho()
        };
        fit(&m, &f, Some(&side), &options).unwrap().positions
    };
    let plain = fit_with(0.0, None, true);
    // confidences at or above FULL_CONFIDENCE change nothing
    let sure = fit_with(0.0, Some(0.95), true);
    assert!(largest_gap(&plain, &sure) < 1e-6);
    // a nose tip moved by 20 px (1 cm) moves the head by about that much when it is sure...
    let moved_sure = fit_with(20.0, Some(0.95), true);
    let gap = largest_gap(&plain, &moved_sure);
    assert!(gap > 0.007, "{gap}");
    // ... not when it is unsure (NO_CONFIDENCE or less: the generic head's shape there) ...
    let moved_unsure = fit_with(20.0, Some(0.1), true);
    let unsure_gap = largest_gap(&fit_with(0.0, Some(0.1), true), &moved_unsure);
    assert!(unsure_gap < 0.001, "{unsure_gap}");
    // ... unless confidences are not used
    let ignored = largest_gap(&plain, &fit_with(20.0, Some(0.1), false));
    assert!((ignored - gap).abs() < 1e-6, "{ignored} vs {gap}");
    // halfway between the two, half the pull (at the nose tip's vertex)
    let half = fit_with(20.0, Some(0.45), true);
    let v = m.feature_point("nose_tip").unwrap().vertex as usize;
    let (a, b, c) = (plain[v][0], half[v][0], moved_sure[v][0]);
    let share = (b - a) / (c - a);
    assert!((share - 0.5).abs() < 0.1, "{share}");
}

/// The feature vertices' largest distance from their marked positions (front photo), metres.
fn worst_front_residual(m: &GenericModel, front: &PointsFile, head: &FittedHead) -> f64 {
    let (s, t) = (head.front.scale, head.front.translation);
    m.feature_points_in(View::Front)
        .map(|f| {
            let q = front.points[&f.name];
            let p = head.positions[f.vertex as usize];
            (p[0] as f64 - (q[0] - t[0]) / s)
                .abs()
                .max((p[1] as f64 + (q[1] - t[1]) / s).abs())
        })
        .fold(0.0, f64::max)
}

#[test]
fn smoothing_follows_what_the_points_agree_on_and_damps_a_lone_outlier() {
    let m = model();
    let person = reshape(&m.positions, &mut Rng(11));
    let (front, _) = photos(&m, &person);
    let with = |method: Method, f: &PointsFile| {
        fit(
            &m,
            f,
            None,
            &FitOptions {
                method,
                ..common::ortho()
            },
        )
        .unwrap()
    };
    // the smoothed field no longer passes exactly through the points, but close by
    let smooth = with(Method::Smooth, &front);
    let off = worst_front_residual(&m, &front, &smooth);
    println!("smoothed: worst feature residual {:.2} mm", 1e3 * off);
    assert!(off > 1e-5 && off < 0.004, "{off}");
    // and less smoothing comes closer
    let light = worst_front_residual(&m, &front, &with(Method::SmoothWith(0.01), &front));
    assert!(light < off / 5.0, "{light} vs {off}");
    // one point clicked 1 cm off: the exact fit follows it fully, the smoothed one in part
    let mut moved = front.clone();
    moved.points.get_mut("nose_tip").unwrap()[0] += 20.0;
    let v = m.feature_point("nose_tip").unwrap().vertex as usize;
    let pull = |method: Method| {
        (with(method, &moved).positions[v][0] - with(method, &front).positions[v][0]) as f64
    };
    let (exact, smoothed) = (pull(Method::Rbf), pull(Method::Smooth));
    println!(
        "nose tip 1 cm off: exact fit moves it {:.1} mm, smoothed {:.1} mm",
        1e3 * exact,
        1e3 * smoothed
    );
    assert!(exact > 0.009 && smoothed < 0.7 * exact && smoothed > 0.1 * exact);
    // bad values are refused
    for l in [-1.0, f64::NAN, f64::INFINITY] {
        let e = fit(
            &m,
            &front,
            None,
            &FitOptions {
                method: Method::SmoothWith(l),
                ..common::ortho()
            },
        )
        .unwrap_err();
        assert!(matches!(e, FitError::BadSmoothing(_)), "{e}");
    }
}

/// A side photo's outline of `positions` as the weak-perspective photo of `side` shows it:
/// the skin's triangles filled into the photo's pixels, the centre of every filled pixel
/// with an empty 4-neighbour (pixels).
fn side_outline(m: &GenericModel, positions: &[[f32; 3]], side: &PointsFile) -> Vec<[f64; 2]> {
    // the photo's alignment, from two of its points: pixel = s (z, -y) + t
    let (a, b) = ("nose_tip", "back_of_head");
    let (pa, pb) = (side.points[a], side.points[b]);
    let at = |n: &str| positions[m.feature_point(n).unwrap().vertex as usize].map(f64::from);
    let (qa, qb) = (at(a), at(b));
    let s = (pa[0] - pb[0]) / (qa[2] - qb[2]);
    let t = [pa[0] - s * qa[2], pa[1] + s * qa[1]];
    let (w, h) = (IMAGE[0] as usize, IMAGE[1] as usize);
    let mut filled = vec![false; w * h];
    let skin = m.part(omokage_generic_model::Material::Skin);
    for tri in &m.triangles[skin] {
        let q: Vec<[f64; 2]> = tri
            .iter()
            .map(|&v| {
                let p = positions[v as usize].map(f64::from);
                [s * p[2] + t[0], -s * p[1] + t[1]]
            })
            .collect();
        let lo = [
            q.iter().map(|p| p[0]).fold(f64::MAX, f64::min),
            q.iter().map(|p| p[1]).fold(f64::MAX, f64::min),
        ];
        let hi = [
            q.iter().map(|p| p[0]).fold(f64::MIN, f64::max),
            q.iter().map(|p| p[1]).fold(f64::MIN, f64::max),
        ];
        let side_of = |a: [f64; 2], b: [f64; 2], p: [f64; 2]| {
            (b[0] - a[0]) * (p[1] - a[1]) - (p[0] - a[0]) * (b[1] - a[1])
        };
        for y in (lo[1].floor().max(0.0) as usize)..=(hi[1].ceil() as usize).min(h - 1) {
            for x in (lo[0].floor().max(0.0) as usize)..=(hi[0].ceil() as usize).min(w - 1) {
                let p = [x as f64 + 0.5, y as f64 + 0.5];
                let e = [
                    side_of(q[0], q[1], p),
                    side_of(q[1], q[2], p),
                    side_of(q[2], q[0], p),
                ];
                if e.iter().all(|&x| x >= 0.0) || e.iter().all(|&x| x <= 0.0) {
                    filled[y * w + x] = true;
                }
            }
        }
    }
    let mut out = Vec::new();
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let f = |x: usize, y: usize| filled[y * w + x];
            if f(x, y) && !(f(x - 1, y) && f(x + 1, y) && f(x, y - 1) && f(x, y + 1)) {
                out.push([x as f64 + 0.5, y as f64 + 0.5]);
            }
        }
    }
    out
}

#[test]
fn a_side_outline_brings_the_profile_onto_it() {
    let m = model();
    let contour = omokage_face_fit::outline::profile_contour(&m);
    let people = common::people(&m);
    let (mut without, mut with) = (0.0, 0.0);
    for p in people.iter().take(6) {
        let (front, side) = photos(&m, &p.positions);
        let outline = side_outline(&m, &p.positions, &side);
        let outlined = PointsFile {
            outline: outline.clone(),
            ..side.clone()
        };
        // the contour's mean distance from the true outline in the photo, pixels
        let smooth = FitOptions {
            method: Method::Smooth,
            ..common::ortho()
        };
        let off = |s: &PointsFile| {
            let head = fit(&m, &front, Some(s), &smooth).unwrap();
            assert_eq!(flipped_triangles(&m, &head), 0, "{}", p.name);
            let side_fit = head.side.as_ref().unwrap();
            let (sc, t) = (side_fit.scale, side_fit.translation);
            contour
                .iter()
                .map(|&v| {
                    let q = head.positions[v as usize].map(f64::from);
                    let px = [sc * q[2] + t[0], -sc * q[1] + t[1]];
                    outline
                        .iter()
                        .map(|o| (o[0] - px[0]).hypot(o[1] - px[1]))
                        .fold(f64::INFINITY, f64::min)
                })
                .sum::<f64>()
                / contour.len() as f64
        };
        let (a, b) = (off(&side), off(&outlined));
        println!(
            "{:>14}: the profile contour {a:.2} px from the outline without it, {b:.2} px with",
            p.name
        );
        without += a;
        with += b;
    }
    println!(
        "mean: {:.2} px without, {:.2} px with",
        without / 6.0,
        with / 6.0
    );
    // the paper's exact interpolation leaves the outline alone
    let (front, side) = photos(&m, &people[0].positions);
    let outlined = PointsFile {
        outline: side_outline(&m, &people[0].positions, &side),
        ..side.clone()
    };
    let exact = |s: &PointsFile| {
        fit(&m, &front, Some(s), &common::ortho())
            .unwrap()
            .positions
    };
    assert_eq!(exact(&side), exact(&outlined));
    // measured: 1.64 px without, 1.20 px with (smoothed: the outline is met as far as its
    // neighbours agree; the outline's own pixel grid is ~0.4 px)
    assert!(with < 0.8 * without, "{with} vs {without}");
}
