//! The talking head's eyes: each of the mesh's coarse eyeballs (8 segments round, so an
//! iris painted on it came out as a diamond) is replaced by a finer spherical cap of the same
//! centre and radius, with its pole toward the front and its own texture: a round iris of
//! the colour the head's texture has there (the photo's iris for a person; a matched brown
//! when that colour is not an iris's), a pupil, a limbal ring and a catchlight where the key
//! light reflects. Each frame turns the eyeballs about their centres to hold the camera
//! (against the head's turn) with the display plan's small saccades on top.

use omokage_generic_model::Material;
use omokage_person::{HeadMesh, Texture};
use omokage_render::RenderError;

/// Rings from the front pole to the cap's edge.
const RINGS: usize = 16;
/// Segments round the pole.
const SEGMENTS: usize = 32;
/// How far the eyeball reaches back from its front pole, degrees: the rest is inside the
/// head, never seen (the lids' opening is well inside 70 degrees), so it is not drawn.
const CAP_DEG: f32 = 100.0;
/// Eye texture size (columns: angle round the pole; rows: angle from the front pole).
const TEX_W: usize = 256;
const TEX_H: usize = 128;
/// Iris radius, degrees from the front pole (the limbus).
pub const IRIS_DEG: f64 = 21.0;
/// Pupil radius, degrees from the front pole.
pub const PUPIL_DEG: f64 = 8.5;
/// Where the catchlight sits: degrees from the front pole, toward the key light
/// (upper left in the image, as [`omokage_render::Light::default`]).
const CATCHLIGHT_DEG: f64 = 13.0;
/// Catchlight radius, degrees.
const CATCHLIGHT_RADIUS_DEG: f64 = 2.4;
/// Iris colour when the head's texture has none (sRGB).
pub const DEFAULT_IRIS: [u8; 3] = [92, 60, 38];

/// One eyeball: centre and radius in model units, and its vertices' offsets from the centre
/// at rest (looking along +z).
#[derive(Debug, Clone)]
pub struct Eyeball {
    /// Centre, model units.
    pub centre: [f32; 3],
    /// Radius, model units.
    pub radius: f32,
    /// First vertex of this eyeball in the head mesh.
    pub first_vertex: u32,
    /// Offsets of its vertices from the centre at rest, model units.
    pub rest: Vec<[f32; 3]>,
}

/// Both eyeballs and their texture.
#[derive(Debug, Clone)]
pub struct Eyes {
    /// The subject's left eye (x > 0) and right eye.
    pub balls: Vec<Eyeball>,
    /// The eyeballs' texture (sRGB RGBA).
    pub texture: Texture,
    /// The iris colour painted (sRGB).
    pub iris: [u8; 3],
}

