//! Speaking style: the speaker constants plus the rules that turn a sentence's structure into
//! its non-linguistic input n(t).
//!
//! A style must apply to any new sentence, so it is expressed relative to the text's structure
//! (breath groups, accent phrases, sentence type) rather than as one utterance's curve. The
//! curve of a sentence is the sum of these components (all in log-Hz, as forces):
//!
//! - **phrase**: at the start of every breath group n starts at `phrase_start` and then falls by
//!   `declination_per_s` each second (the downtrend of a breath group, reset after a pause);
//!   later breath groups of a sentence start `later_phrase_step` lower each;
//! - **accent-phrase reset**: each accent phrase after the first of its breath group starts
//!   `accent_phrase_reset` higher, the boost fading out linearly over that phrase;
//! - **final lowering** (statements): over the last accent phrase n falls linearly by
//!   `final_lowering`;
//! - **question rise** (questions): from the start of the last mora, n climbs linearly by
//!   `question_rise` within `question_rise_s` seconds and stays up to the end.

use serde::{Deserialize, Serialize};

use crate::{F0Error, NonLinguisticInput, Result, SpeakerParams, frame_time_s};

/// A span of time in seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Span {
    /// Start, in seconds.
    pub start_s: f64,
    /// End, in seconds.
    pub end_s: f64,
}

/// One breath group of a sentence, with its accent phrases, in seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct BreathGroupShape {
    /// From its first mora's start to its last mora's end.
    pub span: Span,
    /// Its accent phrases in order.
    pub accent_phrases: Vec<Span>,
}

/// What a style needs to know of a sentence: where its parts are in time.
#[derive(Debug, Clone, PartialEq)]
pub struct SentenceShape {
    /// Breath groups in order.
    pub breath_groups: Vec<BreathGroupShape>,
    /// True when the sentence is a question (ends with a question mark).
    pub question: bool,
    /// The last mora of the sentence.
    pub final_mora: Option<Span>,
    /// Frames of the utterance the curve is generated for.
    pub n_frames: usize,
}

/// Parameters of the non-linguistic input rules (see the module docs). All in log-Hz except
/// where a unit is named.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NonLinguisticParams {
    /// n at the start of a breath group, log-Hz. Within one sentence of a single breath group
    /// it acts like a change of the base F0 (it applies from the first frame), so a fit holds
    /// it fixed and lets `base_f0_hz` absorb the level.
    pub phrase_start: f64,
    /// Fall of n within a breath group, log-Hz per second.
    pub declination_per_s: f64,
    /// How much lower each later breath group of a sentence starts, log-Hz.
    pub later_phrase_step: f64,
    /// Boost at the start of each non-initial accent phrase of a breath group, log-Hz.
    pub accent_phrase_reset: f64,
    /// Fall of n over the last accent phrase of a statement, log-Hz.
    pub final_lowering: f64,
    /// Rise of n on the last mora of a question, log-Hz.
    pub question_rise: f64,
    /// Time the question rise takes to reach its height, seconds.
    pub question_rise_s: f64,
}

impl Default for NonLinguisticParams {
    fn default() -> Self {
        Self {
            phrase_start: 0.12,
            declination_per_s: 0.12,
            later_phrase_step: 0.04,
            accent_phrase_reset: 0.05,
            final_lowering: 0.10,
            question_rise: 0.55,
            question_rise_s: 0.08,
        }
    }
}

impl NonLinguisticParams {
    /// Checks that every value is finite and the durations positive.
    pub fn validate(&self) -> Result<()> {
        let fields = [
            ("phrase_start", self.phrase_start),
            ("declination_per_s", self.declination_per_s),
            ("later_phrase_step", self.later_phrase_step),
            ("accent_phrase_reset", self.accent_phrase_reset),
            ("final_lowering", self.final_lowering),
            ("question_rise", self.question_rise),
        ];
        for (field, value) in fields {
            if !value.is_finite() {
                return Err(F0Error::InvalidParam {
                    field,
                    value,
                    requirement: "finite",
                });
            }
        }
        if !(self.question_rise_s.is_finite() && self.question_rise_s > 0.0) {
            return Err(F0Error::InvalidParam {
                field: "question_rise_s",
                value: self.question_rise_s,
                requirement: "finite and > 0",
            });
        }
        Ok(())
    }

