//! Prosody edits (the pitch editor's file, `omokage say --prosody`): flipped tones and moved
//! accent phrase boundaries keep the sentence's structure whole and change the model F0 on
//! the moras asked; broken or mismatched files are refused with a clear error and nothing
//! written.

mod common;

use omokage::SayOptions;
use omokage::prosody::{ProsodyEdits, SentenceEdit};
use omokage::styles::default_style;
use omokage_accent::{Sentence, Text};

fn analysed(text: &str) -> Text {
    common::front_end().analyze(text).expect("analysis")
}

/// Every index of the structure points where it should.
fn assert_whole(s: &Sentence) {
    let mut next = 0;
    for (k, ap) in s.accent_phrases.iter().enumerate() {
        assert_eq!(
            ap.moras.start,
            next,
            "phrase {k} does not start where {} ended",
            k.max(1) - 1
        );
        assert!(!ap.moras.is_empty(), "phrase {k} is empty");
        next = ap.moras.end;
        for m in ap.moras.clone() {
            assert_eq!(s.moras[m].accent_phrase, k, "mora {m}");
        }
        let bg = &s.breath_groups[ap.breath_group];
        assert!(
            bg.accent_phrases.contains(&k),
            "phrase {k} not in its breath group"
        );
        assert!(ap.words.start < ap.words.end && ap.words.end <= s.words.len());
        assert!(s.words[ap.words.start].moras.contains(&ap.moras.start));
        assert!(
            s.words[ap.words.end - 1]
                .moras
                .contains(&(ap.moras.end - 1))
        );
    }
    assert_eq!(next, s.moras.len());
    let covered: usize = s
        .breath_groups
        .iter()
        .map(|bg| bg.accent_phrases.len())
        .sum();
    assert_eq!(covered, s.accent_phrases.len());
}

#[test]
fn splitting_and_joining_accent_phrases_keeps_the_sentence_whole() {
    // 雨が | 降って | います (HLL HLL LHL)
    let mut text = analysed("雨が降っています。");
    let s = &mut text.sentences[0];
    assert_eq!(s.accent_phrase_starts(), vec![0, 3, 6]);
    assert_eq!(s.tone_letters(), "HLLHLLLHL");
    // Join the last two: 降っています, 6 moras; its tones showed the nucleus on フ (accent 1).
    s.set_accent_phrase_starts(&[0, 3]).unwrap();
    assert_whole(s);
    assert_eq!(s.accent_phrase_starts(), vec![0, 3]);
    assert_eq!(s.tone_letters(), "HLLHLLLLL");
    assert_eq!(s.accent_phrases[1].accent, 1);
    // Split after the first mora of a phrase: ア | メガ. ア alone keeps its High (accent 1);
    // メガ had no High mora, so it is a flat phrase (initial lowering, then High).
    s.set_accent_phrase_starts(&[0, 1, 3]).unwrap();
    assert_whole(s);
    assert_eq!(s.accent_phrase_starts(), vec![0, 1, 3]);
    assert_eq!(
        &s.tone_letters()[..3],
        "HLH",
        "ア keeps its accent, メガ is flat"
    );

    // A pause always starts a phrase: asking to join across a comma changes nothing there.
    let mut text = analysed("はい、そうです。");
    let s = &mut text.sentences[0];
    let starts = s.accent_phrase_starts();
    s.set_accent_phrase_starts(&[0]).unwrap();
    assert_eq!(s.accent_phrase_starts(), starts);
    assert_whole(s);

    // A question keeps its final rise on the phrase that now ends it.
    let mut text = analysed("明日は雨が降りますか？");
    let s = &mut text.sentences[0];
    let n = s.moras.len();
    s.set_accent_phrase_starts(&[0, n - 2]).unwrap();
    assert_whole(s);
    assert!(s.accent_phrases.last().unwrap().interrogative);
    assert_eq!(
        s.accent_phrases
            .iter()
            .filter(|ap| ap.interrogative)
            .count(),
        1
    );
}

