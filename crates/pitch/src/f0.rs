//! F0 extraction with WORLD (Harvest, or DIO + StoneMask) through `rsworld`.

use crate::{Audio, PitchError};

/// Hop between F0 frames, in seconds (5 ms, the frame period of the HTS voices).
pub const FRAME_S: f64 = 0.005;

/// WORLD's frame period, in milliseconds (must equal `FRAME_S * 1000`).
const FRAME_PERIOD_MS: f64 = 5.0;

/// Lowest accepted [`PitchConfig::f0_floor_hz`], in Hz. StoneMask (used by
/// [`Method::Dio`]) returns unvoiced below 40 Hz, and no speech goes lower.
pub const MIN_F0_FLOOR_HZ: f64 = 40.0;

/// Which WORLD F0 estimator to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    /// WORLD Harvest: few octave errors, voicing decisions independent of
    /// level. Slow: real-time factor 0.17-0.21 on one core (see the crate
    /// docs). Its F0 sags in the first and last ~20 ms of a voiced stretch
    /// with a hard edge (a 150 Hz tone's onset frame read 78-85 Hz): compare
    /// F0 contours away from voicing edges.
    #[default]
    Harvest,
    /// WORLD DIO refined by StoneMask: about 20-40x faster than Harvest, with
    /// weaker voicing decisions and sharp voicing edges. StoneMask marks frames
    /// above `fs / 12` as unvoiced (above 667 Hz at 8 kHz, 1333 Hz at 16 kHz).
    Dio,
}

/// Settings of [`extract_f0`]. Build it with `PitchConfig::default()` and
/// struct-update syntax: `PitchConfig { f0_ceil_hz: 400.0, ..Default::default() }`.
#[derive(Debug, Clone, PartialEq)]
pub struct PitchConfig {
    /// The estimator. Default: [`Method::Harvest`].
    pub method: Method,
    /// Lowest F0 searched, in Hz. Default: 60 Hz (low male voices and the
    /// bottom of phrase-final falls; WORLD's own default of 71 Hz cuts those).
    /// Must be at least [`MIN_F0_FLOOR_HZ`].
    pub f0_floor_hz: f64,
    /// Highest F0 searched, in Hz. Default: 700 Hz (high, expressive female
    /// speech). Must exceed `f0_floor_hz` and stay below the Nyquist frequency
    /// (`sample_rate_hz / 2`). For one known speaker a narrower range around
    /// their voice (e.g. 60..300 male, 120..600 female) lowers the risk of
    /// octave errors.
    pub f0_ceil_hz: f64,
    /// Longest audio accepted, in seconds; longer input is refused with
    /// [`PitchError::TooLong`] before any work. Default: 1800 s (30 minutes,
    /// about 6 minutes of Harvest on one core). Memory does not grow with the
    /// duration beyond the audio itself and the track: audio over 32 s is
    /// analysed in 30 s pieces with 1 s of context on each side (Harvest needs
    /// about 3.5 MB per second of audio it is given at once); the result
    /// matched a single WORLD call within 0.02 cents in the tests.
    /// `f64::INFINITY` removes the limit.
    pub max_duration_s: f64,
    /// Silence gate, in dB relative to the loudest frame (must be negative):
    /// a frame whose RMS level over the 25 ms around it is lower than this is
    /// set unvoiced. Default: `Some(-50.0)`. `None` keeps WORLD's decisions.
    ///
    /// Why: Harvest's decisions do not depend on level, so it reports F0 in
    /// stretches of faint noise (pauses of a recording, dither or vocoder noise
    /// in a synthesized file) as readily as in speech. Digital silence (all
    /// zeros) is unvoiced either way.
    pub silence_gate_db: Option<f64>,
}

impl Default for PitchConfig {
    fn default() -> Self {
        Self {
            method: Method::Harvest,
            f0_floor_hz: 60.0,
            f0_ceil_hz: 700.0,
            max_duration_s: 1800.0,
            silence_gate_db: Some(-50.0),
        }
    }
}

