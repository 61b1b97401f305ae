//! The crate's typed error.

use std::path::PathBuf;

/// Everything that can go wrong while writing a video, a GIF or a PNG sequence.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    /// Width or height is zero, odd (H.264 4:2:0 needs even sizes) or too large.
    #[error("invalid frame size {width}x{height}: {reason}")]
    BadSize {
        /// Requested width in pixels.
        width: u32,
        /// Requested height in pixels.
        height: u32,
        /// Why the size is rejected.
        reason: &'static str,
    },
    /// Frames per second outside `1..=120`.
    #[error("invalid frame rate {0} fps: must be 1..=120")]
    BadFps(u32),
    /// A pushed frame does not hold `width * height * 4` bytes.
    #[error("frame {index} has {got} bytes, expected {expected} ({width}x{height} RGBA)")]
    FrameLength {
        /// Zero-based index of the offending frame.
        index: u64,
        /// Bytes given.
        got: usize,
        /// Bytes expected.
        expected: usize,
        /// Configured width.
        width: u32,
        /// Configured height.
        height: u32,
    },
    /// A bitrate or quantizer outside the encoder's range.
    #[error("invalid {what}: {value} ({range})")]
    BadRate {
        /// Which setting.
        what: &'static str,
        /// The value given.
        value: u32,
        /// The allowed range.
        range: &'static str,
    },
    /// The audio codec cannot take this sample rate.
    #[error("audio sample rate {rate} Hz is not supported by {codec} (supported: {supported})")]
    SampleRate {
        /// The rate given.
        rate: u32,
        /// The codec's name.
        codec: &'static str,
        /// Human-readable list of supported rates.
        supported: &'static str,
    },
    /// `finish` was called before any frame was pushed.
    #[error("no video frames were pushed; a video needs at least one frame")]
    NoFrames,
    /// An animated PNG was given more frames than its header announced.
    #[error("the animated PNG announced {0} frames; no more can be added")]
    TooManyFrames(u32),
    /// An animated PNG was finished before every announced frame was written.
    #[error("the animated PNG announced {announced} frames but only {written} were written")]
    MissingFrames {
        /// Frames written.
        written: u64,
        /// Frames the header announced.
        announced: u32,
    },
    /// The H.264 encoder (OpenH264) failed.
    #[error("H.264 encoder (OpenH264) failed: {0}")]
    H264(String),
    /// The AAC encoder failed.
    #[error("AAC encoder failed: {0}")]
    Aac(String),
    /// The Opus encoder failed.
    #[error("Opus encoder failed: {0}")]
    Opus(String),
    /// Audio was pushed after [`crate::Mp4Writer::encode_audio_ahead`] took the soundtrack.
    #[error("the audio is already being encoded; no more can be added")]
    AudioClosed,
    /// The thread encoding the audio ahead stopped without a result.
    #[error("the audio encoding thread stopped unexpectedly")]
    AudioThread,
    /// The MP4 muxer rejected the stream.
    #[error("MP4 muxer failed: {0}")]
    Mux(String),
    /// The GIF or PNG encoder failed.
    #[error("image encoder failed: {0}")]
    Image(String),
    /// The PNG output directory already holds files that are not our frames.
    #[error(
        "output directory {0} is not empty and holds files other than frame_*.png; refusing to replace it"
    )]
    DirNotEmpty(PathBuf),
    /// The output cannot be written: a folder or a block device in its place, a missing
    /// folder, a FIFO nobody reads, a full disk, ... (the message names the path).
    #[error(transparent)]
    File(#[from] omokage_files::FilesError),
    /// Reading or writing a file failed.
    #[error("I/O error on {path}: {source}")]
    Io {
        /// The file or directory concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
}

impl VideoError {
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| Self::Io { path, source }
    }
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, VideoError>;
