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

use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::{
    Bound, Contour, F0Error, LinguisticInput, NonLinguisticInput, Result, SpeakerParams,
    frame_time_s,
};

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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Span {
    /// Start, in seconds.
    pub start_s: f64,
    /// End, in seconds.
    pub end_s: f64,
}

/// One breath group of a sentence, with its accent phrases, in seconds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BreathGroupShape {
    /// From its first mora's start to its last mora's end.
    pub span: Span,
    /// Its accent phrases in order.
    pub accent_phrases: Vec<Span>,
}

/// One accent phrase as the phrase rules ([`PhraseRules`]) see it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AccentPhraseShape {
    /// Its moras: indices into the sentence's [`LinguisticInput::moras`].
    pub moras: Range<usize>,
    /// Accent type: 0 = flat (heiban), n = the pitch falls after the n-th mora.
    pub accent: usize,
    /// Index of its breath group in [`SentenceShape::breath_groups`].
    pub breath_group: usize,
    /// True when its last word is a particle (助詞).
    pub ends_with_particle: bool,
}

/// The sounds of one mora, as the phrase rules see them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct MoraSound {
    /// Its vowel is close (i, u): such vowels are said higher.
    pub close_vowel: bool,
    /// It starts with a voiceless consonant (k, s, t, h, p, ...): F0 starts high after one.
    pub voiceless_onset: bool,
    /// It starts with a voiced consonant (g, z, d, b, m, n, r, w, y, ...): F0 dips into one.
    pub voiced_onset: bool,
    /// It is the moraic nasal (N) or the first half of a geminate (cl).
    pub special: bool,
}

/// What a style needs to know of a sentence: where its parts are in time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SentenceShape {
    /// Breath groups in order.
    pub breath_groups: Vec<BreathGroupShape>,
    /// The accent phrases of all breath groups in order, with what the phrase rules read of
    /// them; may be empty (then the phrase rules change nothing).
    pub phrases: Vec<AccentPhraseShape>,
    /// The sounds of every mora of the sentence's linguistic input, in order; may be empty
    /// (then the sound features are 0).
    pub mora_sounds: Vec<MoraSound>,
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
    /// The accent-phrase rules (all zero, the default, changes nothing; a style file without
    /// a `[phrases]` section has them so).
    #[serde(skip_serializing_if = "PhraseRules::is_neutral")]
    pub phrases: PhraseRules,
}

impl Style {
    /// Checks every part.
    pub fn validate(&self) -> Result<()> {
        self.speaker.validate()?;
        self.nonlinguistic.validate()?;
        self.phrases.validate()
    }

    /// The F0 contour this style gives a sentence of the given linguistic input and shape
    /// (`shape.n_frames` frames), and the non-linguistic input it used (log-Hz per frame:
    /// the rules' curve plus the phrase levels).
    pub fn contour(
        &self,
        linguistic: &LinguisticInput,
        shape: &SentenceShape,
    ) -> Result<(Contour, NonLinguisticInput)> {
        self.validate()?;
        let mut n = self.nonlinguistic.curve(shape)?;
        if self.phrases.is_neutral() {
            let contour = crate::generate(&self.speaker, linguistic, &n, shape.n_frames)?;
            return Ok((contour, n));
        }
        let features = mora_features(linguistic, shape)?;
        self.phrases
            .add_levels_of(linguistic, &features, &mut n.values);
        let forces = self.phrases.forces_of(&self.speaker, linguistic, &features);
        let contour =
            crate::generate_with_forces(&self.speaker, linguistic, &forces, &n, shape.n_frames)?;
        Ok((contour, n))
    }
}

/// Number of features the phrase rules weigh ([`PHRASE_FEATURES`]).
pub const N_PHRASE_FEATURES: usize = 23;

