//! How much of the photos' background gets into a person's texture. Each synthetic person
//! is photographed twice with everything the same but the background (another seed: other
//! walls, furniture, colours), fitted once from the exact points, and textured from each
//! pair: whatever differs between the two textures came from the background (the edge
//! pixels where the photo mixes hair or skin with what is behind, and the texels a fit
//! that misses the outline by a few pixels projects onto the background).

use omokage_generic_model::GenericModel;
use omokage_person::synthetic::{CameraShot, ShotView, photograph_shot};
use omokage_person::{BuildOptions, MarkedPhoto, build_person_from};

/// Texels whose colour differs by more than this (sRGB levels, largest channel) between
/// the two backgrounds count as leaked.
const LEAK_LEVELS: u8 = 8;

/// A front and a side photo of the generic head (seeded shots at a long side of 800 px),
/// one texture per background seed; returns (leaked texels, sum of differences, texels
/// the photos colour).
fn leak(model: &GenericModel, seed: u64) -> (usize, f64, usize) {
    let tex = omokage_person::generic_texture(model).unwrap();
    let shots = [ShotView::Front, ShotView::SideRight].map(|view| {
        let shot = CameraShot::random(seed, view);
        let (w, h) = (shot.width, shot.height);
        let long = w.max(h);
        shot.with_size(w * 800 / long, h * 800 / long)
    });
    let textures: Vec<Vec<u8>> = [11u64, 29]
        .iter()
        .map(|&background| {
            let taken: Vec<_> = shots
                .iter()
                .map(|shot| {
                    let mut shot = shot.clone();
                    shot.background_seed = background;
                    let (photo, points, _) =
                        photograph_shot(model, &model.positions, &tex, &shot).unwrap();
                    (photo, points)
                })
                .collect();
            let marked: Vec<MarkedPhoto> = taken
                .iter()
                .map(|(photo, points)| MarkedPhoto {
                    photo,
                    points,
                    photo_path: "photo.png".into(),
                    points_path: "points.json".into(),
                })
                .collect();
            let options = BuildOptions {
                texture_size: 512,
                ..Default::default()
            };
            build_person_from(model, &marked[0], Some(&marked[1]), &options, &mut |_| {})
                .unwrap()
                .texture
                .rgba()
                .to_vec()
        })
        .collect();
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
