//! Projecting the photos onto the fitted mesh, into the head's UV texture (paper Fig. 4).
//!
//! Every triangle is rasterized in UV space. For each texel the barycentric coordinates give
//! its 3D point and normal on the fitted mesh; the point is projected into each photo with the
//! camera the fit solved for it ([`ViewFit::camera`]; without one, the weak-perspective
//! alignment: `scale`, `translation`), `mirrored` as the fit found. A photo contributes with
//! weight `w(n . v)` (`v` the photo's viewing direction; zero below a grazing angle, smooth
//! above) if the point is not hidden in that photo's view (a z-buffer of the fitted mesh
//! rendered with that camera: in perspective, or orthographically with the alignment). The side photo (right profile) is used for the right side and, mirrored, for
//! the left. Each photo's weight also fades to 0 toward the fitted head's outline in that
//! photo (edge pixels and background past a slightly missed outline stay out), and the side
//! photo's colours are scaled per channel to the front photo's exposure, measured on the
//! skin both see well.
//!
//! Where the photos see little or nothing, the generic skin fills in, colour-matched: its
//! per-channel mean and standard deviation are shifted to the photo's, both measured on the
//! same texels of the cheeks and the forehead (luminance outliers such as hair trimmed).
//! The generic scalp (its short dark hair) is matched separately: the photo's colour on the
//! generic scalp texels that the photos see well (the median, so the odd background or skin
//! texel does not count) replaces the generic hair colour in proportion to how much hair a
//! generic texel has, so a fair-haired (or bald) person does not get dark hair at the back of
//! the head. Teeth and tongue keep the generic texture (they are hidden behind the lips in a
//! neutral photo).

use omokage_face_fit::ViewFit;
use omokage_generic_model::{GenericModel, Material, View};
use omokage_render::{Background, DrawOptions, Light, Mesh, Renderer, Texture};

use crate::photo::Photo;
use crate::{PersonError, vertex_normals};

/// Largest side of the visibility z-buffer, pixels (photos are larger: it is scaled down).
const DEPTH_MAP_SIDE: f32 = 1024.0;
/// A point is hidden in a photo if something is this much nearer (metres).
const DEPTH_TOLERANCE: f32 = 0.004;
/// The photos' weight fades to 0 at the fitted head's outline in each photo over this
/// fraction of the head's height there: texels the fit puts just inside the outline often
/// show the photo's background (or an edge pixel half background), which the other photo or
/// the generic fill covers better.
const SILHOUETTE_FEATHER: f32 = 0.04;
/// A photo's person matte ([`Photo::matte`]) at or below this gives the photo no weight
/// (the background, and edge pixels that mix it with the person)...
const MATTE_ZERO: f32 = 0.5;
/// ... and at or above this its full weight (measured by the landmarks crate's `matte`
/// test: softer ramps let more of the background in where the fit misses the outline,
/// harder ones make the texture depend on the matte's own uncertainty at the edge).
const MATTE_ONE: f32 = 0.95;
/// Largest correction of the side photo's exposure ([`exposure_gain`]), either way.
const MAX_EXPOSURE_GAIN: f32 = 1.6;
/// Weight of the (colour-matched) generic skin in the blend.
const GENERIC_WEIGHT: f32 = 0.08;
/// Distance of the orthographic eye from the origin (metres).
const EYE_DISTANCE: f32 = 10.0;
/// Smallest per-channel spread (sRGB levels) of the generic skin samples for which the
/// colour match also scales the spread (below it only the mean is shifted).
const MIN_GENERIC_SPREAD: f32 = 6.0;

/// A generic texel is (partly) hair when its colour lies within this distance (sRGB levels)
/// of the line from the generic skin colour to the generic scalp colour.
const HAIR_LINE_TOLERANCE: f32 = 20.0;
/// Generic texels with at least this hair fraction, seen with at least [`SEEN_WEIGHT`], give
/// the photo's hair colour.
const HAIR_SAMPLE_FRACTION: f32 = 0.8;
/// Photo weight above which a texel counts as seen well (for colour samples).
const SEEN_WEIGHT: f32 = 0.3;
/// Fewest samples for a colour match (skin or hair).
const MIN_COLOUR_SAMPLES: usize = 20;

const UNCOVERED: u8 = 0xff;
const SAMPLE_BIT: u8 = 0x80;

