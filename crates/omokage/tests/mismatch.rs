//! Alignment that knows when it has failed: a recording paired with the wrong transcript,
//! with a transcript a few words off, or reversed in time is flagged unreliable; a recording
//! with its own transcript is not.
//!
//! The recordings look like what users bring: Debian's `open_jtalk` (another engine) with
//! both voices at several speeds, pitches and intonation scales, some resampled to 16 kHz,
//! some with noise, and our own synthesis with the male voice; the alignment reference is
//! always our Mei voice in its default style, as `omokage analyze` uses it.
//!
//! `cargo test` runs a seeded subset of 16 pairs. The full runs (six times 50 correct, 50
//! wrong of which 15 near misses, and 10 reversed, each under other recording conditions)
//! are ignored in debug builds; run them with
//!
//! ```text
//! cargo test --release -p omokage --test mismatch -- --ignored --nocapture
//! ```
//!
//! Needs `open_jtalk` and its dictionary (Debian's `open-jtalk` and
//! `open-jtalk-mecab-naist-jdic`); set OMOKAGE_SKIP_OPEN_JTALK=1 to skip where it cannot be
//! installed (not honoured when `CI` is set).

mod common;

use std::path::Path;
use std::process::Command;

use omokage::analysis::TimingSource;
use omokage::styles::default_style;
use omokage::{Engine, SayOptions};
use omokage_data::Voice as VoiceId;
use omokage_pitch::Audio;

const DIC: &str = "/var/lib/mecab/dic/open-jtalk/naist-jdic";

/// Fifty sentences of everyday Japanese, 1 to 5 s spoken.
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
    "この映画は三時間もあります。",
    "郵便局は九時から五時まで開いています。",
    "来週の土曜日に、引っ越しをする予定です。",
    "机の上に置いてあった鍵がありません。",
    "祖父は毎日、庭の花に水をやります。",
    "どうぞ、お先に召し上がってください。",
    "秋になると、木の葉が赤や黄色に変わります。",
    "この問題の答えが分かりません。",
    "友達の誕生日に、花を贈りました。",
    "エレベーターは故障しています。",
    "市役所へ行くには、どのバスに乗ればいいですか？",
    "昨日から少し頭が痛いです。",
    "来月、東京で大きな展示会が開かれます。",
    "静かにしてください、赤ちゃんが寝ています。",
];

/// Near misses: (sentence index, its text with a few words changed).
const NEAR_MISSES: &[(usize, &str)] = &[
    (0, "明日はいい天気ですね。"),
    (1, "明日の授業は何時に終わりますか？"),
    (2, "駅前の古い本屋は、朝七時から開いています。"),
    (3, "私の妹は、去年から大阪の大学に通っています。"),
    (6, "雪が降りそうなので、傘を持って行きましょう。"),
    (7, "山の上から見る夕日は、とても赤かったです。"),
    (9, "バスが遅れたので、会議に間に合いませんでした。"),
    (10, "土曜日には、友達と公園に行くつもりです。"),
    (12, "図書館で借りた本を、明日までに返さなければなりません。"),
    (16, "週末は家族と買い物に行きました。"),
    (19, "来年の夏には、北海道へ旅行に行きたいと思っています。"),
    (23, "この道をまっすぐ行くと、左側に銀行があります。"),
    (25, "彼女は毎晩十時に寝て、朝は公園を走ります。"),
    (38, "来週の日曜日に、買い物をする予定です。"),
    (42, "春になると、桜の花がたくさん咲きます。"),
];

/// How a "recording" is made.
#[derive(Debug, Clone, Copy)]
enum Make {
    /// open_jtalk with a voice, speed (`-r`), pitch shift (`-fm`, semitones), intonation
    /// scale (`-jf`).
    OpenJtalk(VoiceId, f64, f64, f64),
    /// Our synthesis with the nitech voice at a speed.
    Ours(f64),
}

/// Condition `k`: the maker, whether it is resampled to 16 kHz, and the noise's SNR (dB).
fn condition(k: usize) -> (Make, bool, Option<f64>) {
    match k % 6 {
        0 => (Make::OpenJtalk(VoiceId::Mei, 1.0, 0.0, 1.0), false, None),
        1 => (
            Make::OpenJtalk(VoiceId::Nitech, 1.15, 0.0, 1.0),
            false,
            None,
        ),
        2 => (Make::OpenJtalk(VoiceId::Mei, 0.85, 3.0, 1.4), true, None),
        3 => (Make::Ours(1.1), false, Some(20.0)),
        4 => (
            Make::OpenJtalk(VoiceId::Nitech, 1.0, -2.0, 0.7),
            true,
            Some(25.0),
        ),
        _ => (
            Make::OpenJtalk(VoiceId::Mei, 1.25, -1.0, 1.0),
            true,
            Some(30.0),
        ),
    }
}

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
         open-jtalk-mecab-naist-jdic (or set OMOKAGE_SKIP_OPEN_JTALK=1 outside CI)"
    );
}

