//! Makes a long "recording" and its transcript for measuring alignment at length:
//!
//! ```text
//! cargo run --release -p omokage-align --example long_recording -- MINUTES OUT.wav OUT.txt
//! ```
//!
//! Sentences (a list of 40, cycled, each with a seeded speed between 0.9 and 1.2) spoken by
//! our male nitech voice, joined with seeded pauses of 0.2 to 1.2 s, low-passed and
//! decimated to 16 kHz, 16-bit mono WAV; the transcript is the sentences in order. The
//! reference `omokage lipsync` aligns it to is the Mei voice, so this is the cross-voice
//! case. Then, for example:
//!
//! ```text
//! /usr/bin/time -v target/release/omokage lipsync OUT.wav --text-file OUT.txt \
//!     --display-plan plan.json
//! ```

use std::io::Write;

use omokage::styles::default_style;
use omokage::{Engine, SayOptions};
use omokage_data::{Cache, StderrProgress, Voice};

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
    "すみません、駅はどちらですか？",
    "子供たちは庭でサッカーをしています。",
    "昨日の夜は、遅くまで仕事をしていました。",
    "この道をまっすぐ行くと、右側に病院があります。",
    "コーヒーと紅茶、どちらになさいますか？",
    "彼女は毎朝六時に起きて、公園を走ります。",
    "先生の話はとても分かりやすかったです。",
    "窓を開けてもいいですか？",
    "夏休みには、海で泳ぐのが楽しみです。",
    "この荷物を明日までに届けてください。",
    "兄は銀行で働いています。",
    "台風が近づいているので、外出は控えてください。",
    "お昼ご飯は何を食べましたか？",
    "駐車場は建物の裏にあります。",
    "新しい先生は、とても優しい人です。",
    "今朝は寒くて、なかなか起きられませんでした。",
    "郵便局は九時から五時まで開いています。",
    "来週の土曜日に、引っ越しをする予定です。",
    "秋になると、木の葉が赤や黄色に変わります。",
    "来月、東京で大きな展示会が開かれます。",
];

/// xorshift64*: a seeded uniform number in [0, 1).
fn uniform(state: &mut u64) -> f64 {
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
}

/// 48 kHz to 16 kHz: 7 kHz windowed-sinc low-pass (97 taps), every third sample.
fn to_16k(x: &[f32]) -> Vec<f64> {
    const HALF: i64 = 48;
    let cutoff = 7000.0 / 48000.0;
    let pi = std::f64::consts::PI;
    let taps: Vec<f64> = (-HALF..=HALF)
        .map(|k| {
            let t = k as f64;
            let sinc = if k == 0 {
                2.0 * cutoff
            } else {
                (2.0 * pi * cutoff * t).sin() / (pi * t)
            };
            sinc * (0.5 + 0.5 * (pi * t / (HALF as f64 + 1.0)).cos())
        })
        .collect();
    (0..x.len() / 3)
        .map(|o| {
            let c = (3 * o) as i64;
            let mut acc = 0.0;
            for (k, &h) in taps.iter().enumerate() {
                let i = c + k as i64 - HALF;
                if i >= 0 && (i as usize) < x.len() {
                    acc += h * f64::from(x[i as usize]);
                }
            }
            acc
        })
        .collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, minutes, wav, txt] = args.as_slice() else {
        return Err("usage: long_recording MINUTES OUT.wav OUT.txt".into());
    };
    let minutes: f64 = minutes.parse()?;
    let cache = Cache::new(None)?;
    let dict = cache.dictionary(&StderrProgress::new())?;
    let engine = Engine::load(&dict, &cache.voice(Voice::Nitech, &StderrProgress::new())?)?;
    let target = (minutes * 60.0 * 16_000.0) as usize;
    let mut samples: Vec<i16> = Vec::with_capacity(target + 16_000 * 30);
    let mut text = String::new();
    let mut state = 0x0109_2026_u64;
    let mut k = 0;
    while samples.len() < target {
        let sentence = SENTENCES[k % SENTENCES.len()];
        k += 1;
        let options = SayOptions {
            speed: 0.9 + 0.3 * uniform(&mut state),
            ..SayOptions::new(default_style("nitech"))
        };
        let speech = engine.say(sentence, &options)?;
        samples.extend(
            to_16k(&speech.samples)
                .iter()
                .map(|&v| (v * 32767.0).clamp(-32768.0, 32767.0) as i16),
        );
        let pause = ((0.2 + uniform(&mut state)) * 16_000.0) as usize;
        samples.extend(std::iter::repeat_n(0i16, pause));
        text.push_str(sentence);
        if k % 100 == 0 {
            eprint!(
                "\r{k} sentences, {:.1} min",
                samples.len() as f64 / 960_000.0
            );
        }
    }
    eprintln!();
    let bytes = (samples.len() * 2) as u32;
    let mut out = std::io::BufWriter::new(std::fs::File::create(wav)?);
    out.write_all(b"RIFF")?;
    out.write_all(&(36 + bytes).to_le_bytes())?;
    out.write_all(b"WAVEfmt ")?;
    out.write_all(&16u32.to_le_bytes())?;
    out.write_all(&1u16.to_le_bytes())?; // PCM
    out.write_all(&1u16.to_le_bytes())?; // mono
    out.write_all(&16_000u32.to_le_bytes())?;
    out.write_all(&32_000u32.to_le_bytes())?;
    out.write_all(&2u16.to_le_bytes())?;
    out.write_all(&16u16.to_le_bytes())?;
    out.write_all(b"data")?;
    out.write_all(&bytes.to_le_bytes())?;
    for s in &samples {
        out.write_all(&s.to_le_bytes())?;
    }
    out.flush()?;
    std::fs::write(txt, &text)?;
    eprintln!(
        "wrote {wav} ({:.1} min, {k} sentences) and {txt} ({} characters)",
        samples.len() as f64 / 960_000.0,
        text.chars().count()
    );
    Ok(())
}
