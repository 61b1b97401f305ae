//! Analysis of a recording for analysis-by-synthesis (paper §3.4): its F0, its phoneme and
//! mora times (from an HTK label file, or by aligning it to our own synthesis of the same
//! text), and the fitting input that `omokage-style-fit` takes.

use omokage_accent::{Sentence, Text};
use omokage_align::{AlignConfig, AlignReport, LabEntry, MfccConfig, ReferencePiece, align_long};
use omokage_f0model::style::Style;
use omokage_pitch::{Audio, F0Track, PitchConfig, extract_f0};
use omokage_style_fit::{FitOptions, Utterance, voiced_vowel_mask};

use crate::engine::{
    Engine, EngineError, SayOptions, SentenceTiming, SpeechPlan, TimedPhoneme, Times,
    sentence_inputs,
};

/// Fitting options for recordings, starting from `prior`: the free non-linguistic curve of a
/// single-utterance fit has a knot every 120 ms (about one mora; the crate's default of
/// 250 ms cannot follow HTS-like contours: 5.4 % vs 3.1 % mean absolute deviation on
/// open_jtalk's Mei speech).
pub fn fit_options(prior: &Style) -> FitOptions {
    FitOptions {
        prior: prior.clone(),
        knot_spacing_s: 0.12,
        ..FitOptions::default()
    }
}

/// A recording prepared for fitting.
pub struct PreparedRecording {
    /// The analysed sentence.
    pub sentence: Sentence,
    /// Its phoneme times in the recording, seconds (one per phoneme of the sentence).
    pub phoneme_times: Vec<(f64, f64)>,
    /// The extracted F0 (5 ms frames).
    pub f0: F0Track,
    /// The fitting input.
    pub utterance: Utterance,
    /// How the alignment went, when the times came from alignment.
    pub alignment: Option<AlignReport>,
}

/// Where a recording's phoneme times come from.
pub enum TimingSource<'a> {
    /// An HTK label file's entries.
    Lab(&'a [LabEntry]),
    /// Automatic: DTW alignment of MFCCs against our synthesis of the same text.
    Align,
}

/// The phoneme of a label symbol: the symbol itself, or the centre of a full-context label
/// (`xx^sil-k+o=...` is `k`).
fn phoneme_of(symbol: &str) -> &str {
    match (symbol.find('-'), symbol.find('+')) {
        (Some(a), Some(b)) if a < b => &symbol[a + 1..b],
        _ => symbol,
    }
}

fn is_silence(symbol: &str) -> bool {
    matches!(
        phoneme_of(symbol).to_ascii_lowercase().as_str(),
        "sil" | "pau" | "sp" | "silb" | "sile" | "#" | "spau" | "q_sil"
    )
}

/// A phoneme symbol as compared: devoiced vowels (`A I U E O`, or `a`..`o` where we
/// devoice) compare as voiced, `q` / `Q` (another tool's geminate) as `cl`, `n` / `ng`
/// at a syllable end is kept apart from `N` only by the cost table.
fn canonical(symbol: &str) -> String {
    let symbol = phoneme_of(symbol);
    match symbol {
        "A" | "I" | "U" | "E" | "O" => symbol.to_ascii_lowercase(),
        "q" | "Q" | "cl" | "xtu" => "cl".to_string(),
        _ => symbol.to_string(),
    }
}

fn is_vowel(symbol: &str) -> bool {
    matches!(symbol, "a" | "i" | "u" | "e" | "o")
}

/// Consonant pairs that readings of the same text disagree on: は / へ read as `h` or `w`
/// / `e`, を as `o` or `w o`, ん as `N` or `n` / `m` / `ng`, じ / ぢ, ず / づ.
fn close_consonants(a: &str, b: &str) -> bool {
    let pair = |x: &str, y: &str| (a == x && b == y) || (a == y && b == x);
    pair("h", "w")
        || pair("N", "n")
        || pair("N", "m")
        || pair("N", "ng")
        || pair("j", "dy")
        || pair("z", "dz")
        || pair("j", "zy")
        || pair("sh", "sy")
        || pair("ch", "ty")
        || pair("ts", "tsu")
        || pair("f", "fu")
}

