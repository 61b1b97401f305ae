//! Hostile text: whatever Debian's `open_jtalk` turns into audio, omokage speaks too, at any
//! length and speed, and everything else is refused with a clear error, never a panic.
//!
//! The set is seeded ([`texts::SEED`], [`texts::COUNT`] texts). Every text goes through the
//! front end and, when accepted, through the planner (HTS durations plus our F0 model) at a
//! random speed; a seeded subset is synthesized, and a seeded subset is compared with
//! `open_jtalk`. The comparison over the whole set is the ignored test
//! `open_jtalk_full_set`:
//!
//! ```text
//! cargo test --release -p omokage --test hostile_text -- --ignored --nocapture
//! ```
//!
//! Needs `open_jtalk` and its dictionary for the comparison (Debian's `open-jtalk` and
//! `open-jtalk-mecab-naist-jdic`); without them the comparison is skipped, unless `CI` is set.

mod common;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::texts::{self, Rng};
use omokage::{Engine, SayOptions};
use omokage_accent::AccentError;
use omokage_data::Voice as VoiceId;

const DIC: &str = "/var/lib/mecab/dic/open-jtalk/naist-jdic";
const SPEEDS: &[f64] = &[0.25, 0.5, 1.0, 1.5, 4.0];

/// What omokage did with a text.
#[derive(Debug, PartialEq)]
enum Outcome {
    /// Planned (and, if asked, synthesized) speech of this many seconds.
    Spoke(f64),
    /// Refused with a clear error: the text is empty or has nothing to speak.
    Refused(String),
}

fn options(speed: f64) -> SayOptions {
    SayOptions {
        speed,
        ..SayOptions::new(omokage::styles::default_style("mei"))
    }
}

/// Runs `text` through the front end and the planner (and the vocoder if `synthesize`).
/// `Err` for a panic or an error that is not one of the clear refusals.
fn run(engine: &Engine, text: &str, speed: f64, synthesize: bool) -> Result<Outcome, String> {
    let result = catch_unwind(AssertUnwindSafe(|| {
        let analysed = match engine.front_end().analyze(text) {
            Ok(t) => t,
            Err(e @ (AccentError::EmptyText | AccentError::NothingSpeakable { .. })) => {
                return Ok(Outcome::Refused(e.to_string()));
            }
            Err(e) => return Err(format!("front end: {e}")),
        };
        let plan = engine
            .plan_text(&analysed, &options(speed))
            .map_err(|e| format!("plan at speed {speed}: {e}"))?;
        let duration = plan.duration_s();
        if let Some(bad) = plan
            .f0_hz
            .iter()
            .find(|&&f| f != 0.0 && !(60.0..1200.0).contains(&f))
        {
            return Err(format!("F0 {bad} Hz at speed {speed}"));
        }
        if synthesize {
            let speech = engine
                .speak(plan)
                .map_err(|e| format!("speak at speed {speed}: {e}"))?;
            if speech.samples.is_empty() || speech.samples.iter().all(|&x| x == 0.0) {
                return Err("synthesis gave no sound".into());
            }
        }
        Ok(Outcome::Spoke(duration))
    }));
    match result {
        Ok(r) => r,
        Err(panic) => Err(format!(
            "panicked: {}",
            panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default()
        )),
    }
}

fn shown(text: &str) -> String {
    omokage_accent::escape_invisible(&text.chars().take(60).collect::<String>())
}

#[test]
fn hostile_texts_are_spoken_or_refused_clearly() {
    let engine = common::engine();
    let set = texts::hostile_texts(texts::SEED, texts::COUNT);
    assert_eq!(set.len(), 2000);
    let mut rng = Rng::new(texts::SEED ^ 1);
    let (mut spoke, mut refused, mut seconds) = (0, 0, 0.0);
    let mut failures = Vec::new();
    let started = Instant::now();
    for text in &set {
        let speed = *rng.pick(SPEEDS);
        match run(engine, text, speed, false) {
            Ok(Outcome::Spoke(s)) => {
                spoke += 1;
                seconds += s;
            }
            Ok(Outcome::Refused(message)) => {
                refused += 1;
                assert!(
                    message.contains("empty") || message.contains("nothing in the text"),
                    "{message}"
                );
            }
            Err(e) => failures.push(format!("{:?}: {e}", shown(text))),
        }
    }
    eprintln!(
        "{} texts: {spoke} planned ({seconds:.0} s of speech), {refused} refused clearly, \
         {} failed; {:.1} s",
        set.len(),
        failures.len(),
        started.elapsed().as_secs_f64()
    );
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
    // The set is hostile but mostly speakable (measured: see the report in the log above).
    assert!(spoke > set.len() / 2 && refused > 50, "{spoke} / {refused}");
}