impl PitchConfig {
    fn validate(&self, sample_rate_hz: u32) -> Result<(), PitchError> {
        let bad = |reason: String| Err(PitchError::InvalidConfig { reason });
        let (floor, ceil) = (self.f0_floor_hz, self.f0_ceil_hz);
        let nyquist = f64::from(sample_rate_hz) / 2.0;
        if !floor.is_finite() || floor < MIN_F0_FLOOR_HZ {
            return bad(format!(
                "f0_floor_hz is {floor} Hz; it must be at least {MIN_F0_FLOOR_HZ} Hz"
            ));
        }
        if !ceil.is_finite() || ceil <= floor {
            return bad(format!(
                "f0_ceil_hz is {ceil} Hz; it must be above f0_floor_hz ({floor} Hz)"
            ));
        }
        if ceil >= nyquist {
            return bad(format!(
                "f0_ceil_hz is {ceil} Hz; it must be below the Nyquist frequency \
                 ({nyquist} Hz at {sample_rate_hz} Hz sample rate)"
            ));
        }
        if self.max_duration_s.is_nan() || self.max_duration_s <= 0.0 {
            return bad(format!(
                "max_duration_s is {} s; it must be positive",
                self.max_duration_s
            ));
        }
        if let Some(db) = self.silence_gate_db
            && !(db.is_finite() && db < 0.0)
        {
            return bad(format!(
                "silence_gate_db is {db} dB; it must be negative (dB below the loudest frame)"
            ));
        }
        Ok(())
    }
}

/// An F0 contour: one value per 5 ms frame.
///
/// Time convention (WORLD's): frame `k` is centred at `k * frame_s` seconds
/// from the first sample, i.e. at sample `k * frame_s * sample_rate_hz`; frame 0
/// is at t = 0. Audio of `n` samples at `fs` Hz gives
/// `floor(n / fs / frame_s) + 1` frames, the last one at or before the end.
#[derive(Debug, Clone, PartialEq)]
pub struct F0Track {
    /// Hop between frames, in seconds; always [`FRAME_S`] (0.005).
    pub frame_s: f64,
    /// F0 per frame, in Hz; exactly `0.0` where unvoiced. Never NaN/infinite.
    pub f0_hz: Vec<f64>,
}

impl F0Track {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.f0_hz.len()
    }

    /// True when there are no frames.
    pub fn is_empty(&self) -> bool {
        self.f0_hz.is_empty()
    }

    /// Time of frame `k`, in seconds (`k * frame_s`).
    pub fn time_s(&self, k: usize) -> f64 {
        k as f64 * self.frame_s
    }

    /// F0 in Hz of the frame nearest to time `t_s` (seconds), i.e. frame
    /// `round(t_s / frame_s)`. `None` when that frame is unvoiced, when it is
    /// outside the track (before `-frame_s / 2`, or after the last frame's
    /// time plus `frame_s / 2`), or when `t_s` is not finite.
    pub fn at(&self, t_s: f64) -> Option<f64> {
        if !t_s.is_finite() || self.frame_s <= 0.0 {
            return None;
        }
        let k = (t_s / self.frame_s).round();
        if k < 0.0 || k >= self.f0_hz.len() as f64 {
            return None;
        }
        let f0 = self.f0_hz[k as usize];
        (f0 > 0.0).then_some(f0)
    }
}

/// Interval from `b_hz` to `a_hz` in cents: `1200 * log2(a_hz / b_hz)`.
/// Positive when `a_hz` is higher. Both must be positive (voiced); otherwise
/// the result is NaN or infinite.
pub fn cents(a_hz: f64, b_hz: f64) -> f64 {
    1200.0 * (a_hz / b_hz).log2()
}

