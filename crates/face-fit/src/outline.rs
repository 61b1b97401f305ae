//! The head's outline in a side photo as dense evidence between the feature points.
//!
//! A profile photo shows the whole curve of the head's midline: forehead, nose, lips, chin,
//! throat, and over the top to the back of the head and the nape. The generic head's
//! occluding contour in that view is its midline's outer edge ([`profile_contour`]: the
//! midline vertices on its side silhouette, a few degrees apart round the head's centre,
//! in that order). After the points' fit, each contour vertex is seen through the photo's
//! camera, and where the photo's outline crosses the contour's normal there, the vertex is
//! moved to it ([`outline_targets`]): only across the contour (along it, the outline says
//! nothing), only when the outline is near (hair, a collar or a missed edge are left
//! alone), and not next to a feature point (the points are better evidence). Those targets
//! join the points in the side photo's interpolation with their own smoothing
//! ([`OUTLINE_SMOOTHING`]).

use omokage_generic_model::{GenericModel, Material, View};

/// Angular spacing of the contour's vertices around the head's centre, degrees.
const CONTOUR_STEP_DEG: f64 = 3.0;
/// Contour vertices closer than this to a side feature point are left to the point, metres.
const NEAR_POINT_M: f64 = 0.008;
/// Farthest an outline may be from the contour's image to move it, metres (at the head).
const MAX_MOVE_M: f64 = 0.012;
/// How far along the contour (across its normal) the outline point may lie, metres.
const MAX_ALONG_M: f64 = 0.003;
/// Contour neighbours farther apart than this (the gap at the neck) give no normal, metres.
const MAX_NEIGHBOUR_M: f64 = 0.03;
/// Smoothing lambda of an outline target in the interpolation (see `Method::Smooth`):
/// an outline is dense but each of its points is less sure than a feature point. 0.3, 1
/// and 3 give the same face-region figures within a point (crates/person perspective_fit).
pub const OUTLINE_SMOOTHING: f64 = 1.0;

/// Cell size of the generic head's side silhouette, metres.
const SILHOUETTE_CELL_M: f64 = 0.001;

/// The generic head's profile contour: midline skin vertices on the head's silhouette in a
/// side view (within [`SILHOUETTE_CELL_M`] of its edge, so not the mouth's or the
/// throat's inside), each the farthest from the head's centre within [`CONTOUR_STEP_DEG`]
/// of direction, ordered around the centre, without those near a side feature point or
/// below the neck's points (the neck's cut, a collar).
pub fn profile_contour(model: &GenericModel) -> Vec<u32> {
    let pos = |v: u32| model.positions[v as usize];
    let side_points: Vec<[f32; 3]> = model
        .feature_points_in(View::Side)
        .map(|f| pos(f.vertex))
        .collect();
    let lowest = ["neck_front", "neck_back", "throat", "nape"]
        .iter()
        .filter_map(|n| model.feature_point(n))
        .map(|f| pos(f.vertex)[1])
        .fold(f32::INFINITY, f32::min);
    let Some(tragus) = model.feature_point("tragus").map(|f| pos(f.vertex)) else {
        return Vec::new();
    };
    let skin = model.part(Material::Skin);
    let on_edge = silhouette_edge(model, &model.triangles[skin]);
    // the head's centre in (z, y): over the ear, halfway up to the eyes
    let centre = [tragus[2] as f64 + 0.02, tragus[1] as f64 * 0.5];
    let bins = (360.0 / CONTOUR_STEP_DEG).round() as usize;
    let mut best: Vec<Option<(f64, u32)>> = vec![None; bins];
    let mut is_skin = vec![false; model.positions.len()];
    for t in &model.triangles[model.part(Material::Skin)] {
        for &v in t {
            is_skin[v as usize] = true;
        }
    }
    for (v, p) in model.positions.iter().enumerate() {
        if !is_skin[v] || p[0].abs() > 1e-4 || p[1] < lowest || !on_edge(*p) {
            continue;
        }
        let (dz, dy) = (p[2] as f64 - centre[0], p[1] as f64 - centre[1]);
        let angle = dy.atan2(dz).to_degrees().rem_euclid(360.0);
        let bin = ((angle / CONTOUR_STEP_DEG) as usize).min(bins - 1);
        let r = dz.hypot(dy);
        if best[bin].is_none_or(|(rb, _)| r > rb) {
            best[bin] = Some((r, v as u32));
        }
    }
    best.into_iter()
        .flatten()
        .map(|(_, v)| v)
        .filter(|&v| {
            let p = pos(v);
            side_points.iter().all(|q| {
                let d2: f32 = (0..3).map(|k| (p[k] - q[k]).powi(2)).sum();
                d2.sqrt() as f64 >= NEAR_POINT_M
            })
        })
        .collect()
}

