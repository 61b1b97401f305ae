//! What the analyser is given: a sentence without the characters nobody can pronounce.
//!
//! Open JTalk reads whatever it is given and drops what it cannot pronounce. Control characters
//! and invisible format characters carry no sound; the analyser would at best ignore them and
//! at worst glue them to a neighbouring word, so they are removed before analysis. Visible
//! text (symbols, emoji, other scripts) is left to the dictionary, which reads what it knows
//! (Latin letters, digits, many symbols) and gives the rest no reading.

/// True for characters that end a line as a line break does (besides `\n` and `\r`): NEL, the
/// Unicode line and paragraph separators, vertical tab and form feed.
pub(crate) fn is_line_break(c: char) -> bool {
    matches!(
        c,
        '\n' | '\r' | '\u{0b}' | '\u{0c}' | '\u{85}' | '\u{2028}' | '\u{2029}'
    )
}

/// True for characters that are never pronounced and are invisible or control the terminal:
/// C0 and C1 control characters (escape included), DEL, and the Unicode format characters
/// (zero-width spaces and joiners, direction marks and overrides, the byte-order mark, soft
/// hyphen, invisible operators, interlinear annotation marks), variation selectors and tag
/// characters.
pub fn is_invisible(c: char) -> bool {
    c.is_control()
        || matches!(
            c,
            '\u{ad}'
                | '\u{61c}'
                | '\u{180e}'
                | '\u{200b}'..='\u{200f}'
                | '\u{202a}'..='\u{202e}'
                | '\u{2060}'..='\u{206f}'
                | '\u{fe00}'..='\u{fe0f}'
                | '\u{feff}'
                | '\u{fff9}'..='\u{fffb}'
                | '\u{e0000}'..='\u{e007f}'
                | '\u{e0100}'..='\u{e01ef}'
        )
}

/// The sentence as the analyser gets it: tabs and line breaks become spaces, every other
/// invisible character (see [`is_invisible`]) is removed.
pub fn for_analysis(sentence: &str) -> String {
    sentence
        .chars()
        .filter_map(|c| {
            if c == '\t' || is_line_break(c) {
                Some(' ')
            } else if is_invisible(c) {
                None
            } else {
                Some(c)
            }
        })
        .collect()
}

/// The text with every invisible character written as a Rust-style escape (`\u{1b}`), so that
/// printing it cannot move the cursor, recolour the terminal or reorder what follows. A
/// backslash is doubled so that the escapes stay unambiguous.
pub fn escape_invisible(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        if c == '\\' {
            out.push_str("\\\\");
        } else if is_invisible(c) || is_line_break(c) {
            out.push_str(&format!("\\u{{{:x}}}", c as u32));
        } else {
            out.push(c);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn controls_and_format_characters_are_removed() {
        assert_eq!(for_analysis("\u{1b}[31m赤\u{1b}[0m"), "[31m赤[0m");
        assert_eq!(for_analysis("a\u{200b}b\u{feff}c\u{202e}d"), "abcd");
        assert_eq!(for_analysis("👍\u{fe0f}\u{200d}x"), "👍x");
        assert_eq!(for_analysis("a\tb\u{2028}c"), "a b c");
        assert_eq!(for_analysis("普通の文。"), "普通の文。");
    }

    #[test]
    fn escapes_are_visible_and_unambiguous() {
        assert_eq!(escape_invisible("\u{1b}[2J"), "\\u{1b}[2J");
        assert_eq!(escape_invisible("a\\u{1b}"), "a\\\\u{1b}");
        assert_eq!(escape_invisible("x\u{202e}y\u{7}"), "x\\u{202e}y\\u{7}");
        assert_eq!(escape_invisible("今日は"), "今日は");
    }
}
