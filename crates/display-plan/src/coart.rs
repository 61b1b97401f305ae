//! Phoneme classes, their visual targets and dominance constants (the coarticulation model).
//!
//! Every phoneme becomes a *segment*: a target (mouth-shape weights summing to at most 1) and
//! a dominance function in the style of Cohen and Massaro (1993):
//!
//! ```text
//! D_s(t) = alpha_s * exp(-d_s(t) / tau_s),   d_s(t) = distance from t to the segment's core
//! ```
//!
//! The core is `[c - rho * h, c + rho * h]` around the segment's (led) centre `c`, `h` half its
//! duration: `rho = 0` is the classic peaked function (vowels), `rho = 1` holds the target over
//! the whole segment (bilabial closures, geminates). The weights at `t` are the normalised
//! blend `sum_s D_s(t) T_s / sum_s D_s(t)`, computed in the log domain, so they are a convex
//! combination of targets: each in `[0, 1]`, summing to at most 1.

use crate::shape::{SHAPE_COUNT, Shape};

/// Dominance constants of one class.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Dominance {
    /// Magnitude `alpha`.
    pub alpha: f64,
    /// Time constant `tau`, seconds.
    pub tau_s: f64,
    /// Core fraction `rho` of the half duration.
    pub core: f64,
}

/// Vowels: peaked, `alpha 1`, `tau 40 ms`.
pub(crate) const VOWEL: Dominance = Dominance {
    alpha: 1.0,
    tau_s: 0.040,
    core: 0.0,
};
/// Devoiced vowels: half the dominance of a voiced one.
pub(crate) const DEVOICED: Dominance = Dominance {
    alpha: 0.5,
    tau_s: 0.040,
    core: 0.0,
};
/// m / b / p (and N, cl assimilated to them): strong, short, held over the segment.
pub(crate) const BILABIAL: Dominance = Dominance {
    alpha: 5.0,
    tau_s: 0.012,
    core: 1.0,
};
/// f / v.
pub(crate) const LABIODENTAL: Dominance = Dominance {
    alpha: 3.0,
    tau_s: 0.015,
    core: 0.8,
};
/// w / y glides.
pub(crate) const GLIDE: Dominance = Dominance {
    alpha: 2.0,
    tau_s: 0.020,
    core: 0.5,
};
/// N before alveolars, palatals, glides.
pub(crate) const NASAL: Dominance = Dominance {
    alpha: 1.5,
    tau_s: 0.025,
    core: 0.5,
};
/// N before velars, vowels, pauses: the mouth keeps more of its neighbours.
pub(crate) const NASAL_WEAK: Dominance = Dominance {
    alpha: 0.8,
    tau_s: 0.025,
    core: 0.5,
};
/// t d n r s z ts: jaw raised a little.
pub(crate) const ALVEOLAR: Dominance = Dominance {
    alpha: 0.5,
    tau_s: 0.025,
    core: 0.5,
};
/// sh ch j ny hy ry: jaw raised, lips a little spread.
pub(crate) const PALATAL: Dominance = Dominance {
    alpha: 0.6,
    tau_s: 0.025,
    core: 0.5,
};
/// ky gy.
pub(crate) const VELAR_PALATAL: Dominance = Dominance {
    alpha: 0.4,
    tau_s: 0.025,
    core: 0.5,
};
/// k g h: nearly transparent (the lips follow the vowels).
pub(crate) const VELAR: Dominance = Dominance {
    alpha: 0.25,
    tau_s: 0.025,
    core: 0.5,
};
/// kw gw.
pub(crate) const LABIOVELAR: Dominance = Dominance {
    alpha: 1.0,
    tau_s: 0.020,
    core: 0.5,
};
/// sil / pau / gaps: back to rest, held over most of the pause.
pub(crate) const SILENCE: Dominance = Dominance {
    alpha: 1.0,
    tau_s: 0.040,
    core: 0.8,
};

/// A phoneme's visual class, before context resolution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Class {
    Silence,
    Vowel(Shape),
    Devoiced(Shape),
    Bilabial,
    Labiodental,
    GlideW,
    GlideY,
    MoraNasal,
    Geminate,
    Alveolar,
    /// r: alveolar tap (Rhubarb H).
    Tap,
    Palatal,
    VelarPalatal,
    Velar,
    LabioVelar,
}

/// The visual class of an HTS (Open JTalk) phoneme symbol; `None` when unknown.
pub(crate) fn classify(symbol: &str) -> Option<Class> {
    use Class::*;
    Some(match symbol {
        "sil" | "pau" => Silence,
        "a" => Vowel(Shape::A),
        "i" => Vowel(Shape::I),
        "u" => Vowel(Shape::U),
        "e" => Vowel(Shape::E),
        "o" => Vowel(Shape::O),
        "A" => Devoiced(Shape::A),
        "I" => Devoiced(Shape::I),
        "U" => Devoiced(Shape::U),
        "E" => Devoiced(Shape::E),
        "O" => Devoiced(Shape::O),
        "m" | "b" | "p" | "my" | "by" | "py" => Bilabial,
        "f" | "v" => Labiodental,
        "w" => GlideW,
        "y" => GlideY,
        "N" => MoraNasal,
        "cl" => Geminate,
        "t" | "d" | "n" | "s" | "z" | "ts" | "ty" | "dy" => Alveolar,
        "r" => Tap,
        "sh" | "ch" | "j" | "zy" | "ny" | "hy" | "ry" => Palatal,
        "ky" | "gy" => VelarPalatal,
        "k" | "g" | "h" => Velar,
        "kw" | "gw" => LabioVelar,
        _ => return None,
    })
}

