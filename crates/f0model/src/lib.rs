//! F0 generation from rise and fall forces: linguistic and non-linguistic input.
//!
//! This crate implements the F0 model of the paper (section 3.1-3.2), described below.
//! It is pure math: no I/O, no global state.
//!
//! # The model
//!
//! ```text
//! ln F0(t) = ln Fb + x1(t) - x2(t)
//! x1'' + 2 w1 x1' + w1^2 x1 = w1^2 tau1(t)          rise channel
//! x2'' + 2 w2 x2' + w2^2 x2 = w2^2 tau2(t)          fall channel
//! tau1(t) = A_H * [t + delta in a High mora] + max(n(t), 0)
//! tau2(t) = A_L * [t + delta in a Low mora]  + max(-n(t), 0)
//! ```
//!
//! A style's accent-phrase rules may scale each mora's force by a gain of its own
//! ([`generate_with_gains`]: `A_H` and `A_L` times the mora's gain; [`generate`] is all
//! gains 1) or set it outright ([`generate_with_forces`]; such a force may be negative,
//! driving its channel the other way).
//!
//! All logarithms are natural logarithms ("log-Hz"). `x1`, `x2`, `tau1`, `tau2`, `A_H`, `A_L`
//! and `n` are in log-Hz; `w1`, `w2` in 1/s; times and `delta` in seconds. Both channels are
//! critically damped, so the response to a unit step of force starting at `t = 0` is
//! [`step_response`]`(w, t) = 1 - (1 + w t) e^(-w t)`. Each mora's interval is shifted
//! *earlier* by the lead `delta`, so F0 starts moving before the mora does.
//!
//! # Time and frame convention
//!
//! Frame `k` (0-based) is the **instant** `t_k = k * FRAME_S` seconds (see [`frame_time_s`]),
//! the same convention as a WORLD-style vocoder whose frame `k` is analysed at
//! `k * frame_period`. Every per-frame output (`ln_f0`, `x1`, `x2`, `tau1`, `tau2`) is the value
//! at that instant. The non-linguistic input `n` is given per frame and is held constant
//! (zero-order hold) over `[t_k, t_(k+1))`; before `t = 0` it is zero. Mora forces are applied
//! over their exact (shifted) intervals, which need not fall on frame boundaries.
//!
//! Both channels are at rest (`x = x' = 0`) before the earliest force. If a (shifted) mora starts
//! before `t = 0`, the integration starts at that earlier time, so frame 0 already carries the
//! response; forces after the last frame do not matter.
//!
//! # Integration
//!
//! The force is piecewise constant (mora boundaries plus frame boundaries). On each constant
//! piece the state is advanced with the exact solution of the critically damped system (the
//! closed-form matrix exponential), splitting a frame at every mora boundary inside it. The
//! result therefore equals the analytic superposition of step responses up to round-off, and it
//! is unconditionally stable (the transition matrix is the exact flow, whose eigenvalue
//! `e^(-w h)` is below one for every step `h > 0`). Cost is O(frames + moras).
//!
//! # Linearity (for fitting)
//!
//! For fixed rates and lead, `ln F0 - ln Fb` is linear in `A_H`, `A_L` and in the positive and
//! negative parts of `n`. [`basis`] returns the per-frame responses to unit amplitudes so an
//! analysis-by-synthesis fitter can solve the amplitudes by least squares, and
//! [`frame_response`] gives a channel's response to any per-frame force (e.g. one basis function
//! of a parametrised `n`).
//!
//! # Example
//!
//! The F0 of a flat accent phrase, 「さくらが」 (L H H H), 0.15 s a mora, under a style whose
//! accent-phrase rules raise the phrase's first High mora by 20 %:
//!
//! ```
//! use omokage_f0model::style::{
//!     AccentPhraseShape, BreathGroupShape, PhraseCoefficients, PhraseRules, SentenceShape,
//!     Span, Style,
//! };
//! use omokage_f0model::{LinguisticInput, Mora, Tone};
//!
//! let tones = [Tone::Low, Tone::High, Tone::High, Tone::High];
//! let moras: Vec<Mora> = tones
//!     .iter()
//!     .enumerate()
//!     .map(|(i, &tone)| Mora {
//!         start_s: 0.1 + 0.15 * i as f64,
//!         end_s: 0.1 + 0.15 * (i + 1) as f64,
//!         tone,
//!     })
//!     .collect();
//! let span = Span { start_s: 0.1, end_s: 0.7 };
//! let shape = SentenceShape {
//!     breath_groups: vec![BreathGroupShape { span, accent_phrases: vec![span] }],
//!     phrases: vec![AccentPhraseShape {
//!         moras: 0..4,
//!         accent: 0,
//!         breath_group: 0,
//!         ends_with_particle: true,
//!     }],
//!     mora_sounds: Vec::new(),
//!     question: false,
//!     final_mora: Some(Span { start_s: 0.55, end_s: 0.7 }),
//!     n_frames: 180, // 0.9 s of 5 ms frames
//! };
//! let ling = LinguisticInput::new(moras)?;
//! let plain = Style::default();
//! let lively = Style {
//!     phrases: PhraseRules {
//!         rise_gain: PhraseCoefficients { first_high: 0.2, ..Default::default() },
//!         ..Default::default()
//!     },
//!     ..Style::default()
//! };
//! let (a, _) = plain.contour(&ling, &shape)?;
//! let (b, _) = lively.contour(&ling, &shape)?;
//! // Frame 70 (0.35 s) is in the first High mora: higher with the rule.
//! assert!(b.f0_hz(70) > a.f0_hz(70));
//! // Before the first mora's force starts (0.1 s minus the lead) both agree.
//! assert!((b.f0_hz(10) - a.f0_hz(10)).abs() < 1e-9);
//! # Ok::<(), omokage_f0model::F0Error>(())
//! ```

