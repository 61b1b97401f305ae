//! Shared by the tests: the models (fetched into the cache like the dictionary) and the
//! astronaut photo with its hand-placed points.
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

/// The three model files (detector, mesh, segmentation), fetched and converted into the
/// user's cache on first use (as `omokage fetch` does); `OMOKAGE_FACE_MODELS` may name a
/// folder of converted models instead. The fetch needs pip and the PyPI registry: without
/// them the tests fail (they never skip).
pub fn model_files() -> &'static [PathBuf; 3] {
    static FILES: OnceLock<[PathBuf; 3]> = OnceLock::new();
    FILES.get_or_init(|| match std::env::var_os("OMOKAGE_FACE_MODELS") {
        Some(dir) => MODEL_FILES.map(|f| PathBuf::from(&dir).join(f)),
        None => {
            let cache =
                omokage_data::Cache::new(None).unwrap_or_else(|e| panic!("the cache folder: {e}"));
            let f = cache
                .face_models(&omokage_data::StderrProgress::new())
                .unwrap_or_else(|e| panic!("fetching the face models: {e}"));
            [f.detector, f.mesh, f.segmentation]
        }
    })
}

/// The models, loaded once per test binary (always `Some`: kept an `Option` so the tests
/// read the same when models are optional).
pub fn models() -> Option<&'static Models> {
    static MODELS: OnceLock<Models> = OnceLock::new();
    Some(MODELS.get_or_init(|| {
        let [d, m, s] = model_files();
        Models::load(d, m, s).unwrap_or_else(|e| panic!("loading the models: {e}"))
    }))
}

/// A photo of `crates/omokage/tests/data/` as RGB.
pub fn test_photo(name: &str) -> image::RgbImage {
    let p = format!(
        "{}/../omokage/tests/data/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    image::open(&p)
        .unwrap_or_else(|e| panic!("{p}: {e}"))
        .to_rgb8()
}

/// The test photo (512 x 512) as RGB.
pub fn astronaut() -> image::RgbImage {
    test_photo("astronaut.jpg")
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
