//! Japanese text front end: text -> sentences -> breath groups -> accent phrases -> moras.
//!
//! Every mora carries its reading, its phonemes and its relative pitch (High/Low) under the
//! Tokyo accent of Open JTalk's dictionary: this is the paper's *linguistic information*.
//! The same analysis also yields the HTS full-context labels the synthesizer needs, one per
//! phoneme, so that a phoneme's time from the synthesizer can be traced back to its mora.
//!
//! The morphological analysis, reading rules (numbers, Latin letters, symbols) and accent
//! phrase rules are those of `jpreprocess`, a Rust port of Open JTalk's front end.

mod edit;
mod normalize;
mod split;
mod tone;

use std::ops::Range;
use std::path::Path;

use jpreprocess::{DefaultTokenizer, JPreprocess};
use jpreprocess_core::pronunciation::phoneme::Consonant;
use jpreprocess_core::pronunciation::{Mora as JMora, Pronunciation};
use jpreprocess_jpcommon::{Utterance, utterance_to_features};
use jpreprocess_njd::NJDNode;
use serde::Serialize;

pub use normalize::{escape_invisible, for_analysis, is_invisible};
pub use split::{MAX_SENTENCE_CHARS, MAX_TEXT_CHARS, split_sentences};
pub use tone::{Tone, tone_pattern};

/// Errors of the text front end.
#[derive(Debug, thiserror::Error)]
pub enum AccentError {
    /// The dictionary folder could not be loaded.
    #[error("cannot load the dictionary at {path}: {message}")]
    Dictionary {
        /// The folder that was tried.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// The text is empty or only white space.
    #[error("the text is empty")]
    EmptyText,
    /// The text is longer than [`MAX_TEXT_CHARS`].
    #[error("the text has {chars} characters; at most {max} are accepted in one call")]
    TooLong {
        /// Characters in the text.
        chars: usize,
        /// The limit.
        max: usize,
    },
    /// Nothing in the text can be read aloud (no mora at all).
    #[error("nothing in the text can be spoken (no Japanese reading found in {text:?})")]
    NothingSpeakable {
        /// The text, shortened for the message.
        text: String,
    },
    /// An edit of a sentence's tones or accent phrases does not fit the sentence.
    #[error("cannot edit {sentence:?}: {message}")]
    Edit {
        /// The sentence.
        sentence: String,
        /// What does not fit.
        message: String,
    },
    /// The analyser failed on a sentence.
    #[error("cannot analyse {sentence:?}: {message}")]
    Analysis {
        /// The sentence.
        sentence: String,
        /// What went wrong.
        message: String,
    },
}

/// The kind of sentence, which decides how it ends in pitch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SentenceKind {
    /// Ends in a fall.
    Statement,
    /// Ends with a question mark: the last accent phrase is interrogative (final rise).
    Question,
}

/// One mora: the unit of Japanese rhythm and of the linguistic input.
#[derive(Debug, Clone, Serialize)]
pub struct Mora {
    /// Katakana reading; an unvoiced (devoiced) mora ends with `’`.
    pub kana: String,
    /// Indices into [`Sentence::phonemes`] of this mora's phonemes (a long-vowel mark repeats
    /// the previous vowel as its own phoneme).
    pub phonemes: Range<usize>,
    /// Relative pitch from the Tokyo accent.
    pub tone: Tone,
    /// False when the mora's vowel is devoiced.
    pub voiced: bool,
    /// Index into [`Sentence::accent_phrases`].
    pub accent_phrase: usize,
}

/// A word as the dictionary segmented it.
#[derive(Debug, Clone, Serialize)]
pub struct Word {
    /// The word as written (normalised to full width).
    pub surface: String,
    /// Its pronunciation in katakana.
    pub pronunciation: String,
    /// Major part of speech (名詞, 助詞, ...).
    pub part_of_speech: String,
    /// Indices into [`Sentence::moras`].
    pub moras: Range<usize>,
}

