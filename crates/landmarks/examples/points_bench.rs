//! Times `Models::front` on a 1024 x 1024 photo (the astronaut test photo enlarged):
//! `cargo run --release -p omokage-landmarks --example points_bench`. The models come from
//! the cache (fetched and converted on first use, as `omokage fetch` does).

use std::time::Instant;

use omokage_landmarks::{Image, Models};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let files = omokage_data::Cache::new(None)?.face_models(&omokage_data::StderrProgress::new())?;
    let t = Instant::now();
    let models = Models::load(&files.detector, &files.mesh, &files.segmentation)?;
    println!("load + optimise: {:.0} ms", t.elapsed().as_secs_f64() * 1e3);

    let photo = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../omokage/tests/data/astronaut.jpg"
    );
    let img = image::open(photo)?.to_rgb8();
    let img = image::imageops::resize(&img, 1024, 1024, image::imageops::FilterType::Triangle);
    let view = Image::new(img.width(), img.height(), img.as_raw())?;

    let first = Instant::now();
    let points = models.front(view)?;
    println!(
        "first front(): {:.1} ms",
        first.elapsed().as_secs_f64() * 1e3
    );
    let runs = 20;
    let mut ms = Vec::with_capacity(runs);
    for _ in 0..runs {
        let t = Instant::now();
        let p = models.front(view)?;
        ms.push(t.elapsed().as_secs_f64() * 1e3);
        assert_eq!(p.points.len(), points.points.len());
    }
    ms.sort_by(f64::total_cmp);
    println!(
        "front() on 1024 x 1024, {runs} runs: median {:.1} ms, min {:.1} ms, max {:.1} ms",
        ms[runs / 2],
        ms[0],
        ms[runs - 1]
    );
    let nose = points.points["nose_tip"];
    println!(
        "nose tip ({:.1}, {:.1}), {} faces",
        nose.x, nose.y, points.faces
    );
    Ok(())
}
