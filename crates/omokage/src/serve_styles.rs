//! The studio's style page: recordings in, a learned speaking style out.
//!
//! The page (`web/styles.js`) records the reading list from the microphone (or takes WAV +
//! transcript files) and sends them here; the style is learned by
//! [`analyze_cli::learn_style`], the very code of `omokage learn`, and saved as
//! `DATA/styles/NAME.toml`, where `GET /api/info` lists it and `/api/speak` uses it.
//!
//! API (JSON in and out; errors are `{"error": "..."}` with a 4xx/5xx status):
//! - `GET /api/script`: `{sentences: [text, ...], instructions}`, the reading list of
//!   `omokage learn --script`.
//! - `POST /api/styles/NAME` `{voice?, replace?, recordings: [{wav, text, name?}, ...]}`:
//!   `wav` a WAV file (RIFF/WAVE or RF64, any rate, 8-32 bit, mono or stereo) as base64,
//!   `text` its transcript (one or more sentences), `name` how the report names it
//!   (default `01`, `02`, ...); `voice` (`mei`, the default, or `nitech`) synthesizes the
//!   alignment reference and gives the starting style; `replace` overwrites a style of that
//!   name. Learns the style as `omokage learn` does (recordings that do not align to their
//!   transcript are skipped; 5-fold cross-validation, at most one fold per sentence) and
//!   writes `DATA/styles/NAME.toml` atomically; answers `{name, voice, sentences, fit_pct,
//!   cv_pct, folds, advice, seconds, skipped: [{recording, name, problems}], per_recording: [{name,
//!   sentences, skipped, problems, fit_pct, cv_pct, rmse_cents, reliable}], per_sentence:
//!   [{name, recording, fit_pct, cv_pct, rmse_cents, reliable}]}` with the percentages the
//!   mean absolute relative deviation of F0 (eq. 1 unsigned; `cv_pct` null without
//!   cross-validation, i.e. for one sentence), `advice` null or a sentence saying when more
//!   recordings would help (as `learn` warns), `recording` a 0-based index into
//!   `recordings` and `seconds` the time the learning took.
//!
//!   Refused, leaving no file behind: 400 for a name that is not a safe name or is a
//!   preset's (`default`, `tokyo`, `osaka`), no recordings, a `wav` that is not base64 or
//!   not a WAV file by its first bytes, an empty transcript, transcripts over
//!   [`MAX_TRANSCRIPT_CHARS`] characters together, a recording that cannot be analysed, and
//!   recordings none of which aligns to its transcript; 409 when the style exists and
//!   `replace` is not set; 413 for more than [`MAX_AUDIO_BYTES`] of audio (decoded) or a
//!   body over [`MAX_BODY_BYTES`].
//!
//! One style is learned at a time (a second request waits): learning takes seconds to tens
//! of seconds and holds the request's audio in memory. The uploaded WAV files are written
//! to a private scratch folder (the WAV reader of `omokage learn` reads files), removed when
//! the request ends, whatever its outcome.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use axum::Json;
use axum::Router;
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{DefaultBodyLimit, Path as UrlPath, State};
use axum::http::StatusCode;
use axum::routing::{get, post};
use base64::Engine as _;
use omokage::styles;
use serde::Deserialize;
use serde_json::{Value, json};

use crate::analyze_cli::{self, LearnEvent, LearnRecording, Learned};
use crate::serve_cli::{ApiError, Studio, bad, blocking, internal, parse_voice, safe_name};

/// Most audio one request may carry, bytes of WAV files after base64 decoding (50 MiB:
/// about 9 minutes of 48 kHz 16-bit mono).
pub(crate) const MAX_AUDIO_BYTES: usize = 50 << 20;

/// Largest request body, bytes: the audio as base64 (4 characters per 3 bytes) and 8 MiB
/// for the transcripts and the JSON around them.
pub(crate) const MAX_BODY_BYTES: usize = MAX_AUDIO_BYTES.div_ceil(3) * 4 + (8 << 20);

/// Longest transcripts of one request, characters (Unicode scalar values), all recordings'
/// together.
pub(crate) const MAX_TRANSCRIPT_CHARS: usize = 100_000;

// The body holds the audio as base64 and the transcripts, at most 6 bytes a character
// (JSON's `\uXXXX`).
const _: () = assert!(MAX_BODY_BYTES > MAX_AUDIO_BYTES.div_ceil(3) * 4 + MAX_TRANSCRIPT_CHARS * 6);

/// Most recordings in one request.
pub(crate) const MAX_RECORDINGS: usize = 1_000;

/// Longest name of a recording in a request, characters.
const MAX_RECORDING_NAME_CHARS: usize = 64;

/// Folds of the cross-validation (as `omokage learn`'s default `--folds`).
const FOLDS: usize = 5;

