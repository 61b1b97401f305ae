//! F0 (pitch) extraction from recordings.
//!
//! ```no_run
//! use omokage_pitch::{PitchConfig, cents, extract_f0, read_wav};
//!
//! let audio = read_wav("speech.wav")?; // mono f64 in [-1, 1]
//! let track = extract_f0(&audio, &PitchConfig::default())?; // 5 ms frames
//! if let Some(f0) = track.at(1.25) {
//!     println!("F0 at 1.25 s: {f0:.1} Hz, {:+.0} cents from 200 Hz", cents(f0, 200.0));
//! }
//! # Ok::<(), omokage_pitch::PitchError>(())
//! ```
//!
//! Units: frequencies in Hz, times in seconds, lengths in samples or frames
//! as named. Frame `k` of an [`F0Track`] is centred at `k * 0.005` s (WORLD's
//! convention, frame 0 at the first sample); `0.0` Hz means unvoiced.
//!
//! The estimators are WORLD's Harvest (default) and DIO + StoneMask, from the
//! C++ sources bundled by `rsworld-sys` (which compiles them with `-O1`).
//! Real-time factor on one core of the 2-core development machine, release
//! build, speech-like synthetic audio (`cargo run --release -p omokage-pitch
//! --example pitch_rtf -- [SECONDS [RATE_HZ [RUNS]]]`):
//!
//! | audio            | Harvest | DIO + StoneMask |
//! |------------------|---------|-----------------|
//! | 20 s at 48 kHz   | 0.19    | 0.0098          |
//! | 20 s at 16 kHz   | 0.21    | 0.0052          |
//! | 600 s at 48 kHz  | 0.17    | 0.0099          |
//!
//! Peak memory for the 600 s file was 357 MB, 230 MB of which is the audio.

mod error;
mod f0;
mod wav;

pub use error::PitchError;
pub use f0::{F0Track, FRAME_S, MIN_F0_FLOOR_HZ, Method, PitchConfig, cents, extract_f0};
pub use wav::{
    Audio, MAX_CHANNELS, MAX_RECORDING_S, MAX_SAMPLE_RATE_HZ, MIN_SAMPLE_RATE_HZ, read_wav,
    read_wav_limited,
};
