//! The single-utterance fit with a free smooth curve.

mod common;

use common::{Lcg, observe, sentence, style_ln_f0, style_s};
use omokage_f0model::generate;
use omokage_style_fit::{FitOptions, fit_utterance};

#[test]
fn free_fit_follows_a_contour_outside_the_model_family_smoothly() {
    let mut rng = Lcg(11);
    let s = sentence(&mut rng, 2, false);
    // The style's contour plus a slow sinusoid on ln F0 (period 1.3 s, +-6 %): not something
    // the rules make, and not exactly reachable through the channels either.
    let ln: Vec<f64> = style_ln_f0(&style_s(), &s)
        .iter()
        .enumerate()
        .map(|(k, v)| v + 0.06 * (2.0 * std::f64::consts::PI * k as f64 * 0.005 / 1.3).sin())
        .collect();
    let utt = observe(&s, &ln, 0.005, &mut rng);
    let fit = fit_utterance(&utt, &FitOptions::default()).unwrap();
    let r = &fit.report;
    eprintln!("{r:#?}\n{:#?}", fit.speaker);
    assert!(r.mean_abs_rel_dev_pct < 2.0, "{}", r.mean_abs_rel_dev_pct);
    assert!(r.reliable);
    // Smooth: knot second differences stay small, and the curve is bounded.
    let second: f64 = fit
        .knots
        .windows(3)
        .map(|w| (w[0].1 - 2.0 * w[1].1 + w[2].1).abs())
        .fold(0.0, f64::max);
    eprintln!("max knot second difference {second:.4}");
    assert!(second < 0.15, "{second}");
    assert!(fit.nonlinguistic.values.iter().all(|v| v.abs() < 1.0));
    // Identifiability: the curve has zero mean over the speech span.
    let first = utt.linguistic.moras[0].start_s - 0.1;
    let last = utt.linguistic.moras.last().unwrap().end_s;
    let span: Vec<f64> = (0..utt.n_frames)
        .filter(|&k| {
            let t = k as f64 * 0.005;
            t >= first && t <= last
        })
        .map(|k| fit.nonlinguistic.values[k])
        .collect();
    let mean = span.iter().sum::<f64>() / span.len() as f64;
    assert!(mean.abs() < 1e-9, "{mean}");
}

#[test]
fn free_fit_contour_is_what_generate_makes() {
    let mut rng = Lcg(5);
    let s = sentence(&mut rng, 1, true);
    let utt = observe(&s, &style_ln_f0(&style_s(), &s), 0.01, &mut rng);
    let fit = fit_utterance(&utt, &FitOptions::default()).unwrap();
    let again = generate(
        &fit.speaker,
        &utt.linguistic,
        &fit.nonlinguistic,
        utt.n_frames,
    )
    .unwrap()
    .ln_f0;
    assert_eq!(again, fit.model_ln_f0);
    assert!(fit.report.mean_abs_rel_dev_pct < 1.5, "{:?}", fit.report);
    assert!(fit.speaker.validate().is_ok());
}