/// One photo to project and its alignment from the fit.
#[derive(Clone, Copy)]
pub struct ProjectionView<'a> {
    pub photo: &'a Photo,
    pub fit: &'a ViewFit,
}

/// The projected texture and what was measured while making it.
#[derive(Debug, Clone)]
pub struct ProjectedTexture {
    pub texture: Texture,
    /// Fraction of the skin texels whose colour comes mostly (> 50 %) from the photos.
    pub photo_coverage: f64,
    /// Mean sRGB colour of the photo skin samples (cheeks, forehead).
    pub photo_skin_mean: [f32; 3],
    /// Mean sRGB colour of the generic skin on the same texels, before matching.
    pub generic_skin_mean: [f32; 3],
    /// Number of skin samples used for the colour match.
    pub skin_samples: usize,
    /// Median sRGB colour of the photos on the generic scalp, when enough of it was seen
    /// (else the generic hair is only shifted like the skin).
    pub photo_hair: Option<[f32; 3]>,
    /// Number of scalp samples seen in the photos.
    pub hair_samples: usize,
}

/// How model points reach a photo's pixels.
enum Projector {
    /// The weak-perspective alignment: pixels per metre and the origin's pixel position.
    Aligned { scale: f32, t: [f32; 2] },
    /// The photo's solved camera; `near` is the depth map's near plane, metres.
    Camera {
        camera: omokage_face_fit::Camera,
        near: f32,
    },
}

/// A photo as a camera: projection to photo pixels, depth and a visibility z-buffer.
struct PhotoCam {
    view: View,
    projector: Projector,
    photo: Photo,
    /// z-buffer resolution factor (depth-map pixels per photo pixel).
    f: f32,
    dw: usize,
    dh: usize,
    depth: Vec<f32>,
    /// Per depth-map cell, the photo's weight for what the fitted head's silhouette in
    /// this view leaves of it: 0 on the outline, rising to 1 [`SILHOUETTE_FEATHER`] of the
    /// head's height inside it.
    inside: Vec<f32>,
}

impl PhotoCam {
    fn new(
        view: View,
        pv: &ProjectionView,
        mesh: &Mesh,
        light: &Light,
    ) -> Result<PhotoCam, PersonError> {
        let photo = if pv.fit.mirrored {
            pv.photo.mirrored()
        } else {
            pv.photo.clone()
        };
        let (w, h) = (photo.width as f32, photo.height as f32);
        let f = (DEPTH_MAP_SIDE / w.max(h)).min(1.0);
        let dw = ((w * f).ceil() as usize).max(1);
        let dh = ((h * f).ceil() as usize).max(1);
        let (camera, projector) = match pv.fit.camera {
            Some(c) => {
                // A perspective camera like the photo's.
                let camera = crate::preview::solved_camera(&c, h);
                let near = camera.near;
                (camera, Projector::Camera { camera: c, near })
            }
            None => {
                let scale = pv.fit.scale as f32;
                let t = [pv.fit.translation[0] as f32, pv.fit.translation[1] as f32];
                (
                    crate::preview::photo_camera(view, scale, t, dw as f32 / f, dh as f32 / f),
                    Projector::Aligned { scale, t },
                )
            }
        };
        let mut r = Renderer::new(dw as u32, dh as u32)?;
        r.clear(&Background::Color([0, 0, 0, 255]));
        r.draw_with(
            mesh,
            &[&Texture::solid([255, 255, 255, 255])],
            &camera,
            light,
            omokage_render::transform::identity(),
            &DrawOptions {
                cull_back_faces: true,
            },
        )?;
        let mut depth = r.depth().to_vec();
        if let Projector::Camera { near, .. } = projector {
            // The buffer holds 1 - near / distance: back to distances, metres.
            for z in &mut depth {
                *z = if z.is_finite() && *z < 1.0 {
                    near / (1.0 - *z)
                } else {
                    f32::INFINITY
                };
            }
        }
        let inside = silhouette_feather(&depth, dw, dh);
        Ok(PhotoCam {
            view,
            projector,
            photo,
            f,
            dw,
            dh,
            depth,
            inside,
        })
    }

