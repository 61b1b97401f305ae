//! Edits of an analysed sentence: a user's changes to the linguistic input (the High/Low of
//! a mora, where accent phrases start), as a pitch editor makes them.
//!
//! The edits change what the F0 model sees (the moras' tones and the accent phrases the
//! non-linguistic rules reset at). The HTS labels stay those of the text as analysed, so
//! phoneme durations and the voice's spectrum do not follow an edit; the pitch does, since
//! the F0 is always ours.

use crate::{AccentError, AccentPhrase, Sentence, Tone, tone_pattern};

impl Sentence {
    /// The first mora (index into [`Sentence::moras`]) of every accent phrase, in order.
    pub fn accent_phrase_starts(&self) -> Vec<usize> {
        self.accent_phrases
            .iter()
            .map(|ap| ap.moras.start)
            .collect()
    }

    /// The moras' tones as a string of `H` and `L`, one letter per mora.
    pub fn tone_letters(&self) -> String {
        self.moras.iter().map(|m| m.tone.letter()).collect()
    }

    /// Sets the tone of every mora from a string of `H`/`L` letters (one per mora; case is
    /// ignored). The accent phrases stay; each one's accent type is read again from its new
    /// tones (see [`Sentence::set_accent_phrase_starts`]).
    pub fn set_tones(&mut self, letters: &str) -> Result<(), AccentError> {
        let tones: Vec<Tone> = letters
            .chars()
            .filter(|c| !c.is_whitespace())
            .map(|c| match c.to_ascii_uppercase() {
                'H' => Ok(Tone::High),
                'L' => Ok(Tone::Low),
                other => {
                    Err(self.edit_error(format!("tone {other:?} in {letters:?} is not H or L")))
                }
            })
            .collect::<Result<_, _>>()?;
        if tones.len() != self.moras.len() {
            return Err(self.edit_error(format!(
                "{} tones given for its {} moras ({})",
                tones.len(),
                self.moras.len(),
                self.kana()
            )));
        }
        for (m, t) in self.moras.iter_mut().zip(tones) {
            m.tone = t;
        }
        for ap in &mut self.accent_phrases {
            let tones: Vec<Tone> = self.moras[ap.moras.clone()]
                .iter()
                .map(|m| m.tone)
                .collect();
            ap.accent = nucleus(&tones);
        }
        Ok(())
    }

    /// Regroups the moras into accent phrases starting at `starts` (mora indices; any
    /// order, duplicates ignored). The first mora and the first mora after every pause
    /// always start a phrase, whether listed or not. A phrase whose moras did not change
    /// keeps its tones; a new phrase takes the Tokyo pattern of its accent, which is read
    /// from its moras' current tones (the first High mora followed by a Low one is the
    /// nucleus; none: flat).
    pub fn set_accent_phrase_starts(&mut self, starts: &[usize]) -> Result<(), AccentError> {
        let n = self.moras.len();
        if let Some(&bad) = starts.iter().find(|&&s| s >= n) {
            return Err(self.edit_error(format!(
                "an accent phrase cannot start at mora {bad}: the sentence has {n} moras \
                 (0 to {})",
                n.saturating_sub(1)
            )));
        }
        let mut cuts: Vec<usize> = starts.to_vec();
        for bg in &self.breath_groups {
            if let Some(ap) = self.accent_phrases.get(bg.accent_phrases.start) {
                cuts.push(ap.moras.start);
            }
        }
        cuts.push(0);
        cuts.sort_unstable();
        cuts.dedup();
        let old = std::mem::take(&mut self.accent_phrases);
        let mut phrases = Vec::with_capacity(cuts.len());
        for (k, &start) in cuts.iter().enumerate() {
            let end = cuts.get(k + 1).copied().unwrap_or(n);
            let moras = start..end;
            let first_old = &old[self.moras[start].accent_phrase];
            let last_old = &old[self.moras[end - 1].accent_phrase];
            let kept = old.iter().find(|ap| ap.moras == moras);
            let accent = match kept {
                Some(ap) => ap.accent,
                None => {
                    let tones: Vec<Tone> =
                        self.moras[moras.clone()].iter().map(|m| m.tone).collect();
                    let accent = nucleus(&tones);
                    for (m, t) in self.moras[moras.clone()]
                        .iter_mut()
                        .zip(tone_pattern(moras.len(), accent))
                    {
                        m.tone = t;
                    }
                    accent
                }
            };
            let word_of = |mora: usize| {
                self.words
                    .iter()
                    .position(|w| w.moras.contains(&mora))
                    .unwrap_or(0)
            };
            phrases.push(AccentPhrase {
                accent,
                // The phrase that ends where an interrogative one ended is the question's.
                interrogative: last_old.interrogative && last_old.moras.end == end,
                words: word_of(start)..word_of(end - 1) + 1,
                moras,
                breath_group: first_old.breath_group,
            });
        }
        for (k, ap) in phrases.iter().enumerate() {
            for m in &mut self.moras[ap.moras.clone()] {
                m.accent_phrase = k;
            }
        }
        for (b, bg) in self.breath_groups.iter_mut().enumerate() {
            let first = phrases
                .iter()
                .position(|ap| ap.breath_group == b)
                .unwrap_or(0);
            let last = phrases
                .iter()
                .rposition(|ap| ap.breath_group == b)
                .unwrap_or(0);
            bg.accent_phrases = first..last + 1;
        }
        self.accent_phrases = phrases;
        Ok(())
    }

    /// The sentence's reading, in katakana.
    pub fn kana(&self) -> String {
        self.moras.iter().map(|m| m.kana.as_str()).collect()
    }

    fn edit_error(&self, message: String) -> AccentError {
        AccentError::Edit {
            sentence: self.text.clone(),
            message,
        }
    }
}

/// The accent type that tones show: the 1-based position of the first High mora followed by
/// a Low one; a phrase of one High mora is accented on it (1); otherwise 0 (flat).
fn nucleus(tones: &[Tone]) -> usize {
    if tones == [Tone::High] {
        return 1;
    }
    tones
        .windows(2)
        .position(|w| w[0] == Tone::High && w[1] == Tone::Low)
        .map_or(0, |i| i + 1)
}
