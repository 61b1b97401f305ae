//! Anti-aliasing of the outline: what a draw left against the background gets the coverage
//! of its edge pixels from the exact silhouette edges, not from one sample per pixel.

use std::collections::HashMap;

/// Pixels within this distance (pixels) of a silhouette edge are blended.
const REACH_PX: f32 = 0.5;

/// The edges of a triangle list with the triangles on each side, built once per mesh and
/// reused while the triangles stay the same.
#[derive(Debug, Default)]
pub(crate) struct Edges {
    triangles: Vec<[u32; 3]>,
    /// `(a, b, first triangle, second triangle or u32::MAX)`.
    edges: Vec<(u32, u32, u32, u32)>,
}

impl Edges {
    fn update(&mut self, triangles: &[[u32; 3]]) {
        if self.triangles == triangles {
            return;
        }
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
        self.triangles = triangles.to_vec();
    }
}

/// Blends the pixels along the outline of the drawn triangles with the background, by the
/// part of each pixel the silhouette covers: a pixel of the head whose centre is `d`
/// pixels inside the nearest silhouette edge keeps `0.5 + d` of its colour, a background
/// pixel `d` outside takes `0.5 - d` of its head neighbours' colour (both within
/// [`REACH_PX`]). Silhouette edges are the mesh edges with exactly one front-facing
/// triangle (screen positions `screen`, pixels; `None` for a vertex the draw clipped).
/// `depth` tells head (finite) from background; `background(i, j)` is the background's
/// RGBA at pixel `(i, j)`. Straight alpha: over a transparent background the colour stays
/// and the alpha takes the coverage. `scratch` is reused between calls.
#[allow(clippy::too_many_arguments)]
pub(crate) fn smooth_outline(
    color: &mut [u8],
    depth: &[f32],
    width: usize,
    height: usize,
    screen: &[Option<[f32; 2]>],
    triangles: &[[u32; 3]],
    mirrored: bool,
    background: impl Fn(usize, usize) -> [u8; 4],
    scratch: &mut Vec<f32>,
    edges: &mut Edges,
) {
    edges.update(triangles);
    let front: Vec<bool> = triangles
        .iter()
        .map(|t| {
            let (Some(a), Some(b), Some(c)) = (
                screen.get(t[0] as usize).copied().flatten(),
                screen.get(t[1] as usize).copied().flatten(),
                screen.get(t[2] as usize).copied().flatten(),
            ) else {
                return false;
            };
            let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
            area != 0.0 && ((area < 0.0) != mirrored)
        })
        .collect();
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
        let x0 = (a[0].min(b[0]) - 1.0).floor().max(0.0) as usize;
        let y0 = (a[1].min(b[1]) - 1.0).floor().max(0.0) as usize;
        let x1 = ((a[0].max(b[0]) + 1.0).ceil() as usize).min(width);
        let y1 = ((a[1].max(b[1]) + 1.0).ceil() as usize).min(height);
        if x0 >= x1 || y0 >= y1 {
            continue;
        }
        // an edge with the head all round it (a fold inside the face) has nothing to blend:
        // an outline edge has background at a corner of its box, a pixel off the line
        let corners = [(x0, y0), (x1 - 1, y0), (x0, y1 - 1), (x1 - 1, y1 - 1)];
        if corners
            .iter()
            .all(|&(x, y)| depth[y * width + x].is_finite())
        {
            continue;
        }
        for y in y0..y1 {
            for x in x0..x1 {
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
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                if (dx, dy) == (0, 0)
                    || nx < 0
                    || ny < 0
                    || nx >= width as i64
                    || ny >= height as i64
                {
                    continue;
                }
                let q = ny as usize * width + nx as usize;
                if head(q) != head(k) {
                    let c = if head(q) {
                        [
                            color[q * 4],
                            color[q * 4 + 1],
                            color[q * 4 + 2],
                            color[q * 4 + 3],
                        ]
                    } else {
                        background(nx as usize, ny as usize)
                    };
                    for (s, v) in sum.iter_mut().zip(c) {
                        *s += v as f32;
                    }
                    n += 1;
                }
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
    }
    for k in touched {
        scratch[k] = f32::INFINITY;
    }
}
