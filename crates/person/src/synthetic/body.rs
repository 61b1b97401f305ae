//! Neck and shoulders under the generic head, which ends at a cut across the neck: a tube
//! that starts exactly on the cut (same vertices, so there is no seam), continues the neck
//! straight down in skin colour, then a collar and clothes that flare out to the shoulders
//! and go down out of the frame.

use std::collections::HashMap;

use omokage_generic_model::GenericModel;
use omokage_render::{Texture, Wrap, linear_to_srgb8, srgb8_to_linear};

use super::rng::hash3;

use crate::PersonError;

/// Shape and colour of the neck extension and the clothes (metres, sRGB).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// Clothing colour, sRGB.
    pub clothing: [u8; 3],
    /// Visible neck below the head model's cut, metres (down to the collar; the neck's
    /// base is tilted: half as long again at the front, half as long at the back).
    pub neck_length_m: f32,
    /// Half the width across the shoulders, metres (about 0.19-0.25).
    pub shoulder_half_width_m: f32,
    /// Half the depth of the chest, metres (about 0.09-0.13).
    pub chest_half_depth_m: f32,
    /// Slope of the shoulders from the collar out to the deltoids' round, degrees below the
    /// horizontal (about 15-25).
    pub shoulder_slope_deg: f32,
    /// How far the chest's centre is in front of the neck's (+z), metres.
    pub chest_forward_m: f32,
    /// Collar radius relative to the neck's (> 1: the collar stands off the neck).
    pub collar_scale: f32,
    /// Radius of the (sleeved) upper arms, metres.
    pub arm_radius_m: f32,
}

impl Default for Body {
    fn default() -> Self {
        Body {
            clothing: [60, 70, 95],
            neck_length_m: 0.025,
            shoulder_half_width_m: 0.215,
            chest_half_depth_m: 0.11,
            shoulder_slope_deg: 20.0,
            chest_forward_m: 0.015,
            collar_scale: 1.12,
            arm_radius_m: 0.05,
        }
    }
}

/// The boundary loop of the neck cut: vertex indices (one per welded position of the
/// generic head), in the order the head's triangles run the boundary edges.
pub(crate) fn neck_loop(model: &GenericModel) -> Result<Vec<u32>, PersonError> {
    let bad = |m: &str| PersonError::Invalid(format!("the head has no usable neck cut: {m}"));
    let pos = &model.positions;
    let min_y = pos.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min);
    // weld duplicated seam vertices by position
    let mut weld: HashMap<[u32; 3], u32> = HashMap::new();
    let canon: Vec<u32> = pos
        .iter()
        .enumerate()
        .map(|(i, p)| *weld.entry(p.map(f32::to_bits)).or_insert(i as u32))
        .collect();
    let mut edges: HashMap<(u32, u32), (u32, u32)> = HashMap::new();
    for t in &model.triangles {
        for k in 0..3 {
            let (a, b) = (canon[t[k] as usize], canon[t[(k + 1) % 3] as usize]);
            let key = (a.min(b), a.max(b));
            let e = edges.entry(key).or_insert((0, 0));
            // count, and remember the direction of the first use
            if e.0 == 0 {
                e.1 = if a < b { 0 } else { 1 };
            }
            e.0 += 1;
        }
    }
    let low = |v: u32| pos[v as usize][1] < min_y + 0.03;
    // directed boundary edges as the triangles run them
    let mut next: HashMap<u32, u32> = HashMap::new();
    for (&(a, b), &(count, dir)) in &edges {
        if count == 1 && low(a) && low(b) {
            let (s, t) = if dir == 0 { (a, b) } else { (b, a) };
            if next.insert(s, t).is_some() {
                return Err(bad("a vertex starts two boundary edges"));
            }
        }
    }
    if next.len() < 8 {
        return Err(bad("fewer than 8 boundary edges at the bottom"));
    }
    // the longest loop
    let mut best: Vec<u32> = Vec::new();
    let mut seen = std::collections::HashSet::new();
    let mut starts: Vec<u32> = next.keys().copied().collect();
    starts.sort_unstable();
    for s in starts {
        if seen.contains(&s) {
            continue;
        }
        let mut l = vec![s];
        seen.insert(s);
        let mut v = s;
        let mut closed = false;
        while let Some(&n) = next.get(&v) {
            if n == s {
                closed = true;
                break;
            }
            if !seen.insert(n) {
                break;
            }
            l.push(n);
            v = n;
        }
        if closed && l.len() > best.len() {
            best = l;
        }
    }
    if best.len() < 8 {
        return Err(bad("no closed loop"));
    }
    // `best` runs the cut as the head's triangles do; the tube's triangles run the shared
    // edges the other way round, so the tube is oriented like the head (outward).
    Ok(best)
}