/// An accent phrase: a stretch with at most one accent nucleus (downstep).
#[derive(Debug, Clone, Serialize)]
pub struct AccentPhrase {
    /// Accent type: 0 = flat (heiban), n = the pitch falls after the n-th mora.
    pub accent: usize,
    /// True for the phrase right before a question mark.
    pub interrogative: bool,
    /// Indices into [`Sentence::words`].
    pub words: Range<usize>,
    /// Indices into [`Sentence::moras`].
    pub moras: Range<usize>,
    /// Index into [`Sentence::breath_groups`].
    pub breath_group: usize,
}

/// A breath group: accent phrases spoken without a pause (pauses come at commas).
#[derive(Debug, Clone, Serialize)]
pub struct BreathGroup {
    /// Indices into [`Sentence::accent_phrases`].
    pub accent_phrases: Range<usize>,
}

/// One phoneme as the synthesizer sees it, in utterance order.
#[derive(Debug, Clone, Serialize)]
pub struct Phoneme {
    /// HTS phoneme symbol (`sil`, `pau`, `a`, `k`, `N`, `cl`, unvoiced vowels in capitals).
    pub symbol: String,
    /// The mora it belongs to (index into [`Sentence::moras`]); `None` for `sil` and `pau`.
    pub mora: Option<usize>,
}

/// One analysed sentence.
#[derive(Debug, Clone, Serialize)]
pub struct Sentence {
    /// The sentence text as given.
    pub text: String,
    /// Statement or question.
    pub kind: SentenceKind,
    /// Breath groups in order.
    pub breath_groups: Vec<BreathGroup>,
    /// Accent phrases in order.
    pub accent_phrases: Vec<AccentPhrase>,
    /// Words in order.
    pub words: Vec<Word>,
    /// Moras in order.
    pub moras: Vec<Mora>,
    /// Phonemes in order, one per entry of [`Sentence::labels`].
    pub phonemes: Vec<Phoneme>,
    #[serde(skip)]
    labels: Vec<jlabel::Label>,
}

impl Sentence {
    /// HTS full-context labels, one per phoneme of [`Sentence::phonemes`].
    pub fn labels(&self) -> &[jlabel::Label] {
        &self.labels
    }

    /// The mora's position (0-based) inside its accent phrase.
    pub fn position_in_phrase(&self, mora: usize) -> usize {
        let ap = &self.accent_phrases[self.moras[mora].accent_phrase];
        mora - ap.moras.start
    }
}

/// A whole analysed text.
#[derive(Debug, Clone, Serialize)]
pub struct Text {
    /// Sentences that have something to speak, in order.
    pub sentences: Vec<Sentence>,
}

/// The front end: the dictionary, loaded once.
pub struct FrontEnd {
    jpreprocess: JPreprocess<DefaultTokenizer>,
}

impl FrontEnd {
    /// Loads a jpreprocess dictionary folder (built by `omokage-data`).
    pub fn load(dictionary_dir: &Path) -> Result<FrontEnd, AccentError> {
        // The two large parts (about 70 MB: the prefix dictionary and the connection
        // costs) are mapped, not read: a process that speaks one sentence touches a few
        // pages of them. The cache writes its files whole and renames them into place, so
        // a mapped file is never changed under a running process.
        let dict = lindera_dictionary::dictionary::Dictionary::load_from_path_with_options(
            dictionary_dir,
            true,
        )
        .map_err(|e| AccentError::Dictionary {
            path: dictionary_dir.display().to_string(),
            message: e.to_string(),
        })?;
        Ok(FrontEnd {
            jpreprocess: JPreprocess::with_dictionaries(dict, None),
        })
    }

    /// Analyses a text: splits it into sentences and each into accent phrases and moras.
    ///
    /// Sentences with nothing to speak (only symbols, say) are dropped; if none is left the
    /// result is [`AccentError::NothingSpeakable`].
    pub fn analyze(&self, text: &str) -> Result<Text, AccentError> {
        if text.trim().is_empty() {
            return Err(AccentError::EmptyText);
        }
        let chars = text.chars().count();
        if chars > MAX_TEXT_CHARS {
            return Err(AccentError::TooLong {
                chars,
                max: MAX_TEXT_CHARS,
            });
        }
        let mut sentences = Vec::new();
        for piece in split_sentences(text) {
            if let Some(s) = self.analyze_sentence(&piece)? {
                sentences.push(s);
            }
        }
        if sentences.is_empty() {
            let shown: String = text.chars().take(40).collect();
            return Err(AccentError::NothingSpeakable { text: shown });
        }
        Ok(Text { sentences })
    }

