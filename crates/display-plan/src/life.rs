//! Blinks and head motion: deterministic from a seed, smooth, bounded.

use serde::{Deserialize, Serialize};

/// SplitMix64: small, fast, good enough for animation.
#[derive(Debug, Clone)]
pub(crate) struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let u = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// The blink curve at `u` in `[0, 1]` of a blink's duration: closes in the first 30 %, stays
/// closed to 45 %, opens (more slowly) by the end. Zero outside.
pub(crate) fn blink_curve(u: f64) -> f64 {
    if !(0.0..=1.0).contains(&u) {
        0.0
    } else if u < 0.3 {
        smoothstep(u / 0.3)
    } else if u < 0.45 {
        1.0
    } else {
        1.0 - smoothstep((u - 0.45) / 0.55)
    }
}

/// Blink start times over `[0, duration_s)`: the first after `U(0.5, min(3, max))` s, then every
/// `U(min, max)` s.
pub(crate) fn blink_schedule(seed: u64, duration_s: f64, min_s: f64, max_s: f64) -> Vec<f64> {
    let mut rng = Rng::new(seed ^ 0xB11A_B11A_0000_0001);
    let mut out = Vec::new();
    let mut t = rng.uniform(0.5, max_s.clamp(0.5, 3.0));
    while t < duration_s {
        out.push(t);
        t += rng.uniform(min_s, max_s);
    }
    out
}

/// Head orientation, radians. Axes are the generic model's (x to the subject's left, y up, z
/// toward the viewer), right-handed: `yaw` about y (positive turns the face toward the
/// subject's left), `pitch` about x (positive tilts the face down: a nod), `roll` about z.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct HeadPose {
    /// Rotation about the vertical axis.
    pub yaw_rad: f64,
    /// Rotation about the left-right axis; positive is chin down.
    pub pitch_rad: f64,
    /// Rotation about the front-back axis.
    pub roll_rad: f64,
}

/// One low-frequency sinusoid.
#[derive(Debug, Clone, Copy)]
struct Wave {
    amp: f64,
    omega: f64,
    phase: f64,
}

/// Head motion: per axis three sinusoids at incommensurate low frequencies (amplitudes 50 / 30 /
/// 20 % of the axis bound, frequencies in 0.05-0.12, 0.12-0.25, 0.25-0.45 Hz, random phases),
/// plus raised-cosine nods on pitch.
#[derive(Debug, Clone)]
pub(crate) struct HeadMotion {
    yaw: [Wave; 3],
    pitch: [Wave; 3],
    roll: [Wave; 3],
    /// Nod start times, sorted.
    nods: Vec<f64>,
    nod_amp: f64,
    nod_dur: f64,
}

const FRACTIONS: [f64; 3] = [0.5, 0.3, 0.2];
const BANDS_HZ: [(f64, f64); 3] = [(0.05, 0.12), (0.12, 0.25), (0.25, 0.45)];

impl HeadMotion {
    pub fn new(
        seed: u64,
        bounds_rad: [f64; 3],
        nod_amp: f64,
        nod_dur: f64,
        mut nods: Vec<f64>,
    ) -> Self {
        let mut rng = Rng::new(seed ^ 0x4EAD_0000_0000_0002);
        let mut waves = |bound: f64| {
            let mut w = [Wave {
                amp: 0.0,
                omega: 0.0,
                phase: 0.0,
            }; 3];
            for (k, wave) in w.iter_mut().enumerate() {
                let f = rng.uniform(BANDS_HZ[k].0, BANDS_HZ[k].1);
                *wave = Wave {
                    amp: bound * FRACTIONS[k],
                    omega: std::f64::consts::TAU * f,
                    phase: rng.uniform(0.0, std::f64::consts::TAU),
                };
            }
            w
        };
        let yaw = waves(bounds_rad[0]);
        let pitch = waves((bounds_rad[1] - nod_amp).max(0.0));
        let roll = waves(bounds_rad[2]);
        nods.sort_by(f64::total_cmp);
        HeadMotion {
            yaw,
            pitch,
            roll,
            nods,
            nod_amp,
            nod_dur,
        }
    }