/// The features of a mora the phrase rules weigh, in the order of
/// [`PhraseCoefficients::to_array`]: eleven of its accent phrase (the same for every mora of
/// the phrase), six of the mora's place in it, four of its sounds ([`MoraSound`]) and two
/// more of its place (added later, so kept last). All are 0 or 1 except `length`,
/// `later_in_group` and `high_run`:
///
/// - `sentence_initial`: the phrase is the sentence's first;
/// - `after_pause`: the first phrase of a later breath group (after a pause);
/// - `after_accented`: the phrase before it, in the same breath group, has an accent nucleus
///   (downstep);
/// - `accented`: the phrase has an accent nucleus (type > 0);
/// - `head_high`: accent type 1 (the first mora is the only high one);
/// - `length`: `(moras - 4) / 4` of the phrase, clamped to -0.75..1.5;
/// - `later_in_group`: the phrase's index in its breath group over 4, at most 1;
/// - `before_pause`: the last phrase of a breath group that is not the sentence's last;
/// - `sentence_final`: the last phrase of a statement;
/// - `question_final`: the last phrase of a question;
/// - `particle_final`: the phrase's last word is a particle (助詞);
/// - `nucleus`: the mora is the accent nucleus (the last high mora before the fall);
/// - `after_nucleus`: the first mora after the nucleus (where the pitch falls);
/// - `first_high`: the phrase's first high mora;
/// - `high_run`: a high mora's place among the phrase's high moras over 4 (0 for the first),
///   at most 1: how far into a plateau it is;
/// - `initial_low`: the phrase's first mora, low;
/// - `final_mora`: the phrase's last mora;
/// - `close_vowel`, `voiceless_onset`, `voiced_onset`, `special_mora`: the mora's
///   [`MoraSound`];
/// - `post_accent`: a low mora after the phrase's accent nucleus (every one, where
///   `after_nucleus` is only the first): the moras the pitch falls to and stays low on;
/// - `group_final`: the last mora of its breath group (before a pause or the sentence's end),
///   where a speaker's pitch falls furthest.
pub const PHRASE_FEATURES: [&str; N_PHRASE_FEATURES] = [
    "sentence_initial",
    "after_pause",
    "after_accented",
    "accented",
    "head_high",
    "length",
    "later_in_group",
    "before_pause",
    "sentence_final",
    "question_final",
    "particle_final",
    "nucleus",
    "after_nucleus",
    "first_high",
    "high_run",
    "initial_low",
    "final_mora",
    "close_vowel",
    "voiceless_onset",
    "voiced_onset",
    "special_mora",
    "post_accent",
    "group_final",
];

/// The feature vector (see [`PHRASE_FEATURES`]) of every mora of `linguistic`; zeros for a
/// mora outside every phrase of `shape`.
pub fn mora_features(
    linguistic: &LinguisticInput,
    shape: &SentenceShape,
) -> Result<Vec<[f64; N_PHRASE_FEATURES]>> {
    let n_moras = linguistic.moras.len();
    let mut out = vec![[0.0; N_PHRASE_FEATURES]; n_moras];
    let phrases = &shape.phrases;
    let last_bg = phrases.last().map_or(0, |p| p.breath_group);
    let flag = |b: bool| if b { 1.0 } else { 0.0 };
    let mut index_in_group = 0usize;
    for (j, p) in phrases.iter().enumerate() {
        let moras = check_range(&p.moras, n_moras)?;
        let prev = j.checked_sub(1).map(|i| &phrases[i]);
        let next = phrases.get(j + 1);
        let group_start = prev.is_none_or(|q| q.breath_group != p.breath_group);
        if group_start {
            index_in_group = 0;
        } else {
            index_in_group += 1;
        }
        let group_end = next.is_none_or(|q| q.breath_group != p.breath_group);
        let last = next.is_none();
        let phrase = [
            flag(j == 0),
            flag(j > 0 && group_start),
            flag(!group_start && prev.is_some_and(|q| q.accent > 0)),
            flag(p.accent > 0),
            flag(p.accent == 1),
            ((moras.len() as f64 - 4.0) / 4.0).clamp(-0.75, 1.5),
            (index_in_group as f64 / 4.0).min(1.0),
            flag(group_end && p.breath_group != last_bg),
            flag(last && !shape.question),
            flag(last && shape.question),
            flag(p.ends_with_particle),
        ];
        let nucleus = (p.accent > 0).then(|| moras.start + p.accent - 1);
        let mut highs = 0usize;
        for i in moras.clone() {
            let high = linguistic.moras[i].tone == crate::Tone::High;
            let f = &mut out[i];
            f[..phrase.len()].copy_from_slice(&phrase);
            f[11] = flag(nucleus == Some(i));
            f[12] = flag(nucleus.is_some_and(|n| i == n + 1));
            f[13] = flag(high && highs == 0);
            f[14] = if high {
                (highs as f64 / 4.0).min(1.0)
            } else {
                0.0
            };
            f[15] = flag(i == moras.start && !high);
            f[16] = flag(i + 1 == moras.end);
            if let Some(sound) = shape.mora_sounds.get(i) {
                f[17] = flag(sound.close_vowel);
                f[18] = flag(sound.voiceless_onset);
                f[19] = flag(sound.voiced_onset);
                f[20] = flag(sound.special);
            }
            f[21] = flag(!high && nucleus.is_some_and(|n| i > n));
            f[22] = flag(group_end && i + 1 == moras.end);
            if high {
                highs += 1;
            }
        }
    }
    Ok(out)
}