/// Edit costs between our phonemes and a label file's (both without silences, canonical).
fn substitution_cost(ours: &str, theirs: &str) -> f64 {
    if ours == theirs {
        0.0
    } else if close_consonants(ours, theirs) {
        0.3
    } else if is_vowel(ours) && is_vowel(theirs) {
        // は read `w a` against `h a`-style readings differ in the consonant only; vowels
        // differ between readings (へ `e` / `he`, long vowels `o u` / `o o`).
        0.6
    } else if is_vowel(ours) != is_vowel(theirs) {
        1.6
    } else {
        0.8
    }
}

/// Cost of a phoneme present on one side only, given its neighbour on the same side: a
/// vowel after the same vowel (a long vowel written `e e` or `e:` one way and `e` the
/// other), a geminate, a moraic nasal or a `w` / `h` of は / へ are cheap.
fn indel_cost(symbol: &str, previous: Option<&str>) -> f64 {
    if is_vowel(symbol) && previous == Some(symbol) {
        0.2
    } else if matches!(symbol, "cl" | "N" | "w" | "h" | "y") {
        0.5
    } else if is_vowel(symbol) {
        0.8
    } else {
        1.0
    }
}

/// How one of our phonemes and the label's relate after alignment.
#[derive(Clone, Copy, PartialEq, Debug)]
enum Edit {
    /// Ours `i` is timed by label entry `j` (equal or substituted).
    Pair(usize, usize),
    /// Ours `i` has no label entry.
    OnlyOurs(usize),
    /// Label entry `j` has none of ours.
    OnlyTheirs(usize),
}

/// Aligns two phoneme sequences by weighted edit distance; returns the edits in order and
/// the total cost.
fn align_phonemes(ours: &[String], theirs: &[String]) -> (Vec<Edit>, f64) {
    let (n, m) = (ours.len(), theirs.len());
    fn prev(v: &[String], k: usize) -> Option<&str> {
        (k > 0).then(|| v[k - 1].as_str())
    }
    let w = m + 1;
    let mut cost = vec![f64::INFINITY; (n + 1) * w];
    let mut from = vec![0u8; (n + 1) * w];
    cost[0] = 0.0;
    for i in 0..=n {
        for j in 0..=m {
            let here = i * w + j;
            if i > 0 && j > 0 {
                let c = cost[(i - 1) * w + j - 1] + substitution_cost(&ours[i - 1], &theirs[j - 1]);
                if c < cost[here] {
                    cost[here] = c;
                    from[here] = 0;
                }
            }
            if i > 0 {
                let c = cost[(i - 1) * w + j] + indel_cost(&ours[i - 1], prev(ours, i - 1));
                if c < cost[here] {
                    cost[here] = c;
                    from[here] = 1;
                }
            }
            if j > 0 {
                let c = cost[i * w + j - 1] + indel_cost(&theirs[j - 1], prev(theirs, j - 1));
                if c < cost[here] {
                    cost[here] = c;
                    from[here] = 2;
                }
            }
        }
    }
    let mut edits = Vec::with_capacity(n.max(m));
    let (mut i, mut j) = (n, m);
    while i > 0 || j > 0 {
        match from[i * w + j] {
            0 if i > 0 && j > 0 => {
                edits.push(Edit::Pair(i - 1, j - 1));
                i -= 1;
                j -= 1;
            }
            1 if i > 0 => {
                edits.push(Edit::OnlyOurs(i - 1));
                i -= 1;
            }
            _ if j > 0 => {
                edits.push(Edit::OnlyTheirs(j - 1));
                j -= 1;
            }
            _ => {
                edits.push(Edit::OnlyOurs(i - 1));
                i -= 1;
            }
        }
    }
    edits.reverse();
    (edits, cost[n * w + m])
}

/// Where two phoneme sequences disagree grossly, or `None`: more than 2 + 15 % of the
/// longer side in edit cost, or a stretch of 4 consecutive edits that are not cheap
/// (substitutions between unrelated sounds, or lone phonemes that are not a long vowel's
/// second half, a geminate or a moraic nasal).
fn gross_disagreement(
    ours: &[String],
    theirs: &[String],
    edits: &[Edit],
    total: f64,
) -> Option<usize> {
    let limit = 2.0 + 0.15 * ours.len().max(theirs.len()) as f64;
    let mut run = 0usize;
    let mut first_bad = None;
    for (k, e) in edits.iter().enumerate() {
        let c = match *e {
            Edit::Pair(i, j) => substitution_cost(&ours[i], &theirs[j]),
            Edit::OnlyOurs(i) => indel_cost(&ours[i], (i > 0).then(|| ours[i - 1].as_str())),
            Edit::OnlyTheirs(j) => indel_cost(&theirs[j], (j > 0).then(|| theirs[j - 1].as_str())),
        };
        if c >= 0.6 {
            if run == 0 {
                first_bad = Some(k);
            }
            run += 1;
            if run >= 4 {
                return first_bad;
            }
        } else {
            run = 0;
        }
    }
    if total > limit {
        // Point at the first non-matching edit.
        return edits.iter().position(|e| match *e {
            Edit::Pair(i, j) => ours[i] != theirs[j],
            _ => true,
        });
    }
    None
}

