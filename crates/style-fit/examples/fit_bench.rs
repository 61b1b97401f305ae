//! Analysis time per second of speech, for the single-utterance free fit and the joint style
//! fit, on synthetic utterances (the tests' generator).
//!
//! ```text
//! CARGO_TARGET_DIR=/work/target-stylefit cargo run --release -p omokage-style-fit --example fit_bench
//! ```

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use common::{corpus, style_s};
use omokage_style_fit::{FitOptions, fit_style, fit_utterance};

fn main() {
    let utts = corpus(&style_s(), 10, 42, 0.01);
    let speech_s: f64 = utts.iter().map(|u| u.duration_s()).sum();
    let opts = FitOptions::default();

    // Warm-up, then the best of three runs (the machine is shared).
    let mut free = f64::INFINITY;
    let mut mean_dev = 0.0;
    for _ in 0..3 {
        let t0 = Instant::now();
        mean_dev = 0.0;
        for u in &utts {
            mean_dev += fit_utterance(u, &opts).unwrap().report.mean_abs_rel_dev_pct;
        }
        free = free.min(t0.elapsed().as_secs_f64());
    }
    let mut joint = f64::INFINITY;
    for _ in 0..3 {
        let t0 = Instant::now();
        fit_style(&utts, &opts).unwrap();
        joint = joint.min(t0.elapsed().as_secs_f64());
    }
    println!("{} utterances, {speech_s:.1} s of speech", utts.len());
    println!(
        "fit_utterance (free curve): {:.4} s per second of speech (mean abs dev {:.2} %)",
        free / speech_s,
        mean_dev / utts.len() as f64
    );
    println!(
        "fit_style (joint, all 10): {:.4} s per second of speech",
        joint / speech_s
    );
}
