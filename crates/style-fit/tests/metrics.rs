//! Eq. 1 and the other figures; reliability flags on bad input.

mod common;

use common::{Lcg, corpus, observe, sentence, style_ln_f0, style_s};
use omokage_style_fit::{
    FitError, FitOptions, Reliability, Unreliable, Utterance, evaluate_style, fit_report,
    fit_style, fit_utterance, voiced_vowel_mask,
};

#[test]
fn eq1_signed_cancels_where_absolute_does_not() {
    let obs = vec![200.0; 40];
    // +5 % on the first half, -5 % on the second.
    let model: Vec<f64> = (0..40)
        .map(|k| (200.0f64 * if k < 20 { 1.05 } else { 0.95 }).ln())
        .collect();
    let mask = vec![true; 40];
    let r = fit_report(&model, &obs, &mask, None, &Reliability::default());
    assert_eq!(r.n_voiced_vowel_frames, 40);
    assert!(
        r.signed_rel_dev_pct.abs() < 1e-9,
        "{}",
        r.signed_rel_dev_pct
    );
    assert!((r.mean_abs_rel_dev_pct - 5.0).abs() < 1e-9);
    assert!(r.signed_rel_dev_pct.abs() < r.mean_abs_rel_dev_pct);
    // 1200 log2(1.05) = 84.5 cents, 1200 log2(0.95) = -88.8 cents.
    let want = ((84.4672f64.powi(2) + 88.8003f64.powi(2)) / 2.0).sqrt();
    assert!((r.rmse_cents - want).abs() < 0.01, "{}", r.rmse_cents);
    assert_eq!(r.vuv_disagreement_pct, None);
    // A constant observed F0: correlation undefined, flagged.
    assert_eq!(r.correlation_ln_f0, None);
    assert!(!r.reliable);
}

#[test]
fn eq1_signed_equals_absolute_for_a_one_sided_error() {
    let obs: Vec<f64> = (0..50).map(|k| 150.0 + k as f64).collect();
    let model: Vec<f64> = obs.iter().map(|f| (f * 1.02).ln()).collect();
    let r = fit_report(&model, &obs, &[true; 50], None, &Reliability::default());
    assert!((r.signed_rel_dev_pct - 2.0).abs() < 1e-9);
    assert!((r.mean_abs_rel_dev_pct - 2.0).abs() < 1e-9);
    assert!((r.correlation_ln_f0.unwrap() - 1.0).abs() < 1e-9);
    assert!(r.reliable, "{:?}", r.reasons);
}

#[test]
fn vuv_disagreement_counts_differing_frames() {
    let obs = [0.0, 100.0, 100.0, 0.0];
    let model_voiced = [true, true, false, false];
    let r = fit_report(
        &[4.6; 4],
        &obs,
        &[false; 4],
        Some(&model_voiced),
        &Reliability::default(),
    );
    assert_eq!(r.vuv_disagreement_pct, Some(50.0));
    assert_eq!(r.n_voiced_vowel_frames, 0);
    assert!(!r.reliable);
}

#[test]
fn mask_keeps_voiced_frames_inside_vowels_only() {
    // Frames at 0, 5, ..., 45 ms. Vowel [10, 30) ms, consonant [30, 40) ms; frame 20 ms unvoiced.
    let mut f0 = vec![120.0; 10];
    f0[4] = 0.0;
    let m = voiced_vowel_mask(&[(0.030, 0.040, false), (0.010, 0.030, true)], &f0);
    let on: Vec<usize> = (0..10).filter(|&k| m[k]).collect();
    assert_eq!(on, vec![2, 3, 5]);
}

fn utterance() -> Utterance {
    let mut rng = Lcg(21);
    let s = sentence(&mut rng, 2, false);
    observe(&s, &style_ln_f0(&style_s(), &s), 0.01, &mut rng)
}

fn assert_finite(fit: &omokage_style_fit::UtteranceFit) {
    let r = &fit.report;
    for v in [
        r.signed_rel_dev_pct,
        r.mean_abs_rel_dev_pct,
        r.rmse_cents,
        fit.speaker.base_f0_hz,
        fit.speaker.rise_force,
        fit.speaker.fall_force,
    ] {
        assert!(v.is_finite());
    }
    assert!(fit.model_ln_f0.iter().all(|v| v.is_finite()));
    assert!(r.correlation_ln_f0.is_none_or(f64::is_finite));
}

