//! Speaking style end to end: a style's parameters come back from analysis-by-synthesis of
//! speech synthesized with it, and bad recordings give clear errors or unreliable flags.

mod common;

use omokage::SayOptions;
use omokage::analysis::TimingSource;
use omokage::styles::default_style;
use omokage_align::LabEntry;
use omokage_pitch::Audio;
use omokage_style_fit::{FitOptions, fit_style};

const TEXTS: &[&str] = &[
    "今日はいい天気ですね。",
    "明日の会議は何時に始まりますか？",
    "駅前の新しいパン屋は、朝七時から開いています。",
    "雨が降りそうなので、傘を持って行きましょう。",
    "猫と犬と、どちらが好きですか？",
];

fn known_style() -> omokage_f0model::style::Style {
    let mut s = default_style("mei");
    s.speaker.base_f0_hz = 280.0;
    s.speaker.rise_force = 0.30;
    s.speaker.fall_force = 0.25;
    s.nonlinguistic.declination_per_s = 0.20;
    s.nonlinguistic.question_rise = 0.70;
    s
}

#[test]
fn round_trip_recovers_the_style() {
    let engine = common::engine();
    let truth = known_style();
    let options = SayOptions::new(truth.clone());
    let mut utterances = Vec::new();
    for (i, text) in TEXTS.iter().enumerate() {
        let (audio, lab) = common::as_recording(&engine.say(text, &options).unwrap());
        // Half of them with the label file, half with automatic alignment.
        let timing = if i % 2 == 0 {
            TimingSource::Lab(&lab)
        } else {
            TimingSource::Align
        };
        let prepared = engine
            .prepare_recording(&audio, text, timing, &default_style("mei"))
            .unwrap();
        utterances.push(prepared.utterance);
    }
    let opts = FitOptions {
        prior: default_style("mei"),
        ..FitOptions::default()
    };
    let (fitted, reports) = fit_style(&utterances, &opts).unwrap();
    for r in &reports {
        assert!(r.reliable, "{r:?}");
        assert!(r.mean_abs_rel_dev_pct < 4.0, "{r:?}");
    }
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    let (f, t) = (&fitted.speaker, &truth.speaker);
    assert!(
        rel(f.base_f0_hz, t.base_f0_hz) < 0.05,
        "Fb {}",
        f.base_f0_hz
    );
    assert!(
        (f.rise_force - t.rise_force).abs() < 0.06,
        "A_H {}",
        f.rise_force
    );
    assert!(
        (f.fall_force - t.fall_force).abs() < 0.06,
        "A_L {}",
        f.fall_force
    );
    let (fnl, tnl) = (&fitted.nonlinguistic, &truth.nonlinguistic);
    assert!(
        (fnl.declination_per_s - tnl.declination_per_s).abs() < 0.05,
        "{fnl:?}"
    );
    assert!(
        (fnl.question_rise - tnl.question_rise).abs() < 0.2,
        "{fnl:?}"
    );
}

#[test]
fn a_recording_of_several_sentences_is_cut_into_sentences() {
    // Three sentences in one recording (our synthesis with a known style): each sentence's
    // piece is predicted by that style as well as the same sentence recorded alone.
    let engine = common::engine();
    let truth = known_style();
    let options = SayOptions::new(truth.clone());
    let text = TEXTS[..3].concat();
    let (audio, lab) = common::as_recording(&engine.say(&text, &options).unwrap());
    for (how, timing) in [
        ("label file", TimingSource::Lab(&lab)),
        ("aligned", TimingSource::Align),
    ] {
        let pieces = engine
            .prepare_recording_sentences(&audio, &text, timing, &default_style("mei"))
            .unwrap();
        assert_eq!(pieces.len(), 3, "{how}");
        for (piece, alone_text) in pieces.iter().zip(&TEXTS[..3]) {
            let (alone_audio, _) = common::as_recording(&engine.say(alone_text, &options).unwrap());
            let single = engine
                .prepare_recording(
                    &alone_audio,
                    alone_text,
                    TimingSource::Align,
                    &default_style("mei"),
                )
                .unwrap();
            let r = omokage_style_fit::evaluate_style(&truth, &piece.utterance);
            let r_alone = omokage_style_fit::evaluate_style(&truth, &single.utterance);
            println!(
                "{how}: {alone_text} {:.2} s: {:.2} % (alone {:.2} %)",
                piece.utterance.duration_s(),
                r.mean_abs_rel_dev_pct,
                r_alone.mean_abs_rel_dev_pct
            );
            assert!(r.reliable, "{how}: {r:?}");
            assert!(r.mean_abs_rel_dev_pct < 4.0, "{how}: {r:?}");
            assert!(
                (piece.utterance.duration_s() - single.utterance.duration_s()).abs() < 0.5,
                "{how}: piece {:.2} s, alone {:.2} s",
                piece.utterance.duration_s(),
                single.utterance.duration_s()
            );
        }
    }
}

