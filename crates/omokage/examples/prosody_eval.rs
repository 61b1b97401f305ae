//! Held-out prediction of speakers' pitch by learned styles: the figures of the speaking-style
//! fidelity work.
//!
//! `cargo run --release -p omokage --example prosody_eval -- DIR [SPEAKER...]`
//!
//! `DIR` holds one folder per speaker of `NN.wav` + `NN.txt` (as `tools/prosody-speakers/`
//! makes them). For every speaker the recordings are analysed once (F0, alignment against
//! our synthesis), then styles are learned on the first 3, 5, 10 and 20 of sentences 01-20,
//! with the plain rules and with the accent-phrase rules, and each predicts sentences 21-30
//! on their own (aligned) timing. Printed per speaker and training size: mean absolute
//! relative deviation (%) and RMSE (cents) over the held-out voiced vowel frames, the seconds
//! the fit took, the new style's figure on its own training sentences and the shrinkage
//! its cross-validation chose.
//!
//! For experiments: `REFERENCE=nitech` aligns against the male voice (default mei),
//! `MAX_RATE=R` raises the rates' upper bound to R /s, `MIN_FORCE=F` raises the lower bound
//! of `A_H` and `A_L` to F log-Hz (0.1: 8.1-12.3 % held out from 10 sentences, better on six
//! speakers and 0.6 points worse on kokoro_jf_alpha), `SHOW_STYLE=1` prints the styles
//! learned from 20 sentences, `DIAGNOSE=1` each held-out sentence's error with and without
//! its mean offset, `TRAIN_SIZES=10,20` learns from those sizes only,
//! `PHRASE_RATE_SEARCH=N` searches the rates again with the phrase rules on
//! (`FitOptions::phrase_rate_search`; 20: held-out from 10 sentences 7.87-12.33 %, a mean
//! over the 7 speakers of 10.24 -> 10.10 %, from 20 9.41 -> 9.25 %, better on 9 of the 14
//! figures, at about twice the fit time), and `ANALYSIS_CACHE=DIR` keeps each speaker's
//! analysed recordings in `DIR/SPEAKER.json` and reads them back on later runs (for
//! repeated experiments on the fit alone: delete the folder when the analysis changes).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use omokage::analysis::fit_options;
use omokage::{Engine, styles};
use omokage_accent::FrontEnd;
use omokage_data::{Cache, StderrProgress, Voice as VoiceId};
use omokage_style_fit::{FitReport, PhraseFit, Utterance, evaluate_style, fit_style};

const TRAIN_SIZES: [usize; 4] = [3, 5, 10, 20];
const TEST: std::ops::Range<usize> = 21..31;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = PathBuf::from(
        args.first()
            .context("usage: prosody_eval DIR [SPEAKER...]")?,
    );
    let mut speakers: Vec<String> = args[1..].to_vec();
    if speakers.is_empty() {
        for e in
            std::fs::read_dir(&dir).with_context(|| format!("cannot read {}", dir.display()))?
        {
            let e = e?;
            let name = e.file_name().to_string_lossy().into_owned();
            if e.file_type()?.is_dir() && !name.starts_with('.') {
                speakers.push(name);
            }
        }
        speakers.sort();
    }
    let cache = Cache::new(None)?;
    let progress = StderrProgress::new();
    let front = FrontEnd::load(&cache.dictionary(&progress)?)?;
    let reference = std::env::var("REFERENCE").unwrap_or_else(|_| "mei".into());
    let voice_id: VoiceId = reference
        .parse()
        .map_err(|_| anyhow::anyhow!("unknown voice {reference}"))?;
    let voice = omokage_synth::Voice::load(&cache.voice(voice_id, &progress)?)?;
    let engine = Engine::from_parts(front, voice);
    let prior = styles::resolve(None, &reference)?;
    println!(
        "{:<24} {:>3} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}",
        "speaker", "n", "old %", "new %", "old ct", "new ct", "fit s", "own %", "shrink"
    );
    for speaker in &speakers {
        let folder = dir.join(speaker);
        let started = Instant::now();
        let cached = std::env::var_os("ANALYSIS_CACHE")
            .map(|d| PathBuf::from(d).join(format!("{speaker}.json")));
        let utts: Vec<Option<Utterance>> = match &cached {
            Some(path) if path.exists() => serde_json::from_slice(&std::fs::read(path)?)
                .with_context(|| format!("cannot read {}", path.display()))?,
            _ => {
                let utts = (1..TEST.end)
                    .map(|i| prepare(&engine, &folder, i, &prior))
                    .collect::<Result<Vec<_>>>()?;
                if let Some(path) = &cached {
                    std::fs::create_dir_all(path.parent().context("cache folder")?)?;
                    std::fs::write(path, serde_json::to_vec(&utts)?)?;
                }
                utts
            }
        };
        let speech_s: f64 = utts.iter().flatten().map(|u| u.duration_s()).sum();
        let analyse_s = started.elapsed().as_secs_f64();
        let train_all: Vec<Utterance> = utts[..20].iter().flatten().cloned().collect();
        let test: Vec<Utterance> = utts[TEST.start - 1..TEST.end - 1]
            .iter()
            .flatten()
            .cloned()
            .collect();
        let sizes: Vec<usize> = match std::env::var("TRAIN_SIZES") {
            Ok(v) => v
                .split(',')
                .map(|n| n.trim().parse())
                .collect::<Result<_, _>>()?,
            Err(_) => TRAIN_SIZES.to_vec(),
        };
        for n in sizes {
            let train = &train_all[..n.min(train_all.len())];
            let mut row = Vec::new();
            let mut fit_s = 0.0;
            let mut own = 0.0;
            let mut chosen = String::new();
            for mode in [PhraseFit::Off, PhraseFit::Auto] {
                let mut opts = fit_options(&prior);
                opts.phrase_rules = mode;
                if let Ok(v) = std::env::var("MAX_RATE") {
                    let v: f64 = v.parse()?;
                    opts.ranges.rise_rate.1 = v;
                    opts.ranges.fall_rate.1 = v;
                }
                if let Ok(v) = std::env::var("PHRASE_RATE_SEARCH") {
                    opts.phrase_rate_search = v.parse()?;
                }
                if let Ok(v) = std::env::var("MIN_FORCE") {
                    let v: f64 = v.parse()?;
                    opts.ranges.rise_force.0 = v;
                    opts.ranges.fall_force.0 = v;
                }
                let t = Instant::now();
                let (style, fitted) = fit_style(train, &opts)?;
                fit_s = t.elapsed().as_secs_f64();
                own = pooled(&fitted).0;
                chosen = style
                    .description
                    .split("shrinkage ")
                    .nth(1)
                    .unwrap_or("off")
                    .to_string();
                let reports: Vec<FitReport> =
                    test.iter().map(|u| evaluate_style(&style, u)).collect();
                row.push(pooled(&reports));
                if n == 20 && std::env::var_os("SHOW_STYLE").is_some() {
                    eprintln!("{speaker} {mode:?}:\n{}", toml::to_string(&style)?);
                }
                if n == 20 && std::env::var_os("DIAGNOSE").is_some() {
                    for (u, r) in test.iter().zip(&reports) {
                        diagnose(&style, u, r)?;
                    }
                }
            }
            println!(
                "{:<24} {n:>3} {:>8.2} {:>8.2} {:>8.1} {:>8.1} {fit_s:>8.2} {own:>8.2} {chosen:>8}",
                speaker, row[0].0, row[1].0, row[0].1, row[1].1
            );
        }
        eprintln!(
            "{speaker}: analysed {} recordings ({speech_s:.1} s) in {analyse_s:.1} s",
            utts.iter().flatten().count()
        );
    }
    Ok(())
}

