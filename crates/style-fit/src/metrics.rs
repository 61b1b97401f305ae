//! Fit figures (eq. 1 and friends), reliability flags, and the voiced-vowel mask.

use omokage_f0model::{FRAME_S, frame_time_s};
use serde::{Deserialize, Serialize};

/// Why a fit (or a prediction) should not be trusted. Serialised with a `kind` tag.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Unreliable {
    /// Fewer voiced vowel frames than [`Reliability::min_voiced_vowel_frames`].
    TooFewVoicedVowelFrames {
        /// Voiced vowel frames available.
        got: usize,
        /// Required minimum.
        min: usize,
    },
    /// Observed F0 jumps too much from frame to frame (noise, not a voice): the median of
    /// `|ln F0(k+1) - ln F0(k)|` over adjacent voiced frames, in log-Hz, is above the limit.
    ErraticF0 {
        /// Median adjacent-frame jump, log-Hz.
        median_jump: f64,
        /// Limit, log-Hz.
        max: f64,
    },
    /// Some observed F0 on a voiced vowel frame is outside the plausible range (Hz).
    ImplausibleF0 {
        /// Frames outside the range.
        frames: usize,
        /// Plausible range, Hz.
        range_hz: (f64, f64),
    },
    /// Pearson correlation of model and observed ln F0 is below the limit (or undefined).
    LowCorrelation {
        /// The correlation (`None` if undefined: constant model or observed ln F0).
        correlation: Option<f64>,
        /// Limit.
        min: f64,
    },
    /// Mean absolute relative deviation above the limit, %.
    LargeResidual {
        /// Mean absolute relative deviation, %.
        mean_abs_rel_dev_pct: f64,
        /// Limit, %.
        max_pct: f64,
    },
    /// The inputs could not be used (lengths differ, the model rejected the times, ...).
    InvalidInput {
        /// What was wrong.
        message: String,
    },
}

impl std::fmt::Display for Unreliable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::TooFewVoicedVowelFrames { got, min } => {
                write!(f, "only {got} voiced vowel frames (need {min})")
            }
            Self::ErraticF0 { median_jump, max } => write!(
                f,
                "observed F0 is erratic: median frame-to-frame jump {median_jump:.3} log-Hz > {max}"
            ),
            Self::ImplausibleF0 { frames, range_hz } => write!(
                f,
                "{frames} voiced vowel frames have F0 outside {:.0}..{:.0} Hz",
                range_hz.0, range_hz.1
            ),
            Self::LowCorrelation { correlation, min } => match correlation {
                Some(r) => write!(f, "log-F0 correlation {r:.2} < {min}"),
                None => write!(f, "log-F0 correlation undefined (flat contour)"),
            },
            Self::LargeResidual {
                mean_abs_rel_dev_pct,
                max_pct,
            } => write!(
                f,
                "mean absolute deviation {mean_abs_rel_dev_pct:.1} % > {max_pct} %"
            ),
            Self::InvalidInput { message } => write!(f, "invalid input: {message}"),
        }
    }
}

/// Limits behind [`FitReport::reliable`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Reliability {
    /// Fewest voiced vowel frames for a usable fit. Default 20 (100 ms).
    pub min_voiced_vowel_frames: usize,
    /// Lowest acceptable Pearson correlation of ln F0. Default 0.3.
    pub min_correlation: f64,
    /// Largest acceptable mean absolute relative deviation, %. Default 15.
    pub max_mean_abs_rel_dev_pct: f64,
    /// Largest median adjacent-frame jump of observed ln F0, log-Hz. Default 0.05
    /// (0.87 semitone per 5 ms; speech is typically below 0.01).
    pub max_median_jump: f64,
    /// Plausible F0 range on voiced vowel frames, Hz. Default 30..1500.
    pub plausible_f0_hz: (f64, f64),
}

impl Default for Reliability {
    fn default() -> Self {
        Self {
            min_voiced_vowel_frames: 20,
            min_correlation: 0.3,
            max_mean_abs_rel_dev_pct: 15.0,
            max_median_jump: 0.05,
            plausible_f0_hz: (30.0, 1500.0),
        }
    }
}

