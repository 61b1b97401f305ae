//! The face models: fetched from PyPI and converted into a fresh cache once for this test
//! binary (needs PyPI and Python 3 with pip), then used again, damaged and repaired.

use std::fs::{self, OpenOptions};
use std::path::Path;
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

use omokage_data::{Cache, DataError, FaceModels, Progress, verify_sha256};

/// Records what the cache reports (and echoes it to stderr for the test log).
#[derive(Default)]
struct Recorder(Mutex<Vec<String>>);

impl Recorder {
    fn push(&self, s: String) {
        eprintln!("{s}");
        self.0.lock().unwrap().push(s);
    }
    fn events(&self) -> Vec<String> {
        self.0.lock().unwrap().clone()
    }
}

impl Progress for Recorder {
    fn message(&self, msg: &str) {
        self.push(format!("message: {msg}"));
    }
    fn begin(&self, what: &str, total: Option<u64>) {
        self.push(format!("begin: {what} ({total:?})"));
    }
    fn set_position(&self, done: u64) {
        self.push(format!("position: {done}"));
    }
    fn end(&self) {
        self.push("end".into());
    }
}

/// The SHA-256 of the ONNX files (convert_tflite.md).
const ONNX_SHA256: [(&str, &str); 3] = [
    (
        "face_detection_short_range.onnx",
        "3ef58bc555e1940ef42d86b27f3f5fbca781ec14aa3d4cba534cf4e02c74b8bd",
    ),
    (
        "face_landmark.onnx",
        "d15e0fb1bc1cb723d2860a9f18f689d7ebdf1cd98bd54d8807de8a0138131f98",
    ),
    (
        "selfie_segmentation.onnx",
        "c258ba6bc67b7e50d7cf774c0318b865cc61b8774562b82b9ae265a827b78c23",
    ),
];

/// The one fetch of this test binary: the cache, the result, what was reported, how long.
struct Fetched {
    _tmp: tempfile::TempDir,
    cache: Cache,
    models: FaceModels,
    events: Vec<String>,
    took: Duration,
}

fn fetched() -> &'static Fetched {
    static FETCHED: OnceLock<Fetched> = OnceLock::new();
    FETCHED.get_or_init(|| {
        let tmp = tempfile::tempdir_in(env!("CARGO_TARGET_TMPDIR")).unwrap();
        let cache = Cache::new(Some(tmp.path().to_path_buf())).unwrap();
        let rec = Recorder::default();
        let started = Instant::now();
        let models = cache.face_models(&rec).expect("face models");
        let took = started.elapsed();
        eprintln!("first fetch: {took:?}");
        Fetched {
            _tmp: tmp,
            cache,
            models,
            events: rec.events(),
            took,
        }
    })
}

