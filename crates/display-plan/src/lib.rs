//! The display plan (paper §4.4): from the phoneme times the synthesizer fixes *before* any
//! audio is made, a time-stamped plan of mouth-shape weights, blinks, head motion and gaze, sampled
//! at any frame rate and exported as JSON (with ARKit face-unit names) or as a Rhubarb Lip
//! Sync style TSV.
//!
//! # Model
//!
//! Coarticulation is dominance-function blending (Cohen and Massaro 1993) with a flat core for
//! held segments. Each phoneme has a target `T` (shape weights summing to at most 1) and a
//! dominance `D(t) = alpha * exp(-d(t) / tau)`, `d` the distance from `t` to the segment's
//! core `[c - rho h, c + rho h]` (`c` its led centre, `h` half its duration). The weights are
//! `sum D T / sum D` (log domain), a convex blend: each in `[0, 1]`, summing to at most 1.
//!
//! | class | target | alpha | tau | rho |
//! | --- | --- | --- | --- | --- |
//! | vowel a i u e o | its shape 1 | 1 | 40 ms | 0 |
//! | devoiced A I U E O | its shape [`PlanConfig::devoiced_strength`] (0.4) | 0.5 | 40 ms | 0 |
//! | m b p my by py; N before them; cl before them | m 1 | 5 | 12 ms | 1 (cl: 1) |
//! | f v (N before them) | f 1 | 3 | 15 ms | 0.8 |
//! | w / y | w 1 / y 1 | 2 | 20 ms | 0.5 |
//! | N before t d n r s z ts sh ch j w y cl | N 1 | 1.5 | 25 ms | 0.5 |
//! | N before k g h, vowels, pauses, the end | N 1 | 0.8 | 25 ms | 0.5 |
//! | t d n r s z ts ty dy | N 0.5 | 0.5 | 25 ms | 0.5 |
//! | sh ch j zy ny hy ry | y 0.4 + N 0.3 | 0.6 | 25 ms | 0.5 |
//! | ky gy | y 0.4 | 0.4 | 25 ms | 0.5 |
//! | k g h | rest | 0.25 | 25 ms | 0.5 |
//! | kw gw | w 0.6 | 1 | 20 ms | 0.5 |
//! | sil pau, gaps, before / after the plan | rest | 1 | 40 ms | 0.8 |
//!
//! `cl` takes the target and dominance of the next consonant with `rho = 1` (held; before
//! p/b/m the lips stay closed through cl + p); before a vowel, a pause or the end it holds the
//! previous phoneme. Long vowels are repeated vowel phonemes with the same target, so the
//! shape holds. Rest is `1 - sum`.
//!
//! # Anticipation
//!
//! The mouth leads the sound: every segment is moved [`PlanConfig::anticipation_s`] (default
//! 40 ms) earlier, so each shape peaks that much before its acoustic centre and a lip closure
//! is centred that much before the acoustic closure's midpoint. Sample the plan on the audio's
//! clock (`t = 0` is the first audio sample); the lead is already inside. Consequence: with
//! ~100 ms vowels between bilabials, at a vowel's *acoustic* centre the lips are already
//! closing for the next m (m ~0.85); the intended shape dominates at `centre - anticipation_s`.
//! Checks of rendered frames should sample there (or build the plan with `anticipation_s = 0`).
//!
//! All of it is pure: no I/O; the exports return strings.

mod coart;
mod life;
mod shape;

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

pub use life::{Gaze, HeadPose};
pub use shape::{ARKIT_UNITS, BLINK_RECIPE, SHAPE_COUNT, Shape, Weights};

use coart::{Class, Dominance, Resolved};

/// One phoneme's time, seconds from the start of the audio (HTS symbols: `sil`, `pau`, `a` ..
/// `o`, devoiced `A` .. `O`, `N`, `cl`, consonants `k`, `sh`, `ky`, ...).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhonemeTiming {
    /// HTS (Open JTalk) phoneme symbol.
    pub symbol: String,
    /// Start, seconds.
    pub start_s: f64,
    /// End, seconds.
    pub end_s: f64,
}

impl PhonemeTiming {
    /// A timing.
    pub fn new(symbol: impl Into<String>, start_s: f64, end_s: f64) -> Self {
        PhonemeTiming {
            symbol: symbol.into(),
            start_s,
            end_s,
        }
    }
}

/// Optional hints from the text's structure.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Hints {
    /// Times (seconds, audio clock) where a small nod starts, e.g. accent-phrase starts.
    pub nod_times_s: Vec<f64>,
}

