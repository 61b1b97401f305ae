use omokage_face_fit::{FitError, PointsFile, View};

#[test]
fn points_files_round_trip_and_validate() {
    let text = r#"{ "photo": "f.jpg", "image_size": [640, 480], "view": "front",
                   "points": { "nose_tip": [320.5, 250.0], "chin": [321.0, 400.25] } }"#;
    let p = PointsFile::from_json(text).unwrap();
    assert_eq!(p.view, View::Front);
    assert_eq!(p.image_size, [640, 480]);
    assert_eq!(p.points["chin"], [321.0, 400.25]);
    let again = PointsFile::from_json(&p.to_json()).unwrap();
    assert_eq!(p, again);
    assert!(p.to_json().contains("\"view\": \"front\""));

    let bad = |t: &str| PointsFile::from_json(t).unwrap_err();
    assert!(matches!(bad("{ not json"), FitError::Json(_)));
    assert!(matches!(
        bad(r#"{ "photo": "f.jpg", "image_size": [640, 480], "view": "top", "points": {} }"#),
        FitError::Json(_)
    ));
    assert!(matches!(
        bad(r#"{ "photo": "f", "image_size": [0, 480], "view": "side", "points": {} }"#),
        FitError::BadImageSize(0, 480)
    ));
    assert!(matches!(
        bad(r#"{ "photo": "f", "image_size": [64, 48], "view": "side",
                 "points": { "chin": [65.0, 3.0] } }"#),
        FitError::OutsideImage { .. }
    ));
    assert!(matches!(
        bad(r#"{ "photo": "f", "image_size": [64, 48], "view": "side",
                 "points": { "chin": [-0.5, 3.0] } }"#),
        FitError::OutsideImage { .. }
    ));
    assert!(matches!(
        bad(r#"{ "photo": "f", "image_size": [64, 48], "view": "side",
                 "points": { "chin": [5.0, 3.0], "nasion": [5.2, 3.1] } }"#),
        FitError::Coincident { .. }
    ));
    assert!(matches!(
        bad(
            r#"{ "photo": "f", "image_size": [64, 48], "view": "side", "extra": 1,
                 "points": {} }"#
        ),
        FitError::Json(_)
    ));
    // error messages name the point
    let e = bad(r#"{ "photo": "f", "image_size": [64, 48], "view": "side",
                     "points": { "chin": [99.0, 3.0] } }"#);
    assert!(e.to_string().contains("chin"), "{e}");
}

#[test]
fn a_point_given_twice_is_refused_by_name() {
    // JSON allows repeated keys and a plain map keeps the last one silently
    let e = PointsFile::from_json(
        r#"{ "photo": "f", "image_size": [64, 48], "view": "side",
             "points": { "chin": [5.0, 3.0], "nasion": [20.0, 10.0], "chin": [6.0, 30.0] } }"#,
    )
    .unwrap_err();
    assert!(matches!(e, FitError::Json(_)), "{e}");
    let msg = e.to_string();
    assert!(msg.contains("\"chin\"") && msg.contains("twice"), "{msg}");
    // a point with three coordinates or a string is named too
    for bad in [r#"[1.0, 2.0, 3.0]"#, r#""left""#, "[1e999, 2]"] {
        let text = format!(
            r#"{{ "photo": "f", "image_size": [64, 48], "view": "side", "points": {{ "chin": {bad} }} }}"#
        );
        let msg = PointsFile::from_json(&text).unwrap_err().to_string();
        assert!(msg.contains("\"chin\""), "{bad}: {msg}");
    }
}