    /// Photo pixel position and depth (as the depth map holds it) of a model point.
    fn project(&self, p: [f32; 3]) -> ([f32; 2], f32) {
        let (scale, t) = match &self.projector {
            Projector::Camera { camera, .. } => {
                let q = p.map(f64::from);
                let (eye, fwd, _) = camera.pose();
                let z: f64 = (0..3).map(|k| (q[k] - eye[k]) * fwd[k]).sum();
                let px = camera.project(q).unwrap_or([f64::NAN; 2]);
                return ([px[0] as f32, px[1] as f32], z as f32);
            }
            Projector::Aligned { scale, t } => (*scale, *t),
        };
        match self.view {
            View::Front => (
                [scale * p[0] + t[0], -scale * p[1] + t[1]],
                EYE_DISTANCE - p[2],
            ),
            View::Side => (
                [scale * p[2] + t[0], -scale * p[1] + t[1]],
                EYE_DISTANCE + p[0],
            ),
        }
    }

    /// Cosine between the surface normal `nrm` at `p` and the direction to the camera, for
    /// the point as this photo sees it (`mirror`: the side photo's mirrored use, a left
    /// profile's other side). Through a solved camera the direction is the ray to its eye
    /// (the head's turn and perspective included), else the view's axis.
    fn cosine(&self, p: [f32; 3], nrm: [f32; 3], mirror: bool) -> f32 {
        let (p, nrm) = if mirror {
            ([-p[0], p[1], p[2]], [-nrm[0], nrm[1], nrm[2]])
        } else {
            (p, nrm)
        };
        match &self.projector {
            Projector::Camera { camera, .. } => {
                let (eye, _, _) = camera.pose();
                let d: [f64; 3] = std::array::from_fn(|k| eye[k] - f64::from(p[k]));
                let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt().max(1e-9);
                (0..3).map(|k| f64::from(nrm[k]) * d[k] / l).sum::<f64>() as f32
            }
            Projector::Aligned { .. } => match self.view {
                View::Front => nrm[2],
                View::Side => -nrm[0],
            },
        }
    }

    /// The photo colour at `p` and its weight by the distance to the head's outline in
    /// the photo, if `p` is inside the photo and not hidden.
    fn see(&self, p: [f32; 3]) -> Option<([f32; 3], f32)> {
        let (q, d) = self.project(p);
        if !(q[0] >= 0.0
            && q[1] >= 0.0
            && q[0] < self.photo.width as f32
            && q[1] < self.photo.height as f32)
        {
            return None;
        }
        let i = ((q[0] * self.f) as usize).min(self.dw - 1);
        let j = ((q[1] * self.f) as usize).min(self.dh - 1);
        let cell = j * self.dw + i;
        if d > self.depth[cell] + DEPTH_TOLERANCE {
            return None;
        }
        let matte = smoothstep(MATTE_ZERO, MATTE_ONE, self.photo.person(q[0], q[1]));
        Some((self.photo.sample(q[0], q[1]), self.inside[cell] * matte))
    }
}

/// [`PhotoCam::inside`] from a depth map (`+inf` where the head is not): a chamfer
/// distance (in cells) to the nearest cell without the head, over a ramp of
/// [`SILHOUETTE_FEATHER`] times the head's height in the map, smoothed. The map's border
/// is not an outline (a photo that cuts the neck off does not fade it there).
fn silhouette_feather(depth: &[f32], w: usize, h: usize) -> Vec<f32> {
    const DIAGONAL: f32 = std::f32::consts::SQRT_2;
    let mut dist: Vec<f32> = depth
        .iter()
        .map(|d| if d.is_finite() { f32::INFINITY } else { 0.0 })
        .collect();
    let (mut top, mut bottom) = (h, 0);
    for (j, row) in depth.chunks_exact(w).enumerate() {
        if row.iter().any(|d| d.is_finite()) {
            top = top.min(j);
            bottom = bottom.max(j);
        }
    }
    if top > bottom {
        return vec![1.0; depth.len()];
    }
    let relax = |dist: &mut Vec<f32>, k: usize, q: usize, step: f32| {
        let v = dist[q] + step;
        if v < dist[k] {
            dist[k] = v;
        }
    };
    for j in 0..h {
        for i in 0..w {
            let k = j * w + i;
            if i > 0 {
                relax(&mut dist, k, k - 1, 1.0);
            }
            if j > 0 {
                relax(&mut dist, k, k - w, 1.0);
                if i > 0 {
                    relax(&mut dist, k, k - w - 1, DIAGONAL);
                }
                if i + 1 < w {
                    relax(&mut dist, k, k - w + 1, DIAGONAL);
                }
            }
        }
    }
    for j in (0..h).rev() {
        for i in (0..w).rev() {
            let k = j * w + i;
            if i + 1 < w {
                relax(&mut dist, k, k + 1, 1.0);
            }
            if j + 1 < h {
                relax(&mut dist, k, k + w, 1.0);
                if i + 1 < w {
                    relax(&mut dist, k, k + w + 1, DIAGONAL);
                }
                if i > 0 {
                    relax(&mut dist, k, k + w - 1, DIAGONAL);
                }
            }
        }
    }
    let ramp = (SILHOUETTE_FEATHER * (bottom - top + 1) as f32).max(1.0);
    dist.iter()
        .map(|&d| {
            let t = (d / ramp).min(1.0);
            t * t * (3.0 - 2.0 * t)
        })
        .collect()
}