#[test]
fn a_seeded_subset_is_synthesized() {
    let engine = common::engine();
    let set = texts::hostile_texts(texts::SEED, texts::COUNT);
    // Synthesis runs at about 30x real time in a debug build: the subset keeps to texts of
    // under 60 characters (the long ones are planned by the test above and synthesized by
    // the ignored full comparison with open_jtalk).
    let short: Vec<&String> = set.iter().filter(|t| t.chars().count() < 60).collect();
    let mut rng = Rng::new(texts::SEED ^ 2);
    let mut failures = Vec::new();
    let mut spoke = 0;
    let mut budget_s = 120.0;
    for _ in 0..60 {
        let text = *rng.pick(&short);
        let speed = *rng.pick(SPEEDS);
        match run(engine, text, speed, true) {
            Ok(Outcome::Spoke(s)) => {
                spoke += 1;
                budget_s -= s;
            }
            Ok(Outcome::Refused(_)) => {}
            Err(e) => failures.push(format!("{:?}: {e}", shown(text))),
        }
        if budget_s <= 0.0 {
            break;
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(spoke >= 10, "only {spoke} texts synthesized");
}

// ---- the smallest reproducer of every class -------------------------------------------------

fn kana(text: &str) -> String {
    let analysed = common::front_end()
        .analyze(text)
        .unwrap_or_else(|e| panic!("{:?}: {e}", shown(text)));
    analysed
        .sentences
        .iter()
        .flat_map(|s| {
            s.moras
                .iter()
                .map(|m| m.kana.trim_end_matches('’').to_string())
        })
        .collect()
}

#[test]
fn a_kaomoji_long_vowel_mark_is_skipped_not_fatal() {
    assert_eq!(
        kana("今日はいい天気ですね。(^ー^)また明日。"),
        "キョーワイイテンキデスネマタアシタ"
    );
    // After a pause and at the start there is no vowel to lengthen, as in Open JTalk.
    assert_eq!(kana("ーーあ"), "ア");
    assert_eq!(kana("あ、ーい"), "アイ");
    // A long vowel after a vowel is still a long vowel.
    assert_eq!(kana("すごーい"), "スゴーイ");
    let err = common::front_end().analyze("(ーー;)").unwrap_err();
    assert!(matches!(err, AccentError::NothingSpeakable { .. }), "{err}");
}

#[test]
fn control_and_invisible_characters_are_skipped() {
    // open_jtalk reads "[31m" of an escape sequence as "サンジュウイチエム" and ignores ESC.
    assert_eq!(kana("\u{1b}[31m赤\u{1b}[0m"), kana("[31m赤[0m"));
    assert_eq!(
        kana("こん\u{200b}に\u{feff}ちは\u{202e}"),
        kana("こんにちは")
    );
    assert_eq!(kana("はい\u{0}\u{7}\u{7f}\u{9b}"), kana("はい"));
    // Line and paragraph separators end sentences like a line break.
    let analysed = common::front_end()
        .analyze("はい\u{2028}いいえ\u{85}どうも")
        .unwrap();
    assert_eq!(analysed.sentences.len(), 3);
    let err = common::front_end()
        .analyze("\u{1b}\u{7}\u{200b}")
        .unwrap_err();
    assert!(matches!(err, AccentError::NothingSpeakable { .. }), "{err}");
    assert!(matches!(
        common::front_end().analyze(" \t\n\u{3000}"),
        Err(AccentError::EmptyText)
    ));
}

#[test]
fn emoji_and_other_scripts_are_skipped_within_japanese() {
    assert_eq!(kana("やった🎉👨\u{200d}👩\u{200d}👧ね"), kana("やったね"));
    assert_eq!(kana("はいПриветいいえ"), kana("はいいいえ"));
    assert_eq!(kana("はい안녕いいえ"), kana("はいいいえ"));
    for nothing in ["🙂🙂", "Привет", "안녕하세요", "!!!", "。。。"] {
        let err = common::front_end().analyze(nothing).unwrap_err();
        assert!(
            err.to_string()
                .contains("nothing in the text can be spoken"),
            "{nothing}: {err}"
        );
    }
}

/// F0 (Hz) of the voiced frames: (min, max).
fn voiced_range(f0: &[f64]) -> (f64, f64) {
    f0.iter()
        .filter(|&&f| f > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), &f| {
            (lo.min(f), hi.max(f))
        })
}

/// The range a short ordinary sentence spans with the same style and speed.
fn reference_range(speed: f64) -> (f64, f64) {
    let plan = common::engine()
        .plan("今日はいい天気ですね。", &options(speed))
        .unwrap();
    voiced_range(&plan.f0_hz)
}

/// Asserts that our F0 over `plan` stays within the range of the voice's own (HTS) F0 for
/// the same text, widened by 4 semitones each way, and reports both.
fn assert_within_voice_range(what: &str, plan: &omokage::SpeechPlan) {
    let (lo, hi) = voiced_range(&plan.f0_hz);
    let (voice_lo, voice_hi) = voiced_range(&plan.voice_f0_hz());
    let (ref_lo, ref_hi) = reference_range(1.0);
    eprintln!(
        "{what}: {:.1} s, F0 {lo:.0} to {hi:.0} Hz; the voice's own F0 {voice_lo:.0} to \
         {voice_hi:.0} Hz; a short sentence {ref_lo:.0} to {ref_hi:.0} Hz",
        plan.duration_s()
    );
    let margin = 2f64.powf(4.0 / 12.0);
    assert!(
        lo >= voice_lo / margin && hi <= voice_hi * margin,
        "{what}: F0 {lo:.0} to {hi:.0} Hz leaves the voice's {voice_lo:.0} to {voice_hi:.0} Hz"
    );
}

#[test]
fn a_35_second_sentence_without_punctuation_is_spoken_within_the_voice_range() {
    let engine = common::engine();
    let text = "今日は朝から雨が降っていたので駅まで歩いて行くのをやめてバスに乗ったのですがバスも\
                混んでいて座れなかったので結局いつもより疲れてしまい会社に着いてからもしばらくは\
                何もする気になれずにぼんやりと窓の外を眺めながら温かいコーヒーを飲んでいました\
                そのあと同僚と昼ご飯を食べに行って午後からは会議の資料を作りましたが途中で\
                パソコンが動かなくなってしまったので情報システム部の人に来てもらって直してもらい\
                ようやく夕方になって資料が完成したので課長に見せたところもう少し図を増やした方が\
                いいと言われてしまい結局家に帰ったのは夜の十時を過ぎてからでした";
    let speech = engine.say(text, &options(1.0)).unwrap();
    let duration = speech.plan.duration_s();
    assert!(duration > 33.0, "only {duration:.1} s");
    assert_within_voice_range("unpunctuated", &speech.plan);
    assert!(speech.samples.iter().any(|&x| x.abs() > 0.05));
}

#[test]
fn a_hundred_characters_at_a_quarter_speed_are_spoken_within_the_voice_range() {
    let engine = common::engine();
    let text: String =
        "駅前の新しいパン屋は朝七時から開いています私の弟は去年から大阪の大学に通っています"
            .chars()
            .cycle()
            .take(100)
            .collect();
    let speech = engine.say(&text, &options(0.25)).unwrap();
    let duration = speech.plan.duration_s();
    assert!(duration > 40.0, "only {duration:.1} s");
    assert_within_voice_range("100 characters at speed 0.25", &speech.plan);
}

#[test]
fn long_numbers_are_spoken_at_any_speed() {
    let engine = common::engine();
    for text in [
        "12345678901234567890123456789012345678901234567890",
        "合計は1,234,567,890,123円です。",
        "3.14159265358979323846264338327950288419716939937510",
    ] {
        for speed in [0.25, 1.0, 4.0] {
            let plan = engine
                .plan(text, &options(speed))
                .unwrap_or_else(|e| panic!("{text} at {speed}: {e}"));
            assert_within_voice_range(&format!("{text} at speed {speed}"), &plan);
        }
    }
}

// ---- style bounds ----------------------------------------------------------------------------

#[test]
fn style_values_out_of_bounds_name_the_field_value_and_range() {
    let dir = common::tempdir("hostile-style");
    let wav = dir.join("out.wav");
    let cases = [
        (
            "[speaker]\nbase_f0_hz = 30000.0\n",
            "`base_f0_hz` = 30000 Hz is out of range: allowed 30 to 1000 Hz",
        ),
        (
            "[speaker]\nrise_force = 50.0\n",
            "`rise_force` = 50 log-Hz is out of range: allowed 0 to 2 log-Hz",
        ),
        ("[speaker]\nlead_s = 2.0\n", "`lead_s` = 2 s"),
        (
            "[nonlinguistic]\ndeclination_per_s = 8.0\n",
            "`declination_per_s` = 8 log-Hz/s",
        ),
        (
            "[nonlinguistic]\nquestion_rise_s = 0.0\n",
            "`question_rise_s` = 0 s",
        ),
    ];
    for (toml, message) in cases {
        let style = dir.join("style.toml");
        std::fs::write(&style, toml).unwrap();
        common::assert_fails(
            &[
                "say",
                "こんにちは",
                "-o",
                wav.to_str().unwrap(),
                "--style",
                style.to_str().unwrap(),
            ],
            message,
            &wav,
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_contour_out_of_range_names_the_sentence_and_its_parts() {
    // Every field within its bounds, but together too high for any voice.
    let mut style = omokage::styles::default_style("mei");
    style.speaker.base_f0_hz = 1000.0;
    style.speaker.rise_force = 2.0;
    style.nonlinguistic.phrase_start = 1.5;
    let options = SayOptions {
        pitch_shift_semitones: 12.0,
        ..SayOptions::new(style)
    };
    let err = common::engine()
        .plan("こんにちは。今日は。", &options)
        .err()
        .expect("refused");
    let text = err.to_string();
    for part in [
        "sentence 1 (\"こんにちは。\")",
        "plausible range 20 to 4000 Hz",
        "base_f0_hz = 1000 Hz",
        "non-linguistic force",
    ] {
        assert!(text.contains(part), "{text} lacks {part}");
    }
}

// ---- the text command does not echo control characters ---------------------------------------

#[test]
fn the_text_command_prints_escapes_instead_of_control_characters() {
    for json in [false, true] {
        let mut args = vec![
            "--quiet",
            "text",
            "\u{1b}[2J\u{1b}]0;x\u{7}こんにちは\u{202e}\u{9b}",
        ];
        if json {
            args.push("--json");
        }
        let out = common::bin().args(&args).output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let stdout = String::from_utf8(out.stdout).unwrap();
        let bad: Vec<char> = stdout
            .chars()
            .filter(|&c| c != '\n' && omokage_accent::is_invisible(c))
            .collect();
        assert!(bad.is_empty(), "json {json}: raw {bad:?} in {stdout}");
        assert!(
            stdout.contains("コ ン ニ チ ワ") || stdout.contains("コ"),
            "{stdout}"
        );
        let escape = if json { "\\u001b" } else { "\\u{1b}" };
        assert!(stdout.contains(escape), "json {json}: {stdout}");
    }
}

// ---- comparison with open_jtalk --------------------------------------------------------------

fn open_jtalk_voice() -> Option<PathBuf> {
    let usable = Command::new("open_jtalk")
        .arg("-h")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok()
        && Path::new(DIC).is_dir();
    if usable {
        return Some(
            common::cache()
                .voice(VoiceId::Nitech, &omokage_data::Quiet)
                .expect("nitech voice"),
        );
    }
    if std::env::var_os("CI").is_some() {
        panic!("open_jtalk or its dictionary is missing and CI is set");
    }
    eprintln!(
        "SKIPPED: open_jtalk is not installed (apt-get install open-jtalk \
         open-jtalk-mecab-naist-jdic)"
    );
    None
}

/// Whether `open_jtalk` speaks `text` (exits with success, having written a WAV with sound
/// in it). Each run gets 120 s; one that takes longer is counted as not speaking (and
/// reported).
fn open_jtalk_speaks(dir: &Path, voice: &Path, text: &str) -> bool {
    let txt = dir.join("in.txt");
    let wav = dir.join("out.wav");
    std::fs::write(&txt, text).unwrap();
    let _ = std::fs::remove_file(&wav);
    let mut child = Command::new("open_jtalk")
        .args(["-x", DIC, "-m"])
        .arg(voice)
        .arg("-ow")
        .arg(&wav)
        .arg(&txt)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("run open_jtalk");
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        if let Some(status) = child.try_wait().expect("wait for open_jtalk") {
            if !status.success() {
                return false;
            }
            break;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            eprintln!(
                "open_jtalk took over 120 s on {:?} ({} characters): counted as not speaking",
                shown(text),
                text.chars().count()
            );
            return false;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    // Audio means sound: open_jtalk writes a canonical 44-byte header, then 16-bit samples;
    // a file of silence (what it writes for a text of spaces) is not speech.
    std::fs::read(&wav).is_ok_and(|bytes| {
        bytes.len() > 44 + 2 * 480
            && bytes[44..]
                .chunks_exact(2)
                .any(|s| i16::from_le_bytes([s[0], s[1]]).unsigned_abs() > 300)
    })
}

/// Runs both over `set`: (open_jtalk speaks, omokage speaks, open_jtalk speaks but omokage
/// does not, with the texts). The texts are shared among one worker per core; progress goes
/// to stderr every 100 texts.
fn compare(set: &[&String], synthesize: bool) -> Option<(usize, usize, Vec<String>)> {
    let voice = open_jtalk_voice()?;
    let engine = common::engine();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get());
    let started = Instant::now();
    let results: Vec<(usize, usize, Vec<String>)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..workers)
            .map(|w| {
                let (voice, next) = (&voice, &next);
                scope.spawn(move || {
                    let dir = common::tempdir(&format!("hostile-oj-{w}"));
                    let (mut theirs, mut ours) = (0, 0);
                    let mut missing = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        let Some(text) = set.get(i) else { break };
                        if i % 100 == 99 {
                            eprintln!(
                                "  {}/{} texts ({:.0} s)",
                                i + 1,
                                set.len(),
                                started.elapsed().as_secs_f64()
                            );
                        }
                        // open_jtalk given an empty file (or only spaces and line breaks)
                        // sometimes exits 0 with a second of sound from an uninitialised
                        // buffer (seen with Debian's 1.11): there is nothing to compare, so
                        // such texts are left out.
                        if text.trim().is_empty() {
                            continue;
                        }
                        let oj = open_jtalk_speaks(&dir, voice, text);
                        let outcome = run(engine, text, 1.0, synthesize);
                        let us = matches!(outcome, Ok(Outcome::Spoke(_)));
                        theirs += oj as usize;
                        ours += us as usize;
                        if oj && !us {
                            missing.push(format!(
                                "{:?} ({} chars: {}): {:?}",
                                shown(text),
                                text.chars().count(),
                                text.chars()
                                    .take(20)
                                    .flat_map(char::escape_unicode)
                                    .collect::<String>(),
                                outcome
                            ));
                        }
                    }
                    let _ = std::fs::remove_dir_all(&dir);
                    (theirs, ours, missing)
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("comparison worker"))
            .collect()
    });
    let mut total = (0, 0, Vec::new());
    for (theirs, ours, missing) in results {
        total.0 += theirs;
        total.1 += ours;
        total.2.extend(missing);
    }
    Some(total)
}

#[test]
fn omokage_speaks_every_text_open_jtalk_speaks_on_a_seeded_subset() {
    let set = texts::hostile_texts(texts::SEED, texts::COUNT);
    let mut rng = Rng::new(texts::SEED ^ 3);
    // Long texts take open_jtalk seconds each: the subset keeps to texts under 200 chars.
    let subset: Vec<&String> = (0..150)
        .map(|_| rng.pick(&set))
        .filter(|t| t.chars().count() < 200)
        .collect();
    let Some((theirs, ours, missing)) = compare(&subset, false) else {
        return;
    };
    eprintln!(
        "{} texts: open_jtalk speaks {theirs}, omokage {ours}; open_jtalk only: {}",
        subset.len(),
        missing.len()
    );
    assert!(missing.is_empty(), "{}", missing.join("\n"));
    assert!(theirs > subset.len() / 2, "open_jtalk spoke only {theirs}");
}

/// Measured (release, 2 cores): of the 2,000 texts open_jtalk speaks 1,670 and omokage
/// 1,742; none is spoken by open_jtalk alone (2,781 s).
#[test]
#[ignore = "the whole set through open_jtalk and omokage's synthesis: 45 minutes; run in release"]
fn open_jtalk_full_set() {
    let set = texts::hostile_texts(texts::SEED, texts::COUNT);
    let all: Vec<&String> = set.iter().collect();
    let started = Instant::now();
    let Some((theirs, ours, missing)) = compare(&all, true) else {
        return;
    };
    eprintln!(
        "{} texts: open_jtalk speaks {theirs}, omokage {ours}; open_jtalk only: {} ({:.0} s)",
        all.len(),
        missing.len(),
        started.elapsed().as_secs_f64()
    );
    assert!(missing.is_empty(), "{}", missing.join("\n"));
}