/// How well a model contour matches the observed F0 on the voiced vowel frames. Never NaN:
/// with no voiced vowel frames the deviations are 0 and `reliable` is false.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// Frames of the utterance (5 ms each).
    pub n_frames: usize,
    /// N of eq. 1: voiced vowel frames compared.
    pub n_voiced_vowel_frames: usize,
    /// Eq. 1 as printed: `mean((F0 - F0real) / F0real) * 100`, % (signed: the bias).
    pub signed_rel_dev_pct: f64,
    /// `mean(|F0 - F0real| / F0real) * 100`, %: the figure the fits minimise.
    pub mean_abs_rel_dev_pct: f64,
    /// Root mean square of `1200 log2(F0 / F0real)`, cents.
    pub rmse_cents: f64,
    /// Pearson correlation of model and observed ln F0 (`None` if either is constant).
    pub correlation_ln_f0: Option<f64>,
    /// Frames where the model's voicing differs from the observed voicing (F0 > 0), % of all
    /// frames; `None` when no model voicing was given.
    pub vuv_disagreement_pct: Option<f64>,
    /// False when the figures should not be trusted; see `reasons`.
    pub reliable: bool,
    /// Why the fit is unreliable (empty when reliable).
    pub reasons: Vec<Unreliable>,
}

impl FitReport {
    /// A report for inputs that could not be used at all.
    pub(crate) fn invalid(n_frames: usize, message: String) -> Self {
        Self {
            n_frames,
            n_voiced_vowel_frames: 0,
            signed_rel_dev_pct: 0.0,
            mean_abs_rel_dev_pct: 0.0,
            rmse_cents: 0.0,
            correlation_ln_f0: None,
            vuv_disagreement_pct: None,
            reliable: false,
            reasons: vec![Unreliable::InvalidInput { message }],
        }
    }
}

/// Builds the voiced-vowel mask: frame `k` (the instant `k * 5 ms`) is set when it lies inside
/// a segment `[start_s, end_s)` marked as a vowel and `observed_f0_hz[k]` is voiced (finite and
/// `> 0`). Segments are `(start_s, end_s, is_vowel)` in seconds, in any order; non-finite or
/// reversed segments are ignored. The mask has `observed_f0_hz.len()` frames.
pub fn voiced_vowel_mask(segments: &[(f64, f64, bool)], observed_f0_hz: &[f64]) -> Vec<bool> {
    let n = observed_f0_hz.len();
    let mut mask = vec![false; n];
    for &(a, b, vowel) in segments {
        if !vowel || !a.is_finite() || !b.is_finite() || b <= a {
            continue;
        }
        let first = (a / FRAME_S).ceil().max(0.0);
        if first >= n as f64 {
            continue;
        }
        let mut k = first as usize;
        while k < n && frame_time_s(k) < b {
            if frame_time_s(k) >= a {
                mask[k] = true;
            }
            k += 1;
        }
    }
    for (m, f) in mask.iter_mut().zip(observed_f0_hz) {
        *m = *m && is_voiced(*f);
    }
    mask
}

pub(crate) fn is_voiced(f0_hz: f64) -> bool {
    f0_hz.is_finite() && f0_hz > 0.0
}

/// Problems of the observed input alone (before any fit).
pub(crate) fn input_problems(
    observed_f0_hz: &[f64],
    mask: &[bool],
    rel: &Reliability,
) -> Vec<Unreliable> {
    let mut reasons = Vec::new();
    let rows = mask.iter().filter(|&&m| m).count();
    if rows < rel.min_voiced_vowel_frames {
        reasons.push(Unreliable::TooFewVoicedVowelFrames {
            got: rows,
            min: rel.min_voiced_vowel_frames,
        });
    }
    let (lo, hi) = rel.plausible_f0_hz;
    let outside = mask
        .iter()
        .zip(observed_f0_hz)
        .filter(|&(&m, &f)| m && !(f >= lo && f <= hi))
        .count();
    if outside > 0 {
        reasons.push(Unreliable::ImplausibleF0 {
            frames: outside,
            range_hz: rel.plausible_f0_hz,
        });
    }
    let mut jumps: Vec<f64> = observed_f0_hz
        .windows(2)
        .filter(|w| is_voiced(w[0]) && is_voiced(w[1]))
        .map(|w| (w[1].ln() - w[0].ln()).abs())
        .collect();
    if jumps.len() >= 5 {
        jumps.sort_by(f64::total_cmp);
        let median = jumps[jumps.len() / 2];
        if median > rel.max_median_jump {
            reasons.push(Unreliable::ErraticF0 {
                median_jump: median,
                max: rel.max_median_jump,
            });
        }
    }
    reasons
}