/// 0 at or below `a`, 1 at or above `b`, smooth between.
fn smoothstep(a: f32, b: f32, x: f32) -> f32 {
    let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Weight of a photo for a surface whose normal makes cosine `c` with the view direction.
fn angle_weight(c: f32) -> f32 {
    if c <= 0.12 {
        return 0.0;
    }
    let t = ((c - 0.12) / 0.3).min(1.0);
    t * t * (3.0 - 2.0 * t) * c
}

/// Bilinear sample of an RGBA8 sRGB image at UV `(u, v)` (v down), clamped.
fn sample_rgba(t: &Texture, u: f32, v: f32) -> [f32; 3] {
    let (w, h) = (t.width() as i64, t.height() as i64);
    let fx = u * w as f32 - 0.5;
    let fy = v * h as f32 - 0.5;
    let (x0, y0) = (fx.floor(), fy.floor());
    let (tx, ty) = (fx - x0, fy - y0);
    let (x0, y0) = (x0 as i64, y0 as i64);
    let px = t.rgba();
    let at = |x: i64, y: i64| {
        let i = ((y.clamp(0, h - 1) * w + x.clamp(0, w - 1)) * 4) as usize;
        [px[i] as f32, px[i + 1] as f32, px[i + 2] as f32]
    };
    let (a, b, c, d) = (
        at(x0, y0),
        at(x0 + 1, y0),
        at(x0, y0 + 1),
        at(x0 + 1, y0 + 1),
    );
    let mut o = [0.0; 3];
    for k in 0..3 {
        let top = a[k] + (b[k] - a[k]) * tx;
        let bot = c[k] + (d[k] - c[k]) * tx;
        o[k] = top + (bot - top) * ty;
    }
    o
}

struct Setup<'a> {
    model: &'a GenericModel,
    positions: &'a [[f32; 3]],
    /// Target texture coordinates (the generic model's are used to read the generic skin).
    uvs: &'a [[f32; 2]],
    normals: Vec<[f32; 3]>,
    materials: Vec<u8>,
    cams: Vec<PhotoCam>,
    /// Skin sample spheres in generic coordinates: (centre, radius).
    samples: Vec<([f32; 3], f32)>,
    size: usize,
}

