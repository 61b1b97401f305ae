#![allow(dead_code)]

use omokage_face_fit::{FittedHead, PointsFile, View, synthetic_points};
use omokage_generic_model::{GenericModel, triangle_normal};

pub const IMAGE: [u32; 2] = [1024, 1024];
/// Pixels per metre of the synthetic photos (the 23 cm head is about 450 px tall).
pub const SCALE: f64 = 2000.0;

/// A synthetic person from tests/fixtures/people.bin (layout in people.md): name and
/// per-vertex positions, metres.
pub type Person = omokage_generic_model::Variant;

/// The fit's options for the photos made here, which are orthographic (`synthetic_points`:
/// a scale and a shift) with exact points: the weak-perspective fit and the exact
/// interpolation, the paper's set-up. (The perspective, smoothed fit, the default, is
/// measured on camera shots in the person crate's `tests/perspective_fit.rs`.)
pub fn ortho() -> omokage_face_fit::FitOptions {
    omokage_face_fit::FitOptions {
        projection: omokage_face_fit::Projection::Orthographic,
        method: omokage_face_fit::Method::Rbf,
        ..omokage_face_fit::FitOptions::default()
    }
}

pub fn people(model: &GenericModel) -> Vec<Person> {
    model
        .read_variants(include_bytes!("../fixtures/people.bin"))
        .expect("fixture does not match the asset")
}

/// Front and side "photos" (points files) of a head with the model's topology.
/// The photos are centred on the nose tip (front) and the tragus (side).
pub fn photos(model: &GenericModel, positions: &[[f32; 3]]) -> (PointsFile, PointsFile) {
    let at = |n: &str| positions[model.feature_point(n).unwrap().vertex as usize].map(|x| x as f64);
    let (nose, ear) = (at("nose_tip"), at("tragus"));
    let t_front = [500.0 - SCALE * nose[0], 540.0 + SCALE * nose[1]];
    let s_side = SCALE * 0.9;
    let t_side = [480.0 - s_side * ear[2], 520.0 + s_side * ear[1]];
    let front = synthetic_points(model, positions, View::Front, SCALE, t_front, IMAGE);
    let side = synthetic_points(model, positions, View::Side, s_side, t_side, IMAGE);
    (front, side)
}

/// A small deterministic generator (xorshift64*).
pub struct Rng(pub u64);

impl Rng {
    pub fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [-1, 1).
    pub fn sym(&mut self) -> f64 {
        2.0 * self.next_f64() - 1.0
    }
}

pub use omokage_generic_model::mean_distance_after_similarity;

/// A random plausible reshaping of a head: per-axis scaling by 5-10 % (either way) about the
/// nose tip's height, plus smooth bumps of up to 4 mm with wavelengths of 10-20 cm.
pub fn reshape(positions: &[[f32; 3]], rng: &mut Rng) -> Vec<[f32; 3]> {
    let mut s = [0.0; 3];
    for x in s.iter_mut() {
        let mag = 0.05 + 0.05 * rng.next_f64();
        *x = if rng.next_f64() < 0.5 {
            1.0 + mag
        } else {
            1.0 - mag
        };
    }
    let mut bumps = Vec::new();
    for _ in 0..4 {
        let amp = [rng.sym() * 0.004, rng.sym() * 0.004, rng.sym() * 0.004];
        let freq = [rng.sym() * 60.0, rng.sym() * 60.0, rng.sym() * 60.0];
        let phase = rng.sym() * std::f64::consts::PI;
        bumps.push((amp, freq, phase));
    }
    positions
        .iter()
        .map(|p| {
            let p64 = [p[0] as f64, p[1] as f64 + 0.04, p[2] as f64];
            let mut q = [p64[0] * s[0], p64[1] * s[1] - 0.04, p64[2] * s[2]];
            for (amp, freq, phase) in &bumps {
                let arg = freq[0] * p64[0] + freq[1] * p64[1] + freq[2] * p64[2] + phase;
                for k in 0..3 {
                    q[k] += amp[k] * arg.sin();
                }
            }
            [q[0] as f32, q[1] as f32, q[2] as f32]
        })
        .collect()
}

/// Triangles of a fitted head whose orientation is opposite to the generic head's, neutral
/// and in every mouth shape (each compared with the same generic shape).
pub fn flipped_triangles(model: &GenericModel, head: &FittedHead) -> usize {
    let len = |n: [f32; 3]| (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    let count = |reference: &[[f32; 3]], fitted: &[[f32; 3]]| {
        model
            .triangles
            .iter()
            .filter(|t| {
                let a = triangle_normal(reference, **t);
                let b = triangle_normal(fitted, **t);
                // a triangle the generic shape itself collapses, or a sliver of the generic
                // head, has no orientation to keep
                let n = len(triangle_normal(&model.positions, **t));
                let collapsed = len(a) < omokage_face_fit::COLLAPSED_AREA * n;
                let [p, q, r] = t.map(|v| model.positions[v as usize]);
                let edge =
                    |u: [f32; 3], w: [f32; 3]| (0..3).map(|k| (u[k] - w[k]).powi(2)).sum::<f32>();
                let longest = edge(p, q).max(edge(q, r)).max(edge(r, p));
                let sliver = 0.5 * n < omokage_face_fit::SLIVER_AREA * longest;
                a[0] * b[0] + a[1] * b[1] + a[2] * b[2] <= 0.0 && !collapsed && !sliver
            })
            .count()
    };
    let mut n = count(&model.positions, &head.positions);
    for (shape, generic) in head.mouth_shapes.iter().zip(&model.mouth_shapes) {
        let mut p = head.positions.clone();
        shape.apply(&mut p, 1.0);
        let mut g = model.positions.clone();
        generic.apply(&mut g, 1.0);
        n += count(&g, &p);
    }
    n
}