/// Phoneme times from a label file for a phoneme list of `(symbol, spoken)` (spoken: not a
/// silence). The label's non-silent phonemes are matched to ours by a weighted edit
/// distance (another tool's reading differs in details: devoiced vowels written in upper or
/// lower case, long vowels as one phoneme or two, は as `h a` or `w a`, `q` for `cl`); a
/// phoneme of ours without a label counterpart shares the span of its neighbour's label, a
/// label entry without one of ours is added to its neighbour's span. Silences take the gaps
/// between spoken phonemes (of two silences in a row, the first takes the gap and the
/// second is empty). Gross disagreement is an error that says where.
fn times_from_lab(
    phonemes: &[(&str, bool)],
    lab: &[LabEntry],
    duration_s: f64,
) -> Result<Vec<(f64, f64)>, EngineError> {
    let spoken: Vec<&LabEntry> = lab.iter().filter(|e| !is_silence(&e.symbol)).collect();
    let ours_at: Vec<usize> = (0..phonemes.len()).filter(|&i| phonemes[i].1).collect();
    let ours: Vec<String> = ours_at.iter().map(|&i| canonical(phonemes[i].0)).collect();
    let theirs: Vec<String> = spoken.iter().map(|e| canonical(&e.symbol)).collect();
    if theirs.is_empty() && !ours.is_empty() {
        return Err(EngineError::Option(
            "the label file has no spoken phonemes (only silences), the text has some".into(),
        ));
    }
    let (edits, total) = align_phonemes(&ours, &theirs);
    if let Some(k) = gross_disagreement(&ours, &theirs, &edits, total) {
        // Show a few phonemes either side of the place on both sides.
        let (lo, hi) = (k.saturating_sub(4), (k + 6).min(edits.len()));
        let mut mine = Vec::new();
        let mut label = Vec::new();
        let mut at_s = f64::NAN;
        for e in &edits[lo..hi] {
            let (a, b) = match *e {
                Edit::Pair(i, j) => (ours[i].as_str(), spoken[j].symbol.as_str()),
                Edit::OnlyOurs(i) => (ours[i].as_str(), "-"),
                Edit::OnlyTheirs(j) => ("-", spoken[j].symbol.as_str()),
            };
            mine.push(a);
            label.push(b);
        }
        for e in &edits[k..] {
            if let Edit::Pair(_, j) | Edit::OnlyTheirs(j) = *e {
                at_s = spoken[j].start_s;
                break;
            }
        }
        let ours_index = edits[..=k]
            .iter()
            .filter(|e| !matches!(e, Edit::OnlyTheirs(_)))
            .count();
        return Err(EngineError::Option(format!(
            "the label file's phonemes disagree with the text from phoneme {ours_index} of \
             the text{}: the text reads [{}], the label has [{}] (edit cost {total:.1} over \
             {} phonemes)",
            if at_s.is_finite() {
                format!(" (label time {at_s:.2} s)")
            } else {
                String::new()
            },
            mine.join(" "),
            label.join(" "),
            ours.len().max(theirs.len()),
        )));
    }
    // Groups: each pair starts one; a lone phoneme on either side joins the group before
    // it (or the first group).
    let mut groups: Vec<(Vec<usize>, Vec<usize>)> = Vec::new();
    let mut pending: (Vec<usize>, Vec<usize>) = (Vec::new(), Vec::new());
    for e in &edits {
        match *e {
            Edit::Pair(i, j) => {
                let (mut a, mut b) = std::mem::take(&mut pending);
                a.push(i);
                b.push(j);
                a.sort_unstable();
                b.sort_unstable();
                groups.push((a, b));
            }
            Edit::OnlyOurs(i) => match groups.last_mut() {
                Some(g) => g.0.push(i),
                None => pending.0.push(i),
            },
            Edit::OnlyTheirs(j) => match groups.last_mut() {
                Some(g) => g.1.push(j),
                None => pending.1.push(j),
            },
        }
    }
    if !pending.0.is_empty() || !pending.1.is_empty() {
        // No pair at all: everything in one group.
        groups.push(pending);
    }
    let mut times = vec![(f64::NAN, f64::NAN); phonemes.len()];
    for (a, b) in &groups {
        let start = b
            .iter()
            .map(|&j| spoken[j].start_s)
            .fold(f64::INFINITY, f64::min);
        let end = b
            .iter()
            .map(|&j| spoken[j].end_s)
            .fold(f64::NEG_INFINITY, f64::max);
        if a.is_empty() || !start.is_finite() || !end.is_finite() {
            continue;
        }
        let step = (end - start) / a.len() as f64;
        for (k, &i) in a.iter().enumerate() {
            times[ours_at[i]] = (start + k as f64 * step, start + (k + 1) as f64 * step);
        }
    }
    // Silences (and anything left untimed): from the previous phoneme's end to the next
    // one's start.
    for i in 0..times.len() {
        if !times[i].0.is_finite() {
            let start = if i == 0 { 0.0 } else { times[i - 1].1 };
            let end = times[i + 1..]
                .iter()
                .find(|t| t.0.is_finite())
                .map_or(duration_s, |t| t.0);
            times[i] = (start, end.max(start));
        }
    }
    Ok(times)
}