/// Rasterizes every triangle into rows `y0..y0 + rows` of the texture: per texel the summed
/// weighted photo colour and weight, and its material (+ sample bit).
fn shade_band(
    s: &Setup,
    y0: usize,
    acc: &mut [[[f32; 4]; 2]],
    flags: &mut [u8],
    guv: &mut [[f32; 2]],
) {
    let n = s.size;
    let rows = flags.len() / n;
    let y1 = y0 + rows;
    let nf = n as f32;
    let model = s.model;
    for (ti, tri) in model.triangles.iter().enumerate() {
        let mat = s.materials[ti];
        let project = mat == Material::Skin.index() || mat == Material::Eyes.index();
        let [ia, ib, ic] = tri.map(|i| i as usize);
        let uv = [s.uvs[ia], s.uvs[ib], s.uvs[ic]].map(|q| [q[0] * nf, q[1] * nf]);
        let g_uv = [model.uvs[ia], model.uvs[ib], model.uvs[ic]];
        let miny = uv.iter().map(|q| q[1]).fold(f32::INFINITY, f32::min);
        let maxy = uv.iter().map(|q| q[1]).fold(f32::NEG_INFINITY, f32::max);
        let ty0 = ((miny - 0.5).ceil().max(y0 as f32)) as usize;
        let ty1 = (((maxy - 0.5).floor() + 1.0).min(y1 as f32)).max(0.0) as usize;
        if ty0 >= ty1 {
            continue;
        }
        let minx = uv.iter().map(|q| q[0]).fold(f32::INFINITY, f32::min);
        let maxx = uv.iter().map(|q| q[0]).fold(f32::NEG_INFINITY, f32::max);
        let tx0 = ((minx - 0.5).ceil().max(0.0)) as usize;
        let tx1 = (((maxx - 0.5).floor() + 1.0).min(nf)).max(0.0) as usize;
        let (a, b, c) = (uv[0], uv[1], uv[2]);
        let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        if area.abs() < 1e-12 {
            continue;
        }
        let inv = 1.0 / area;
        let eps = -1e-4;
        for ty in ty0..ty1 {
            let py = ty as f32 + 0.5;
            for tx in tx0..tx1 {
                let px = tx as f32 + 0.5;
                let wa = ((b[0] - px) * (c[1] - py) - (b[1] - py) * (c[0] - px)) * inv;
                let wb = ((c[0] - px) * (a[1] - py) - (c[1] - py) * (a[0] - px)) * inv;
                let wc = 1.0 - wa - wb;
                if wa < eps || wb < eps || wc < eps {
                    continue;
                }
                let bary = [wa, wb, wc];
                let idx = (ty - y0) * n + tx;
                let mut flag = mat;
                // per photo (front, side): the weighted colour and the weight
                let mut sum = [[0.0f32; 4]; 2];
                if project {
                    let mut p = [0.0f32; 3];
                    let mut nrm = [0.0f32; 3];
                    let mut g = [0.0f32; 3];
                    for (k, &vi) in [ia, ib, ic].iter().enumerate() {
                        for d in 0..3 {
                            p[d] += bary[k] * s.positions[vi][d];
                            nrm[d] += bary[k] * s.normals[vi][d];
                            g[d] += bary[k] * model.positions[vi][d];
                        }
                    }
                    let l = (nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]).sqrt();
                    if l > 0.0 {
                        nrm = nrm.map(|x| x / l);
                    }
                    for (c, cam) in s.cams.iter().enumerate() {
                        let sum = &mut sum[c.min(1)];
                        let looks: &[bool] = match cam.view {
                            View::Front => &[false],
                            View::Side => &[false, true],
                        };
                        for &mirror in looks {
                            let w = angle_weight(cam.cosine(p, nrm, mirror));
                            if w <= 0.0 {
                                continue;
                            }
                            let q = if mirror { [-p[0], p[1], p[2]] } else { p };
                            if let Some((col, inside)) = cam.see(q) {
                                let w = w * inside;
                                for k in 0..3 {
                                    sum[k] += w * col[k];
                                }
                                sum[3] += w;
                            }
                        }
                    }
                    if mat == Material::Skin.index()
                        && s.samples.iter().any(|(c, r)| {
                            let d = [g[0] - c[0], g[1] - c[1], g[2] - c[2]];
                            d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < r * r
                        })
                    {
                        flag |= SAMPLE_BIT;
                    }
                }
                acc[idx] = sum;
                flags[idx] = flag;
                guv[idx] = std::array::from_fn(|k| {
                    bary[0] * g_uv[0][k] + bary[1] * g_uv[1][k] + bary[2] * g_uv[2][k]
                });
            }
        }
    }
}

