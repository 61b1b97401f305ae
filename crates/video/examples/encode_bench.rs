//! Encode speed:
//! `cargo run --release -p omokage-video --example encode_bench [size] [frames] [qpNN|bitrate] [aac|opus]`
//! (defaults: 640 250 qp26 aac).
//!
//! Renders a moving, textured test picture (changes every frame, like a talking head) at
//! `size` x `size`, 25 fps, with 48 kHz AAC audio, and reports milliseconds per frame for the
//! RGBA -> I420 conversion + H.264 encode, the audio encode + mux + write, and the file size.

use std::time::Instant;

/// CPU time (user + system, all threads) of this process in seconds, from /proc (Linux).
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<f64> = after
        .split_whitespace()
        .filter_map(|x| x.parse().ok())
        .collect();
    // Fields 14 and 15 of stat (utime, stime) are 12 and 13 after the state letter.
    f.get(10)
        .zip(f.get(11))
        .map_or(0.0, |(u, s)| (u + s) / 100.0)
}

use omokage_video::{AudioConfig, Mp4Writer, RateControl, VideoConfig};

fn frame(size: u32, k: u32) -> Vec<u8> {
    let mut f = vec![0u8; (size * size * 4) as usize];
    let c = size as f32 / 2.0;
    let (cx, cy) = (
        c + 20.0 * (k as f32 * 0.2).sin(),
        c + 10.0 * (k as f32 * 0.3).cos(),
    );
    let mouth = 0.5 + 0.5 * (k as f32 * 0.9).sin();
    for y in 0..size {
        for x in 0..size {
            let (dx, dy) = ((x as f32 - cx) / c, (y as f32 - cy) / c);
            let r2 = dx * dx + dy * dy * 0.7;
            let i = ((y * size + x) * 4) as usize;
            let px = if r2 < 0.5 {
                let in_mouth = dy > 0.25 && dy < 0.25 + 0.12 * mouth && dx.abs() < 0.2;
                if in_mouth {
                    [90, 20, 30]
                } else {
                    let shade = (230.0 - 120.0 * r2 + 8.0 * ((x ^ y) & 7) as f32) as u8;
                    [
                        shade,
                        (shade as f32 * 0.8) as u8,
                        (shade as f32 * 0.7) as u8,
                    ]
                }
            } else {
                [40, 60, (80 + y * 60 / size) as u8]
            };
            f[i..i + 4].copy_from_slice(&[px[0], px[1], px[2], 255]);
        }
    }
    f
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let size: u32 = args.first().map_or(640, |s| s.parse().expect("size"));
    let n: u32 = args.get(1).map_or(250, |s| s.parse().expect("frames"));
    let rate = match args.get(2).map(String::as_str) {
        None | Some("default") => RateControl::default(),
        Some(s) if s.starts_with("qp") => RateControl::ConstantQp(s[2..].parse().expect("qpNN")),
        Some(s) => RateControl::Bitrate(s.parse().expect("bitrate")),
    };
    let audio_config = match args.get(3).map(String::as_str) {
        Some("opus") => AudioConfig::opus_48k(),
        _ => AudioConfig::aac_48k(),
    };
    let fps = 25;
    // 50 distinct pictures (2 s), cycled: keeps memory small while every frame differs from
    // the previous one.
    let frames: Vec<Vec<u8>> = (0..50.min(n)).map(|k| frame(size, k)).collect();
    let audio: Vec<f32> = (0..(n as usize * 48_000 / fps as usize))
        .map(|i| 0.3 * (i as f32 * 0.05).sin() * (i as f32 * 0.0003).sin())
        .collect();
    let path =
        std::env::temp_dir().join(format!("omokage-encode-bench-{}.mp4", std::process::id()));
    let config = VideoConfig {
        rate,
        ..VideoConfig::new(size, size, fps)
    };
    let (mut y, mut u, mut v) = (
        vec![0u8; (size * size) as usize],
        vec![0u8; (size * size / 4) as usize],
        vec![0u8; (size * size / 4) as usize],
    );
    let tc = Instant::now();
    let cc = cpu_seconds();
    for k in 0..n as usize {
        let f = &frames[k % frames.len()];
        omokage_video::rgba_to_i420(f, size as usize, size as usize, &mut y, &mut u, &mut v);
    }
    let convert_ms = tc.elapsed().as_secs_f64() * 1e3 / f64::from(n);
    let convert_cpu_ms = (cpu_seconds() - cc) * 1e3 / f64::from(n);
    println!(
        "RGBA -> I420 alone: {convert_ms:.2} ms/frame (CPU time {convert_cpu_ms:.2} ms/frame)"
    );
    let c0 = cpu_seconds();
    if std::env::var("BENCH_OPENH264_RGB").is_ok() {
        let mut yuv = openh264::formats::YUVBuffer::new(size as usize, size as usize);
        let cc = cpu_seconds();
        for k in 0..n as usize {
            let f = &frames[k % frames.len()];
            yuv.read_rgba8(openh264::formats::RgbaSliceU8::new(
                f,
                (size as usize, size as usize),
            ));
        }
        println!(
            "openh264 read_rgba8 (BT.601): CPU {:.2} ms/frame",
            (cpu_seconds() - cc) * 1e3 / f64::from(n)
        );
    }
    let t0 = Instant::now();
    let mut w = Mp4Writer::create(&path, config, Some(audio_config)).expect("create");
    for k in 0..n as usize {
        w.push_frame(&frames[k % frames.len()]).expect("frame");
    }
    w.push_audio(&audio).expect("audio");
    let t1 = Instant::now();
    let stats = w.finish().expect("finish");
    let t2 = Instant::now();
    let cpu_ms = (cpu_seconds() - c0) * 1e3;
    let video_ms = (t1 - t0).as_secs_f64() * 1e3;
    let finish_ms = (t2 - t1).as_secs_f64() * 1e3;
    println!(
        "{size}x{size}, {n} frames ({:.1} s at {fps} fps), {rate:?}, {:?}: video {:.2} ms/frame \
         (convert + H.264), audio+mux+write {finish_ms:.0} ms ({:.2} ms/frame), total {:.2} ms/frame; \
         CPU time {:.2} ms/frame; {:.0} kB ({:.0} kbit/s)",
        f64::from(n) / f64::from(fps),
        audio_config.codec,
        video_ms / f64::from(n),
        finish_ms / f64::from(n),
        (video_ms + finish_ms) / f64::from(n),
        cpu_ms / f64::from(n),
        stats.bytes as f64 / 1e3,
        stats.bytes as f64 * 8.0 / 1e3 / (f64::from(n) / f64::from(fps)),
    );
    let _ = std::fs::remove_file(&path);
}
