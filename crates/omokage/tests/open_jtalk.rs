//! Analysis-by-synthesis on speech from an independent engine: Debian's `open_jtalk` with
//! its own F0 (both voices), timed by its own label output. Closed fit <= 4 % mean absolute
//! relative deviation on voiced vowel frames; a style learned from 10 utterances of a
//! speaker predicts 10 held-out ones better than the default style by >= 25 %, and the
//! accent-phrase rules never predict worse than the plain rules.
//!
//! Needs `open_jtalk` and its dictionary (`.ci/run` installs Debian's `open-jtalk` and
//! `open-jtalk-mecab-naist-jdic`); set OMOKAGE_SKIP_OPEN_JTALK=1 to skip where it cannot be.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use omokage::analysis::TimingSource;
use omokage::styles::default_style;
use omokage_align::LabEntry;
use omokage_data::Voice as VoiceId;
use omokage_style_fit::{
    FitOptions, PhraseFit, Utterance, evaluate_style, fit_style, fit_utterance,
};

const DIC: &str = "/var/lib/mecab/dic/open-jtalk/naist-jdic";

const SENTENCES: &[&str] = &[
    "今日はいい天気ですね。",
    "明日の会議は何時に始まりますか？",
    "駅前の新しいパン屋は、朝七時から開いています。",
    "私の弟は、去年から大阪の大学に通っています。",
    "この資料を読んでおいてください。",
    "本当にそれでいいんですか？",
    "雨が降りそうなので、傘を持って行きましょう。",
    "山の上から見る景色は、とてもきれいでした。",
    "猫と犬と、どちらが好きですか？",
    "電車が遅れたので、会議に間に合いませんでした。",
    "日曜日には、家族で公園に行くつもりです。",
    "ありがとうございました。",
    "図書館で借りた本を、今日中に返さなければなりません。",
    "それは誰のかばんですか？",
    "冬になると、この川には白い鳥がたくさん来ます。",
    "新しい携帯電話は、とても使いやすいです。",
    "週末は友達と映画を見に行きました。",
    "その店は何時まで開いていますか？",
    "母が作ってくれた料理は、いつもおいしいです。",
    "来年の春には、京都へ旅行に行きたいと思っています。",
];

fn available() -> bool {
    if Command::new("open_jtalk").arg("-h").output().is_ok() && Path::new(DIC).is_dir() {
        return true;
    }
    if std::env::var_os("OMOKAGE_SKIP_OPEN_JTALK").is_some() && std::env::var_os("CI").is_none() {
        eprintln!("SKIPPED: open_jtalk is not installed (OMOKAGE_SKIP_OPEN_JTALK is set)");
        return false;
    }
    panic!(
        "open_jtalk or its dictionary is missing: apt-get install open-jtalk \
         open-jtalk-mecab-naist-jdic (or set OMOKAGE_SKIP_OPEN_JTALK=1)"
    );
}

/// Speaks `text` with open_jtalk; returns the WAV path and its phoneme labels.
fn open_jtalk(
    dir: &Path,
    name: &str,
    text: &str,
    voice: &Path,
    extra: &[&str],
) -> (PathBuf, Vec<LabEntry>) {
    let txt = dir.join(format!("{name}.txt"));
    let wav = dir.join(format!("{name}.wav"));
    let trace = dir.join(format!("{name}.trace"));
    std::fs::write(&txt, text).unwrap();
    let status = Command::new("open_jtalk")
        .args(["-x", DIC, "-m"])
        .arg(voice)
        .args(extra)
        .arg("-ow")
        .arg(&wav)
        .arg("-ot")
        .arg(&trace)
        .arg(&txt)
        .status()
        .unwrap();
    assert!(status.success());
    let trace = std::fs::read_to_string(&trace).unwrap();
    let labels = trace
        .lines()
        .skip_while(|l| !l.starts_with("[Output label]"))
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| {
            let mut f = l.split_whitespace();
            let (s, e, label) = (f.next()?, f.next()?, f.next()?);
            let ph = label.split('-').nth(1)?.split('+').next()?;
            Some(LabEntry {
                start_s: s.parse::<f64>().ok()? * 1e-7,
                end_s: e.parse::<f64>().ok()? * 1e-7,
                symbol: ph.to_string(),
            })
        })
        .collect();
    (wav, labels)
}