/// One coefficient per feature (see [`PHRASE_FEATURES`] for what each is). The effect on a
/// mora is the sum of the coefficients of its features, each times the feature's value.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[allow(missing_docs)]
pub struct PhraseCoefficients {
    pub sentence_initial: f64,
    pub after_pause: f64,
    pub after_accented: f64,
    pub accented: f64,
    pub head_high: f64,
    pub length: f64,
    pub later_in_group: f64,
    pub before_pause: f64,
    pub sentence_final: f64,
    pub question_final: f64,
    pub particle_final: f64,
    pub nucleus: f64,
    pub after_nucleus: f64,
    pub first_high: f64,
    pub high_run: f64,
    pub initial_low: f64,
    pub final_mora: f64,
    pub close_vowel: f64,
    pub voiceless_onset: f64,
    pub voiced_onset: f64,
    pub special_mora: f64,
    pub post_accent: f64,
    pub group_final: f64,
}

impl PhraseCoefficients {
    /// The coefficients in the order of [`PHRASE_FEATURES`].
    pub fn to_array(&self) -> [f64; N_PHRASE_FEATURES] {
        [
            self.sentence_initial,
            self.after_pause,
            self.after_accented,
            self.accented,
            self.head_high,
            self.length,
            self.later_in_group,
            self.before_pause,
            self.sentence_final,
            self.question_final,
            self.particle_final,
            self.nucleus,
            self.after_nucleus,
            self.first_high,
            self.high_run,
            self.initial_low,
            self.final_mora,
            self.close_vowel,
            self.voiceless_onset,
            self.voiced_onset,
            self.special_mora,
            self.post_accent,
            self.group_final,
        ]
    }

    /// The coefficients from an array in the order of [`PHRASE_FEATURES`].
    pub fn from_array(v: [f64; N_PHRASE_FEATURES]) -> Self {
        Self {
            sentence_initial: v[0],
            after_pause: v[1],
            after_accented: v[2],
            accented: v[3],
            head_high: v[4],
            length: v[5],
            later_in_group: v[6],
            before_pause: v[7],
            sentence_final: v[8],
            question_final: v[9],
            particle_final: v[10],
            nucleus: v[11],
            after_nucleus: v[12],
            first_high: v[13],
            high_run: v[14],
            initial_low: v[15],
            final_mora: v[16],
            close_vowel: v[17],
            voiceless_onset: v[18],
            voiced_onset: v[19],
            special_mora: v[20],
            post_accent: v[21],
            group_final: v[22],
        }
    }

    /// The weighted sum for one mora's features.
    pub fn apply(&self, features: &[f64; N_PHRASE_FEATURES]) -> f64 {
        self.to_array()
            .iter()
            .zip(features)
            .map(|(c, f)| c * f)
            .sum()
    }

    fn check(&self, table: &'static str, limit: f64) -> Result<()> {
        for (name, value) in PHRASE_FEATURES.iter().zip(self.to_array()) {
            if !(value.is_finite() && value.abs() <= limit) {
                return Err(F0Error::PhraseRule {
                    table,
                    feature: name,
                    value,
                    limit,
                });
            }
        }
        Ok(())
    }
}

