//! Points found on random synthetic shots of the generic head against the exact ones: a
//! table per shot and an overlay PNG (green: exact, red: found, yellow line between).
//!
//! `cargo run --release -p omokage-landmarks --example synthetic_overlay -- OUT_DIR
//! [--seeds A..B] [--view front|side] [--long PX]`
//!
//! Models: `OMOKAGE_FACE_MODELS` (a folder of converted models) or the cache (fetched on
//! first use, as `omokage fetch` does).

use std::path::PathBuf;

use omokage_generic_model::GenericModel;
use omokage_landmarks::{Image, Models};
use omokage_person::synthetic::{CameraShot, ShotView, photograph_shot};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut out: Option<PathBuf> = None;
    let (mut from, mut to) = (1u64, 6u64);
    let mut views = vec![ShotView::SideRight, ShotView::SideLeft];
    let mut long_side = 1024.0f32;
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--seeds" => {
                i += 1;
                let (a, b) = args[i].split_once("..").ok_or("--seeds A..B")?;
                (from, to) = (a.parse()?, b.parse()?);
            }
            "--view" => {
                i += 1;
                views = match args[i].as_str() {
                    "front" => vec![ShotView::Front],
                    _ => vec![ShotView::SideRight, ShotView::SideLeft],
                };
            }
            "--long" => {
                i += 1;
                long_side = args[i].parse()?;
            }
            a => out = Some(a.into()),
        }
        i += 1;
    }
    let out = out
        .ok_or("usage: synthetic_overlay OUT_DIR [--seeds A..B] [--view front|side] [--long PX]")?;
    let dir = match std::env::var_os("OMOKAGE_FACE_MODELS") {
        Some(d) => PathBuf::from(d),
        None => {
            omokage_data::Cache::new(None)?
                .face_models(&omokage_data::StderrProgress::new())?
                .dir
        }
    };
    let models = Models::load(
        &dir.join("face_detection_short_range.onnx"),
        &dir.join("face_landmark.onnx"),
        &dir.join("selfie_segmentation.onnx"),
    )?;
    let model = GenericModel::load()?;
    let tex = omokage_person::generic_texture(&model)?;
    for seed in from..to {
        let view = views[(seed as usize) % views.len()];
        let mut shot = CameraShot::random(seed, view);
        let long = shot.width.max(shot.height) as f32;
        let k = long_side / long;
        let (w, h) = (
            (shot.width as f32 * k).round() as u32,
            (shot.height as f32 * k).round() as u32,
        );
        shot = shot.with_size(w, h);
        let (photo, _, truth) = photograph_shot(&model, &model.positions, &tex, &shot)?;
        let img = Image::new(photo.width, photo.height, &photo.rgb)?;
        let t0 = std::time::Instant::now();
        let guess = models.view(img);
        let t1 = t0.elapsed().as_secs_f64();
        let found = if view == ShotView::Front {
            models.front(img).map(|f| f.points)
        } else {
            models.side(img).map(|f| {
                println!("  outline match {:.2} mm", f.outline_match_mm);
                f.points
            })
        };
        let t2 = t0.elapsed().as_secs_f64() - t1;
        println!(
            "seed {seed} {view:?} {}x{} {:.2} m yaw {:.1} pitch {:.1}: view {:?} ({t1:.2} s), points ({t2:.2} s)",
            shot.width,
            shot.height,
            shot.distance_m,
            shot.yaw_deg,
            shot.pitch_deg,
            guess.as_ref().map(|g| (g.view, g.reason.clone())),
        );
        let mut rgb = photo.rgb.clone();
        let (w, h) = (photo.width as i64, photo.height as i64);
        let mut dot = |x: f64, y: f64, c: [u8; 3], r: i64| {
            for dy in -r..=r {
                for dx in -r..=r {
                    let (px, py) = (x as i64 + dx, y as i64 + dy);
                    if (0..w).contains(&px) && (0..h).contains(&py) {
                        let o = ((py * w + px) * 3) as usize;
                        rgb[o..o + 3].copy_from_slice(&c);
                    }
                }
            }
        };
        match &found {
            Ok(points) => {
                let mut errs = Vec::new();
                for t in &truth.points {
                    dot(t.pixel[0], t.pixel[1], [0, 255, 0], 2);
                    if let Some(p) = points.get(t.name.as_str()) {
                        let e = (p.x - t.pixel[0]).hypot(p.y - t.pixel[1]);
                        errs.push((t.name.clone(), e, p.confidence, t.visible));
                        for k in 0..20 {
                            let f = k as f64 / 20.0;
                            dot(
                                p.x + f * (t.pixel[0] - p.x),
                                p.y + f * (t.pixel[1] - p.y),
                                [255, 255, 0],
                                0,
                            );
                        }
                        dot(p.x, p.y, [255, 0, 0], 2);
                    }
                }
                for (n, e, c, v) in errs {
                    println!(
                        "  {n:<15} {e:7.1} px  conf {c:.2}{}",
                        if v { "" } else { "  (hidden)" }
                    );
                }
            }
            Err(e) => println!("  error: {e}"),
        }
        // The head's region, twice the size.
        let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
        for t in &truth.points {
            for k in 0..2 {
                lo[k] = lo[k].min(t.pixel[k]);
                hi[k] = hi[k].max(t.pixel[k]);
            }
        }
        let m = 0.15 * (hi[1] - lo[1]);
        let x0 = (lo[0] - m).max(0.0) as u32;
        let y0 = (lo[1] - m).max(0.0) as u32;
        let x1 = ((hi[0] + m) as u32).min(photo.width);
        let y1 = ((hi[1] + m) as u32).min(photo.height);
        let full = image::RgbImage::from_raw(photo.width, photo.height, rgb).ok_or("image")?;
        let crop = image::imageops::crop_imm(&full, x0, y0, x1 - x0, y1 - y0).to_image();
        let zoom = image::imageops::resize(
            &crop,
            2 * crop.width(),
            2 * crop.height(),
            image::imageops::FilterType::Nearest,
        );
        zoom.save(out.join(format!("shot-{seed}-{view:?}.png")))?;
    }
    Ok(())
}
