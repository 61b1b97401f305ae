//! Compares a style's F0 with the HTS voice's own F0 on a few sentences: mean level and range
//! (in semitones) and the mean absolute relative deviation on voiced frames.
//!
//! `cargo run --release -p omokage --example style_vs_voice -- [mei|nitech] [STYLE.toml]`

use omokage::{Engine, SayOptions, styles};
use omokage_accent::FrontEnd;
use omokage_data::{Cache, StderrProgress, Voice as VoiceId};

const SENTENCES: &[&str] = &[
    "今日はいい天気ですね。",
    "明日の会議は何時に始まりますか？",
    "東京駅から新幹線に乗って、京都と大阪を回り、夜には神戸でおいしいものを食べる予定です。",
    "彼女は毎朝六時に起きて、公園を走ります。",
    "ありがとうございました。",
    "この資料を読んでおいてください。",
    "駅前の新しいパン屋は、朝七時から開いています。",
    "本当にそれでいいんですか？",
];

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let voice_name = args.get(1).map_or("mei", String::as_str);
    let voice_id: VoiceId = voice_name
        .parse()
        .map_err(|_| anyhow::anyhow!("unknown voice {voice_name}"))?;
    let style = styles::resolve(args.get(2).map(String::as_str), voice_name)?;
    let cache = Cache::new(None)?;
    let progress = StderrProgress::new();
    let front = FrontEnd::load(&cache.dictionary(&progress)?)?;
    let voice = omokage_synth::Voice::load(&cache.voice(voice_id, &progress)?)?;
    let engine = Engine::from_parts(front, voice);
    let options = SayOptions::new(style);
    let st = |v: &[f64]| {
        let l: Vec<f64> = v.iter().filter(|&&f| f > 0.0).map(|f| f.ln()).collect();
        let mean = l.iter().sum::<f64>() / l.len() as f64;
        let sd = (l.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / l.len() as f64).sqrt();
        (mean.exp(), sd * 12.0 / std::f64::consts::LN_2)
    };
    let mut total_dev = 0.0;
    let mut total_n = 0usize;
    println!(
        "{:<12} {:>9} {:>9} {:>9} {:>9} {:>8}",
        "sentence", "ours Hz", "voice Hz", "ours st", "voice st", "dev %"
    );
    for (i, text) in SENTENCES.iter().enumerate() {
        let plan = engine.plan(text, &options)?;
        let voice_f0 = plan.voice_f0_hz();
        let (om, os) = st(&plan.f0_hz);
        let (vm, vs) = st(&voice_f0);
        let mut dev = 0.0;
        let mut n = 0;
        for (a, b) in plan.f0_hz.iter().zip(&voice_f0) {
            if *a > 0.0 && *b > 0.0 {
                dev += ((a - b) / b).abs();
                n += 1;
            }
        }
        total_dev += dev;
        total_n += n;
        println!(
            "{:<12} {om:>9.1} {vm:>9.1} {os:>9.2} {vs:>9.2} {:>8.2}",
            i + 1,
            100.0 * dev / n as f64
        );
        if std::env::var_os("DUMP").is_some() {
            let path = format!("/tmp/f0_{voice_name}_{i}.tsv");
            let rows: String = plan
                .f0_hz
                .iter()
                .zip(&voice_f0)
                .enumerate()
                .map(|(k, (a, b))| format!("{:.3}\t{a:.2}\t{b:.2}\n", k as f64 * plan.frame_s))
                .collect();
            std::fs::write(path, rows)?;
        }
    }
    println!(
        "mean abs relative deviation from the voice's own F0: {:.2} %",
        100.0 * total_dev / total_n as f64
    );
    Ok(())
}
