//! Ambient occlusion baked per vertex: how much of the sky above each vertex's surface the
//! mesh itself leaves open.
//!
//! The sky is sampled in [`Occlusion::directions`] directions spread evenly over the sphere.
//! For each direction the mesh is rasterised once into a depth map seen from that side (the
//! nearest surface per cell, looking back along the direction), and a vertex counts that
//! direction as open when nothing in the map lies above it. A vertex's value is the
//! cosine-weighted fraction of open directions in the half of the sphere its normal faces:
//! 1 on an open convex surface, less in creases (nostrils, eyelids, ears, the corners of
//! the mouth) and near 0 deep in a closed cavity (the inside of a closed mouth).

use crate::RenderError;
use crate::raster::{smooth_normals, validate_geometry};
use crate::scene::Mesh;
use crate::transform::{cross3, dot3, normalize3};

/// Settings of an ambient-occlusion bake.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Occlusion {
    /// Sky directions sampled over the whole sphere (at least 8).
    pub directions: usize,
    /// Cells per side of each direction's depth map (16..=4096); the map spans the mesh's
    /// bounding sphere.
    pub resolution: u32,
}

impl Default for Occlusion {
    /// 128 directions, 320 cells (about 1 mm per cell over a 30 cm head and neck).
    fn default() -> Self {
        Occlusion {
            directions: 64,
            resolution: 256,
        }
    }
}

impl Occlusion {
    /// Per-vertex openness in `[0, 1]` of `mesh` (its positions, normals or the smooth
    /// normals of its triangles; uvs and materials are not used). A vertex no triangle
    /// uses gets 1.
    ///
    /// # Errors
    /// [`RenderError::AttributeLength`] / [`RenderError::IndexOutOfRange`] for an
    /// inconsistent mesh, [`RenderError::InvalidOcclusion`] for settings out of range or
    /// non-finite positions.
    pub fn bake(&self, mesh: &Mesh) -> Result<Vec<f32>, RenderError> {
        if self.directions < 8 || self.directions > 4096 {
            return Err(RenderError::InvalidOcclusion("directions must be 8..=4096"));
        }
        if !(16..=4096).contains(&self.resolution) {
            return Err(RenderError::InvalidOcclusion(
                "resolution must be 16..=4096 cells",
            ));
        }
        validate_geometry(mesh)?;
        let n = mesh.positions.len();
        if mesh
            .positions
            .iter()
            .any(|p| !p.iter().all(|c| c.is_finite()))
        {
            return Err(RenderError::InvalidOcclusion("positions must be finite"));
        }
        let mut own = Vec::new();
        let normals: &[[f32; 3]] = match mesh.normals {
            Some(v) => v,
            None => {
                smooth_normals(mesh, &mut own);
                &own
            }
        };
        let mut used = vec![false; n];
        for t in mesh.triangles {
            for &i in t {
                used[i as usize] = true;
            }
        }
        // The bounding sphere (box centre, farthest vertex) frames every direction's map.
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for (p, _) in mesh.positions.iter().zip(&used).filter(|(_, u)| **u) {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if !lo[0].is_finite() {
            return Ok(vec![1.0; n]);
        }
        let centre: [f32; 3] = std::array::from_fn(|k| 0.5 * (lo[k] + hi[k]));
        let radius = mesh
            .positions
            .iter()
            .map(|p| {
                let d = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
                dot3(d, d)
            })
            .fold(0.0f32, f32::max)
            .sqrt()
            .max(1e-9)
            * 1.01;
        let res = self.resolution as usize;
        let cell = 2.0 * radius / res as f32;
        let directions: Vec<[f32; 3]> = fibonacci_sphere(self.directions).collect();
        // Directions are independent: split them over a few threads, each with its own
        // depth map and sums.
        let threads = std::thread::available_parallelism()
            .map_or(1, |p| p.get())
            .clamp(1, 4)
            .min(directions.len());
        let chunk = directions.len().div_ceil(threads);
        let sky = Sky {
            mesh,
            normals,
            used: &used,
            centre,
            radius,
            cell,
            res,
        };
        let parts: Vec<(Vec<f32>, Vec<f32>)> = std::thread::scope(|scope| {
            let handles: Vec<_> = directions
                .chunks(chunk)
                .map(|dirs| {
                    let sky = &sky;
                    scope.spawn(move || sky.sums(dirs))
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|_| (vec![0.0; n], vec![0.0; n])))
                .collect()
        });
        let mut open = vec![0.0f32; n];
        let mut total = vec![0.0f32; n];
        for (o, t) in parts {
            for i in 0..n {
                open[i] += o[i];
                total[i] += t[i];
            }
        }
        Ok((0..n)
            .map(|i| {
                if used[i] && total[i] > 0.0 {
                    (open[i] / total[i]).clamp(0.0, 1.0)
                } else {
                    1.0
                }
            })
            .collect())
    }
}

/// What every direction of one bake shares.
struct Sky<'a> {
    mesh: &'a Mesh<'a>,
    normals: &'a [[f32; 3]],
    used: &'a [bool],
    centre: [f32; 3],
    /// Bounding sphere radius, model units.
    radius: f32,
    /// Depth-map cell side, model units.
    cell: f32,
    /// Cells per side.
    res: usize,
}

