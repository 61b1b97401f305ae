//! The F0 in the synthesized audio follows our model's contour: a real tracker (WORLD
//! Harvest) run on the output agrees with the `--f0` contour within 30 cents (median over
//! voiced frames).

mod common;

use omokage::SayOptions;
use omokage::styles::default_style;
use omokage_pitch::{Audio, PitchConfig, cents, extract_f0};

const SENTENCES: &[&str] = &[
    "今日はいい天気ですね。",
    "明日の会議は何時に始まりますか？",
    "東京駅から新幹線に乗って、京都と大阪を回り、夜には神戸でおいしいものを食べる予定です。",
    "彼女は毎朝六時に起きて、公園を走ります。",
    "ありがとうございました。",
    "2026年12月13日は日曜日です。",
];

/// Median absolute deviation in cents between the tracked and the model F0, over frames the
/// model voices that are at least `margin` frames away from a voicing edge, and the number of
/// frames compared.
fn median_cents(model_f0: &[f64], tracked: &[f64], margin: usize) -> (f64, usize) {
    let mut devs = Vec::new();
    for k in margin..model_f0.len().saturating_sub(margin) {
        let inside = (k - margin..=k + margin).all(|j| model_f0[j] > 0.0);
        if !inside {
            continue;
        }
        if let Some(&t) = tracked.get(k).filter(|&&t| t > 0.0) {
            devs.push(cents(t, model_f0[k]).abs());
        }
    }
    devs.sort_by(f64::total_cmp);
    let n = devs.len();
    (if n == 0 { f64::INFINITY } else { devs[n / 2] }, n)
}

fn check(options: &SayOptions, sentences: &[&str]) {
    let engine = common::engine();
    for text in sentences {
        let speech = engine.say(text, options).expect("synthesis");
        // the audio lasts the plan's duration, to the sample (a video renders its frames
        // from the plan before the audio exists)
        let planned = speech.plan.duration_s() * f64::from(speech.plan.sample_rate_hz);
        assert_eq!(speech.samples.len() as f64, planned.round(), "{text}");
        let audio = Audio::from_samples(
            speech.plan.sample_rate_hz,
            speech.samples.iter().map(|&s| s as f64).collect(),
        );
        let track = extract_f0(&audio, &PitchConfig::default()).expect("tracking");
        let (median, n) = median_cents(&speech.plan.f0_hz, &track.f0_hz, 4);
        let voiced = speech.plan.f0_hz.iter().filter(|&&f| f > 0.0).count();
        eprintln!("{text}: median {median:.1} cents over {n} of {voiced} voiced frames");
        assert!(
            n * 2 > voiced,
            "{text}: only {n} of {voiced} frames comparable"
        );
        assert!(median < 30.0, "{text}: median deviation {median:.1} cents");
    }
}

#[test]
fn output_f0_follows_the_model() {
    let options = SayOptions::new(default_style("mei"));
    check(&options, SENTENCES);
}

#[test]
fn pitch_shift_and_speed_are_followed_too() {
    let options = SayOptions {
        style: default_style("mei"),
        speed: 1.3,
        pitch_shift_semitones: -3.0,
    };
    check(&options, &SENTENCES[..2]);
}

#[test]
fn a_lower_style_gives_lower_speech_that_still_follows_the_model() {
    // A style with a 25 % lower base F0: the plan moves by exactly that (the model is linear
    // in ln Fb) and the audio follows the lowered plan.
    let mut low = default_style("mei");
    low.speaker.base_f0_hz *= 0.75;
    let lowered = SayOptions::new(low);
    let base = SayOptions {
        style: default_style("mei"),
        ..lowered.clone()
    };
    let engine = common::engine();
    let a = engine.plan(SENTENCES[0], &base).unwrap();
    let b = engine.plan(SENTENCES[0], &lowered).unwrap();
    for (x, y) in a.f0_hz.iter().zip(&b.f0_hz) {
        if *x > 0.0 {
            assert!((cents(*y, *x) - cents(0.75, 1.0)).abs() < 1e-6);
        }
    }
    check(&lowered, &SENTENCES[..3]);
}
