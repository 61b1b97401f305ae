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
//!
//! # Any length, any speed
//!
//! Declination and the later-breath-group steps accumulate with time, so on their own they
//! would pull F0 toward 0 Hz in a long unpunctuated sentence (or a short one spoken at a
//! quarter of the speed). A speaker does not keep falling: the downtrend is a property of a
//! few seconds of speech. So it accumulates over at most [`MAX_DOWNTREND_S`] seconds:
//!
//! - within a breath group, declination restarts at the first accent phrase that begins at
//!   least [`MAX_DOWNTREND_S`] after the last restart (a breath group without commas is thus
//!   cut at accent-phrase boundaries), and inside one over-long accent phrase it stops
//!   falling after [`MAX_DOWNTREND_S`];
//! - the step count of later breath groups restarts at the first breath group that begins at
//!   least [`MAX_DOWNTREND_S`] after the one that started the count.
//!
//! With every field within its [`NONLINGUISTIC_BOUNDS`], n(t) is therefore bounded at any
//! duration. Sentences of ordinary length (each breath group and each run of breath groups
//! shorter than [`MAX_DOWNTREND_S`]) are not affected.

use serde::{Deserialize, Serialize};

use crate::{Bound, NonLinguisticInput, Result, SpeakerParams, frame_time_s};

/// Longest time, in seconds, over which the downtrend (declination and the steps of later
/// breath groups) accumulates before it restarts (see the module docs).
pub const MAX_DOWNTREND_S: f64 = 5.0;

