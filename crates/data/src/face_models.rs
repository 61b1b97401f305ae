//! MediaPipe's face models (face detector, face mesh, selfie segmentation): taken from the
//! PyPI wheel `mediapipe` (only unzipped, never installed or run) and converted to ONNX by
//! `convert_tflite.py` (see `convert_tflite.md` beside it for the models' inputs and outputs).
//!
//! The converter needs the PyPI packages `tflite`, `onnx` and `numpy` (and what they import).
//! They are installed into the scratch folder with `pip install --target --no-deps
//! --only-binary :all: --require-hashes` from `convert_tflite.requirements.txt`, which pins
//! each to one version and the SHA-256 of its wheels: only wheels, so no build code runs.
//! The converter then runs with that folder as its only package folder (`python3 -S`).
//! Every input and output is checked against a pinned SHA-256: the wheel, each `.tflite`,
//! and each `.onnx` written (the converter is deterministic).

use std::fs;
use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::tools::{self, Wanted};
use crate::{DataError, Progress, WheelPin, dictionary, file_name, io_err, manifest};

/// The version of the PyPI package `mediapipe` the models come from.
pub(crate) const MEDIAPIPE_VERSION: &str = "0.10.14";

/// The one wheel of `mediapipe` that is downloaded (its model files are the same in every
/// wheel of the version; only they and the licence are read).
pub(crate) const WHEEL: WheelPin = WheelPin {
    name: "mediapipe",
    version: MEDIAPIPE_VERSION,
    file: "mediapipe-0.10.14-cp311-cp311-manylinux_2_17_x86_64.manylinux2014_x86_64.whl",
    sha256: "a807328339e7356fda0bb14df12fedbf1d33bdf81649c5f8666b0026b1cc30b4",
    platform: "manylinux2014_x86_64",
};

/// The licence text of the models (Apache-2.0, with the notices of bundled code) in the wheel.
const LICENCE_MEMBER: &str = "mediapipe-0.10.14.dist-info/LICENSE";
/// Its name in the face models folder.
pub(crate) const LICENCE: &str = "LICENSE";

/// One model: its file in the wheel and the SHA-256 of that file and of the ONNX written.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ModelPin {
    /// Path of the `.tflite` in the wheel.
    pub(crate) member: &'static str,
    /// Its SHA-256 (hex).
    pub(crate) tflite_sha256: &'static str,
    /// The file name of the ONNX model in the face models folder.
    pub(crate) onnx: &'static str,
    /// The SHA-256 of the ONNX model that `convert_tflite.py` writes (hex).
    pub(crate) onnx_sha256: &'static str,
}

/// Everything a face models folder is built from.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Pins {
    /// The wheel holding the models.
    pub(crate) wheel: WheelPin,
    /// The detector, the mesh and the segmentation model, in that order.
    pub(crate) models: [ModelPin; 3],
}

/// The pins (the values of `convert_tflite.md`).
pub(crate) const PINS: Pins = Pins {
    wheel: WHEEL,
    models: [
        ModelPin {
            member: "mediapipe/modules/face_detection/face_detection_short_range.tflite",
            tflite_sha256: "bbff11cebd1eb27a1e004cae0b0e63ec8c551cbf34a4451148b4908b8db3eca8",
            onnx: "face_detection_short_range.onnx",
            onnx_sha256: "3ef58bc555e1940ef42d86b27f3f5fbca781ec14aa3d4cba534cf4e02c74b8bd",
        },
        ModelPin {
            member: "mediapipe/modules/face_landmark/face_landmark.tflite",
            tflite_sha256: "1055cb9d4a9ca8b8c688902a3a5194311138ba256bcc94e336d8373a5f30c814",
            onnx: "face_landmark.onnx",
            onnx_sha256: "d15e0fb1bc1cb723d2860a9f18f689d7ebdf1cd98bd54d8807de8a0138131f98",
        },
        ModelPin {
            member: "mediapipe/modules/selfie_segmentation/selfie_segmentation.tflite",
            tflite_sha256: "9ee168ec7c8f2a16c56fe8e1cfbc514974cbbb7e434051b455635f1bd1462f5c",
            onnx: "selfie_segmentation.onnx",
            onnx_sha256: "c258ba6bc67b7e50d7cf774c0318b865cc61b8774562b82b9ae265a827b78c23",
        },
    ],
};

