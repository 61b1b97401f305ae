//! Measures the real-time factor (processing time / audio duration) of
//! `extract_f0`, one thread.
//!
//! ```text
//! cargo run --release -p omokage-pitch --example pitch_rtf -- [SECONDS [RATE_HZ [RUNS]]]
//! cargo run --release -p omokage-pitch --example pitch_rtf -- --wav FILE.wav
//! ```
//!
//! Without `--wav` it synthesizes speech-like audio (default 20 s at 48 kHz):
//! 300 ms voiced stretches with a moving F0 between 90 and 260 Hz, separated
//! by 100 ms of faint noise. It prints the RTF of each method (best of RUNS,
//! default 3)
//! and the process's peak resident memory.

use std::f64::consts::TAU;
use std::time::Instant;

use omokage_pitch::{Audio, Method, PitchConfig, extract_f0, read_wav};

fn speech_like(fs: u32, seconds: f64) -> Audio {
    let n = (seconds * f64::from(fs)) as usize;
    let mut phase = 0.0f64;
    let mut rng = 0x9e37_79b9_7f4a_7c15u64;
    let samples = (0..n)
        .map(|i| {
            let t = i as f64 / f64::from(fs);
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            let noise = (rng >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
            let voiced = t % 0.4 < 0.3;
            let f0 = 175.0 + 85.0 * (TAU * 0.7 * t).sin() * (TAU * 0.13 * t).cos();
            phase = (phase + TAU * f0 / f64::from(fs)) % TAU;
            let mut s = 0.0;
            if voiced {
                for h in 1..=20 {
                    if f64::from(h) * f0 < 0.45 * f64::from(fs) {
                        s += (phase * f64::from(h)).sin() / f64::from(h);
                    }
                }
            }
            0.1 * s + 0.001 * noise
        })
        .collect();
    Audio::from_samples(fs, samples)
}

fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let runs: usize = args.get(2).map_or(Ok(3), |s| s.parse())?;
    let audio = if args.first().map(String::as_str) == Some("--wav") {
        read_wav(args.get(1).ok_or("--wav needs a file")?)?
    } else {
        let seconds = args.first().map_or(Ok(20.0), |s| s.parse())?;
        let fs = args.get(1).map_or(Ok(48_000), |s| s.parse())?;
        speech_like(fs, seconds)
    };
    let duration = audio.duration_s();
    println!(
        "audio: {duration:.1} s at {} Hz; peak RSS before analysis {:.0} MB",
        audio.sample_rate_hz,
        peak_rss_mb().unwrap_or(f64::NAN)
    );
    for method in [Method::Harvest, Method::Dio] {
        let config = PitchConfig {
            method,
            ..PitchConfig::default()
        };
        let mut best = f64::INFINITY;
        let mut voiced = 0.0;
        for _ in 0..runs.max(1) {
            let start = Instant::now();
            let track = extract_f0(&audio, &config)?;
            best = best.min(start.elapsed().as_secs_f64());
            voiced = track.f0_hz.iter().filter(|&&f| f > 0.0).count() as f64 / track.len() as f64;
        }
        println!(
            "{method:?}: {best:.3} s for {duration:.1} s of audio: RTF {:.4} \
             ({:.0}% frames voiced); peak RSS so far {:.0} MB",
            best / duration,
            voiced * 100.0,
            peak_rss_mb().unwrap_or(f64::NAN)
        );
    }
    Ok(())
}
