//! Anti-aliasing of the outline: what a draw left against the background gets the coverage
//! of its edge pixels from the exact silhouette edges, not from one sample per pixel.

use std::collections::HashMap;

use crate::dirty::Tiles;

/// Pixels within this distance (pixels) of a silhouette edge are blended.
const REACH_PX: f32 = 0.5;

/// The edges of a triangle list with the triangles on each side, built once per mesh and
/// reused while the triangles stay the same.
#[derive(Debug, Default)]
pub(crate) struct Edges {
    triangles: Vec<[u32; 3]>,
    /// `(a, b, first triangle, second triangle or u32::MAX)`.
    edges: Vec<(u32, u32, u32, u32)>,
    /// Per triangle, whether it faces the camera, for the draw numbered `front_of` (both
    /// passes after a draw share it).
    front: Vec<bool>,
    front_of: Option<u64>,
}

impl Edges {
    /// The edges of `triangles`, and which of them face the camera in draw number `draw`
    /// (`screen`: its vertices on the screen).
    fn update(
        &mut self,
        triangles: &[[u32; 3]],
        screen: &[Option<[f32; 3]>],
        mirrored: bool,
        draw: u64,
    ) {
        self.update_edges(triangles);
        if self.front_of != Some(draw) {
            self.front = front_faces(screen, triangles, mirrored);
            self.front_of = Some(draw);
        }
    }

    fn update_edges(&mut self, triangles: &[[u32; 3]]) {
        if self.triangles == triangles {
            return;
        }
        self.front_of = None;
        let mut map: HashMap<(u32, u32), (u32, u32)> = HashMap::with_capacity(triangles.len() * 2);
        for (t, tri) in triangles.iter().enumerate() {
            for (i, j) in [(tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])] {
                map.entry((i.min(j), i.max(j)))
                    .and_modify(|e| {
                        if e.1 == u32::MAX {
                            e.1 = t as u32;
                        }
                    })
                    .or_insert((t as u32, u32::MAX));
            }
        }
        self.edges = map
            .into_iter()
            .map(|((a, b), (s, t))| (a, b, s, t))
            .collect();
        // in a fixed order: the inner edges' pass keeps the first of two equally near
        // edges, and a frame must not depend on the hash map's seed
        self.edges.sort_unstable();
        self.triangles = triangles.to_vec();
    }
}

/// Per triangle, whether it faces the camera as drawn (`screen`: pixel positions per
/// vertex, `None` for a vertex the draw clipped; such triangles count as not facing).
fn front_faces(screen: &[Option<[f32; 3]>], triangles: &[[u32; 3]], mirrored: bool) -> Vec<bool> {
    let at = |i: u32| screen.get(i as usize).copied().flatten();
    triangles
        .iter()
        .map(|t| {
            let (Some(a), Some(b), Some(c)) = (at(t[0]), at(t[1]), at(t[2])) else {
                return false;
            };
            let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
            area != 0.0 && ((area < 0.0) != mirrored)
        })
        .collect()
}

/// The pixels `[x0, y0, x1, y1)` within a pixel of the segment `a`-`b`, clipped to the
/// image; `None` when that is empty.
fn edge_box(a: [f32; 3], b: [f32; 3], width: usize, height: usize) -> Option<[usize; 4]> {
    let x0 = (a[0].min(b[0]) - 1.0).floor().max(0.0) as usize;
    let y0 = (a[1].min(b[1]) - 1.0).floor().max(0.0) as usize;
    let x1 = ((a[0].max(b[0]) + 1.0).ceil().max(0.0) as usize).min(width);
    let y1 = ((a[1].max(b[1]) + 1.0).ceil().max(0.0) as usize).min(height);
    (x0 < x1 && y0 < y1).then_some([x0, y0, x1, y1])
}

/// The columns `[xa, xb)` of row `y`, within `[x0, x1)`, whose pixel centres may lie within
/// [`REACH_PX`] of the segment `a`-`b` (pixels): those under the part of the segment within
/// reach of the row's centre line, widened by the reach (with room for rounding). A pixel
/// outside them is farther; those inside are measured.
fn row_near(a: [f32; 3], b: [f32; 3], y: usize, [x0, x1]: [usize; 2]) -> (usize, usize) {
    const M: f32 = REACH_PX + 0.25;
    let cy = y as f32 + 0.5;
    let dy = b[1] - a[1];
    let (lo, hi) = if dy.abs() < 1e-6 {
        (a[0].min(b[0]), a[0].max(b[0]))
    } else {
        let t0 = ((cy - M - a[1]) / dy).clamp(0.0, 1.0);
        let t1 = ((cy + M - a[1]) / dy).clamp(0.0, 1.0);
        let (u, v) = (a[0] + t0 * (b[0] - a[0]), a[0] + t1 * (b[0] - a[0]));
        (u.min(v), u.max(v))
    };
    // pixel x's centre is x + 0.5: keep x with lo - M <= x + 0.5 <= hi + M
    let xa = (lo - M - 0.5).ceil().max(x0 as f32) as usize;
    let xb = ((hi + M - 0.5).floor() + 1.0).max(0.0) as usize;
    (xa.min(x1), xb.clamp(xa.min(x1), x1))
}

