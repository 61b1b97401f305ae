//! Ground truth: synthetic people (MakeHuman phenotype targets, exact 3D truth; recipes in
//! tests/fixtures/people.md) photographed front and side with every point of each view (the
//! optional profile points included), fitted, and compared vertex by vertex with the true
//! head after the best uniform scale + translation (the photos carry no absolute size). No
//! fitted head may flip a triangle, neutral or in any mouth shape.
//!
//! Eight named people, then a seeded random panel of twelve drawn from the issue's
//! categories (age, weight, ancestry, head shape). Issue 3 asks for at least four people
//! whose fitted head is at least 50 % closer to the truth than the generic head.
//!
//! What the fit cannot do, measured rather than asserted: `young_heavy` and `muscular`
//! differ from the generic head by only 0.4 mm on average, mostly at the jaw outline (5-7 mm
//! at `jaw_*`): spreading those local displacements makes the rest slightly *worse* (0.5-0.6
//! mm), and even exact 3D displacements at all 51 feature vertices do the same. The strong
//! ancestry targets (`african_male`, `asian_female`, `caucasian_old`) reshape the face
//! between the feature points, the neck, the back of the skull and the mouth interior: with
//! exact 3D displacements at the feature vertices they would gain only 22-39 %, so from
//! photo points they gain 10-29 %.

mod common;

use common::{flipped_triangles, mean_distance_after_similarity, people, photos};
use omokage_face_fit::{DEFAULT_K_TIMES_HEAD_HEIGHT, FitOptions, fit};
use omokage_generic_model::GenericModel;

#[test]
fn fitted_heads_are_much_closer_to_the_truth() {
    let m = GenericModel::load().unwrap();
    let people = people(&m);
    assert!(people.len() >= 20);
    let h = m.head_height as f64;
    let generic: Vec<f64> = people
        .iter()
        .map(|p| mean_distance_after_similarity(&m.positions, &p.positions) * 1e3)
        .collect();
    println!(
        "effect of K and of the affine term (front + side), over all {} people:",
        people.len()
    );
    for c in [2.0, 4.0, DEFAULT_K_TIMES_HEAD_HEIGHT, 10.0, 16.0] {
        for affine in [false, true] {
            let options = FitOptions {
                k: Some(c / h),
                affine,
                ..common::ortho()
            };
            let reductions: Vec<f64> = people
                .iter()
                .zip(&generic)
                .map(|(p, g)| {
                    let (front, side) = photos(&m, &p.positions);
                    let head = fit(&m, &front, Some(&side), &options).unwrap();
                    1.0 - mean_distance_after_similarity(&head.positions, &p.positions) * 1e3 / g
                })
                .collect();
            let mean = reductions.iter().sum::<f64>() / reductions.len() as f64;
            let halved = reductions.iter().filter(|&&r| r >= 0.5).count();
            println!(
                "  K = {c:>4.1} / head height, affine {affine:>5}: mean {:.0} % lower, \
                 {halved} at least 50 % lower",
                100.0 * mean
            );
        }
    }
    let mut halved = Vec::new();
    let mut panel = Vec::new();
    for (p, &generic) in people.iter().zip(&generic) {
        let (front, side) = photos(&m, &p.positions);
        let both = fit(&m, &front, Some(&side), &common::ortho()).unwrap();
        let fitted = mean_distance_after_similarity(&both.positions, &p.positions) * 1e3;
        let front_only = fit(&m, &front, None, &common::ortho()).unwrap();
        let fo = mean_distance_after_similarity(&front_only.positions, &p.positions) * 1e3;
        let lower = 100.0 * (1.0 - fitted / generic);
        assert_eq!(flipped_triangles(&m, &both), 0, "{}", p.name);
        println!(
            "{:>14}: generic {generic:.2} mm, fitted (front + side) {fitted:.2} mm ({lower:.0} % \
             lower), front only {fo:.2} mm",
            p.name
        );
        // near-generic heads (see the module documentation) are the exception
        if !["young_heavy", "muscular"].contains(&p.name.as_str()) {
            assert!(fitted < generic, "{}", p.name);
        }
        if ["old_wide", "thin_long", "old_thin"].contains(&p.name.as_str()) {
            assert!(fitted < 0.5 * generic, "{}", p.name);
        }
        if p.name.starts_with("panel_") {
            panel.push(lower);
        }
        if fitted <= 0.5 * generic {
            halved.push(p.name.clone());
        }
    }
    panel.sort_by(f64::total_cmp);
    println!(
        "random panel: median {:.0} % lower (range {:.0} to {:.0} %)",
        (panel[panel.len() / 2 - 1] + panel[panel.len() / 2]) / 2.0,
        panel[0],
        panel[panel.len() - 1]
    );
    println!("at least 50 % lower: {} people, {halved:?}", halved.len());
    assert!(
        halved.len() >= 4,
        "only {halved:?} are at least 50 % closer"
    );
}