/// Settings of the plan. `Default` gives the documented defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PlanConfig {
    /// How far the mouth leads the sound, seconds (default 0.040; 0 to 0.2).
    pub anticipation_s: f64,
    /// Target weight of a devoiced vowel's shape (default 0.4; voiced vowels are 1).
    pub devoiced_strength: f64,
    /// Seed of the blinks and head motion.
    pub seed: u64,
    /// Whether to blink.
    pub blinks: bool,
    /// Shortest interval between blinks, seconds (default 2).
    pub blink_min_interval_s: f64,
    /// Longest interval between blinks, seconds (default 6).
    pub blink_max_interval_s: f64,
    /// Duration of one blink, seconds (default 0.15).
    pub blink_duration_s: f64,
    /// Whether the head moves.
    pub head_motion: bool,
    /// Yaw bound, degrees (default 2).
    pub yaw_deg: f64,
    /// Pitch bound including nods, degrees (default 2).
    pub pitch_deg: f64,
    /// Roll bound, degrees (default 1).
    pub roll_deg: f64,
    /// Nod depth, degrees (default 0.8; part of the pitch bound).
    pub nod_deg: f64,
    /// Nod duration, seconds (default 0.5).
    pub nod_duration_s: f64,
    /// How long before a hinted time a nod starts, seconds (default 0.1).
    pub nod_lead_s: f64,
    /// Nod at each sentence start (the first phoneme after a `sil`) besides the hints.
    pub nod_at_sentence_starts: bool,
    /// Whether the eyes make small saccades (jumps of the gaze away from the camera and back,
    /// every 0.5-2 s); without, they hold the camera.
    pub saccades: bool,
    /// Largest horizontal saccade, degrees (default 1.5; vertical ones up to half).
    pub saccade_deg: f64,
}

impl Default for PlanConfig {
    fn default() -> Self {
        PlanConfig {
            anticipation_s: 0.040,
            devoiced_strength: 0.4,
            seed: 0,
            blinks: true,
            blink_min_interval_s: 2.0,
            blink_max_interval_s: 6.0,
            blink_duration_s: 0.15,
            head_motion: true,
            yaw_deg: 2.0,
            pitch_deg: 2.0,
            roll_deg: 1.0,
            nod_deg: 0.8,
            nod_duration_s: 0.5,
            nod_lead_s: 0.1,
            nod_at_sentence_starts: true,
            saccades: true,
            saccade_deg: 1.5,
        }
    }
}

/// Why a plan could not be made or sampled.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// No phonemes.
    #[error("no phonemes to plan")]
    Empty,
    /// A NaN or infinite time.
    #[error("phoneme {index} ({symbol}) has a non-finite time ({start_s} .. {end_s})")]
    NonFinite {
        index: usize,
        symbol: String,
        start_s: f64,
        end_s: f64,
    },
    /// A negative time, an end before the start or a start before the previous end.
    #[error(
        "phoneme {index} ({symbol}) at {start_s} .. {end_s} s is out of order (previous ends at {prev_end_s} s)"
    )]
    NonMonotonic {
        index: usize,
        symbol: String,
        start_s: f64,
        end_s: f64,
        prev_end_s: f64,
    },
    /// Symbols that are not HTS phonemes, each listed once in order of appearance.
    #[error("unknown phoneme symbols: {}", .symbols.join(", "))]
    UnknownSymbols { symbols: Vec<String> },
    /// A frame rate that is not finite or not in (0, 1000].
    #[error("frame rate {0} is not in (0, 1000]")]
    BadFps(f64),
    /// A setting out of range.
    #[error("invalid plan setting: {0}")]
    Config(String),
    /// A hint out of range.
    #[error("invalid hint: {0}")]
    Hint(String),
    /// Serialisation failed.
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
}

/// One sampled frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Time, seconds (audio clock).
    pub t_s: f64,
    /// Mouth-shape and blink weights.
    pub weights: Weights,
    /// Head orientation.
    pub head: HeadPose,
    /// Where the eyes look, relative to the camera.
    pub gaze: Gaze,
}

/// A frame in the JSON export.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameExport {
    /// Time, seconds.
    pub t: f64,
    /// Our shape weights (generic-model shape names, `rest` and `blink` included).
    pub weights: Weights,
    /// ARKit face-unit values (`sum weight x recipe`), all of [`ARKIT_UNITS`].
    pub arkit: BTreeMap<String, f64>,
    /// Head orientation, radians.
    pub head: HeadPose,
    /// Where the eyes look relative to the camera, radians (absent in older exports: 0).
    #[serde(default)]
    pub gaze: Gaze,
}