/// Whether the drawing covers all four corners of `[x0, y0, x1, y1)`: an edge with the
/// drawing all round it is inside it, not on its outline.
fn drawn_round(depth: &[f32], width: usize, [x0, y0, x1, y1]: [usize; 4]) -> bool {
    [(x0, y0), (x1 - 1, y0), (x0, y1 - 1), (x1 - 1, y1 - 1)]
        .iter()
        .all(|&(x, y)| depth[y * width + x].is_finite())
}

/// The up to 8 neighbours `(x, y, index)` of pixel `(x, y)` inside a `width x height` image.
fn neighbours(
    x: usize,
    y: usize,
    width: usize,
    height: usize,
) -> impl Iterator<Item = (usize, usize, usize)> {
    (-1i64..=1)
        .flat_map(|dy| (-1i64..=1).map(move |dx| (dx, dy)))
        .filter(|&d| d != (0, 0))
        .filter_map(move |(dx, dy)| {
            let (nx, ny) = (x as i64 + dx, y as i64 + dy);
            (nx >= 0 && ny >= 0 && nx < width as i64 && ny < height as i64)
                .then(|| (nx as usize, ny as usize, ny as usize * width + nx as usize))
        })
}

/// Blends the pixels along the outline of the drawn triangles with the background, by the
/// part of each pixel the silhouette covers: a pixel of the head whose centre is `d`
/// pixels inside the nearest silhouette edge keeps `0.5 + d` of its colour, a background
/// pixel `d` outside takes `0.5 - d` of its head neighbours' colour (both within
/// [`REACH_PX`]). Silhouette edges are the mesh edges with exactly one front-facing
/// triangle (screen positions `screen`, pixels; `None` for a vertex the draw clipped).
/// `depth` tells head (finite) from background; `background(i, j)` is the background's
/// RGBA at pixel `(i, j)`; `draw` numbers the draw `screen` comes from. Straight alpha:
/// over a transparent background the colour stays and the alpha takes the coverage.
/// `scratch` is reused between calls. The tiles of the pixels written are marked in
/// `dirty`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn smooth_outline(
    color: &mut [u8],
    depth: &[f32],
    width: usize,
    height: usize,
    screen: &[Option<[f32; 3]>],
    (triangles, mirrored, draw): (&[[u32; 3]], bool, u64),
    background: impl Fn(usize, usize) -> [u8; 4],
    scratch: &mut Vec<f32>,
    edges: &mut Edges,
    dirty: &mut Tiles,
) {
    edges.update(triangles, screen, mirrored, draw);
    let front = &edges.front;
    let faces = |t: u32| t != u32::MAX && front[t as usize];
    // (kept at +inf between calls: only the pixels touched are reset at the end)
    if scratch.len() != width * height {
        scratch.clear();
        scratch.resize(width * height, f32::INFINITY);
    }
    let mut touched = Vec::new();
    for &(i, j, s, t) in &edges.edges {
        if faces(s) == faces(t) {
            continue; // both sides face the camera (inside) or neither (unseen)
        }
        let (Some(a), Some(b)) = (
            screen.get(i as usize).copied().flatten(),
            screen.get(j as usize).copied().flatten(),
        ) else {
            continue;
        };
        let (d, len2) = (
            [b[0] - a[0], b[1] - a[1]],
            (b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2),
        );
        let Some(bounds @ [x0, y0, x1, y1]) = edge_box(a, b, width, height) else {
            continue;
        };
        // an edge with the head all round it (a fold inside the face) has nothing to blend:
        // an outline edge has background at a corner of its box, a pixel off the line
        if drawn_round(depth, width, bounds) {
            continue;
        }
        for y in y0..y1 {
            let (xa, xb) = row_near(a, b, y, [x0, x1]);
            for x in xa..xb {
                let p = [x as f32 + 0.5, y as f32 + 0.5];
                let t = if len2 > 0.0 {
                    (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (ex, ey) = (p[0] - a[0] - t * d[0], p[1] - a[1] - t * d[1]);
                let dist2 = ex * ex + ey * ey;
                let k = y * width + x;
                if dist2 < REACH_PX * REACH_PX && dist2 < scratch[k] {
                    if scratch[k].is_infinite() {
                        touched.push(k);
                    }
                    scratch[k] = dist2;
                }
            }
        }
    }
    let head = |k: usize| depth[k].is_finite();
    let mut out: Vec<(usize, [u8; 4])> = Vec::with_capacity(touched.len());
    for &k in &touched {
        let (x, y) = (k % width, k / width);
        let dist = scratch[k].sqrt();
        // the 8 neighbours on the other side (head for a background pixel, and back)
        let mut sum = [0f32; 4];
        let mut n = 0;
        for (nx, ny, q) in neighbours(x, y, width, height) {
            if head(q) != head(k) {
                let c = if head(q) {
                    [
                        color[q * 4],
                        color[q * 4 + 1],
                        color[q * 4 + 2],
                        color[q * 4 + 3],
                    ]
                } else {
                    background(nx, ny)
                };
                for (s, v) in sum.iter_mut().zip(c) {
                    *s += v as f32;
                }
                n += 1;
            }
        }
        if n == 0 {
            continue; // not on the outline (an edge over the head itself)
        }
        let other = sum.map(|s| s / n as f32);
        let own = [
            color[k * 4],
            color[k * 4 + 1],
            color[k * 4 + 2],
            color[k * 4 + 3],
        ]
        .map(f32::from);
        // the head's share of the pixel
        let (cov, head_c, back_c) = if head(k) {
            (0.5 + dist, own, background(x, y).map(f32::from))
        } else {
            (0.5 - dist, other, own)
        };
        let alpha = cov * head_c[3] + (1.0 - cov) * back_c[3];
        let mut px = [0u8; 4];
        for c in 0..3 {
            let v = if alpha > 0.0 {
                (cov * head_c[c] * head_c[3] + (1.0 - cov) * back_c[c] * back_c[3]) / alpha
            } else {
                head_c[c]
            };
            px[c] = v.round().clamp(0.0, 255.0) as u8;
        }
        px[3] = alpha.round().clamp(0.0, 255.0) as u8;
        out.push((k, px));
    }
    for (k, px) in out {
        color[k * 4..k * 4 + 4].copy_from_slice(&px);
        dirty.mark_pixel(k);
    }
    for k in touched {
        scratch[k] = f32::INFINITY;
    }
}

/// An edge of the drawing's inside: one side is the occluding surface, the other what it
/// hides the rest of (an eyelid over the eye, the upper lip over the teeth, the nose over
/// the far cheek in a turned view).
struct Contour {
    a: [f32; 3],
    b: [f32; 3],
    /// +1 or -1: the sign of `cross(b - a, p - a)` for points `p` on the occluding side.
    side: f32,
}

impl Contour {
    /// Distance (pixels) of pixel centre `p` from the edge, the point's parameter along it
    /// and whether `p` is on the occluding side.
    fn locate(&self, p: [f32; 2]) -> (f32, f32, bool) {
        let d = [self.b[0] - self.a[0], self.b[1] - self.a[1]];
        let len2 = d[0] * d[0] + d[1] * d[1];
        let t = if len2 > 0.0 {
            (((p[0] - self.a[0]) * d[0] + (p[1] - self.a[1]) * d[1]) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (ex, ey) = (p[0] - self.a[0] - t * d[0], p[1] - self.a[1] - t * d[1]);
        let cross = d[0] * (p[1] - self.a[1]) - d[1] * (p[0] - self.a[0]);
        ((ex * ex + ey * ey).sqrt(), t, cross * self.side > 0.0)
    }

    /// The edge's depth (the depth buffer's units) at parameter `t`.
    fn depth(&self, t: f32) -> f32 {
        self.a[2] + t * (self.b[2] - self.a[2])
    }
}

/// Anti-aliases the edges inside the drawing, as [`smooth_outline`] does the outline: the
/// mesh edges with one front-facing triangle (a contour, or the border of an open part such
/// as an eyelid) that have the drawing all round them. A pixel of the occluding side whose
/// centre is `d` pixels from the edge keeps `0.5 + d` of its colour and takes the rest from
/// its neighbours across the edge; a pixel across the edge takes `0.5 - d` of the
/// occluder's colour (both within [`REACH_PX`]). Only where the edge is what the pixel
/// shows: the occluding pixel's depth must be the edge's (within a hundredth of the drawn
/// depth range), and nothing nearer than the edge may be across it. `screen` holds pixel
/// positions and depth per vertex (`None`: clipped). `scratch` and `owner` (the nearest
/// contour of a pixel) are reused between calls. The tiles of the pixels written are
/// marked in `dirty`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn smooth_contours(
    color: &mut [u8],
    depth: &[f32],
    width: usize,
    height: usize,
    screen: &[Option<[f32; 3]>],
    (triangles, mirrored, draw): (&[[u32; 3]], bool, u64),
    scratch: &mut Vec<f32>,
    owner: &mut Vec<u32>,
    edges: &mut Edges,
    dirty: &mut Tiles,
) {
    edges.update(triangles, screen, mirrored, draw);
    let at = |i: u32| screen.get(i as usize).copied().flatten();
    let front = &edges.front;
    let faces = |t: u32| t != u32::MAX && front[t as usize];
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for z in screen.iter().flatten().map(|p| p[2]) {
        lo = lo.min(z);
        hi = hi.max(z);
    }
    if hi <= lo {
        return;
    }
    let tolerance = 0.01 * (hi - lo);
    let mut contours = Vec::new();
    for &(i, j, s, t) in &edges.edges {
        if faces(s) == faces(t) {
            continue;
        }
        let f = if faces(s) { s } else { t };
        let tri = triangles[f as usize];
        let Some(k) = tri.iter().copied().find(|&v| v != i && v != j) else {
            continue;
        };
        let (Some(a), Some(b), Some(c)) = (at(i), at(j), at(k)) else {
            continue;
        };
        let cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        if cross == 0.0 {
            continue;
        }
        let Some(bounds) = edge_box(a, b, width, height) else {
            continue;
        };
        // an edge hidden by a nearer surface (most of a head's contours: the back of the
        // eyes, the mouth's inside, the ears' folds) is seen from its midpoint's pixel
        let (mx, my) = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]));
        if mx >= 0.0 && my >= 0.0 && (mx as usize) < width && (my as usize) < height {
            let shown = depth[my as usize * width + mx as usize];
            if shown < 0.5 * (a[2] + b[2]) - tolerance {
                continue;
            }
        }
        // the outline's edges (background in their box) are smooth_outline's
        if !drawn_round(depth, width, bounds) {
            continue;
        }
        contours.push((
            Contour {
                a,
                b,
                side: cross.signum(),
            },
            bounds,
        ));
    }
    if scratch.len() != width * height {
        scratch.clear();
        scratch.resize(width * height, f32::INFINITY);
    }
    if owner.len() != width * height {
        owner.clear();
        owner.resize(width * height, u32::MAX);
    }
    // the nearest contour of each pixel within reach
    let mut touched: Vec<usize> = Vec::new();
    for (e, (contour, [x0, y0, x1, y1])) in contours.iter().enumerate() {
        for y in *y0..*y1 {
            let (xa, xb) = row_near(contour.a, contour.b, y, [*x0, *x1]);
            for x in xa..xb {
                let (dist, _, _) = contour.locate([x as f32 + 0.5, y as f32 + 0.5]);
                let k = y * width + x;
                if dist < REACH_PX && dist < scratch[k] {
                    if scratch[k].is_infinite() {
                        touched.push(k);
                    }
                    scratch[k] = dist;
                    owner[k] = e as u32;
                }
            }
        }
    }
    let mut out: Vec<(usize, [u8; 4])> = Vec::with_capacity(touched.len());
    for &k in &touched {
        let contour = &contours[owner[k] as usize].0;
        let (x, y) = (k % width, k / width);
        let (dist, t, occluding) = contour.locate([x as f32 + 0.5, y as f32 + 0.5]);
        let edge_depth = contour.depth(t);
        // the edge is what this pixel shows (not a surface in front of it)
        let shown = if occluding {
            (depth[k] - edge_depth).abs() <= tolerance
        } else {
            depth[k] >= edge_depth - tolerance
        };
        if !shown {
            continue;
        }
        // the neighbours across the edge, drawn and not in front of it
        let mut sum = [0f32; 3];
        let mut n = 0;
        for (nx, ny, q) in neighbours(x, y, width, height) {
            let (_, tq, side) = contour.locate([nx as f32 + 0.5, ny as f32 + 0.5]);
            if side == occluding || !depth[q].is_finite() {
                continue;
            }
            let zq = contour.depth(tq);
            let fits = if side {
                (depth[q] - zq).abs() <= tolerance
            } else {
                depth[q] >= zq - tolerance
            };
            if fits {
                for c in 0..3 {
                    sum[c] += color[q * 4 + c] as f32;
                }
                n += 1;
            }
        }
        if n == 0 {
            continue;
        }
        let other = sum.map(|s| s / n as f32);
        // the pixel's own side covers 0.5 + d of it, on either side of the edge
        let own_share = 0.5 + dist;
        let mut px = [0u8; 4];
        for c in 0..3 {
            let v = own_share * color[k * 4 + c] as f32 + (1.0 - own_share) * other[c];
            px[c] = v.round().clamp(0.0, 255.0) as u8;
        }
        px[3] = color[k * 4 + 3];
        out.push((k, px));
    }
    for (k, px) in out {
        color[k * 4..k * 4 + 4].copy_from_slice(&px);
        dirty.mark_pixel(k);
    }
    for k in touched {
        scratch[k] = f32::INFINITY;
        owner[k] = u32::MAX;
    }
}
