//! A learned style on a speaker whose pitch is not HMM-generated: the neural voice
//! Kokoro-82M (`jf_nezumi`, made by `tools/prosody-speakers/make_speakers.py` from PyPI
//! packages into the target folder once). Timing by alignment, as `learn` times a user's
//! recordings. A style learned from sentences 01-10 predicts sentences 21-30 better with the
//! accent-phrase rules than with the plain rules alone, and both far better than the
//! default style.
//!
//! Needs `python3` with `venv` and `pip` and access to PyPI (about 520 MB of packages, made
//! once); skipped where they are missing unless `CI` is set.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use omokage::analysis::TimingSource;
use omokage::styles::default_style;
use omokage_style_fit::{FitOptions, FitReport, PhraseFit, Utterance, evaluate_style, fit_style};

const SPEAKER: &str = "kokoro_jf_nezumi";

fn speakers_dir() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join("prosody-speakers")
}

/// Makes the speaker's 30 recordings (once) and returns its folder, or `None` when the tool
/// is missing outside CI.
fn make_speaker() -> Option<PathBuf> {
    let found = Command::new("python3")
        .args(["-c", "import venv, ensurepip"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !common::tool_available(
        "python3 with venv",
        found,
        "apt-get install python3-venv (PyPI access is needed too)",
    ) {
        return None;
    }
    let dir = speakers_dir();
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools/prosody-speakers/make_speakers.py");
    let status = Command::new("python3")
        .arg(&script)
        .arg(&dir)
        .args(["--speakers", SPEAKER, "--sentences", "30"])
        .status()
        .expect("run make_speakers.py");
    assert!(status.success(), "make_speakers.py failed: {status}");
    Some(dir.join(SPEAKER))
}

fn utterance(folder: &Path, i: usize) -> Utterance {
    let wav = folder.join(format!("{i:02}.wav"));
    let text = std::fs::read_to_string(folder.join(format!("{i:02}.txt"))).unwrap();
    let audio = omokage_pitch::read_wav(&wav).unwrap();
    common::engine()
        .prepare_recording(
            &audio,
            text.trim(),
            TimingSource::Align,
            &default_style("mei"),
        )
        .unwrap_or_else(|e| panic!("{}: {e}", wav.display()))
        .utterance
}

fn held_out(style: &omokage_f0model::style::Style, test: &[Utterance]) -> (f64, f64) {
    let reports: Vec<FitReport> = test.iter().map(|u| evaluate_style(style, u)).collect();
    let frames: f64 = reports.iter().map(|r| r.n_voiced_vowel_frames as f64).sum();
    let pct = reports
        .iter()
        .map(|r| r.mean_abs_rel_dev_pct * r.n_voiced_vowel_frames as f64)
        .sum::<f64>()
        / frames;
    let cents = (reports
        .iter()
        .map(|r| r.rmse_cents.powi(2) * r.n_voiced_vowel_frames as f64)
        .sum::<f64>()
        / frames)
        .sqrt();
    (pct, cents)
}

#[test]
fn phrase_rules_predict_a_neural_voice_better_than_the_plain_rules() {
    let Some(folder) = make_speaker() else {
        return;
    };
    let train: Vec<Utterance> = (1..=10).map(|i| utterance(&folder, i)).collect();
    let test: Vec<Utterance> = (21..=30).map(|i| utterance(&folder, i)).collect();
    let prior = default_style("mei");
    let opts = omokage::analysis::fit_options(&prior);
    let (rich, _) = fit_style(&train, &opts).unwrap();
    let plain_opts = FitOptions {
        phrase_rules: PhraseFit::Off,
        ..opts.clone()
    };
    let (plain, _) = fit_style(&train, &plain_opts).unwrap();
    let (r, r_ct) = held_out(&rich, &test);
    let (p, p_ct) = held_out(&plain, &test);
    let (d, d_ct) = held_out(&prior, &test);
    eprintln!(
        "{SPEAKER}, 10 sentences learned, 10 held out: phrase rules {r:.2} % ({r_ct:.0} cents), \
         plain rules {p:.2} % ({p_ct:.0} cents), default style {d:.2} % ({d_ct:.0} cents)"
    );
    assert!(
        !rich.phrases.is_neutral(),
        "the phrase rules were not learned"
    );
    // Measured: 8.6 % against 10.3 % (plain) and 17 % (default).
    assert!(
        r < 0.92 * p,
        "phrase rules {r:.2} % vs plain rules {p:.2} %"
    );
    assert!(r < 9.5, "phrase rules {r:.2} %");
    assert!(p < 0.75 * d, "plain rules {p:.2} % vs default {d:.2} %");
}