fn copy_dir(from: &Path, to: &Path) {
    fs::create_dir_all(to).unwrap();
    for e in fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

#[test]
fn the_first_fetch_builds_the_folder_with_progress() {
    let f = fetched();
    let m = &f.models;
    let dir = f.cache.root().join("face-models");
    assert_eq!(m.dir, dir);
    assert_eq!(m.detector, dir.join("face_detection_short_range.onnx"));
    assert_eq!(m.mesh, dir.join("face_landmark.onnx"));
    assert_eq!(m.segmentation, dir.join("selfie_segmentation.onnx"));
    for (name, sha) in ONNX_SHA256 {
        verify_sha256(&dir.join(name), sha).unwrap();
    }

    // What was said, in order: the wheel, the converter's packages, a step per model.
    let events = f.events.join("\n");
    let at = |needle: &str| {
        events
            .find(needle)
            .unwrap_or_else(|| panic!("{needle:?} not in:\n{events}"))
    };
    let order = [
        at("PyPI wheel mediapipe 0.10.14"),
        at("Installing the converter's packages (tflite==2.18.0"),
        at("begin: Converting the face models to ONNX (Some(3))"),
        at("position: 3"),
        at("Face models ready in"),
    ];
    assert!(order.is_sorted(), "{events}");

    // Only the models, their licence, SOURCE.txt and the cache's own files are kept, and
    // nothing but the folder (and its lock) is left in the cache root.
    let mut names: Vec<String> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            ".omokage-complete",
            ".omokage-manifest",
            "LICENSE",
            "SOURCE.txt",
            "face_detection_short_range.onnx",
            "face_landmark.onnx",
            "selfie_segmentation.onnx",
        ]
    );
    let mut root: Vec<String> = fs::read_dir(f.cache.root())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    root.sort();
    assert_eq!(root, [".lock-face-models", "face-models"]);

    let licence = fs::read_to_string(dir.join("LICENSE")).unwrap();
    assert!(licence.contains("Apache License") && licence.contains("Version 2.0"));
    let source = fs::read_to_string(dir.join("SOURCE.txt")).unwrap();
    for needle in [
        "mediapipe==0.10.14",
        "a807328339e7356fda0bb14df12fedbf1d33bdf81649c5f8666b0026b1cc30b4",
        "onnx==1.23.2",
        "numpy==2.4.6",
        "bbff11cebd1eb27a1e004cae0b0e63ec8c551cbf34a4451148b4908b8db3eca8",
        ONNX_SHA256[2].1,
    ] {
        assert!(source.contains(needle), "{needle}: {source}");
    }
    // An ONNX model: a protobuf starting with ir_version 8 (field 1, varint).
    assert!(fs::read(&m.mesh).unwrap().starts_with(&[0x08, 0x08]));
}

#[test]
fn a_second_call_is_quick_and_fetches_nothing() {
    let f = fetched();
    let marker = f.models.dir.join(".omokage-complete");
    let before = fs::metadata(&marker).unwrap().modified().unwrap();
    let rec = Recorder::default();
    let started = Instant::now();
    assert_eq!(f.cache.face_models(&rec).unwrap(), f.models);
    let took = started.elapsed();
    eprintln!("cached call: {took:?} (first fetch {:?})", f.took);
    assert!(rec.events().is_empty(), "{:#?}", rec.events());
    assert!(took < Duration::from_secs(1), "{took:?}");
    assert_eq!(fs::metadata(&marker).unwrap().modified().unwrap(), before);
}

#[test]
fn a_truncated_model_is_named_and_repaired() {
    let f = fetched();
    let tmp = tempfile::tempdir_in(env!("CARGO_TARGET_TMPDIR")).unwrap();
    let dir = tmp.path().join("face-models");
    copy_dir(&f.models.dir, &dir);
    let cache = Cache::new(Some(tmp.path().to_path_buf())).unwrap();
    // A copied folder (new file times) is hashed once, found intact, and used.
    let models = cache.face_models(&Recorder::default()).unwrap();
    assert_eq!(models.dir, dir);

    let intact = fs::read(&models.mesh).unwrap();
    OpenOptions::new()
        .write(true)
        .open(&models.mesh)
        .unwrap()
        .set_len(intact.len() as u64 / 3)
        .unwrap();
    let err = cache.face_models(&Recorder::default()).unwrap_err();
    let msg = err.to_string();
    eprintln!("{msg}");
    assert!(matches!(err, DataError::Damaged { .. }), "{msg}");
    assert!(
        msg.contains(&models.mesh.display().to_string())
            && msg.contains("is truncated")
            && msg.contains("omokage fetch --rebuild"),
        "{msg}"
    );

    // The rebuild path fetches and converts again; the model is whole.
    let rec = Recorder::default();
    assert_eq!(cache.repair_face_models(&rec).unwrap(), models);
    assert!(
        rec.events().iter().any(|e| e.contains("is truncated")),
        "{:#?}",
        rec.events()
    );
    assert_eq!(fs::read(&models.mesh).unwrap(), intact);
    assert_eq!(cache.face_models(&Recorder::default()).unwrap(), models);
}