    /// The non-linguistic input of a sentence of the given shape.
    pub fn curve(&self, shape: &SentenceShape) -> Result<NonLinguisticInput> {
        self.validate()?;
        let mut values = vec![0.0; shape.n_frames];
        let last_bg = shape.breath_groups.len().saturating_sub(1);
        for (k, v) in values.iter_mut().enumerate() {
            let t = frame_time_s(k);
            // Which breath group governs time t: the last one that started at or before t
            // (the first one before it starts), so the curve holds across pauses.
            let bg_index = shape
                .breath_groups
                .iter()
                .rposition(|bg| bg.span.start_s <= t)
                .unwrap_or(0);
            let Some(bg) = shape.breath_groups.get(bg_index) else {
                continue;
            };
            let since = (t - bg.span.start_s).max(0.0);
            let mut n = self.phrase_start
                - self.later_phrase_step * bg_index as f64
                - self.declination_per_s * since;
            for ap in bg.accent_phrases.iter().skip(1) {
                n += self.accent_phrase_reset * fade(ap, t);
            }
            if !shape.question
                && bg_index == last_bg
                && let Some(ap) = bg.accent_phrases.last()
            {
                n -= self.final_lowering * ramp(ap.start_s, ap.end_s, t);
            }
            if shape.question
                && let Some(m) = shape.final_mora
            {
                n += self.question_rise * ramp(m.start_s, m.start_s + self.question_rise_s, t);
            }
            *v = n;
        }
        NonLinguisticInput::from_values(values)
    }
}

/// 0 before `a`, 1 after `b`, linear between.
fn ramp(a: f64, b: f64, t: f64) -> f64 {
    if t <= a {
        0.0
    } else if t >= b || b <= a {
        1.0
    } else {
        (t - a) / (b - a)
    }
}

/// 1 at the span's start fading linearly to 0 at its end; 0 outside.
fn fade(span: &Span, t: f64) -> f64 {
    if t < span.start_s || t >= span.end_s {
        0.0
    } else {
        1.0 - ramp(span.start_s, span.end_s, t)
    }
}

/// A speaking style: the speaker constants and the non-linguistic rules. This is the style
/// TOML that `omokage say --style` reads:
///
/// ```toml
/// name = "default"
/// [speaker]            # SpeakerParams
/// base_f0_hz = 200.0
/// [nonlinguistic]      # NonLinguisticParams
/// question_rise = 0.55
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Style {
    /// A name for messages and reports.
    pub name: String,
    /// A free description: what it models, on what evidence.
    pub description: String,
    /// The speaker constants.
    pub speaker: SpeakerParams,
    /// The non-linguistic rules.
    pub nonlinguistic: NonLinguisticParams,
}

impl Style {
    /// Checks both parts.
    pub fn validate(&self) -> Result<()> {
        self.speaker.validate()?;
        self.nonlinguistic.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape(question: bool) -> SentenceShape {
        let ap = |a: f64, b: f64| Span {
            start_s: a,
            end_s: b,
        };
        SentenceShape {
            breath_groups: vec![
                BreathGroupShape {
                    span: ap(0.1, 1.0),
                    accent_phrases: vec![ap(0.1, 0.5), ap(0.5, 1.0)],
                },
                BreathGroupShape {
                    span: ap(1.2, 2.0),
                    accent_phrases: vec![ap(1.2, 2.0)],
                },
            ],
            question,
            final_mora: Some(ap(1.85, 2.0)),
            n_frames: 440,
        }
    }

    fn at(n: &NonLinguisticInput, t: f64) -> f64 {
        n.values[(t / crate::FRAME_S).round() as usize]
    }

    #[test]
    fn declines_within_a_breath_group_and_resets_after_a_pause() {
        let p = NonLinguisticParams {
            accent_phrase_reset: 0.0,
            final_lowering: 0.0,
            ..Default::default()
        };
        let n = p.curve(&shape(false)).unwrap();
        assert!((at(&n, 0.1) - p.phrase_start).abs() < 1e-9);
        let expect = p.phrase_start - p.declination_per_s * 0.8;
        assert!((at(&n, 0.9) - expect).abs() < 1e-9);
        let second = p.phrase_start - p.later_phrase_step;
        assert!((at(&n, 1.2) - second).abs() < 1e-9);
        assert!(at(&n, 1.2) > at(&n, 0.95));
    }

    #[test]
    fn question_rises_at_the_end_and_statement_falls() {
        let p = NonLinguisticParams::default();
        let q = p.curve(&shape(true)).unwrap();
        let s = p.curve(&shape(false)).unwrap();
        assert!(at(&q, 1.99) - at(&q, 1.8) > 0.5 * p.question_rise);
        assert!(at(&s, 1.99) < at(&s, 1.8));
    }

    #[test]
    fn accent_phrase_reset_boosts_the_second_phrase() {
        let p = NonLinguisticParams::default();
        let n = p.curve(&shape(false)).unwrap();
        let jump = at(&n, 0.5) - at(&n, 0.495);
        assert!((jump - p.accent_phrase_reset).abs() < 1e-3, "jump {jump}");
    }

    #[test]
    fn style_toml_fields_are_checked() {
        let bad = NonLinguisticParams {
            question_rise_s: 0.0,
            ..Default::default()
        };
        assert!(bad.validate().is_err());
        let nan = NonLinguisticParams {
            phrase_start: f64::NAN,
            ..Default::default()
        };
        assert!(matches!(
            nan.curve(&shape(false)),
            Err(F0Error::InvalidParam {
                field: "phrase_start",
                ..
            })
        ));
    }
}
