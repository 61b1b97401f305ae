//! The shape prior fitted before the radial basis functions.
//!
//! The generic model's shape space ([`ShapeSpace`]) says how heads differ as a whole: a
//! heavier face comes with fuller cheeks and a rounder jaw, a longer one moves the nose,
//! mouth and chin together. Its coefficients are fitted to both photos' points first (the
//! posterior mean under the space's N(0, 1) prior and point noise [`SHAPE_NOISE_M`], with a
//! free affine map per photo plane), so the whole region between the points moves the way
//! heads vary; the radial basis functions then interpolate only what the space leaves. A
//! head the space explains badly (a shape unlike the targets it was made from) gets less of
//! it: see [`SPACE_EXPLAINS_ALL`].

use omokage_generic_model::{ShapeSpace, View};

use crate::{invert, plane};

/// Standard deviation of a point's position in the model plane that the shape fit
/// allows for, metres: the marking (a click, a detector) plus what the space cannot say
/// (a shape outside it). Smaller trusts the points more and moves the head further.
///
/// Measured when it was chosen, on 24 synthetic people photographed at 1 m
/// (`crates/person/tests/perspective_fit.rs`, exact points, face region below the generic
/// head's error on average, before the gate of [`SPACE_EXPLAINS_ALL`]): 25 % without the
/// space; with these 32 components 47.5 % at 10 mm; with 16 components 45 % at 6 and at
/// 10 mm; with 48, 46 % at 6 mm, 48 % at 10 mm and 47 % at 15 mm. A tight fit (0.5-1.5 mm)
/// is worse than none: some 50 points cannot pin 32 components, and the head follows the
/// points' small errors (a camera not quite solved) across the whole face.
pub const SHAPE_NOISE_M: f64 = 0.01;

/// A detected point's noise (a point with a confidence) in the front photo is this many
/// times [`SHAPE_NOISE_M`]: the finder's errors are a few millimetres and partly shared by
/// a group (a jaw line found a little low), which the space would take for a shape.
/// Measured when it was chosen, on the 20 synthetic people of
/// `crates/landmarks/tests/synthetic.rs` (phone-like shots, found points, whole head, mean
/// vertex error): 2.40 mm without the space; with it and one factor for both photos
/// 2.61 mm at 1, 2.42 at 2, 2.30 at 4, 2.27 at 8, 2.34 at 16. With the side photo's
/// factor at 8, the front photo's at 2, 3 and 4 gave 2.17, 2.14 and 2.15 mm against 2.20
/// at 8 (and 1.96, 1.96, 1.98 against 2.05 mm from ten times as far): the face mesh's
/// points are surer than the outline's.
pub const DETECTED_FRONT_NOISE_FACTOR: f64 = 3.0;
/// ... and in the side photo this many times: the profile's points come from one outline,
/// so a segmentation that swallows a bush behind the hair or loses the neck against a pale
/// wall moves a whole group of them together.
pub const DETECTED_SIDE_NOISE_FACTOR: f64 = 8.0;

/// How far the space is trusted follows how much of the marked points' deviation from the
/// generic head (after each photo's affine map) it explains: the residual it leaves, as a
/// share of the one the affine maps alone leave, at or under this keeps the whole fit...
///
/// Measured on the perspective test's people (exact points at 1 m): the MakeHuman people
/// leave 0.15-0.55, the heads made outside MakeHuman (stretched, with random bumps)
/// 0.54-0.73. Without the gate those heads came out 5 points worse with the space than
/// without it; with it they are as good, and 4 more such heads, made after the gate was
/// chosen, are too.
pub const SPACE_EXPLAINS_ALL: f64 = 0.45;
/// ... and at or over this drops it (linear between).
pub const SPACE_EXPLAINS_NOTHING: f64 = 0.75;
/// Fewer marked (not detected) points than this leave the space trusted (the gate judges
/// on marked points only).
const MIN_MARKED_TO_GATE: usize = 10;

