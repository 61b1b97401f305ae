//! A perspective camera per photo: where the photo was taken from, solved from its feature
//! points and the head's 3D points (a perspective-n-point fit), for undoing perspective
//! and a slightly turned head before the deformation.
//!
//! # Model
//! Each view has a frame of the head: *right*, *up* and *toward the camera* (front: x, y,
//! z; side, right profile: z, y, -x). The head turns by small angles about a centre (the
//! mean of the view's generic feature points) and stands `distance` in front of the
//! camera; the principal point is the image centre and pixels are square. A model point
//! `p` with `q = R (p - centre)` in the view's frame (right, up, toward) is seen at
//!
//! ```text
//! u = cx + (s D q_r + o_x D) / (D - q_c)
//! v = cy - (s D q_u + o_y D) / (D - q_c)
//! ```
//!
//! with `s` the magnification at the centre (pixels per metre), `D` the distance (metres;
//! the focal length is `s D` pixels) and `o` the centre's pixel offset from the image
//! centre. As `D` grows this becomes the weak-perspective `cx + o_x + s q_r`: the
//! orthographic fit is the far limit.
//!
//! The photos carry no absolute scale, so the head keeps the generic model's size and the
//! camera is solved in its units; `s` and `D` are told apart by perspective itself (the
//! face's front magnified against the ears), which the unknown shape partly mimics, so `D`
//! is held near [`DEFAULT_DISTANCE_M`] (a phone at arm's length) unless the points say
//! otherwise clearly, and near `focal / s` when the photo's focal length is known.

use omokage_generic_model::View;

/// Distance the solve starts from and is held near, metres (a phone at arm's length).
pub const DEFAULT_DISTANCE_M: f64 = 0.9;
/// Spread of the distance prior, natural log units (0.7 to 1.15 m is one standard
/// deviation). Measured on camera shots at 0.6, 1.0 and 1.5 m (person crate,
/// `tests/perspective_fit.rs`): 0.25 gives the fitted faces 4 / 15 / 14 % below the
/// generic head's error on average; 0.5: -2 / 11 / 13 %; 1.0: -7 / 7 / 11 %; 0.15: 4 / 18 /
/// 12 %, little better than a fixed distance.
const DISTANCE_PRIOR_LN: f64 = 0.25;
/// Spread of the prior of the head's turn in the photo's plane (about the line of sight),
/// radians (15 degrees): easily seen, so the points decide.
const IN_PLANE_PRIOR_RAD: f64 = 0.26;
/// Spread of the prior of the head's turn out of the photo's plane, radians (4 degrees):
/// a person asked to face the camera (or to stand side on) does so within a few degrees,
/// and the points tell such a turn from the person's own shape only weakly.
const OUT_OF_PLANE_PRIOR_RAD: f64 = 0.07;
/// Spread of a known focal length, natural log units (20 %): an EXIF focal length is the
/// whole frame's, so a cropped photo's is too short by the crop. Measured on the camera
/// shots of `tests/perspective_fit.rs` (person crate; faces' error below the generic
/// head's at 0.6 / 1.0 / 1.5 m): no focal length 14 / 23 / 21 %; the true one held to 5 %:
/// 23 / 26 / 28 %, but half of it (a 2x crop) -36 / -15 / 1 %; held to 20 %: 21 / 27 / 27 %,
/// half of it 19 / 18 / 17 %.
const FOCAL_PRIOR_LN: f64 = 0.2;
/// Typical marking error, pixels: what the priors are weighed against.
const MARKING_PX: f64 = 2.0;
/// Nearest and farthest distance considered, metres.
const DISTANCE_RANGE_M: (f64, f64) = (0.25, 20.0);

/// A photo's camera, relative to the generic head (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Which view's frame the camera looks along.
    pub view: View,
    /// The model point the head turns about, metres.
    pub centre: [f64; 3],
    /// Head rotation in the view's frame: angles about its right, up and toward axes,
    /// radians (pitch, yaw, roll as seen in the photo).
    pub angles: [f64; 3],
    /// Pixel offset of the centre's image from the image centre.
    pub offset_px: [f64; 2],
    /// Magnification at the centre, pixels per metre.
    pub scale: f64,
    /// Distance from the camera to the centre, metres.
    pub distance_m: f64,
    /// The image centre (principal point), pixels.
    pub image_centre: [f64; 2],
}

