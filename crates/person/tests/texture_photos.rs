//! The texture from the photos: how much of their background gets into it, and whether two
//! photos of different exposure meet without a seam.
//!
//! Background: each synthetic person
//! is photographed twice with everything the same but the background (another seed: other
//! walls, furniture, colours), fitted once from the exact points, and textured from each
//! pair: whatever differs between the two textures came from the background (the edge
//! pixels where the photo mixes hair or skin with what is behind, and the texels a fit
//! that misses the outline by a few pixels projects onto the background).

use omokage_face_fit::PointsFile;
use omokage_generic_model::GenericModel;
use omokage_person::Photo;
use omokage_person::synthetic::{CameraShot, ShotView, photograph_shot, texture_of};

/// Texels whose colour differs by more than this (sRGB levels, largest channel) between
/// the two backgrounds count as leaked.
const LEAK_LEVELS: u8 = 8;

/// A front and a side photo of the generic head (seeded shots at a long side of 800 px)
/// with the background of `background_seed`, and their exact points.
fn photos(model: &GenericModel, seed: u64, background_seed: u64) -> Vec<(Photo, PointsFile)> {
    let tex = omokage_person::generic_texture(model).unwrap();
    [ShotView::Front, ShotView::SideRight]
        .into_iter()
        .map(|view| {
            let shot = CameraShot::random(seed, view);
            let (w, h) = (shot.width, shot.height);
            let long = w.max(h);
            let mut shot = shot.with_size(w * 800 / long, h * 800 / long);
            shot.background_seed = background_seed;
            let (photo, points, _) = photograph_shot(model, &model.positions, &tex, &shot).unwrap();
            (photo, points)
        })
        .collect()
}

/// The 512 px texture of the person built from a front and a side photo.
fn texture(model: &GenericModel, taken: &[(Photo, PointsFile)]) -> Vec<u8> {
    texture_of(model, taken, 512).unwrap().rgba().to_vec()
}

/// Texels that differ by more than [`LEAK_LEVELS`] between two backgrounds, the sum of
/// the differences and the texels that differ at all.
fn leak(model: &GenericModel, seed: u64) -> (usize, f64, usize) {
    let textures = [11u64, 29].map(|background| texture(model, &photos(model, seed, background)));
    let (mut leaked, mut sum, mut differ) = (0, 0.0, 0);
    for (a, b) in textures[0].chunks_exact(4).zip(textures[1].chunks_exact(4)) {
        let d = (0..3).map(|c| a[c].abs_diff(b[c])).max().unwrap_or(0);
        if d > 0 {
            differ += 1;
        }
        if d > LEAK_LEVELS {
            leaked += 1;
        }
        sum += d as f64;
    }
    (leaked, sum, differ)
}

#[test]
fn little_of_the_background_reaches_the_texture() {
    let model = GenericModel::load().unwrap();
    let mut total = 0;
    for seed in [3u64, 7, 12] {
        let (leaked, sum, differ) = leak(&model, seed);
        println!(
            "seed {seed}: {leaked} texels differ by over {LEAK_LEVELS} levels between two \
             backgrounds ({differ} differ at all, summed difference {sum:.0})"
        );
        total += leaked;
    }
    println!("in all: {total} leaked texels of a 512 px texture");
    // measured: 67 + 808 + 77 = 952 with the photos' full weight up to the outline,
    // 5 + 242 + 5 = 252 with the weight fading over 4 % of the head's height
    assert!(total < 400, "{total} leaked texels");
}

#[test]
fn a_side_photo_of_another_exposure_meets_the_front_without_a_seam() {
    // The side photo brightened by a quarter (and a little warmer), as a second photo taken
    // apart often is: the texture should stay what the matched pair gives. Compared over
    // the texels the two textures colour from the photos, mean absolute difference.
    let model = GenericModel::load().unwrap();
    for seed in [3u64, 12] {
        let taken = photos(&model, seed, 11);
        let reference = texture(&model, &taken);
        let mut brighter = taken.clone();
        for (i, v) in brighter[1].0.rgb.iter_mut().enumerate() {
            let gain = [1.3, 1.25, 1.18][i % 3];
            let lin = omokage_render::srgb8_to_linear(*v) * gain;
            *v = omokage_render::linear_to_srgb8(lin);
        }
        let shifted = texture(&model, &brighter);
        let (mut sum, mut n) = (0.0f64, 0usize);
        for (a, b) in reference.chunks_exact(4).zip(shifted.chunks_exact(4)) {
            if a != b {
                n += 1;
            }
            sum += (0..3).map(|c| a[c].abs_diff(b[c]) as f64).sum::<f64>() / 3.0;
        }
        let mean = sum / (reference.len() / 4) as f64;
        println!(
            "seed {seed}: {n} texels changed, mean difference {mean:.2} levels over the texture"
        );
        // measured: 0.31 and 0.39 levels (2.45 and 3.70 without the exposure match)
        assert!(mean < 1.0, "seed {seed}: mean difference {mean:.2} levels");
    }
}