/// The F0 track with octave jumps and other tracking glitches set unvoiced: a frame more than
/// 500 cents (a fourth plus) away from the median of the voiced frames within ±25 ms of it;
/// then, of what is left, a frame more than 700 cents away from the median within ±200 ms
/// (a doubling or halving that lasts longer than the short window, as vocoded and creaky
/// speech give: 30 frames an octave up in a neural voice's question). Such jumps are
/// tracker errors, and one of them weighs as much in the mean relative deviation as dozens
/// of good frames.
fn without_jumps(f0_hz: &[f64]) -> Vec<f64> {
    let short = median_gate(f0_hz, 5, 500.0);
    median_gate(&short, 40, 700.0)
}

/// `f0_hz` with every voiced frame more than `cents` from the median of the voiced frames
/// within `radius` frames of it set unvoiced (0).
fn median_gate(f0_hz: &[f64], radius: usize, cents: f64) -> Vec<f64> {
    let mut out = f0_hz.to_vec();
    let mut window = Vec::with_capacity(2 * radius + 1);
    for (k, v) in out.iter_mut().enumerate() {
        if *v <= 0.0 {
            continue;
        }
        window.clear();
        let lo = k.saturating_sub(radius);
        let hi = (k + radius + 1).min(f0_hz.len());
        window.extend(f0_hz[lo..hi].iter().copied().filter(|&f| f > 0.0));
        window.sort_by(f64::total_cmp);
        let median = window[window.len() / 2];
        if (1200.0 * (*v / median).log2()).abs() > cents {
            *v = 0.0;
        }
    }
    out
}

/// A recording's phonemes in time: every phoneme of its transcript (all sentences, with the
/// silences between them), timed in the recording.
pub struct RecordingTiming {
    /// Phonemes with their times in the recording, seconds; `mora` indexes the transcript's
    /// moras in reading order.
    pub phonemes: Vec<TimedPhoneme>,
    /// How the alignment went, when the times came from alignment.
    pub alignment: Option<AlignReport>,
}

/// The window free match check ([`AlignConfig::max_window_free_ratio`]) that a reference at
/// the recording's speaking rate allows: 2.0 (chosen on 200 recording / transcript pairs and
/// checked on 400 more; the figures are in `omokage-align`'s crate docs).
const MAX_WINDOW_FREE_RATIO: f64 = 2.0;

/// The least path cost (of the band's) at which the whole-recording free match check
/// applies ([`AlignConfig::free_min_cost_ratio`]) with the reference at the recording's
/// rate: 0.05.
const FREE_MIN_COST_RATIO: f64 = 0.05;

/// The range of speaking rates the alignment reference is made at, relative to the voice's
/// own: 0.6 to 1.7.
const RATE_MATCH: (f64, f64) = (0.6, 1.7);

/// A recording within this relative rate of the reference's (0.08) is aligned to the
/// reference at the voice's own rate.
const RATE_MATCH_TOLERANCE: f64 = 0.08;

