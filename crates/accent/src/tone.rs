//! Tokyo-accent High/Low of each mora from an accent phrase's accent type.

use serde::Serialize;

/// Relative pitch of a mora (the paper's linguistic information).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Tone {
    /// Higher than a Low neighbour.
    High,
    /// Lower than a High neighbour.
    Low,
}

impl Tone {
    /// `'H'` or `'L'`.
    pub fn letter(self) -> char {
        match self {
            Tone::High => 'H',
            Tone::Low => 'L',
        }
    }
}

/// High/Low of every mora of an accent phrase of `mora_count` moras with accent type `accent`
/// (0 = flat; n = the pitch falls after mora n), by the Tokyo rules Open JTalk's data encode:
/// - accent 1: the first mora High, the rest Low;
/// - otherwise the first mora Low (initial lowering), moras 2..=n High, the rest Low; a flat
///   phrase stays High to its end, particles included.
///
/// A one-mora flat phrase is Low (it rises only on a following particle in the same phrase).
pub fn tone_pattern(mora_count: usize, accent: usize) -> Vec<Tone> {
    let accent = accent.min(mora_count);
    (1..=mora_count)
        .map(|i| match accent {
            1 if i == 1 => Tone::High,
            1 => Tone::Low,
            _ if i == 1 => Tone::Low,
            0 => Tone::High,
            n if i <= n => Tone::High,
            _ => Tone::Low,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn letters(n: usize, a: usize) -> String {
        tone_pattern(n, a).into_iter().map(Tone::letter).collect()
    }

    #[test]
    fn the_four_accent_classes() {
        assert_eq!(letters(4, 0), "LHHH"); // heiban
        assert_eq!(letters(4, 1), "HLLL"); // atamadaka
        assert_eq!(letters(4, 2), "LHLL"); // nakadaka
        assert_eq!(letters(4, 3), "LHHL"); // nakadaka
        assert_eq!(letters(4, 4), "LHHH"); // odaka: the fall comes on a following particle
        assert_eq!(letters(1, 0), "L");
        assert_eq!(letters(1, 1), "H");
        assert_eq!(letters(0, 0), "");
    }

    #[test]
    fn accent_past_the_end_is_clamped() {
        assert_eq!(letters(2, 5), "LH");
    }
}