#[test]
fn all_unvoiced_input_is_flagged_not_an_error() {
    let mut u = utterance();
    u.observed_f0_hz.iter_mut().for_each(|f| *f = 0.0);
    u.voiced_vowel.iter_mut().for_each(|m| *m = false);
    let fit = fit_utterance(&u, &FitOptions::default()).unwrap();
    assert_finite(&fit);
    assert!(!fit.report.reliable);
    assert!(matches!(
        fit.report.reasons[0],
        Unreliable::TooFewVoicedVowelFrames { got: 0, .. }
    ));
    assert_eq!(
        fit_style(&[u.clone()], &FitOptions::default()),
        Err(FitError::NoUsableData { utterances: 1 })
    );
    assert!(!evaluate_style(&style_s(), &u).reliable);
}

#[test]
fn five_voiced_frames_are_flagged() {
    let mut u = utterance();
    let keep: Vec<usize> = (0..u.n_frames)
        .filter(|&k| u.voiced_vowel[k])
        .take(5)
        .collect();
    for k in 0..u.n_frames {
        if !keep.contains(&k) {
            u.observed_f0_hz[k] = 0.0;
        }
    }
    u.voiced_vowel = voiced_vowel_mask(&[(0.0, 100.0, true)], &u.observed_f0_hz);
    assert_eq!(u.voiced_vowel.iter().filter(|&&m| m).count(), 5);
    let fit = fit_utterance(&u, &FitOptions::default()).unwrap();
    assert_finite(&fit);
    assert!(!fit.report.reliable);
    assert!(
        fit.report
            .reasons
            .iter()
            .any(|r| matches!(r, Unreliable::TooFewVoicedVowelFrames { got: 5, min: 20 }))
    );
}

#[test]
fn random_noise_f0_is_flagged() {
    let mut u = utterance();
    let mut rng = Lcg(99);
    u.observed_f0_hz = (0..u.n_frames)
        .map(|_| 80.0 + 320.0 * rng.uniform())
        .collect();
    u.voiced_vowel = vec![true; u.n_frames];
    let fit = fit_utterance(&u, &FitOptions::default()).unwrap();
    assert_finite(&fit);
    eprintln!("{:?}", fit.report);
    assert!(!fit.report.reliable);
    assert!(
        fit.report
            .reasons
            .iter()
            .any(|r| matches!(r, Unreliable::ErraticF0 { .. }))
    );
    // A joint fit leaves the noise out and still fits the good utterances.
    let mut utts = corpus(&style_s(), 3, 4, 0.01);
    utts.push(u);
    let (_, reports) = fit_style(&utts, &FitOptions::default()).unwrap();
    assert!(
        reports[..3]
            .iter()
            .all(|r| r.reliable && r.mean_abs_rel_dev_pct < 1.2)
    );
    assert!(!reports[3].reliable);
}

#[test]
fn non_finite_and_negative_f0_are_unvoiced_and_length_errors_are_typed() {
    let mut u = utterance();
    u.observed_f0_hz[10] = f64::NAN;
    u.observed_f0_hz[11] = -3.0;
    let m = voiced_vowel_mask(&[(0.0, 100.0, true)], &u.observed_f0_hz);
    assert!(!m[10] && !m[11]);
    u.voiced_vowel.pop();
    assert!(matches!(
        fit_utterance(&u, &FitOptions::default()),
        Err(FitError::LengthMismatch {
            what: "voiced_vowel",
            ..
        })
    ));
    let r = evaluate_style(&style_s(), &u);
    assert!(!r.reliable);
    assert!(matches!(r.reasons[0], Unreliable::InvalidInput { .. }));
}

#[test]
fn too_long_utterance_is_a_typed_error() {
    let u = utterance();
    let opts = FitOptions {
        max_utterance_s: 1.0,
        ..Default::default()
    };
    assert!(matches!(
        fit_utterance(&u, &opts),
        Err(FitError::TooLong { index: 0, .. })
    ));
}

#[test]
fn report_serialises_with_descriptive_keys() {
    let u = utterance();
    let r = evaluate_style(&style_s(), &u);
    let json = serde_json::to_string(&r).unwrap();
    for key in [
        "mean_abs_rel_dev_pct",
        "signed_rel_dev_pct",
        "rmse_cents",
        "correlation_ln_f0",
        "vuv_disagreement_pct",
        "n_voiced_vowel_frames",
        "reliable",
    ] {
        assert!(json.contains(key), "{key} missing in {json}");
    }
    // The style that made it predicts it to the noise floor.
    assert!(r.mean_abs_rel_dev_pct < 1.0 && r.reliable, "{r:?}");
}
