//! The High/Low of words and phrases of known Tokyo accent (NHK-style notation: the first mora
//! is Low unless the accent is on it; a flat word stays High through its particles).

mod common;

/// (text, expected H/L over all its moras, class)
const CASES: &[(&str, &str, &str)] = &[
    // flat (heiban)
    ("桜", "LHH", "flat"),
    ("桜が", "LHHH", "flat + particle"),
    ("水が", "LHH", "flat + particle"),
    ("友達", "LHHH", "flat"),
    ("大学", "LHHH", "flat"),
    ("日本語", "LHHH", "flat"),
    ("電話", "LHH", "flat"),
    ("赤い", "LHH", "flat adjective"),
    // initial-high (atamadaka)
    ("猫", "HL", "initial"),
    ("猫が", "HLL", "initial + particle"),
    ("雨が", "HLL", "initial + particle"),
    ("秋", "HL", "initial"),
    ("テレビ", "HLL", "initial"),
    ("天気", "HLL", "initial"),
    // middle (nakadaka)
    ("卵", "LHL", "middle"),
    ("卵が", "LHLL", "middle + particle"),
    ("お母さん", "LHLLL", "middle"),
    ("飛行機", "LHLL", "middle"),
    ("図書館", "LHLL", "middle"),
    ("考える", "LHHLL", "middle verb"),
    ("面白い", "LHHHL", "middle adjective"),
    ("湖", "LHHL", "middle"),
    ("先生", "LHHL", "middle"),
    ("白い", "LHL", "middle adjective"),
    ("食べる", "LHL", "middle verb"),
    // final (odaka): the fall shows on the particle
    ("川が", "LHL", "final + particle"),
    ("妹が", "LHHHL", "final + particle"),
    ("花が", "LHL", "final + particle"),
    ("犬が", "LHL", "final + particle"),
    ("男が", "LHHL", "final + particle"),
    ("頭が", "LHHL", "final + particle"),
    ("弟が", "LHHHL", "final + particle"),
    // compounds and phrases
    // compound nouns: the accent moves to the junction (Open JTalk's compound rules)
    ("東京駅", "LHHHLL", "compound, short second part"),
    ("日本語教育", "LHHHHLLL", "compound"),
    ("携帯電話", "LHHHHLL", "compound"),
    ("国際会議", "LHHHHLL", "compound"),
    ("猫が好きです", "HLL|LHLL", "two phrases"),
];

#[test]
fn known_tokyo_accents() {
    let front = common::front_end();
    let mut failures = Vec::new();
    for &(text, expected, class) in CASES {
        let analysed = front.analyze(text).expect("analysis");
        let s = &analysed.sentences[0];
        let got: Vec<String> = s
            .accent_phrases
            .iter()
            .map(|ap| {
                s.moras[ap.moras.clone()]
                    .iter()
                    .map(|m| m.tone.letter())
                    .collect()
            })
            .collect();
        let got = got.join("|");
        if got != expected {
            let kana: Vec<&str> = s.moras.iter().map(|m| m.kana.as_str()).collect();
            failures.push(format!(
                "{text} ({class}): expected {expected}, got {got} [{}]",
                kana.join(" ")
            ));
        }
    }
    assert!(CASES.len() >= 30);
    assert!(
        failures.is_empty(),
        "accent mismatches:\n{}",
        failures.join("\n")
    );
}

#[test]
fn question_is_marked() {
    let front = common::front_end();
    let t = front.analyze("明日は晴れますか？").unwrap();
    assert_eq!(t.sentences[0].kind, omokage_accent::SentenceKind::Question);
    let t = front.analyze("明日は晴れます。").unwrap();
    assert_eq!(t.sentences[0].kind, omokage_accent::SentenceKind::Statement);
}

#[test]
fn numbers_and_latin_letters_are_read() {
    let front = common::front_end();
    let reading = |text: &str| -> String {
        let t = front.analyze(text).unwrap();
        t.sentences
            .iter()
            .flat_map(|s| {
                s.moras
                    .iter()
                    .map(|m| m.kana.trim_end_matches('’').to_string())
            })
            .collect()
    };
    assert_eq!(reading("123"), "ヒャクニジューサン");
    assert_eq!(reading("ABC"), "エイビーシー");
    assert!(reading("3.14").contains("テン"), "{}", reading("3.14"));
}

#[test]
fn empty_and_unspeakable_text_are_errors() {
    let front = common::front_end();
    assert!(matches!(
        front.analyze("  \n"),
        Err(omokage_accent::AccentError::EmptyText)
    ));
    assert!(matches!(
        front.analyze("・・・　「」"),
        Err(omokage_accent::AccentError::NothingSpeakable { .. })
    ));
}