use serde::{Deserialize, Serialize};

pub mod style;

#[cfg(test)]
mod tests;

/// Frame period of the model and of the synthesizer, in seconds (5 ms).
pub const FRAME_S: f64 = 0.005;

/// Time of frame `k`, in seconds: `k * FRAME_S` (frame `k` is an instant, not an interval).
pub fn frame_time_s(k: usize) -> f64 {
    k as f64 * FRAME_S
}

/// Errors of this crate. Every variant names what was wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum F0Error {
    /// A mora time (seconds) is NaN or infinite. `field` is `"start_s"` or `"end_s"`.
    #[error("mora {index}: {field} = {value} s is not finite")]
    NonFiniteTime {
        /// Index of the mora in [`LinguisticInput::moras`].
        index: usize,
        /// `"start_s"` or `"end_s"`.
        field: &'static str,
        /// The offending value, in seconds.
        value: f64,
    },
    /// A mora ends before it starts (seconds).
    #[error("mora {index}: end_s = {end_s} s is before start_s = {start_s} s")]
    ReversedMora {
        /// Index of the mora in [`LinguisticInput::moras`].
        index: usize,
        /// Start of the mora, in seconds.
        start_s: f64,
        /// End of the mora, in seconds.
        end_s: f64,
    },
    /// A mora starts before the previous mora ends (overlap or wrong order), in seconds.
    #[error("mora {index} starts at {start_s} s, before the previous mora ends at {prev_end_s} s")]
    Overlap {
        /// Index of the later mora in [`LinguisticInput::moras`].
        index: usize,
        /// Start of that mora, in seconds.
        start_s: f64,
        /// End of the mora before it, in seconds.
        prev_end_s: f64,
    },
    /// A speaker parameter (or a rate passed to [`frame_response`]) is out of range.
    #[error("parameter `{field}` = {value} is invalid: must be {requirement}")]
    InvalidParam {
        /// Name of the field, e.g. `"rise_rate"`.
        field: &'static str,
        /// The offending value (in that field's unit).
        value: f64,
        /// What the value must be, e.g. `"finite and > 0"`.
        requirement: &'static str,
    },
    /// A style or speaker value is outside the range this model accepts as plausible speech.
    #[error("`{field}` = {value} {unit} is out of range: allowed {min} to {max} {unit}")]
    OutOfRange {
        /// Name of the field, e.g. `"base_f0_hz"`.
        field: &'static str,
        /// The offending value, in `unit`.
        value: f64,
        /// Smallest allowed value, in `unit`.
        min: f64,
        /// Largest allowed value, in `unit`.
        max: f64,
        /// The field's unit (`"Hz"`, `"log-Hz"`, `"1/s"`, `"s"`, `"log-Hz/s"`).
        unit: &'static str,
    },
    /// A generated F0 value is not finite or outside the plausible range of a voice. Names the
    /// frame and the parts of the model that made it, so that the style field to blame can be
    /// found.
    #[error(
        "the F0 contour leaves the plausible range {min_hz} to {max_hz} Hz at frame {frame} \
         ({time_s:.3} s): F0 = {f0_hz:.1} Hz from base_f0_hz = {base_f0_hz} Hz, rise channel \
         x1 = {x1:.3} log-Hz, fall channel x2 = {x2:.3} log-Hz, non-linguistic force \
         n = {n:.3} log-Hz, shift {shift:.3} log-Hz; lower the style's base_f0_hz, forces or \
         non-linguistic rules"
    )]
    ContourOutOfRange {
        /// Frame index (frame `k` is at `k * FRAME_S` seconds).
        frame: usize,
        /// Time of the frame, seconds.
        time_s: f64,
        /// The F0 there, in Hz (may be NaN or infinite).
        f0_hz: f64,
        /// Smallest plausible F0, Hz.
        min_hz: f64,
        /// Largest plausible F0, Hz.
        max_hz: f64,
        /// `Fb` of the style, Hz.
        base_f0_hz: f64,
        /// Rise-channel displacement at the frame, log-Hz.
        x1: f64,
        /// Fall-channel displacement at the frame, log-Hz.
        x2: f64,
        /// Non-linguistic force at the frame, log-Hz.
        n: f64,
        /// Constant shift added after the model (e.g. a pitch shift), log-Hz.
        shift: f64,
    },
    /// The non-linguistic input does not have the requested number of frames.
    #[error("non-linguistic input has {got} frames, expected {expected}")]
    LengthMismatch {
        /// Requested frame count.
        expected: usize,
        /// Frame count of the input.
        got: usize,
    },
    /// A per-frame force value (log-Hz) is NaN or infinite.
    #[error("force at frame {frame} = {value} is not finite")]
    NonFiniteForce {
        /// Frame index.
        frame: usize,
        /// The offending value, in log-Hz.
        value: f64,
    },
    /// A knot of [`NonLinguisticInput::from_knots`] is not finite or the knot times decrease.
    #[error(
        "knot {index} = ({t_s} s, {value}) is invalid: times must be finite and non-decreasing, values finite"
    )]
    InvalidKnot {
        /// Index of the knot.
        index: usize,
        /// Knot time, in seconds.
        t_s: f64,
        /// Knot value, in log-Hz.
        value: f64,
    },
    /// Per-mora gains or weights do not come one per mora.
    #[error("{got} per-mora gains for {expected} moras")]
    GainCount {
        /// Number of moras.
        expected: usize,
        /// Number of gains given.
        got: usize,
    },
    /// A coefficient of a style's accent-phrase rules is not finite or too large.
    #[error(
        "phrase rule `{table}.{feature}` = {value} is out of range: allowed -{limit} to {limit}"
    )]
    PhraseRule {
        /// `"rise_gain"`, `"fall_gain"`, `"rise_force"`, `"fall_force"` or `"level"`.
        table: &'static str,
        /// The feature's name.
        feature: &'static str,
        /// The offending value.
        value: f64,
        /// The largest magnitude allowed.
        limit: f64,
    },
    /// An accent phrase of a sentence shape names moras the linguistic input does not have.
    #[error("accent phrase covers moras {start}..{end}, but the sentence has {moras}")]
    PhraseMoras {
        /// First mora index.
        start: usize,
        /// One past the last mora index.
        end: usize,
        /// Moras of the linguistic input.
        moras: usize,
    },
    /// A per-mora gain, weight or force is NaN or infinite, or a gain is negative.
    #[error("gain of mora {index} = {value} is invalid: must be finite (a gain not negative)")]
    BadGain {
        /// Index of the mora.
        index: usize,
        /// The offending value (dimensionless for a gain or weight, log-Hz for a force).
        value: f64,
    },
}

