//! The command line end to end: outputs, timings, and clear errors on bad input.

mod common;

use std::path::Path;

use common::{assert_fails, run, tempdir};

fn wav_duration_s(path: &Path) -> f64 {
    let r = hound::WavReader::open(path).expect("wav");
    r.duration() as f64 / r.spec().sample_rate as f64
}

#[test]
fn say_writes_wav_and_timings_that_cover_it() {
    let dir = tempdir("timings");
    let wav = dir.join("out.wav");
    let lab = dir.join("out.lab");
    let json = dir.join("out.json");
    let f0 = dir.join("out.tsv");
    let text = "東京駅から新幹線に乗って、京都へ行きます。楽しみですか？";
    for timings in [&lab, &json] {
        let (ok, err) = run(&[
            "say",
            text,
            "-o",
            wav.to_str().unwrap(),
            "--timings",
            timings.to_str().unwrap(),
            "--f0",
            f0.to_str().unwrap(),
        ]);
        assert!(ok, "{err}");
    }
    let duration = wav_duration_s(&wav);
    assert!(duration > 2.0, "{duration}");

    // HTK label: contiguous, from 0 to the WAV's end within one 5 ms frame.
    let lab_text = std::fs::read_to_string(&lab).unwrap();
    let mut prev_end = 0u64;
    let mut count = 0;
    for line in lab_text.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(f.len(), 3, "{line}");
        let (start, end): (u64, u64) = (f[0].parse().unwrap(), f[1].parse().unwrap());
        assert_eq!(start, prev_end, "gap before {line}");
        assert!(end > start, "{line}");
        prev_end = end;
        count += 1;
    }
    assert!(count > 30);
    let last_s = prev_end as f64 * 1e-7;
    assert!(
        (last_s - duration).abs() <= 0.005,
        "labels end {last_s}, audio {duration}"
    );

    // JSON timings agree, and carry the moras with their tones.
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let phonemes = doc["phonemes"].as_array().unwrap();
    assert_eq!(phonemes.len(), count);
    let end = phonemes.last().unwrap()["end_s"].as_f64().unwrap();
    assert!((end - duration).abs() <= 0.005);
    assert!(
        doc["moras"]
            .as_array()
            .unwrap()
            .iter()
            .all(|m| m["tone"] == "H" || m["tone"] == "L")
    );

    // F0 TSV: one row per 5 ms frame over the whole audio.
    let rows = std::fs::read_to_string(&f0).unwrap().lines().count() - 1;
    assert!(
        ((rows as f64) * 0.005 - duration).abs() <= 0.005,
        "{rows} rows"
    );
}

