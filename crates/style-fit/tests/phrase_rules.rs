//! The accent-phrase rules: a speaker whose phrases differ by their features (downstep after
//! an accented phrase, a higher sentence-initial phrase, a stronger final fall, longer
//! phrases rising higher) is learned from 16 synthetic utterances and predicts 12 new ones
//! better than the plain rules can; with no phrase effect in the data the rules stay near 0.

mod common;

use common::{corpus, style_s};
use omokage_f0model::style::{PhraseCoefficients, PhraseRules, Style};
use omokage_style_fit::{FitOptions, FitReport, PhraseFit, Utterance, evaluate_style, fit_style};

fn phrasal() -> Style {
    Style {
        phrases: PhraseRules {
            rise_gain: PhraseCoefficients {
                after_accented: -0.35,
                sentence_initial: 0.25,
                length: 0.2,
                ..Default::default()
            },
            fall_gain: PhraseCoefficients {
                sentence_final: 0.6,
                ..Default::default()
            },
            level: PhraseCoefficients {
                after_pause: 0.06,
                ..Default::default()
            },
            ..Default::default()
        },
        ..style_s()
    }
}

fn held_out(style: &Style, test: &[Utterance]) -> f64 {
    let r: Vec<FitReport> = test.iter().map(|u| evaluate_style(style, u)).collect();
    r.iter().map(|r| r.mean_abs_rel_dev_pct).sum::<f64>() / r.len() as f64
}

/// Styles learned from `train` with the plain rules and with the phrase rules, and their
/// held-out figures on `test` (%).
fn plain_and_rich(train: &[Utterance], test: &[Utterance]) -> (Style, Style, f64, f64) {
    let plain_opts = FitOptions {
        phrase_rules: PhraseFit::Off,
        ..FitOptions::default()
    };
    let (plain, _) = fit_style(train, &plain_opts).unwrap();
    let (rich, _) = fit_style(train, &FitOptions::default()).unwrap();
    let (p, r) = (held_out(&plain, test), held_out(&rich, test));
    eprintln!("held out: plain rules {p:.2} %, phrase rules {r:.2} %");
    (plain, rich, p, r)
}

#[test]
fn phrase_rules_are_learned_and_predict_new_sentences() {
    let truth = phrasal();
    let train = corpus(&truth, 16, 11, 0.01);
    let test = corpus(&truth, 12, 12, 0.01);
    let (plain, rich, p, r) = plain_and_rich(&train, &test);
    eprintln!("{:?}", rich.phrases);
    assert!(plain.phrases.is_neutral());
    // The noise floor of 1 % jitter is 0.8 %.
    assert!(r < 1.3, "phrase rules predict to {r:.2} %");
    assert!(r < 0.6 * p, "plain {p:.2} %, phrase rules {r:.2} %");
    // The fit writes additive forces (log-Hz); as a share of the learned amplitudes they
    // are the truth's relative gains.
    let got = rich.phrases.rise_force.after_accented / rich.speaker.rise_force;
    assert!((got + 0.35).abs() < 0.12, "downstep {got}");
    let got = rich.phrases.fall_force.sentence_final / rich.speaker.fall_force;
    assert!((got - 0.6).abs() < 0.25, "final fall {got}");
}

#[test]
fn without_phrase_effects_the_rules_stay_small_and_do_no_harm() {
    let truth = style_s();
    let train = corpus(&truth, 12, 21, 0.01);
    let test = corpus(&truth, 8, 22, 0.01);
    let (_, rich, p, r) = plain_and_rich(&train, &test);
    assert!(r < p + 0.1, "plain {p:.2} %, phrase rules {r:.2} %");
    for (c, amplitude) in [
        (rich.phrases.rise_force, rich.speaker.rise_force),
        (rich.phrases.fall_force, rich.speaker.fall_force),
    ] {
        for v in c.to_array() {
            assert!(v.abs() < 0.15 * amplitude, "{:?}", rich.phrases);
        }
    }
    assert!(rich.phrases.rise_gain.to_array().iter().all(|&v| v == 0.0));
}

#[test]
fn a_style_with_phrase_rules_survives_toml() {
    let style = phrasal();
    let text = toml::to_string(&style).unwrap();
    assert!(text.contains("[phrases.rise_gain]"), "{text}");
    let back: Style = toml::from_str(&text).unwrap();
    assert_eq!(back, style);
    // An old style file (no [phrases]) loads with neutral rules and writes none.
    let plain: Style = toml::from_str(&toml::to_string(&style_s()).unwrap()).unwrap();
    assert!(plain.phrases.is_neutral());
    assert!(!toml::to_string(&plain).unwrap().contains("phrases"));
    // A misspelt feature is refused.
    let bad = "[phrases.rise_gain]\nafter_acented = 0.1\n";
    assert!(toml::from_str::<Style>(bad).is_err());
}

#[test]
fn negative_forces_and_the_second_rate_search_are_learned() {
    // The last High mora of each breath group driven below zero (a force of -0.15 log-Hz),
    // more fall on a last Low one: learned with their signs, and predicted.
    let mut truth = style_s();
    truth.phrases.rise_force.group_final = -(truth.speaker.rise_force + 0.15);
    truth.phrases.fall_force.group_final = 0.2;
    let train = corpus(&truth, 16, 31, 0.01);
    let test = corpus(&truth, 12, 32, 0.01);
    let (_, rich, p, r) = plain_and_rich(&train, &test);
    assert!(
        r < 1.3 && r < 0.6 * p,
        "plain {p:.2} %, phrase rules {r:.2} %"
    );
    let want = truth.phrases.rise_force.group_final;
    let got = rich.phrases.rise_force.group_final;
    assert!(
        (got - want).abs() < 0.1,
        "rise_force.group_final {got}, truth {want}"
    );
    let searched = FitOptions {
        phrase_rate_search: 20,
        ..FitOptions::default()
    };
    let (again, _) = fit_style(&train, &searched).unwrap();
    let s = held_out(&again, &test);
    eprintln!("with the second rate search {s:.2} %");
    assert!(s < 1.3, "with the second rate search {s:.2} %");
}