/// Replaces the coarse eyeballs of `mesh` (triangles of the eyes material) by fine ones:
/// their triangles are dropped and new vertices and triangles appended, still of the eyes
/// material, with uvs into [`Eyes::texture`]. The old eyeballs' vertices stay (unused), so
/// every index into the mesh (mouth shapes, lips, feature points) keeps its meaning.
/// Returns `None`, leaving the mesh as it is, when the mesh has no eyes on both sides.
pub fn replace_eyes(mesh: &mut HeadMesh, texture: &Texture) -> Result<Option<Eyes>, RenderError> {
    let eye_id = Material::Eyes.index();
    let mut sides: [Vec<u32>; 2] = [Vec::new(), Vec::new()];
    for (t, m) in mesh.triangles.iter().zip(&mesh.materials) {
        if *m != eye_id {
            continue;
        }
        for &v in t {
            if let Some(p) = mesh.positions.get(v as usize) {
                sides[usize::from(p[0] < 0.0)].push(v);
            }
        }
    }
    let mut found = Vec::new();
    for side in sides.iter_mut() {
        side.sort_unstable();
        side.dedup();
        if side.len() < 8 {
            return Ok(None);
        }
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for &v in side.iter() {
            let p = mesh.positions[v as usize];
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let centre: [f32; 3] = std::array::from_fn(|k| 0.5 * (lo[k] + hi[k]));
        let radius = side
            .iter()
            .map(|&v| dist(mesh.positions[v as usize], centre))
            .sum::<f32>()
            / side.len() as f32;
        if !(radius.is_finite() && radius > 0.0) {
            return Ok(None);
        }
        // The head texture's colour over the iris (the ring of vertices nearest the front
        // pole, inside the iris), linear light.
        let mut sum = [0.0f64; 3];
        let mut n = 0usize;
        for &v in side.iter() {
            let p = mesh.positions[v as usize];
            let d = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
            let cos = d[2] / dist(p, centre).max(1e-9);
            if cos > (16f32).to_radians().cos()
                && let Some(uv) = mesh.uvs.get(v as usize)
            {
                let c = texture.nearest(uv[0], uv[1]);
                for k in 0..3 {
                    sum[k] += omokage_render::srgb8_to_linear(c[k]) as f64;
                }
                n += 1;
            }
        }
        let iris = (n > 0).then(|| sum.map(|s| s / n as f64));
        found.push((centre, radius, iris));
    }
    let iris = iris_colour(found.iter().filter_map(|f| f.2).collect());
    // Drop the old eye triangles.
    let keep: Vec<bool> = mesh.materials.iter().map(|m| *m != eye_id).collect();
    let mut k = keep.iter();
    mesh.triangles.retain(|_| *k.next().unwrap_or(&true));
    mesh.materials.retain(|m| *m != eye_id);
    let mut balls = Vec::new();
    for (centre, radius, _) in found {
        let first = mesh.positions.len() as u32;
        let mut rest = Vec::with_capacity((RINGS + 1) * (SEGMENTS + 1));
        for r in 0..=RINGS {
            let theta = CAP_DEG.to_radians() * r as f32 / RINGS as f32;
            for s in 0..=SEGMENTS {
                let phi = std::f32::consts::TAU * s as f32 / SEGMENTS as f32;
                let d = [
                    theta.sin() * phi.cos(),
                    theta.sin() * phi.sin(),
                    theta.cos(),
                ];
                rest.push([radius * d[0], radius * d[1], radius * d[2]]);
                mesh.positions.push([
                    centre[0] + radius * d[0],
                    centre[1] + radius * d[1],
                    centre[2] + radius * d[2],
                ]);
                mesh.uvs
                    .push([s as f32 / SEGMENTS as f32, theta / std::f32::consts::PI]);
            }
        }
        let at = |r: usize, s: usize| first + (r * (SEGMENTS + 1) + s) as u32;
        for r in 0..RINGS {
            for s in 0..SEGMENTS {
                let (a, b, c, d) = (at(r, s), at(r + 1, s), at(r + 1, s + 1), at(r, s + 1));
                // counter-clockwise seen from outside (phi grows counter-clockwise seen
                // from the front pole)
                if r > 0 {
                    mesh.triangles.push([a, b, d]);
                    mesh.materials.push(eye_id);
                }
                mesh.triangles.push([d, b, c]);
                mesh.materials.push(eye_id);
            }
        }
        balls.push(Eyeball {
            centre,
            radius,
            first_vertex: first,
            rest,
        });
    }
    Ok(Some(Eyes {
        balls,
        texture: eye_texture(iris)?,
        iris,
    }))
}

fn dist(a: [f32; 3], b: [f32; 3]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The iris colour from the texture's samples (linear light, one per eye): their mean when
/// it is an iris's (darker than skin and sclera: sRGB luminance under 0.5, and not grey
/// -blue or brown alike are fine), else [`DEFAULT_IRIS`].
fn iris_colour(samples: Vec<[f64; 3]>) -> [u8; 3] {
    if samples.is_empty() {
        return DEFAULT_IRIS;
    }
    let mut m = [0.0f64; 3];
    for s in &samples {
        for k in 0..3 {
            m[k] += s[k] / samples.len() as f64;
        }
    }
    let lum = 0.2126 * m[0] + 0.7152 * m[1] + 0.0722 * m[2];
    // linear 0.2 is sRGB ~0.48
    if !(0.003..0.2).contains(&lum) {
        return DEFAULT_IRIS;
    }
    m.map(|c| omokage_render::linear_to_srgb8(c as f32))
}

/// Paints the eyeball texture: columns are the angle round the front pole, rows the angle
/// from it (0 at the top row, 180 degrees at the bottom).
fn eye_texture(iris: [u8; 3]) -> Result<Texture, RenderError> {
    let lin = |c: u8| omokage_render::srgb8_to_linear(c) as f64;
    let iris_lin = iris.map(lin);
    let sclera = [236u8, 231, 224].map(lin);
    let pupil = [10u8, 8, 8].map(lin);
    // The catchlight's centre: toward the key light as seen from the front.
    let key = omokage_render::Light::default().direction;
    let toward = (key[1] as f64).atan2(key[0] as f64);
    let c_theta = CATCHLIGHT_DEG.to_radians();
    let catch = [
        c_theta.sin() * toward.cos(),
        c_theta.sin() * toward.sin(),
        c_theta.cos(),
    ];
    let mut rgba = vec![0u8; TEX_W * TEX_H * 4];
    for y in 0..TEX_H {
        let theta = 180.0 * (y as f64 + 0.5) / TEX_H as f64;
        for x in 0..TEX_W {
            let phi = std::f64::consts::TAU * (x as f64 + 0.5) / TEX_W as f64;
            let mut c = if theta < PUPIL_DEG {
                pupil
            } else if theta < IRIS_DEG {
                // lighter near the pupil (the collarette), darker toward the limbus, with
                // fine radial fibres
                let t = (theta - PUPIL_DEG) / (IRIS_DEG - PUPIL_DEG);
                let fibres = 1.0
                    + 0.10 * (phi * 29.0).sin() * (phi * 7.0 + 1.3).cos()
                    + 0.06 * (phi * 53.0 + 0.7).sin();
                let radial = 1.25 - 0.55 * t + if t < 0.18 { 0.25 } else { 0.0 };
                let limbus = if theta > IRIS_DEG - 2.2 { 0.45 } else { 1.0 };
                iris_lin.map(|v| v * radial * fibres * limbus)
            } else {
                // the sclera, slightly darker and warmer away from the cornea
                let t = ((theta - IRIS_DEG) / 70.0).clamp(0.0, 1.0);
                [
                    sclera[0] * (1.0 - 0.12 * t),
                    sclera[1] * (1.0 - 0.18 * t),
                    sclera[2] * (1.0 - 0.2 * t),
                ]
            };
            let tr = theta.to_radians();
            let d = [tr.sin() * phi.cos(), tr.sin() * phi.sin(), tr.cos()];
            let cosd = d[0] * catch[0] + d[1] * catch[1] + d[2] * catch[2];
            let off = cosd.clamp(-1.0, 1.0).acos().to_degrees();
            let glint = 1.0
                - ((off - CATCHLIGHT_RADIUS_DEG * 0.6) / (CATCHLIGHT_RADIUS_DEG * 0.4))
                    .clamp(0.0, 1.0);
            if glint > 0.0 {
                c = c.map(|v| v + (1.0 - v) * glint);
            }
            let p = &mut rgba[(y * TEX_W + x) * 4..(y * TEX_W + x) * 4 + 4];
            for k in 0..3 {
                p[k] = omokage_render::linear_to_srgb8(c[k].clamp(0.0, 1.0) as f32);
            }
            p[3] = 255;
        }
    }
    Texture::new(TEX_W as u32, TEX_H as u32, rgba)
}

/// A rotation turning +z by `yaw` about y (toward +x) and then by `pitch` about x (positive
/// looks down), as a 3x3 matrix acting on column vectors.
pub fn gaze_rotation(yaw: f32, pitch: f32) -> [[f32; 3]; 3] {
    let (sy, cy) = yaw.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    // R = Ry(yaw) * Rx(pitch)
    [
        [cy, sy * sp, sy * cp],
        [0.0, cp, -sp],
        [-sy, cy * sp, cy * cp],
    ]
}

impl Eyes {
    /// Moves the eyeballs' vertices in `positions` to look along `rotation` (applied to
    /// their rest offsets about each centre).
    pub fn pose(&self, rotation: &[[f32; 3]; 3], positions: &mut [[f32; 3]]) {
        for ball in &self.balls {
            let first = ball.first_vertex as usize;
            for (k, o) in ball.rest.iter().enumerate() {
                if let Some(p) = positions.get_mut(first + k) {
                    for r in 0..3 {
                        p[r] = ball.centre[r]
                            + rotation[r][0] * o[0]
                            + rotation[r][1] * o[1]
                            + rotation[r][2] * o[2];
                    }
                }
            }
        }
    }
}

impl Eyes {
    /// Sets the eyeballs' normals in `normals` (exact: their rest directions turned by
    /// `rotation`).
    pub fn normals(&self, rotation: &[[f32; 3]; 3], normals: &mut [[f32; 3]]) {
        for ball in &self.balls {
            let first = ball.first_vertex as usize;
            let inv = 1.0 / ball.radius;
            for (k, o) in ball.rest.iter().enumerate() {
                if let Some(n) = normals.get_mut(first + k) {
                    for r in 0..3 {
                        n[r] = inv
                            * (rotation[r][0] * o[0]
                                + rotation[r][1] * o[1]
                                + rotation[r][2] * o[2]);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_generic_eyes_are_replaced_by_round_ones_of_the_same_size() {
        let model = omokage_generic_model::GenericModel::load().unwrap();
        let texture = omokage_person::generic_texture(&model).unwrap();
        let mut mesh = HeadMesh::generic(&model);
        let before = mesh.positions.len();
        let eyes = replace_eyes(&mut mesh, &texture).unwrap().unwrap();
        assert_eq!(eyes.balls.len(), 2);
        for b in &eyes.balls {
            // MakeHuman's eyeballs: 15 mm radius, centres 30.8 mm either side of the midline
            assert!((b.radius - 0.015).abs() < 5e-4, "radius {}", b.radius);
            assert!(
                (b.centre[0].abs() - 0.0308).abs() < 1e-3,
                "centre {:?}",
                b.centre
            );
            assert!(b.first_vertex as usize >= before);
        }
        assert_eq!(mesh.triangles.len(), mesh.materials.len());
        assert_eq!(mesh.positions.len(), mesh.uvs.len());
        // The generic texture's iris is brown: dark, red over blue.
        let [r, g, b] = eyes.iris;
        assert!(
            r > b && (r as u32 + g as u32 + b as u32) < 3 * 140,
            "iris {:?}",
            eyes.iris
        );
        // Looking 10 degrees to the subject's left moves the front pole by r sin 10.
        let mut pos = mesh.positions.clone();
        eyes.pose(&gaze_rotation(10f32.to_radians(), 0.0), &mut pos);
        let b = &eyes.balls[0];
        let pole = pos[b.first_vertex as usize];
        let dx = pole[0] - b.centre[0];
        assert!(
            (dx - b.radius * 10f32.to_radians().sin()).abs() < 1e-5,
            "dx {dx}"
        );
    }
}