    fn sum(waves: &[Wave; 3], t: f64) -> f64 {
        waves
            .iter()
            .map(|w| w.amp * (w.omega * t + w.phase).sin())
            .sum()
    }

    /// The nod component: the largest of the overlapping nods (so it never exceeds `nod_amp`).
    fn nod(&self, t: f64) -> f64 {
        if self.nod_dur <= 0.0 || self.nod_amp == 0.0 {
            return 0.0;
        }
        let end = self.nods.partition_point(|&s| s <= t);
        let mut best: f64 = 0.0;
        for &s in self.nods[..end].iter().rev() {
            let u = (t - s) / self.nod_dur;
            if u > 1.0 {
                break;
            }
            let v = 0.5 * (1.0 - (std::f64::consts::TAU * u).cos());
            best = best.max(v);
        }
        self.nod_amp * best
    }

    pub fn pose(&self, t: f64) -> HeadPose {
        HeadPose {
            yaw_rad: Self::sum(&self.yaw, t),
            pitch_rad: Self::sum(&self.pitch, t) + self.nod(t),
            roll_rad: Self::sum(&self.roll, t),
        }
    }
}

/// Where the eyes look, relative to the camera (0, 0: straight into it), radians; the same
/// axes as [`HeadPose`]: `yaw_rad` positive toward the subject's left, `pitch_rad` positive
/// down.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Gaze {
    /// Horizontal angle.
    pub yaw_rad: f64,
    /// Vertical angle; positive looks down.
    pub pitch_rad: f64,
}

/// How long one saccade (the jump between fixations) takes, seconds.
pub(crate) const SACCADE_S: f64 = 0.04;

/// Fixations: the eyes hold the camera and now and then jump a little away and back.
#[derive(Debug, Clone)]
pub(crate) struct Saccades {
    /// (start time s, yaw rad, pitch rad), in time order; the first at 0 on the camera.
    fixations: Vec<(f64, f64, f64)>,
}

impl Saccades {
    /// Fixations over `[0, duration_s)`, each held `U(0.5, 2)` s; after a look at the camera
    /// the next is off it (within `bound_rad` horizontally and half that vertically), after
    /// one off it the next is back on it half of the time.
    pub fn new(seed: u64, duration_s: f64, bound_rad: f64) -> Self {
        let mut rng = Rng::new(seed ^ 0x5ACC_ADE5_0000_0003);
        let mut fixations = vec![(0.0, 0.0, 0.0)];
        let mut t = rng.uniform(0.5, 2.0);
        let mut on_camera = true;
        while t < duration_s {
            let back = !on_camera && rng.uniform(0.0, 1.0) < 0.5;
            if back {
                fixations.push((t, 0.0, 0.0));
            } else {
                let yaw = rng.uniform(-bound_rad, bound_rad);
                let pitch = rng.uniform(-0.5 * bound_rad, 0.5 * bound_rad);
                fixations.push((t, yaw, pitch));
            }
            on_camera = back;
            t += rng.uniform(0.5, 2.0);
        }
        Saccades { fixations }
    }

    /// The gaze at `t`: the fixation that has begun, reached from the one before over
    /// [`SACCADE_S`] (a smooth step).
    pub fn gaze(&self, t: f64) -> Gaze {
        let k = self.fixations.partition_point(|f| f.0 <= t);
        if k == 0 {
            return Gaze::default();
        }
        let (start, yaw, pitch) = self.fixations[k - 1];
        let (py, pp) = if k >= 2 {
            (self.fixations[k - 2].1, self.fixations[k - 2].2)
        } else {
            (yaw, pitch)
        };
        let u = smoothstep((t - start) / SACCADE_S);
        Gaze {
            yaw_rad: py + u * (yaw - py),
            pitch_rad: pp + u * (pitch - pp),
        }
    }
}
