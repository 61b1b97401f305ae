//! Analysis-by-synthesis of the non-linguistic F0 parameters (paper section 3.3-3.4):
//! fit the F0 model of [`omokage_f0model`] to an F0 track
//! extracted from a recording, on its voiced vowel frames.
//!
//! Pure math, no I/O. Two fits:
//!
//! - [`fit_utterance`]: ONE utterance; the speaker constants (`Fb`, `A_H`, `A_L`, `w1`, `w2`,
//!   lead) and a free, smooth non-linguistic curve `n(t)` (piecewise linear, knots every
//!   [`FitOptions::knot_spacing_s`]).
//! - [`fit_style`]: SEVERAL utterances of one speaker; one [`Style`] (speaker constants plus
//!   the structural rules of [`NonLinguisticParams`], and by default the accent-phrase rules
//!   of [`omokage_f0model::style::PhraseRules`]) shared by all, so it applies to new text.
//!   [`evaluate_style`] predicts without fitting; [`cross_validate`] measures transfer.
//!
//! # Method
//!
//! For fixed nonlinear constants (`w1`, `w2`, lead, and for a style `question_rise_s`) the
//! model is linear in `(ln Fb, A_H, A_L)` and — for a fixed *sign pattern* of `n` — in the
//! parameters of `n` (the knot values, or the style's six linear rule parameters): where
//! `n >= 0` it drives the rise channel, where `n < 0` the fall channel, so a component `c` of
//! `n` contributes `R1(c [n >= 0]) + R2(c [n < 0])` (`R` = the channel's response). The inner
//! solver iterates: sign pattern of the current `n` -> weighted, regularised, box-bounded least
//! squares on `ln F0` at the voiced vowel frames -> new parameters; the weights are `1` on the
//! first pass and then `1 / max(|r|, eps)` (IRLS for the least *absolute* log deviation, the
//! figure we minimise). Every candidate is scored with the exact model (no linearisation), the
//! best is kept. The outer search over the nonlinear constants is a small grid followed by
//! Nelder-Mead in the box of [`ParamRanges`]. The curve's columns are local (a knot's hat
//! response is cut once it has decayed below 1e-14 of its peak) and the normal matrix is
//! banded with a dense border, factored on its envelope, so the free fit costs time linear in
//! the utterance's length. Finally the result is regenerated with
//! [`omokage_f0model::generate`] and the report is computed from that contour. Everything is
//! deterministic; a singular system gets a diagonal safeguard (and a tiny ridge toward the
//! prior is always present), so nothing is NaN.
//!
//! The accent-phrase rules are fitted last, at the rates and lead the plain rules found: a
//! rise (fall) gain coefficient times `A_H` (`A_L`) is one more linear unknown whose column
//! is the channel's response to the feature's value on each High (Low) mora
//! ([`omokage_f0model::mora_response`]), a level coefficient one more component of `n`.
//! They are solved with the amplitudes and plain rules by the same IRLS, every phrase
//! coefficient under a ridge toward 0 of weight `shrinkage / utterances`; with
//! [`PhraseFit::Auto`] the shrinkage (or none of the rules) is the one of
//! [`PHRASE_SHRINKAGE_GRID`] that predicts held-out utterances best in a cross-validation
//! at the same rates. The per-mora forces this solves are unconstrained in sign (a mora's
//! total may come out negative), and a style uses them so
//! ([`omokage_f0model::generate_with_forces`]), so the learned contour is the fitted one.
//! [`FitOptions::phrase_rate_search`] optionally searches the rates and lead once more with
//! the phrase rules fitted at every candidate.
//!
//! # Example
//!
//! One utterance of F0 made by the model itself (4 moras L H H L of 0.15 s, every mora's
//! second half its vowel), fitted back:
//!
//! ```
//! use omokage_f0model::style::SentenceShape;
//! use omokage_f0model::{
//!     LinguisticInput, Mora, NonLinguisticInput, SpeakerParams, Tone, generate,
//! };
//! use omokage_style_fit::{FitOptions, Utterance, fit_utterance, voiced_vowel_mask};
//!
//! let tones = [Tone::Low, Tone::High, Tone::High, Tone::Low];
//! let moras: Vec<Mora> = tones
//!     .iter()
//!     .enumerate()
//!     .map(|(i, &tone)| Mora {
//!         start_s: 0.1 + 0.15 * i as f64,
//!         end_s: 0.1 + 0.15 * (i + 1) as f64,
//!         tone,
//!     })
//!     .collect();
//! let vowels: Vec<(f64, f64, bool)> =
//!     moras.iter().map(|m| (m.start_s + 0.05, m.end_s, true)).collect();
//! let n_frames = 160;
//! let linguistic = LinguisticInput::new(moras)?;
//! let truth = SpeakerParams { base_f0_hz: 160.0, ..SpeakerParams::default() };
//! let f0 = generate(&truth, &linguistic, &NonLinguisticInput::zeros(n_frames), n_frames)?
//!     .f0_hz_all();
//! let utterance = Utterance {
//!     linguistic,
//!     shape: SentenceShape {
//!         breath_groups: Vec::new(),
//!         phrases: Vec::new(),
//!         mora_sounds: Vec::new(),
//!         question: false,
//!         final_mora: None,
//!         n_frames,
//!     },
//!     n_frames,
//!     voiced_vowel: voiced_vowel_mask(&vowels, &f0),
//!     observed_f0_hz: f0,
//!     model_voiced: None,
//! };
//! let fit = fit_utterance(&utterance, &FitOptions::default())?;
//! assert!(fit.report.mean_abs_rel_dev_pct < 1.0, "{:?}", fit.report);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Identifiability
//!
//! - A constant part of `n` acts like a change of `ln Fb` (once the channel has settled, which it
//!   has long before the first voiced vowel). The free curve of [`fit_utterance`] therefore has
//!   **zero mean over the speech span** (first mora start - 0.1 s to last mora end), imposed
//!   exactly as a linear equality on the knot values (Lagrange multiplier in the solve). In [`fit_style`] the rule
//!   parameter `phrase_start` is the constant part, so it is **held at the prior's value** and
//!   `ln Fb` absorbs the level (set [`FitOptions::fit_phrase_start`] to free it, with only a
//!   ridge toward the prior to hold it).
//! - `A_H` against `A_L`: every mora is High or Low, so inside speech `h + l` is nearly 1 and
//!   only `ln Fb - A_L` and `A_H + A_L` are well determined; the split comes from the
//!   transitions (`w1 != w2`), utterance onsets and pauses. A tiny ridge
//!   ([`FitOptions::ridge`]) toward the prior keeps it determinate when the data say nothing.

