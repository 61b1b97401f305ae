//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong when reading a WAV file or extracting F0.
///
/// Variants about a file carry its `path`, and every message names the
/// problem, so `eprintln!("{err}")` is enough for a user to act on it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PitchError {
    /// The file does not exist.
    #[error("{}: no such file", path.display())]
    NotFound {
        /// The file that was asked for.
        path: PathBuf,
    },

    /// The file exists but could not be read (permissions, I/O error, ...).
    #[error("{}: cannot read the file: {source}", path.display())]
    Io {
        /// The file being read.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },

    /// The file is not a RIFF/WAVE file, or its header is broken.
    #[error("{}: not a WAV file or broken WAV header: {reason}", path.display())]
    NotWav {
        /// The file being read.
        path: PathBuf,
        /// What was wrong with the header.
        reason: String,
    },

    /// The file is a WAV file, but in an encoding this crate does not read.
    #[error("{}: unsupported WAV format: {reason}", path.display())]
    UnsupportedFormat {
        /// The file being read.
        path: PathBuf,
        /// Which format it is, and what is supported.
        reason: String,
    },

    /// The header is valid but the sample data is not (truncated file,
    /// non-finite float samples, ...).
    #[error("{}: broken WAV sample data: {reason}", path.display())]
    BrokenData {
        /// The file being read.
        path: PathBuf,
        /// What was wrong with the data.
        reason: String,
    },

    /// The file cannot be used as an input: not a regular file (a FIFO, a device, a
    /// folder) or larger than the limit for recordings. The message names the file.
    #[error(transparent)]
    File(omokage_files::FilesError),

    /// The recording is longer than the reader accepts
    /// ([`MAX_RECORDING_S`](crate::MAX_RECORDING_S) or the limit given to
    /// [`read_wav_limited`](crate::read_wav_limited)).
    #[error(
        "{}: the recording is {duration_s:.1} s long, at most {max_s:.1} s are read; \
         split it into shorter files",
        path.display()
    )]
    RecordingTooLong {
        /// The file being read.
        path: PathBuf,
        /// Its length, in seconds.
        duration_s: f64,
        /// The limit, in seconds.
        max_s: f64,
    },

    /// The WAV file is valid but holds no samples at all.
    #[error("{}: the WAV file contains zero samples", path.display())]
    NoSamples {
        /// The file being read.
        path: PathBuf,
    },

    /// An [`Audio`](crate::Audio) given to [`extract_f0`](crate::extract_f0)
    /// is unusable (sample rate 0 or too high, non-finite sample, ...).
    #[error("invalid audio: {reason}")]
    InvalidAudio {
        /// What is wrong with it.
        reason: String,
    },

    /// A [`PitchConfig`](crate::PitchConfig) field is out of range.
    #[error("invalid pitch configuration: {reason}")]
    InvalidConfig {
        /// Which field, its value and the allowed range.
        reason: String,
    },

    /// The audio is shorter than one analysis frame, so no F0 can be measured.
    #[error(
        "audio too short for F0 extraction: {samples} samples = {duration_s:.6} s, \
         at least {min_samples} samples ({min_s} s, one frame) are needed"
    )]
    TooShort {
        /// Length of the audio, in samples.
        samples: usize,
        /// Length of the audio, in seconds.
        duration_s: f64,
        /// Smallest accepted length, in samples.
        min_samples: usize,
        /// Smallest accepted length, in seconds.
        min_s: f64,
    },

    /// The audio is longer than the configured limit
    /// ([`PitchConfig::max_duration_s`](crate::PitchConfig::max_duration_s)).
    #[error(
        "audio too long for F0 extraction: {duration_s:.1} s, the limit is {max_s:.1} s \
         (PitchConfig::max_duration_s); split the recording or raise the limit"
    )]
    TooLong {
        /// Length of the audio, in seconds.
        duration_s: f64,
        /// The configured limit, in seconds.
        max_s: f64,
    },
}