/// The planned silence before the first sound and after the last, seconds.
fn silent_ends_s(phonemes: &[TimedPhoneme]) -> (f64, f64) {
    let (Some(first), Some(last)) = (phonemes.first(), phonemes.last()) else {
        return (0.0, 0.0);
    };
    let lead = phonemes
        .iter()
        .find(|p| !is_silence(&p.symbol))
        .map_or(0.0, |p| p.start_s - first.start_s);
    let trail = phonemes
        .iter()
        .rev()
        .find(|p| !is_silence(&p.symbol))
        .map_or(0.0, |p| last.end_s - p.end_s);
    (lead.max(0.0), trail.max(0.0))
}

/// Seconds from the first to the last 10 ms frame of `audio` within 25 dB of its loudest
/// (the speech, without leading and trailing silence or steady noise), or `None` for a
/// recording under 0.2 s of such speech.
fn recorded_speech_s(audio: &Audio) -> Option<f64> {
    let frame = (audio.sample_rate_hz as usize / 100).max(1);
    let energy: Vec<f64> = audio
        .samples
        .chunks(frame)
        .map(|c| c.iter().map(|x| x * x).sum::<f64>() / c.len() as f64)
        .collect();
    let peak = energy.iter().copied().fold(0.0, f64::max);
    if peak <= 0.0 || !peak.is_finite() {
        return None;
    }
    let loud = |e: &f64| *e > peak * 10f64.powf(-2.5);
    let first = energy.iter().position(loud)?;
    let last = energy.iter().rposition(loud)?;
    let seconds = (last + 1 - first) as f64 * frame as f64 / f64::from(audio.sample_rate_hz);
    (seconds >= 0.2).then_some(seconds)
}

/// The planned phonemes of a text, each phoneme's (start, end) in the recording in seconds,
/// and how the alignment went.
type AlignedReference = (Vec<TimedPhoneme>, Vec<(f64, f64)>, AlignReport);

impl Engine {
    /// Our synthesis of `analysed` (the reference) aligned to the recording, sentence by
    /// sentence in chunks ([`align_long`]): the planned phonemes of the whole text and, per
    /// phoneme, its (start, end) in the recording, seconds. The lengths are compared before
    /// any audio is made, and at most two chunks of reference audio exist at a time.
    fn align_to_reference(
        &self,
        audio: &Audio,
        analysed: &Text,
        options: &SayOptions,
    ) -> Result<AlignedReference, EngineError> {
        let plan_all = |options: &SayOptions| -> Result<Vec<SpeechPlan>, EngineError> {
            analysed
                .sentences
                .iter()
                .map(|sentence| {
                    let one = Text {
                        sentences: vec![sentence.clone()],
                    };
                    self.plan_text(&one, options)
                })
                .collect()
        };
        let mut plans = plan_all(options)?;
        // The reference at the recording's speaking rate: a fast or slow speaker is matched
        // by the same sounds at a like tempo (their transitions and reductions), not only by
        // the warping path. Sentences follow each other as the plans make them, so the
        // pauses between them count as in the recording; only the leading and trailing
        // silence do not.
        let lead_s = plans.first().map_or(0.0, |p| silent_ends_s(&p.phonemes).0);
        let trail_s = plans.last().map_or(0.0, |p| silent_ends_s(&p.phonemes).1);
        let planned_speech_s =
            plans.iter().map(SpeechPlan::duration_s).sum::<f64>() - lead_s - trail_s;
        if let Some(recorded_s) = recorded_speech_s(audio) {
            let rate = (planned_speech_s / recorded_s).clamp(RATE_MATCH.0, RATE_MATCH.1);
            if (rate - 1.0).abs() > RATE_MATCH_TOLERANCE {
                plans = plan_all(&SayOptions {
                    speed: options.speed * rate,
                    ..options.clone()
                })?;
            }
        }
        let mut planned = Vec::new();
        let mut durations = Vec::with_capacity(plans.len());
        let mut offset_s = 0.0;
        let mut mora_base = 0;
        for plan in &plans {
            planned.extend(plan.phonemes.iter().map(|p| TimedPhoneme {
                start_s: p.start_s + offset_s,
                end_s: p.end_s + offset_s,
                mora: p.mora.map(|m| m + mora_base),
                symbol: p.symbol.clone(),
            }));
            offset_s += plan.duration_s();
            mora_base += plan.moras.len();
            durations.push(plan.duration_s());
        }
        let mut plans: Vec<Option<SpeechPlan>> = plans.into_iter().map(Some).collect();
        let aligned = align_long(
            &audio.samples,
            audio.sample_rate_hz,
            &durations,
            |k| -> Result<ReferencePiece, EngineError> {
                let plan = plans[k].take().ok_or_else(|| {
                    EngineError::Option(format!("sentence {k} was asked for twice"))
                })?;
                let mut boundaries_s: Vec<f64> = plan.phonemes.iter().map(|p| p.start_s).collect();
                boundaries_s.push(plan.phonemes.last().map_or(0.0, |p| p.end_s));
                let speech = self.speak(plan)?;
                Ok(ReferencePiece {
                    samples: speech.samples.iter().map(|&x| f64::from(x)).collect(),
                    rate_hz: speech.plan.sample_rate_hz,
                    boundaries_s,
                })
            },
            &MfccConfig::default(),
            &AlignConfig {
                max_window_free_ratio: MAX_WINDOW_FREE_RATIO,
                free_min_cost_ratio: FREE_MIN_COST_RATIO,
                ..AlignConfig::default()
            },
        )?;
        // Each sentence gave one boundary per phoneme plus its end: the phoneme times are
        // consecutive pairs within a sentence.
        let b = &aligned.boundaries_s;
        let mut times = Vec::with_capacity(planned.len());
        let mut k = 0;
        for sentence in &analysed.sentences {
            let n = sentence.phonemes.len();
            for p in 0..n {
                times.push((b[k + p], b[k + p + 1]));
            }
            k += n + 1;
        }
        if times.len() != planned.len() || k != b.len() {
            return Err(EngineError::Option(
                "the alignment does not cover the transcript's phonemes".into(),
            ));
        }
        Ok((planned, times, aligned.report))
    }