use omokage_f0model::style::{NonLinguisticParams, SentenceShape, Style};
use omokage_f0model::{F0Error, FRAME_S, LinguisticInput, NonLinguisticInput, SpeakerParams};
use serde::{Deserialize, Serialize};

mod filter;
mod fit;
mod linalg;
mod metrics;
mod search;

pub use fit::{cross_validate, cross_validate_with, evaluate_style, evaluate_style_with};
pub use fit::{fit_style, fit_utterance};
pub use metrics::{FitReport, Reliability, Unreliable, fit_report, voiced_vowel_mask};

/// Errors of this crate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// A per-frame input does not have the utterance's frame count.
    #[error("{what} has {got} frames, expected {expected}")]
    LengthMismatch {
        /// Which input: `"observed_f0_hz"`, `"voiced_vowel"`, `"model_voiced"`,
        /// `"shape.n_frames"`.
        what: &'static str,
        /// The utterance's frame count.
        expected: usize,
        /// The input's frame count.
        got: usize,
    },
    /// The F0 model rejected the inputs (mora times, parameters).
    #[error("F0 model: {0}")]
    Model(#[from] F0Error),
    /// An option is out of range.
    #[error("option `{field}` = {value} is invalid: must be {requirement}")]
    InvalidOption {
        /// Name of the option.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// What it must be.
        requirement: &'static str,
    },
    /// An utterance is longer than [`FitOptions::max_utterance_s`].
    #[error("utterance {index} lasts {duration_s:.1} s, more than the {max_s} s a fit accepts")]
    TooLong {
        /// Index of the utterance.
        index: usize,
        /// Its duration, seconds.
        duration_s: f64,
        /// The limit, seconds.
        max_s: f64,
    },
    /// No utterance has usable voiced vowel frames (all are too short, erratic or silent).
    #[error("none of the {utterances} utterances has usable voiced vowel frames")]
    NoUsableData {
        /// How many utterances were given.
        utterances: usize,
    },
    /// The least-squares system could not be solved even with the safeguard.
    #[error("least-squares system is singular")]
    Singular,
}

