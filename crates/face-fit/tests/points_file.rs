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
