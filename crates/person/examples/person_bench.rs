//! Fit plus texture for a 1024 px front + side photo pair (issue 3's bench):
//!
//! ```sh
//! CARGO_TARGET_DIR=/work/target-person cargo run --release -p omokage-person \
//!     --example person_bench -- [--runs 10] [--size 1024]
//! ```
//!
//! The photos are synthetic (a widened generic head, rendered) so the bench needs no data.

use std::time::Instant;

use omokage_generic_model::{GenericModel, View};
use omokage_person::{BuildOptions, MarkedPhoto, build_person_from, synthetic};

fn main() {
    let mut runs = 10;
    let mut size = 1024u32;
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--runs" => runs = args[i + 1].parse().expect("--runs N"),
            "--size" => size = args[i + 1].parse().expect("--size PX"),
            a => panic!("unknown argument {a}"),
        }
        i += 2;
    }
    let model = GenericModel::load().expect("generic head");
    let person: Vec<[f32; 3]> = model
        .positions
        .iter()
        .map(|p| [p[0] * 1.08, p[1] * 0.97, p[2] * 1.02])
        .collect();
    let tex = omokage_person::generic_texture(&model).expect("texture");
    let (fp, fpts) = synthetic::photograph(&model, &person, &tex, View::Front, size).unwrap();
    let (sp, spts) = synthetic::photograph(&model, &person, &tex, View::Side, size).unwrap();
    let front = MarkedPhoto {
        photo: &fp,
        points: &fpts,
        photo_path: "front.png".into(),
        points_path: "front.json".into(),
    };
    let side = MarkedPhoto {
        photo: &sp,
        points: &spts,
        photo_path: "side.png".into(),
        points_path: "side.json".into(),
    };
    let options = BuildOptions::default();
    let mut times = Vec::new();
    for _ in 0..runs {
        let t0 = Instant::now();
        let p = build_person_from(&model, &front, Some(&side), &options, &mut |_| {}).unwrap();
        times.push(t0.elapsed().as_secs_f64());
        assert!(p.info.fit.photo_coverage > 0.3);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "fit + texture, {size} px front + side photos, {} px texture, {} threads: median {:.0} ms, min {:.0} ms ({runs} runs)",
        options.texture_size,
        std::thread::available_parallelism().map_or(1, |n| n.get()),
        1e3 * times[times.len() / 2],
        1e3 * times[0]
    );
}