/// The converter, written into the scratch folder and run there.
const CONVERTER: &str = include_str!("convert_tflite.py");
/// The converter's packages, pinned with hashes (`tools/face-models/pin_converter_requirements.py`).
pub(crate) const REQUIREMENTS: &str = include_str!("convert_tflite.requirements.txt");
/// Time limit of one conversion (a few seconds each).
const CONVERT_TIMEOUT: Duration = Duration::from_secs(5 * 60);

/// The credit line of the face models (Apache-2.0).
pub const FACE_MODELS_CREDIT: &str = "MediaPipe face detector (BlazeFace short range), face mesh \
and selfie segmentation models: Copyright The MediaPipe Authors (Google LLC). Apache License \
2.0; the full text is the LICENSE file in the face models folder. Taken from the PyPI wheel \
mediapipe 0.10.14 and converted to ONNX.";

/// MediaPipe's face models as ONNX files (opset 13), from [`Cache::face_models`].
///
/// Inputs and outputs keep the TFLite names, NHWC shapes and float32: feed `[1, H, W, 3]`
/// RGB, row-major, top row first. The folder also holds the models' licence (`LICENSE`,
/// Apache-2.0) and `SOURCE.txt` (package, version and SHA-256 of everything used).
///
/// [`Cache::face_models`]: crate::Cache::face_models
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub struct FaceModels {
    /// The face detector (BlazeFace, `face_detection_short_range`: faces within about 2 m).
    /// Input `input` `[1, 128, 128, 3]` in **[-1, 1]** (`p / 127.5 - 1`), the whole picture
    /// fitted into the square with its aspect kept; outputs `regressors` `[1, 896, 16]`
    /// (box and 6 keypoints per anchor) and `classificators` `[1, 896, 1]` (score logits).
    pub detector: PathBuf,
    /// The face mesh (`face_landmark`, 468 points). Input `input_1` `[1, 192, 192, 3]` in
    /// **[0, 1]**: the detected face, rotated upright, scaled by 1.5 and made square;
    /// outputs `conv2d_21` `[1, 1, 1, 1404]` (468 × x, y, z in pixels of the crop) and
    /// `conv2d_31` `[1, 1, 1, 1]` (face-presence logit).
    pub mesh: PathBuf,
    /// The person mask (`selfie_segmentation`). Input `input_1` `[1, 256, 256, 3]` in
    /// **[0, 1]**, the whole picture stretched to the square; output `activation_10`
    /// `[1, 256, 256, 1]`, the probability of "person" per pixel.
    pub segmentation: PathBuf,
    /// The folder holding them, their licence and `SOURCE.txt`.
    pub dir: PathBuf,
}

impl FaceModels {
    /// The models of the folder `dir`.
    pub(crate) fn in_dir(dir: PathBuf) -> FaceModels {
        let [detector, mesh, segmentation] = PINS.models.map(|m| dir.join(m.onnx));
        FaceModels {
            detector,
            mesh,
            segmentation,
            dir,
        }
    }
}