impl Sky<'_> {
    /// Per vertex, the cosine-weighted open and total sky over `dirs`.
    fn sums(&self, dirs: &[[f32; 3]]) -> (Vec<f32>, Vec<f32>) {
        let n = self.mesh.positions.len();
        let (res, cell, radius, centre) = (self.res, self.cell, self.radius, self.centre);
        let mut map = vec![f32::NEG_INFINITY; res * res];
        let mut open = vec![0.0f32; n];
        let mut total = vec![0.0f32; n];
        let mut proj = vec![[0.0f32; 3]; n];
        for &d in dirs {
            let (r, u) = basis(d);
            for (q, p) in proj.iter_mut().zip(self.mesh.positions) {
                let c = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
                *q = [
                    (dot3(c, r) + radius) / cell,
                    (dot3(c, u) + radius) / cell,
                    dot3(c, d),
                ];
            }
            map.fill(f32::NEG_INFINITY);
            for t in self.mesh.triangles {
                let [a, b, c] = t.map(|i| proj[i as usize]);
                raster_max(&mut map, res, a, b, c);
            }
            for i in 0..n {
                let cos = dot3(self.normals[i], d);
                if !self.used[i] || cos <= 0.0 {
                    continue;
                }
                let q = proj[i];
                // The surface's own slope across a cell, plus a cell and a half of slack.
                let sin = (1.0 - cos * cos).max(0.0).sqrt();
                let bias = cell * (1.5 + 2.0 * (sin / cos.max(0.2)));
                let (x, y) = (q[0] as usize, q[1] as usize);
                let top = map[y.min(res - 1) * res + x.min(res - 1)];
                total[i] += cos;
                if q[2] + bias >= top {
                    open[i] += cos;
                }
            }
        }
        (open, total)
    }
}

/// `count` unit vectors spread evenly over the sphere (a Fibonacci lattice).
fn fibonacci_sphere(count: usize) -> impl Iterator<Item = [f32; 3]> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..count).map(move |i| {
        let y = 1.0 - 2.0 * (i as f64 + 0.5) / count as f64;
        let r = (1.0 - y * y).max(0.0).sqrt();
        let a = golden * i as f64;
        [(r * a.cos()) as f32, y as f32, (r * a.sin()) as f32]
    })
}

/// Two unit vectors perpendicular to `d` and to each other.
fn basis(d: [f32; 3]) -> ([f32; 3], [f32; 3]) {
    let helper = if d[1].abs() < 0.9 {
        [0.0, 1.0, 0.0]
    } else {
        [1.0, 0.0, 0.0]
    };
    let r = normalize3(cross3(helper, d)).unwrap_or([1.0, 0.0, 0.0]);
    let u = cross3(d, r);
    (r, u)
}

/// `v.floor()` for the bounded cell coordinates here, without the library call that
/// `f32::floor` is on CPUs without SSE 4.1 (the baseline build): the bake calls it four
/// times per triangle and direction. Exact for |v| < 2^31; NaN gives 0 (an empty box).
fn floor(v: f32) -> f32 {
    let t = v as i32 as f32;
    if t > v { t - 1.0 } else { t }
}

/// `v.ceil()`, as [`floor`].
fn ceil(v: f32) -> f32 {
    let t = v as i32 as f32;
    if t < v { t + 1.0 } else { t }
}