/// One analysed utterance: its linguistic input and structure (from the transcript and the
/// alignment) and the F0 extracted from the recording, all on the 5 ms frame grid
/// (frame `k` = instant `k * 5 ms`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Utterance {
    /// Moras with times (seconds) and H/L.
    pub linguistic: LinguisticInput,
    /// Breath groups, accent phrases, sentence type; `shape.n_frames` must equal `n_frames`.
    pub shape: SentenceShape,
    /// Frames of the utterance.
    pub n_frames: usize,
    /// Observed F0 per frame, Hz; 0 (or any non-positive / non-finite value) = unvoiced.
    pub observed_f0_hz: Vec<f64>,
    /// Frames compared: inside a vowel and voiced in the observation (see
    /// [`voiced_vowel_mask`]).
    pub voiced_vowel: Vec<bool>,
    /// The model's (synthesizer's) voicing per frame, for the V/UV disagreement figure.
    pub model_voiced: Option<Vec<bool>>,
}

impl Utterance {
    /// Duration, seconds (`n_frames * 5 ms`).
    pub fn duration_s(&self) -> f64 {
        self.n_frames as f64 * FRAME_S
    }

    /// Checks that every per-frame input has `n_frames` frames.
    pub fn validate(&self) -> Result<(), FitError> {
        let expected = self.n_frames;
        let mut lengths = vec![
            ("observed_f0_hz", self.observed_f0_hz.len()),
            ("voiced_vowel", self.voiced_vowel.len()),
            ("shape.n_frames", self.shape.n_frames),
        ];
        if let Some(v) = &self.model_voiced {
            lengths.push(("model_voiced", v.len()));
        }
        for (what, got) in lengths {
            if got != expected {
                return Err(FitError::LengthMismatch {
                    what,
                    expected,
                    got,
                });
            }
        }
        self.linguistic.validate()?;
        Ok(())
    }
}

/// Allowed range `(min, max)` of every parameter (paper step 4: "the values each parameter may
/// take"). Units as in [`SpeakerParams`] and [`NonLinguisticParams`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ParamRanges {
    /// `Fb`, Hz. Default 50..600.
    pub base_f0_hz: (f64, f64),
    /// `A_H`, log-Hz. Default 0..1.5.
    pub rise_force: (f64, f64),
    /// `A_L`, log-Hz. Default 0..1.5.
    pub fall_force: (f64, f64),
    /// `w1`, 1/s. Default 6..60 (searched on a log scale).
    pub rise_rate: (f64, f64),
    /// `w2`, 1/s. Default 6..60 (log scale).
    pub fall_rate: (f64, f64),
    /// Lead, s. Default 0..0.1.
    pub lead_s: (f64, f64),
    /// Free curve knot values, log-Hz. Default -1.5..1.5.
    pub curve: (f64, f64),
    /// log-Hz. Default -1..1 (only used with [`FitOptions::fit_phrase_start`]).
    pub phrase_start: (f64, f64),
    /// log-Hz per s. Default -0.5..1.
    pub declination_per_s: (f64, f64),
    /// log-Hz. Default -0.5..0.5.
    pub later_phrase_step: (f64, f64),
    /// log-Hz. Default -0.3..0.6.
    pub accent_phrase_reset: (f64, f64),
    /// log-Hz. Default -0.3..0.8.
    pub final_lowering: (f64, f64),
    /// log-Hz. Default -0.3..1.5.
    pub question_rise: (f64, f64),
    /// Seconds. Default 0.02..0.4 (log scale).
    pub question_rise_s: (f64, f64),
}

impl Default for ParamRanges {
    fn default() -> Self {
        Self {
            base_f0_hz: (50.0, 600.0),
            rise_force: (0.0, 1.5),
            fall_force: (0.0, 1.5),
            rise_rate: (6.0, 60.0),
            fall_rate: (6.0, 60.0),
            lead_s: (0.0, 0.1),
            curve: (-1.5, 1.5),
            phrase_start: (-1.0, 1.0),
            declination_per_s: (-0.5, 1.0),
            later_phrase_step: (-0.5, 0.5),
            accent_phrase_reset: (-0.3, 0.6),
            final_lowering: (-0.3, 0.8),
            question_rise: (-0.3, 1.5),
            question_rise_s: (0.02, 0.4),
        }
    }
}