    /// Times every phoneme of a recording's transcript (any number of sentences) in the
    /// recording, from a label file or by alignment to our synthesis of the transcript (in
    /// `style`): what drives a face with a recording.
    pub fn time_recording(
        &self,
        audio: &Audio,
        text: &str,
        timing: TimingSource<'_>,
        style: &Style,
    ) -> Result<RecordingTiming, EngineError> {
        let analysed = self.front_end().analyze(text)?;
        self.time_text(audio, &analysed, timing, style)
    }

    /// [`Engine::time_recording`] of an analysed transcript.
    fn time_text(
        &self,
        audio: &Audio,
        analysed: &Text,
        timing: TimingSource<'_>,
        style: &Style,
    ) -> Result<RecordingTiming, EngineError> {
        let options = SayOptions::new(style.clone());
        let (planned, times, alignment) = match timing {
            TimingSource::Lab(lab) => {
                let planned = self.plan_text(analysed, &options)?.phonemes;
                let phonemes: Vec<(&str, bool)> = planned
                    .iter()
                    .map(|p| (p.symbol.as_str(), p.mora.is_some()))
                    .collect();
                let times = times_from_lab(&phonemes, lab, audio.duration_s())?;
                (planned, times, None)
            }
            TimingSource::Align => {
                let (planned, times, report) =
                    self.align_to_reference(audio, analysed, &options)?;
                (planned, times, Some(report))
            }
        };
        let phonemes = planned
            .into_iter()
            .zip(times)
            .map(|(p, (start_s, end_s))| TimedPhoneme {
                start_s,
                end_s,
                ..p
            })
            .collect();
        Ok(RecordingTiming {
            phonemes,
            alignment,
        })
    }

    /// Prepares one recording of one sentence for fitting: F0 extraction (Harvest, 5 ms),
    /// phoneme times (label file or alignment), the linguistic input and sentence shape, and
    /// the voiced-vowel mask. `style` is used only to synthesize the alignment reference.
    pub fn prepare_recording(
        &self,
        audio: &Audio,
        text: &str,
        timing: TimingSource<'_>,
        style: &Style,
    ) -> Result<PreparedRecording, EngineError> {
        let analysed = self.front_end().analyze(text)?;
        if analysed.sentences.len() != 1 {
            return Err(EngineError::Option(format!(
                "the transcript has {} sentences; give one sentence per recording",
                analysed.sentences.len()
            )));
        }
        self.prepare_one(audio, analysed, timing, style)
    }