/// Side of the square of cloth one tile of [`cloth_texture`] covers, metres.
pub(crate) const CLOTH_TILE_M: f32 = 0.32;

/// Tileable value noise in about `[-1, 1]`: `period` cells across the tile, `(u, v)` in
/// tiles.
fn tile_noise(u: f32, v: f32, period: i32, seed: u64) -> f32 {
    let (x, y) = (u * period as f32, v * period as f32);
    let (i, j) = (x.floor(), y.floor());
    let (fx, fy) = (x - i, y - j);
    let (i, j) = (i as i32, j as i32);
    let h = |a: i32, b: i32| hash3(a.rem_euclid(period), b.rem_euclid(period), seed);
    let sx = fx * fx * (3.0 - 2.0 * fx);
    let sy = fy * fy * (3.0 - 2.0 * fy);
    let top = h(i, j) + (h(i + 1, j) - h(i, j)) * sx;
    let bot = h(i, j + 1) + (h(i + 1, j + 1) - h(i, j + 1)) * sx;
    2.0 * (top + (bot - top) * sy) - 1.0
}

/// A repeating 256 x 256 cloth texture of colour `c` (sRGB) covering [`CLOTH_TILE_M`]:
/// slow mottling (light folds and wear) and a fine grain.
pub(crate) fn cloth_texture(c: [u8; 3], seed: u64) -> Texture {
    let n = 256usize;
    let base = c.map(srgb8_to_linear);
    let mut rgba = Vec::with_capacity(n * n * 4);
    for y in 0..n {
        for x in 0..n {
            let (u, v) = ((x as f32 + 0.5) / n as f32, (y as f32 + 0.5) / n as f32);
            let k = 1.0
                + 0.07 * tile_noise(u, v, 4, seed)
                + 0.03 * tile_noise(u, v, 16, seed ^ 1)
                + 0.04 * tile_noise(u, v, 128, seed ^ 2);
            let p = base.map(|b| linear_to_srgb8(b * k));
            rgba.extend_from_slice(&[p[0], p[1], p[2], 255]);
        }
    }
    Texture::new(n as u32, n as u32, rgba)
        .expect("a 256 x 256 texture")
        .with_wrap(Wrap::Repeat)
}

/// A body mesh in world coordinates plus per-vertex normals and materials.
pub(crate) struct BodyMesh {
    /// World positions (metres).
    pub positions: Vec<[f32; 3]>,
    /// Triangles, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
    /// 0 = skin (neck), 1 = clothes.
    pub material: Vec<u16>,
    /// Vertices of the first ring (the cut itself), by loop index: their positions must be
    /// replaced by the head's exact vertices.
    pub ring: usize,
}