impl ParamRanges {
    fn all(&self) -> [(&'static str, (f64, f64)); 14] {
        [
            ("base_f0_hz", self.base_f0_hz),
            ("rise_force", self.rise_force),
            ("fall_force", self.fall_force),
            ("rise_rate", self.rise_rate),
            ("fall_rate", self.fall_rate),
            ("lead_s", self.lead_s),
            ("curve", self.curve),
            ("phrase_start", self.phrase_start),
            ("declination_per_s", self.declination_per_s),
            ("later_phrase_step", self.later_phrase_step),
            ("accent_phrase_reset", self.accent_phrase_reset),
            ("final_lowering", self.final_lowering),
            ("question_rise", self.question_rise),
            ("question_rise_s", self.question_rise_s),
        ]
    }
}

/// Settings of the fits. `FitOptions::default()` is what [`cross_validate`] uses.
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    /// Starting values, the target of the ridge, and the value `phrase_start` is held at
    /// (see the crate docs on identifiability). Default: [`Style::default`].
    pub prior: Style,
    /// Allowed ranges of the parameters.
    pub ranges: ParamRanges,
    /// Fit `phrase_start` too (it is nearly collinear with `ln Fb`). Default false.
    pub fit_phrase_start: bool,
    /// Knot spacing of the free curve of [`fit_utterance`], seconds. Default 0.25.
    pub knot_spacing_s: f64,
    /// Weight of the second-difference penalty on the free curve's knot values (per knot,
    /// against the per-frame mean squared log residual). Default 0.01.
    pub smoothness: f64,
    /// Ridge toward the prior on every linear parameter. Default 1e-6.
    pub ridge: f64,
    /// Least-squares passes per candidate (the first unweighted, the rest IRLS). Default 6.
    pub irls_passes: usize,
    /// Floor of `|r|` in the IRLS weights, log-Hz. Default 0.003.
    pub irls_floor: f64,
    /// Budget of candidates of the nonlinear constants (grid plus Nelder-Mead). Default 120.
    pub max_candidates: usize,
    /// Longest utterance accepted, seconds. Default 60.
    pub max_utterance_s: f64,
    /// Limits behind the `reliable` flag of the reports.
    pub reliability: Reliability,
    /// Whether and how [`fit_style`] fits the accent-phrase rules
    /// ([`omokage_f0model::style::PhraseRules`]). Default [`PhraseFit::Auto`].
    pub phrase_rules: PhraseFit,
    /// Evaluations of a second search of the rates and lead (`w1`, `w2`, `delta`) with the
    /// accent-phrase rules fitted at each candidate (at the shrinkage already chosen), from
    /// the rates the plain rules found; 0 (the default) keeps those. The plain rules alone
    /// leave the fall rate poorly determined (the fit often puts `A_L` at 0), while the
    /// phrase rules' fall forces depend on it.
    pub phrase_rate_search: usize,
}

/// How [`fit_style`] fits a style's accent-phrase rules. They are fitted after the speaker's
/// rates and lead (searched with the plain rules), jointly with the amplitudes and the plain
/// rules, with a ridge pulling every phrase coefficient toward 0 (the plain model) of weight
/// `shrinkage / utterances`: the more recordings, the freer the coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PhraseFit {
    /// No phrase rules (the plain style of earlier versions).
    Off,
    /// Phrase rules with this shrinkage (dimensionless, > 0; per utterance of the
    /// normalised least-squares objective).
    Shrinkage(f64),
    /// The shrinkage (or none of the phrase rules) chosen by cross-validation over the
    /// utterances among [`PHRASE_SHRINKAGE_GRID`]; fewer than [`MIN_PHRASE_UTTERANCES`]
    /// usable utterances: off.
    Auto,
}

/// The shrinkages [`PhraseFit::Auto`] chooses from.
pub const PHRASE_SHRINKAGE_GRID: [f64; 4] = [0.003, 0.01, 0.03, 0.1];

