//! Video files for omokage: a streaming MP4 writer (H.264 + AAC-LC or Opus, `moov` first),
//! animated GIF, animated PNG (APNG, with alpha) and PNG sequences. Input is RGBA frames and mono `f32` audio; this crate knows
//! nothing of faces or speech.
//!
//! - Video: OpenH264 (compiled from Cisco's BSD-2 source; no H.264 patent licence comes with
//!   a source build), Constrained Baseline, RGBA converted to I420 with BT.709 limited range,
//!   signalled in the stream's VUI.
//! - Audio: AAC-LC by `rusty_aac` (pure Rust) or Opus by `opus-rs` (pure Rust).
//! - Container: `muxide` (pure Rust), fast start (`moov` before `mdat`), audio and video
//!   interleaved.
//! - A/V sync: input audio sample `i` is presented at `i / rate` s, frame `k` at `k / fps` s.
//!   muxide writes no edit list, so the codec delay stays on the track's timeline (AAC's
//!   1024-sample priming, Opus's 312-sample pre-skip); the writer drops that many leading
//!   input samples to compensate (21.3 ms / 6.5 ms of the usually silent start).
//! - Every file goes through `omokage-files`: an MP4, a GIF or a PNG is written to an
//!   exclusive hidden temporary beside the target and renamed into place on success (a
//!   device such as `/dev/null` or a FIFO is written through, never replaced); a PNG
//!   sequence is built in a temporary folder that takes the target folder's place. The
//!   temporaries are removed on an error, on a drop and on SIGINT/SIGTERM.

mod color;
pub use color::rgba_to_i420;
mod error;
mod mp4;
mod still;

pub use error::{Result, VideoError};
pub use mp4::{
    AAC_PRIMING_SAMPLES, AudioCodec, AudioConfig, MAX_FPS, MAX_LONG_SIDE, MAX_SHORT_SIDE, Mp4Stats,
    Mp4Writer, OPUS_PRE_SKIP, RateControl, VideoConfig,
};
pub use still::{
    ApngWriter, GifWriter, PngSequenceWriter, png_frame_name, write_gif, write_png,
    write_png_frames,
};

/// The colour encoding of the MP4's H.264 stream.
pub const COLOUR_ENCODING: &str = "BT.709 limited range (Y 16..235, Cb/Cr 16..240), 4:2:0";
