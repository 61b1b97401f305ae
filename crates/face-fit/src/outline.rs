//! The head's outline in a photo as dense evidence between the feature points.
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
//!
//! A front photo shows the face's outline from temple to temple round the jaw and the
//! chin. Where the face's edge lies depends on the camera (the nearer it is, the further
//! forward round the cheeks it runs), so it is found anew for each camera
//! ([`face_contour`]: the skin edges between triangles that face the camera and ones turned
//! away from it, of those the outermost seen from the nose tip) and moved the same way,
//! along its normal in the image ([`face_outline_targets`]).

use std::collections::HashMap;

use omokage_generic_model::{GenericModel, Material, SideSilhouette, View};

/// Angular spacing of the contour's vertices around the head's centre, degrees.
pub const CONTOUR_STEP_DEG: f64 = 3.0;
/// Contour vertices closer than this to a feature point of the photo's view are left to
/// the point, metres.
pub const NEAR_POINT_M: f64 = 0.008;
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
/// The same for a front photo's face outline (see [`face_contour`]).
pub const FACE_OUTLINE_SMOOTHING: f64 = 3.0;

/// The face's edge in a front photo: where the skin turns from facing the camera to facing
/// more than this far away (the cosine of the angle between the surface normal and the
/// direction to the camera). At the cheeks that is just inside the occluding contour; at
/// the jaw, whose underside still faces a level camera a little, it is the jaw's edge the
/// photo shows (an occluding contour, cosine 0, would be found only from above).
pub const FACING_COS: f64 = 0.25;

/// The face's outline in a front photo starts this far ahead of the tragus, metres.
pub const FACE_AHEAD_OF_TRAGUS_M: f64 = 0.01;

/// Cell size of the generic head's side silhouette, metres.
pub const SILHOUETTE_CELL_M: f64 = 0.001;

/// The generic head's profile contour: midline skin vertices on the head's silhouette in a
/// side view (within two cells of [`SILHOUETTE_CELL_M`] of its edge, so not the mouth's or
/// the throat's inside), each the farthest from the head's centre within [`CONTOUR_STEP_DEG`]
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
    let mask = SideSilhouette::new(model, &model.triangles[skin], SILHOUETTE_CELL_M);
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
        if !is_skin[v]
            || p[0].abs() > 1e-4
            || p[1] < lowest
            || !mask.near_edge(p[2] as f64, p[1] as f64, 2)
        {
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
    let mut across = Vec::new();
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
        across.push((contour[i], q, [t[1] / len, -t[0] / len]));
    }
    move_across(&across, current, outline, px_per_m, back_project)
        .into_iter()
        .map(|(v, p)| (v, [p[2], p[1]]))
        .collect()
}

/// Moves each `(vertex, image position, image normal)` across to where the outline crosses
/// the normal line nearest to the image position: the vertex's new model position (at its
/// depth in `current`), or nothing when no outline pixel lies within reach of the line.
fn move_across(
    across: &[(u32, [f64; 2], [f64; 2])],
    current: &[[f64; 3]],
    outline: &[[f64; 2]],
    px_per_m: f64,
    back_project: impl Fn([f64; 2], [f64; 3]) -> [f64; 3],
) -> Vec<(u32, [f64; 3])> {
    let (max_move, max_along) = (MAX_MOVE_M * px_per_m, (MAX_ALONG_M * px_per_m).max(1.5));
    let mut out = Vec::new();
    for &(v, q, n) in across {
        let t = [-n[1], n[0]];
        // the outline points within reach of the normal line, the nearest crossing (another
        // crossing, such as the nose's underside seen from its bridge, is farther)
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
            let target = [q[0] + across * n[0], q[1] + across * n[1]];
            out.push((v, back_project(target, current[v as usize])));
        }
    }
    out
}