    /// Analyses one sentence (no splitting). `Ok(None)` when it has no mora.
    ///
    /// As Open JTalk does, what cannot be pronounced is skipped rather than refused: invisible
    /// and control characters are removed first (see [`for_analysis`]), symbols without a
    /// reading say nothing, and a long-vowel mark with no vowel to lengthen (at the start, or
    /// right after a pause, as in the kaomoji `(^ー^)`) is dropped.
    pub fn analyze_sentence(&self, sentence: &str) -> Result<Option<Sentence>, AccentError> {
        let fail = |message: String| AccentError::Analysis {
            sentence: sentence.to_string(),
            message,
        };
        let cleaned = for_analysis(sentence);
        if cleaned.trim().is_empty() {
            return Ok(None);
        }
        let mut njd = self
            .jpreprocess
            .text_to_njd(&cleaned)
            .map_err(|e| fail(e.to_string()))?;
        njd.preprocess();
        drop_unattached_long_vowels(&mut njd.nodes);
        njd.remove_silent_node();
        build_sentence(sentence, &njd.nodes).map_err(fail)
    }
}

/// Removes every long-vowel mark (ー) that has no mora before it in its breath group: at the
/// start of the sentence or right after a pause there is no vowel to lengthen. Open JTalk
/// skips such a mark the same way ("First mora should not be long vowel symbol"). A word left
/// without moras is then removed by the caller; if it headed an accent phrase, the next word
/// of that phrase takes its place as head.
fn drop_unattached_long_vowels(nodes: &mut [NJDNode]) {
    let mut has_mora = false;
    for i in 0..nodes.len() {
        let pron = nodes[i].get_pron();
        if pron.is_touten() || pron.is_question() {
            has_mora = false;
            continue;
        }
        let moras = pron.moras();
        let mut kept: Vec<JMora> = Vec::with_capacity(moras.len());
        let mut dropped = 0;
        for mora in moras {
            let long = matches!(mora.phonemes().0, Some(Consonant::Long));
            if long && !has_mora {
                dropped += 1;
                continue;
            }
            has_mora = true;
            kept.push(mora.clone());
        }
        if dropped == 0 {
            continue;
        }
        let accent = pron.accent().saturating_sub(dropped);
        let emptied = kept.is_empty();
        nodes[i].set_pron(Pronunciation::new(kept, accent));
        if emptied
            && nodes[i].get_chain_flag() != Some(true)
            && let Some(next) = nodes.get_mut(i + 1)
            && next.get_chain_flag() == Some(true)
        {
            next.set_chain_flag(false);
        }
    }
}