/// Result type of this crate.
pub type Result<T> = std::result::Result<T, F0Error>;

/// Relative pitch of a mora (Tokyo-accent H/L label).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Tone {
    /// High mora: applies the rise force `A_H` to the rise channel (`tau1`).
    High,
    /// Low mora: applies the fall force `A_L` to the fall channel (`tau2`).
    Low,
}

/// One mora of the linguistic input: a time interval `[start_s, end_s)` in seconds and its tone.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Mora {
    /// Start time of the mora, in seconds from the start of the utterance.
    pub start_s: f64,
    /// End time of the mora, in seconds (`>= start_s`; an empty mora has no effect).
    pub end_s: f64,
    /// High or Low.
    pub tone: Tone,
}

/// The linguistic input: the moras of the utterance in time order.
///
/// Times must be finite, each mora must have `end_s >= start_s`, and moras must not overlap
/// (`start_s` of a mora `>=` `end_s` of the previous one). Gaps between moras (pauses) carry no
/// linguistic force; there the forces come from `n(t)` alone.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LinguisticInput {
    /// The moras, sorted by time, non-overlapping. Times in seconds.
    pub moras: Vec<Mora>,
}

impl LinguisticInput {
    /// Builds a validated linguistic input (see [`LinguisticInput::validate`]).
    pub fn new(moras: Vec<Mora>) -> Result<Self> {
        let input = Self { moras };
        input.validate()?;
        Ok(input)
    }

    /// Checks that all times (seconds) are finite, non-decreasing and non-overlapping.
    pub fn validate(&self) -> Result<()> {
        let mut prev_end: Option<f64> = None;
        for (index, m) in self.moras.iter().enumerate() {
            for (field, value) in [("start_s", m.start_s), ("end_s", m.end_s)] {
                if !value.is_finite() {
                    return Err(F0Error::NonFiniteTime {
                        index,
                        field,
                        value,
                    });
                }
            }
            if m.end_s < m.start_s {
                return Err(F0Error::ReversedMora {
                    index,
                    start_s: m.start_s,
                    end_s: m.end_s,
                });
            }
            if let Some(prev_end_s) = prev_end
                && m.start_s < prev_end_s
            {
                return Err(F0Error::Overlap {
                    index,
                    start_s: m.start_s,
                    prev_end_s,
                });
            }
            prev_end = Some(m.end_s);
        }
        Ok(())
    }

    /// Force intervals `[start - lead, end - lead)` (seconds) of the moras with `tone`, each
    /// with its amplitude: `amp` times the mora's weight (1 without weights), skipping empty
    /// moras. Sorted and non-overlapping if `self` is valid.
    fn intervals(
        &self,
        tone: Tone,
        lead_s: f64,
        amp: f64,
        weights: Option<&[f64]>,
    ) -> Vec<(f64, f64, f64)> {
        self.moras
            .iter()
            .enumerate()
            .filter(|(_, m)| m.tone == tone && m.end_s > m.start_s)
            .map(|(i, m)| {
                let w = weights.map_or(1.0, |w| w[i]);
                (m.start_s - lead_s, m.end_s - lead_s, amp * w)
            })
            .collect()
    }
}