/// Per-channel gain that brings the side photo's colours to the front photo's: the ratio
/// of their means (linear light) over the skin texels both photos see well (weight over
/// [`SEEN_WEIGHT`] each), the darkest and brightest tenth (by the front's luminance)
/// left out. Exposure and white balance differ between two photos taken apart; without it
/// the seam where one photo takes over from the other shows. 1 with too few such texels,
/// and bounded to [`MAX_EXPOSURE_GAIN`] either way.
fn exposure_gain(per_photo: &[[[f32; 4]; 2]], flags: &[u8]) -> [f32; 3] {
    let lin = |v: f32| omokage_render::srgb8_to_linear(v.round().clamp(0.0, 255.0) as u8);
    let mut both: Vec<([f32; 3], [f32; 3])> = per_photo
        .iter()
        .zip(flags)
        .filter(|&([f, s], &flag)| {
            flag != UNCOVERED
                && flag & !SAMPLE_BIT == Material::Skin.index()
                && f[3] > SEEN_WEIGHT
                && s[3] > SEEN_WEIGHT
        })
        .map(|([f, s], _)| {
            (
                std::array::from_fn(|k| lin(f[k] / f[3])),
                std::array::from_fn(|k| lin(s[k] / s[3])),
            )
        })
        .collect();
    if both.len() < MIN_COLOUR_SAMPLES {
        return [1.0; 3];
    }
    let lum = |c: &[f32; 3]| 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2];
    both.sort_by(|a, b| lum(&a.0).total_cmp(&lum(&b.0)));
    let cut = both.len() / 10;
    let kept = &both[cut..both.len() - cut];
    std::array::from_fn(|k| {
        let front: f32 = kept.iter().map(|p| p.0[k]).sum();
        let side: f32 = kept.iter().map(|p| p.1[k]).sum();
        if side > 0.0 && front > 0.0 {
            // a gain in linear light, applied here to sRGB values: close enough for the
            // few percent a seam needs (sRGB is near a power law)
            let g = (front / side).powf(1.0 / 2.2);
            g.clamp(1.0 / MAX_EXPOSURE_GAIN, MAX_EXPOSURE_GAIN)
        } else {
            1.0
        }
    })
}

fn stats(values: &[[f32; 3]]) -> ([f32; 3], [f32; 3]) {
    let n = values.len().max(1) as f32;
    let mut m = [0.0f32; 3];
    for v in values {
        for k in 0..3 {
            m[k] += v[k] / n;
        }
    }
    let mut s = [0.0f32; 3];
    for v in values {
        for k in 0..3 {
            s[k] += (v[k] - m[k]).powi(2) / n;
        }
    }
    (m, s.map(f32::sqrt))
}