/// A class after context: N and cl replaced by what they assimilate to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Resolved {
    /// The class whose target and (unless `held`) dominance the phoneme takes.
    pub class: Class,
    /// A non-assimilated N: `Some(weak)`.
    pub nasal: Option<bool>,
    /// Held over the whole segment (geminate): core fraction 1.
    pub held: bool,
}

fn has_own_articulation(c: Class) -> bool {
    !matches!(c, Class::Silence | Class::MoraNasal | Class::Geminate)
        && !matches!(c, Class::Vowel(_) | Class::Devoiced(_))
}

/// Resolves N (place assimilation to the next phoneme) and cl (holds the next consonant's
/// articulation; before a vowel, a pause or the end it holds the previous phoneme's).
pub(crate) fn resolve(classes: &[Class]) -> Vec<Resolved> {
    let mut out: Vec<Resolved> = Vec::with_capacity(classes.len());
    for (i, &c) in classes.iter().enumerate() {
        let next = classes.get(i + 1).copied();
        let r = match c {
            Class::MoraNasal => match next {
                Some(Class::Bilabial) => Resolved {
                    class: Class::Bilabial,
                    nasal: None,
                    held: false,
                },
                Some(Class::Labiodental) => Resolved {
                    class: Class::Labiodental,
                    nasal: None,
                    held: false,
                },
                Some(
                    Class::Alveolar
                    | Class::Tap
                    | Class::Palatal
                    | Class::GlideW
                    | Class::GlideY
                    | Class::Geminate,
                ) => Resolved {
                    class: c,
                    nasal: Some(false),
                    held: false,
                },
                _ => Resolved {
                    class: c,
                    nasal: Some(true),
                    held: false,
                },
            },
            Class::Geminate => {
                // The next phoneme with an articulation of its own (skipping further cl).
                let ahead = classes[i + 1..]
                    .iter()
                    .copied()
                    .find(|&k| k != Class::Geminate);
                match ahead {
                    Some(k) if has_own_articulation(k) => Resolved {
                        class: k,
                        nasal: None,
                        held: true,
                    },
                    _ => match out.last() {
                        Some(prev) if prev.class != Class::Silence => Resolved {
                            held: true,
                            ..*prev
                        },
                        _ => Resolved {
                            class: Class::Silence,
                            nasal: None,
                            held: true,
                        },
                    },
                }
            }
            _ => Resolved {
                class: c,
                nasal: None,
                held: false,
            },
        };
        out.push(r);
    }
    out
}

impl Resolved {
    /// Target weights and dominance constants.
    pub fn target(&self, devoiced_strength: f64) -> ([f64; SHAPE_COUNT], Dominance) {
        let mut t = [0.0; SHAPE_COUNT];
        let mut set = |s: Shape, w: f64| t[s.index()] = w;
        let mut dom = match (self.class, self.nasal) {
            (Class::MoraNasal, Some(weak)) => {
                set(Shape::N, 1.0);
                if weak { NASAL_WEAK } else { NASAL }
            }
            (Class::MoraNasal, None) => {
                set(Shape::N, 1.0);
                NASAL
            }
            (Class::Silence, _) | (Class::Geminate, _) => SILENCE,
            (Class::Vowel(s), _) => {
                set(s, 1.0);
                VOWEL
            }
            (Class::Devoiced(s), _) => {
                set(s, devoiced_strength);
                DEVOICED
            }
            (Class::Bilabial, _) => {
                set(Shape::M, 1.0);
                BILABIAL
            }
            (Class::Labiodental, _) => {
                set(Shape::F, 1.0);
                LABIODENTAL
            }
            (Class::GlideW, _) => {
                set(Shape::W, 1.0);
                GLIDE
            }
            (Class::GlideY, _) => {
                set(Shape::Y, 1.0);
                GLIDE
            }
            (Class::Alveolar | Class::Tap, _) => {
                set(Shape::N, 0.5);
                ALVEOLAR
            }
            (Class::Palatal, _) => {
                set(Shape::Y, 0.4);
                set(Shape::N, 0.3);
                PALATAL
            }
            (Class::VelarPalatal, _) => {
                set(Shape::Y, 0.4);
                VELAR_PALATAL
            }
            (Class::Velar, _) => VELAR,
            (Class::LabioVelar, _) => {
                set(Shape::W, 0.6);
                LABIOVELAR
            }
        };
        if self.held {
            dom.core = 1.0;
        }
        (t, dom)
    }

    /// Rhubarb Lip Sync mouth letter.
    pub fn rhubarb(&self) -> char {
        match self.class {
            Class::Silence => 'X',
            Class::Vowel(Shape::A) => 'D',
            Class::Vowel(Shape::E) | Class::Devoiced(Shape::A) => 'C',
            Class::Vowel(Shape::O) | Class::Devoiced(Shape::O) => 'E',
            Class::Vowel(Shape::U) => 'F',
            Class::Vowel(_) | Class::Devoiced(_) => 'B',
            Class::Bilabial => 'A',
            Class::Labiodental => 'G',
            Class::GlideW | Class::LabioVelar => 'F',
            Class::Tap => 'H',
            Class::GlideY
            | Class::MoraNasal
            | Class::Geminate
            | Class::Alveolar
            | Class::Palatal
            | Class::VelarPalatal
            | Class::Velar => 'B',
        }
    }
}
