//! Times a front + side fit of the generic head (release: `cargo run --release -p
//! omokage-face-fit --example face_fit_bench`). Target: under 1 s including the texture (the
//! texture step is not written yet).

use std::time::Instant;

use omokage_face_fit::{FitOptions, View, fit, synthetic_points};
use omokage_generic_model::GenericModel;

fn main() {
    let t0 = Instant::now();
    let model = GenericModel::load().expect("embedded generic head");
    let load = t0.elapsed();
    // a person: the generic head 8 % wider, 5 % longer, 6 % deeper
    let person: Vec<[f32; 3]> = model
        .positions
        .iter()
        .map(|p| [p[0] * 1.08, p[1] * 1.05, p[2] * 1.06])
        .collect();
    let front = synthetic_points(
        &model,
        &person,
        View::Front,
        2000.0,
        [512.0, 460.0],
        [1024, 1024],
    );
    let side = synthetic_points(
        &model,
        &person,
        View::Side,
        1800.0,
        [480.0, 460.0],
        [1024, 1024],
    );
    let runs = 20;
    let mut best = f64::INFINITY;
    let mut total = 0.0;
    for _ in 0..runs {
        let t = Instant::now();
        let head = fit(&model, &front, Some(&side), &FitOptions::default()).expect("fit");
        let dt = t.elapsed().as_secs_f64();
        std::hint::black_box(&head);
        best = best.min(dt);
        total += dt;
    }
    println!(
        "load {:.1} ms; fit ({} vertices, {} mouth shapes) best {:.2} ms, mean {:.2} ms over {runs} runs",
        load.as_secs_f64() * 1e3,
        model.positions.len(),
        model.mouth_shapes.len(),
        best * 1e3,
        total / runs as f64 * 1e3
    );
}