/// The non-linguistic input `n(t)`: a signed force curve (tau1 - tau2) in log-Hz, one value per
/// frame. Value `k` is held constant over `[k * FRAME_S, (k + 1) * FRAME_S)`. Its positive part
/// drives the rise channel, its negative part the fall channel.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NonLinguisticInput {
    /// `n` per frame, in log-Hz force units. Length = frame count.
    pub values: Vec<f64>,
}

impl NonLinguisticInput {
    /// `n(t) = 0` for `n_frames` frames.
    pub fn zeros(n_frames: usize) -> Self {
        Self {
            values: vec![0.0; n_frames],
        }
    }

    /// Per-frame values (log-Hz) taken as they are; all must be finite.
    pub fn from_values(values: Vec<f64>) -> Result<Self> {
        let input = Self { values };
        input.validate()?;
        Ok(input)
    }

    /// Samples a piecewise-linear curve through `knots` (`(t_s, value)`: seconds, log-Hz) at
    /// the frame times `k * FRAME_S`, `k < n_frames`. The curve is held constant before the
    /// first and after the last knot. Knot times must be finite and non-decreasing (two knots
    /// at the same time make a jump: the later knot applies from that time on); values finite.
    /// No knots gives `n = 0`. O(knots + frames).
    pub fn from_knots(knots: &[(f64, f64)], n_frames: usize) -> Result<Self> {
        for (index, &(t_s, value)) in knots.iter().enumerate() {
            let ordered = index == 0 || t_s >= knots[index - 1].0;
            if !t_s.is_finite() || !value.is_finite() || !ordered {
                return Err(F0Error::InvalidKnot { index, t_s, value });
            }
        }
        let (Some(&(t_first, v_first)), Some(&(t_last, v_last))) = (knots.first(), knots.last())
        else {
            return Ok(Self::zeros(n_frames));
        };
        let mut values = Vec::with_capacity(n_frames);
        let mut j = 0; // last knot with time <= t (when t is inside the knot range)
        for k in 0..n_frames {
            let t = frame_time_s(k);
            let v = if t < t_first {
                v_first
            } else if t >= t_last {
                v_last
            } else {
                while knots[j + 1].0 <= t {
                    j += 1;
                }
                let (t0, v0) = knots[j];
                let (t1, v1) = knots[j + 1];
                v0 + (v1 - v0) * (t - t0) / (t1 - t0)
            };
            values.push(v);
        }
        Ok(Self { values })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// True if there are no frames.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Checks that every value is finite.
    pub fn validate(&self) -> Result<()> {
        check_finite_forces(&self.values)
    }
}

fn check_finite_forces(values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(frame) => Err(F0Error::NonFiniteForce {
            frame,
            value: values[frame],
        }),
        None => Ok(()),
    }
}

/// Speaker parameters of the model. Serialisable; missing fields take the [`Default`] values
/// and unknown fields are rejected. Deserialised values are not checked: call
/// [`SpeakerParams::validate`] (the generating functions do); the ranges are
/// [`SPEAKER_BOUNDS`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpeakerParams {
    /// `Fb`, in Hz: the F0 when neither force acts (`x1 = x2 = 0`). 30 to 1000 Hz.
    pub base_f0_hz: f64,
    /// `A_H`, in log-Hz: force of a High mora on the rise channel. 0 to 2 log-Hz.
    pub rise_force: f64,
    /// `A_L`, in log-Hz: force of a Low mora on the fall channel. 0 to 2 log-Hz.
    pub fall_force: f64,
    /// `w1`, in 1/s: natural angular frequency of the (critically damped) rise channel.
    /// 1 to 300 /s.
    pub rise_rate: f64,
    /// `w2`, in 1/s: natural angular frequency of the (critically damped) fall channel.
    /// 1 to 300 /s.
    pub fall_rate: f64,
    /// `delta`, in seconds: how much earlier than its mora each linguistic force starts (and
    /// ends). 0 to 0.3 s.
    pub lead_s: f64,
}

impl Default for SpeakerParams {
    /// A starting point for a female Japanese voice (to be tuned by listening):
    /// `Fb = 200 Hz`, `A_H = 0.35`, `A_L = 0.25` log-Hz, `w1 = 20 /s`, `w2 = 25 /s`,
    /// `delta = 0.03 s`.
    ///
    /// `Fb` is the level *between* High and Low (a High mora pulls toward
    /// `Fb e^A_H` = 284 Hz, +6.1 semitones; a Low one toward `Fb e^-A_L` = 156 Hz,
    /// -4.3 semitones), so it sits near a female speaker's mean F0 rather than her floor.
    /// A 120 ms mora reaches about 70 % of its target at `w = 20 /s`, so an H-L alternation
    /// spans about 7 semitones, a typical Tokyo accent fall. `w1 = 20 /s` is Fujisaki's usual
    /// accent-command rate; falls are faster than rises physiologically, hence `w2 = 25 /s`.
    /// With a 30 ms lead a rise is half done about 55 ms into its mora (the half point of the
    /// step response is `1.68 / w` = 84 ms after the force starts).
    fn default() -> Self {
        Self {
            base_f0_hz: 200.0,
            rise_force: 0.35,
            fall_force: 0.25,
            rise_rate: 20.0,
            fall_rate: 25.0,
            lead_s: 0.03,
        }
    }
}