/// The face's edge in a front photo, from the temples down the cheeks and the jaw to the
/// chin, as vertices of the head at `current` (metres, the model's vertex order): the skin
/// vertices between triangles that face a camera `toward_camera` points to (from a model
/// point, any length) and ones turned away from it past [`FACING_COS`], in front of the
/// ears ([`FACE_AHEAD_OF_TRAGUS_M`]), from the chin's height to just over the temples,
/// beside the eyes or below the mouth's corners (the eyes' and the nose's own edges are
/// between), away from the front points ([`NEAR_POINT_M`]), with the normal pointing away
/// from the nose tip in the image, and of those the farthest in the image from the nose tip
/// within each [`CONTOUR_STEP_DEG`] of direction (so not the nose's, the lips' or the
/// eyelids' own edges). Each comes with where it is seen (`project`, pixels) and its
/// outward normal there (a unit vector in the image).
pub fn face_contour(
    model: &GenericModel,
    current: &[[f64; 3]],
    toward_camera: impl Fn([f64; 3]) -> [f64; 3],
    project: impl Fn([f64; 3]) -> Option<[f64; 2]>,
) -> Vec<(u32, [f64; 2], [f64; 2])> {
    let generic = |n: &str| {
        model
            .feature_point(n)
            .map(|f| model.positions[f.vertex as usize])
    };
    let (Some(tragus), Some(chin), Some(temple), Some(eye), Some(mouth), Some(nose)) = (
        generic("tragus"),
        generic("chin"),
        generic("temple_r"),
        generic("eye_r_outer"),
        generic("mouth_r_corner"),
        model.feature_point("nose_tip"),
    ) else {
        return Vec::new();
    };
    let Some(centre) = project(current[nose.vertex as usize]) else {
        return Vec::new();
    };
    let front_points: Vec<[f32; 3]> = model
        .feature_points_in(View::Front)
        .map(|f| model.positions[f.vertex as usize])
        .collect();
    let skin = &model.triangles[model.part(Material::Skin)];
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    // each edge's facing triangles (bit 0: one faces the camera, bit 1: one faces away,
    // both by FACING_COS),
    // and area-weighted vertex normals
    let mut edges: HashMap<(u32, u32), u8> = HashMap::new();
    let mut normals = vec![[0.0f64; 3]; current.len()];
    for t in skin {
        let [a, b, c] = t.map(|v| current[v as usize]);
        let n = cross(sub(b, a), sub(c, a));
        let mid = std::array::from_fn(|k| (a[k] + b[k] + c[k]) / 3.0);
        let to = toward_camera(mid);
        let cos = dot(n, to) / (dot(n, n) * dot(to, to)).sqrt().max(1e-30);
        let bit = if cos > FACING_COS { 1 } else { 2 };
        for (i, j) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            *edges.entry((i.min(j), i.max(j))).or_default() |= bit;
        }
        for &v in t {
            for k in 0..3 {
                normals[v as usize][k] += n[k];
            }
        }
    }
    let mut on_contour = vec![false; current.len()];
    for (&(i, j), &bits) in &edges {
        if bits == 3 {
            on_contour[i as usize] = true;
            on_contour[j as usize] = true;
        }
    }
    let bins = (360.0 / CONTOUR_STEP_DEG).round() as usize;
    let mut best: Vec<Option<(f64, u32, [f64; 2])>> = vec![None; bins];
    for (v, &on) in on_contour.iter().enumerate() {
        let g = model.positions[v];
        if !on
            || g[2] < tragus[2] + FACE_AHEAD_OF_TRAGUS_M as f32
            || g[1] < chin[1] - 0.005
            || g[1] > temple[1] + 0.01
            || (g[0].abs() < eye[0].abs() && g[1] > mouth[1])
            || front_points.iter().any(|q| {
                let d2: f32 = (0..3).map(|k| (g[k] - q[k]).powi(2)).sum();
                d2.sqrt() < NEAR_POINT_M as f32
            })
        {
            continue;
        }
        let p = current[v];
        let Some(q) = project(p) else {
            continue;
        };
        let n = normals[v];
        let len = dot(n, n).sqrt();
        if len == 0.0 {
            continue;
        }
        let step = 0.005 / len;
        let Some(qn) = project(std::array::from_fn(|k| p[k] + step * n[k])) else {
            continue;
        };
        let d = [qn[0] - q[0], qn[1] - q[1]];
        let dl = d[0].hypot(d[1]);
        if dl < 1e-9 {
            continue;
        }
        let (dx, dy) = (q[0] - centre[0], q[1] - centre[1]);
        if d[0] * dx + d[1] * dy <= 0.0 {
            continue; // facing the nose: a fold inside the face, or behind the jaw
        }
        let angle = dy.atan2(dx).to_degrees().rem_euclid(360.0);
        let bin = ((angle / CONTOUR_STEP_DEG) as usize).min(bins - 1);
        let r = dx.hypot(dy);
        if best[bin].is_none_or(|(rb, _, _)| r > rb) {
            best[bin] = Some((r, v as u32, [d[0] / dl, d[1] / dl]));
        }
    }
    best.into_iter()
        .flatten()
        .filter_map(|(_, v, n)| project(current[v as usize]).map(|q| (v, q, n)))
        .collect()
}

