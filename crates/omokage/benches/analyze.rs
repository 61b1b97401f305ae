//! Analysis speed per second of speech: F0 extraction (Harvest), automatic alignment against
//! our own synthesis (including synthesizing the reference), and the single-utterance fit.
//!
//! `cargo bench -p omokage --bench analyze` (release build). Target: <= 0.3 s per second.

use std::time::{Duration, Instant};

use omokage::analysis::{TimingSource, fit_options};
use omokage::{Engine, SayOptions, styles};
use omokage_accent::FrontEnd;
use omokage_data::{Cache, StderrProgress, Voice as VoiceId};
use omokage_pitch::{Audio, PitchConfig, extract_f0};

const TEXT: &str = "東京駅から新幹線に乗って、京都と大阪を回り、夜には神戸で\
おいしいものを食べる予定ですが、天気が悪ければ、予定を変えるかもしれません。";

fn main() -> anyhow::Result<()> {
    let cache = Cache::new(None)?;
    let progress = StderrProgress::new();
    let front = FrontEnd::load(&cache.dictionary(&progress)?)?;
    let voice = omokage_synth::Voice::load(&cache.voice(VoiceId::Mei, &progress)?)?;
    let engine = Engine::from_parts(front, voice);
    let style = styles::default_style("mei");
    // The "recording": our own speech, slowed down and raised, so it differs from the
    // alignment reference.
    let rec = engine.say(
        TEXT,
        &SayOptions {
            style: style.clone(),
            speed: 0.9,
            pitch_shift_semitones: 2.0,
        },
    )?;
    let audio = Audio::from_samples(
        rec.plan.sample_rate_hz,
        rec.samples.iter().map(|&x| x as f64).collect(),
    );
    let seconds = audio.duration_s();
    let runs = 3;
    let (mut f0_best, mut prep_best, mut fit_best) = (Duration::MAX, Duration::MAX, Duration::MAX);
    for _ in 0..runs {
        let t0 = Instant::now();
        std::hint::black_box(extract_f0(&audio, &PitchConfig::default())?);
        let t1 = Instant::now();
        let prepared = engine.prepare_recording(&audio, TEXT, TimingSource::Align, &style)?;
        let t2 = Instant::now();
        let fit = omokage_style_fit::fit_utterance(&prepared.utterance, &fit_options(&style))?;
        let t3 = Instant::now();
        std::hint::black_box(fit);
        f0_best = f0_best.min(t1 - t0);
        prep_best = prep_best.min(t2 - t1);
        fit_best = fit_best.min(t3 - t2);
    }
    let per_s = |d: Duration| d.as_secs_f64() / seconds;
    println!("recording: {seconds:.2} s; best of {runs} runs, seconds per second of speech:");
    println!(
        "  F0 extraction (Harvest)                 {:.3}",
        per_s(f0_best)
    );
    println!(
        "  prepare (F0 + reference synthesis + alignment) {:.3}",
        per_s(prep_best)
    );
    println!(
        "  fit                                      {:.3}",
        per_s(fit_best)
    );
    println!(
        "  analysis total (prepare + fit)           {:.3}",
        per_s(prep_best + fit_best)
    );
    Ok(())
}
