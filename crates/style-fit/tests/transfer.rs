//! Transfer: a style learned from 10 utterances predicts 10 new sentences.

mod common;

use common::{corpus, mean_abs, style_s};
use omokage_f0model::style::Style;
use omokage_style_fit::{FitOptions, cross_validate, evaluate_style, fit_style};

#[test]
fn learned_style_predicts_held_out_sentences_better_than_the_default() {
    let truth = style_s();
    let train = corpus(&truth, 10, 100, 0.01);
    let test = corpus(&truth, 10, 200, 0.01); // other seeds: new shapes and moras
    let (style, _) = fit_style(&train, &FitOptions::default()).unwrap();
    let learned: Vec<_> = test.iter().map(|u| evaluate_style(&style, u)).collect();
    let default: Vec<_> = test
        .iter()
        .map(|u| evaluate_style(&Style::default(), u))
        .collect();
    let (l, d) = (mean_abs(&learned), mean_abs(&default));
    eprintln!("held out: learned {l:.2} %, default {d:.2} %");
    assert!(l <= 0.75 * d, "learned {l} vs default {d}");
    assert!(l < 1.2, "{l}");
    assert!(learned.iter().all(|r| r.reliable));
}

#[test]
fn learned_style_beats_a_close_default_too() {
    // A speaker who differs from the default in the rules, not in the level: the default
    // speaker constants and a steeper, question-happy style.
    let mut truth = Style::default();
    truth.nonlinguistic.declination_per_s = 0.3;
    truth.nonlinguistic.accent_phrase_reset = 0.15;
    truth.nonlinguistic.final_lowering = 0.25;
    truth.nonlinguistic.question_rise = 0.9;
    truth.speaker.rise_force = 0.25;
    let train = corpus(&truth, 10, 300, 0.01);
    let test = corpus(&truth, 10, 400, 0.01);
    let (style, _) = fit_style(&train, &FitOptions::default()).unwrap();
    let l = mean_abs(
        &test
            .iter()
            .map(|u| evaluate_style(&style, u))
            .collect::<Vec<_>>(),
    );
    let d = mean_abs(
        &test
            .iter()
            .map(|u| evaluate_style(&Style::default(), u))
            .collect::<Vec<_>>(),
    );
    eprintln!("held out (close default): learned {l:.2} %, default {d:.2} %");
    assert!(l <= 0.75 * d, "learned {l} vs default {d}");
}

#[test]
fn cross_validation_reports_every_utterance() {
    let utts = corpus(&style_s(), 6, 500, 0.01);
    let reports = cross_validate(&utts, 3);
    assert_eq!(reports.len(), 6);
    let m = mean_abs(&reports);
    eprintln!("3-fold cross-validated mean abs deviation {m:.2} %");
    assert!(m < 1.2, "{m}");
    assert!(reports.iter().all(|r| r.reliable));
    // Leave-one-out when folds >= count; one utterance cannot be cross-validated.
    assert_eq!(cross_validate(&utts[..3], 10).len(), 3);
    let single = cross_validate(&utts[..1], 2);
    assert!(!single[0].reliable);
}
