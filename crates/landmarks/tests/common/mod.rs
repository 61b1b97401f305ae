//! Shared by the tests: the models (from `OMOKAGE_FACE_MODELS`, default /tmp/lm/onnx) and
//! the astronaut photo with its hand-placed points.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::OnceLock;

use omokage_landmarks::Models;

/// The three model files' names in the models folder.
pub const MODEL_FILES: [&str; 3] = [
    "face_detection_short_range.onnx",
    "face_landmark.onnx",
    "selfie_segmentation.onnx",
];

/// The folder holding the converted models.
pub fn models_dir() -> PathBuf {
    std::env::var_os("OMOKAGE_FACE_MODELS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/tmp/lm/onnx"))
}

/// The models, loaded once per test binary. Absent: panics with instructions, unless
/// `OMOKAGE_SKIP_FACE_MODELS=1` outside CI, in which case it prints a loud notice and
/// returns `None`. With `CI` set missing models always fail, so a green CI run ran every
/// check.
pub fn models() -> Option<&'static Models> {
    static MODELS: OnceLock<Option<Models>> = OnceLock::new();
    MODELS
        .get_or_init(|| {
            let dir = models_dir();
            let missing: Vec<_> = MODEL_FILES
                .iter()
                .filter(|f| !dir.join(f).is_file())
                .collect();
            if !missing.is_empty() {
                if std::env::var("OMOKAGE_SKIP_FACE_MODELS").as_deref() == Ok("1")
                    && std::env::var_os("CI").is_none()
                {
                    use std::io::Write;
                    let _ = writeln!(
                        std::io::stderr(),
                        "\n!!!!!!!! SKIPPED: face models {missing:?} not in {}: the landmark \
                         checks did NOT run !!!!!!!!\n",
                        dir.display()
                    );
                    return None;
                }
                panic!(
                    "face models {missing:?} not found in {}: set OMOKAGE_FACE_MODELS to the \
                     folder of the ONNX models converted by crates/data/src/convert_tflite.py \
                     (or OMOKAGE_SKIP_FACE_MODELS=1 to skip; not honoured when CI is set)",
                    dir.display()
                );
            }
            let [d, m, s] = MODEL_FILES.map(|f| dir.join(f));
            Some(Models::load(&d, &m, &s).unwrap_or_else(|e| panic!("loading the models: {e}")))
        })
        .as_ref()
}

/// The test photo (512 x 512) as RGB.
pub fn astronaut() -> image::RgbImage {
    let p = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../omokage/tests/data/astronaut.jpg"
    );
    image::open(p)
        .unwrap_or_else(|e| panic!("{p}: {e}"))
        .to_rgb8()
}

/// The hand-placed points of the astronaut photo.
pub fn astronaut_points() -> BTreeMap<String, [f64; 2]> {
    let p = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../omokage/tests/data/astronaut.points.json"
    );
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{p}: {e}"));
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    serde_json::from_value(v["points"].clone()).unwrap()
}

/// The image as the crate's input type.
pub fn view(img: &image::RgbImage) -> omokage_landmarks::Image<'_> {
    omokage_landmarks::Image::new(img.width(), img.height(), img.as_raw()).unwrap()
}