/// Held while a style is learned: one at a time.
static LEARNING: Mutex<()> = Mutex::new(());

/// Held from the check that a style file may be written to its rename into place, so two
/// requests for one new name cannot both succeed.
static WRITING: Mutex<()> = Mutex::new(());

/// The style page's routes: `GET /api/script` and `POST /api/styles/{name}`.
pub(crate) fn routes() -> Router<Arc<Studio>> {
    Router::new().route("/api/script", get(script)).route(
        "/api/styles/{name}",
        post(learn).layer(DefaultBodyLimit::max(MAX_BODY_BYTES)),
    )
}

async fn script() -> Json<Value> {
    Json(json!({
        "sentences": analyze_cli::SCRIPT,
        "instructions": "Read each sentence naturally, one recording per sentence.",
    }))
}

#[derive(Deserialize)]
struct LearnRequest {
    /// The voice of the alignment reference and of the starting style.
    #[serde(default = "default_voice")]
    voice: String,
    /// Overwrite a style of that name.
    #[serde(default)]
    replace: bool,
    /// The recordings.
    #[serde(default)]
    recordings: Vec<Upload>,
}

fn default_voice() -> String {
    "mei".into()
}

/// One uploaded recording.
#[derive(Deserialize)]
struct Upload {
    /// The WAV file, base64 (a `data:...;base64,` prefix is allowed).
    wav: String,
    /// Its transcript.
    #[serde(default)]
    text: String,
    /// How the report names it.
    #[serde(default)]
    name: Option<String>,
}

/// A recording that passed the checks, decoded.
struct Checked {
    /// How the report names it.
    name: String,
    /// How messages name it: `recording N (NAME)`.
    shown: String,
    /// Its transcript, trimmed.
    text: String,
    /// The WAV file (empty once written to the scratch folder).
    wav: Vec<u8>,
}

async fn learn(
    State(studio): State<Arc<Studio>>,
    UrlPath(name): UrlPath<String>,
    body: Result<Bytes, BytesRejection>,
) -> Result<Json<Value>, ApiError> {
    check_name(&name)?;
    let body = body.map_err(|e| {
        let status = e.status();
        if status == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError(
                status,
                format!(
                    "the request is larger than {} MB: send at most {} MB of audio",
                    MAX_BODY_BYTES >> 20,
                    MAX_AUDIO_BYTES >> 20
                ),
            )
        } else {
            ApiError(
                status,
                format!("cannot read the request: {}", e.body_text()),
            )
        }
    })?;
    let styles_dir = studio.data.join("styles");
    let target = styles_dir.join(format!("{name}.toml"));
    let made = name.clone();
    let body = blocking(move || {
        let req: LearnRequest = serde_json::from_slice(&body).map_err(|e| {
            bad(format!(
                "the request is not JSON of the form {{voice, replace, recordings: [{{wav, \
                 text}}]}}: {e}"
            ))
        })?;
        drop(body);
        let voice = parse_voice(&req.voice)?;
        if target.exists() && !req.replace {
            return Err(exists(&name));
        }
        let mut checked = check_recordings(req.recordings)?;
        let engine = studio.engine(voice)?;
        let started = Instant::now();
        let learned = {
            let _one_at_a_time = LEARNING.lock().unwrap_or_else(|p| p.into_inner());
            learn_from(&engine, &mut checked, &name, voice.name())?
        };
        let seconds = started.elapsed().as_secs_f64();
        let text = styles::to_toml(&learned.style).map_err(internal)?;
        {
            let _writing = WRITING.lock().unwrap_or_else(|p| p.into_inner());
            if target.exists() && !req.replace {
                return Err(exists(&name));
            }
            std::fs::create_dir_all(&styles_dir)
                .map_err(|e| internal(format!("cannot create {}: {e}", styles_dir.display())))?;
            omokage::output::write_atomic(&target, |w| {
                Ok(std::io::Write::write_all(w, text.as_bytes())?)
            })
            .map_err(|e| internal(format!("{e:#}")))?;
        }
        Ok(report(&made, voice.name(), &checked, &learned, seconds))
    })
    .await?;
    Ok(Json(body))
}

/// Refuses names that are not safe file names or that are a preset's (a style file would
/// hide the preset: the speak page looks for files first).
fn check_name(name: &str) -> Result<(), ApiError> {
    safe_name(name)?;
    if styles::PRESETS.iter().any(|p| p.eq_ignore_ascii_case(name)) {
        return Err(bad(format!(
            "{name:?} is a built-in style's name ({}): choose another",
            styles::PRESETS.join(", ")
        )));
    }
    Ok(())
}

fn exists(name: &str) -> ApiError {
    ApiError(
        StatusCode::CONFLICT,
        format!("a style {name:?} exists already: choose another name or replace it"),
    )
}

