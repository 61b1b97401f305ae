//! Alignment time per second of speech (release build):
//!
//! ```text
//! cargo run --release -p omokage-align --example align_bench [-- RUNS]
//! ```
//!
//! Synthesizes five sentences with Mei (the reference, speed 1.0) and nitech (the
//! "recording", speed 1.1; the realistic cross-voice case), then times `align_audio` (MFCC
//! of both, every reference warp, DTW) and plain `align` on precomputed features.

use std::time::Instant;

use omokage::styles::default_style;
use omokage::{Engine, SayOptions};
use omokage_align::{AlignConfig, MfccConfig, align, align_audio, mfcc};
use omokage_data::{Cache, StderrProgress, Voice};

const SENTENCES: &[&str] = &[
    "今日はいい天気ですね。",
    "明日の会議は何時に始まりますか？",
    "東京駅から新幹線に乗って、京都と大阪を回り、夜には神戸でおいしいものを食べる予定です。",
    "彼女は毎朝六時に起きて、公園を走ります。",
    "ありがとうございました。",
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let runs: usize = std::env::args().nth(1).map_or(Ok(5), |a| a.parse())?;
    let cache = Cache::new(None)?;
    let dict = cache.dictionary(&StderrProgress::new())?;
    let load = |v: Voice| -> Result<Engine, Box<dyn std::error::Error>> {
        Ok(Engine::load(
            &dict,
            &cache.voice(v, &StderrProgress::new())?,
        )?)
    };
    let (mei, nitech) = (load(Voice::Mei)?, load(Voice::Nitech)?);
    let opts = |voice: &str, speed: f64| SayOptions {
        style: default_style(voice),
        speed,
        pitch_shift_semitones: 0.0,
    };
    let mut pairs = Vec::new();
    let mut speech_s = 0.0;
    for text in SENTENCES {
        let r = mei.say(text, &opts("mei", 1.0))?;
        let x = nitech.say(text, &opts("nitech", 1.1))?;
        let f = |s: &[f32]| s.iter().map(|&v| f64::from(v)).collect::<Vec<f64>>();
        let b: Vec<f64> = r.plan.phonemes[1..].iter().map(|p| p.start_s).collect();
        speech_s += x.samples.len() as f64 / f64::from(x.plan.sample_rate_hz);
        pairs.push((f(&x.samples), f(&r.samples), b));
    }
    let m = MfccConfig::default();
    let a = AlignConfig::default();

    let start = Instant::now();
    for _ in 0..runs {
        for (rec, reference, b) in &pairs {
            std::hint::black_box(align_audio(rec, 48_000, reference, 48_000, b, &m, &a)?);
        }
    }
    let full = start.elapsed().as_secs_f64() / runs as f64;

    let feats: Vec<_> = pairs
        .iter()
        .map(|(rec, reference, b)| (mfcc(rec, 48_000, &m), mfcc(reference, 48_000, &m), b))
        .collect();
    let start = Instant::now();
    for _ in 0..runs {
        for (rec, reference, b) in &feats {
            std::hint::black_box(align(rec, reference, b, &a)?);
        }
    }
    let dtw = start.elapsed().as_secs_f64() / runs as f64;

    let start = Instant::now();
    for _ in 0..runs {
        for (rec, _, _) in &pairs {
            std::hint::black_box(mfcc(rec, 48_000, &m));
        }
    }
    let features = start.elapsed().as_secs_f64() / runs as f64;

    println!("{speech_s:.1} s of recorded speech (48 kHz), {runs} runs");
    println!(
        "align_audio ({} warps): {:.4} s per second of speech",
        a.warps.len(),
        full / speech_s
    );
    println!(
        "mfcc (recording only): {:.4} s per second",
        features / speech_s
    );
    println!(
        "align on features (one DTW): {:.4} s per second",
        dtw / speech_s
    );
    Ok(())
}