/// The JSON export: every value rounded to 1e-6 (so it survives a text round trip exactly).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanExport {
    /// Frame rate the frames were sampled at.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fps: Option<f64>,
    /// Length of the plan (the audio), seconds.
    pub duration_s: f64,
    /// The mouth's lead over the sound that is built in, seconds.
    pub anticipation_s: f64,
    /// The frames.
    pub frames: Vec<FrameExport>,
}

impl PlanExport {
    /// Parses an export.
    pub fn from_json(text: &str) -> Result<Self, PlanError> {
        Ok(serde_json::from_str(text)?)
    }

    /// Serialises the export (compact).
    pub fn to_json(&self) -> Result<String, PlanError> {
        Ok(serde_json::to_string(self)?)
    }
}

/// A segment of the blend, on the visual (led) clock.
#[derive(Debug, Clone)]
struct Segment {
    start: f64,
    end: f64,
    core0: f64,
    core1: f64,
    ln_alpha: f64,
    inv_tau: f64,
    target: [f64; SHAPE_COUNT],
}

impl Segment {
    fn new(start: f64, end: f64, target: [f64; SHAPE_COUNT], dom: Dominance) -> Self {
        let c = 0.5 * (start + end);
        let h = 0.5 * (end - start) * dom.core;
        Segment {
            start,
            end,
            core0: c - h,
            core1: c + h,
            ln_alpha: dom.alpha.ln(),
            inv_tau: 1.0 / dom.tau_s,
            target,
        }
    }

    #[inline]
    fn log_dominance(&self, t: f64) -> f64 {
        let d = (self.core0 - t).max(t - self.core1).max(0.0);
        self.ln_alpha - d * self.inv_tau
    }
}

/// The display plan of one utterance (or several, concatenated on one clock).
#[derive(Debug, Clone)]
pub struct DisplayPlan {
    segments: Vec<Segment>,
    /// Rest before the first segment and after the last (cores to -inf / +inf).
    lead_in: Segment,
    lead_out: Segment,
    /// Half-width of the search window around a sample time.
    window_s: f64,
    duration_s: f64,
    anticipation_s: f64,
    /// Rhubarb cues (time, letter), deduplicated, first at 0.
    cues: Vec<(f64, char)>,
    blinks: Vec<f64>,
    blink_duration_s: f64,
    head: Option<life::HeadMotion>,
    saccades: Option<life::Saccades>,
}

fn check_config(c: &PlanConfig) -> Result<(), PlanError> {
    let bad = |what: &str| Err(PlanError::Config(what.to_string()));
    let fin = [
        c.anticipation_s,
        c.devoiced_strength,
        c.blink_min_interval_s,
        c.blink_max_interval_s,
        c.blink_duration_s,
        c.yaw_deg,
        c.pitch_deg,
        c.roll_deg,
        c.nod_deg,
        c.nod_duration_s,
        c.nod_lead_s,
        c.saccade_deg,
    ];
    if fin.iter().any(|v| !v.is_finite()) {
        return bad("all settings must be finite");
    }
    if !(-0.1..=0.2).contains(&c.anticipation_s) {
        return bad("anticipation_s must be in [-0.1, 0.2]");
    }
    if !(0.0..=1.0).contains(&c.devoiced_strength) {
        return bad("devoiced_strength must be in [0, 1]");
    }
    if c.blink_duration_s <= 0.0 || c.blink_duration_s > 1.0 {
        return bad("blink_duration_s must be in (0, 1]");
    }
    if c.blink_min_interval_s < c.blink_duration_s
        || c.blink_max_interval_s < c.blink_min_interval_s
    {
        return bad("need blink_duration_s <= blink_min_interval_s <= blink_max_interval_s");
    }
    if [c.yaw_deg, c.pitch_deg, c.roll_deg, c.nod_deg, c.saccade_deg]
        .iter()
        .any(|&v| !(0.0..=30.0).contains(&v))
    {
        return bad("head and gaze angles must be in [0, 30] degrees");
    }
    if c.nod_deg > c.pitch_deg {
        return bad("nod_deg must not exceed pitch_deg");
    }
    if c.nod_duration_s <= 0.0 || c.nod_lead_s < 0.0 {
        return bad("nod_duration_s must be > 0 and nod_lead_s >= 0");
    }
    Ok(())
}