/// The triangles between two rings of `n` vertices starting at `a0` (upper) and `b0`
/// (lower), ordered so the band faces outward when the rings run as (x, z) =
/// (cos t, -sin t) for growing t, as the neck cut does.
fn tube_band(triangles: &mut Vec<[u32; 3]>, a0: usize, b0: usize, n: usize) {
    for i in 0..n {
        let i1 = (i + 1) % n;
        let (a, a1, bb, b1) = (
            (a0 + i) as u32,
            (a0 + i1) as u32,
            (b0 + i) as u32,
            (b0 + i1) as u32,
        );
        triangles.push([a, bb, a1]);
        triangles.push([a1, bb, b1]);
    }
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn lerp3(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    std::array::from_fn(|k| a[k] + (b[k] - a[k]) * t)
}

/// Builds the body below the cut, in world coordinates. `ring_model` are the cut's vertices
/// (in [`neck_loop`] order) in model coordinates, `ring_world` the same after the head's
/// transform: the neck turns from the head's orientation to upright as it goes down.
pub(crate) fn build(ring_model: &[[f32; 3]], ring_world: &[[f32; 3]], body: &Body) -> BodyMesh {
    let n = ring_model.len();
    let mean = |v: &[[f32; 3]]| {
        let mut s = [0.0f32; 3];
        for p in v {
            for k in 0..3 {
                s[k] += p[k];
            }
        }
        s.map(|x| x / v.len() as f32)
    };
    let c0 = mean(ring_model);
    let b = mean(ring_world);
    // unrotated, flattened offsets of the cut around its centre
    let flat: Vec<[f32; 3]> = ring_model
        .iter()
        .map(|p| {
            let o = sub(*p, c0);
            [o[0], 0.0, o[2]]
        })
        .collect();
    let rot: Vec<[f32; 3]> = ring_world.iter().map(|p| sub(*p, b)).collect();
    let mut rings: Vec<Vec<[f32; 3]>> = vec![ring_world.to_vec()];
    let mut mats: Vec<u16> = Vec::new();
    // the neck's base (and the collar) is tilted: lower at the front than at the back
    let len: Vec<f32> = flat
        .iter()
        .map(|o| {
            let r = (o[0] * o[0] + o[2] * o[2]).sqrt().max(1e-6);
            body.neck_length_m * (1.0 + 0.5 * o[2] / r)
        })
        .collect();
    let neck_steps = 4;
    let widen_end = 1.2;
    for k in 1..=neck_steps {
        let s = k as f32 / neck_steps as f32;
        let w = s * s * (3.0 - 2.0 * s);
        let grow = 1.0 + (widen_end - 1.0) * s * s;
        rings.push(
            (0..n)
                .map(|i| {
                    let o = lerp3(rot[i], flat[i], w);
                    let drop = len[i] * s;
                    [b[0] + o[0] * grow, b[1] + o[1] - drop, b[2] + o[2] * grow]
                })
                .collect(),
        );
        mats.push(0);
    }
    let yc: Vec<f32> = len.iter().map(|l| b[1] - l).collect();
    let collar: Vec<[f32; 3]> = flat.iter().map(|o| o.map(|v| v * widen_end)).collect();
    let at = |o: [f32; 3], y: f32| [b[0] + o[0], y, b[2] + o[2]];
    // the collar's edge stands off the neck
    let lip: Vec<[f32; 3]> = collar
        .iter()
        .map(|o| o.map(|v| v * body.collar_scale))
        .collect();
    rings.push((0..n).map(|i| at(collar[i], yc[i] + 0.001)).collect());
    mats.push(0);
    rings.push((0..n).map(|i| at(lip[i], yc[i] - 0.003)).collect());
    mats.push(1);
    // torso cross-section: a superellipse at the polar angle of each cut vertex
    let torso: Vec<[f32; 3]> = flat
        .iter()
        .map(|o| {
            let th = o[2].atan2(o[0]);
            let (c, s) = (th.cos(), th.sin());
            let e = 2.0 / 3.0;
            [
                body.shoulder_half_width_m * c.signum() * c.abs().powf(e),
                0.0,
                body.chest_forward_m + body.chest_half_depth_m * s.signum() * s.abs().powf(e),
            ]
        })
        .collect();
    // the shoulder line seen from the front: straight out and down from the collar at the
    // shoulder's slope (trapezius), then a round (deltoid) until the sides go straight
    // down; toward the chest and the back the same fall over a shorter way out
    let l_side =
        (body.shoulder_half_width_m - lip.iter().map(|o| o[0].abs()).fold(0.0, f32::max)).max(0.04);
    let beta = body.shoulder_slope_deg.clamp(0.0, 60.0).to_radians();
    // the deltoid round holds the arm's top (below)
    let r_arm = body.arm_radius_m.clamp(0.02, 0.08);
    let rho = (r_arm + 0.004).min(0.6 * l_side);
    let cx = l_side - rho;
    let cy = -beta.tan() * (cx + rho * beta.sin()) - rho * beta.cos();
    let p1 = [cx + rho * beta.sin(), cy + rho * beta.cos()];
    let line = p1[0].hypot(p1[1]);
    let phi1 = std::f32::consts::FRAC_PI_2 - beta;
    let total = line + rho * phi1;
    let fall = -cy;
    let y_arm = b[1] - 1.5 * body.neck_length_m - 0.003 - fall;
    let shoulder_steps = 16;
    for j in 1..=shoulder_steps {
        let t = total * j as f32 / shoulder_steps as f32;
        let [x, y] = if t <= line {
            [p1[0] * t / line, p1[1] * t / line]
        } else {
            let phi = phi1 - (t - line) / rho;
            [cx + rho * phi.cos(), cy + rho * phi.sin()]
        };
        let (a, d) = ((x / l_side).clamp(0.0, 1.0), (-y / fall).clamp(0.0, 1.0));
        rings.push(
            (0..n)
                .map(|i| {
                    let top = yc[i] - 0.003;
                    at(lerp3(lip[i], torso[i], a), top - (top - y_arm) * d)
                })
                .collect(),
        );
        mats.push(1);
    }
    // below the shoulders the chest is narrower than the shoulders: the arms hang there
    let chest =
        ((body.shoulder_half_width_m - 1.6 * r_arm) / body.shoulder_half_width_m).clamp(0.4, 1.0);
    for (dy, g) in [
        (0.05, 0.3),
        (0.1, 1.0),
        (0.3, 1.0),
        (0.6, 1.0),
        (0.9, 1.0),
        (1.1, 1.0),
    ] {
        let sx = 1.0 + (chest - 1.0) * g;
        let flare = 1.0 + 0.04 * dy;
        rings.push(
            torso
                .iter()
                .map(|o| at([o[0] * sx * flare, 0.0, o[2] * flare], y_arm - dy))
                .collect(),
        );
        mats.push(1);
    }
    let mut positions = Vec::with_capacity(rings.len() * n);
    for r in &rings {
        positions.extend_from_slice(r);
    }
    let mut triangles = Vec::new();
    let mut material = Vec::new();
    for (k, &m) in mats.iter().enumerate() {
        tube_band(&mut triangles, k * n, (k + 1) * n, n);
        material.resize(triangles.len(), m);
    }
    // the arms: sleeves hanging from under the shoulders' round, their tops inside it
    let m = 16;
    for side in [-1.0f32, 1.0] {
        // just inside the shoulder's outline (no coincident surfaces), its top inside the
        // deltoid round
        let cx = b[0] + side * (body.shoulder_half_width_m - r_arm - 0.001);
        let cz = b[2] + body.chest_forward_m - 0.005;
        let y0 = y_arm;
        let mut arm_rings: Vec<(f32, f32, f32)> =
            [0.2f32, 0.6, 1.0, 1.35, std::f32::consts::FRAC_PI_2]
                .iter()
                .map(|&a| (r_arm * a.sin(), y0 + r_arm * a.cos(), 0.0))
                .collect();
        for t in [0.1f32, 0.35, 0.6, 0.85] {
            arm_rings.push((r_arm * (1.0 - 0.1 * t), y0 - t, side * 0.04 * t));
        }
        let start = positions.len();
        for &(r, y, dx) in &arm_rings {
            for i in 0..m {
                let phi = std::f32::consts::TAU * i as f32 / m as f32;
                positions.push([cx + dx + r * phi.cos(), y, cz - r * phi.sin()]);
            }
        }
        for k in 0..arm_rings.len() - 1 {
            tube_band(&mut triangles, start + k * m, start + (k + 1) * m, m);
        }
        material.resize(triangles.len(), 1);
    }
    BodyMesh {
        positions,
        triangles,
        material,
        ring: n,
    }
}
