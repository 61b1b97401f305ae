//! Times `Models::front` on a 1024 x 1024 photo (the astronaut test photo enlarged), and
//! `Models::side` and `Models::view` on 1024 px synthetic profiles (ten random shots,
//! right and left; per profile the median of three runs):
//! `cargo run --release -p omokage-landmarks --example points_bench`. The models come from
//! the cache (fetched and converted on first use, as `omokage fetch` does).
//!
//! `-- --profile N` runs only profile N's `side()`, once, and skips the front photo (for a
//! profiler: `valgrind --tool=callgrind target/release/examples/points_bench --profile 6`).

use std::time::Instant;

use omokage_landmarks::{Image, LandmarkError, Models};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let only: Option<u64> = match args.as_slice() {
        [] => None,
        [flag, n] if flag == "--profile" => match n.parse() {
            Ok(k @ 1..=10) => Some(k),
            _ => return Err(format!("--profile {n}: not a profile number 1-10").into()),
        },
        _ => return Err("usage: points_bench [--profile N]".into()),
    };
    let files = omokage_data::Cache::new(None)?.face_models(&omokage_data::StderrProgress::new())?;
    let t = Instant::now();
    let models = Models::load(&files.detector, &files.mesh, &files.segmentation)?;
    println!("load + optimise: {:.0} ms", t.elapsed().as_secs_f64() * 1e3);
    if only.is_none() {
        front_bench(&models)?;
    }
    // Side: ten random synthetic profiles with the long side 1024 px.
    let model = omokage_generic_model::GenericModel::load()?;
    let tex = omokage_person::generic_texture(&model)?;
    let (mut side_ms, mut view_ms) = (Vec::new(), Vec::new());
    for seed in 1..=10u64 {
        use omokage_person::synthetic::{CameraShot, ShotView, photograph_shot};
        if only.is_some_and(|n| n != seed) {
            continue;
        }
        let view = if seed.is_multiple_of(2) {
            ShotView::SideRight
        } else {
            ShotView::SideLeft
        };
        let shot = CameraShot::random(seed, view);
        let k = 1024.0 / shot.width.max(shot.height) as f32;
        let (w, h) = (
            (shot.width as f32 * k).round() as u32,
            (shot.height as f32 * k).round() as u32,
        );
        let shot = shot.with_size(w, h);
        let (photo, _, _) = photograph_shot(&model, &model.positions, &tex, &shot)?;
        let img = Image::new(photo.width, photo.height, &photo.rgb)?;
        if only.is_some() {
            let t = Instant::now();
            models.side(img)?;
            println!(
                "profile {seed}: side() {:.1} ms",
                t.elapsed().as_secs_f64() * 1e3
            );
            return Ok(());
        }
        // each profile's median of three runs (the host's noise is large next to one run)
        let median_of_3 = |run: &dyn Fn() -> Result<(), LandmarkError>| {
            let mut ms = Vec::new();
            for _ in 0..3 {
                let t = Instant::now();
                run()?;
                ms.push(t.elapsed().as_secs_f64() * 1e3);
            }
            ms.sort_by(f64::total_cmp);
            Ok::<f64, LandmarkError>(ms[1])
        };
        let side = median_of_3(&|| models.side(img).map(drop))?;
        let view = median_of_3(&|| models.view(img).map(drop))?;
        println!("  profile {seed:>2}: side() {side:.1} ms, view() {view:.1} ms");
        side_ms.push(side);
        view_ms.push(view);
    }
    for (what, ms) in [
        ("side()", &mut side_ms),
        ("view() on profiles", &mut view_ms),
    ] {
        ms.sort_by(f64::total_cmp);
        println!(
            "{what}, 10 profiles of 1024 px: median {:.1} ms, max {:.1} ms",
            ms[ms.len() / 2],
            ms[ms.len() - 1]
        );
    }
    Ok(())
}

/// `Models::front` on the astronaut photo enlarged to 1024 x 1024: the first call and the
/// median of 20.
fn front_bench(models: &Models) -> Result<(), Box<dyn std::error::Error>> {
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