#[test]
fn text_from_stdin_and_file() {
    let dir = tempdir("stdin");
    let file = dir.join("in.txt");
    std::fs::write(&file, "こんにちは。").unwrap();
    let wav = dir.join("a.wav");
    let (ok, err) = run(&[
        "say",
        "-f",
        file.to_str().unwrap(),
        "-o",
        wav.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(wav_duration_s(&wav) > 0.5);

    use std::io::Write;
    let mut child = common::bin()
        .args(["text", "--json"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all("橋を渡る。".as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["sentences"][0]["moras"][0]["kana"], "ハ");
}

#[test]
fn bad_input_gives_clear_errors_and_no_output() {
    let dir = tempdir("bad");
    let wav = dir.join("out.wav");
    let w = wav.to_str().unwrap();
    assert_fails(&["say", "", "-o", w], "the text is empty", &wav);
    assert_fails(
        &["say", "・・・　「」", "-o", w],
        "nothing in the text can be spoken",
        &wav,
    );
    assert_fails(
        &["say", "🙂🙂", "-o", w],
        "nothing in the text can be spoken",
        &wav,
    );

    let style = dir.join("bad.toml");
    std::fs::write(&style, "[speaker]\nrise_rate = -3.0\n").unwrap();
    assert_fails(
        &[
            "say",
            "こんにちは",
            "-o",
            w,
            "--style",
            style.to_str().unwrap(),
        ],
        "rise_rate",
        &wav,
    );
    std::fs::write(&style, "[speaker]\nloudness = 3\n").unwrap();
    assert_fails(
        &[
            "say",
            "こんにちは",
            "-o",
            w,
            "--style",
            style.to_str().unwrap(),
        ],
        "unknown field",
        &wav,
    );
    assert_fails(
        &["say", "こんにちは", "-o", w, "--style", "nosuchstyle"],
        "unknown style",
        &wav,
    );
    let missing = dir.join("no/such/dir/out.wav");
    let (ok, err) = run(&["say", "こんにちは", "-o", missing.to_str().unwrap()]);
    assert!(!ok && err.contains("does not exist"), "{err}");
    assert_fails(
        &["say", "こんにちは", "-o", dir.to_str().unwrap()],
        "",
        &wav,
    );
    assert_fails(
        &["say", "こんにちは", "-o", w, "--speed", "0"],
        "speed",
        &wav,
    );
    assert_fails(
        &["say", "こんにちは", "-o", w, "--voice", "alice"],
        "unknown voice",
        &wav,
    );
}

#[test]
fn very_long_text_is_spoken_sentence_by_sentence() {
    let dir = tempdir("long");
    let wav = dir.join("long.wav");
    let file = dir.join("long.txt");
    let sentence = "今日は朝から雨が降っていましたが、午後には晴れました。";
    let text = sentence.repeat(10_000 / sentence.chars().count() + 1);
    assert!(text.chars().count() >= 10_000);
    std::fs::write(&file, &text).unwrap();
    let (ok, err) = run(&[
        "say",
        "-q",
        "-f",
        file.to_str().unwrap(),
        "-o",
        wav.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(wav_duration_s(&wav) > 600.0);

    let too_long = "あ".repeat(omokage_accent::MAX_TEXT_CHARS + 1);
    std::fs::write(&file, &too_long).unwrap();
    let out = dir.join("too_long.wav");
    assert_fails(
        &[
            "say",
            "-f",
            file.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ],
        "at most",
        &out,
    );
}

#[test]
fn analyze_prints_named_figures_and_learn_prints_a_script() {
    let dir = tempdir("analyze");
    let wav = dir.join("rec.wav");
    let lab = dir.join("rec.lab");
    let text = "明日は晴れるでしょうか？";
    let (ok, err) = run(&[
        "say",
        text,
        "-o",
        wav.to_str().unwrap(),
        "--timings",
        lab.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let svg = dir.join("fit.svg");
    let out = common::bin()
        .args([
            "-q",
            "analyze",
            wav.to_str().unwrap(),
            "--text",
            text,
            "--lab",
        ])
        .arg(&lab)
        .args(["--json", "--plot"])
        .arg(&svg)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let pct = doc["report"]["mean_abs_rel_dev_pct"].as_f64().unwrap();
    assert!(pct < 6.0, "{pct}");
    assert!(doc["report"]["signed_rel_dev_pct"].is_number());
    assert!(doc["report"]["rmse_cents"].is_number());
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<polyline"));

    let out = common::bin().args(["learn", "--script"]).output().unwrap();
    assert!(out.status.success());
    let script = String::from_utf8_lossy(&out.stdout);
    let lines = script.lines().filter(|l| !l.starts_with('#')).count();
    assert!((10..=20).contains(&lines), "{script}");
    assert!(script.contains('？'));

    // learn: a folder with a recording of two sentences and one of one sentence
    let recs = dir.join("recs");
    std::fs::create_dir_all(&recs).unwrap();
    for (name, t) in [
        (
            "two",
            "今日はいい天気ですね。明日の会議は何時に始まりますか？",
        ),
        ("one", "駅前の新しいパン屋は、朝七時から開いています。"),
    ] {
        let wav = recs.join(format!("{name}.wav"));
        let (ok, err) = run(&["-q", "say", t, "-o", wav.to_str().unwrap()]);
        assert!(ok, "{err}");
        std::fs::write(recs.join(format!("{name}.txt")), t).unwrap();
    }
    let style = dir.join("learned.toml");
    let out = common::bin()
        .args(["-q", "learn", recs.to_str().unwrap(), "-o"])
        .arg(&style)
        .output()
        .unwrap();
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for name in ["two#1", "two#2", "one"] {
        assert!(table.contains(name), "{name} missing from\n{table}");
    }
    // Held-out figures first, and the advice to record more: 3 sentences is too few for
    // the accent-phrase rules.
    assert!(table.contains("held-out %"), "{table}");
    let advice = String::from_utf8_lossy(&out.stderr);
    assert!(
        advice.contains("only 3 sentence(s)") && advice.contains("accent-phrase rules"),
        "{advice}"
    );
    assert!(
        std::fs::read_to_string(&style)
            .unwrap()
            .contains("[speaker]")
    );
    // analyze takes one sentence and says where several go
    let (ok, err) = run(&[
        "analyze",
        recs.join("two.wav").to_str().unwrap(),
        "--text",
        "今日はいい天気ですね。明日の会議は何時に始まりますか？",
    ]);
    assert!(
        !ok && err.contains("2 sentences") && err.contains("learn"),
        "{err}"
    );

    // Unreadable recordings and missing folders are clear errors.
    let bogus = dir.join("bogus.wav");
    std::fs::write(&bogus, b"not a wav").unwrap();
    let (ok, err) = run(&["analyze", bogus.to_str().unwrap(), "--text", text]);
    assert!(!ok && err.contains("bogus.wav"), "{err}");
    let (ok, err) = run(&[
        "learn",
        dir.join("nowhere").to_str().unwrap(),
        "-o",
        dir.join("s.toml").to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("nowhere"), "{err}");
}