/// Fetches the models and their licence into `staged` (created), converting them in
/// `work`; also writes `SOURCE.txt`.
pub(crate) fn build(
    work: &Path,
    staged: &Path,
    pins: &Pins,
    progress: &dyn Progress,
) -> Result<(), DataError> {
    let what = "the face models";
    let python =
        tools::python_with_pip().ok_or_else(|| DataError::NoPython { what: what.into() })?;
    fs::create_dir_all(staged).map_err(|e| io_err(format!("creating {}", staged.display()), e))?;

    progress.message(&format!(
        "Fetching the face models: PyPI wheel {} {} (~36 MB) with pip...",
        pins.wheel.name, pins.wheel.version
    ));
    let wheel_dir = work.join("wheel");
    let wheel = crate::download_wheel(&wheel_dir, &pins.wheel, progress)?;
    let tflite_dir = work.join("tflite");
    let tflite: Vec<PathBuf> = pins
        .models
        .iter()
        .map(|m| tflite_dir.join(file_name(Path::new(m.member))))
        .collect();
    let mut wanted: Vec<Wanted> = pins
        .models
        .iter()
        .zip(&tflite)
        .map(|(m, dest)| Wanted {
            suffix: m.member.into(),
            dest: dest.clone(),
        })
        .collect();
    wanted.push(Wanted {
        suffix: LICENCE_MEMBER.into(),
        dest: staged.join(LICENCE),
    });
    let found = tools::extract_zip(&wheel, &wanted)?;
    if let Some(i) = found.iter().position(|f| !f) {
        return Err(DataError::Missing {
            file: wanted[i].suffix.clone(),
            package: format!("{} {}", pins.wheel.name, pins.wheel.version),
        });
    }
    for (m, file) in pins.models.iter().zip(&tflite) {
        crate::verify_sha256(file, m.tflite_sha256)?;
    }
    // The wheel is no longer needed; free the disk space early.
    let _ = fs::remove_dir_all(&wheel_dir);

    progress.message(&format!(
        "Installing the converter's packages ({}; ~30 MB of wheels) into a scratch folder \
         with pip...",
        requirement_pins().join(", ")
    ));
    let packages = work.join("packages");
    install_converter(&python, &packages, work, progress)?;
    let script_dir = work.join("converter");
    fs::create_dir_all(&script_dir)
        .map_err(|e| io_err(format!("creating {}", script_dir.display()), e))?;
    let script = script_dir.join("convert_tflite.py");
    dictionary::write_text(&script, CONVERTER)?;

    progress.begin(
        "Converting the face models to ONNX",
        Some(pins.models.len() as u64),
    );
    let converted = (|| {
        for (i, (m, file)) in pins.models.iter().zip(&tflite).enumerate() {
            convert(
                &python,
                &packages,
                &script,
                file,
                &staged.join(m.onnx),
                m.onnx_sha256,
            )?;
            progress.set_position(i as u64 + 1);
        }
        Ok(())
    })();
    progress.end();
    converted?;

    let mut source = format!(
        "{FACE_MODELS_CREDIT}\n\
         from PyPI {}=={} ({}, SHA-256 {}),\n\
         converted to ONNX (opset 13) by omokage-data's convert_tflite.py (SHA-256 {}) with the \
         PyPI wheels {}\n",
        pins.wheel.name,
        pins.wheel.version,
        file_name(&wheel),
        pins.wheel.sha256,
        sha256_of(&script)?,
        requirement_pins().join(" ")
    );
    for m in &pins.models {
        source.push_str(&format!(
            "SHA-256 {} {} from SHA-256 {} {}\n",
            m.onnx_sha256, m.onnx, m.tflite_sha256, m.member
        ));
    }
    dictionary::write_text(&staged.join("SOURCE.txt"), &source)
}

fn sha256_of(file: &Path) -> Result<String, DataError> {
    manifest::sha256_file(file).map_err(|e| io_err(format!("reading {}", file.display()), e))
}

/// `name==version` of every package in [`REQUIREMENTS`].
pub(crate) fn requirement_pins() -> Vec<&'static str> {
    REQUIREMENTS
        .lines()
        .filter(|l| l.starts_with(|c: char| c.is_ascii_alphanumeric()))
        .filter_map(|l| l.split_whitespace().next())
        .collect()
}

/// Installs the converter's packages into `target` with the pip of `python` (wheels only,
/// every file checked against its pinned hash, nothing else installed).
fn install_converter(
    python: &tools::Tool,
    target: &Path,
    work: &Path,
    progress: &dyn Progress,
) -> Result<(), DataError> {
    let requirements = work.join("converter-requirements.txt");
    dictionary::write_text(&requirements, REQUIREMENTS)?;
    let mut cmd = python.command();
    cmd.args(["-m", "pip", "install", "--target"])
        .arg(target)
        .args(["--no-deps", "--only-binary", ":all:", "--require-hashes"])
        .args(["--no-compile", "--disable-pip-version-check", "--no-input"])
        .arg("-r")
        .arg(&requirements);
    tools::run(&mut cmd, tools::PIP_TIMEOUT, progress).map_err(|e| DataError::Fetch {
        what: "the packages of the face model converter".into(),
        attempts: vec![format!(
            "PyPI wheels {} (pinned for CPython 3.11 to 3.14 on Linux x86_64 and aarch64) \
             with pip: {e}",
            requirement_pins().join(" ")
        )],
    })
}