#[test]
fn bad_recordings_are_errors_or_flagged() {
    let engine = common::engine();
    let style = default_style("mei");
    let text = "今日はいい天気ですね。";
    // Silence: no voiced frame -> an unreliable fit input, never a panic.
    let silent = Audio::from_samples(48_000, vec![0.0; 48_000 * 2]);
    match engine.prepare_recording(&silent, text, TimingSource::Align, &style) {
        Ok(p) => {
            let r = omokage_style_fit::evaluate_style(&style, &p.utterance);
            assert!(!r.reliable);
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
    // One sample: a clear error.
    let one = Audio::from_samples(48_000, vec![0.1]);
    let err = engine
        .prepare_recording(&one, text, TimingSource::Align, &style)
        .err()
        .expect("a 1-sample recording must fail");
    assert!(!err.to_string().is_empty());
    // A label file of another sentence: the mismatch is named.
    let lab = vec![LabEntry {
        start_s: 0.0,
        end_s: 0.5,
        symbol: "a".into(),
    }];
    let speech = engine.say(text, &SayOptions::new(style.clone())).unwrap();
    let audio = Audio::from_samples(48_000, speech.samples.iter().map(|&x| x as f64).collect());
    let err = engine
        .prepare_recording(&audio, text, TimingSource::Lab(&lab), &style)
        .err()
        .expect("mismatched labels must fail");
    assert!(err.to_string().contains("disagree"), "{err}");
}

#[test]
fn tokyo_and_osaka_presets_differ_as_documented() {
    let engine = common::engine();
    let text = "雨が降りそうなので、傘を持って行きましょう。";
    let plan = |name: &str| {
        let style = omokage::styles::resolve(Some(name), "mei").unwrap();
        engine.plan(text, &SayOptions::new(style)).unwrap()
    };
    let (tokyo, osaka) = (plan("tokyo"), plan("osaka"));
    let range_st = |f: &[f64]| {
        let v: Vec<f64> = f.iter().copied().filter(|&x| x > 0.0).collect();
        let (lo, hi) = v
            .iter()
            .fold((f64::MAX, 0.0f64), |(l, h), &x| (l.min(x), h.max(x)));
        12.0 * (hi / lo).log2()
    };
    let steepest_fall = |f: &[f64]| {
        f.windows(2)
            .filter(|w| w[0] > 0.0 && w[1] > 0.0)
            .map(|w| 1200.0 * (w[0] / w[1]).log2())
            .fold(0.0, f64::max)
    };
    assert!(range_st(&osaka.f0_hz) > range_st(&tokyo.f0_hz) + 1.0);
    assert!(steepest_fall(&osaka.f0_hz) > steepest_fall(&tokyo.f0_hz) * 1.2);
    // The first accent phrase starts higher in Osaka (high-start realisation).
    let first = |f: &[f64]| f.iter().copied().find(|&x| x > 0.0).unwrap();
    assert!(first(&osaka.f0_hz) > first(&tokyo.f0_hz) * 1.05);
}

#[test]
fn noise_wrong_transcripts_and_huge_recordings_are_flagged_or_refused() {
    let engine = common::engine();
    let style = default_style("mei");
    // White noise (deterministic): not speech, so the fit input must be unreliable.
    let mut x = 12345u64;
    let noise: Vec<f64> = (0..48_000 * 2)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x as f64 / u64::MAX as f64 - 0.5) * 0.5
        })
        .collect();
    let noise = Audio::from_samples(48_000, noise);
    let p = engine
        .prepare_recording(
            &noise,
            "今日はいい天気ですね。",
            TimingSource::Align,
            &style,
        )
        .unwrap();
    let unreliable = p.alignment.as_ref().is_some_and(|a| !a.reliable)
        || !omokage_style_fit::evaluate_style(&style, &p.utterance).reliable;
    assert!(unreliable, "noise was taken for speech");

    // Speech of another sentence, aligned to this transcript: the alignment says so.
    let other = engine
        .say(
            "電車が遅れたので、会議に間に合いませんでした。",
            &SayOptions::new(style.clone()),
        )
        .unwrap();
    let audio = Audio::from_samples(48_000, other.samples.iter().map(|&s| s as f64).collect());
    let p = engine
        .prepare_recording(
            &audio,
            "今日はいい天気ですね。",
            TimingSource::Align,
            &style,
        )
        .unwrap();
    assert!(
        !p.alignment.unwrap().reliable,
        "a mismatched transcript was not flagged"
    );

    // Two hours of audio: refused with a clear error before any heavy work.
    let long = Audio::from_samples(2_000, vec![0.0; 2_000 * 7_200]);
    let err = engine
        .prepare_recording(&long, "今日はいい天気ですね。", TimingSource::Align, &style)
        .err()
        .expect("a two-hour recording must be refused");
    assert!(!err.to_string().is_empty());
}