/// Largest magnitude of a gain coefficient of [`PhraseRules`] (dimensionless).
pub const PHRASE_GAIN_LIMIT: f64 = 3.0;
/// Largest magnitude of a level coefficient of [`PhraseRules`], log-Hz.
pub const PHRASE_LEVEL_LIMIT: f64 = 1.5;
/// The range a mora's force gain is clamped to (dimensionless).
pub const MORA_GAIN_RANGE: (f64, f64) = (0.0, 4.0);
/// Largest magnitude of a force coefficient of [`PhraseRules`], log-Hz.
pub const PHRASE_FORCE_LIMIT: f64 = 3.0;
/// Largest magnitude of one mora's force under the phrase rules, log-Hz (a factor of about
/// 400 in F0, beyond any voice).
pub const MAX_MORA_FORCE: f64 = 6.0;

/// The accent-phrase rules of a style: how the features of a mora's accent phrase and of its
/// place in it (see [`PHRASE_FEATURES`]) change its rise and fall forces and its level. The style TOML's `[phrases]` section:
///
/// ```toml
/// [phrases.rise_gain]   # relative change of A_H on the phrase's High moras
/// after_accented = -0.2 # downstep: 20 % less rise after an accented phrase
/// [phrases.fall_gain]   # relative change of A_L on its Low moras
/// sentence_final = 0.3
/// [phrases.fall_force]  # log-Hz added to the fall force on its Low moras
/// after_nucleus = 0.4
/// [phrases.level]       # log-Hz added to n(t) over the phrase
/// sentence_initial = 0.05
/// ```
///
/// A High mora with features `f` (its phrase's and its own, see [`mora_features`]) is driven
/// with `A_H * (1 + rise_gain . f) + rise_force . f`, a Low one with
/// `A_L * (1 + fall_gain . f) + fall_force . f` (each gain factor clamped to
/// [`MORA_GAIN_RANGE`], the force to +-[`MAX_MORA_FORCE`]: a negative force drives the
/// mora's channel the other way, see [`crate::generate_with_forces`]), and `n(t)` gains
/// `level . f` over the mora. Features not named are 0; all zero (the default) is the plain
/// model.
/// `omokage learn` writes the forces (an additive force still acts when the speaker's own
/// `A_L` is 0, as the fit often finds it); the relative gains are for styles written by hand.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhraseRules {
    /// Relative change of the rise force `A_H` on the phrase's High moras (dimensionless,
    /// each coefficient within +-[`PHRASE_GAIN_LIMIT`]).
    pub rise_gain: PhraseCoefficients,
    /// Relative change of the fall force `A_L` on the phrase's Low moras (dimensionless,
    /// within +-[`PHRASE_GAIN_LIMIT`]).
    pub fall_gain: PhraseCoefficients,
    /// Added to the rise force on the phrase's High moras, log-Hz (within
    /// +-[`PHRASE_FORCE_LIMIT`]).
    pub rise_force: PhraseCoefficients,
    /// Added to the fall force on the phrase's Low moras, log-Hz (within
    /// +-[`PHRASE_FORCE_LIMIT`]).
    pub fall_force: PhraseCoefficients,
    /// Added to `n(t)` over the phrase, log-Hz (within +-[`PHRASE_LEVEL_LIMIT`]).
    pub level: PhraseCoefficients,
}

impl PhraseRules {
    /// True when every coefficient is 0 (the rules change nothing).
    pub fn is_neutral(&self) -> bool {
        *self == Self::default()
    }

    /// Checks every coefficient against its limit; the error names the table and feature.
    pub fn validate(&self) -> Result<()> {
        self.rise_gain.check("rise_gain", PHRASE_GAIN_LIMIT)?;
        self.fall_gain.check("fall_gain", PHRASE_GAIN_LIMIT)?;
        self.rise_force.check("rise_force", PHRASE_FORCE_LIMIT)?;
        self.fall_force.check("fall_force", PHRASE_FORCE_LIMIT)?;
        self.level.check("level", PHRASE_LEVEL_LIMIT)
    }

    /// The force of every mora of `linguistic` under `speaker`'s `A_H` and `A_L`, log-Hz
    /// (the rise force for a High mora, the fall force for a Low one, clamped to
    /// +-[`MAX_MORA_FORCE`]; the fit that learns the forces solves them without a sign
    /// constraint, so a negative one is kept as fitted); the speaker's own for moras outside
    /// every phrase of `shape`.
    pub fn forces(
        &self,
        speaker: &SpeakerParams,
        linguistic: &LinguisticInput,
        shape: &SentenceShape,
    ) -> Result<Vec<f64>> {
        Ok(self.forces_of(speaker, linguistic, &mora_features(linguistic, shape)?))
    }