    /// The transcript timed in the recording and the recording's F0 (Harvest, 5 ms), the
    /// F0 extracted on a second thread while the alignment runs (they are independent, and
    /// each takes about as long as the other on a sentence).
    fn timed_with_f0(
        &self,
        audio: &Audio,
        analysed: &Text,
        timing: TimingSource<'_>,
        style: &Style,
    ) -> Result<(RecordingTiming, F0Track), EngineError> {
        std::thread::scope(|scope| {
            let f0 = scope.spawn(|| extract_f0(audio, &PitchConfig::default()));
            let timed = self.time_text(audio, analysed, timing, style);
            let f0 = f0
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
            Ok((timed?, f0?))
        })
    }

    /// [`Engine::prepare_recording`] of an analysed transcript of one sentence.
    fn prepare_one(
        &self,
        audio: &Audio,
        analysed: Text,
        timing: TimingSource<'_>,
        style: &Style,
    ) -> Result<PreparedRecording, EngineError> {
        let (timed, f0) = self.timed_with_f0(audio, &analysed, timing, style)?;
        let sentence = analysed
            .sentences
            .into_iter()
            .next()
            .ok_or_else(|| EngineError::Option("the transcript has no sentence".to_string()))?;
        let times = timed
            .phonemes
            .iter()
            .map(|p| (p.start_s, p.end_s))
            .collect();
        prepared(sentence, times, f0, timed.alignment)
    }

    /// Prepares a recording of any number of sentences for fitting: the whole transcript is
    /// timed in the recording at once (label file or alignment, as [`Engine::time_recording`]),
    /// then cut into one prepared recording per sentence (its F0 frames and phoneme times from
    /// the start of its first phoneme, the silence before it). One sentence gives exactly
    /// [`Engine::prepare_recording`]'s result.
    pub fn prepare_recording_sentences(
        &self,
        audio: &Audio,
        text: &str,
        timing: TimingSource<'_>,
        style: &Style,
    ) -> Result<Vec<PreparedRecording>, EngineError> {
        let analysed = self.front_end().analyze(text)?;
        if analysed.sentences.len() == 1 {
            return Ok(vec![self.prepare_one(audio, analysed, timing, style)?]);
        }
        let (timed, f0) = self.timed_with_f0(audio, &analysed, timing, style)?;
        let mut out = Vec::with_capacity(analysed.sentences.len());
        let mut next = 0;
        for sentence in analysed.sentences {
            let n = sentence.phonemes.len();
            let own = timed.phonemes.get(next..next + n).ok_or_else(|| {
                EngineError::Option("the recording's timing does not cover the text".into())
            })?;
            next += n;
            let (t0, t1) = match (own.first(), own.last()) {
                (Some(a), Some(b)) => (a.start_s, b.end_s),
                _ => continue,
            };
            let first = ((t0 / f0.frame_s).round() as usize).min(f0.f0_hz.len());
            let last = ((t1 / f0.frame_s).round() as usize).clamp(first, f0.f0_hz.len());
            let offset_s = first as f64 * f0.frame_s;
            let piece = F0Track {
                frame_s: f0.frame_s,
                f0_hz: f0.f0_hz[first..last].to_vec(),
            };
            let times = own
                .iter()
                .map(|p| (p.start_s - offset_s, p.end_s - offset_s))
                .collect();
            out.push(prepared(sentence, times, piece, timed.alignment.clone())?);
        }
        Ok(out)
    }
}