/// Weight of a shared height (see [`CameraPrior::heights`]) against a point's image
/// residual: the side photo's magnification against the front photo's is what the head's
/// depth is measured with, so it is held to the heights the front camera sees.
///
/// Measured on the 28 synthetic people of the person crate's `tests/perspective_fit.rs`
/// (faces' error below the generic head's at 0.6 / 1.0 / 1.5 m, exact points; with ±3 px
/// click noise after the slash): the side scale fixed from the photos' pixel heights and
/// the front's weak-perspective scale 44 / 50 / 49 % (33 / 38 / 37 %), which put the
/// side's magnification 6 % under to 5 % over the truth; the shared heights at 10:
/// 62 / 62 / 60 % (40 / 43 / 41 %); at 30 the noisy case falls to 10 / 31 / 32 %.
pub const SHARED_HEIGHT_WEIGHT: f64 = 10.0;

/// What a solve knows besides the points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPrior<'a> {
    /// The photo's focal length, pixels (from its EXIF data), if known.
    pub focal_px: Option<f64>,
    /// Hold the magnification at this value (pixels per metre) instead of solving it.
    pub fixed_scale: Option<f64>,
    /// Model heights (metres) that some of the points must back-project to: `(index into
    /// the seen points, height, weight 0..=1)`. The side photo's points that the front
    /// photo shows too, at the heights the front camera gives them: the two photos see one
    /// head, so its height in one fixes the other's magnification (weighted by
    /// [`SHARED_HEIGHT_WEIGHT`] and the weight given).
    pub heights: &'a [(usize, f64, f64)],
}

/// What a photo shows of the head: model points and where they are seen.
#[derive(Debug, Clone, Copy)]
pub struct Seen<'a> {
    /// Model points, metres.
    pub model: &'a [[f64; 3]],
    /// Where each is seen, pixels.
    pub pixels: &'a [[f64; 2]],
    /// How much each counts (0..=1).
    pub weights: &'a [f64],
    /// `[width, height]` of the photo, pixels.
    pub image_size: [u32; 2],
}

/// The view frame's axes in model coordinates: right, up, toward the camera.
fn axes(view: View) -> [[f64; 3]; 3] {
    match view {
        View::Front => [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        View::Side => [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]],
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Rotation by small angles about the frame's right (x), up (y) and toward (z) axes,
/// applied roll, then yaw, then pitch: `Rx(a0) Ry(a1) Rz(a2)`.
fn rotation(a: [f64; 3]) -> [[f64; 3]; 3] {
    let (sx, cx) = a[0].sin_cos();
    let (sy, cy) = a[1].sin_cos();
    let (sz, cz) = a[2].sin_cos();
    let rx = [[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]];
    let ry = [[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]];
    let rz = [[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]];
    mul(rx, mul(ry, rz))
}

fn mul(a: [[f64; 3]; 3], b: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

fn apply(r: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| dot(r[i], v))
}

fn apply_transposed(r: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| (0..3).map(|k| r[k][i] * v[k]).sum())
}

impl Camera {
    /// The point `p` (model coordinates) in the turned view frame, relative to the centre.
    fn frame(&self, p: [f64; 3]) -> [f64; 3] {
        let ax = axes(self.view);
        let d = [
            p[0] - self.centre[0],
            p[1] - self.centre[1],
            p[2] - self.centre[2],
        ];
        let v = [dot(d, ax[0]), dot(d, ax[1]), dot(d, ax[2])];
        apply(&rotation(self.angles), v)
    }

    /// Where a model point (metres) is seen, pixels. `None` behind the camera.
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        let q = self.frame(p);
        let (s, d) = (self.scale, self.distance_m);
        let z = d - q[2];
        if z <= 1e-6 {
            return None;
        }
        Some([
            self.image_centre[0] + (s * d * q[0] + self.offset_px[0] * d) / z,
            self.image_centre[1] - (s * d * q[1] + self.offset_px[1] * d) / z,
        ])
    }

    /// The point seen at `pixel` at the depth of the model point `p`: where `p` would be if
    /// it moved across the line of sight (in the photo's plane) to appear at `pixel`, model
    /// coordinates, metres.
    pub fn back_project(&self, pixel: [f64; 2], p: [f64; 3]) -> [f64; 3] {
        let q = self.frame(p);
        let (s, d) = (self.scale, self.distance_m);
        let z = (d - q[2]).max(1e-6);
        let qr = ((pixel[0] - self.image_centre[0]) * z / d - self.offset_px[0]) / s;
        let qu = (-(pixel[1] - self.image_centre[1]) * z / d - self.offset_px[1]) / s;
        let v = apply_transposed(&rotation(self.angles), [qr, qu, q[2]]);
        let ax = axes(self.view);
        std::array::from_fn(|k| {
            self.centre[k] + ax[0][k] * v[0] + ax[1][k] * v[1] + ax[2][k] * v[2]
        })
    }

    /// Where the camera stands and looks, model coordinates: (eye position in metres, unit
    /// forward direction, unit up direction of the image).
    pub fn pose(&self) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let r = rotation(self.angles);
        let ax = axes(self.view);
        let to_model = |v: [f64; 3]| -> [f64; 3] {
            let w = apply_transposed(&r, v);
            std::array::from_fn(|k| ax[0][k] * w[0] + ax[1][k] * w[1] + ax[2][k] * w[2])
        };
        let q_eye = [
            -self.offset_px[0] / self.scale,
            -self.offset_px[1] / self.scale,
            self.distance_m,
        ];
        let e = to_model(q_eye);
        let eye = std::array::from_fn(|k| self.centre[k] + e[k]);
        (eye, to_model([0.0, 0.0, -1.0]), to_model([0.0, 1.0, 0.0]))
    }

    /// Focal length, pixels.
    pub fn focal_px(&self) -> f64 {
        self.scale * self.distance_m
    }

    /// Head rotation as seen in the photo, degrees: about the image's horizontal axis
    /// (pitch), its vertical axis (yaw) and the line of sight (roll).
    pub fn angles_deg(&self) -> [f64; 3] {
        self.angles.map(f64::to_degrees)
    }

    fn params(&self) -> [f64; 7] {
        [
            self.angles[0],
            self.angles[1],
            self.angles[2],
            self.offset_px[0],
            self.offset_px[1],
            self.scale.ln(),
            self.distance_m.ln(),
        ]
    }

    fn with_params(&self, t: &[f64; 7]) -> Camera {
        Camera {
            angles: [t[0], t[1], t[2]],
            offset_px: [t[3], t[4]],
            scale: t[5].exp(),
            distance_m: t[6].exp().clamp(DISTANCE_RANGE_M.0, DISTANCE_RANGE_M.1),
            ..*self
        }
    }
}