/// The plausible range of one style field: values outside it are refused by `validate`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// Name of the field, as in the style TOML.
    pub field: &'static str,
    /// Smallest allowed value, in `unit`.
    pub min: f64,
    /// Largest allowed value, in `unit`.
    pub max: f64,
    /// The field's unit.
    pub unit: &'static str,
}

impl Bound {
    /// Checks `value` (in the field's unit): finite and within `min..=max`, else
    /// [`F0Error::OutOfRange`] naming the field, the value and the range.
    pub fn check(&self, value: f64) -> Result<()> {
        if value.is_finite() && (self.min..=self.max).contains(&value) {
            Ok(())
        } else {
            Err(F0Error::OutOfRange {
                field: self.field,
                value,
                min: self.min,
                max: self.max,
                unit: self.unit,
            })
        }
    }
}

/// Plausible ranges of the [`SpeakerParams`] fields, in the order of the struct. They are
/// wider than any human voice needs (and contain the search ranges of the style fitter):
/// `base_f0_hz` 30 to 1000 Hz (a bass's floor to a child's or soprano's height), forces 0 to
/// 2 log-Hz (a factor of 7.4, 35 semitones), rates 1 to 300 /s (a rise taking seconds to one
/// taking 5 ms), lead 0 to 0.3 s (about two moras).
pub const SPEAKER_BOUNDS: [Bound; 6] = [
    Bound {
        field: "base_f0_hz",
        min: 30.0,
        max: 1000.0,
        unit: "Hz",
    },
    Bound {
        field: "rise_force",
        min: 0.0,
        max: 2.0,
        unit: "log-Hz",
    },
    Bound {
        field: "fall_force",
        min: 0.0,
        max: 2.0,
        unit: "log-Hz",
    },
    Bound {
        field: "rise_rate",
        min: 1.0,
        max: 300.0,
        unit: "1/s",
    },
    Bound {
        field: "fall_rate",
        min: 1.0,
        max: 300.0,
        unit: "1/s",
    },
    Bound {
        field: "lead_s",
        min: 0.0,
        max: 0.3,
        unit: "s",
    },
];

/// The F0 range (Hz) a generated contour must stay in to be spoken: below 20 Hz a voice is a
/// series of clicks, above 4000 Hz it is a whistle no voice makes (the highest sung notes are
/// near 2 kHz; a two-octave pitch shift of a high voice still fits).
pub const PLAUSIBLE_F0_HZ: (f64, f64) = (20.0, 4000.0);

impl SpeakerParams {
    /// Checks every field against [`SPEAKER_BOUNDS`]; the error names the first bad field,
    /// its value and the allowed range.
    pub fn validate(&self) -> Result<()> {
        let values = [
            self.base_f0_hz,
            self.rise_force,
            self.fall_force,
            self.rise_rate,
            self.fall_rate,
            self.lead_s,
        ];
        for (bound, value) in SPEAKER_BOUNDS.iter().zip(values) {
            bound.check(value)?;
        }
        Ok(())
    }

    /// `ln Fb`, in log-Hz.
    pub fn ln_base_f0(&self) -> f64 {
        self.base_f0_hz.ln()
    }
}

fn check_positive(field: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(F0Error::InvalidParam {
            field,
            value,
            requirement: "finite and > 0",
        })
    }
}

/// A generated contour: per-frame values at the instants `k * FRAME_S` seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct Contour {
    /// `ln F0 = ln Fb + x1 - x2` per frame, in log-Hz (natural log of Hz).
    pub ln_f0: Vec<f64>,
    /// Rise force `tau1` at each frame instant, in log-Hz (right-continuous: a force that
    /// starts exactly at the frame time is included).
    pub tau1: Vec<f64>,
    /// Fall force `tau2` at each frame instant, in log-Hz (right-continuous).
    pub tau2: Vec<f64>,
    /// Rise-channel displacement `x1` per frame, in log-Hz.
    pub x1: Vec<f64>,
    /// Fall-channel displacement `x2` per frame, in log-Hz.
    pub x2: Vec<f64>,
}