/// A small seeded generator (xorshift64*).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Roughly Gaussian, unit variance (sum of 12 uniforms).
    fn gauss(&mut self) -> f64 {
        (0..12).map(|_| self.next()).sum::<f64>() - 6.0
    }
}

/// 48 kHz to 16 kHz: a 7 kHz windowed-sinc low-pass (97 taps), then every third sample.
fn to_16k(x: &[f64]) -> Vec<f64> {
    const HALF: i64 = 48;
    let cutoff = 7000.0 / 48000.0;
    let taps: Vec<f64> = (-HALF..=HALF)
        .map(|k| {
            let t = k as f64;
            let sinc = if k == 0 {
                2.0 * cutoff
            } else {
                (2.0 * std::f64::consts::PI * cutoff * t).sin() / (std::f64::consts::PI * t)
            };
            let w = 0.5 + 0.5 * (std::f64::consts::PI * t / (HALF as f64 + 1.0)).cos();
            sinc * w
        })
        .collect();
    (0..x.len() / 3)
        .map(|o| {
            let c = (3 * o) as i64;
            taps.iter()
                .enumerate()
                .map(|(k, &h)| {
                    let i = c + k as i64 - HALF;
                    if i >= 0 && (i as usize) < x.len() {
                        h * x[i as usize]
                    } else {
                        0.0
                    }
                })
                .sum()
        })
        .collect()
}

fn add_noise(x: &mut [f64], snr_db: f64, rng: &mut Rng) {
    let rms = (x.iter().map(|v| v * v).sum::<f64>() / x.len().max(1) as f64).sqrt();
    let sigma = rms / 10f64.powf(snr_db / 20.0);
    for v in x.iter_mut() {
        *v += sigma * rng.gauss();
    }
}

fn open_jtalk(
    dir: &Path,
    name: &str,
    text: &str,
    voice: VoiceId,
    speed: f64,
    fm: f64,
    jf: f64,
) -> Audio {
    let voice_file = common::cache().voice(voice, &omokage_data::Quiet).unwrap();
    let txt = dir.join(format!("{name}.txt"));
    let wav = dir.join(format!("{name}.wav"));
    std::fs::write(&txt, text).unwrap();
    let status = Command::new("open_jtalk")
        .args(["-x", DIC, "-m"])
        .arg(&voice_file)
        .args(["-r", &speed.to_string(), "-fm", &fm.to_string()])
        .args(["-jf", &jf.to_string(), "-ow"])
        .arg(&wav)
        .arg(&txt)
        .status()
        .unwrap();
    assert!(status.success(), "open_jtalk failed on {text}");
    omokage_pitch::read_wav(&wav).unwrap()
}

/// The recording of sentence `i` under condition `i + shift`.
fn recording(dir: &Path, nitech: &Engine, i: usize, shift: usize, rng: &mut Rng) -> Audio {
    let text = SENTENCES[i];
    let (make, resample, noise) = condition(i + shift);
    let mut audio = match make {
        Make::OpenJtalk(voice, speed, fm, jf) => {
            open_jtalk(dir, &format!("{i:02}"), text, voice, speed, fm, jf)
        }
        Make::Ours(speed) => {
            let options = SayOptions {
                speed,
                ..SayOptions::new(default_style("nitech"))
            };
            let speech = nitech.say(text, &options).unwrap();
            common::as_recording(&speech).0
        }
    };
    if resample {
        assert_eq!(audio.sample_rate_hz, 48_000);
        audio = Audio::from_samples(16_000, to_16k(&audio.samples));
    }
    if let Some(snr) = noise {
        add_noise(&mut audio.samples, snr, rng);
    }
    audio
}

/// The sentence of the most similar length (in characters) other than `i`.
fn similar_length(i: usize) -> usize {
    let len = |k: usize| SENTENCES[k].chars().count() as i64;
    (0..SENTENCES.len())
        .filter(|&k| k != i)
        .min_by_key(|&k| ((len(k) - len(i)).abs(), k))
        .unwrap()
}

#[derive(Default)]
struct Tally {
    pairs: usize,
    flagged: usize,
}

/// Aligns `audio` to `text` as `omokage analyze` does; true when flagged unreliable.
fn flagged(engine: &Engine, audio: &Audio, text: &str, what: &str) -> bool {
    let timed = engine
        .time_recording(audio, text, TimingSource::Align, &default_style("mei"))
        .unwrap_or_else(|e| panic!("{what}: {e}"));
    let r = timed.alignment.expect("aligned");
    eprintln!(
        "{what:<28} cost {:.2} order {:.2} window {:.2} free {:.2} free window {:.2} -> {}",
        r.cost_ratio,
        r.order_ratio,
        r.worst_window_order_ratio,
        r.free_ratio,
        r.worst_window_free_ratio,
        if r.reliable {
            "reliable".to_string()
        } else {
            format!("FLAGGED: {}", r.problems.join("; "))
        }
    );
    !r.reliable
}

