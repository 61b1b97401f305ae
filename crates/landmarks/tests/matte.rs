//! The person matte: how much of a photo's background still reaches the texture when each
//! photo carries its matte, against the fit's outline alone (the person crate's
//! `texture_photos` test measures that one).
//!
//! Each synthetic person is photographed twice, everything the same but the background
//! (another seed: other walls, furniture, colours), fitted once from the exact points and
//! textured from each pair; whatever differs between the two textures came from the
//! background.

mod common;

use omokage_face_fit::PointsFile;
use omokage_generic_model::GenericModel;
use omokage_person::Photo;
use omokage_person::synthetic::{CameraShot, ShotView, photograph_shot, texture_of};

/// Texels whose colour differs by more than this (sRGB levels, largest channel) between
/// the two backgrounds count as leaked.
const LEAK_LEVELS: u8 = 8;

/// The front and right-profile photos of seed `seed` (long side 800 px) in front of the
/// background of `background_seed`, each with its matte, and their exact points.
fn shots(model: &GenericModel, seed: u64, background_seed: u64) -> Vec<(Photo, PointsFile)> {
    let tex = omokage_person::generic_texture(model).unwrap();
    let models = common::models().unwrap();
    [ShotView::Front, ShotView::SideRight]
        .into_iter()
        .map(|view| {
            let shot = CameraShot::random(seed, view);
            let long = shot.width.max(shot.height);
            let (w, h) = (shot.width * 800 / long, shot.height * 800 / long);
            let mut shot = shot.with_size(w, h);
            shot.background_seed = background_seed;
            let (photo, points, _) = photograph_shot(model, &model.positions, &tex, &shot).unwrap();
            let image = omokage_landmarks::Image::new(photo.width, photo.height, &photo.rgb);
            let found = models.matte(image.unwrap()).unwrap();
            (photo.with_matte(found.alpha).unwrap(), points)
        })
        .collect()
}

/// The 512 px texture built from a front and a side photo, with their mattes or without,
/// the points moved out from their centre by the factor `grow` (1: as given).
fn texture(model: &GenericModel, taken: &[(Photo, PointsFile)], matte: bool, grow: f64) -> Vec<u8> {
    let taken: Vec<(Photo, PointsFile)> = taken
        .iter()
        .map(|(photo, points)| {
            let mut photo = photo.clone();
            if !matte {
                photo.matte = None;
            }
            let mut points = points.clone();
            let n = points.points.len() as f64;
            let c = points
                .points
                .values()
                .fold([0.0; 2], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
            for p in points.points.values_mut() {
                *p = [c[0] + grow * (p[0] - c[0]), c[1] + grow * (p[1] - c[1])];
            }
            (photo, points)
        })
        .collect();
    texture_of(model, &taken, 512).unwrap().rgba().to_vec()
}

/// Texels that differ by more than [`LEAK_LEVELS`] between two textures.
fn leaked(a: &[u8], b: &[u8]) -> usize {
    a.chunks_exact(4)
        .zip(b.chunks_exact(4))
        .filter(|(p, q)| (0..3).any(|c| p[c].abs_diff(q[c]) > LEAK_LEVELS))
        .count()
}

/// Leaked texels (of 262 144) the matte's edge may add to an exact fit's over three people
/// (measured: 207 once the exact fit's own outline kept nearly all of the background out).
const MATTE_EDGE_TEXELS: usize = 250;

#[test]
fn the_matte_keeps_the_photos_background_out_of_the_texture() {
    let model = GenericModel::load().unwrap();
    // [exact fit, 5 % too large] x [without, with the matte]
    let mut total = [[0usize; 2]; 2];
    for seed in [3u64, 7, 12] {
        let taken = [11u64, 29].map(|bg| shots(&model, seed, bg));
        // An exact fit (its outline alone keeps nearly all of the background out) and one
        // 5 % too large, as automatic points can give: its outline lies on the background.
        for (k, grow) in [1.0, 1.05].into_iter().enumerate() {
            for (m, matte) in [false, true].into_iter().enumerate() {
                let [a, b] = [0, 1].map(|i| texture(&model, &taken[i], matte, grow));
                let n = leaked(&a, &b);
                println!("seed {seed}, fit x{grow}, matte {matte}: {n} leaked texels");
                total[k][m] += n;
            }
        }
    }
    // measured: 31 -> 238 (exact; 225 -> 302 before the side camera's magnification followed
    // the front camera's heights, 259 -> 311 before face fit's shape space), 26048 -> 4556
    // (5 % too large; 24100 -> 4345 before). With an exact fit the matte's own edge costs a
    // little: at most `MATTE_EDGE_TEXELS` more; with a fit too large it saves most.
    for (k, (grow, most, more)) in [(1.0, 1.0, MATTE_EDGE_TEXELS), (1.05, 0.3, 20)]
        .into_iter()
        .enumerate()
    {
        let [without, with] = total[k];
        println!("fit x{grow}: {without} -> {with} leaked texels of a 512 px texture");
        assert!(
            (with as f64) < most * without as f64 + more as f64,
            "fit x{grow}: {without} -> {with} leaked texels"
        );
    }
}

#[test]
fn a_matte_only_where_the_segmentation_is_sure() {
    let models = common::models().unwrap();
    // A real photo: the person fills a head's share of the square round the head.
    let astronaut = common::astronaut();
    let m = models.matte(common::view(&astronaut)).unwrap();
    assert_eq!(m.alpha.len(), 512 * 512);
    assert!(m.unsure < 0.03, "{m:?}");
    // The photo's corners are background, the face's middle the person.
    assert!(
        m.alpha[0] < 30 && m.alpha[511] < 30,
        "corners {} {}",
        m.alpha[0],
        m.alpha[511]
    );
    let points = common::astronaut_points();
    let nose = points["nose_tip"];
    assert!(m.alpha[nose[1] as usize * 512 + nose[0] as usize] > 240);
    // A profile in front of a plain wall of about the skin's colour, where the network
    // loses the head (it finds the person in 3 % of the head's square): no matte.
    let model = GenericModel::load().unwrap();
    let tex = omokage_person::generic_texture(&model).unwrap();
    let shot = CameraShot::random(24, ShotView::SideRight);
    let (w, h) = (shot.width, shot.height);
    let long = w.max(h);
    let shot = shot.with_size(w * 1024 / long, h * 1024 / long);
    let (photo, _, _) = photograph_shot(&model, &model.positions, &tex, &shot).unwrap();
    let image = omokage_landmarks::Image::new(photo.width, photo.height, &photo.rgb).unwrap();
    match models.matte(image) {
        Err(e @ omokage_landmarks::LandmarkError::UnclearMatte { .. }) => println!("{e}"),
        other => panic!("a matte for the lost head: {other:?}"),
    }
    // No person at all: a room.
    let room = omokage_person::synthetic::background_rgb(
        omokage_person::synthetic::BackgroundKind::Room,
        5,
        640,
        480,
    );
    let image = omokage_landmarks::Image::new(640, 480, &room).unwrap();
    assert!(matches!(
        models.matte(image),
        Err(omokage_landmarks::LandmarkError::UnclearMatte { .. })
    ));
}