/// Solves a photo's camera from its points: `seen.model[i]` (metres) is seen at
/// `seen.pixels[i]` with weight `seen.weights[i]`. Starts from the weak-perspective alignment `scale` (pixels per
/// metre) and `translation` (pixel position of the model origin), upright at
/// [`DEFAULT_DISTANCE_M`] (or at `focal / scale` when the focal length is known). A
/// Levenberg-Marquardt fit of the pixel residuals, with the priors of the module
/// documentation as extra residuals.
pub fn solve(
    view: View,
    seen: &Seen,
    scale: f64,
    translation: [f64; 2],
    prior: &CameraPrior,
) -> Camera {
    let Seen {
        model,
        pixels,
        weights,
        image_size,
    } = *seen;
    let n = model.len().max(1) as f64;
    let centre: [f64; 3] = std::array::from_fn(|k| model.iter().map(|p| p[k]).sum::<f64>() / n);
    let image_centre = [image_size[0] as f64 / 2.0, image_size[1] as f64 / 2.0];
    let scale = prior.fixed_scale.unwrap_or(scale);
    // The centre's pixel position under the weak-perspective alignment.
    let ax = axes(view);
    let plane = [dot(centre, ax[0]), dot(centre, ax[1])];
    let at = [
        scale * plane[0] + translation[0],
        -scale * plane[1] + translation[1],
    ];
    let distance = prior
        .focal_px
        .map_or(DEFAULT_DISTANCE_M, |f| f / scale)
        .clamp(DISTANCE_RANGE_M.0, DISTANCE_RANGE_M.1);
    let start = Camera {
        view,
        centre,
        angles: [0.0; 3],
        offset_px: [at[0] - image_centre[0], -(at[1] - image_centre[1])],
        scale,
        distance_m: distance,
        image_centre,
    };
    let residuals = |t: &[f64; 7]| -> Vec<f64> {
        let cam = start.with_params(t);
        let mut r = Vec::with_capacity(2 * model.len() + 6);
        for ((p, px), &w) in model.iter().zip(pixels).zip(weights) {
            let sw = w.sqrt();
            match cam.project(*p) {
                Some(q) => {
                    r.push(sw * (q[0] - px[0]));
                    r.push(sw * (q[1] - px[1]));
                }
                None => {
                    r.push(sw * 1e4);
                    r.push(sw * 1e4);
                }
            }
        }
        r.push(MARKING_PX * t[0] / OUT_OF_PLANE_PRIOR_RAD);
        r.push(MARKING_PX * t[1] / OUT_OF_PLANE_PRIOR_RAD);
        r.push(MARKING_PX * t[2] / IN_PLANE_PRIOR_RAD);
        r.push(MARKING_PX * (t[6] - DEFAULT_DISTANCE_M.ln()) / DISTANCE_PRIOR_LN);
        if let Some(f) = prior.focal_px {
            r.push(MARKING_PX * (t[5] + t[6] - f.ln()) / FOCAL_PRIOR_LN);
        }
        if let Some(s) = prior.fixed_scale {
            r.push(1e3 * (t[5] - s.ln()));
        }
        for &(i, height, w) in prior.heights {
            if let (Some(px), Some(p)) = (pixels.get(i), model.get(i)) {
                let back = cam.back_project(*px, *p);
                r.push(SHARED_HEIGHT_WEIGHT * w.sqrt() * cam.scale * (back[1] - height));
            }
        }
        r
    };
    let best = levenberg_marquardt(&start.params(), residuals, 50);
    start.with_params(&best)
}