/// Builds the structure from preprocessed NJD nodes, following the same grouping rules as
/// jpcommon (chain flag -> accent phrase; comma and question mark -> breath group), so that
/// our phoneme list matches the full-context labels one to one.
fn build_sentence(text: &str, nodes: &[NJDNode]) -> Result<Option<Sentence>, String> {
    // Group nodes: breath groups of accent phrases of nodes.
    let mut groups: Vec<Vec<(bool, Vec<&NJDNode>)>> = Vec::new();
    let mut current: Vec<(bool, Vec<&NJDNode>)> = Vec::new();
    for node in nodes {
        let pron = node.get_pron();
        if pron.is_question()
            && let Some(ap) = current.last_mut()
        {
            ap.0 = true;
        }
        if pron.is_touten() || pron.is_question() {
            if !current.is_empty() {
                groups.push(std::mem::take(&mut current));
            }
            continue;
        }
        match (node.get_chain_flag(), current.last_mut()) {
            (Some(true), Some(ap)) => ap.1.push(node),
            _ => current.push((false, vec![node])),
        }
    }
    if !current.is_empty() {
        groups.push(current);
    }

    let mut s = Sentence {
        text: text.to_string(),
        kind: SentenceKind::Statement,
        breath_groups: Vec::new(),
        accent_phrases: Vec::new(),
        words: Vec::new(),
        moras: Vec::new(),
        phonemes: Vec::new(),
        labels: Vec::new(),
    };
    for (bg_index, group) in groups.iter().enumerate() {
        s.phonemes.push(Phoneme {
            symbol: if bg_index == 0 { "sil" } else { "pau" }.to_string(),
            mora: None,
        });
        let ap_start = s.accent_phrases.len();
        for (interrogative, ap_nodes) in group {
            let ap_index = s.accent_phrases.len();
            let mora_start = s.moras.len();
            let word_start = s.words.len();
            let mora_count: usize = ap_nodes.iter().map(|n| n.get_pron().mora_size()).sum();
            let accent = ap_nodes[0].get_pron().accent().min(mora_count);
            let tones = tone_pattern(mora_count, accent);
            for node in ap_nodes {
                let word_mora_start = s.moras.len();
                for mora in node.get_pron().moras() {
                    let ph_start = s.phonemes.len();
                    let (consonant, vowel) = mora.phonemes();
                    if let Some(c) = consonant {
                        let symbol = if matches!(c, Consonant::Long) {
                            match s.phonemes.last() {
                                Some(p) if p.mora.is_some() => p.symbol.clone(),
                                _ => return Err("a long-vowel mark has no vowel before it".into()),
                            }
                        } else {
                            c.to_string()
                        };
                        s.phonemes.push(Phoneme {
                            symbol,
                            mora: Some(s.moras.len()),
                        });
                    }
                    if let Some(v) = vowel {
                        s.phonemes.push(Phoneme {
                            symbol: v.to_string(),
                            mora: Some(s.moras.len()),
                        });
                    }
                    let index_in_phrase = s.moras.len() - mora_start;
                    s.moras.push(Mora {
                        kana: mora.to_string(),
                        phonemes: ph_start..s.phonemes.len(),
                        tone: tones[index_in_phrase],
                        voiced: mora.is_voiced,
                        accent_phrase: ap_index,
                    });
                }
                s.words.push(Word {
                    surface: node.get_string().to_string(),
                    pronunciation: node.get_pron().to_pure_string(),
                    part_of_speech: major_pos(&node.get_pos().to_string()),
                    moras: word_mora_start..s.moras.len(),
                });
            }
            s.accent_phrases.push(AccentPhrase {
                accent,
                interrogative: *interrogative,
                words: word_start..s.words.len(),
                moras: mora_start..s.moras.len(),
                breath_group: bg_index,
            });
        }
        s.breath_groups.push(BreathGroup {
            accent_phrases: ap_start..s.accent_phrases.len(),
        });
    }
    if s.moras.is_empty() {
        return Ok(None);
    }
    s.phonemes.push(Phoneme {
        symbol: "sil".to_string(),
        mora: None,
    });
    if s.accent_phrases.last().is_some_and(|ap| ap.interrogative) {
        s.kind = SentenceKind::Question;
    }

    let labels = utterance_to_features(&Utterance::from(nodes));
    if labels.len() != s.phonemes.len() {
        return Err(format!(
            "internal: {} labels for {} phonemes",
            labels.len(),
            s.phonemes.len()
        ));
    }
    for (label, ph) in labels.iter().zip(&s.phonemes) {
        if label.phoneme.c.as_deref() != Some(ph.symbol.as_str()) {
            return Err(format!(
                "internal: label phoneme {:?} where {:?} was expected",
                label.phoneme.c, ph.symbol
            ));
        }
    }
    s.labels = labels;
    Ok(Some(s))
}

/// The part before the first comma of a POS display string ("名詞,一般" -> "名詞").
fn major_pos(pos: &str) -> String {
    pos.split(',').next().unwrap_or(pos).to_string()
}