/// Extracts the F0 contour of `audio` with a 5 ms hop ([`FRAME_S`]).
///
/// See [`F0Track`] for the time convention. Silence gives all frames `0.0`;
/// so do faint stretches when [`PitchConfig::silence_gate_db`] is set (the
/// default). Runs on the calling thread; WORLD's F0 code keeps no global
/// state, so calls on several threads at once are fine.
///
/// # Errors
/// - [`PitchError::InvalidConfig`]: floor/ceiling/limit out of range (see
///   [`PitchConfig`]).
/// - [`PitchError::InvalidAudio`]: sample rate 0 or above `i32::MAX`, a NaN or
///   infinite sample, or more samples than WORLD's `int` holds.
/// - [`PitchError::TooShort`]: fewer samples than one frame (5 ms), e.g. 1 sample.
/// - [`PitchError::TooLong`]: longer than [`PitchConfig::max_duration_s`]
///   (checked before anything is allocated).
pub fn extract_f0(audio: &Audio, config: &PitchConfig) -> Result<F0Track, PitchError> {
    let invalid = |reason: String| Err(PitchError::InvalidAudio { reason });
    let fs_hz = audio.sample_rate_hz;
    if fs_hz == 0 {
        return invalid("sample rate is 0 Hz".into());
    }
    let Ok(fs) = i32::try_from(fs_hz) else {
        return invalid(format!("sample rate {fs_hz} Hz is too high"));
    };
    config.validate(fs_hz)?;

    let n = audio.samples.len();
    let duration_s = audio.duration_s();
    if duration_s > config.max_duration_s {
        return Err(PitchError::TooLong {
            duration_s,
            max_s: config.max_duration_s,
        });
    }
    let min_samples = (f64::from(fs_hz) * FRAME_S).ceil() as usize;
    if n < min_samples {
        return Err(PitchError::TooShort {
            samples: n,
            duration_s,
            min_samples,
            min_s: FRAME_S,
        });
    }
    // WORLD takes the length as `int` and sizes its FFT as the next power of
    // two above it (an `int` too): keep well clear of overflow.
    if n > (i32::MAX / 4) as usize {
        return invalid(format!(
            "{n} samples is more than WORLD can index; split the audio"
        ));
    }
    if let Some(i) = audio.samples.iter().position(|s| !s.is_finite()) {
        return invalid(format!(
            "sample {i} is {} (samples must be finite)",
            audio.samples[i]
        ));
    }

    let mut f0_hz = world_f0_chunked(&audio.samples, fs, config, CHUNK_S, MARGIN_S);
    if let Some(db) = config.silence_gate_db {
        let energy = frame_energies(&audio.samples, fs_hz, f0_hz.len());
        let loudest = energy.iter().copied().fold(0.0, f64::max);
        let threshold = loudest * 10f64.powf(db / 10.0);
        for (f, e) in f0_hz.iter_mut().zip(energy) {
            if e < threshold || e == 0.0 {
                *f = 0.0;
            }
        }
    }
    Ok(F0Track {
        frame_s: FRAME_S,
        f0_hz,
    })
}

/// Seconds of F0 produced by one WORLD call on long audio.
const CHUNK_S: usize = 30;
/// Seconds of extra audio on each side of a chunk, whose frames are dropped.
const MARGIN_S: usize = 1;

/// Number of frames WORLD returns for `n` samples at `fs` Hz (its
/// `GetSamplesForHarvest` / `GetSamplesForDIO`, same floating-point steps).
fn world_frame_count(n: usize, fs: i32) -> usize {
    (1000.0 * n as f64 / f64::from(fs) / FRAME_PERIOD_MS) as usize + 1
}

/// F0 per frame of `x`, computed in pieces of `chunk_s` seconds with
/// `margin_s` seconds of context on each side, so that WORLD's memory (Harvest
/// keeps ~200 candidate values per millisecond of audio) and its FFT sizes stay
/// bounded. The pieces start on whole seconds, hence on the frame grid, so
/// frame `k` of a piece is global frame `k + 200 * start_s`. Audio up to
/// `chunk_s + 2 * margin_s` seconds is done in one call.
fn world_f0_chunked(
    x: &[f64],
    fs: i32,
    config: &PitchConfig,
    chunk_s: usize,
    margin_s: usize,
) -> Vec<f64> {
    let fs_samples = fs as usize;
    if x.len() <= (chunk_s + 2 * margin_s) * fs_samples {
        return world_f0(x, fs, config);
    }
    let total = world_frame_count(x.len(), fs);
    let frames_per_s = (1.0 / FRAME_S).round() as usize;
    let mut f0 = vec![0.0; total];
    let mut core_start_s = 0;
    while core_start_s * frames_per_s < total {
        let core_end_s = core_start_s + chunk_s;
        let piece_start_s = core_start_s.saturating_sub(margin_s);
        let piece_end = x.len().min((core_end_s + margin_s) * fs_samples);
        let local = world_f0(&x[piece_start_s * fs_samples..piece_end], fs, config);
        let offset = piece_start_s * frames_per_s;
        for (k, value) in f0
            .iter_mut()
            .enumerate()
            .take(core_end_s * frames_per_s)
            .skip(core_start_s * frames_per_s)
        {
            *value = local.get(k - offset).copied().unwrap_or(0.0);
        }
        core_start_s = core_end_s;
    }
    f0
}

