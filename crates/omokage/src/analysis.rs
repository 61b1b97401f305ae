//! Analysis of a recording for analysis-by-synthesis (paper §3.4): its F0, its phoneme and
//! mora times (from an HTK label file, or by aligning it to our own synthesis of the same
//! text), and the fitting input that `omokage-style-fit` takes.

use omokage_accent::{Sentence, Text};
use omokage_align::{AlignConfig, AlignReport, LabEntry, MfccConfig, align_audio};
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

/// Symbols equal up to devoicing (our front end may devoice a vowel the speaker voiced).
fn same_phoneme(a: &str, b: &str) -> bool {
    a == b || (a.len() == 1 && a.eq_ignore_ascii_case(b))
}

fn is_silence(symbol: &str) -> bool {
    matches!(symbol, "sil" | "pau" | "sp" | "silB" | "silE")
}

/// Phoneme times from a label file for a phoneme list of `(symbol, spoken)` (spoken: not a
/// silence): the spoken phonemes must match the label's non-silent entries one to one
/// (devoicing aside); silences take the gaps between them (of two silences in a row, the
/// first takes the gap and the second is empty).
fn times_from_lab(
    phonemes: &[(&str, bool)],
    lab: &[LabEntry],
    duration_s: f64,
) -> Result<Vec<(f64, f64)>, EngineError> {
    let spoken: Vec<&LabEntry> = lab.iter().filter(|e| !is_silence(&e.symbol)).collect();
    let ours: Vec<usize> = (0..phonemes.len()).filter(|&i| phonemes[i].1).collect();
    if spoken.len() != ours.len()
        || !spoken
            .iter()
            .zip(&ours)
            .all(|(e, &i)| same_phoneme(&e.symbol, phonemes[i].0))
    {
        let theirs: Vec<&str> = spoken.iter().map(|e| e.symbol.as_str()).collect();
        let mine: Vec<&str> = ours.iter().map(|&i| phonemes[i].0).collect();
        return Err(EngineError::Option(format!(
            "the label file's phonemes do not match the text: label has [{}], the text reads [{}]",
            theirs.join(" "),
            mine.join(" ")
        )));
    }
    let mut times = vec![(f64::NAN, f64::NAN); phonemes.len()];
    for (e, &i) in spoken.iter().zip(&ours) {
        times[i] = (e.start_s, e.end_s);
    }
    // Silences: from the previous phoneme's end to the next one's start.
    for i in 0..times.len() {
        if !phonemes[i].1 {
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
/// 500 cents (a fourth plus) away from the median of the voiced frames within ±25 ms of it.
/// Such jumps (halving, doubling) are tracker errors, and one of them weighs as much in the
/// mean relative deviation as dozens of good frames.
fn without_jumps(f0_hz: &[f64]) -> Vec<f64> {
    const RADIUS: usize = 5;
    let mut out = f0_hz.to_vec();
    let mut window = Vec::with_capacity(2 * RADIUS + 1);
    for (k, v) in out.iter_mut().enumerate() {
        if *v <= 0.0 {
            continue;
        }
        window.clear();
        let lo = k.saturating_sub(RADIUS);
        let hi = (k + RADIUS + 1).min(f0_hz.len());
        window.extend(f0_hz[lo..hi].iter().copied().filter(|&f| f > 0.0));
        window.sort_by(f64::total_cmp);
        let median = window[window.len() / 2];
        if (1200.0 * (*v / median).log2()).abs() > 500.0 {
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

impl Engine {
    /// Our synthesis (`plan`, the reference) aligned to the recording: per phoneme of the
    /// plan, its (start, end) in the recording, seconds.
    fn align_to_reference(
        &self,
        audio: &Audio,
        plan: SpeechPlan,
    ) -> Result<(Vec<(f64, f64)>, AlignReport), EngineError> {
        let reference_phonemes = plan.phonemes.clone();
        let reference = self.speak(plan)?;
        let ref_samples: Vec<f64> = reference.samples.iter().map(|&x| x as f64).collect();
        let mut bounds: Vec<f64> = reference_phonemes.iter().map(|p| p.start_s).collect();
        bounds.push(reference_phonemes.last().map_or(0.0, |p| p.end_s));
        let aligned = align_audio(
            &audio.samples,
            audio.sample_rate_hz,
            &ref_samples,
            reference.plan.sample_rate_hz,
            &bounds,
            &MfccConfig::default(),
            &AlignConfig::default(),
        )?;
        let b = &aligned.boundaries_s;
        let times = (0..reference_phonemes.len())
            .map(|i| (b[i], b[i + 1]))
            .collect();
        Ok((times, aligned.report))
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
        let plan = self.plan_text(analysed, &SayOptions::new(style.clone()))?;
        let planned = plan.phonemes.clone();
        let (times, alignment) = match timing {
            TimingSource::Lab(lab) => {
                let phonemes: Vec<(&str, bool)> = planned
                    .iter()
                    .map(|p| (p.symbol.as_str(), p.mora.is_some()))
                    .collect();
                (times_from_lab(&phonemes, lab, audio.duration_s())?, None)
            }
            TimingSource::Align => {
                let (times, report) = self.align_to_reference(audio, plan)?;
                (times, Some(report))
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

    /// [`Engine::prepare_recording`] of an analysed transcript of one sentence.
    fn prepare_one(
        &self,
        audio: &Audio,
        analysed: Text,
        timing: TimingSource<'_>,
        style: &Style,
    ) -> Result<PreparedRecording, EngineError> {
        let timed = self.time_text(audio, &analysed, timing, style)?;
        let sentence = analysed
            .sentences
            .into_iter()
            .next()
            .ok_or_else(|| EngineError::Option("the transcript has no sentence".to_string()))?;
        let f0 = extract_f0(audio, &PitchConfig::default())?;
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
        let timed = self.time_text(audio, &analysed, timing, style)?;
        let f0 = extract_f0(audio, &PitchConfig::default())?;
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