/// Projects the photos onto the fitted mesh (`positions`, generic topology and UVs) into a
/// `size` x `size` texture. See the module documentation.
pub fn project_texture(
    model: &GenericModel,
    positions: &[[f32; 3]],
    uvs: &[[f32; 2]],
    front: ProjectionView,
    side: Option<ProjectionView>,
    size: u32,
) -> Result<ProjectedTexture, PersonError> {
    if positions.len() != model.positions.len() || uvs.len() != model.positions.len() {
        return Err(PersonError::Invalid(format!(
            "{} positions for a model of {} vertices",
            positions.len(),
            model.positions.len()
        )));
    }
    let generic = generic_texture(model)?;
    let mesh = Mesh {
        positions,
        normals: None,
        uvs: &model.uvs,
        triangles: &model.triangles,
        material: None,
        occlusion: None,
        specular: None,
    };
    let light = Light::default();
    let mut cams = vec![PhotoCam::new(View::Front, &front, &mesh, &light)?];
    if let Some(s) = &side {
        cams.push(PhotoCam::new(View::Side, s, &mesh, &light)?);
    }
    let fp = |name: &str| {
        model
            .feature_point(name)
            .map(|f| model.positions[f.vertex as usize])
            .ok_or_else(|| PersonError::Invalid(format!("generic head lacks {name}")))
    };
    let mid = |a: [f32; 3], b: [f32; 3]| {
        [
            (a[0] + b[0]) / 2.0,
            (a[1] + b[1]) / 2.0,
            (a[2] + b[2]) / 2.0,
        ]
    };
    let brow = mid(fp("brow_l_top")?, fp("brow_r_top")?);
    let samples = vec![
        (mid(fp("eye_l_outer")?, fp("mouth_l_corner")?), 0.018),
        (mid(fp("eye_r_outer")?, fp("mouth_r_corner")?), 0.018),
        ([brow[0], brow[1] + 0.012, brow[2]], 0.01),
    ];
    let n = size as usize;
    let setup = Setup {
        model,
        positions,
        uvs,
        normals: vertex_normals(positions, &model.triangles),
        materials: model
            .triangle_materials
            .iter()
            .map(|&m| m.index())
            .collect(),
        cams,
        samples,
        size: n,
    };
    let mut per_photo = vec![[[0.0f32; 4]; 2]; n * n];
    let mut flags = vec![UNCOVERED; n * n];
    let mut guv: Vec<[f32; 2]> = (0..n * n)
        .map(|i| {
            [
                ((i % n) as f32 + 0.5) / n as f32,
                ((i / n) as f32 + 0.5) / n as f32,
            ]
        })
        .collect();
    let threads = std::thread::available_parallelism()
        .map_or(1, |t| t.get())
        .clamp(1, 8);
    let rows_per = n.div_ceil(threads);
    std::thread::scope(|sc| {
        for (i, ((a, f), g)) in per_photo
            .chunks_mut(rows_per * n)
            .zip(flags.chunks_mut(rows_per * n))
            .zip(guv.chunks_mut(rows_per * n))
            .enumerate()
        {
            let setup = &setup;
            sc.spawn(move || shade_band(setup, i * rows_per, a, f, g));
        }
    });

    // The side photo's exposure matched to the front's on the skin both see well.
    let side_gain = exposure_gain(&per_photo, &flags);
    let acc: Vec<[f32; 4]> = per_photo
        .iter()
        .map(|[f, s]| {
            [
                f[0] + side_gain[0] * s[0],
                f[1] + side_gain[1] * s[1],
                f[2] + side_gain[2] * s[2],
                f[3] + s[3],
            ]
        })
        .collect();
    drop(per_photo);

    // generic colour per texel
    let gen_at = |i: usize| sample_rgba(&generic, guv[i][0], guv[i][1]);
    // colour match on skin samples seen well by the photos
    let mut pairs: Vec<([f32; 3], [f32; 3])> = Vec::new();
    for i in 0..n * n {
        if flags[i] != UNCOVERED && flags[i] & SAMPLE_BIT != 0 && acc[i][3] > SEEN_WEIGHT {
            let w = acc[i][3];
            pairs.push(([acc[i][0] / w, acc[i][1] / w, acc[i][2] / w], gen_at(i)));
        }
    }
    let lum = |c: &[f32; 3]| 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2];
    if pairs.len() >= 20 {
        pairs.sort_by(|a, b| lum(&a.0).total_cmp(&lum(&b.0)));
        let cut = pairs.len() / 10;
        pairs = pairs[cut..pairs.len() - cut].to_vec();
    }
    let skin_samples = pairs.len();
    let (pm, ps) = stats(&pairs.iter().map(|p| p.0).collect::<Vec<_>>());
    let (gm, gs) = stats(&pairs.iter().map(|p| p.1).collect::<Vec<_>>());
    let matched = skin_samples >= MIN_COLOUR_SAMPLES;
    // The generic skin is nearly flat: a spread ratio over a tiny spread would blow up
    // every other colour of the texture (hair, lips), so it is used only when the generic
    // samples vary by more than MIN_GENERIC_SPREAD levels.
    let ratio: [f32; 3] = std::array::from_fn(|k| {
        if gs[k] > MIN_GENERIC_SPREAD {
            (ps[k] / gs[k]).clamp(0.5, 2.0)
        } else {
            1.0
        }
    });
    let skin_id = Material::Skin.index();
    // hair: the axis from the generic skin colour to the generic scalp colour
    let scalp = model
        .feature_point("head_top")
        .map(|f| model.uvs[f.vertex as usize])
        .ok_or_else(|| PersonError::Invalid("generic head lacks head_top".into()))?;
    let gh = sample_rgba(&generic, scalp[0], scalp[1]);
    let axis: [f32; 3] = std::array::from_fn(|k| gh[k] - gm[k]);
    let axis_len2: f32 = axis.iter().map(|a| a * a).sum();
    let hair_fraction = |g: [f32; 3]| -> f32 {
        if !matched || axis_len2 < HAIR_LINE_TOLERANCE * HAIR_LINE_TOLERANCE {
            return 0.0;
        }
        let t = ((0..3).map(|k| (g[k] - gm[k]) * axis[k]).sum::<f32>() / axis_len2).clamp(0.0, 1.0);
        let off: f32 = (0..3)
            .map(|k| (g[k] - gm[k] - t * axis[k]).powi(2))
            .sum::<f32>()
            .sqrt();
        if off > HAIR_LINE_TOLERANCE { 0.0 } else { t }
    };
    let mut hair: Vec<[f32; 3]> = (0..n * n)
        .filter(|&i| {
            flags[i] != UNCOVERED
                && flags[i] & !SAMPLE_BIT == skin_id
                && acc[i][3] > SEEN_WEIGHT
                && hair_fraction(gen_at(i)) >= HAIR_SAMPLE_FRACTION
        })
        .map(|i| std::array::from_fn(|k| acc[i][k] / acc[i][3]))
        .collect();
    let hair_samples = hair.len();
    let photo_hair = (hair_samples >= MIN_COLOUR_SAMPLES).then(|| {
        std::array::from_fn(|k| {
            hair.sort_by(|a, b| a[k].total_cmp(&b[k]));
            hair[hair.len() / 2][k]
        })
    });
    let matched_generic = |i: usize| -> [f32; 3] {
        let g = gen_at(i);
        if !matched {
            return g;
        }
        let m: [f32; 3] = std::array::from_fn(|k| (g[k] - gm[k]) * ratio[k] + pm[k]);
        match photo_hair {
            Some(ph) => {
                let h = hair_fraction(g);
                std::array::from_fn(|k| m[k] * (1.0 - h) + ph[k] * h)
            }
            None => m,
        }
    };

    let mut out = vec![0u8; n * n * 4];
    let mut done = vec![false; n * n];
    let (mut skin, mut from_photo) = (0usize, 0usize);
    for i in 0..n * n {
        let mat = if flags[i] == UNCOVERED {
            UNCOVERED
        } else {
            flags[i] & !SAMPLE_BIT
        };
        let col: [f32; 3] = if mat == UNCOVERED {
            matched_generic(i)
        } else {
            done[i] = true;
            let base = if mat == skin_id {
                matched_generic(i)
            } else {
                gen_at(i)
            };
            let w = acc[i][3];
            if mat == skin_id {
                skin += 1;
                if w > GENERIC_WEIGHT {
                    from_photo += 1;
                }
            }
            std::array::from_fn(|k| (acc[i][k] + GENERIC_WEIGHT * base[k]) / (w + GENERIC_WEIGHT))
        };
        for k in 0..3 {
            out[i * 4 + k] = col[k].round().clamp(0.0, 255.0) as u8;
        }
        out[i * 4 + 3] = 255;
    }
    fill_from_neighbours(&mut out, n, n, &mut done, 2);
    Ok(ProjectedTexture {
        texture: Texture::new(size, size, out)?,
        photo_coverage: from_photo as f64 / skin.max(1) as f64,
        photo_skin_mean: pm,
        generic_skin_mean: gm,
        skin_samples,
        photo_hair,
        hair_samples,
    })
}