/// Minimises the sum of squares of `f(params)` by Levenberg-Marquardt with a forward-
/// difference Jacobian; returns the best parameters found.
fn levenberg_marquardt<const N: usize>(
    start: &[f64; N],
    f: impl Fn(&[f64; N]) -> Vec<f64>,
    iterations: usize,
) -> [f64; N] {
    let cost = |r: &[f64]| r.iter().map(|x| x * x).sum::<f64>();
    let mut x = *start;
    let mut r = f(&x);
    let mut c = cost(&r);
    let mut lambda = 1e-3;
    for _ in 0..iterations {
        let mut jac = vec![[0.0; N]; r.len()];
        for k in 0..N {
            let h = 1e-6 * x[k].abs().max(1e-3);
            let mut xk = x;
            xk[k] += h;
            let rk = f(&xk);
            for (row, (a, b)) in jac.iter_mut().zip(rk.iter().zip(&r)) {
                row[k] = (a - b) / h;
            }
        }
        let mut jtj = [[0.0; N]; N];
        let mut jtr = [0.0; N];
        for (row, &ri) in jac.iter().zip(&r) {
            for a in 0..N {
                jtr[a] += row[a] * ri;
                for b in 0..N {
                    jtj[a][b] += row[a] * row[b];
                }
            }
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut m = jtj;
            for (a, row) in m.iter_mut().enumerate() {
                row[a] += lambda * (jtj[a][a] + 1e-9);
            }
            let Some(step) = solve_linear(m, jtr.map(|v| -v)) else {
                lambda *= 10.0;
                continue;
            };
            let mut xn = x;
            for k in 0..N {
                xn[k] += step[k];
            }
            let rn = f(&xn);
            let cn = cost(&rn);
            if cn.is_finite() && cn < c {
                let done = (c - cn) < 1e-10 * c.max(1e-12);
                x = xn;
                r = rn;
                c = cn;
                lambda = (lambda * 0.3).max(1e-9);
                improved = !done;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    x
}

/// Solves `m x = b` (the crate's Gauss-Jordan inverse); `None` when `m` is singular.
fn solve_linear<const N: usize>(m: [[f64; N]; N], b: [f64; N]) -> Option<[f64; N]> {
    let flat: Vec<f64> = m.iter().flatten().copied().collect();
    let inv = crate::invert(&flat, N)?;
    let x: [f64; N] = std::array::from_fn(|i| (0..N).map(|j| inv[i * N + j] * b[j]).sum());
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points() -> Vec<[f64; 3]> {
        // A rough head: a box of points 15 x 22 x 18 cm with a nose in front.
        let mut v = Vec::new();
        for &x in &[-0.07, 0.0, 0.07] {
            for &y in &[-0.1, 0.0, 0.1] {
                for &z in &[-0.05, 0.05] {
                    v.push([x, y, z]);
                }
            }
        }
        v.push([0.0, 0.0, 0.11]);
        v
    }

    #[test]
    fn shared_heights_hold_the_magnification_against_a_smaller_model() {
        let pts = points();
        let n = pts.len() as f64;
        let truth = Camera {
            view: View::Side,
            centre: std::array::from_fn(|k| pts.iter().map(|p| p[k]).sum::<f64>() / n),
            angles: [0.0; 3],
            offset_px: [10.0, 5.0],
            scale: 2500.0,
            distance_m: 0.9,
            image_centre: [512.0, 512.0],
        };
        let px: Vec<[f64; 2]> = pts.iter().map(|&p| truth.project(p).unwrap()).collect();
        // The model the solve knows is 5 % smaller than the head photographed (as a generic
        // head is against a larger person); the front camera has seen the true heights.
        let small: Vec<[f64; 3]> = pts.iter().map(|p| p.map(|x| 0.95 * x)).collect();
        let heights: Vec<(usize, f64, f64)> = pts
            .iter()
            .enumerate()
            .map(|(i, p)| (i, p[1], 1.0))
            .collect();
        let w = vec![1.0; pts.len()];
        let seen = Seen {
            model: &small,
            pixels: &px,
            weights: &w,
            image_size: [1024, 1024],
        };
        let solve_with = |heights: &[(usize, f64, f64)]| {
            let prior = CameraPrior {
                focal_px: None,
                fixed_scale: None,
                heights,
            };
            solve(View::Side, &seen, 2500.0, [512.0, 512.0], &prior).scale / truth.scale
        };
        let (free, held) = (solve_with(&[]), solve_with(&heights));
        // Alone, the points make the small model look nearer or larger: 1 / 0.95.
        assert!((free - 1.0 / 0.95).abs() < 0.01, "without heights: {free}");
        // The heights keep the magnification the head's own.
        assert!((held - 1.0).abs() < 0.01, "with heights: {held}");
    }

    #[test]
    fn a_known_camera_is_found_again_and_back_projection_inverts_projection() {
        for view in [View::Front, View::Side] {
            let pts = points();
            let n = pts.len() as f64;
            let truth = Camera {
                view,
                centre: std::array::from_fn(|k| pts.iter().map(|p| p[k]).sum::<f64>() / n),
                angles: [0.05, -0.07, 0.03],
                offset_px: [30.0, -20.0],
                scale: 2500.0,
                distance_m: 0.7,
                image_centre: [512.0, 512.0],
            };
            let px: Vec<[f64; 2]> = pts.iter().map(|&p| truth.project(p).unwrap()).collect();
            // back projection of the projection is the point itself
            for (&p, &q) in pts.iter().zip(&px) {
                let b = truth.back_project(q, p);
                for k in 0..3 {
                    assert!((b[k] - p[k]).abs() < 1e-9, "{view:?}: {b:?} vs {p:?}");
                }
            }
            // the pose sees the points where `project` puts them
            let (eye, fwd, up) = truth.pose();
            let right = [
                fwd[1] * up[2] - fwd[2] * up[1],
                fwd[2] * up[0] - fwd[0] * up[2],
                fwd[0] * up[1] - fwd[1] * up[0],
            ];
            for (&p, q) in pts.iter().zip(&px) {
                let d = [p[0] - eye[0], p[1] - eye[1], p[2] - eye[2]];
                let z = dot(d, fwd);
                let u = 512.0 + truth.focal_px() * dot(d, right) / z;
                let v = 512.0 - truth.focal_px() * dot(d, up) / z;
                assert!(
                    (u - q[0]).abs() < 1e-6 && (v - q[1]).abs() < 1e-6,
                    "{view:?}"
                );
            }
            let w = vec![1.0; pts.len()];
            let prior = CameraPrior {
                focal_px: Some(truth.focal_px()),
                fixed_scale: None,
                heights: &[],
            };
            let seen = Seen {
                model: &pts,
                pixels: &px,
                weights: &w,
                image_size: [1024, 1024],
            };
            let cam = solve(view, &seen, 2400.0, [512.0, 512.0], &prior);
            let err = pts
                .iter()
                .zip(&px)
                .map(|(&p, q)| {
                    let r = cam.project(p).unwrap();
                    (r[0] - q[0]).hypot(r[1] - q[1])
                })
                .fold(0.0, f64::max);
            // The priors (an upright head at arm's length) pull a little against the points.
            assert!(err < 0.5, "{view:?}: reprojection error {err} px");
            for k in 0..3 {
                assert!((cam.angles[k] - truth.angles[k]).abs() < 0.01, "{cam:?}");
            }
            assert!((cam.distance_m - 0.7).abs() < 0.02, "{cam:?}");
        }
    }
}
