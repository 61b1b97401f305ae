//! Phoneme times of a recording from its transcript.
//!
//! The caller synthesizes the same text with our engine, whose phoneme times are exact, as
//! a *reference*; [`align`] warps the recording's MFCCs onto the reference's with DTW and
//! carries every reference boundary over to the recording. HTK label files are read and
//! written by [`read_lab`] and [`write_lab`] for when times are given by hand.
//!
//! ```no_run
//! use omokage_align::{AlignConfig, LabEntry, MfccConfig, align_audio, write_lab};
//! # let (rec, rec_rate, reference, ref_rate) = (vec![0.0; 16000], 16000, vec![0.0; 48000], 48000);
//! # let reference_boundaries_s = vec![0.3, 0.4];
//! // `reference`: our synthesis of the transcript (48 kHz), `reference_boundaries_s`: its
//! // phoneme starts (`SpeechPlan::phonemes[1..].start_s`).
//! let a = align_audio(
//!     &rec, rec_rate, &reference, ref_rate, &reference_boundaries_s,
//!     &MfccConfig::default(), &AlignConfig::default(),
//! )?;
//! if !a.report.reliable {
//!     eprintln!("unreliable: {:?}", a.report.problems);
//! }
//! # Ok::<(), omokage_align::AlignError>(())
//! ```
//!
//! Units: times in seconds, frequencies in Hz, levels in dB. Feature frame `k` is centred
//! at `k * 5 ms` (frame 0 at the first sample), the project's frame grid; for our
//! synthesizer's audio, a phoneme boundary at synthesizer frame edge `k` is the centre of
//! feature frame `k`.
//!
//! # Method
//! MFCC ([`mfcc`]: 25 ms Hann window, 5 ms hop, 40 mel bands 20 Hz to 8 kHz built for the
//! audio's own rate, 8 cepstra + deltas, per-utterance mean and variance normalisation);
//! DTW ([`align`]) with cosine distance and the Sakoe-Chiba symmetric P = 1 step pattern
//! (local slope 1/2 to 2) inside a band of ±25 % of the longer side around the straight
//! line between the corners (memory one byte per band cell); a reference frame maps to the
//! mean of its recording frames, interpolated. [`align_audio`] also tries seven
//! vocal-tract-length warps of the reference's filterbank and keeps the one with the lowest
//! cost ratio.
//!
//! # Measured (tests/end_to_end.rs)
//! Reference: Mei at speed 1.0; recordings: the same five sentences made differently, true
//! phoneme times known; absolute error over all 212 internal phoneme boundaries, ms:
//!
//! | recording              | mean | median | p90  | chosen warp |
//! |------------------------|------|--------|------|-------------|
//! | Mei, speed 0.85        | 0.9  | 0.0    | 5.0  | 1.0         |
//! | Mei, speed 1.2         | 2.1  | 0.0    | 5.0  | 1.0         |
//! | Mei, pitch +4 semitones| 0.7  | 0.0    | 5.0  | 1.0         |
//! | Mei, speed 0.85, 16 kHz| 3.2  | 0.0    | 7.5  | 1.0         |
//! | nitech (male), 1.0     | 8.5  | 5.0    | 20.0 | 1.32        |
//! | nitech (male), 1.2     | 7.9  | 5.0    | 17.5 | 1.32        |
//!
//! Across voices, without the warp search: 11.9 / 7.5 / 27.5 ms; Euclidean distance 8.7 /
//! 5.0 / 20.0; the unconstrained symmetric2 pattern 15.5 / 7.5 / 30; 13 cepstra 9.6 / 7.5 /
//! 20 (and 26 / 10 / 70 without warps, which is why 8 is the default). Snapping boundaries
//! to the strongest spectral change within ±20 ms made every case *worse* (mean 9 to 12 ms
//! for same-voice, 11.7 against 8.5 ms across voices), so [`AlignConfig::refine`] is off.
//! Same-voice figures are near zero because the synthesizer's spectra barely change with
//! speed or pitch: they test the mechanics, not the accuracy on a person.
//!
//! Reliability ([`AlignReport`]): the cost ratio (path cost / band cost) was at most 0.46 for
//! the same text across voices, 0.68 to 0.78 for a different sentence, 0.79 to 0.83 for
//! white noise; silence is caught by its level. Threshold 0.6.
//!
//! A recording that does not say its transcript is caught by two more checks
//! ([`AlignConfig::check_order`]): the *order ratio*, the path cost against the reference
//! over the path cost against the same reference reversed in time (the same sounds in the
//! wrong order: about 1 for another sentence, above 1 for reversed speech; threshold 0.85),
//! and the *free match ratio*, the path cost over the cost of matching every recording frame
//! to its best reference frame in any order (a free loop over the reference's sounds within
//! 5 s of the path: a word or two changed push it up), on the recording's loud frames (within
//! 12 dB of its peak, where background noise matters least), over the whole recording
//! (threshold 1.7, for paths costing at least a tenth of the band) and over its worst 0.6 s
//! window (a changed word concentrates there). `omokage` makes the reference at the
//! recording's speaking rate and so can afford stricter settings than the defaults: the
//! window check at 2.0 (off by default) and the whole-recording check from 5 % of the band.
//! Both sides are analysed over the band both sample rates have.
//!
//! The checks were measured on (recording, transcript) pairs made by Debian's open_jtalk and
//! our male voice at several speeds, pitches, intonation scales, 16 kHz and noise (`omokage`
//! crate, tests/mismatch.rs; per run 50 right, 35 another sentence, 15 with a word or two
//! changed, 10 reversed), six runs of the same sentences under different conditions, with
//! `omokage`'s settings. Without the reference at the recording's rate, fast speech (1.25x)
//! looked like changed words: up to 4 right pairs of 50 flagged. Thresholds chosen on two
//! runs (0 and 1 right pairs flagged, 49 of 50 wrong ones in each); the two runs never
//! looked at before they were fixed: 2 right pairs flagged in each, 49 and 48 wrong ones;
//! every other sentence and every reversed recording is caught in all six. The misses are a
//! word changed in a noisy recording, and a changed first word (the transcript's 明日は
//! where the recording says 今日は), missed in every run.
//!
//! Speed (`cargo run --release -p omokage-align --example align_bench`): about 0.023 s per
//! second of speech for [`align_audio`] (seven warps), 0.002 s for one [`align`] on
//! precomputed features, on the shared 2-core development machine.
//!
//! # Limitations
//! - Measured on synthetic speech only; a person's recording differs from our synthesis
//!   more than nitech differs from Mei (prosody, reductions, breaths), so expect larger
//!   errors and check `report.reliable`.
//! - The P = 1 slope limit cannot follow a local tempo change beyond 2x, except that a
//!   recording's pause of any length may rest on a silent reference frame (a `sil` or
//!   `pau`, 40 dB below the reference's peak): a pause much shorter than the reference's is
//!   still spread over its neighbours. Whole recordings more than 2x longer or shorter than
//!   the reference have no path ([`AlignError::NoPath`]).
//! - One [`align`] uses memory of length times band (a 10 s sentence is about 2 MB; the
//!   default limit of 200 million cells is about 100 s against 100 s): longer recordings go
//!   through [`align_long`], which aligns chunks of whole sentences.

mod align;
mod error;
mod lab;
mod long;
mod mfcc;

pub use align::{
    AlignConfig, AlignReport, Alignment, Distance, PathSlopeStats, SHARED_BAND, StepPattern, align,
    align_audio,
};
pub use error::AlignError;
pub use lab::{HTK_UNITS_PER_S, LabEntry, format_lab, parse_lab, read_lab, write_lab};
pub use long::{LongAlignment, ReferencePiece, align_long};
pub use mfcc::{Features, MfccConfig, mfcc};