/// Plausible ranges of the [`NonLinguisticParams`] fields, in the order of the struct. They
/// contain the style fitter's search ranges: `phrase_start` -1.5 to 1.5 log-Hz,
/// `declination_per_s` -1 to 1.5 log-Hz/s, `later_phrase_step` and `accent_phrase_reset` -1
/// to 1 log-Hz, `final_lowering` -1 to 1.5 log-Hz, `question_rise` -1 to 2 log-Hz,
/// `question_rise_s` 0.005 to 1 s.
pub const NONLINGUISTIC_BOUNDS: [Bound; 7] = [
    Bound {
        field: "phrase_start",
        min: -1.5,
        max: 1.5,
        unit: "log-Hz",
    },
    Bound {
        field: "declination_per_s",
        min: -1.0,
        max: 1.5,
        unit: "log-Hz/s",
    },
    Bound {
        field: "later_phrase_step",
        min: -1.0,
        max: 1.0,
        unit: "log-Hz",
    },
    Bound {
        field: "accent_phrase_reset",
        min: -1.0,
        max: 1.0,
        unit: "log-Hz",
    },
    Bound {
        field: "final_lowering",
        min: -1.0,
        max: 1.5,
        unit: "log-Hz",
    },
    Bound {
        field: "question_rise",
        min: -1.0,
        max: 2.0,
        unit: "log-Hz",
    },
    Bound {
        field: "question_rise_s",
        min: 0.005,
        max: 1.0,
        unit: "s",
    },
];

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
    /// it fixed and lets `base_f0_hz` absorb the level. -1.5 to 1.5 log-Hz.
    pub phrase_start: f64,
    /// Fall of n within a breath group, log-Hz per second (over at most [`MAX_DOWNTREND_S`]).
    /// -1 to 1.5 log-Hz/s.
    pub declination_per_s: f64,
    /// How much lower each later breath group of a sentence starts, log-Hz. -1 to 1.
    pub later_phrase_step: f64,
    /// Boost at the start of each non-initial accent phrase of a breath group, log-Hz.
    /// -1 to 1.
    pub accent_phrase_reset: f64,
    /// Fall of n over the last accent phrase of a statement, log-Hz. -1 to 1.5.
    pub final_lowering: f64,
    /// Rise of n on the last mora of a question, log-Hz. -1 to 2.
    pub question_rise: f64,
    /// Time the question rise takes to reach its height, seconds. 0.005 to 1 s.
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
    /// Checks every field against [`NONLINGUISTIC_BOUNDS`]; the error names the first bad
    /// field, its value and the allowed range.
    pub fn validate(&self) -> Result<()> {
        let values = [
            self.phrase_start,
            self.declination_per_s,
            self.later_phrase_step,
            self.accent_phrase_reset,
            self.final_lowering,
            self.question_rise,
            self.question_rise_s,
        ];
        for (bound, value) in NONLINGUISTIC_BOUNDS.iter().zip(values) {
            bound.check(value)?;
        }
        Ok(())
    }

    /// The non-linguistic input of a sentence of the given shape.
    pub fn curve(&self, shape: &SentenceShape) -> Result<NonLinguisticInput> {
        self.validate()?;
        let mut values = vec![0.0; shape.n_frames];
        let last_bg = shape.breath_groups.len().saturating_sub(1);
        let downtrend = Downtrend::new(shape);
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
            let (steps, since) = downtrend.at(bg_index, t);
            let mut n = self.phrase_start
                - self.later_phrase_step * steps as f64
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

/// Where the downtrend of a sentence restarts (see the module docs): per breath group, its
/// step count and the times (seconds) at which its declination restarts.
struct Downtrend {
    steps: Vec<usize>,
    anchors: Vec<Vec<f64>>,
}

impl Downtrend {
    fn new(shape: &SentenceShape) -> Downtrend {
        let mut steps = Vec::with_capacity(shape.breath_groups.len());
        let mut anchors = Vec::with_capacity(shape.breath_groups.len());
        let mut count_start = f64::NEG_INFINITY;
        let mut count = 0;
        for bg in &shape.breath_groups {
            if bg.span.start_s - count_start >= MAX_DOWNTREND_S {
                count_start = bg.span.start_s;
                count = 0;
            } else {
                count += 1;
            }
            steps.push(count);
            let mut restarts = vec![bg.span.start_s];
            for ap in bg.accent_phrases.iter().skip(1) {
                if restarts
                    .last()
                    .is_some_and(|&r| ap.start_s - r >= MAX_DOWNTREND_S)
                {
                    restarts.push(ap.start_s);
                }
            }
            anchors.push(restarts);
        }
        Downtrend { steps, anchors }
    }

    /// The step count of breath group `bg` and the declination time (seconds, at most
    /// [`MAX_DOWNTREND_S`]) at time `t`.
    fn at(&self, bg: usize, t: f64) -> (usize, f64) {
        let restarts = &self.anchors[bg];
        let anchor = restarts
            .iter()
            .rev()
            .find(|&&a| a <= t)
            .or(restarts.first())
            .copied()
            .unwrap_or(t);
        (self.steps[bg], (t - anchor).clamp(0.0, MAX_DOWNTREND_S))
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
    use crate::F0Error;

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
            Err(F0Error::OutOfRange {
                field: "phrase_start",
                ..
            })
        ));
    }

    #[test]
    fn every_field_has_a_bound_that_names_it() {
        type Setter = fn(&mut NonLinguisticParams, f64);
        let setters: [Setter; 7] = [
            |p, v| p.phrase_start = v,
            |p, v| p.declination_per_s = v,
            |p, v| p.later_phrase_step = v,
            |p, v| p.accent_phrase_reset = v,
            |p, v| p.final_lowering = v,
            |p, v| p.question_rise = v,
            |p, v| p.question_rise_s = v,
        ];
        for (bound, set) in NONLINGUISTIC_BOUNDS.iter().zip(setters) {
            for value in [bound.max * 1.01 + 0.01, bound.min - 0.01, f64::INFINITY] {
                let mut p = NonLinguisticParams::default();
                set(&mut p, value);
                let err = p.validate().unwrap_err();
                let text = err.to_string();
                assert!(
                    text.contains(bound.field) && text.contains(&format!("{}", bound.max)),
                    "{text}"
                );
            }
            let mut p = NonLinguisticParams::default();
            set(&mut p, bound.max);
            p.validate().unwrap();
            set(&mut p, bound.min);
            p.validate().unwrap();
        }
        NonLinguisticParams::default().validate().unwrap();
    }

    /// One breath group of `aps` accent phrases of `ap_s` seconds each (no commas at all).
    fn unpunctuated(aps: usize, ap_s: f64) -> SentenceShape {
        let spans: Vec<Span> = (0..aps)
            .map(|i| Span {
                start_s: 0.1 + i as f64 * ap_s,
                end_s: 0.1 + (i + 1) as f64 * ap_s,
            })
            .collect();
        let end = spans.last().map_or(0.1, |s| s.end_s);
        SentenceShape {
            breath_groups: vec![BreathGroupShape {
                span: Span {
                    start_s: 0.1,
                    end_s: end,
                },
                accent_phrases: spans,
            }],
            question: false,
            final_mora: None,
            n_frames: ((end + 0.2) / crate::FRAME_S) as usize,
        }
    }

    fn range(n: &NonLinguisticInput) -> (f64, f64) {
        n.values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            })
    }

    #[test]
    fn the_downtrend_is_bounded_at_any_length() {
        let p = NonLinguisticParams::default();
        // About 35 s without a comma, and one 60 s accent phrase (a long number at a quarter
        // of the speed): n never falls further than MAX_DOWNTREND_S of declination.
        for shape in [unpunctuated(50, 0.7), unpunctuated(1, 60.0)] {
            let n = p.curve(&shape).unwrap();
            let (lo, hi) = range(&n);
            let floor =
                p.phrase_start - p.declination_per_s * MAX_DOWNTREND_S - p.final_lowering - 1e-9;
            assert!(lo >= floor, "n falls to {lo}, floor {floor}");
            assert!(hi <= p.phrase_start + p.accent_phrase_reset + 1e-9);
        }
        // The restart comes at an accent-phrase boundary: n jumps up there.
        let shape = unpunctuated(50, 0.7);
        let n = p.curve(&shape).unwrap();
        let restart = shape.breath_groups[0]
            .accent_phrases
            .iter()
            .find(|ap| ap.start_s - 0.1 >= MAX_DOWNTREND_S)
            .unwrap()
            .start_s;
        let k = (restart / crate::FRAME_S).ceil() as usize;
        assert!(n.values[k] - n.values[k - 1] > 0.5 * p.declination_per_s * MAX_DOWNTREND_S);
    }

    #[test]
    fn many_breath_groups_do_not_step_down_forever() {
        let p = NonLinguisticParams::default();
        let bgs: Vec<BreathGroupShape> = (0..100)
            .map(|i| {
                let span = Span {
                    start_s: 0.1 + i as f64 * 0.5,
                    end_s: 0.4 + i as f64 * 0.5,
                };
                BreathGroupShape {
                    span,
                    accent_phrases: vec![span],
                }
            })
            .collect();
        let shape = SentenceShape {
            n_frames: (50.1 / crate::FRAME_S) as usize,
            breath_groups: bgs,
            question: false,
            final_mora: None,
        };
        let (lo, _) = range(&p.curve(&shape).unwrap());
        // At most 10 steps (one per 0.5 s within MAX_DOWNTREND_S); each group declines until
        // the next one starts, 0.5 s later.
        let steps = MAX_DOWNTREND_S / 0.5;
        let floor = p.phrase_start
            - p.later_phrase_step * steps
            - p.declination_per_s * 0.5
            - p.final_lowering
            - 1e-9;
        assert!(lo >= floor, "n falls to {lo}, floor {floor}");
    }

    #[test]
    fn ordinary_sentences_are_unchanged_by_the_bound() {
        // The shape of the other tests (2 s, two breath groups): declination as written.
        let p = NonLinguisticParams {
            accent_phrase_reset: 0.0,
            final_lowering: 0.0,
            ..Default::default()
        };
        let n = p.curve(&shape(false)).unwrap();
        let t = 1.9;
        let expect = p.phrase_start - p.later_phrase_step - p.declination_per_s * (t - 1.2);
        assert!((at(&n, t) - expect).abs() < 1e-9);
    }
}
