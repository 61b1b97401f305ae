//! Prosody edits: a user's changes to how a text is pitched, saved with the text.
//!
//! The studio's pitch editor writes this file and `omokage say --prosody FILE` reads it.
//! It holds the text, the style with every parameter as the user left it, and per
//! sentence the High/Low of each mora and where the accent phrases start:
//!
//! ```json
//! {
//!   "omokage_prosody": 1,
//!   "text": "雨が降っています。",
//!   "style": { "name": "default", "speaker": { "base_f0_hz": 330.0 }, "nonlinguistic": {} },
//!   "sentences": [
//!     { "text": "雨が降っています。", "phrase_starts": [0, 3], "tones": "HLLLHHHLL" }
//!   ]
//! }
//! ```
//!
//! A sentence edit applies to every sentence of the spoken text with the same text (so a
//! text edited after its pitch keeps the edits of the sentences that did not change);
//! `phrase_starts` is applied before `tones`. Omitted fields change nothing; the style's
//! omitted parameters take their defaults, as in a style TOML file.

use std::path::Path;

use omokage_accent::Text;
use omokage_f0model::style::Style;
use serde::{Deserialize, Serialize};

/// The version of the format this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;

/// Largest prosody file read, bytes (a 100,000-character text with its edits fits).
pub const MAX_FILE_BYTES: u64 = 16 << 20;

/// Why edits could not be read or applied.
#[derive(Debug, thiserror::Error)]
pub enum ProsodyError {
    /// The file could not be read.
    #[error("cannot read the prosody file {path}: {message}")]
    Read {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// The file is not a prosody edits file of a version this build reads.
    #[error("{path} is not a prosody edits file: {message}")]
    Format {
        /// The file.
        path: String,
        /// What is wrong with it.
        message: String,
    },
    /// An edit does not fit its sentence.
    #[error(transparent)]
    Edit(#[from] omokage_accent::AccentError),
    /// The edited style is out of range.
    #[error("the edited style: {0}")]
    Style(#[from] omokage_f0model::F0Error),
}

/// The edits of one text.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProsodyEdits {
    /// Format version ([`FORMAT_VERSION`]).
    pub omokage_prosody: u32,
    /// The text that was edited (spoken when no other text is given).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub text: Option<String>,
    /// The style as edited, every parameter; `None`: the style chosen otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub style: Option<Style>,
    /// Per-sentence edits.
    #[serde(default)]
    pub sentences: Vec<SentenceEdit>,
}

/// The edits of one sentence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SentenceEdit {
    /// The sentence's text, as the text front end split it.
    pub text: String,
    /// The first mora of every accent phrase (0-based mora indices).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phrase_starts: Option<Vec<usize>>,
    /// `H` or `L` for every mora, in order.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tones: Option<String>,
}

/// What [`ProsodyEdits::apply`] did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Applied {
    /// Sentences of the text that were edited.
    pub edited: usize,
    /// Texts of sentence edits that matched no sentence.
    pub unmatched: Vec<String>,
}

impl ProsodyEdits {
    /// Edits that change nothing, for `text`.
    pub fn new(text: Option<String>) -> ProsodyEdits {
        ProsodyEdits {
            omokage_prosody: FORMAT_VERSION,
            text,
            style: None,
            sentences: Vec::new(),
        }
    }

    /// Reads and checks a prosody file.
    pub fn load(path: &Path) -> Result<ProsodyEdits, ProsodyError> {
        let shown = path.display().to_string();
        let read = |message: String| ProsodyError::Read {
            path: shown.clone(),
            message,
        };
        let size = std::fs::metadata(path)
            .map_err(|e| read(e.to_string()))?
            .len();
        if size > MAX_FILE_BYTES {
            return Err(read(format!(
                "it has {size} bytes; at most {MAX_FILE_BYTES} are read"
            )));
        }
        let bytes = std::fs::read(path).map_err(|e| read(e.to_string()))?;
        ProsodyEdits::from_json(&bytes, &shown)
    }

    /// Parses and checks edits from JSON; `source` names it in errors.
    pub fn from_json(bytes: &[u8], source: &str) -> Result<ProsodyEdits, ProsodyError> {
        let format = |message: String| ProsodyError::Format {
            path: source.to_string(),
            message,
        };
        let edits: ProsodyEdits =
            serde_json::from_slice(bytes).map_err(|e| format(e.to_string()))?;
        if edits.omokage_prosody != FORMAT_VERSION {
            return Err(format(format!(
                "version {} (this omokage reads version {FORMAT_VERSION})",
                edits.omokage_prosody
            )));
        }
        edits.validate()?;
        Ok(edits)
    }

    /// Checks what can be checked without the text: the edited style's ranges.
    pub fn validate(&self) -> Result<(), ProsodyError> {
        if let Some(style) = &self.style {
            style.validate()?;
        }
        Ok(())
    }

    /// The edits as pretty JSON.
    pub fn to_json(&self) -> String {
        // Plain data (strings, numbers, vectors): serialising cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Applies the sentence edits to an analysed text (the style is the caller's to use).
    pub fn apply(&self, text: &mut Text) -> Result<Applied, ProsodyError> {
        let mut applied = Applied::default();
        for edit in &self.sentences {
            let key = edit.text.trim();
            let mut matched = false;
            for sentence in text.sentences.iter_mut().filter(|s| s.text.trim() == key) {
                if let Some(starts) = &edit.phrase_starts {
                    sentence.set_accent_phrase_starts(starts)?;
                }
                if let Some(tones) = &edit.tones {
                    sentence.set_tones(tones)?;
                }
                matched = true;
                applied.edited += 1;
            }
            if !matched {
                applied.unmatched.push(edit.text.clone());
            }
        }
        Ok(applied)
    }
}