/// Grows the done texels of an RGBA image (`width x height`) into their not-done
/// 4-neighbours, each taking the mean colour of its done neighbours, for up to `passes`
/// passes (`usize::MAX`: until nothing more can be reached); alpha is left as it is. The
/// texture's UV-seam gutters are grown this way (so bilinear filtering at seams does not
/// mix in unrelated colours), and the talking head fills a smile's painted teeth off the
/// lips with it. Slices of the wrong length are left alone.
pub fn fill_from_neighbours(
    rgba: &mut [u8],
    width: usize,
    height: usize,
    done: &mut [bool],
    passes: usize,
) {
    let n = width * height;
    if rgba.len() != n * 4 || done.len() != n {
        return;
    }
    let mut left: Vec<usize> = (0..n).filter(|&i| !done[i]).collect();
    let mut pass = 0;
    while pass < passes && !left.is_empty() {
        let mut updates = Vec::new();
        for &i in &left {
            let (x, y) = (i % width, i / width);
            let mut s = [0u32; 3];
            let mut c = 0;
            for (dx, dy) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                let (xx, yy) = (x as i64 + dx, y as i64 + dy);
                if xx < 0 || yy < 0 || xx >= width as i64 || yy >= height as i64 {
                    continue;
                }
                let j = yy as usize * width + xx as usize;
                if done[j] {
                    for k in 0..3 {
                        s[k] += rgba[j * 4 + k] as u32;
                    }
                    c += 1;
                }
            }
            if c > 0 {
                updates.push((i, s.map(|v| (v / c) as u8)));
            }
        }
        if updates.is_empty() {
            break;
        }
        for (i, col) in updates {
            rgba[i * 4..i * 4 + 3].copy_from_slice(&col);
            done[i] = true;
        }
        left.retain(|&i| !done[i]);
        pass += 1;
    }
}

/// The generic head's default skin texture (embedded with the model) as a renderer texture.
pub fn generic_texture(model: &GenericModel) -> Result<Texture, PersonError> {
    Ok(Texture::new(
        model.texture.width,
        model.texture.height,
        model.texture.rgba.clone(),
    )?)
}