/// Converts `input` to `output` with the converter `script`, the packages of `packages`
/// and nothing else, and checks that the result has the SHA-256 `sha256` (a file that does
/// not is removed).
fn convert(
    python: &tools::Tool,
    packages: &Path,
    script: &Path,
    input: &Path,
    output: &Path,
    sha256: &str,
) -> Result<(), DataError> {
    let model = file_name(input);
    let mut cmd = python.command();
    // -S: no site-packages (only the pinned packages on PYTHONPATH), -s: no user site,
    // -B: no bytecode files.
    cmd.args(["-S", "-s", "-B"])
        .arg(script)
        .arg(input)
        .arg(output)
        .env("PYTHONPATH", packages)
        .env("PYTHONNOUSERSITE", "1")
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .env_remove("PYTHONHOME")
        .env_remove("PYTHONSTARTUP");
    let ran = tools::run_limited(&mut cmd, CONVERT_TIMEOUT, false)?;
    match ran.status {
        Some(s) if s.success() => {}
        Some(s) if s.code() == Some(2) => {
            // convert_tflite.py: "convert_tflite: IN: unsupported: WHAT".
            let why = ran
                .tail
                .lines()
                .rev()
                .find_map(|l| l.split_once(": unsupported: ").map(|(_, w)| w.trim()))
                .unwrap_or(ran.tail.trim())
                .to_string();
            return Err(DataError::Convert {
                model,
                message: format!("the model uses what the converter does not support: {why}"),
            });
        }
        Some(s) => {
            return Err(DataError::Tool {
                command: ran.command,
                status: s.to_string(),
                output: ran.tail,
            });
        }
        None => {
            return Err(DataError::Timeout {
                command: ran.command,
                seconds: CONVERT_TIMEOUT.as_secs(),
                output: ran.tail,
            });
        }
    }
    if !output.is_file() {
        return Err(DataError::Convert {
            model,
            message: format!("the converter ended well but wrote no {}", output.display()),
        });
    }
    crate::verify_sha256(output, sha256).inspect_err(|_| {
        let _ = fs::remove_file(output);
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Quiet;

    #[test]
    fn requirements_pin_every_package_with_hashes() {
        let pins = requirement_pins();
        for name in [
            "tflite",
            "flatbuffers",
            "onnx",
            "numpy",
            "protobuf",
            "ml_dtypes",
            "typing_extensions",
        ] {
            assert!(
                pins.iter().any(|p| p
                    .split_once("==")
                    .is_some_and(|(n, v)| n == name && !v.is_empty())),
                "{name}: {pins:?}"
            );
        }
        // One logical line per package, each pinned with `==` and at least one hash (pip
        // refuses the file otherwise).
        let logical = REQUIREMENTS.replace("\\\n", " ");
        let lines: Vec<&str> = logical
            .lines()
            .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
            .collect();
        assert_eq!(lines.len(), pins.len());
        for l in lines {
            assert!(l.contains("==") && l.contains("--hash=sha256:"), "{l}");
        }
    }

    /// The converter's failures, on the real packages: a model with ops it does not know is
    /// named with the op, and an output whose hash is not the pinned one is refused and
    /// removed. (Needs PyPI, like the other fetching tests.)
    #[test]
    fn converter_failures_are_clear() {
        let tmp = tempfile::tempdir().unwrap();
        let work = tmp.path();
        let python = tools::python_with_pip().expect("python3 with pip");
        let wheel = crate::download_wheel(&work.join("wheel"), &WHEEL, &Quiet).unwrap();
        let attention = work.join("face_landmark_with_attention.tflite");
        let detector = work.join("face_detection_short_range.tflite");
        let found = tools::extract_zip(
            &wheel,
            &[
                Wanted {
                    suffix: "mediapipe/modules/face_landmark/face_landmark_with_attention.tflite"
                        .into(),
                    dest: attention.clone(),
                },
                Wanted {
                    suffix: PINS.models[0].member.into(),
                    dest: detector.clone(),
                },
            ],
        )
        .unwrap();
        assert_eq!(found, [true, true]);
        let packages = work.join("packages");
        install_converter(&python, &packages, work, &Quiet).unwrap();
        let script = work.join("convert_tflite.py");
        fs::write(&script, CONVERTER).unwrap();

        let out = work.join("attention.onnx");
        let err = convert(&python, &packages, &script, &attention, &out, "00").unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, DataError::Convert { .. }), "{msg}");
        assert!(
            msg.contains("face_landmark_with_attention.tflite")
                && msg.contains("Landmarks2TransformMatrix"),
            "{msg}"
        );
        assert!(!out.exists());

        let out = work.join("detector.onnx");
        let wrong = "2222222222222222222222222222222222222222222222222222222222222222";
        let err = convert(&python, &packages, &script, &detector, &out, wrong).unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, DataError::Checksum { .. }), "{msg}");
        assert!(
            msg.contains(wrong) && msg.contains(PINS.models[0].onnx_sha256),
            "{msg}"
        );
        assert!(!out.exists());
        // The pinned hash is the one the pinned packages give.
        convert(
            &python,
            &packages,
            &script,
            &detector,
            &out,
            PINS.models[0].onnx_sha256,
        )
        .unwrap();
    }
}
