//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong when reading or writing a label file or aligning.
///
/// Variants about a file carry its `path`, and every message names the problem.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AlignError {
    /// The label file does not exist.
    #[error("{}: no such file", path.display())]
    NotFound {
        /// The file that was asked for.
        path: PathBuf,
    },

    /// The file exists but could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file being read or written.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },

    /// A label file cannot be read or written (not a regular file, too large, a missing
    /// folder, a full disk, ...); the message names the path.
    #[error(transparent)]
    File(#[from] omokage_files::FilesError),

    /// A line of a label file is not `start end symbol`.
    #[error("{}: bad line {line}: {reason}", path.display())]
    BadLine {
        /// The file being read (empty for text parsed from memory).
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong with it.
        reason: String,
    },

    /// The label file lists symbols only (the 1-column form), so there are no times.
    #[error("{}: no times (the label file lists symbols only)", path.display())]
    NoTimes {
        /// The file being read.
        path: PathBuf,
    },

    /// A label ends before it starts, or starts before the previous one ends.
    #[error("{}: line {line}: non-monotonic times: {reason}", path.display())]
    NonMonotonic {
        /// The file being read.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// Which times are out of order.
        reason: String,
    },

    /// The label file has no labels.
    #[error("{}: no labels", path.display())]
    EmptyLab {
        /// The file being read.
        path: PathBuf,
    },

    /// A label to be written has a negative, non-finite or out-of-order time, or a symbol
    /// with white space in it.
    #[error("label {index}: {reason}")]
    BadLabel {
        /// 0-based index of the label.
        index: usize,
        /// What is wrong with it.
        reason: String,
    },

    /// One of the feature sequences has no frames (empty or too short audio).
    #[error("the {which} has no feature frames (empty audio)")]
    NoFrames {
        /// `"recording"` or `"reference"`.
        which: &'static str,
    },

    /// The two feature sequences were computed with different settings.
    #[error("recording and reference features differ: {0}")]
    Incompatible(String),

    /// The reference boundaries are not finite, increasing times inside the reference.
    #[error("reference boundary {index} ({time_s} s): {reason}")]
    BadBoundary {
        /// 0-based index into the boundaries.
        index: usize,
        /// The offending time, seconds.
        time_s: f64,
        /// What is wrong with it.
        reason: String,
    },

    /// The alignment would need more memory than [`AlignConfig::max_cells`](crate::AlignConfig::max_cells) allows.
    #[error(
        "recording ({recording_s:.1} s) and reference ({reference_s:.1} s) are too long to align \
         ({cells} band cells, limit {limit}); split the recording into sentences"
    )]
    TooLong {
        /// Recording length, seconds.
        recording_s: f64,
        /// Reference length, seconds.
        reference_s: f64,
        /// Band cells needed.
        cells: usize,
        /// The configured limit.
        limit: usize,
    },

    /// No warping path satisfies the slope constraint (the lengths differ by more than
    /// the step pattern allows).
    #[error(
        "no warping path: recording {recording_frames} frames, reference {reference_frames} \
         frames, beyond what the step pattern allows"
    )]
    NoPath {
        /// Recording frames.
        recording_frames: usize,
        /// Reference frames.
        reference_frames: usize,
    },

    /// The recording is more than twice or less than half as long as the reference, so no
    /// path can pair them (checked before any reference audio is made).
    #[error(
        "the recording ({recording_s:.1} s) and the transcript read by our voice \
         ({reference_s:.1} s) differ in length by more than 2x: a wrong or incomplete transcript?"
    )]
    LengthMismatch {
        /// Recording length, seconds.
        recording_s: f64,
        /// Reference length, seconds.
        reference_s: f64,
    },

    /// A piece of the reference could not be made or is not as announced (see
    /// [`align_long`](crate::align_long)), or a chunk of the recording cannot be aligned.
    #[error("{0}")]
    Reference(String),

    /// A configuration value is out of range.
    #[error("bad configuration: {0}")]
    Config(String),
}