fn check_timings(phonemes: &[PhonemeTiming]) -> Result<Vec<Class>, PlanError> {
    if phonemes.is_empty() {
        return Err(PlanError::Empty);
    }
    const EPS: f64 = 1e-9;
    let mut prev_end = 0.0;
    for (index, p) in phonemes.iter().enumerate() {
        if !p.start_s.is_finite() || !p.end_s.is_finite() {
            return Err(PlanError::NonFinite {
                index,
                symbol: p.symbol.clone(),
                start_s: p.start_s,
                end_s: p.end_s,
            });
        }
        if p.start_s < 0.0 || p.end_s < p.start_s || p.start_s < prev_end - EPS {
            return Err(PlanError::NonMonotonic {
                index,
                symbol: p.symbol.clone(),
                start_s: p.start_s,
                end_s: p.end_s,
                prev_end_s: prev_end,
            });
        }
        prev_end = p.end_s;
    }
    let mut unknown: Vec<String> = Vec::new();
    let mut classes = Vec::with_capacity(phonemes.len());
    for p in phonemes {
        match coart::classify(&p.symbol) {
            Some(c) => classes.push(c),
            None => {
                if !unknown.contains(&p.symbol) {
                    unknown.push(p.symbol.clone());
                }
            }
        }
    }
    if !unknown.is_empty() {
        return Err(PlanError::UnknownSymbols { symbols: unknown });
    }
    Ok(classes)
}

fn round6(v: f64) -> f64 {
    let r = (v * 1e6).round() / 1e6;
    if r == 0.0 { 0.0 } else { r }
}

impl DisplayPlan {
    /// Makes the plan from the phoneme times, before any audio exists (the paper's order).
    pub fn new(phonemes: &[PhonemeTiming], config: &PlanConfig) -> Result<Self, PlanError> {
        Self::with_hints(phonemes, config, &Hints::default())
    }

    /// [`DisplayPlan::new`] with hints (nods at accent-phrase starts).
    pub fn with_hints(
        phonemes: &[PhonemeTiming],
        config: &PlanConfig,
        hints: &Hints,
    ) -> Result<Self, PlanError> {
        check_config(config)?;
        let classes = check_timings(phonemes)?;
        if let Some(t) = hints.nod_times_s.iter().find(|t| !t.is_finite()) {
            return Err(PlanError::Hint(format!("nod time {t} is not finite")));
        }
        let lead = config.anticipation_s;
        let resolved: Vec<Resolved> = coart::resolve(&classes);
        let rest = [0.0; SHAPE_COUNT];

        let mut segments = Vec::with_capacity(phonemes.len() + 4);
        let mut cues: Vec<(f64, char)> = Vec::with_capacity(phonemes.len() + 2);
        let mut prev_end = phonemes[0].start_s;
        for (p, r) in phonemes.iter().zip(&resolved) {
            if p.start_s > prev_end + 1e-6 {
                // A gap between phonemes: rest.
                segments.push(Segment::new(
                    prev_end - lead,
                    p.start_s - lead,
                    rest,
                    coart::SILENCE,
                ));
                cues.push((prev_end - lead, 'X'));
            }
            let (target, dom) = r.target(config.devoiced_strength);
            segments.push(Segment::new(p.start_s - lead, p.end_s - lead, target, dom));
            cues.push((p.start_s - lead, r.rhubarb()));
            prev_end = p.end_s;
        }
        let first = phonemes[0].start_s - lead;
        let last = prev_end - lead;
        cues.push((last, 'X'));
        let duration_s = prev_end;

        let sil = coart::SILENCE;
        let lead_in = Segment {
            start: f64::NEG_INFINITY,
            end: first,
            core0: f64::NEG_INFINITY,
            core1: first,
            ln_alpha: sil.alpha.ln(),
            inv_tau: 1.0 / sil.tau_s,
            target: rest,
        };
        let lead_out = Segment {
            start: last,
            end: f64::INFINITY,
            core0: last,
            core1: f64::INFINITY,
            ..lead_in.clone()
        };
        let max_half = segments
            .iter()
            .map(|s| 0.5 * (s.end - s.start))
            .fold(0.0, f64::max);
        let max_tau = segments.iter().map(|s| 1.0 / s.inv_tau).fold(0.0, f64::max);
        let window_s = max_half + 20.0 * max_tau;

        // Rhubarb cues: clamp to >= 0, keep the last cue of equal (ms) times, drop repeats.
        let mut dedup: Vec<(f64, char)> = Vec::with_capacity(cues.len() + 1);
        if first > 0.0 {
            dedup.push((0.0, 'X'));
        }
        for (t, c) in cues {
            let t = (t.max(0.0) * 1000.0).round() / 1000.0;
            if let Some(last) = dedup.last_mut()
                && last.0 >= t
            {
                *last = (last.0, c);
            } else {
                dedup.push((t, c));
            }
        }
        let mut out_cues: Vec<(f64, char)> = Vec::with_capacity(dedup.len());
        for (t, c) in dedup {
            if out_cues.last().is_none_or(|l| l.1 != c) {
                out_cues.push((t, c));
            }
        }
        if let Some(f) = out_cues.first_mut() {
            f.0 = 0.0;
        }

        let blinks = if config.blinks {
            life::blink_schedule(
                config.seed,
                duration_s,
                config.blink_min_interval_s,
                config.blink_max_interval_s,
            )
        } else {
            Vec::new()
        };
        let head = config.head_motion.then(|| {
            let mut nods: Vec<f64> = hints
                .nod_times_s
                .iter()
                .map(|t| t - config.nod_lead_s)
                .collect();
            if config.nod_at_sentence_starts {
                for (i, c) in classes.iter().enumerate() {
                    let starts =
                        *c != Class::Silence && (i == 0 || phonemes[i - 1].symbol == "sil");
                    if starts {
                        nods.push(phonemes[i].start_s - config.nod_lead_s);
                    }
                }
            }
            life::HeadMotion::new(
                config.seed,
                [
                    config.yaw_deg.to_radians(),
                    config.pitch_deg.to_radians(),
                    config.roll_deg.to_radians(),
                ],
                config.nod_deg.to_radians(),
                config.nod_duration_s,
                nods,
            )
        });

        Ok(DisplayPlan {
            segments,
            lead_in,
            lead_out,
            window_s,
            duration_s,
            anticipation_s: lead,
            cues: out_cues,
            blinks,
            blink_duration_s: config.blink_duration_s,
            head,
            saccades: config.saccades.then(|| {
                life::Saccades::new(config.seed, duration_s, config.saccade_deg.to_radians())
            }),
        })
    }