/// The fitting input of one sentence from its phoneme times and F0 (both from the start of
/// the piece of recording).
fn prepared(
    sentence: Sentence,
    phoneme_times: Vec<(f64, f64)>,
    f0: F0Track,
    alignment: Option<AlignReport>,
) -> Result<PreparedRecording, EngineError> {
    let frames = f0.f0_hz.len();
    let timing = SentenceTiming::from_phonemes(
        &sentence,
        phoneme_times
            .iter()
            .map(|&(start_s, end_s)| Times { start_s, end_s })
            .collect(),
        frames,
    );
    let (linguistic, shape) = sentence_inputs(&sentence, &timing)?;
    let segments: Vec<(f64, f64, bool)> = sentence
        .phonemes
        .iter()
        .zip(&phoneme_times)
        .map(|(p, &(s, e))| {
            (
                s,
                e,
                matches!(p.symbol.as_str(), "a" | "i" | "u" | "e" | "o"),
            )
        })
        .collect();
    let observed = without_jumps(&f0.f0_hz);
    let utterance = Utterance {
        linguistic,
        shape,
        n_frames: frames,
        voiced_vowel: voiced_vowel_mask(&segments, &observed),
        observed_f0_hz: observed,
        model_voiced: None,
    };
    Ok(PreparedRecording {
        sentence,
        phoneme_times,
        f0,
        utterance,
        alignment,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Our phonemes of a reading, with silences at the ends and at `pau`.
    fn ours(reading: &str) -> Vec<(&str, bool)> {
        reading
            .split_whitespace()
            .map(|p| (p, !is_silence(p)))
            .collect()
    }

    /// A label file of `symbols`, 0.1 s each from 0.
    fn lab(symbols: &str) -> Vec<LabEntry> {
        symbols
            .split_whitespace()
            .enumerate()
            .map(|(k, s)| LabEntry {
                start_s: k as f64 * 0.1,
                end_s: (k + 1) as f64 * 0.1,
                symbol: s.to_string(),
            })
            .collect()
    }

    fn near(a: (f64, f64), b: (f64, f64)) -> bool {
        (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9
    }

    fn check_times(times: &[(f64, f64)], duration_s: f64) {
        let mut prev = 0.0;
        for &(s, e) in times {
            assert!(
                s.is_finite() && e.is_finite() && s >= prev - 1e-9 && e >= s,
                "{times:?}"
            );
            prev = e;
        }
        assert!(prev <= duration_s + 1e-9);
    }

    #[test]
    fn identical_labels_give_their_times() {
        let p = ours("sil k o N n i ch i w a sil");
        let l = lab("sil k o N n i ch i w a sil");
        let t = times_from_lab(&p, &l, 1.1).unwrap();
        assert!(near(t[1], (0.1, 0.2)) && near(t[9], (0.9, 1.0)) && near(t[10], (1.0, 1.1)));
    }

    #[test]
    fn jsut_style_variants_are_matched() {
        // Ours: "今日は" as k y o o w a, "です" with a devoiced U, a geminate cl.
        let p = ours("sil ky o o w a pau d e s U sil");
        // JSUT-like: long vowel as one phoneme, は as h a, devoiced vowel in lower case,
        // silB/silE and sp.
        let l = lab("silB ky o h a sp d e s u silE");
        let t = times_from_lab(&p, &l, 1.1).unwrap();
        check_times(&t, 1.1);
        // `o o` share the label's one `o` (0.2 to 0.3).
        assert!(
            (t[2].0 - 0.2).abs() < 1e-9 && (t[3].1 - 0.3).abs() < 1e-9,
            "{t:?}"
        );
        assert!((t[2].1 - 0.25).abs() < 1e-9);
        // w takes h's time.
        assert!(near(t[4], (0.3, 0.4)), "{t:?}");
        // U takes u's.
        assert!(near(t[10], (0.9, 1.0)), "{t:?}");
        // The pause takes sp's gap; the final silence the rest.
        assert!(near(t[6], (0.5, 0.6)) && near(t[11], (1.0, 1.1)), "{t:?}");
        // `e e` in the label against one `e` of ours; `q` against `cl`; full-context labels.
        let p = ours("sil s e N s e e k i cl t e sil");
        let l = lab("sil s e N s e e e k i q t e sil");
        let t = times_from_lab(&p, &l, 1.4).unwrap();
        check_times(&t, 1.4);
        let p = ours("sil k a sil");
        let l = lab("xx^xx-sil+k=a xx^sil-k+a=sil sil^k-a+sil=xx k^a-sil+xx=xx");
        let t = times_from_lab(&p, &l, 0.4).unwrap();
        assert!(near(t[1], (0.1, 0.2)), "{t:?}");
    }

    #[test]
    fn gross_disagreement_says_where() {
        let p = ours("sil k o N n i ch i w a pau a r i g a t o o sil");
        let l = lab("sil k o N n i ch i w a pau s a y o o n a r a sil");
        let err = times_from_lab(&p, &l, 2.1).unwrap_err().to_string();
        assert!(err.contains("disagree with the text from phoneme"), "{err}");
        assert!(err.contains("label time "), "{err}");
        // A label of another sentence entirely.
        let l = lab("sil m i z u g a n o m i t a i sil");
        assert!(times_from_lab(&p, &l, 2.1).is_err());
    }
}