    /// [`PhraseRules::forces`] from the moras' features (one per mora).
    fn forces_of(
        &self,
        speaker: &SpeakerParams,
        linguistic: &LinguisticInput,
        features: &[[f64; N_PHRASE_FEATURES]],
    ) -> Vec<f64> {
        linguistic
            .moras
            .iter()
            .zip(features)
            .map(|(m, f)| {
                let (amplitude, gain, force) = match m.tone {
                    crate::Tone::High => (speaker.rise_force, &self.rise_gain, &self.rise_force),
                    crate::Tone::Low => (speaker.fall_force, &self.fall_gain, &self.fall_force),
                };
                let factor = (1.0 + gain.apply(f)).clamp(MORA_GAIN_RANGE.0, MORA_GAIN_RANGE.1);
                (amplitude * factor + force.apply(f)).clamp(-MAX_MORA_FORCE, MAX_MORA_FORCE)
            })
            .collect()
    }

    /// Adds the levels to `n` (log-Hz per frame): each mora's over its interval.
    pub fn add_levels(
        &self,
        linguistic: &LinguisticInput,
        shape: &SentenceShape,
        n: &mut [f64],
    ) -> Result<()> {
        if self.level == PhraseCoefficients::default() {
            return Ok(());
        }
        self.add_levels_of(linguistic, &mora_features(linguistic, shape)?, n);
        Ok(())
    }

    /// [`PhraseRules::add_levels`] from the moras' features (one per mora).
    fn add_levels_of(
        &self,
        linguistic: &LinguisticInput,
        features: &[[f64; N_PHRASE_FEATURES]],
        n: &mut [f64],
    ) {
        for (m, f) in linguistic.moras.iter().zip(features) {
            add_over(m.start_s, m.end_s, self.level.apply(f), n);
        }
    }
}

/// Adds `v` (log-Hz) to `n` on the frames whose instants lie in `[a, b)` seconds.
pub fn add_over(a: f64, b: f64, v: f64, n: &mut [f64]) {
    if v == 0.0 || b <= a {
        return;
    }
    let first = (a / crate::FRAME_S).ceil().max(0.0) as usize;
    for (k, x) in n.iter_mut().enumerate().skip(first) {
        let t = frame_time_s(k);
        if t >= b {
            break;
        }
        if t >= a {
            *x += v;
        }
    }
}