/// Keeps in `map` (row-major, `res` cells a side) the largest depth `z` of triangle
/// `a b c` (x, y in cells, z along the direction) at each cell centre it covers.
fn raster_max(map: &mut [f32], res: usize, a: [f32; 3], b: [f32; 3], c: [f32; 3]) {
    let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    if area.abs() < 1e-12 {
        return;
    }
    let x0 = ceil(a[0].min(b[0]).min(c[0]) - 0.5).max(0.0) as usize;
    let x1 = floor(a[0].max(b[0]).max(c[0]) - 0.5);
    let y0 = ceil(a[1].min(b[1]).min(c[1]) - 0.5).max(0.0) as usize;
    let y1 = floor(a[1].max(b[1]).max(c[1]) - 0.5);
    if x1 < 0.0 || y1 < 0.0 {
        return;
    }
    let x1 = (x1 as usize).min(res - 1);
    let y1 = (y1 as usize).min(res - 1);
    let inv = 1.0 / area;
    for y in y0..=y1 {
        let py = y as f32 + 0.5;
        for x in x0..=x1 {
            let px = x as f32 + 0.5;
            let wa = ((b[0] - px) * (c[1] - py) - (b[1] - py) * (c[0] - px)) * inv;
            let wb = ((c[0] - px) * (a[1] - py) - (c[1] - py) * (a[0] - px)) * inv;
            let wc = 1.0 - wa - wb;
            if wa < 0.0 || wb < 0.0 || wc < 0.0 {
                continue;
            }
            let z = wa * a[2] + wb * b[2] + wc * c[2];
            let m = &mut map[y * res + x];
            if z > *m {
                *m = z;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed box, outward faces, `n` quads a side on each face (so there are vertices
    /// inside each face, not only at corners).
    fn cube(
        half: [f32; 3],
        centre: [f32; 3],
        n: usize,
        inward: bool,
    ) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
        let mut pos = Vec::new();
        let mut tri = Vec::new();
        for axis in 0..3 {
            for sign in [-1.0f32, 1.0] {
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                let base = pos.len() as u32;
                for j in 0..=n {
                    for i in 0..=n {
                        let mut p = [0.0; 3];
                        p[axis] = centre[axis] + sign * half[axis];
                        p[u] = centre[u] + half[u] * (2.0 * i as f32 / n as f32 - 1.0);
                        p[v] = centre[v] + half[v] * (2.0 * j as f32 / n as f32 - 1.0);
                        pos.push(p);
                    }
                }
                let at = |i: usize, j: usize| base + (j * (n + 1) + i) as u32;
                for j in 0..n {
                    for i in 0..n {
                        let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
                        // u x v = axis: counter-clockwise seen from +axis
                        let outward = (sign > 0.0) != inward;
                        if outward {
                            tri.push([a, b, c]);
                            tri.push([a, c, d]);
                        } else {
                            tri.push([a, c, b]);
                            tri.push([a, d, c]);
                        }
                    }
                }
            }
        }
        (pos, tri)
    }

    fn bake(pos: &[[f32; 3]], tri: &[[u32; 3]]) -> Vec<f32> {
        let uvs = vec![[0.0; 2]; pos.len()];
        let mesh = Mesh {
            positions: pos,
            normals: None,
            uvs: &uvs,
            triangles: tri,
            material: None,
            occlusion: None,
            specular: None,
        };
        Occlusion::default().bake(&mesh).unwrap()
    }

    #[test]
    fn a_convex_box_is_open_and_the_inside_of_a_closed_one_is_dark() {
        let (pos, tri) = cube([1.0; 3], [0.0; 3], 4, false);
        let ao = bake(&pos, &tri);
        let min = ao.iter().cloned().fold(1.0, f32::min);
        assert!(min > 0.97, "convex box: least openness {min}");

        // A box seen from inside (faces toward its centre) inside a larger one: no sky
        // reaches the inner faces.
        let (mut pos, mut tri) = cube([1.0; 3], [0.0; 3], 4, true);
        let (p2, t2) = cube([2.0; 3], [0.0; 3], 2, false);
        let off = pos.len() as u32;
        pos.extend(p2);
        tri.extend(t2.iter().map(|t| t.map(|i| i + off)));
        let ao = bake(&pos, &tri);
        let inner = ao[..off as usize].iter().cloned().fold(0.0, f32::max);
        assert!(inner < 0.02, "closed cavity: most openness {inner}");
    }

    #[test]
    fn a_floor_beside_a_wall_is_darker_near_the_wall() {
        // An open-topped box of depth 1 on a 1 x 1 base (inward faces, top face removed):
        // the middle of its floor sees the sky through the opening, the floor's corners
        // least of all.
        let (pos, tri) = cube([0.5, 0.5, 0.5], [0.0, 0.0, 0.0], 8, true);
        let keep: Vec<[u32; 3]> = tri
            .into_iter()
            .filter(|t| !t.iter().all(|&i| pos[i as usize][1] > 0.49))
            .collect();
        let ao = bake(&pos, &keep);
        let floor = |x: f32, z: f32| {
            let (i, _) = pos
                .iter()
                .enumerate()
                .filter(|(_, p)| p[1] < -0.49)
                .map(|(i, p)| (i, (p[0] - x).powi(2) + (p[2] - z).powi(2)))
                .fold((0, f32::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
            ao[i]
        };
        // Cosine-weighted view of the 1 x 1 opening 1 above the floor (the form factor
        // of a parallel square, summed over the four rectangles around the point's foot):
        // 0.239 under its centre, 0.175 under (0.375, 0.375).
        let (mid, corner) = (floor(0.0, 0.0), floor(0.375, 0.375));
        assert!((mid - 0.239).abs() < 0.04, "floor centre openness {mid}");
        assert!((corner - 0.175).abs() < 0.04, "toward the corner {corner}");
        assert!(corner < mid);
    }

    #[test]
    fn bad_settings_are_refused() {
        let (pos, tri) = cube([1.0; 3], [0.0; 3], 1, false);
        let uvs = vec![[0.0; 2]; pos.len()];
        let mesh = Mesh {
            positions: &pos,
            normals: None,
            uvs: &uvs,
            triangles: &tri,
            material: None,
            occlusion: None,
            specular: None,
        };
        let few = Occlusion {
            directions: 2,
            ..Occlusion::default()
        };
        assert!(few.bake(&mesh).is_err());
        let mut bad = pos.clone();
        bad[0][0] = f32::NAN;
        let mesh = Mesh {
            positions: &bad,
            ..mesh
        };
        assert!(Occlusion::default().bake(&mesh).is_err());
    }
}