/// Checks and decodes the uploads: at least one, each with a transcript and a WAV file by
/// its first bytes, within the limits.
fn check_recordings(uploads: Vec<Upload>) -> Result<Vec<Checked>, ApiError> {
    if uploads.is_empty() {
        return Err(bad("no recordings: record or upload at least one"));
    }
    if uploads.len() > MAX_RECORDINGS {
        return Err(bad(format!(
            "{} recordings: at most {MAX_RECORDINGS} in one request",
            uploads.len()
        )));
    }
    let too_much = || {
        ApiError(
            StatusCode::PAYLOAD_TOO_LARGE,
            format!(
                "more than {} MB of audio: send fewer or shorter recordings",
                MAX_AUDIO_BYTES >> 20
            ),
        )
    };
    // What the base64 decodes to, at least, before anything is decoded.
    let claimed: usize = uploads.iter().map(|u| u.wav.len() / 4 * 3).sum();
    if claimed > MAX_AUDIO_BYTES + 2 * uploads.len() {
        return Err(too_much());
    }
    let chars: usize = uploads.iter().map(|u| u.text.chars().count()).sum();
    if chars > MAX_TRANSCRIPT_CHARS {
        return Err(bad(format!(
            "the transcripts have {chars} characters together: at most \
             {MAX_TRANSCRIPT_CHARS}"
        )));
    }
    let mut total = 0usize;
    let mut out = Vec::with_capacity(uploads.len());
    for (i, u) in uploads.into_iter().enumerate() {
        let name = match u.name {
            Some(n) if n.chars().count() > MAX_RECORDING_NAME_CHARS => {
                return Err(bad(format!(
                    "recording {}: its name is longer than {MAX_RECORDING_NAME_CHARS} \
                     characters",
                    i + 1
                )));
            }
            Some(n) if !n.trim().is_empty() => n.trim().to_string(),
            _ => format!("{:02}", i + 1),
        };
        let text = u.text.trim().to_string();
        let shown = format!("recording {} ({name})", i + 1);
        if text.is_empty() {
            return Err(bad(format!(
                "{shown} has no transcript: give the text it says"
            )));
        }
        let b64 = match u.wav.trim().strip_prefix("data:") {
            Some(url) => url.split_once(',').map_or("", |(_, data)| data),
            None => u.wav.trim(),
        };
        let wav = base64::engine::general_purpose::STANDARD
            .decode(b64)
            .map_err(|e| bad(format!("{shown}: the wav is not base64: {e}")))?;
        total += wav.len();
        if total > MAX_AUDIO_BYTES {
            return Err(too_much());
        }
        if !is_wav(&wav) {
            return Err(bad(format!(
                "{shown} is not a WAV file (it does not start with RIFF....WAVE): record \
                 again, or convert it to WAV"
            )));
        }
        out.push(Checked {
            name,
            shown,
            text,
            wav,
        });
    }
    Ok(out)
}

/// Whether `bytes` open as a WAV file: RIFF (or RF64 / BW64) with the WAVE form type.
fn is_wav(bytes: &[u8]) -> bool {
    bytes.len() >= 12
        && matches!(&bytes[0..4], b"RIFF" | b"RF64" | b"BW64")
        && &bytes[8..12] == b"WAVE"
}

/// A private folder for one request's files, removed with everything in it when dropped.
struct Scratch(PathBuf);