/// The figures of a model log-F0 (`model_ln_f0`, natural log of Hz, per frame) against the
/// observed F0 (Hz, 0 = unvoiced) on the frames where `mask` is set (frames whose observed F0
/// is not voiced are skipped even if set). `model_voiced`, when given, is the model's voicing
/// per frame for the V/UV disagreement. Slices may differ in length: only the common frames
/// count.
pub fn fit_report(
    model_ln_f0: &[f64],
    observed_f0_hz: &[f64],
    mask: &[bool],
    model_voiced: Option<&[bool]>,
    rel: &Reliability,
) -> FitReport {
    let n_frames = observed_f0_hz.len();
    let mut reasons = input_problems(observed_f0_hz, mask, rel);
    let mut n = 0usize;
    let (mut signed, mut abs, mut sq_cents) = (0.0, 0.0, 0.0);
    let (mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for ((&m, &obs), &model) in mask.iter().zip(observed_f0_hz).zip(model_ln_f0) {
        if !m || !is_voiced(obs) || !model.is_finite() {
            continue;
        }
        let lo = obs.ln();
        let r = (model - lo).exp() - 1.0;
        n += 1;
        signed += r;
        abs += r.abs();
        let c = 1200.0 / std::f64::consts::LN_2 * (model - lo);
        sq_cents += c * c;
        sx += model;
        sy += lo;
        sxx += model * model;
        syy += lo * lo;
        sxy += model * lo;
    }
    let nf = n.max(1) as f64;
    let correlation = if n >= 2 {
        let vx = sxx / nf - (sx / nf).powi(2);
        let vy = syy / nf - (sy / nf).powi(2);
        let cov = sxy / nf - sx / nf * sy / nf;
        // Relative floor: below it the variance is round-off of a constant.
        let floor_x = 1e-14 * (sxx / nf).max(1e-300);
        let floor_y = 1e-14 * (syy / nf).max(1e-300);
        if vx > floor_x && vy > floor_y {
            Some((cov / (vx * vy).sqrt()).clamp(-1.0, 1.0))
        } else {
            None
        }
    } else {
        None
    };
    let mean_abs = abs / nf * 100.0;
    if n > 0 {
        if correlation.is_none_or(|r| r < rel.min_correlation) {
            reasons.push(Unreliable::LowCorrelation {
                correlation,
                min: rel.min_correlation,
            });
        }
        if mean_abs > rel.max_mean_abs_rel_dev_pct {
            reasons.push(Unreliable::LargeResidual {
                mean_abs_rel_dev_pct: mean_abs,
                max_pct: rel.max_mean_abs_rel_dev_pct,
            });
        }
    }
    let vuv = model_voiced.map(|mv| {
        let common = mv.len().min(n_frames);
        let differ = mv
            .iter()
            .zip(observed_f0_hz)
            .filter(|&(&v, &f)| v != is_voiced(f))
            .count();
        differ as f64 / common.max(1) as f64 * 100.0
    });
    FitReport {
        n_frames,
        n_voiced_vowel_frames: n,
        signed_rel_dev_pct: signed / nf * 100.0,
        mean_abs_rel_dev_pct: mean_abs,
        rmse_cents: (sq_cents / nf).sqrt(),
        correlation_ln_f0: correlation,
        vuv_disagreement_pct: vuv,
        reliable: reasons.is_empty(),
        reasons,
    }
}