/// One WORLD call: F0 per 5 ms frame of `x`, non-finite values set to 0.
fn world_f0(x: &[f64], fs: i32, config: &PitchConfig) -> Vec<f64> {
    let x = x.to_vec(); // rsworld takes &Vec<f64>
    let (times_s, f0_hz) = match config.method {
        Method::Harvest => {
            let option = rsworld_sys::HarvestOption {
                f0_floor: config.f0_floor_hz,
                f0_ceil: config.f0_ceil_hz,
                frame_period: FRAME_PERIOD_MS,
            };
            rsworld::harvest(&x, fs, &option)
        }
        Method::Dio => {
            let option = rsworld_sys::DioOption {
                f0_floor: config.f0_floor_hz,
                f0_ceil: config.f0_ceil_hz,
                // WORLD's defaults.
                channels_in_octave: 2.0,
                frame_period: FRAME_PERIOD_MS,
                allowed_range: 0.1,
                // Decimate to about 8 kHz before the search, as Harvest does
                // internally; StoneMask then refines on the full-rate signal.
                speed: ((f64::from(fs) / 8000.0).round() as i32).clamp(1, 12),
            };
            let (times_s, raw) = rsworld::dio(&x, fs, &option);
            let refined = rsworld::stonemask(&x, fs, &times_s, &raw);
            (times_s, refined)
        }
    };
    debug_assert_eq!(times_s.len(), world_frame_count(x.len(), fs));
    debug_assert!(
        times_s
            .iter()
            .enumerate()
            .all(|(k, &t)| (t - k as f64 * FRAME_S).abs() < 1e-9),
        "WORLD's frame times are not k * 5 ms"
    );
    f0_hz
        .into_iter()
        .map(|f| if f.is_finite() && f > 0.0 { f } else { 0.0 })
        .collect()
}

/// Half length of the silence gate's window, in seconds (25 ms window).
const GATE_HALF_WINDOW_S: f64 = 0.0125;

/// Mean square of the samples within `GATE_HALF_WINDOW_S` of each frame's
/// time (`k * FRAME_S`), the window clipped to the signal.
fn frame_energies(x: &[f64], fs_hz: u32, frames: usize) -> Vec<f64> {
    let fs = f64::from(fs_hz);
    let half = (GATE_HALF_WINDOW_S * fs).round() as usize;
    (0..frames)
        .map(|k| {
            let centre = ((k as f64 * FRAME_S * fs).round() as usize).min(x.len() - 1);
            let lo = centre.saturating_sub(half);
            let hi = (centre + half + 1).min(x.len());
            let window = &x[lo..hi];
            window.iter().map(|s| s * s).sum::<f64>() / window.len() as f64
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    /// Voiced 300 ms / 100 ms faint noise, F0 wandering over 90..260 Hz.
    fn speech_like(fs: u32, seconds: f64) -> Vec<f64> {
        let mut phase = 0.0f64;
        let mut rng = 0x9e37_79b9_7f4a_7c15u64;
        (0..(seconds * f64::from(fs)) as usize)
            .map(|i| {
                let t = i as f64 / f64::from(fs);
                rng ^= rng << 13;
                rng ^= rng >> 7;
                rng ^= rng << 17;
                let noise = (rng >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
                let f0 = 175.0 + 85.0 * (TAU * 0.7 * t).sin() * (TAU * 0.13 * t).cos();
                phase = (phase + TAU * f0 / f64::from(fs)) % TAU;
                let voiced = t % 0.4 < 0.3;
                let s: f64 = if voiced {
                    (1..=10)
                        .map(|h| (phase * f64::from(h)).sin() / f64::from(h))
                        .sum()
                } else {
                    0.0
                };
                0.1 * s + 0.01 * noise
            })
            .collect()
    }

    /// Chunked analysis must match one WORLD call over the whole signal.
    #[test]
    fn chunked_analysis_matches_a_single_call() {
        let fs = 16_000;
        // Ends mid-chunk, so the last piece is short.
        let x = speech_like(fs as u32, 12.3);
        for method in [Method::Harvest, Method::Dio] {
            let config = PitchConfig {
                method,
                ..PitchConfig::default()
            };
            let whole = world_f0(&x, fs, &config);
            let chunked = world_f0_chunked(&x, fs, &config, 3, 1);
            assert_eq!(chunked.len(), whole.len());
            assert_eq!(whole.len(), world_frame_count(x.len(), fs));
            let vuv_mismatch = whole
                .iter()
                .zip(&chunked)
                .filter(|(a, b)| (**a > 0.0) != (**b > 0.0))
                .count();
            let max_cents = whole
                .iter()
                .zip(&chunked)
                .filter(|(a, b)| **a > 0.0 && **b > 0.0)
                .map(|(a, b)| cents(*a, *b).abs())
                .fold(0.0, f64::max);
            let voiced = whole.iter().filter(|&&f| f > 0.0).count();
            eprintln!(
                "{method:?}: {vuv_mismatch} voicing mismatches, max {max_cents:.4} cents \
                 over {voiced} voiced frames"
            );
            assert!(
                voiced > whole.len() / 2,
                "{method:?}: test signal barely voiced"
            );
            assert_eq!(vuv_mismatch, 0, "{method:?}");
            assert!(max_cents < 0.1, "{method:?}: {max_cents} cents");
        }
    }
}