/// The side silhouette of `triangles` (rasterised in (z, y) at [`SILHOUETTE_CELL_M`]): a test
/// of whether a point lies on its edge (a cell within two of its own is outside).
fn silhouette_edge<'a>(
    model: &'a GenericModel,
    triangles: &'a [[u32; 3]],
) -> impl Fn([f32; 3]) -> bool + 'a {
    let c = SILHOUETTE_CELL_M;
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for t in triangles {
        for &v in t {
            let p = model.positions[v as usize];
            for (k, x) in [p[2] as f64, p[1] as f64].into_iter().enumerate() {
                lo[k] = lo[k].min(x);
                hi[k] = hi[k].max(x);
            }
        }
    }
    let (lo, hi) = (
        [lo[0] - 2.0 * c, lo[1] - 2.0 * c],
        [hi[0] + 2.0 * c, hi[1] + 2.0 * c],
    );
    let (w, h) = (
        ((hi[0] - lo[0]) / c).ceil().max(1.0) as usize,
        ((hi[1] - lo[1]) / c).ceil().max(1.0) as usize,
    );
    let mut inside = vec![false; w * h];
    for t in triangles {
        let q: Vec<[f64; 2]> = t
            .iter()
            .map(|&v| {
                let p = model.positions[v as usize];
                [(p[2] as f64 - lo[0]) / c, (p[1] as f64 - lo[1]) / c]
            })
            .collect();
        let (x0, x1) = (
            q.iter().map(|p| p[0]).fold(f64::MAX, f64::min),
            q.iter().map(|p| p[0]).fold(f64::MIN, f64::max),
        );
        let (y0, y1) = (
            q.iter().map(|p| p[1]).fold(f64::MAX, f64::min),
            q.iter().map(|p| p[1]).fold(f64::MIN, f64::max),
        );
        let area =
            (q[1][0] - q[0][0]) * (q[2][1] - q[0][1]) - (q[2][0] - q[0][0]) * (q[1][1] - q[0][1]);
        for y in (y0.floor().max(0.0) as usize)..=(y1.ceil() as usize).min(h - 1) {
            for x in (x0.floor().max(0.0) as usize)..=(x1.ceil() as usize).min(w - 1) {
                let p = [x as f64 + 0.5, y as f64 + 0.5];
                let edge = |a: [f64; 2], b: [f64; 2]| {
                    (b[0] - a[0]) * (p[1] - a[1]) - (p[0] - a[0]) * (b[1] - a[1])
                };
                let (e0, e1, e2) = (edge(q[0], q[1]), edge(q[1], q[2]), edge(q[2], q[0]));
                let covered = if area >= 0.0 {
                    e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0
                } else {
                    e0 <= 0.0 && e1 <= 0.0 && e2 <= 0.0
                };
                // a cell the triangle's corner falls in counts too (thin triangles)
                if covered
                    || q.iter()
                        .any(|c| c[0].floor() as usize == x && c[1].floor() as usize == y)
                {
                    inside[y * w + x] = true;
                }
            }
        }
    }
    move |p: [f32; 3]| {
        let x = ((p[2] as f64 - lo[0]) / c) as isize;
        let y = ((p[1] as f64 - lo[1]) / c) as isize;
        let at = |x: isize, y: isize| {
            x >= 0
                && y >= 0
                && (x as usize) < w
                && (y as usize) < h
                && inside[y as usize * w + x as usize]
        };
        (-2..=2).any(|dy| (-2..=2).any(|dx| !at(x + dx, y + dy)))
    }
}

