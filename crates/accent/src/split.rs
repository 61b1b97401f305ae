//! Splitting a text into sentences that are synthesized one at a time.

/// The most characters one call accepts (about an hour of speech).
pub const MAX_TEXT_CHARS: usize = 100_000;

/// A sentence longer than this (in characters) is cut at its last comma or space before the
/// limit, or at the limit, so that one synthesis call stays small.
pub const MAX_SENTENCE_CHARS: usize = 200;

fn is_terminal(c: char) -> bool {
    matches!(c, '。' | '．' | '！' | '？' | '!' | '?') || crate::normalize::is_line_break(c)
}

fn is_soft_break(c: char) -> bool {
    matches!(c, '、' | '，' | ',' | ' ' | '　' | '\t')
}

/// Splits `text` after sentence-final punctuation (。．！？!? and line breaks of any kind; an ASCII `.`
/// only when white space or the end follows, so that `3.14` stays whole), keeping the
/// punctuation with its sentence. Empty pieces are dropped; long pieces are cut (see
/// [`MAX_SENTENCE_CHARS`]).
pub fn split_sentences(text: &str) -> Vec<String> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut cur = String::new();
    for (i, &c) in chars.iter().enumerate() {
        cur.push(c);
        let next = chars.get(i + 1).copied();
        let ends = is_terminal(c)
            || (c == '.' && next.is_none_or(char::is_whitespace))
                && !next.is_some_and(|n| n == '.' || is_terminal(n));
        // Keep runs like "？！" or "。」" together with the sentence they close.
        let closes_more = next.is_some_and(|n| {
            matches!(n, '」' | '』' | '）' | ')' | '"' | '”')
                || (is_terminal(n) && !crate::normalize::is_line_break(n))
        });
        if ends && !closes_more {
            push_piece(&mut out, &cur);
            cur.clear();
        }
    }
    push_piece(&mut out, &cur);
    out
}

fn push_piece(out: &mut Vec<String>, piece: &str) {
    let piece = piece.trim();
    if piece.is_empty() {
        return;
    }
    let chars: Vec<char> = piece.chars().collect();
    let mut start = 0;
    while chars.len() - start > MAX_SENTENCE_CHARS {
        let window = &chars[start..start + MAX_SENTENCE_CHARS];
        let cut = window
            .iter()
            .rposition(|&c| is_soft_break(c))
            .filter(|&p| p > MAX_SENTENCE_CHARS / 4)
            .map_or(MAX_SENTENCE_CHARS, |p| p + 1);
        let part: String = chars[start..start + cut].iter().collect();
        if !part.trim().is_empty() {
            out.push(part.trim().to_string());
        }
        start += cut;
    }
    let rest: String = chars[start..].iter().collect();
    if !rest.trim().is_empty() {
        out.push(rest.trim().to_string());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_at_sentence_ends() {
        assert_eq!(
            split_sentences("今日は晴れ。明日は雨？そうですね！"),
            vec!["今日は晴れ。", "明日は雨？", "そうですね！"]
        );
    }

    #[test]
    fn keeps_decimals_and_closing_marks() {
        assert_eq!(
            split_sentences("円周率は3.14です。"),
            vec!["円周率は3.14です。"]
        );
        assert_eq!(
            split_sentences("「本当？」と聞いた。え？！"),
            vec!["「本当？」と聞いた。", "え？！"]
        );
        assert_eq!(split_sentences("Hello. World"), vec!["Hello.", "World"]);
    }

    #[test]
    fn drops_blank_pieces() {
        assert!(split_sentences(" \n\n 。").len() == 1);
        assert!(split_sentences("  \n ").is_empty());
    }

    #[test]
    fn cuts_long_sentences_at_commas() {
        let long = "あいうえお、".repeat(100);
        let parts = split_sentences(&long);
        assert!(parts.len() > 1);
        for p in &parts {
            assert!(p.chars().count() <= MAX_SENTENCE_CHARS);
            assert!(p.ends_with('、'));
        }
        assert_eq!(parts.concat(), long);
        let no_commas = "あ".repeat(450);
        let parts = split_sentences(&no_commas);
        assert_eq!(parts.len(), 3);
        assert_eq!(parts.concat(), no_commas);
    }
}
