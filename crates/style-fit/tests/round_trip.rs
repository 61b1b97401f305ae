//! Round trip: F0 generated from a known style on synthetic utterances (1 % jitter, unvoiced
//! consonants, devoiced moras, pauses), fitted back.

mod common;

use common::{corpus, mean_abs, style_s};
use omokage_f0model::style::Style;
use omokage_style_fit::{FitOptions, fit_style};

/// `(name, truth, fitted, tolerance)`: absolute tolerances in the parameter's unit.
fn errors(truth: &Style, fitted: &Style) -> Vec<(&'static str, f64, f64, f64)> {
    let (a, b) = (&truth.speaker, &fitted.speaker);
    let (n, m) = (&truth.nonlinguistic, &fitted.nonlinguistic);
    vec![
        // Fb within 2 %.
        (
            "base_f0_hz",
            a.base_f0_hz,
            b.base_f0_hz,
            0.02 * a.base_f0_hz,
        ),
        ("rise_force", a.rise_force, b.rise_force, 0.02),
        ("fall_force", a.fall_force, b.fall_force, 0.02),
        // Rates within 10 %.
        ("rise_rate", a.rise_rate, b.rise_rate, 0.1 * a.rise_rate),
        ("fall_rate", a.fall_rate, b.fall_rate, 0.1 * a.fall_rate),
        ("lead_s", a.lead_s, b.lead_s, 0.005),
        ("phrase_start", n.phrase_start, m.phrase_start, 1e-12),
        (
            "declination_per_s",
            n.declination_per_s,
            m.declination_per_s,
            0.02,
        ),
        (
            "later_phrase_step",
            n.later_phrase_step,
            m.later_phrase_step,
            0.02,
        ),
        (
            "accent_phrase_reset",
            n.accent_phrase_reset,
            m.accent_phrase_reset,
            0.02,
        ),
        ("final_lowering", n.final_lowering, m.final_lowering, 0.02),
        // The question rise is seen on the last mora of 2 questions only.
        ("question_rise", n.question_rise, m.question_rise, 0.1),
        (
            "question_rise_s",
            n.question_rise_s,
            m.question_rise_s,
            0.03,
        ),
    ]
}

#[test]
fn style_round_trip_recovers_every_parameter_within_tolerance() {
    let truth = style_s();
    // 8 utterances, 1 or 2 breath groups, utterances 2 and 5 are questions.
    let utts = corpus(&truth, 8, 7, 0.01);
    assert!(utts.iter().filter(|u| u.shape.question).count() >= 2);
    let (fitted, reports) = fit_style(&utts, &FitOptions::default()).unwrap();
    let mut bad = Vec::new();
    for (name, t, f, tol) in errors(&truth, &fitted) {
        eprintln!(
            "{name:20} truth {t:9.4} fitted {f:9.4} error {:+.4} (tol {tol})",
            f - t
        );
        if (f - t).abs() > tol {
            bad.push(name);
        }
    }
    assert!(bad.is_empty(), "out of tolerance: {bad:?}");
    // Against the noisy observation: the noise floor of 1 % gaussian jitter is 0.8 %.
    let m = mean_abs(&reports);
    eprintln!("mean abs rel dev vs observed {m:.3} %");
    assert!(m < 1.0, "{m}");
    assert!(reports.iter().all(|r| r.reliable));
    // Against the clean truth: the fitted contour is within 0.3 % of the true one.
    let mut worst: f64 = 0.0;
    for u in &utts {
        let n = fitted.nonlinguistic.curve(&u.shape).unwrap();
        let got = omokage_f0model::generate(&fitted.speaker, &u.linguistic, &n, u.n_frames)
            .unwrap()
            .ln_f0;
        let n = truth.nonlinguistic.curve(&u.shape).unwrap();
        let want = omokage_f0model::generate(&truth.speaker, &u.linguistic, &n, u.n_frames)
            .unwrap()
            .ln_f0;
        let dev = (0..u.n_frames)
            .filter(|&k| u.voiced_vowel[k])
            .map(|k| ((got[k] - want[k]).exp() - 1.0).abs())
            .sum::<f64>()
            / u.voiced_vowel.iter().filter(|&&m| m).count() as f64;
        worst = worst.max(dev * 100.0);
    }
    eprintln!("worst mean abs deviation from the clean truth {worst:.3} %");
    assert!(worst < 0.3, "{worst}");
}

#[test]
fn style_fit_is_deterministic() {
    let utts = corpus(&style_s(), 4, 3, 0.01);
    let a = fit_style(&utts, &FitOptions::default()).unwrap();
    let b = fit_style(&utts, &FitOptions::default()).unwrap();
    assert_eq!(a, b);
}