impl Contour {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.ln_f0.len()
    }

    /// True if there are no frames.
    pub fn is_empty(&self) -> bool {
        self.ln_f0.is_empty()
    }

    /// F0 of frame `k`, in Hz. Panics if `k >= len()`.
    pub fn f0_hz(&self, k: usize) -> f64 {
        self.ln_f0[k].exp()
    }

    /// F0 of every frame, in Hz.
    pub fn f0_hz_all(&self) -> Vec<f64> {
        self.ln_f0.iter().map(|v| v.exp()).collect()
    }

    /// Time of frame `k`, in seconds (`k * FRAME_S`).
    pub fn time_s(&self, k: usize) -> f64 {
        frame_time_s(k)
    }

    /// Checks that `ln_f0 + shift` (log-Hz) is finite and within `range_hz` (Hz, e.g.
    /// [`PLAUSIBLE_F0_HZ`]) on every frame where `checked(k)` is true (e.g. the voiced ones).
    /// The error names the first bad frame and the parts that made it: `params` and `nonling`
    /// must be those the contour was generated from.
    pub fn check_range(
        &self,
        params: &SpeakerParams,
        nonling: &NonLinguisticInput,
        shift: f64,
        range_hz: (f64, f64),
        checked: impl Fn(usize) -> bool,
    ) -> Result<()> {
        let (lo, hi) = (range_hz.0.ln(), range_hz.1.ln());
        for (frame, &v) in self.ln_f0.iter().enumerate() {
            let v = v + shift;
            if checked(frame) && !(v.is_finite() && (lo..=hi).contains(&v)) {
                return Err(F0Error::ContourOutOfRange {
                    frame,
                    time_s: frame_time_s(frame),
                    f0_hz: v.exp(),
                    min_hz: range_hz.0,
                    max_hz: range_hz.1,
                    base_f0_hz: params.base_f0_hz,
                    x1: self.x1[frame],
                    x2: self.x2[frame],
                    n: nonling.values.get(frame).copied().unwrap_or(f64::NAN),
                    shift,
                });
            }
        }
        Ok(())
    }
}

/// Unit step response of a critically damped channel with rate `w` (1/s) at `t` seconds after
/// the step: `1 - (1 + w t) e^(-w t)` for `t > 0`, and 0 for `t <= 0`. Dimensionless.
pub fn step_response(w: f64, t: f64) -> f64 {
    if t <= 0.0 {
        return 0.0;
    }
    let wt = w * t;
    1.0 - (1.0 + wt) * (-wt).exp()
}

/// Generates the F0 contour of `n_frames` frames (frame `k` at `k * FRAME_S` seconds).
///
/// `nonling` must have exactly `n_frames` values. Errors if the parameters, the moras or the
/// non-linguistic values are invalid. O(frames + moras).
pub fn generate(
    params: &SpeakerParams,
    ling: &LinguisticInput,
    nonling: &NonLinguisticInput,
    n_frames: usize,
) -> Result<Contour> {
    generate_drive(params, ling, None, nonling, n_frames)
}

/// [`generate`] with a force gain per mora: mora `i` drives its channel with
/// `gains[i] * A_H` (High) or `gains[i] * A_L` (Low) instead of the speaker's constant
/// amplitude ([`generate_with_forces`] with those forces). `gains`
/// has one finite, non-negative value per mora (dimensionless); all 1 is [`generate`].
pub fn generate_with_gains(
    params: &SpeakerParams,
    ling: &LinguisticInput,
    gains: &[f64],
    nonling: &NonLinguisticInput,
    n_frames: usize,
) -> Result<Contour> {
    check_gains(ling, gains, Sign::NonNegative)?;
    let forces: Vec<f64> = ling
        .moras
        .iter()
        .zip(gains)
        .map(|(m, g)| {
            g * match m.tone {
                Tone::High => params.rise_force,
                Tone::Low => params.fall_force,
            }
        })
        .collect();
    generate_drive(params, ling, Some(&forces), nonling, n_frames)
}

/// [`generate`] with an absolute force per mora: mora `i` drives its channel (rise for a
/// High mora, fall for a Low one) with `forces[i]` log-Hz instead of the speaker's `A_H` or
/// `A_L` (a style's accent-phrase rules set these, see [`style::PhraseRules::forces`]).
/// `forces` has one finite value per mora; `A_H` for every High mora and `A_L` for every
/// Low one is [`generate`]. A negative force drives its channel the other way (a negative
/// fall force on a Low mora raises F0 there): the contour is linear in the forces, and the
/// style fitter solves them without a sign constraint, so they are used as fitted (clamping
/// them at 0 made the learned contour differ from the fitted one).
pub fn generate_with_forces(
    params: &SpeakerParams,
    ling: &LinguisticInput,
    forces: &[f64],
    nonling: &NonLinguisticInput,
    n_frames: usize,
) -> Result<Contour> {
    check_gains(ling, forces, Sign::Any)?;
    generate_drive(params, ling, Some(forces), nonling, n_frames)
}

/// Which signs [`check_gains`] accepts.
#[derive(Clone, Copy, PartialEq)]
enum Sign {
    /// Gains: 0 or more.
    NonNegative,
    /// Forces: any finite value.
    Any,
}

/// Checks one finite value per mora, of the sign `sign` allows.
fn check_gains(ling: &LinguisticInput, gains: &[f64], sign: Sign) -> Result<()> {
    if gains.len() != ling.moras.len() {
        return Err(F0Error::GainCount {
            expected: ling.moras.len(),
            got: gains.len(),
        });
    }
    if let Some((index, &value)) = gains
        .iter()
        .enumerate()
        .find(|(_, g)| !(g.is_finite() && (sign == Sign::Any || **g >= 0.0)))
    {
        return Err(F0Error::BadGain { index, value });
    }
    Ok(())
}