/// Where the photo's outline puts each contour vertex: `(vertex, target in the side view's
/// plane (z, y), metres)`. `current` are the vertices' positions after the points' fit
/// (metres); `project` maps a model point to the photo (pixels; `None` when it cannot be
/// seen), `back_project` a pixel at a model point's depth back to the model (metres);
/// `outline` the outline's pixels (a left profile already mirrored); `px_per_m` the photo's
/// magnification at the head.
pub fn outline_targets(
    contour: &[u32],
    current: &[[f64; 3]],
    outline: &[[f64; 2]],
    px_per_m: f64,
    project: impl Fn([f64; 3]) -> Option<[f64; 2]>,
    back_project: impl Fn([f64; 2], [f64; 3]) -> [f64; 3],
) -> Vec<(u32, [f64; 2])> {
    if outline.is_empty() || contour.len() < 3 {
        return Vec::new();
    }
    let seen: Vec<Option<[f64; 2]>> = contour
        .iter()
        .map(|&v| project(current[v as usize]))
        .collect();
    let (max_move, max_along) = (MAX_MOVE_M * px_per_m, (MAX_ALONG_M * px_per_m).max(1.5));
    let mut out = Vec::new();
    for i in 0..contour.len() {
        let (before, after) = (
            (i + contour.len() - 1) % contour.len(),
            (i + 1) % contour.len(),
        );
        let apart = |j: usize| {
            let (p, r) = (current[contour[i] as usize], current[contour[j] as usize]);
            (0..3).map(|k| (p[k] - r[k]).powi(2)).sum::<f64>().sqrt() > MAX_NEIGHBOUR_M
        };
        if apart(before) || apart(after) {
            continue; // an end of the contour: the normal would cross the neck's gap
        }
        let (Some(q), Some(a), Some(b)) = (seen[i], seen[before], seen[after]) else {
            continue;
        };
        let t = [b[0] - a[0], b[1] - a[1]];
        let len = t[0].hypot(t[1]);
        if len < 1e-9 {
            continue;
        }
        let t = [t[0] / len, t[1] / len];
        let n = [t[1], -t[0]];
        // where the outline crosses the normal through q nearest to q (the outline points
        // within reach of the normal line; another crossing, such as the nose's underside
        // seen from its bridge, is farther)
        let mut pick: Option<f64> = None;
        for o in outline {
            let d = [o[0] - q[0], o[1] - q[1]];
            let (along, across) = (d[0] * t[0] + d[1] * t[1], d[0] * n[0] + d[1] * n[1]);
            if along.abs() <= max_along
                && across.abs() <= max_move
                && pick.is_none_or(|best| across.abs() < best.abs())
            {
                pick = Some(across);
            }
        }
        if let Some(across) = pick {
            let v = contour[i];
            let target = [q[0] + across * n[0], q[1] + across * n[1]];
            let p = back_project(target, current[v as usize]);
            out.push((v, [p[2], p[1]]));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_contour_runs_round_the_midline_and_leaves_the_points_alone() {
        let model = GenericModel::load().unwrap();
        let c = profile_contour(&model);
        assert!(c.len() >= 30, "{} contour vertices", c.len());
        // it reaches the face's front (near the nose tip's depth) and the back of the head
        let z: Vec<f32> = c.iter().map(|&v| model.positions[v as usize][2]).collect();
        let nose = model.positions[model.feature_point("nose_tip").unwrap().vertex as usize];
        let back = model.positions[model.feature_point("back_of_head").unwrap().vertex as usize];
        let (zmax, zmin) = z
            .iter()
            .fold((f32::MIN, f32::MAX), |(a, b), &x| (a.max(x), b.min(x)));
        assert!(
            zmax > nose[2] - 0.02 && zmin < back[2] + 0.02,
            "{zmin} .. {zmax}"
        );
        for &v in &c {
            assert!(model.positions[v as usize][0].abs() < 1e-4);
        }
    }

    #[test]
    fn a_contour_moves_across_to_the_outline_and_not_to_a_far_one() {
        // a circle of radius 0.1 m seen orthographically at 1000 px/m; the outline 5 mm out
        let contour: Vec<u32> = (0..36).collect();
        let current: Vec<[f64; 3]> = (0..36)
            .map(|i| {
                let a = (i as f64 * 10.0).to_radians();
                [0.0, 0.1 * a.sin(), 0.1 * a.cos()]
            })
            .collect();
        let project = |p: [f64; 3]| Some([500.0 + 1000.0 * p[2], 500.0 - 1000.0 * p[1]]);
        let back =
            |px: [f64; 2], p: [f64; 3]| [p[0], (500.0 - px[1]) / 1000.0, (px[0] - 500.0) / 1000.0];
        let ring = |r: f64| -> Vec<[f64; 2]> {
            (0..3600)
                .map(|i| {
                    let a = (i as f64 / 10.0).to_radians();
                    [500.0 + 1000.0 * r * a.cos(), 500.0 - 1000.0 * r * a.sin()]
                })
                .collect()
        };
        let near = outline_targets(&contour, &current, &ring(0.105), 1000.0, project, back);
        assert_eq!(near.len(), 36);
        for (_, t) in &near {
            let r = t[0].hypot(t[1]);
            assert!((r - 0.105).abs() < 2e-4, "{r}");
        }
        let far = outline_targets(&contour, &current, &ring(0.13), 1000.0, project, back);
        assert!(far.is_empty());
    }
}
