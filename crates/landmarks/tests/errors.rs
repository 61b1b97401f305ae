//! Refusals that need no photo: bad image buffers and sizes, missing or wrong model files.

mod common;

use common::{model_files, models};
use omokage_landmarks::{Image, LandmarkError, Models};

#[test]
fn an_rgb_buffer_of_the_wrong_length_is_refused() {
    let rgb = vec![0u8; 10 * 10 * 3 - 1];
    let e = Image::new(10, 10, &rgb).unwrap_err();
    assert!(matches!(e, LandmarkError::BadImage { len: 299, .. }), "{e}");
    assert!(e.to_string().contains("300 bytes"), "{e}");
}

#[test]
fn an_image_too_small_is_refused_before_any_model_runs() {
    let Some(models) = models() else { return };
    let rgb = vec![0u8; 79 * 200 * 3];
    let e = models
        .front(Image::new(79, 200, &rgb).unwrap())
        .unwrap_err();
    assert!(
        matches!(
            e,
            LandmarkError::ImageSize {
                width: 79,
                height: 200
            }
        ),
        "{e}"
    );
    // The fields are public: a hand-made Image with a short buffer is caught too.
    let bad = Image {
        width: 200,
        height: 200,
        rgb: &rgb,
    };
    let e = models.front(bad).unwrap_err();
    assert!(matches!(e, LandmarkError::BadImage { .. }), "{e}");
}

#[test]
fn a_missing_or_wrong_model_file_is_named() {
    let [d, m, s] = model_files().clone();
    let nowhere = m.with_file_name("no-such-model.onnx");
    match Models::load(&nowhere, &m, &s) {
        Err(e @ LandmarkError::Model { .. }) => {
            assert!(e.to_string().contains("no-such-model.onnx"), "{e}")
        }
        other => panic!("expected a Model error, got {other:?}"),
    }
    if models().is_none() {
        return;
    }
    // The mesh model given as the detector: its input is 192 x 192, its outputs differ.
    match Models::load(&m, &m, &s) {
        Err(e @ LandmarkError::Model { .. }) => {
            eprintln!("{e}");
            assert!(e.to_string().contains("face_landmark.onnx"), "{e}")
        }
        other => panic!("expected a Model error, got {other:?}"),
    }
    // Not an ONNX file at all.
    let junk = std::env::temp_dir().join(format!(
        "omokage-landmarks-junk-{}.onnx",
        std::process::id()
    ));
    std::fs::write(&junk, b"not a model").unwrap();
    let r = Models::load(&d, &junk, &s);
    let _ = std::fs::remove_file(&junk);
    assert!(matches!(r, Err(LandmarkError::Model { .. })), "{r:?}");
}