fn check_range(r: &Range<usize>, n_moras: usize) -> Result<Range<usize>> {
    if r.start > r.end || r.end > n_moras {
        return Err(F0Error::PhraseMoras {
            start: r.start,
            end: r.end,
            moras: n_moras,
        });
    }
    Ok(r.clone())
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
            phrases: Vec::new(),
            mora_sounds: Vec::new(),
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
            phrases: Vec::new(),
            mora_sounds: Vec::new(),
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
            phrases: Vec::new(),
            mora_sounds: Vec::new(),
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

    /// Two breath groups: 「あかい (flat, 3 moras) かさを (accent 1, 3 moras)」, pause,
    /// 「かう (accent 0, 2 moras)」. Moras 0.1 s each from 0.1 s; the pause 0.2 s.
    fn phrased(question: bool) -> (LinguisticInput, SentenceShape) {
        use crate::{Mora, Tone::*};
        let tones = [Low, High, High, High, Low, Low, Low, High];
        let mut moras = Vec::new();
        let mut t = 0.1;
        for (i, tone) in tones.into_iter().enumerate() {
            if i == 6 {
                t += 0.2;
            }
            moras.push(Mora {
                start_s: t,
                end_s: t + 0.1,
                tone,
            });
            t += 0.1;
        }
        let span = |a: usize, b: usize| Span {
            start_s: moras[a].start_s,
            end_s: moras[b - 1].end_s,
        };
        let shape = SentenceShape {
            breath_groups: vec![
                BreathGroupShape {
                    span: span(0, 6),
                    accent_phrases: vec![span(0, 3), span(3, 6)],
                },
                BreathGroupShape {
                    span: span(6, 8),
                    accent_phrases: vec![span(6, 8)],
                },
            ],
            phrases: vec![
                AccentPhraseShape {
                    moras: 0..3,
                    accent: 0,
                    breath_group: 0,
                    ends_with_particle: false,
                },
                AccentPhraseShape {
                    moras: 3..6,
                    accent: 1,
                    breath_group: 0,
                    ends_with_particle: true,
                },
                AccentPhraseShape {
                    moras: 6..8,
                    accent: 0,
                    breath_group: 1,
                    ends_with_particle: false,
                },
            ],
            mora_sounds: vec![
                MoraSound::default(),
                MoraSound {
                    voiceless_onset: true,
                    ..Default::default()
                },
                MoraSound {
                    close_vowel: true,
                    voiced_onset: true,
                    ..Default::default()
                },
                MoraSound::default(),
                MoraSound::default(),
                MoraSound::default(),
                MoraSound::default(),
                MoraSound {
                    special: true,
                    ..Default::default()
                },
            ],
            question,
            final_mora: Some(span(7, 8)),
            n_frames: 260,
        };
        (LinguisticInput::new(moras).unwrap(), shape)
    }

    fn feature(name: &str) -> usize {
        PHRASE_FEATURES.iter().position(|f| *f == name).unwrap()
    }

    #[test]
    fn mora_features_read_the_phrases_and_the_moras() {
        let (ling, shape) = phrased(false);
        let f = mora_features(&ling, &shape).unwrap();
        let on = |name: &str| -> Vec<usize> {
            (0..f.len())
                .filter(|&i| f[i][feature(name)] != 0.0)
                .collect()
        };
        assert_eq!(on("sentence_initial"), vec![0, 1, 2]);
        assert_eq!(on("after_pause"), vec![6, 7]);
        assert_eq!(on("after_accented"), Vec::<usize>::new());
        assert_eq!(on("accented"), vec![3, 4, 5]);
        assert_eq!(on("head_high"), vec![3, 4, 5]);
        assert_eq!(on("before_pause"), vec![3, 4, 5]);
        assert_eq!(on("sentence_final"), vec![6, 7]);
        assert_eq!(on("question_final"), Vec::<usize>::new());
        assert_eq!(on("particle_final"), vec![3, 4, 5]);
        assert_eq!(on("nucleus"), vec![3]);
        assert_eq!(on("after_nucleus"), vec![4]);
        assert_eq!(on("first_high"), vec![1, 3, 7]);
        assert_eq!(on("high_run"), vec![2]);
        assert!((f[2][feature("high_run")] - 0.25).abs() < 1e-12);
        assert_eq!(on("initial_low"), vec![0, 6]);
        assert_eq!(on("final_mora"), vec![2, 5, 7]);
        assert_eq!(on("later_in_group"), vec![3, 4, 5]);
        assert!((f[0][feature("length")] + 0.25).abs() < 1e-12);
        assert_eq!(on("close_vowel"), vec![2]);
        assert_eq!(on("voiceless_onset"), vec![1]);
        assert_eq!(on("voiced_onset"), vec![2]);
        assert_eq!(on("special_mora"), vec![7]);
        assert_eq!(on("post_accent"), vec![4, 5]);
        assert_eq!(on("group_final"), vec![5, 7]);
        let (ling, q) = phrased(true);
        let f = mora_features(&ling, &q).unwrap();
        assert_eq!(f[7][feature("question_final")], 1.0);
        assert_eq!(f[7][feature("sentence_final")], 0.0);
    }

    #[test]
    fn phrase_rules_set_the_forces_and_levels_of_their_moras() {
        let (ling, shape) = phrased(false);
        let rules = PhraseRules {
            rise_gain: PhraseCoefficients {
                nucleus: 0.5,
                ..Default::default()
            },
            fall_gain: PhraseCoefficients {
                after_pause: -0.4,
                ..Default::default()
            },
            level: PhraseCoefficients {
                sentence_initial: 0.1,
                ..Default::default()
            },
            ..Default::default()
        };
        rules.validate().unwrap();
        let speaker = Style::default().speaker;
        let g = rules.forces(&speaker, &ling, &shape).unwrap();
        // the gains 1.5 (the nucleus) and 0.6 (a Low mora after the pause) times the speaker's
        // force of each mora's tone
        let gains = [1.0, 1.0, 1.0, 1.5, 1.0, 1.0, 0.6, 1.0];
        for (k, ((g, m), gain)) in g.iter().zip(&ling.moras).zip(gains).enumerate() {
            let w = gain
                * match m.tone {
                    crate::Tone::High => speaker.rise_force,
                    crate::Tone::Low => speaker.fall_force,
                };
            assert!((g - w).abs() < 1e-12, "mora {k}: {g} against {w}");
        }
        let mut n = vec![0.0; shape.n_frames];
        rules.add_levels(&ling, &shape, &mut n).unwrap();
        // Frames at 0.1 s..0.4 s (the first phrase) are raised by 0.1, none else.
        for (k, v) in n.iter().enumerate() {
            let t = frame_time_s(k);
            let want = if (0.1 - 1e-9..0.4 - 1e-9).contains(&t) {
                0.1
            } else {
                0.0
            };
            assert!((v - want).abs() < 1e-12, "frame {k}: {v}");
        }
        // A style with the rules: its contour is the model's with those gains and levels.
        let style = Style {
            phrases: rules,
            ..Style::default()
        };
        let (contour, used) = style.contour(&ling, &shape).unwrap();
        let plain = style.nonlinguistic.curve(&shape).unwrap();
        for ((u, p), x) in used.values.iter().zip(&plain.values).zip(&n) {
            assert!((u - p - x).abs() < 1e-12);
        }
        let want =
            crate::generate_with_forces(&style.speaker, &ling, &g, &used, shape.n_frames).unwrap();
        assert_eq!(contour, want);
        // An additive force acts where the speaker's own is 0.
        let mut silent = style;
        silent.speaker.fall_force = 0.0;
        silent.phrases.fall_force.after_pause = 0.3;
        let f = silent
            .phrases
            .forces(&silent.speaker, &ling, &shape)
            .unwrap();
        assert!((f[6] - 0.3).abs() < 1e-12 && f[0] == 0.0, "{f:?}");
        // ... and a negative one is kept: the fit solves the forces without a sign.
        silent.phrases.fall_force.after_pause = -0.3;
        let f = silent
            .phrases
            .forces(&silent.speaker, &ling, &shape)
            .unwrap();
        assert!((f[6] + 0.3).abs() < 1e-12, "{f:?}");
        // Neutral rules: exactly the plain model.
        let neutral = Style::default();
        let (c, _) = neutral.contour(&ling, &shape).unwrap();
        let n0 = neutral.nonlinguistic.curve(&shape).unwrap();
        assert_eq!(
            c,
            crate::generate(&neutral.speaker, &ling, &n0, shape.n_frames).unwrap()
        );
    }

    #[test]
    fn phrase_rules_are_checked() {
        let too_big = PhraseRules {
            level: PhraseCoefficients {
                nucleus: 2.0,
                ..Default::default()
            },
            ..Default::default()
        };
        let e = too_big.validate().unwrap_err().to_string();
        assert!(e.contains("level.nucleus") && e.contains("1.5"), "{e}");
        let nan = PhraseRules {
            rise_gain: PhraseCoefficients {
                length: f64::NAN,
                ..Default::default()
            },
            ..Default::default()
        };
        assert!(nan.validate().is_err());
        // A phrase that names moras the sentence does not have is an error, not a panic.
        let (ling, mut shape) = phrased(false);
        shape.phrases[2].moras = 6..9;
        assert!(matches!(
            mora_features(&ling, &shape),
            Err(F0Error::PhraseMoras { end: 9, .. })
        ));
        // Gains below zero are clamped to it.
        let (ling, shape) = phrased(false);
        let rules = PhraseRules {
            fall_gain: PhraseCoefficients {
                sentence_final: -3.0,
                ..Default::default()
            },
            ..Default::default()
        };
        let g = rules
            .forces(&Style::default().speaker, &ling, &shape)
            .unwrap();
        assert_eq!(g[6], 0.0);
        let too_big = PhraseRules {
            fall_force: PhraseCoefficients {
                nucleus: 3.5,
                ..Default::default()
            },
            ..Default::default()
        };
        let e = too_big.validate().unwrap_err().to_string();
        assert!(e.contains("fall_force.nucleus") && e.contains("3"), "{e}");
    }
}
