//! Mouth shapes, per-frame weights and their ARKit face-unit recipes.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// A mouth shape of the generic model (the names are `omokage-generic-model`'s shape names).
/// `rest` is not a variant: it is what is left, `1 - sum of the others`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Shape {
    /// Open vowel a.
    A,
    /// Close front vowel i (spread).
    I,
    /// Close back vowel u (weakly rounded).
    U,
    /// Mid front vowel e.
    E,
    /// Mid back vowel o (rounded).
    O,
    /// Bilabial closure m / b / p.
    M,
    /// Moraic nasal N: lips just apart.
    #[serde(rename = "N")]
    N,
    /// Rounded glide w.
    W,
    /// Spread glide y.
    Y,
    /// Labiodental f.
    F,
}

/// The number of mouth shapes besides rest.
pub const SHAPE_COUNT: usize = 10;

impl Shape {
    /// All mouth shapes (rest excluded), in index order.
    pub const ALL: [Shape; SHAPE_COUNT] = [
        Shape::A,
        Shape::I,
        Shape::U,
        Shape::E,
        Shape::O,
        Shape::M,
        Shape::N,
        Shape::W,
        Shape::Y,
        Shape::F,
    ];

    /// Index into weight arrays (`Shape::ALL[s.index()] == s`).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The generic model's name of the shape (`a`, `i`, `u`, `e`, `o`, `m`, `N`, `w`, `y`, `f`).
    pub fn name(self) -> &'static str {
        match self {
            Shape::A => "a",
            Shape::I => "i",
            Shape::U => "u",
            Shape::E => "e",
            Shape::O => "o",
            Shape::M => "m",
            Shape::N => "N",
            Shape::W => "w",
            Shape::Y => "y",
            Shape::F => "f",
        }
    }

    /// The ARKit face units and weights that make the shape, exactly as the generic head's
    /// asset records them (`tools/generic-head/README.md`, "Mouth shapes").
    pub fn recipe(self) -> &'static [(&'static str, f64)] {
        match self {
            Shape::A => &[
                ("jawOpen", 0.55),
                ("mouthLowerDownLeft", 0.3),
                ("mouthLowerDownRight", 0.3),
                ("mouthUpperUpLeft", 0.15),
                ("mouthUpperUpRight", 0.15),
            ],
            Shape::I => &[
                ("jawOpen", 0.12),
                ("mouthStretchLeft", 0.45),
                ("mouthStretchRight", 0.45),
                ("mouthSmileLeft", 0.25),
                ("mouthSmileRight", 0.25),
                ("mouthLowerDownLeft", 0.2),
                ("mouthLowerDownRight", 0.2),
            ],
            Shape::U => &[
                ("jawOpen", 0.12),
                ("mouthPucker", 0.5),
                ("mouthFunnel", 0.2),
            ],
            Shape::E => &[
                ("jawOpen", 0.3),
                ("mouthStretchLeft", 0.3),
                ("mouthStretchRight", 0.3),
                ("mouthLowerDownLeft", 0.2),
                ("mouthLowerDownRight", 0.2),
            ],
            Shape::O => &[
                ("jawOpen", 0.25),
                ("mouthFunnel", 0.45),
                ("mouthPucker", 0.3),
            ],
            Shape::M => &[("mouthPressLeft", 0.35), ("mouthPressRight", 0.35)],
            Shape::N => &[("jawOpen", 0.1)],
            Shape::W => &[
                ("jawOpen", 0.1),
                ("mouthPucker", 0.75),
                ("mouthFunnel", 0.3),
            ],
            Shape::Y => &[
                ("jawOpen", 0.1),
                ("mouthStretchLeft", 0.35),
                ("mouthStretchRight", 0.35),
                ("mouthSmileLeft", 0.3),
                ("mouthSmileRight", 0.3),
            ],
            Shape::F => &[
                ("jawOpen", 0.08),
                ("mouthRollLower", 0.7),
                ("mouthUpperUpLeft", 0.35),
                ("mouthUpperUpRight", 0.35),
                ("mouthShrugLower", 0.3),
            ],
        }
    }
}

/// The recipe of the generic model's `blink` shape.
pub const BLINK_RECIPE: &[(&str, f64)] = &[("eyeBlinkLeft", 1.0), ("eyeBlinkRight", 1.0)];