/// Prints one held-out sentence's error and what is left of it once its mean offset is
/// taken out (how much of the error is the sentence's register).
fn diagnose(style: &omokage_f0model::style::Style, u: &Utterance, r: &FitReport) -> Result<()> {
    let (contour, _) = style.contour(&u.linguistic, &u.shape)?;
    let d: Vec<f64> = (0..u.n_frames)
        .filter(|&k| u.voiced_vowel[k] && u.observed_f0_hz[k] > 0.0)
        .map(|k| contour.ln_f0[k] - u.observed_f0_hz[k].ln())
        .collect();
    let mean = d.iter().sum::<f64>() / d.len().max(1) as f64;
    let rest = d
        .iter()
        .map(|x| ((x - mean).exp() - 1.0).abs())
        .sum::<f64>()
        / d.len().max(1) as f64;
    let cents = 1200.0 / std::f64::consts::LN_2;
    eprintln!(
        "  {:>6.2} %  offset {:>+7.1} ct  without offset {:>6.2} %  ({} frames, {:.1} s, {} phrases{})",
        r.mean_abs_rel_dev_pct,
        mean * cents,
        100.0 * rest,
        d.len(),
        u.duration_s(),
        u.shape.phrases.len(),
        if u.shape.question { ", question" } else { "" }
    );
    Ok(())
}

/// Mean absolute relative deviation (%) and RMSE (cents) pooled over the reports' voiced
/// vowel frames.
fn pooled(reports: &[FitReport]) -> (f64, f64) {
    let (mut dev, mut sq, mut n) = (0.0, 0.0, 0.0);
    for r in reports {
        let k = r.n_voiced_vowel_frames as f64;
        if k == 0.0 || !r.mean_abs_rel_dev_pct.is_finite() {
            continue;
        }
        dev += r.mean_abs_rel_dev_pct * k;
        sq += r.rmse_cents.powi(2) * k;
        n += k;
    }
    (dev / n, (sq / n).sqrt())
}

fn prepare(
    engine: &Engine,
    folder: &Path,
    i: usize,
    prior: &omokage_f0model::style::Style,
) -> Result<Option<Utterance>> {
    let wav = folder.join(format!("{i:02}.wav"));
    let txt = folder.join(format!("{i:02}.txt"));
    if !wav.exists() {
        return Ok(None);
    }
    let text =
        std::fs::read_to_string(&txt).with_context(|| format!("cannot read {}", txt.display()))?;
    let audio =
        omokage_pitch::read_wav(&wav).with_context(|| format!("cannot read {}", wav.display()))?;
    let p = engine
        .prepare_recording(
            &audio,
            text.trim(),
            omokage::analysis::TimingSource::Align,
            prior,
        )
        .with_context(|| format!("cannot analyse {}", wav.display()))?;
    Ok(Some(p.utterance))
}