/// One marked point as the shape fit sees it: its vertex should be at `target` in
/// `view`'s model plane (metres; front (x, y), side (z, y)).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Observation {
    pub vertex: u32,
    pub view: View,
    pub target: [f64; 2],
    /// 0..=1: the point's weight (confidence).
    pub weight: f64,
    /// Found by a detector (see [`DETECTED_FRONT_NOISE_FACTOR`]).
    pub detected: bool,
}

/// The shape coefficients (standard deviations) that best explain `observations` of the
/// head `generic` (metres) under the prior, with point noise `noise_m`; all zero when the
/// system cannot be solved.
pub(crate) fn coefficients(
    space: &ShapeSpace,
    generic: &[[f64; 3]],
    observations: &[Observation],
    noise_m: f64,
) -> Vec<f64> {
    let n = space.components();
    // Unknowns: the n shape coefficients, then per view an affine map of its plane (6 each),
    // which is not kept: the field's own affine term carries it (a photo's leftover
    // scale, shear or shift is not a shape).
    let mut views: Vec<View> = Vec::new();
    for o in observations {
        if o.weight > 0.0 && !views.contains(&o.view) {
            views.push(o.view);
        }
    }
    let nuisance = |view: View| n + 6 * views.iter().position(|&v| v == view).unwrap_or(0);
    let total = n + 6 * views.len();
    // Normal equations of sum_o w |P B a + A g - r|^2 / noise^2 + |a|^2.
    let mut m = vec![0.0; total * total];
    let mut b = vec![0.0; total];
    let inv_var = 1.0 / (noise_m * noise_m);
    let mut rows = vec![[0.0; 2]; total];
    for o in observations {
        if o.weight <= 0.0 {
            continue;
        }
        let v = o.vertex as usize;
        let g = plane(o.view, generic[v]);
        let r = [o.target[0] - g[0], o.target[1] - g[1]];
        rows.iter_mut().for_each(|x| *x = [0.0; 2]);
        for (c, row) in rows.iter_mut().enumerate().take(n) {
            *row = plane(o.view, space.displacement(c, v).map(f64::from));
        }
        let at = nuisance(o.view);
        for axis in 0..2 {
            for (k, x) in [g[0], g[1], 1.0].into_iter().enumerate() {
                rows[at + 3 * axis + k][axis] = x;
            }
        }
        let w = o.weight * inv_var
            / match (o.detected, o.view) {
                (false, _) => 1.0,
                (true, View::Front) => DETECTED_FRONT_NOISE_FACTOR.powi(2),
                (true, View::Side) => DETECTED_SIDE_NOISE_FACTOR.powi(2),
            };
        for i in 0..total {
            if rows[i] == [0.0; 2] {
                continue;
            }
            for axis in 0..2 {
                b[i] += w * rows[i][axis] * r[axis];
            }
            for j in i..total {
                m[i * total + j] += w * (rows[i][0] * rows[j][0] + rows[i][1] * rows[j][1]);
            }
        }
    }
    for i in 0..total {
        // the prior on the shape (the affine maps have none)
        if i < n {
            m[i * total + i] += 1.0;
        }
        for j in 0..i {
            m[i * total + j] = m[j * total + i];
        }
    }
    let Some(inv) = invert(&m, total) else {
        return vec![0.0; n];
    };
    let solve = |inv: &[f64], range: std::ops::Range<usize>| -> Vec<f64> {
        let mut x = vec![0.0; total];
        let k = range.len();
        for (i, row) in range.clone().enumerate() {
            x[row] = range
                .clone()
                .enumerate()
                .map(|(j, col)| inv[i * k + j] * b[col])
                .sum();
        }
        x
    };
    let x = solve(&inv, 0..total);
    // The same with the affine maps alone (no shape), to see how much the space explains.
    let k = total - n;
    let mut affine_only = vec![0.0; k * k];
    for i in 0..k {
        for j in 0..k {
            affine_only[i * k + j] = m[(n + i) * total + n + j];
        }
    }
    let residual = |x: &[f64]| -> f64 {
        let (mut sum, mut weights) = (0.0, 0.0);
        for o in observations
            .iter()
            .filter(|o| o.weight > 0.0 && !o.detected)
        {
            let v = o.vertex as usize;
            let g = plane(o.view, generic[v]);
            let mut r = [o.target[0] - g[0], o.target[1] - g[1]];
            for (c, &a) in x.iter().enumerate().take(n) {
                let d = plane(o.view, space.displacement(c, v).map(f64::from));
                r[0] -= a * d[0];
                r[1] -= a * d[1];
            }
            let at = nuisance(o.view);
            for (axis, r) in r.iter_mut().enumerate() {
                let map = &x[at + 3 * axis..at + 3 * axis + 3];
                *r -= map[0] * g[0] + map[1] * g[1] + map[2];
            }
            sum += o.weight * (r[0] * r[0] + r[1] * r[1]);
            weights += o.weight;
        }
        (sum / weights.max(f64::MIN_POSITIVE)).sqrt()
    };
    // Only marked points judge: a finder's own errors (a few millimetres) would close the
    // gate, and the detected noise factors already hold the space back for them.
    let marked = observations
        .iter()
        .filter(|o| o.weight > 0.0 && !o.detected)
        .count();
    let explained = if marked < MIN_MARKED_TO_GATE {
        0.0
    } else {
        invert(&affine_only, k).map_or(0.0, |inv| {
            let before = residual(&solve(&inv, n..total));
            if before > 0.0 {
                residual(&x) / before
            } else {
                0.0
            }
        })
    };
    let trust = ((SPACE_EXPLAINS_NOTHING - explained)
        / (SPACE_EXPLAINS_NOTHING - SPACE_EXPLAINS_ALL))
        .clamp(0.0, 1.0);
    x[..n].iter().map(|a| trust * a).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use omokage_generic_model::GenericModel;

    #[test]
    fn a_head_inside_the_space_is_found_again_from_its_points() {
        let model = GenericModel::load().unwrap();
        let space = model.shape_space().unwrap();
        let generic: Vec<[f64; 3]> = model.positions.iter().map(|p| p.map(f64::from)).collect();
        let truth: Vec<f64> = (0..space.components())
            .map(|c| {
                if c < 6 {
                    [1.5, -1.0, 0.8, -0.5, 1.2, 0.7][c]
                } else {
                    0.0
                }
            })
            .collect();
        let moved = space.displacements(&truth);
        let mut obs = Vec::new();
        for view in [View::Front, View::Side] {
            for f in model.feature_points_in(view) {
                let v = f.vertex as usize;
                let p = std::array::from_fn(|k| generic[v][k] + moved[v][k]);
                obs.push(Observation {
                    vertex: f.vertex,
                    view,
                    target: plane(view, p),
                    weight: 1.0,
                    detected: false,
                });
            }
        }
        let found = coefficients(space, &generic, &obs, 1e-4);
        let found_d = space.displacements(&found);
        let rms = |d: &[[f64; 3]]| {
            (d.iter()
                .map(|p| p.iter().map(|x| x * x).sum::<f64>())
                .sum::<f64>()
                / d.len() as f64)
                .sqrt()
        };
        let err: Vec<[f64; 3]> = moved
            .iter()
            .zip(&found_d)
            .map(|(a, b)| std::array::from_fn(|k| a[k] - b[k]))
            .collect();
        // the points pin most of the shape: the whole head's error is a fraction of the shape
        assert!(
            rms(&err) < 0.35 * rms(&moved),
            "error {} m of a {} m shape",
            rms(&err),
            rms(&moved)
        );
        // with no points the prior keeps the generic head
        assert!(
            coefficients(space, &generic, &[], 1e-3)
                .iter()
                .all(|&a| a == 0.0)
        );
    }
}