#[test]
fn confidences_are_optional_checked_and_kept() {
    let text = r#"{ "photo": "f.jpg", "image_size": [640, 480], "view": "front",
                   "points": { "nose_tip": [320.5, 250.0], "chin": [321.0, 400.25] },
                   "confidence": { "nose_tip": 0.93, "chin": 0.0 } }"#;
    let p = PointsFile::from_json(text).unwrap();
    assert_eq!(p.confidence["nose_tip"], 0.93);
    let again = PointsFile::from_json(&p.to_json()).unwrap();
    assert_eq!(p, again);
    // no confidences: none written
    let mut plain = p.clone();
    plain.confidence.clear();
    assert!(!plain.to_json().contains("confidence"));

    let with = |conf: &str| {
        PointsFile::from_json(&format!(
            r#"{{ "photo": "f", "image_size": [64, 48], "view": "side",
                 "points": {{ "chin": [5.0, 3.0] }}, "confidence": {conf} }}"#
        ))
    };
    assert!(with(r#"{}"#).is_ok());
    assert!(with(r#"{ "chin": 1.0 }"#).is_ok());
    for (conf, needle) in [
        (r#"{ "chin": 1.5 }"#, "chin"),
        (r#"{ "chin": -0.1 }"#, "chin"),
        (r#"{ "nasion": 0.5 }"#, "nasion"),
        (r#"{ "chin": "high" }"#, "chin"),
        (r#"{ "chin": 0.5, "chin": 0.6 }"#, "twice"),
        (r#"[0.5]"#, "confidence"),
    ] {
        let e = with(conf).unwrap_err();
        assert!(e.to_string().contains(needle), "{conf}: {e}");
    }
    assert!(matches!(
        with(r#"{ "chin": 1.5 }"#).unwrap_err(),
        FitError::BadConfidence { .. }
    ));
    assert!(matches!(
        with(r#"{ "nasion": 0.5 }"#).unwrap_err(),
        FitError::ConfidenceWithoutPoint { .. }
    ));
}

#[test]
fn a_partial_file_parses_and_names_what_it_lacks() {
    let model = omokage_generic_model::GenericModel::load().unwrap();
    let p = PointsFile::from_json(
        r#"{ "photo": "f.jpg", "image_size": [640, 480], "view": "front",
             "points": { "nose_tip": [320.5, 250.0] } }"#,
    )
    .unwrap();
    p.validate_partial_for(&model, View::Front).unwrap();
    let missing = p.missing_for(&model, View::Front);
    assert_eq!(
        missing.len(),
        model.required_points_in(View::Front).count() - 1
    );
    assert!(!missing.iter().any(|n| n == "nose_tip"));
    assert!(matches!(
        p.validate_for(&model, View::Front).unwrap_err(),
        FitError::MissingPoint { .. }
    ));
    assert!(matches!(
        p.validate_partial_for(&model, View::Side).unwrap_err(),
        FitError::WrongView { .. }
    ));
    let mut unknown = p.clone();
    unknown.points.insert("nasion".into(), [10.0, 10.0]);
    assert!(matches!(
        unknown
            .validate_partial_for(&model, View::Front)
            .unwrap_err(),
        FitError::UnknownPoint { .. }
    ));
}

#[test]
fn a_focal_length_is_optional_kept_and_must_be_positive() {
    let with = |focal: &str| {
        PointsFile::from_json(&format!(
            r#"{{ "photo": "f", "image_size": [64, 48], "view": "front",
                 "points": {{ "chin": [5.0, 3.0] }}, "focal_px": {focal} }}"#
        ))
    };
    let p = with("812.5").unwrap();
    assert_eq!(p.focal_px, Some(812.5));
    assert_eq!(PointsFile::from_json(&p.to_json()).unwrap(), p);
    for bad in ["0", "-40"] {
        let e = with(bad).unwrap_err();
        assert!(matches!(e, FitError::BadFocal(_)), "{bad}: {e}");
        assert!(e.to_string().contains("focal_px"), "{e}");
    }
    // JSON has no infinity or NaN, but a file built in memory may.
    for bad in [f64::NAN, f64::INFINITY] {
        let mut q = p.clone();
        q.focal_px = Some(bad);
        assert!(matches!(q.validate(), Err(FitError::BadFocal(_))), "{bad}");
    }
    assert!(matches!(with("\"long\"").unwrap_err(), FitError::Json(_)));
}

#[test]
fn an_outline_is_optional_kept_and_inside_the_photo() {
    let with = |outline: &str| {
        PointsFile::from_json(&format!(
            r#"{{ "photo": "s", "image_size": [64, 48], "view": "side",
                 "points": {{ "chin": [5.0, 3.0] }}, "outline": {outline} }}"#
        ))
    };
    let p = with("[[1.5, 2.5], [63.0, 47.0]]").unwrap();
    assert_eq!(p.outline, vec![[1.5, 2.5], [63.0, 47.0]]);
    assert_eq!(PointsFile::from_json(&p.to_json()).unwrap(), p);
    // a file without one writes none
    let mut q = p.clone();
    q.outline.clear();
    assert!(!q.to_json().contains("outline"));
    for bad in ["[[70.0, 3.0]]", "[[-1.0, 3.0]]", "[[3.0, 48.5]]"] {
        let e = with(bad).unwrap_err();
        assert!(matches!(e, FitError::BadOutline { .. }), "{bad}: {e}");
        assert!(e.to_string().contains("64 x 48"), "{e}");
    }
    let mut q = p.clone();
    q.outline.push([f64::NAN, 1.0]);
    assert!(matches!(q.validate(), Err(FitError::BadOutline { .. })));
    assert!(matches!(with("[[1.0]]").unwrap_err(), FitError::Json(_)));
}