impl Scratch {
    /// A new, empty folder only this user can read, under the system's temporary folder.
    fn new() -> Result<Scratch, ApiError> {
        static COUNT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos())
            .unwrap_or(0);
        let path = std::env::temp_dir().join(format!(
            "omokage-style-{}-{}-{nanos}",
            std::process::id(),
            COUNT.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
        ));
        let mut builder = std::fs::DirBuilder::new();
        #[cfg(unix)]
        std::os::unix::fs::DirBuilderExt::mode(&mut builder, 0o700);
        // Not create_dir_all: the folder must be new.
        builder.create(&path).map_err(|e| {
            internal(format!(
                "cannot create a scratch folder {}: {e}",
                path.display()
            ))
        })?;
        Ok(Scratch(path))
    }

    /// Writes `bytes` to a new file `name` in the folder.
    fn write(&self, name: &str, bytes: &[u8]) -> Result<PathBuf, ApiError> {
        let path = self.0.join(name);
        std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
            .and_then(|mut f| std::io::Write::write_all(&mut f, bytes))
            .map_err(|e| internal(format!("cannot write {}: {e}", path.display())))?;
        Ok(path)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Learns the style `name` from the checked recordings with `omokage learn`'s code (their
/// WAV bytes are moved to the scratch files, out of memory).
fn learn_from(
    engine: &omokage::Engine,
    checked: &mut [Checked],
    name: &str,
    voice: &str,
) -> Result<Learned, ApiError> {
    let scratch = Scratch::new()?;
    let mut recordings = Vec::with_capacity(checked.len());
    for (i, c) in checked.iter_mut().enumerate() {
        let wav = scratch.write(&format!("{:04}.wav", i + 1), &std::mem::take(&mut c.wav))?;
        recordings.push(LearnRecording {
            name: c.name.clone(),
            wav,
            shown: c.shown.clone(),
            transcript_shown: "its transcript".into(),
            text: c.text.clone(),
            lab: None,
        });
    }
    let prior = styles::default_style(voice);
    let mut skipped = Vec::new();
    let learned = analyze_cli::learn_style(
        engine,
        &recordings,
        &prior,
        FOLDS,
        name.to_string(),
        "made in the studio",
        &mut |event| {
            if let LearnEvent::Skipped {
                recording,
                problems,
            } = event
            {
                skipped.push(format!("{}: {}", recording.shown, problems.join("; ")));
            }
        },
    );
    learned.map_err(|e| {
        // The chain of causes, as the CLI prints it, with the scratch files named as the
        // user knows them.
        let mut text = String::new();
        for cause in e.chain().map(|c| c.to_string()) {
            // A cause its error already quotes is said once.
            if !text.contains(&cause) {
                if !text.is_empty() {
                    text.push_str(": ");
                }
                text.push_str(&cause);
            }
        }
        for r in &recordings {
            text = text.replace(&r.wav.display().to_string(), &r.shown);
        }
        if !skipped.is_empty() {
            text = format!(
                "{text}. Skipped, as they do not follow their transcripts: {}",
                skipped.join(". ")
            );
        }
        bad(text)
    })
}

/// A JSON number, or null for NaN and infinities.
fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// The answer to a successful learn.
fn report(name: &str, voice: &str, checked: &[Checked], l: &Learned, seconds: f64) -> Value {
    let skipped: Vec<Value> = l
        .skipped
        .iter()
        .map(|s| {
            json!({
                "recording": s.recording,
                "name": checked.get(s.recording).map(|c| c.name.as_str()),
                "problems": s.problems,
            })
        })
        .collect();
    let per_recording: Vec<Value> = checked
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let own: Vec<_> = l.sentences.iter().filter(|s| s.recording == i).collect();
            let problems = l
                .skipped
                .iter()
                .find(|s| s.recording == i)
                .map_or(&[][..], |s| s.problems.as_slice());
            let cv: Vec<_> = own.iter().filter_map(|s| s.cv.as_ref()).collect();
            let mean_cents = own.iter().map(|s| s.fit.rmse_cents).sum::<f64>() / own.len() as f64;
            json!({
                "name": c.name,
                "sentences": own.len(),
                "skipped": !problems.is_empty(),
                "problems": problems,
                "fit_pct": (!own.is_empty())
                    .then(|| analyze_cli::mean_pct(own.iter().map(|s| &s.fit)))
                    .and_then(finite),
                "cv_pct": (!cv.is_empty())
                    .then(|| analyze_cli::mean_pct(cv.iter().copied()))
                    .and_then(finite),
                "rmse_cents": finite(mean_cents),
                "reliable": !own.is_empty() && own.iter().all(|s| s.fit.reliable),
            })
        })
        .collect();
    let per_sentence: Vec<Value> = l
        .sentences
        .iter()
        .map(|s| {
            json!({
                "name": s.name,
                "recording": s.recording,
                "fit_pct": finite(s.fit.mean_abs_rel_dev_pct),
                "cv_pct": s.cv.as_ref().and_then(|c| finite(c.mean_abs_rel_dev_pct)),
                "rmse_cents": finite(s.fit.rmse_cents),
                "reliable": s.fit.reliable,
            })
        })
        .collect();
    json!({
        "name": name,
        "voice": voice,
        "sentences": l.sentences.len(),
        "fit_pct": finite(l.fit_pct()),
        "cv_pct": l.cv_pct().and_then(finite),
        "folds": l.folds,
        "advice": l.advice(),
        "seconds": seconds,
        "skipped": skipped,
        "per_recording": per_recording,
        "per_sentence": per_sentence,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wav_is_sniffed_by_its_bytes() {
        assert!(is_wav(b"RIFF\x24\0\0\0WAVEfmt "));
        assert!(is_wav(b"RF64\xff\xff\xff\xffWAVEds64"));
        assert!(!is_wav(b"RIFF\x24\0\0\0AVI LIST"));
        assert!(!is_wav(b"OggS\0\x02\0\0\0\0\0\0"));
        assert!(!is_wav(b"RIFF"));
    }

    #[test]
    fn presets_and_unsafe_names_are_refused() {
        for name in ["default", "tokyo", "Osaka", "../x", "", ".hidden", "a/b"] {
            assert!(check_name(name).is_err(), "{name}");
        }
        assert!(check_name("my_style-2").is_ok());
    }
}