/// The model's contour with each mora's force `forces[i]` (log-Hz), or the speaker's
/// amplitudes without.
fn generate_drive(
    params: &SpeakerParams,
    ling: &LinguisticInput,
    forces: Option<&[f64]>,
    nonling: &NonLinguisticInput,
    n_frames: usize,
) -> Result<Contour> {
    check_inputs(params, ling, nonling, n_frames)?;
    let n = &nonling.values;
    let (rise, fall) = match forces {
        Some(_) => (1.0, 1.0),
        None => (params.rise_force, params.fall_force),
    };
    let high = ling.intervals(Tone::High, params.lead_s, rise, forces);
    let low = ling.intervals(Tone::Low, params.lead_s, fall, forces);
    let (x1, tau1) = integrate(params.rise_rate, &high, |k| n[k].max(0.0), n_frames);
    let (x2, tau2) = integrate(params.fall_rate, &low, |k| (-n[k]).max(0.0), n_frames);
    let ln_fb = params.ln_base_f0();
    let ln_f0 = x1.iter().zip(&x2).map(|(a, b)| ln_fb + a - b).collect();
    Ok(Contour {
        ln_f0,
        tau1,
        tau2,
        x1,
        x2,
    })
}

/// Response (log-Hz per log-Hz of force) of the channel of `tone` (the rise channel for
/// High, the fall channel for Low) to a force of `weights[i]` on each mora `i` of that tone
/// (moras of the other tone ignored), shifted by the lead; only `rise_rate`, `fall_rate` and
/// `lead_s` of `params` matter. With all weights 1 this is [`Basis::high`] or [`Basis::low`].
/// `weights` has one finite value per mora. For fitting per-mora force gains by least
/// squares.
pub fn mora_response(
    params: &SpeakerParams,
    ling: &LinguisticInput,
    tone: Tone,
    weights: &[f64],
    n_frames: usize,
) -> Result<Vec<f64>> {
    params.validate()?;
    ling.validate()?;
    if weights.len() != ling.moras.len() {
        return Err(F0Error::GainCount {
            expected: ling.moras.len(),
            got: weights.len(),
        });
    }
    if let Some((index, &value)) = weights.iter().enumerate().find(|(_, g)| !g.is_finite()) {
        return Err(F0Error::BadGain { index, value });
    }
    let (w, intervals) = match tone {
        Tone::High => (
            params.rise_rate,
            ling.intervals(tone, params.lead_s, 1.0, Some(weights)),
        ),
        Tone::Low => (
            params.fall_rate,
            ling.intervals(tone, params.lead_s, 1.0, Some(weights)),
        ),
    };
    Ok(integrate(w, &intervals, |_| 0.0, n_frames).0)
}

/// Per-frame unit responses for least-squares fitting of the amplitudes.
///
/// For fixed `w1`, `w2` and `delta`, every generated contour satisfies (to round-off)
///
/// ```text
/// ln_f0[k] = ln Fb + A_H * high[k] - A_L * low[k] + n_rise[k] - n_fall[k]
/// ```
///
/// which is linear in `(ln Fb, A_H, A_L)` and, for a fixed sign pattern of `n`, in `n`.
/// A fitter that parametrises `n` (e.g. by knots) can build one column per parameter with
/// [`frame_response`]. Note the identifiability caveat of the model: a constant part of `n`
/// trades against `ln Fb` (and against the split of `A_H` vs `A_L`), so fix or regularise it.
#[derive(Debug, Clone, PartialEq)]
pub struct Basis {
    /// Rise-channel response (log-Hz per log-Hz of force) to `A_H = 1` on the High moras.
    pub high: Vec<f64>,
    /// Fall-channel response (log-Hz per log-Hz of force) to `A_L = 1` on the Low moras.
    pub low: Vec<f64>,
    /// Rise-channel response to `max(n, 0)`, in log-Hz.
    pub n_rise: Vec<f64>,
    /// Fall-channel response to `max(-n, 0)`, in log-Hz.
    pub n_fall: Vec<f64>,
}

impl Basis {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.high.len()
    }

    /// True if there are no frames.
    pub fn is_empty(&self) -> bool {
        self.high.is_empty()
    }

    /// Combines the basis into `ln F0` per frame (log-Hz) for `ln_fb` (log-Hz) and
    /// amplitudes `rise_force = A_H`, `fall_force = A_L` (log-Hz).
    pub fn ln_f0(&self, ln_fb: f64, rise_force: f64, fall_force: f64) -> Vec<f64> {
        (0..self.len())
            .map(|k| {
                ln_fb + rise_force * self.high[k] - fall_force * self.low[k] + self.n_rise[k]
                    - self.n_fall[k]
            })
            .collect()
    }
}

/// Computes the [`Basis`] of an utterance. Only `rise_rate`, `fall_rate` and `lead_s` of
/// `params` shape it (the amplitudes and `Fb` are ignored, though still validated).
/// Same inputs and errors as [`generate`]. O(frames + moras).
pub fn basis(
    params: &SpeakerParams,
    ling: &LinguisticInput,
    nonling: &NonLinguisticInput,
    n_frames: usize,
) -> Result<Basis> {
    check_inputs(params, ling, nonling, n_frames)?;
    let n = &nonling.values;
    let high = ling.intervals(Tone::High, params.lead_s, 1.0, None);
    let low = ling.intervals(Tone::Low, params.lead_s, 1.0, None);
    Ok(Basis {
        high: integrate(params.rise_rate, &high, |_| 0.0, n_frames).0,
        low: integrate(params.fall_rate, &low, |_| 0.0, n_frames).0,
        n_rise: integrate(params.rise_rate, &[], |k| n[k].max(0.0), n_frames).0,
        n_fall: integrate(params.fall_rate, &[], |k| (-n[k]).max(0.0), n_frames).0,
    })
}

