//! Synthetic utterances for the tests: plausible Tokyo-like moras, shapes, voicing and F0.
#![allow(dead_code)]

use omokage_f0model::style::{
    AccentPhraseShape, BreathGroupShape, NonLinguisticParams, SentenceShape, Span, Style,
};
use omokage_f0model::{FRAME_S, LinguisticInput, Mora, SpeakerParams, Tone};
use omokage_style_fit::{Utterance, voiced_vowel_mask};

/// Deterministic generator (64-bit LCG, top bits).
pub struct Lcg(pub u64);

impl Lcg {
    pub fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Approximately standard normal (sum of 12 uniforms).
    pub fn gauss(&mut self) -> f64 {
        (0..12).map(|_| self.uniform()).sum::<f64>() - 6.0
    }

    pub fn below(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n - 1)
    }
}

/// Moras, shape, phoneme segments `(start, end, is_vowel)` and frame count of one sentence.
pub struct Sentence {
    pub linguistic: LinguisticInput,
    pub shape: SentenceShape,
    pub segments: Vec<(f64, f64, bool)>,
    /// Frames where the sentence is silent or a voiceless consonant / devoiced mora.
    pub unvoiced: Vec<bool>,
    pub n_frames: usize,
}

fn span(a: f64, b: f64) -> Span {
    Span {
        start_s: a,
        end_s: b,
    }
}

/// A sentence of `n_bg` breath groups of 2-3 accent phrases of 3-6 moras each.
pub fn sentence(rng: &mut Lcg, n_bg: usize, question: bool) -> Sentence {
    let mut t = 0.15 + 0.1 * rng.uniform();
    let mut moras = Vec::new();
    let mut segments = Vec::new();
    let mut unvoiced_spans = Vec::new();
    let mut bgs = Vec::new();
    let mut phrases = Vec::new();
    for bg in 0..n_bg {
        if bg > 0 {
            t += 0.25 + 0.15 * rng.uniform();
        }
        let bg_start = t;
        let mut aps = Vec::new();
        for _ in 0..2 + rng.below(2) {
            let ap_start = t;
            let n_mora = 3 + rng.below(4);
            let accent = rng.below(n_mora + 1);
            for i in 0..n_mora {
                let tone = match accent {
                    0 => i > 0,
                    1 => i == 0,
                    a => i > 0 && i < a,
                };
                let d = 0.09 + 0.07 * rng.uniform();
                let (a, b) = (t, t + d);
                let vowel_only = rng.uniform() < 0.25;
                let c_end = if vowel_only { a } else { a + 0.35 * d };
                if !vowel_only {
                    segments.push((a, c_end, false));
                    if rng.uniform() < 0.5 {
                        unvoiced_spans.push((a, c_end));
                    }
                }
                segments.push((c_end, b, true));
                if rng.uniform() < 0.08 {
                    unvoiced_spans.push((a, b)); // devoiced mora
                }
                moras.push(Mora {
                    start_s: a,
                    end_s: b,
                    tone: if tone { Tone::High } else { Tone::Low },
                });
                t = b;
            }
            aps.push(span(ap_start, t));
            phrases.push(AccentPhraseShape {
                moras: moras.len() - n_mora..moras.len(),
                accent,
                breath_group: bg,
                ends_with_particle: n_mora.is_multiple_of(2),
            });
        }
        bgs.push(BreathGroupShape {
            span: span(bg_start, t),
            accent_phrases: aps,
        });
    }
    let speech_end = t;
    let n_frames = ((speech_end + 0.2) / FRAME_S).ceil() as usize;
    let final_mora = moras.last().map(|m| span(m.start_s, m.end_s));
    let mut unvoiced = vec![true; n_frames];
    for (k, u) in unvoiced.iter_mut().enumerate() {
        let tk = k as f64 * FRAME_S;
        let in_mora = moras.iter().any(|m| tk >= m.start_s && tk < m.end_s);
        let in_gap = unvoiced_spans.iter().any(|&(a, b)| tk >= a && tk < b);
        *u = !in_mora || in_gap;
    }
    Sentence {
        linguistic: LinguisticInput::new(moras).unwrap(),
        shape: SentenceShape {
            breath_groups: bgs,
            phrases,
            mora_sounds: Vec::new(),
            question,
            final_mora,
            n_frames,
        },
        segments,
        unvoiced,
        n_frames,
    }
}

/// Observed F0 from a model log-F0 with `jitter` relative noise and the sentence's unvoiced
/// frames, as an [`Utterance`] (model voicing = the sentence's voicing).
pub fn observe(s: &Sentence, ln_f0: &[f64], jitter: f64, rng: &mut Lcg) -> Utterance {
    let f0: Vec<f64> = ln_f0
        .iter()
        .zip(&s.unvoiced)
        .map(|(&l, &uv)| {
            let noise = jitter * rng.gauss();
            if uv { 0.0 } else { (l + noise).exp() }
        })
        .collect();
    let mask = voiced_vowel_mask(&s.segments, &f0);
    Utterance {
        linguistic: s.linguistic.clone(),
        shape: s.shape.clone(),
        n_frames: s.n_frames,
        voiced_vowel: mask,
        model_voiced: Some(s.unvoiced.iter().map(|u| !u).collect()),
        observed_f0_hz: f0,
    }
}

/// The model's log-F0 for a sentence under a style.
pub fn style_ln_f0(style: &Style, s: &Sentence) -> Vec<f64> {
    style.contour(&s.linguistic, &s.shape).unwrap().0.ln_f0
}

/// The test speaker "S": lower and slower-rising than the default, a stronger downtrend and a
/// higher question rise. `phrase_start` equals the default's (the gauge held by the fit).
pub fn style_s() -> Style {
    Style {
        name: "S".into(),
        description: String::new(),
        speaker: SpeakerParams {
            base_f0_hz: 160.0,
            rise_force: 0.30,
            fall_force: 0.20,
            rise_rate: 16.0,
            fall_rate: 30.0,
            lead_s: 0.045,
        },
        nonlinguistic: NonLinguisticParams {
            phrase_start: NonLinguisticParams::default().phrase_start,
            declination_per_s: 0.18,
            later_phrase_step: 0.07,
            accent_phrase_reset: 0.09,
            final_lowering: 0.15,
            question_rise: 0.70,
            question_rise_s: 0.12,
        },
        phrases: Default::default(),
    }
}

/// `count` utterances of `style`, every third a question, 1-2 breath groups, seeded by `seed`.
pub fn corpus(style: &Style, count: usize, seed: u64, jitter: f64) -> Vec<Utterance> {
    let mut rng = Lcg(seed);
    (0..count)
        .map(|i| {
            let s = sentence(&mut rng, 1 + i % 2, i % 3 == 2);
            let ln = style_ln_f0(style, &s);
            observe(&s, &ln, jitter, &mut rng)
        })
        .collect()
}

/// Mean of the reports' mean absolute relative deviation, %.
pub fn mean_abs(reports: &[omokage_style_fit::FitReport]) -> f64 {
    reports.iter().map(|r| r.mean_abs_rel_dev_pct).sum::<f64>() / reports.len() as f64
}
