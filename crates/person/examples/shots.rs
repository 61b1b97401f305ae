//! A contact sheet of random synthetic shots of the generic head: 6 front shots (top row)
//! and 6 side shots (bottom row, right and left profiles alternating), each shot scaled to
//! fit a 256 px tile.
//!
//! `cargo run -p omokage-person --example shots -- OUT.png [--seed N] [--size PX] [--points]
//! [--dump DIR]`
//!
//! - `--seed N`: first seed (default 1); tile `i` of a row uses seed `N + i`, so the front
//!   and side tiles of one column are one photo session.
//! - `--size PX`: render each shot with this long side before scaling it to its tile
//!   (default 512; `0`: the shot's own size).
//! - `--points`: mark the feature points (green: visible, red: hidden).
//! - `--dump DIR`: also write every shot at its rendered size to `DIR/shot-<seed>-<view>.png`.

use omokage_generic_model::GenericModel;
use omokage_person::synthetic::{CameraShot, ShotView, photograph_shot};

const TILE: usize = 256;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut out = None;
    let mut seed = 1u64;
    let mut size = 512u32;
    let mut points = false;
    let mut dump: Option<std::path::PathBuf> = None;
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--seed" => {
                i += 1;
                seed = args[i].parse().expect("--seed N");
            }
            "--size" => {
                i += 1;
                size = args[i].parse().expect("--size PX");
            }
            "--points" => points = true,
            "--dump" => {
                i += 1;
                dump = Some(args[i].clone().into());
            }
            a => out = Some(a.to_string()),
        }
        i += 1;
    }
    let out = out.expect("usage: shots OUT.png [--seed N] [--size PX] [--points] [--dump DIR]");
    let model = GenericModel::load().expect("generic head");
    let tex = omokage_person::generic_texture(&model).expect("texture");
    let (cols, rows) = (6usize, 2usize);
    let (sw, sh) = (cols * TILE, rows * TILE);
    let mut sheet = vec![24u8; sw * sh * 4];
    for row in 0..rows {
        for col in 0..cols {
            let s = seed + col as u64;
            let view = match (row, col % 2) {
                (0, _) => ShotView::Front,
                (_, 0) => ShotView::SideRight,
                _ => ShotView::SideLeft,
            };
            let mut shot = CameraShot::random(s, view);
            if size > 0 {
                let long = shot.width.max(shot.height) as f32;
                let k = size as f32 / long;
                let (w, h) = (
                    (shot.width as f32 * k).round() as u32,
                    (shot.height as f32 * k).round() as u32,
                );
                shot = shot.with_size(w, h);
            }
            let t0 = std::time::Instant::now();
            let (photo, _, truth) =
                photograph_shot(&model, &model.positions, &tex, &shot).expect("shot");
            eprintln!(
                "seed {s} {view:?}: {}x{} px, {:.2} m, {:.0} mm, yaw {:.1} pitch {:.1} roll {:.1}, \
                 {:?}, {} of {} points visible ({:.2} s)",
                shot.width,
                shot.height,
                shot.distance_m,
                shot.focal_35mm,
                shot.yaw_deg,
                shot.pitch_deg,
                shot.roll_deg,
                shot.background,
                truth.points.iter().filter(|p| p.visible).count(),
                truth.points.len(),
                t0.elapsed().as_secs_f64()
            );
            let (w, h) = (photo.width as usize, photo.height as usize);
            let mut rgb = photo.rgb.clone();
            if points {
                for p in &truth.points {
                    let c = if p.visible { [0, 255, 0] } else { [255, 0, 0] };
                    let (x, y) = (p.pixel[0] as i64, p.pixel[1] as i64);
                    let r = (w.max(h) / 200).max(1) as i64;
                    for dy in -r..=r {
                        for dx in -r..=r {
                            let (xx, yy) = (x + dx, y + dy);
                            if xx >= 0 && yy >= 0 && (xx as usize) < w && (yy as usize) < h {
                                let o = (yy as usize * w + xx as usize) * 3;
                                rgb[o..o + 3].copy_from_slice(&c);
                            }
                        }
                    }
                }
            }
            if let Some(dir) = &dump {
                std::fs::create_dir_all(dir).expect("dump folder");
                let rgba: Vec<u8> = rgb
                    .chunks_exact(3)
                    .flat_map(|p| [p[0], p[1], p[2], 255])
                    .collect();
                let name = format!("shot-{s}-{view:?}.png").to_lowercase();
                omokage_render::write_png(dir.join(name), w as u32, h as u32, &rgba)
                    .expect("write shot");
            }
            // box-filter into the tile, centred
            let k = TILE as f32 / w.max(h) as f32;
            let (tw, th) = ((w as f32 * k) as usize, (h as f32 * k) as usize);
            let (ox, oy) = (col * TILE + (TILE - tw) / 2, row * TILE + (TILE - th) / 2);
            for ty in 0..th {
                for tx in 0..tw {
                    let (x0, x1) = (
                        (tx as f32 / k) as usize,
                        (((tx + 1) as f32 / k) as usize).min(w),
                    );
                    let (y0, y1) = (
                        (ty as f32 / k) as usize,
                        (((ty + 1) as f32 / k) as usize).min(h),
                    );
                    let mut acc = [0u32; 3];
                    let mut n = 0u32;
                    for y in y0..y1.max(y0 + 1) {
                        for x in x0..x1.max(x0 + 1) {
                            let o = (y.min(h - 1) * w + x.min(w - 1)) * 3;
                            for c in 0..3 {
                                acc[c] += rgb[o + c] as u32;
                            }
                            n += 1;
                        }
                    }
                    let d = ((oy + ty) * sw + ox + tx) * 4;
                    for c in 0..3 {
                        sheet[d + c] = (acc[c] / n) as u8;
                    }
                    sheet[d + 3] = 255;
                }
            }
        }
    }
    for p in sheet.chunks_exact_mut(4) {
        p[3] = 255;
    }
    omokage_render::write_png(&out, sw as u32, sh as u32, &sheet).expect("write sheet");
    eprintln!("wrote {out}");
}