/// Fewest usable utterances with which [`PhraseFit::Auto`] fits phrase rules at all.
pub const MIN_PHRASE_UTTERANCES: usize = 4;

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            prior: Style::default(),
            ranges: ParamRanges::default(),
            fit_phrase_start: false,
            knot_spacing_s: 0.25,
            smoothness: 0.01,
            ridge: 1e-6,
            irls_passes: 6,
            irls_floor: 0.003,
            max_candidates: 120,
            max_utterance_s: 60.0,
            reliability: Reliability::default(),
            phrase_rules: PhraseFit::Auto,
            phrase_rate_search: 0,
        }
    }
}

impl FitOptions {
    /// Checks the options; the error names the first bad one.
    pub fn validate(&self) -> Result<(), FitError> {
        self.prior.validate()?;
        for (field, (lo, hi)) in self.ranges.all() {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(FitError::InvalidOption {
                    field,
                    value: lo,
                    requirement: "a finite range with min <= max",
                });
            }
        }
        let positive_ranges = [
            ("base_f0_hz", self.ranges.base_f0_hz.0),
            ("rise_rate", self.ranges.rise_rate.0),
            ("fall_rate", self.ranges.fall_rate.0),
            ("question_rise_s", self.ranges.question_rise_s.0),
        ];
        for (field, lo) in positive_ranges {
            if lo <= 0.0 {
                return Err(FitError::InvalidOption {
                    field,
                    value: lo,
                    requirement: "a range above 0",
                });
            }
        }
        for (field, lo) in [
            ("rise_force", self.ranges.rise_force.0),
            ("fall_force", self.ranges.fall_force.0),
            ("lead_s", self.ranges.lead_s.0),
        ] {
            if lo < 0.0 {
                return Err(FitError::InvalidOption {
                    field,
                    value: lo,
                    requirement: "a range at or above 0",
                });
            }
        }
        let checks = [
            (
                "knot_spacing_s",
                self.knot_spacing_s,
                self.knot_spacing_s >= FRAME_S,
            ),
            ("smoothness", self.smoothness, self.smoothness >= 0.0),
            ("ridge", self.ridge, self.ridge > 0.0),
            ("irls_floor", self.irls_floor, self.irls_floor > 0.0),
            (
                "max_utterance_s",
                self.max_utterance_s,
                self.max_utterance_s > 0.0,
            ),
        ];
        for (field, value, ok) in checks {
            if !(value.is_finite() && ok) {
                return Err(FitError::InvalidOption {
                    field,
                    value,
                    requirement: "finite and positive (knot spacing >= 5 ms)",
                });
            }
        }
        if let PhraseFit::Shrinkage(v) = self.phrase_rules
            && !(v.is_finite() && v > 0.0)
        {
            return Err(FitError::InvalidOption {
                field: "phrase_rules",
                value: v,
                requirement: "a finite shrinkage above 0",
            });
        }
        if self.irls_passes == 0 {
            return Err(FitError::InvalidOption {
                field: "irls_passes",
                value: 0.0,
                requirement: ">= 1",
            });
        }
        Ok(())
    }
}

/// Result of [`fit_utterance`].
#[derive(Debug, Clone, PartialEq)]
pub struct UtteranceFit {
    /// Fitted speaker constants.
    pub speaker: SpeakerParams,
    /// Knots `(t_s, value)` of the fitted free curve (seconds, log-Hz); the curve is
    /// piecewise linear between them and constant outside, as in
    /// [`NonLinguisticInput::from_knots`].
    pub knots: Vec<(f64, f64)>,
    /// The free curve sampled per frame.
    pub nonlinguistic: NonLinguisticInput,
    /// `ln F0` of the fit per frame, from [`omokage_f0model::generate`].
    pub model_ln_f0: Vec<f64>,
    /// The fit's figures.
    pub report: FitReport,
}

/// Fitted style parameters in order of the linear unknowns, for messages and tests.
pub(crate) fn style_from(
    speaker: SpeakerParams,
    nonlinguistic: NonLinguisticParams,
    name: &str,
    description: String,
) -> Style {
    Style {
        name: name.to_string(),
        description,
        speaker,
        nonlinguistic,
        phrases: Default::default(),
    }
}
