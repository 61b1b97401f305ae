//! Synthesis speed on a ~10 s sentence: analysis, planning (durations, F0) and vocoding, with
//! the dictionary and voice already loaded (as a server would hold them).
//!
//! `cargo bench -p omokage --bench synth` (release build). Prints the real-time factor
//! (processing time / audio duration) of each stage, best of several runs.

use std::time::{Duration, Instant};

use omokage::{Engine, SayOptions, styles};
use omokage_accent::FrontEnd;
use omokage_data::{Cache, StderrProgress, Voice as VoiceId};

/// About 10 s of speech with the Mei voice.
pub const TEXT: &str = "東京駅から新幹線に乗って、京都と大阪を回り、夜には神戸で\
おいしいものを食べる予定ですが、天気が悪ければ、予定を変えるかもしれません。";

fn main() -> anyhow::Result<()> {
    let cache = Cache::new(None)?;
    let progress = StderrProgress::new();
    let load = Instant::now();
    let front = FrontEnd::load(&cache.dictionary(&progress)?)?;
    let voice = omokage_synth::Voice::load(&cache.voice(VoiceId::Mei, &progress)?)?;
    let engine = Engine::from_parts(front, voice);
    let load = load.elapsed();
    let options = SayOptions::new(styles::default_style("mei"));
    let runs = 10;
    let mut best = [Duration::MAX; 3];
    let mut audio_s = 0.0;
    for _ in 0..runs {
        let t0 = Instant::now();
        let text = engine.front_end().analyze(TEXT)?;
        let t1 = Instant::now();
        let plan = engine.plan_text(&text, &options)?;
        let t2 = Instant::now();
        audio_s = plan.duration_s();
        let speech = engine.speak(plan)?;
        let t3 = Instant::now();
        std::hint::black_box(&speech.samples);
        for (b, d) in best.iter_mut().zip([t1 - t0, t2 - t1, t3 - t2]) {
            *b = (*b).min(d);
        }
    }
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    let total = best.iter().sum::<Duration>();
    println!(
        "audio: {audio_s:.2} s; dictionary + voice load: {:.0} ms",
        ms(load)
    );
    println!("best of {runs} runs:");
    println!("  text analysis   {:>7.1} ms", ms(best[0]));
    println!("  plan (HTS + F0) {:>7.1} ms", ms(best[1]));
    println!("  vocoding        {:>7.1} ms", ms(best[2]));
    println!(
        "  synthesis total {:>7.1} ms  real-time factor {:.4}",
        ms(total),
        total.as_secs_f64() / audio_s
    );
    Ok(())
}