/// Response (log-Hz) of one critically damped channel with rate `w` (1/s), at rest at `t = 0`,
/// to a per-frame force `force` (log-Hz; value `k` held over `[k * FRAME_S, (k+1) * FRAME_S)`).
/// Output `k` is the displacement at `k * FRAME_S`; same length as `force`. The force is used
/// as given (no sign split): pass `max(n, 0)` for the rise channel and `max(-n, 0)` for the
/// fall channel to reproduce [`generate`]. Errors if `w` is not finite and `> 0` or a force
/// value is not finite.
pub fn frame_response(w: f64, force: &[f64]) -> Result<Vec<f64>> {
    check_positive("w", w)?;
    check_finite_forces(force)?;
    Ok(integrate(w, &[], |k| force[k], force.len()).0)
}

fn check_inputs(
    params: &SpeakerParams,
    ling: &LinguisticInput,
    nonling: &NonLinguisticInput,
    n_frames: usize,
) -> Result<()> {
    params.validate()?;
    ling.validate()?;
    if nonling.len() != n_frames {
        return Err(F0Error::LengthMismatch {
            expected: n_frames,
            got: nonling.len(),
        });
    }
    nonling.validate()
}

/// State of one critically damped channel: displacement `x` (log-Hz) and velocity `v`
/// (log-Hz/s).
struct Channel {
    w: f64,
    x: f64,
    v: f64,
}

impl Channel {
    /// Advances the state exactly by `dt` seconds under a constant force `u` (log-Hz).
    ///
    /// With `e = x - u`, `e'' + 2 w e' + w^2 e = 0`, whose solution is
    /// `e(t) = (e0 + (v0 + w e0) t) e^(-w t)`, `v(t) = (v0 - w (v0 + w e0) t) e^(-w t)`.
    fn advance(&mut self, u: f64, dt: f64) {
        if dt <= 0.0 {
            return;
        }
        let decay = (-self.w * dt).exp();
        let e0 = self.x - u;
        let c = self.v + self.w * e0;
        self.x = u + (e0 + c * dt) * decay;
        self.v = (self.v - self.w * c * dt) * decay;
    }
}

/// Walks sorted, non-overlapping force intervals `[a, b)` with their amplitudes in time order.
struct IntervalCursor<'a> {
    intervals: &'a [(f64, f64, f64)],
    i: usize,
}

impl IntervalCursor<'_> {
    /// The linguistic force at `t` (right-continuous; 0 outside every interval), and the next
    /// time `> t` at which that may change (infinity if never). `t` must not decrease between
    /// calls.
    fn state_at(&mut self, t: f64) -> (f64, f64) {
        while self.i < self.intervals.len() && self.intervals[self.i].1 <= t {
            self.i += 1;
        }
        match self.intervals.get(self.i) {
            Some(&(a, b, amp)) if a <= t => (amp, b),
            Some(&(a, _, _)) => (0.0, a),
            None => (0.0, f64::INFINITY),
        }
    }
}

/// Integrates one channel: the linguistic force of each interval `(a, b, amp)` (seconds,
/// sorted, non-overlapping; log-Hz) plus the per-frame force `frame_force(k)` held over
/// frame `k`. Returns the displacement and the total force at each frame instant.
fn integrate(
    w: f64,
    intervals: &[(f64, f64, f64)],
    frame_force: impl Fn(usize) -> f64,
    n_frames: usize,
) -> (Vec<f64>, Vec<f64>) {
    let mut ch = Channel { w, x: 0.0, v: 0.0 };
    let mut cursor = IntervalCursor { intervals, i: 0 };
    let mut x = Vec::with_capacity(n_frames);
    let mut tau = Vec::with_capacity(n_frames);
    if n_frames == 0 {
        return (x, tau);
    }
    // Pre-roll: forces that start before t = 0 (mora at the very start plus the lead).
    let mut t = intervals.first().map_or(0.0, |&(a, _, _)| a.min(0.0));
    run_to(&mut ch, &mut cursor, &mut t, 0.0, 0.0);
    for k in 0..n_frames {
        let f = frame_force(k);
        let (amp, _) = cursor.state_at(t);
        x.push(ch.x);
        tau.push(amp + f);
        if k + 1 < n_frames {
            run_to(&mut ch, &mut cursor, &mut t, frame_time_s(k + 1), f);
        }
    }
    (x, tau)
}

/// Exactly advances `ch` from `*t` to `t_end` (seconds): the linguistic force `cursor` gives,
/// plus the constant `extra`; the step is split at every interval boundary.
fn run_to(ch: &mut Channel, cursor: &mut IntervalCursor, t: &mut f64, t_end: f64, extra: f64) {
    while *t < t_end {
        let (amp, change) = cursor.state_at(*t);
        let next = change.min(t_end);
        ch.advance(amp + extra, next - *t);
        *t = next;
    }
}