fn utterances(voice: VoiceId, extra: &[&str], tag: &str) -> Vec<Utterance> {
    let engine = common::engine();
    let voice_file = common::cache().voice(voice, &omokage_data::Quiet).unwrap();
    let dir = std::env::temp_dir().join(format!("omokage-oj-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let prior = default_style(voice.name());
    let out = SENTENCES
        .iter()
        .enumerate()
        .map(|(i, text)| {
            let (wav, lab) = open_jtalk(&dir, &format!("{i:02}"), text, &voice_file, extra);
            let audio = omokage_pitch::read_wav(&wav).unwrap();
            engine
                .prepare_recording(&audio, text, TimingSource::Lab(&lab), &prior)
                .unwrap_or_else(|e| panic!("{text}: {e}"))
                .utterance
        })
        .collect();
    let _ = std::fs::remove_dir_all(&dir);
    out
}

fn mean_dev(reports: &[omokage_style_fit::FitReport]) -> f64 {
    reports.iter().map(|r| r.mean_abs_rel_dev_pct).sum::<f64>() / reports.len() as f64
}

#[test]
fn closed_fit_on_open_jtalk_speech_with_both_voices() {
    if !available() {
        return;
    }
    for voice in [VoiceId::Mei, VoiceId::Nitech] {
        let utts = utterances(voice, &[], voice.name());
        let opts = FitOptions {
            prior: default_style(voice.name()),
            ..omokage::analysis::fit_options(&default_style(voice.name()))
        };
        let reports: Vec<_> = utts[..10]
            .iter()
            .map(|u| fit_utterance(u, &opts).unwrap().report)
            .collect();
        let dev = mean_dev(&reports);
        eprintln!(
            "{}: closed fit, mean abs rel deviation {dev:.2} % over 10 utterances",
            voice.name()
        );
        for r in &reports {
            assert!(r.reliable, "{r:?}");
        }
        assert!(dev <= 4.0, "{}: {dev:.2} %", voice.name());
    }
}

#[test]
fn a_learned_style_transfers_to_new_sentences() {
    if !available() {
        return;
    }
    // Three speakers whose styles differ: Mei raised 3 semitones with exaggerated
    // intonation, Mei lowered 3 semitones with slightly livelier intonation, nitech lowered
    // 2 semitones with flattened intonation. The issue asks for at least two.
    let speakers: [(VoiceId, &[&str], &str); 3] = [
        (VoiceId::Mei, &["-fm", "3", "-jf", "1.6"], "mei-high-lively"),
        (VoiceId::Mei, &["-fm", "-3", "-jf", "1.2"], "mei-low"),
        (VoiceId::Nitech, &["-fm", "-2", "-jf", "0.6"], "nitech-flat"),
    ];
    let mut failures = Vec::new();
    let mut worse = Vec::new();
    for (voice, extra, tag) in speakers {
        let utts = utterances(voice, extra, tag);
        let (train, test) = utts.split_at(10);
        let opts = FitOptions {
            prior: default_style(voice.name()),
            ..FitOptions::default()
        };
        let (learned, _) = fit_style(train, &opts).unwrap();
        let plain_opts = FitOptions {
            phrase_rules: PhraseFit::Off,
            ..opts.clone()
        };
        let (plain, _) = fit_style(train, &plain_opts).unwrap();
        let default = default_style(voice.name());
        let learned_dev = mean_dev(
            &test
                .iter()
                .map(|u| evaluate_style(&learned, u))
                .collect::<Vec<_>>(),
        );
        let default_dev = mean_dev(
            &test
                .iter()
                .map(|u| evaluate_style(&default, u))
                .collect::<Vec<_>>(),
        );
        let plain_dev = mean_dev(
            &test
                .iter()
                .map(|u| evaluate_style(&plain, u))
                .collect::<Vec<_>>(),
        );
        eprintln!(
            "{tag}: held-out mean abs rel deviation: learned {learned_dev:.2} % (plain rules \
             {plain_dev:.2} %), default {default_dev:.2} %"
        );
        // The accent-phrase rules never cost more than a tenth of a point on a speaker.
        if learned_dev > plain_dev + 0.1 {
            worse.push(format!(
                "{tag}: with phrase rules {learned_dev:.2} % vs plain rules {plain_dev:.2} %"
            ));
        }
        if learned_dev > 0.75 * default_dev {
            failures.push(format!(
                "{tag}: learned {learned_dev:.2} % vs default {default_dev:.2} %"
            ));
        }
    }
    assert!(
        failures.len() <= 1,
        "fewer than two speakers improved by 25 %: {failures:?}"
    );
    assert!(worse.is_empty(), "{worse:?}");
}