    /// Length of the plan (the end of the last phoneme), seconds.
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// The built-in lead of the mouth over the sound, seconds.
    pub fn anticipation_s(&self) -> f64 {
        self.anticipation_s
    }

    /// Blink start times, seconds.
    pub fn blink_times_s(&self) -> &[f64] {
        &self.blinks
    }

    /// The mouth-shape weights at `t_s` (audio clock), rest included, blink 0.
    pub fn mouth(&self, t_s: f64) -> [f64; SHAPE_COUNT] {
        let lo = self
            .segments
            .partition_point(|s| s.end < t_s - self.window_s);
        let hi = self
            .segments
            .partition_point(|s| s.start <= t_s + self.window_s);
        let near = &self.segments[lo..hi.max(lo)];
        let edges = [&self.lead_in, &self.lead_out];
        let mut max_l = f64::NEG_INFINITY;
        for s in near.iter().chain(edges) {
            max_l = max_l.max(s.log_dominance(t_s));
        }
        let mut acc = [0.0; SHAPE_COUNT];
        let mut total = 0.0;
        for s in near.iter().chain(edges) {
            let w = (s.log_dominance(t_s) - max_l).exp();
            total += w;
            for (a, v) in acc.iter_mut().zip(&s.target) {
                *a += w * v;
            }
        }
        if total > 0.0 && total.is_finite() {
            for a in &mut acc {
                *a /= total;
            }
            acc
        } else {
            [0.0; SHAPE_COUNT]
        }
    }

    /// The blink weight at `t_s`.
    pub fn blink(&self, t_s: f64) -> f64 {
        let end = self.blinks.partition_point(|&s| s <= t_s);
        self.blinks[..end]
            .iter()
            .rev()
            .take(2)
            .map(|&s| life::blink_curve((t_s - s) / self.blink_duration_s))
            .fold(0.0, f64::max)
    }

    /// All weights (mouth, rest, blink) at `t_s`, audio clock.
    pub fn sample(&self, t_s: f64) -> Weights {
        Weights::from_mouth(self.mouth(t_s), self.blink(t_s))
    }

