//! The engine: dictionary and voice loaded once, shared by every call (CLI or server).

use std::path::Path;

use omokage_accent::{FrontEnd, Sentence, SentenceKind, Text, Tone as AccentTone};
use omokage_f0model::style::{
    AccentPhraseShape, BreathGroupShape, MoraSound, SentenceShape, Span, Style,
};
use omokage_f0model::{LinguisticInput, Mora as ToneMora, Tone as F0Tone};
use omokage_synth::{Plan, Voice};

/// Why a call failed.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// The text front end failed.
    #[error(transparent)]
    Text(#[from] omokage_accent::AccentError),
    /// The F0 model rejected its input.
    #[error("F0 model: {0}")]
    F0(#[from] omokage_f0model::F0Error),
    /// Synthesis failed.
    #[error(transparent)]
    Synth(#[from] omokage_synth::SynthError),
    /// An option is out of range, or inputs do not fit together.
    #[error("{0}")]
    Option(String),
    /// The F0 contour of a sentence left the plausible range of a voice.
    #[error("sentence {sentence} ({text:?}): {source}")]
    Contour {
        /// 1-based index of the sentence in the text.
        sentence: usize,
        /// The sentence, shortened for the message.
        text: String,
        /// What the F0 model produced there.
        source: omokage_f0model::F0Error,
    },
    /// F0 extraction failed.
    #[error(transparent)]
    Pitch(#[from] omokage_pitch::PitchError),
    /// Alignment failed.
    #[error("alignment: {0}")]
    Align(#[from] omokage_align::AlignError),
    /// Fitting failed.
    #[error("fit: {0}")]
    Fit(#[from] omokage_style_fit::FitError),
}

/// Options of one `say` call.
#[derive(Debug, Clone)]
pub struct SayOptions {
    /// The speaking style (speaker constants and non-linguistic rules).
    pub style: Style,
    /// Speaking rate: 1.0 = the voice's own, 2.0 = twice as fast (0.25 to 4).
    pub speed: f64,
    /// Pitch shift in semitones applied to the whole F0 contour (-24 to 24).
    pub pitch_shift_semitones: f64,
}

/// A phoneme with its time in the output, in seconds.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TimedPhoneme {
    /// HTS phoneme symbol (`sil`, `pau`, `a`, `k`, ...).
    pub symbol: String,
    /// Start, seconds from the start of the audio.
    pub start_s: f64,
    /// End, seconds.
    pub end_s: f64,
    /// Index into [`SpeechPlan::moras`], `None` for silences.
    pub mora: Option<usize>,
}

/// A mora with its time and tone in the output.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TimedMora {
    /// Katakana reading.
    pub kana: String,
    /// `H` or `L`.
    pub tone: char,
    /// Start, seconds.
    pub start_s: f64,
    /// End, seconds.
    pub end_s: f64,
    /// Index of its sentence.
    pub sentence: usize,
}

/// A planned utterance: every phoneme's time and the F0 contour are fixed, no audio yet.
pub struct SpeechPlan {
    sentences: Vec<(Plan, Vec<f64>)>,
    /// Phoneme times over the whole text.
    pub phonemes: Vec<TimedPhoneme>,
    /// Mora times over the whole text.
    pub moras: Vec<TimedMora>,
    /// Model F0 per frame in Hz over the whole text, 0 on unvoiced frames.
    pub f0_hz: Vec<f64>,
    /// Frame period, seconds.
    pub frame_s: f64,
    /// Output sample rate, Hz.
    pub sample_rate_hz: u32,
}

impl SpeechPlan {
    /// Duration of the audio the plan will produce, in seconds.
    pub fn duration_s(&self) -> f64 {
        self.f0_hz.len() as f64 * self.frame_s
    }

    /// A plan that only carries phoneme times (e.g. a recording's alignment), for driving
    /// the face: no synthesis behind it, so no F0 and nothing to speak.
    pub fn from_phonemes(phonemes: Vec<TimedPhoneme>, sample_rate_hz: u32) -> SpeechPlan {
        SpeechPlan {
            sentences: Vec::new(),
            phonemes,
            moras: Vec::new(),
            f0_hz: Vec::new(),
            frame_s: omokage_f0model::FRAME_S,
            sample_rate_hz,
        }
    }

    /// The F0 the HTS voice itself would have used, per frame in Hz (0 on unvoiced frames):
    /// a reference to compare styles against.
    pub fn voice_f0_hz(&self) -> Vec<f64> {
        self.sentences
            .iter()
            .flat_map(|(plan, _)| plan.hts_ln_f0.iter().map(|v| v.map_or(0.0, f64::exp)))
            .collect()
    }
}

/// Synthesized speech with its plan.
pub struct Speech {
    /// The plan it was made from (phoneme times, F0).
    pub plan: SpeechPlan,
    /// Mono samples in [-1, 1] at `plan.sample_rate_hz`.
    pub samples: Vec<f32>,
}

/// The text front end and one voice, loaded once.
pub struct Engine {
    front: FrontEnd,
    voice: Voice,
}

impl Engine {
    /// Loads the dictionary folder and the `.htsvoice` file.
    pub fn load(dictionary_dir: &Path, voice_file: &Path) -> Result<Engine, EngineError> {
        Ok(Engine {
            front: FrontEnd::load(dictionary_dir)?,
            voice: Voice::load(voice_file)?,
        })
    }

    /// Builds an engine from parts already loaded.
    pub fn from_parts(front: FrontEnd, voice: Voice) -> Engine {
        Engine { front, voice }
    }

    /// The text front end.
    pub fn front_end(&self) -> &FrontEnd {
        &self.front
    }

    /// The voice.
    pub fn voice(&self) -> &Voice {
        &self.voice
    }

    /// Analyses and plans a text: phoneme durations, mora times and the F0 contour of every
    /// sentence, before any audio (the paper's plan-then-speak order).
    pub fn plan(&self, text: &str, options: &SayOptions) -> Result<SpeechPlan, EngineError> {
        check_options(options)?;
        let analysed = self.front.analyze(text)?;
        self.plan_text(&analysed, options)
    }

    /// Plans an analysed text (see [`Engine::plan`]).
    pub fn plan_text(&self, text: &Text, options: &SayOptions) -> Result<SpeechPlan, EngineError> {
        check_options(options)?;
        let frame_s = self.voice.frame_s();
        let shift = options.pitch_shift_semitones * std::f64::consts::LN_2 / 12.0;
        let mut out = SpeechPlan {
            sentences: Vec::with_capacity(text.sentences.len()),
            phonemes: Vec::new(),
            moras: Vec::new(),
            f0_hz: Vec::new(),
            frame_s,
            sample_rate_hz: self.voice.sample_rate_hz(),
        };
        for (index, sentence) in text.sentences.iter().enumerate() {
            let plan = self.voice.plan(sentence.labels(), options.speed)?;
            let offset_s = out.f0_hz.len() as f64 * frame_s;
            let timing = SentenceTiming::new(sentence, &plan, frame_s);
            let ln_f0 = sentence_ln_f0(sentence, &timing, &plan, &options.style, shift).map_err(
                |e| match e {
                    EngineError::F0(
                        source @ omokage_f0model::F0Error::ContourOutOfRange { .. },
                    ) => EngineError::Contour {
                        sentence: index + 1,
                        text: shorten(&sentence.text),
                        source,
                    },
                    other => other,
                },
            )?;

            let mora_base = out.moras.len();
            for (m, mora) in sentence.moras.iter().enumerate() {
                out.moras.push(TimedMora {
                    kana: mora.kana.clone(),
                    tone: mora.tone.letter(),
                    start_s: offset_s + timing.mora[m].start_s,
                    end_s: offset_s + timing.mora[m].end_s,
                    sentence: index,
                });
            }
            for (p, ph) in sentence.phonemes.iter().enumerate() {
                out.phonemes.push(TimedPhoneme {
                    symbol: ph.symbol.clone(),
                    start_s: offset_s + timing.phoneme[p].start_s,
                    end_s: offset_s + timing.phoneme[p].end_s,
                    mora: ph.mora.map(|m| m + mora_base),
                });
            }
            out.f0_hz.extend(
                ln_f0
                    .iter()
                    .zip(&plan.voiced)
                    .map(|(v, &voiced)| if voiced { v.exp() } else { 0.0 }),
            );
            out.sentences.push((plan, ln_f0));
        }
        Ok(out)
    }

    /// Vocodes a plan into audio.
    pub fn speak(&self, plan: SpeechPlan) -> Result<Speech, EngineError> {
        self.speak_with_progress(plan, &mut |_, _| {})
    }

    /// Vocodes a plan, calling `progress(done, total)` after each sentence.
    pub fn speak_with_progress(
        &self,
        plan: SpeechPlan,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Speech, EngineError> {
        let samples = self.vocode(&plan, progress)?;
        Ok(Speech { plan, samples })
    }

    /// The audio of a plan, without giving the plan up (so that a video can be rendered
    /// from its phoneme times meanwhile): mono samples in [-1, 1] at
    /// `plan.sample_rate_hz`, `plan.duration_s()` long. Calls `progress(done, total)` after
    /// each sentence.
    pub fn vocode(
        &self,
        plan: &SpeechPlan,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Vec<f32>, EngineError> {
        let total = plan.sentences.len();
        let mut samples = Vec::with_capacity(plan.f0_hz.len() * self.voice.frame_samples());
        // Sentences are synthesized independently: on the cores there are, each thread
        // taking the next sentence not yet taken; the audio is joined in sentence order.
        let threads = std::thread::available_parallelism()
            .map_or(1, |p| p.get())
            .min(MAX_SPEAK_THREADS)
            .min(total);
        if threads <= 1 {
            for (i, (sentence_plan, ln_f0)) in plan.sentences.iter().enumerate() {
                samples.extend(self.voice.speak(sentence_plan, ln_f0)?);
                progress(i + 1, total);
            }
            return Ok(samples);
        }
        let next = std::sync::atomic::AtomicUsize::new(0);
        let mut parts: Vec<Option<Vec<f32>>> = vec![None; total];
        let mut failed = None;
        std::thread::scope(|scope| {
            let (tx, rx) = std::sync::mpsc::channel();
            for _ in 0..threads {
                let (tx, next, sentences) = (tx.clone(), &next, &plan.sentences);
                scope.spawn(move || {
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        let Some((sentence_plan, ln_f0)) = sentences.get(i) else {
                            break;
                        };
                        if tx
                            .send((i, self.voice.speak(sentence_plan, ln_f0)))
                            .is_err()
                        {
                            break;
                        }
                    }
                });
            }
            drop(tx);
            let mut done = 0;
            for (i, result) in rx {
                match result {
                    Ok(audio) => parts[i] = Some(audio),
                    Err(e) => {
                        // the others stop at their next sentence
                        next.store(total, std::sync::atomic::Ordering::Relaxed);
                        failed.get_or_insert(e);
                    }
                }
                done += 1;
                progress(done, total);
            }
        });
        if let Some(e) = failed {
            return Err(e.into());
        }
        for audio in parts.into_iter().flatten() {
            samples.extend(audio);
        }
        Ok(samples)
    }

    /// Plans and speaks a text in one call.
    pub fn say(&self, text: &str, options: &SayOptions) -> Result<Speech, EngineError> {
        let plan = self.plan(text, options)?;
        self.speak(plan)
    }
}

impl SayOptions {
    /// Speech in `style` at the voice's own speaking rate, without pitch shift.
    pub fn new(style: Style) -> SayOptions {
        SayOptions {
            style,
            speed: 1.0,
            pitch_shift_semitones: 0.0,
        }
    }

    /// Checks the ranges of speed and pitch shift, and the style.
    pub fn validate(&self) -> Result<(), EngineError> {
        check_options(self)
    }
}

fn check_options(options: &SayOptions) -> Result<(), EngineError> {
    if !(0.25..=4.0).contains(&options.speed) {
        return Err(EngineError::Option(format!(
            "speed {} is out of range (0.25 to 4)",
            options.speed
        )));
    }
    if !(-24.0..=24.0).contains(&options.pitch_shift_semitones) {
        return Err(EngineError::Option(format!(
            "pitch shift {} semitones is out of range (-24 to 24)",
            options.pitch_shift_semitones
        )));
    }
    options.style.validate()?;
    Ok(())
}

/// Most threads [`Engine::speak_with_progress`] synthesizes sentences on.
pub const MAX_SPEAK_THREADS: usize = 4;

/// Start and end of one unit, seconds from the sentence start.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Times {
    pub(crate) start_s: f64,
    pub(crate) end_s: f64,
}

/// Times of a sentence's phonemes and moras.
pub(crate) struct SentenceTiming {
    pub(crate) phoneme: Vec<Times>,
    pub(crate) mora: Vec<Times>,
    pub(crate) frames: usize,
}

impl SentenceTiming {
    /// From the plan's phoneme durations.
    fn new(sentence: &Sentence, plan: &Plan, frame_s: f64) -> SentenceTiming {
        let mut t = 0usize;
        let phoneme: Vec<Times> = plan
            .phoneme_frames
            .iter()
            .map(|&n| {
                let start = t;
                t += n;
                Times {
                    start_s: start as f64 * frame_s,
                    end_s: t as f64 * frame_s,
                }
            })
            .collect();
        SentenceTiming::from_phonemes(sentence, phoneme, t)
    }

    /// From phoneme times (one per phoneme of the sentence) over `frames` frames.
    pub(crate) fn from_phonemes(
        sentence: &Sentence,
        phoneme: Vec<Times>,
        frames: usize,
    ) -> SentenceTiming {
        let mora = sentence
            .moras
            .iter()
            .map(|m| {
                // Every mora has at least one phoneme (a vowel, N, cl, or a long-vowel copy).
                let first = phoneme[m.phonemes.start];
                let last = phoneme[m.phonemes.end.max(m.phonemes.start + 1) - 1];
                Times {
                    start_s: first.start_s,
                    end_s: last.end_s,
                }
            })
            .collect();
        SentenceTiming {
            phoneme,
            mora,
            frames,
        }
    }
}

/// The linguistic input (H/L moras with their times) and the structure a style needs, for a
/// sentence with the given timing.
pub(crate) fn sentence_inputs(
    sentence: &Sentence,
    timing: &SentenceTiming,
) -> Result<(LinguisticInput, SentenceShape), EngineError> {
    let moras = sentence
        .moras
        .iter()
        .zip(&timing.mora)
        .map(|(m, t)| ToneMora {
            start_s: t.start_s,
            end_s: t.end_s,
            tone: match m.tone {
                AccentTone::High => F0Tone::High,
                AccentTone::Low => F0Tone::Low,
            },
        })
        .collect();
    let linguistic = LinguisticInput::new(moras)?;
    let span_of = |r: &std::ops::Range<usize>| -> Option<Span> {
        if r.is_empty() {
            return None;
        }
        Some(Span {
            start_s: timing.mora[r.start].start_s,
            end_s: timing.mora[r.end - 1].end_s,
        })
    };
    let breath_groups = sentence
        .breath_groups
        .iter()
        .filter_map(|bg| {
            let aps: Vec<Span> = sentence.accent_phrases[bg.accent_phrases.clone()]
                .iter()
                .filter_map(|ap| span_of(&ap.moras))
                .collect();
            let span = Span {
                start_s: aps.first()?.start_s,
                end_s: aps.last()?.end_s,
            };
            Some(BreathGroupShape {
                span,
                accent_phrases: aps,
            })
        })
        .collect();
    let phrases = sentence
        .accent_phrases
        .iter()
        .filter(|ap| !ap.moras.is_empty())
        .map(|ap| AccentPhraseShape {
            moras: ap.moras.clone(),
            accent: ap.accent,
            breath_group: ap.breath_group,
            ends_with_particle: ap
                .words
                .clone()
                .rfind(|&w| !sentence.words[w].moras.is_empty())
                .is_some_and(|w| sentence.words[w].part_of_speech == "助詞"),
        })
        .collect();
    let mora_sounds = sentence
        .moras
        .iter()
        .map(|m| mora_sound(&sentence.phonemes[m.phonemes.clone()]))
        .collect();
    let shape = SentenceShape {
        breath_groups,
        phrases,
        mora_sounds,
        question: sentence.kind == SentenceKind::Question,
        final_mora: span_of(&(sentence.moras.len() - 1..sentence.moras.len())),
        n_frames: timing.frames,
    };
    Ok((linguistic, shape))
}

/// The sounds of a mora from its phonemes (HTS symbols; devoiced vowels in capitals).
fn mora_sound(phonemes: &[omokage_accent::Phoneme]) -> MoraSound {
    const VOICELESS: &[&str] = &[
        "k", "ky", "kw", "s", "sh", "t", "ts", "ty", "ch", "h", "hy", "f", "p", "py",
    ];
    const VOICED: &[&str] = &[
        "g", "gy", "gw", "z", "j", "d", "dy", "b", "by", "v", "m", "my", "n", "ny", "r", "ry", "w",
        "y",
    ];
    let first = phonemes.first().map_or("", |p| p.symbol.as_str());
    let last = phonemes.last().map_or("", |p| p.symbol.as_str());
    MoraSound {
        close_vowel: matches!(last, "i" | "u" | "I" | "U"),
        voiceless_onset: phonemes.len() > 1 && VOICELESS.contains(&first),
        voiced_onset: phonemes.len() > 1 && VOICED.contains(&first),
        special: matches!(last, "N" | "cl"),
    }
}

/// At most 40 characters of `text` (an ellipsis marks a cut), for messages.
fn shorten(text: &str) -> String {
    let mut out: String = text.chars().take(40).collect();
    if text.chars().nth(40).is_some() {
        out.push('…');
    }
    out
}

/// Our model's log-F0 (natural log of Hz) for every frame of a planned sentence, checked to
/// stay within [`omokage_f0model::PLAUSIBLE_F0_HZ`] on the voiced frames.
fn sentence_ln_f0(
    sentence: &Sentence,
    timing: &SentenceTiming,
    plan: &Plan,
    style: &Style,
    shift: f64,
) -> Result<Vec<f64>, EngineError> {
    let (linguistic, shape) = sentence_inputs(sentence, timing)?;
    let (contour, nonlinguistic) = style.contour(&linguistic, &shape)?;
    debug_assert_eq!(contour.ln_f0.len(), plan.frames());
    contour.check_range(
        &style.speaker,
        &nonlinguistic,
        shift,
        omokage_f0model::PLAUSIBLE_F0_HZ,
        |k| plan.voiced.get(k).copied().unwrap_or(true),
    )?;
    Ok(contour.ln_f0.iter().map(|v| v + shift).collect())
}