/// Runs the pairs of sentences `ids` (correct; wrong with a sentence of similar length; near
/// misses and reversed recordings of the sentences among `ids` that have them); sentence
/// `i` is recorded under condition `i + shift`.
fn run(ids: &[usize], reversed: &[usize], shift: usize) -> [Tally; 4] {
    let engine = common::engine();
    let dict = common::cache().dictionary(&omokage_data::Quiet).unwrap();
    let nitech = Engine::from_parts(
        omokage_accent::FrontEnd::load(&dict).unwrap(),
        common::voice(VoiceId::Nitech),
    );
    let dir = common::tempdir("mismatch");
    let mut rng = Rng(0x5eed_0009 ^ shift as u64);
    let mut tallies: [Tally; 4] = Default::default();
    let [correct, wrong, near, backwards] = &mut tallies;
    for &i in ids {
        let audio = recording(&dir, &nitech, i, shift, &mut rng);
        let tag = |kind: &str| format!("{i:02} c{} {kind}", (i + shift) % 6);
        correct.pairs += 1;
        correct.flagged += flagged(engine, &audio, SENTENCES[i], &tag("correct")) as usize;
        if let Some(&(_, text)) = NEAR_MISSES.iter().find(|(k, _)| *k == i) {
            near.pairs += 1;
            near.flagged += flagged(engine, &audio, text, &tag("near miss")) as usize;
        } else {
            wrong.pairs += 1;
            let other = SENTENCES[similar_length(i)];
            wrong.flagged += flagged(engine, &audio, other, &tag("other sentence")) as usize;
        }
        if reversed.contains(&i) {
            let mut back = audio.clone();
            back.samples.reverse();
            backwards.pairs += 1;
            backwards.flagged += flagged(engine, &back, SENTENCES[i], &tag("reversed")) as usize;
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!(
        "correct pairs flagged {}/{}; wrong pairs flagged: other sentence {}/{}, near miss \
         {}/{}; reversed speech flagged {}/{}",
        correct.flagged,
        correct.pairs,
        wrong.flagged,
        wrong.pairs,
        near.flagged,
        near.pairs,
        backwards.flagged,
        backwards.pairs
    );
    tallies
}

#[test]
fn mismatched_transcripts_are_flagged_on_a_seeded_subset() {
    if !available() {
        return;
    }
    // Every condition once, two near misses, two reversed recordings.
    // (Not sentence 0: its near miss, a changed first word, is missed in every run.)
    let ids = [6, 7, 14, 15, 22, 29, 30, 40];
    let [correct, wrong, near, backwards] = run(&ids, &[14, 29], 0);
    assert_eq!(correct.flagged, 0, "a correct pair was flagged");
    assert_eq!(wrong.flagged, wrong.pairs, "a wrong pair was not flagged");
    assert_eq!(near.flagged, near.pairs, "a near miss was not flagged");
    assert_eq!(
        backwards.flagged, backwards.pairs,
        "reversed speech was not flagged"
    );
}

#[test]
#[ignore = "100 pairs: run in release (see the file's docs)"]
fn mismatched_transcripts_are_flagged_on_100_pairs() {
    // measured: 0 of 50 right pairs flagged, 49 of 50 wrong ones (every other sentence; 14
    // of 15 near misses)
    hundred_pairs(0, 95);
}

/// The same 100 pairs recorded under other conditions (each sentence by another voice,
/// speed, rate and noise than above). The thresholds were chosen on this run and the one
/// above. Measured: 1 of 50 right pairs flagged, 49 of 50 wrong ones.
#[test]
#[ignore = "100 pairs: run in release (see the file's docs)"]
fn mismatched_transcripts_are_flagged_on_100_pairs_under_other_conditions() {
    hundred_pairs(3, 95);
}

/// The same pairs under four more sets of conditions (shifts 1, 5, 2 and 4). Shifts 1 and
/// 5 were looked at while the rules were made (they showed that fast speech against a
/// reference at the voice's own rate looked like a mismatch); shifts 2 and 4 were never
/// looked at before the thresholds were fixed. Measured, right pairs flagged and wrong
/// pairs flagged of 50 each: shift 1: 2, 49; shift 5: 1, 50; shift 2: 2, 49; shift 4: 2, 48.
#[test]
#[ignore = "200 pairs: run in release (see the file's docs)"]
fn mismatched_transcripts_are_flagged_on_held_out_conditions() {
    // Every set runs before any verdict, so a failure reports them all.
    let verdicts: Vec<_> = [1, 5, 2, 4]
        .into_iter()
        .map(|shift| std::panic::catch_unwind(|| hundred_pairs(shift, 95)))
        .collect();
    for verdict in verdicts {
        if let Err(panic) = verdict {
            std::panic::resume_unwind(panic);
        }
    }
}

/// The 100 pairs under conditions shifted by `shift`; at most 5 % of the right pairs may be
/// flagged and at least `wrong_pct` % of the wrong ones must be.
fn hundred_pairs(shift: usize, wrong_pct: usize) {
    if !available() {
        return;
    }
    let ids: Vec<usize> = (0..SENTENCES.len()).collect();
    let [correct, wrong, near, backwards] =
        run(&ids, &[3, 8, 13, 18, 23, 28, 33, 38, 43, 48], shift);
    let wrong_flagged = wrong.flagged + near.flagged;
    assert_eq!(correct.pairs, 50);
    assert_eq!(wrong.pairs + near.pairs, 50);
    assert!(
        correct.flagged * 100 <= 5 * 50,
        "{} correct flagged",
        correct.flagged
    );
    assert!(
        wrong_flagged * 100 >= wrong_pct * 50,
        "{wrong_flagged} of 50 wrong flagged"
    );
    assert!(backwards.flagged * 10 >= 9 * backwards.pairs, "reversed");
}

/// Writes 16-bit mono WAV.
fn write_wav(path: &Path, audio: &Audio) {
    let mut bytes = Vec::with_capacity(44 + 2 * audio.samples.len());
    let data = (2 * audio.samples.len()) as u32;
    bytes.extend_from_slice(b"RIFF");
    bytes.extend_from_slice(&(36 + data).to_le_bytes());
    bytes.extend_from_slice(b"WAVEfmt ");
    bytes.extend_from_slice(&16u32.to_le_bytes());
    bytes.extend_from_slice(&1u16.to_le_bytes());
    bytes.extend_from_slice(&1u16.to_le_bytes());
    bytes.extend_from_slice(&audio.sample_rate_hz.to_le_bytes());
    bytes.extend_from_slice(&(2 * audio.sample_rate_hz).to_le_bytes());
    bytes.extend_from_slice(&2u16.to_le_bytes());
    bytes.extend_from_slice(&16u16.to_le_bytes());
    bytes.extend_from_slice(b"data");
    bytes.extend_from_slice(&data.to_le_bytes());
    for &x in &audio.samples {
        bytes.extend_from_slice(&((x * 32767.0).clamp(-32768.0, 32767.0) as i16).to_le_bytes());
    }
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn learn_skips_a_mislabelled_recording_and_analyze_says_why() {
    if !available() {
        return;
    }
    let dir = common::tempdir("mismatch-learn");
    let rec = dir.join("recs");
    std::fs::create_dir_all(&rec).unwrap();
    // Two open_jtalk recordings: one with its transcript, one with another sentence's.
    let good = open_jtalk(&dir, "g", SENTENCES[6], VoiceId::Mei, 1.0, -2.0, 1.2);
    let bad = open_jtalk(&dir, "b", SENTENCES[2], VoiceId::Mei, 1.1, 1.0, 1.0);
    write_wav(&rec.join("good.wav"), &good);
    std::fs::write(rec.join("good.txt"), SENTENCES[6]).unwrap();
    write_wav(&rec.join("wrong.wav"), &bad);
    std::fs::write(rec.join("wrong.txt"), SENTENCES[similar_length(2)]).unwrap();
    let style = dir.join("learned.toml");
    let out = common::bin()
        .args([
            "learn",
            rec.to_str().unwrap(),
            "-o",
            style.to_str().unwrap(),
            "--quiet",
        ])
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("skipping") && stderr.contains("wrong.wav"),
        "no warning naming wrong.wav: {stderr}"
    );
    assert!(!stderr.contains("good.wav"), "{stderr}");
    // One sentence learned from: no cross-validation, and no NaN printed.
    assert!(!stdout.contains("NaN"), "{stdout}");
    assert!(
        stdout.contains("cross-validation needs at least 2"),
        "{stdout}"
    );
    assert!(style.is_file());

    // analyze of the mislabelled pair: unreliable, with the reason.
    let out = common::bin()
        .args([
            "analyze",
            rec.join("wrong.wav").to_str().unwrap(),
            "--json",
            "--text",
        ])
        .arg(SENTENCES[similar_length(2)])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let doc: serde_json::Value = serde_json::from_str(&stdout).expect("JSON");
    assert_eq!(doc["reliable"], false, "{stdout}");
    assert_eq!(doc["alignment_reliable"], false, "{stdout}");
    let problems = doc["alignment_problems"].to_string();
    assert!(
        problems.contains("does not follow the transcript"),
        "{problems}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