    /// The head pose at `t_s` (zero when head motion is off).
    pub fn head_pose(&self, t_s: f64) -> HeadPose {
        self.head.as_ref().map(|h| h.pose(t_s)).unwrap_or_default()
    }

    /// Where the eyes look at `t_s`, relative to the camera (0 when saccades are off).
    pub fn gaze(&self, t_s: f64) -> Gaze {
        self.saccades
            .as_ref()
            .map(|s| s.gaze(t_s))
            .unwrap_or_default()
    }

    /// Weights, head pose and gaze at `t_s`.
    pub fn frame(&self, t_s: f64) -> Frame {
        Frame {
            t_s,
            weights: self.sample(t_s),
            head: self.head_pose(t_s),
            gaze: self.gaze(t_s),
        }
    }

    /// Frames at `k / fps` for `k` in `0 .. ceil(duration * fps)` (frame `k` is shown over
    /// `[k / fps, (k + 1) / fps)` of the audio).
    pub fn frames(&self, fps: f64) -> Result<Vec<Frame>, PlanError> {
        if !fps.is_finite() || fps <= 0.0 || fps > 1000.0 {
            return Err(PlanError::BadFps(fps));
        }
        let n = ((self.duration_s * fps) - 1e-9).ceil().max(1.0) as usize;
        Ok((0..n).map(|k| self.frame(k as f64 / fps)).collect())
    }

    /// The JSON export's structure at `fps`.
    pub fn export(&self, fps: f64) -> Result<PlanExport, PlanError> {
        let frames = self
            .frames(fps)?
            .into_iter()
            .map(|f| {
                let w = f.weights;
                let weights = Weights {
                    rest: round6(w.rest),
                    a: round6(w.a),
                    i: round6(w.i),
                    u: round6(w.u),
                    e: round6(w.e),
                    o: round6(w.o),
                    m: round6(w.m),
                    n: round6(w.n),
                    w: round6(w.w),
                    y: round6(w.y),
                    f: round6(w.f),
                    blink: round6(w.blink),
                };
                let arkit = w.arkit().into_iter().map(|(k, v)| (k, round6(v))).collect();
                FrameExport {
                    t: round6(f.t_s),
                    weights,
                    arkit,
                    head: HeadPose {
                        yaw_rad: round6(f.head.yaw_rad),
                        pitch_rad: round6(f.head.pitch_rad),
                        roll_rad: round6(f.head.roll_rad),
                    },
                    gaze: Gaze {
                        yaw_rad: round6(f.gaze.yaw_rad),
                        pitch_rad: round6(f.gaze.pitch_rad),
                    },
                }
            })
            .collect();
        Ok(PlanExport {
            fps: Some(fps),
            duration_s: round6(self.duration_s),
            anticipation_s: round6(self.anticipation_s),
            frames,
        })
    }

    /// The JSON export as text: `{fps, duration_s, anticipation_s, frames: [{t, weights: {rest,
    /// a, i, u, e, o, m, N, w, y, f, blink}, arkit: {jawOpen, ...}, head: {yaw_rad, pitch_rad,
    /// roll_rad}, gaze: {yaw_rad, pitch_rad}}]}`.
    pub fn to_json(&self, fps: f64) -> Result<String, PlanError> {
        self.export(fps)?.to_json()
    }

    /// Rhubarb cues: (time, mouth letter), first at 0, no two consecutive letters equal, the
    /// last an `X` at the end of speech. Times are on the led (visual) clock.
    pub fn rhubarb_cues(&self) -> &[(f64, char)] {
        &self.cues
    }

    /// Rhubarb Lip Sync style TSV: `time<TAB>letter` lines, times in seconds with 3 decimals.
    ///
    /// Letters per phoneme (Rhubarb's meanings): `A` closed (m b p, N and cl before them),
    /// `B` slightly open / clenched (i, y, most consonants, other N and cl, devoiced e i u),
    /// `C` open (e, devoiced a), `D` wide open (a), `E` rounded (o, devoiced o), `F` puckered
    /// (u, w, kw, gw), `G` f / v, `H` the tongue-tip "L" mouth, used for the Japanese tap r,
    /// `X` rest (sil, pau, gaps, after the end).
    pub fn to_rhubarb_tsv(&self) -> String {
        let mut s = String::with_capacity(self.cues.len() * 8);
        for (t, c) in &self.cues {
            s.push_str(&format!("{t:.3}\t{c}\n"));
        }
        s
    }
}