#[test]
fn edits_that_do_not_fit_are_refused_by_name() {
    let mut text = analysed("雨が降っています。");
    let s = &mut text.sentences[0];
    let err = s.set_tones("HLH").unwrap_err().to_string();
    assert!(err.contains("3 tones given for its 9 moras"), "{err}");
    let err = s.set_tones("HLLHLLLHX").unwrap_err().to_string();
    assert!(err.contains("'X'"), "{err}");
    let err = s.set_accent_phrase_starts(&[0, 9]).unwrap_err().to_string();
    assert!(err.contains("mora 9") && err.contains("9 moras"), "{err}");
    assert_eq!(
        s.tone_letters(),
        "HLLHLLLHL",
        "a refused edit changed the sentence"
    );

    // The file: its version, unknown fields, out-of-range style.
    for (json, said) in [
        (r#"{"omokage_prosody": 2}"#, "version 2"),
        (r#"{"omokage_prosody": 1, "tone": "H"}"#, "unknown field"),
        (r#"[1, 2]"#, "invalid type"),
        (
            r#"{"omokage_prosody": 1, "style": {"speaker": {"base_f0_hz": 5000}}}"#,
            "base_f0_hz",
        ),
    ] {
        let err = ProsodyEdits::from_json(json.as_bytes(), "edits.json")
            .unwrap_err()
            .to_string();
        assert!(err.contains(said), "{json}: {err}");
    }
}

#[test]
fn a_flipped_mora_moves_the_model_f0_on_that_mora_only_there() {
    let sentence = "今日はいい天気ですね。";
    let engine = common::engine();
    let options = SayOptions::new(default_style("mei"));
    let plain_text = analysed(sentence);
    let tones = plain_text.sentences[0].tone_letters();
    // Flip the last High mora to Low.
    let m = tones.rfind('H').unwrap();
    let mut flipped: Vec<char> = tones.chars().collect();
    flipped[m] = 'L';
    let mut edits = ProsodyEdits::new(Some(sentence.into()));
    edits.sentences.push(SentenceEdit {
        text: plain_text.sentences[0].text.clone(),
        phrase_starts: None,
        tones: Some(flipped.iter().collect()),
    });
    edits.sentences.push(SentenceEdit {
        text: "どこにもない文。".into(),
        phrase_starts: None,
        tones: Some("H".into()),
    });
    // Through the file, as the CLI reads it.
    let edits = ProsodyEdits::from_json(edits.to_json().as_bytes(), "edits").unwrap();
    let mut edited_text = analysed(sentence);
    let applied = edits.apply(&mut edited_text).unwrap();
    assert_eq!(applied.edited, 1);
    assert_eq!(applied.unmatched, vec!["どこにもない文。".to_string()]);
    let plain = engine.plan_text(&plain_text, &options).unwrap();
    let edited = engine.plan_text(&edited_text, &options).unwrap();
    // Same phonemes and times (the labels do not change), lower F0 over the flipped mora.
    assert_eq!(plain.f0_hz.len(), edited.f0_hz.len());
    let span = &plain.moras[m];
    let mean = |f: &[f64], a: f64, b: f64| {
        let v: Vec<f64> = f
            .iter()
            .enumerate()
            .filter(|(k, x)| **x > 0.0 && (a..=b).contains(&(*k as f64 * plain.frame_s)))
            .map(|(_, x)| *x)
            .collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    let mid = span.start_s + 0.5 * (span.end_s - span.start_s);
    let (x, y) = (
        mean(&plain.f0_hz, mid, span.end_s),
        mean(&edited.f0_hz, mid, span.end_s),
    );
    eprintln!("mora {m} ({}) H->L: {x:.1} -> {y:.1} Hz", span.kana);
    assert!(y < x / 1.08, "mora {m} went {x:.1} -> {y:.1} Hz");
    // Well before the flipped mora the contour is the same.
    let early = (plain.moras[0].end_s / plain.frame_s) as usize;
    for k in 0..early {
        assert!(
            (plain.f0_hz[k] - edited.f0_hz[k]).abs() < 1e-6,
            "frame {k} changed"
        );
    }
}

#[test]
fn say_prosody_speaks_the_files_text_and_refuses_a_broken_file() {
    let dir = common::tempdir("prosody-cli");
    let out = dir.join("out.wav");
    let edits = dir.join("edits.json");
    std::fs::write(
        &edits,
        r#"{"omokage_prosody": 1, "text": "雨が降っています。",
            "sentences": [{"text": "雨が降っています。", "tones": "HHLLLLLHL"}]}"#,
    )
    .unwrap();
    let (ok, err) = common::run(&[
        "say",
        "--prosody",
        edits.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(out.is_file());
    let text_view = common::bin()
        .args(["text", "--prosody", edits.to_str().unwrap()])
        .output()
        .unwrap();
    let shown = String::from_utf8_lossy(&text_view.stdout);
    assert!(shown.contains("HHL"), "{shown}");

    let bad_out = dir.join("bad.wav");
    let p = edits.to_str().unwrap();
    let o = bad_out.to_str().unwrap();
    std::fs::write(
        &edits,
        r#"{"omokage_prosody": 1, "sentences": [{"text": "雨が降っています。", "tones": "HH"}]}"#,
    )
    .unwrap();
    common::assert_fails(
        &["say", "雨が降っています。", "--prosody", p, "-o", o],
        "2 tones given for its 9 moras",
        &bad_out,
    );
    std::fs::write(&edits, "{not json").unwrap();
    common::assert_fails(
        &["say", "雨", "--prosody", p, "-o", o],
        "is not a prosody edits file",
        &bad_out,
    );
    common::assert_fails(
        &[
            "say",
            "雨",
            "--prosody",
            dir.join("none.json").to_str().unwrap(),
            "-o",
            o,
        ],
        "cannot read the prosody file",
        &bad_out,
    );
}