/// Where the front photo's outline puts each face contour vertex (see [`face_contour`]):
/// `(vertex, target in the front view's plane (x, y), metres)`. The arguments as for
/// [`outline_targets`].
pub fn face_outline_targets(
    contour: &[(u32, [f64; 2], [f64; 2])],
    current: &[[f64; 3]],
    outline: &[[f64; 2]],
    px_per_m: f64,
    back_project: impl Fn([f64; 2], [f64; 3]) -> [f64; 3],
) -> Vec<(u32, [f64; 2])> {
    move_across(contour, current, outline, px_per_m, back_project)
        .into_iter()
        .map(|(v, p)| (v, [p[0], p[1]]))
        .collect()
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

    #[test]
    fn the_face_contour_runs_round_the_jaw_and_moves_out_to_a_wider_face() {
        let model = GenericModel::load().unwrap();
        let generic: Vec<[f64; 3]> = model.positions.iter().map(|p| p.map(f64::from)).collect();
        // seen from the front, orthographically, at 1000 px per metre
        let project = |p: [f64; 3]| Some([500.0 + 1000.0 * p[0], 500.0 - 1000.0 * p[1]]);
        let back =
            |px: [f64; 2], p: [f64; 3]| [(px[0] - 500.0) / 1000.0, (500.0 - px[1]) / 1000.0, p[2]];
        let contour = face_contour(&model, &generic, |_| [0.0, 0.0, 1.0], project);
        let at = |n: &str| model.positions[model.feature_point(n).unwrap().vertex as usize];
        let mouth = at("mouth_r_corner");
        let x = |v: u32| generic[v as usize][0];
        let y = |v: u32| generic[v as usize][1];
        let left = contour.iter().filter(|c| x(c.0) > 0.03).count();
        let right = contour.iter().filter(|c| x(c.0) < -0.03).count();
        let jaw = contour
            .iter()
            .filter(|c| x(c.0).abs() < 0.03 && y(c.0) < mouth[1] as f64 - 0.02)
            .count();
        assert!(
            left >= 8 && right >= 8 && jaw >= 3,
            "{left} / {right} / {jaw}"
        );
        // the sides are the face's edge: within 4 mm of the widest skin ahead of the ears at
        // their height
        let tragus = at("tragus")[2] as f64 + FACE_AHEAD_OF_TRAGUS_M;
        let skin: Vec<u32> = model.triangles[model.part(Material::Skin)]
            .iter()
            .flatten()
            .copied()
            .collect();
        let on_edge = contour
            .iter()
            .filter(|c| x(c.0).abs() > 0.03)
            .filter(|c| {
                let widest = skin
                    .iter()
                    .filter(|&&v| {
                        generic[v as usize][2] >= tragus
                            && (y(v) - y(c.0)).abs() < 0.003
                            && x(v) * x(c.0) > 0.0
                    })
                    .map(|&v| x(v).abs())
                    .fold(0.0, f64::max);
                x(c.0).abs() > widest - 0.004
            })
            .count();
        assert!(
            on_edge * 10 >= (left + right) * 9,
            "{on_edge} of {}",
            left + right
        );

        // a face 6 % wider: its outline (the wide head's contour, joined up) draws the
        // sides out by about 6 % of their distance from the midline
        let wide: Vec<[f64; 3]> = generic.iter().map(|p| [p[0] * 1.06, p[1], p[2]]).collect();
        let seen: Vec<[f64; 2]> = face_contour(&model, &wide, |_| [0.0, 0.0, 1.0], project)
            .into_iter()
            .map(|(_, q, _)| q)
            .collect();
        let mut outline = Vec::new();
        for pair in seen.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            let d = (b[0] - a[0]).hypot(b[1] - a[1]);
            let n = if d < 10.0 { d.ceil() as usize } else { 1 };
            for k in 0..n {
                let t = k as f64 / n as f64;
                outline.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
            }
        }
        let targets = face_outline_targets(&contour, &generic, &outline, 1000.0, back);
        assert!(
            targets.len() * 2 >= contour.len(),
            "{} of {}",
            targets.len(),
            contour.len()
        );
        let sides: Vec<f64> = targets
            .iter()
            .filter(|(v, _)| x(*v).abs() > 0.05)
            .map(|&(v, t)| t[0] / x(v) - 1.0)
            .collect();
        assert!(sides.len() >= 6, "{} side targets", sides.len());
        let mean = sides.iter().sum::<f64>() / sides.len() as f64;
        assert!(
            (0.04..0.08).contains(&mean),
            "sides moved out by {:.1} %",
            100.0 * mean
        );
    }
}