/// Every ARKit face unit any recipe uses; the JSON export always lists all of them.
pub const ARKIT_UNITS: [&str; 17] = [
    "jawOpen",
    "mouthLowerDownLeft",
    "mouthLowerDownRight",
    "mouthUpperUpLeft",
    "mouthUpperUpRight",
    "mouthStretchLeft",
    "mouthStretchRight",
    "mouthSmileLeft",
    "mouthSmileRight",
    "mouthPucker",
    "mouthFunnel",
    "mouthPressLeft",
    "mouthPressRight",
    "mouthRollLower",
    "mouthShrugLower",
    "eyeBlinkLeft",
    "eyeBlinkRight",
];

/// Shape weights at one instant. Every value is in `[0, 1]`; the mouth shapes sum to at most 1
/// and `rest = 1 - sum`. `blink` is independent of the mouth (eyes).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Weights {
    /// Neutral mouth: `1 - (a + i + u + e + o + m + N + w + y + f)`.
    pub rest: f64,
    /// Vowel a.
    pub a: f64,
    /// Vowel i.
    pub i: f64,
    /// Vowel u.
    pub u: f64,
    /// Vowel e.
    pub e: f64,
    /// Vowel o.
    pub o: f64,
    /// Lip closure (m / b / p).
    pub m: f64,
    /// Moraic nasal.
    #[serde(rename = "N")]
    pub n: f64,
    /// Rounded glide.
    pub w: f64,
    /// Spread glide.
    pub y: f64,
    /// Labiodental.
    pub f: f64,
    /// Eyes closed.
    pub blink: f64,
}

impl Weights {
    /// Builds weights from mouth-shape weights (clamped to `[0, 1]`, renormalised if their sum
    /// exceeds 1) and a blink weight.
    pub fn from_mouth(mouth: [f64; SHAPE_COUNT], blink: f64) -> Self {
        let mut m = mouth.map(|v| {
            if v.is_finite() {
                v.clamp(0.0, 1.0)
            } else {
                0.0
            }
        });
        let sum: f64 = m.iter().sum();
        if sum > 1.0 {
            for v in &mut m {
                *v /= sum;
            }
        }
        let sum: f64 = m.iter().sum();
        Weights {
            rest: (1.0 - sum).clamp(0.0, 1.0),
            a: m[0],
            i: m[1],
            u: m[2],
            e: m[3],
            o: m[4],
            m: m[5],
            n: m[6],
            w: m[7],
            y: m[8],
            f: m[9],
            blink: if blink.is_finite() {
                blink.clamp(0.0, 1.0)
            } else {
                0.0
            },
        }
    }

    /// The mouth-shape weights in [`Shape::ALL`] order.
    pub fn mouth(&self) -> [f64; SHAPE_COUNT] {
        [
            self.a, self.i, self.u, self.e, self.o, self.m, self.n, self.w, self.y, self.f,
        ]
    }

    /// The weight of one shape.
    pub fn get(&self, shape: Shape) -> f64 {
        self.mouth()[shape.index()]
    }

    /// Sum of the mouth shapes (`1 - rest`).
    pub fn mouth_sum(&self) -> f64 {
        self.mouth().iter().sum()
    }

    /// The shape with the highest weight, `None` when rest is at least as high as all of them.
    pub fn dominant(&self) -> Option<Shape> {
        let mut best = (None, self.rest);
        for s in Shape::ALL {
            let w = self.get(s);
            if w > best.1 {
                best = (Some(s), w);
            }
        }
        best.0
    }

    /// The ARKit face-unit values: `sum over shapes of weight x recipe`, every unit of
    /// [`ARKIT_UNITS`] present. Each value is in `[0, 1]` because the weights sum to at most 1
    /// and no recipe weight exceeds 1.
    pub fn arkit(&self) -> BTreeMap<String, f64> {
        let mut out: BTreeMap<String, f64> =
            ARKIT_UNITS.iter().map(|u| (u.to_string(), 0.0)).collect();
        for s in Shape::ALL {
            let w = self.get(s);
            if w == 0.0 {
                continue;
            }
            for (unit, k) in s.recipe() {
                *out.get_mut(*unit)
                    .expect("recipe unit listed in ARKIT_UNITS") += w * k;
            }
        }
        for (unit, k) in BLINK_RECIPE {
            *out.get_mut(*unit).expect("blink unit listed") += self.blink * k;
        }
        for v in out.values_mut() {
            *v = v.clamp(0.0, 1.0);
        }
        out
    }
}
