//! The talking head's bust: the generic model's shoulders and upper chest
//! ([`GenericBust`]) welded to a head's neck cut, dressed in a plain top.
//!
//! The bust's top edge is the head's neck cut (the same base-mesh vertices). For a person
//! the bust follows the fit: each bust vertex moves by the neck edge's displacement
//! (person minus generic head), interpolated from the edge's vertices and fading out over
//! [`FADE_M`] below it, so the seam is exact and the shoulders keep the generic shape. The
//! clothing colour is the photo's just below the neck when the texture shows clothing
//! there (it differs from the face's skin), else [`DEFAULT_CLOTH`]; then the bust is that
//! cloth all over (a high collar, as in the photo). Otherwise the neck's skin runs down to a
//! rounded neckline (in each column the colour of the head's texture one vertex ring above
//! the cut: the cut's own texels lie on the texture island's edge) and the rest is
//! [`DEFAULT_CLOTH`].
//!
//! The head turns on the neck: a head vertex follows the head's pose with a weight rising
//! from 0 at the neck cut to 1 at the chin ([`Bust::pose_weights`]); the bust stays still.

use omokage_generic_model::{GenericBust, GenericModel};
use omokage_person::{HeadMesh, Texture};
use omokage_render::{RenderError, linear_to_srgb8, srgb8_to_linear};

/// The bust's material id in a [`HeadMesh`] (after the generic model's four).
pub const BUST_MATERIAL: u8 = 4;
/// Default clothing colour (sRGB): a dark slate blue.
pub const DEFAULT_CLOTH: [u8; 3] = [58, 68, 88];
/// How far below the neck cut the fitted neck's displacement fades out, metres.
pub const FADE_M: f32 = 0.08;
/// Depth of the neckline below the neck cut at the front, metres.
const NECKLINE_DEPTH_M: f32 = 0.028;
/// Half width of the neckline, metres.
const NECKLINE_HALF_WIDTH_M: f32 = 0.075;
/// Bust texture side, texels (a front projection of the bust).
const TEX: usize = 256;

/// A bust attached to a head mesh.
#[derive(Debug, Clone)]
pub struct Bust {
    /// First bust vertex in the mesh (all after it are the bust's).
    pub first_vertex: u32,
    /// Pairs (bust vertex, head vertex) on the seam: the bust's copy takes the head
    /// vertex's position and shares its normal every frame.
    pub seam: Vec<(u32, u32)>,
    /// Per mesh vertex, how much it follows the head's pose (0 on the bust, 1 from the chin
    /// up).
    pub pose_weights: Vec<f32>,
    /// The bust's texture (front projection, sRGB).
    pub texture: Texture,
    /// The clothing colour (sRGB).
    pub cloth: [u8; 3],
    /// Whether the cloth colour came from the photo (the texture below the neck).
    pub cloth_from_photo: bool,
    /// The highest point of the bust's open lower edge within [`HEM_HALF_WIDTH_M`] of the
    /// midline, model units (metres): a frame whose bottom is above it shows no edge (the
    /// edge follows the base mesh's quads, so it is jagged).
    pub hem_y: f32,
}

/// How far either side of the midline [`Bust::hem_y`] looks, metres (inside the cut of the
/// upper arms, which runs down the bust's sides).
pub const HEM_HALF_WIDTH_M: f32 = 0.2;

/// Why a bust could not be attached.
#[derive(Debug, thiserror::Error)]
pub enum BustError {
    /// The generic model's data.
    #[error("the generic bust: {0}")]
    Load(#[from] omokage_generic_model::LoadError),
    /// The head's mesh does not have the generic head's neck cut.
    #[error("the head's mesh does not have the generic neck cut ({0})")]
    Seam(String),
    /// The texture could not be made.
    #[error(transparent)]
    Render(#[from] RenderError),
}

fn dist(a: [f32; 3], b: [f32; 3]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The texel under `uv`, linear light.
fn texel(t: &Texture, uv: [f32; 2]) -> [f32; 3] {
    let p = t.nearest(uv[0], uv[1]);
    [p[0], p[1], p[2]].map(srgb8_to_linear)
}

/// Per-channel median (zero for none).
fn median(v: &[[f32; 3]]) -> [f32; 3] {
    std::array::from_fn(|k| {
        let mut c: Vec<f32> = v.iter().map(|p| p[k]).collect();
        c.sort_by(f32::total_cmp);
        c.get(c.len() / 2).copied().unwrap_or(0.0)
    })
}

/// Appends the bust to `mesh` (a head of the generic topology, `generic` its generic
/// head) with its own vertices, uvs into [`Bust::texture`] and [`BUST_MATERIAL`] triangles.
/// `head_texture` is the head's texture (its neck and cheeks decide the colours).
pub fn attach_bust(
    mesh: &mut HeadMesh,
    head_texture: &Texture,
    generic: &GenericModel,
    chest: Option<[u8; 3]>,
) -> Result<Bust, BustError> {
    let bust = GenericBust::load()?;
    let seam = bust.seam(generic);
    let nh = generic.positions.len();
    if mesh.positions.len() < nh {
        return Err(BustError::Seam(format!(
            "{} vertices, the generic head has {nh}",
            mesh.positions.len()
        )));
    }
    let edge: Vec<(usize, u32)> = seam
        .iter()
        .enumerate()
        .filter_map(|(j, h)| h.map(|h| (j, h)))
        .collect();
    if edge.len() < 10 {
        return Err(BustError::Seam(format!("{} seam vertices", edge.len())));
    }
    // The neck edge's displacement from the generic head (zero for the generic head).
    let moved: Vec<([f32; 3], [f32; 3])> = edge
        .iter()
        .map(|&(_, h)| {
            let (g, p) = (generic.positions[h as usize], mesh.positions[h as usize]);
            (g, [p[0] - g[0], p[1] - g[1], p[2] - g[2]])
        })
        .collect();
    let first = mesh.positions.len() as u32;
    let mut positions = Vec::with_capacity(bust.positions.len());
    for (j, &b) in bust.positions.iter().enumerate() {
        if let Some(h) = seam[j] {
            positions.push(mesh.positions[h as usize]);
            continue;
        }
        // Shepard interpolation of the edge's displacement, fading with the distance.
        let (mut w_sum, mut d) = (0.0f32, [0.0f32; 3]);
        let mut nearest = f32::INFINITY;
        for (g, m) in &moved {
            let r = dist(b, *g);
            nearest = nearest.min(r);
            let w = 1.0 / (r * r + 1e-6);
            w_sum += w;
            for k in 0..3 {
                d[k] += w * m[k];
            }
        }
        let fade = (-(nearest / FADE_M).powi(2)).exp();
        positions.push(std::array::from_fn(|k| b[k] + fade * d[k] / w_sum));
    }
    // A front projection over the bust's box.
    let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
    for p in &positions {
        lo = [lo[0].min(p[0]), lo[1].min(p[1])];
        hi = [hi[0].max(p[0]), hi[1].max(p[1])];
    }
    let span = [(hi[0] - lo[0]).max(1e-6), (hi[1] - lo[1]).max(1e-6)];
    for p in &positions {
        mesh.positions.push(*p);
        mesh.uvs
            .push([(p[0] - lo[0]) / span[0], (hi[1] - p[1]) / span[1]]);
    }
    for t in &bust.triangles {
        mesh.triangles.push(t.map(|j| first + j));
        mesh.materials.push(BUST_MATERIAL);
    }
    let seam_pairs: Vec<(u32, u32)> = edge.iter().map(|&(j, h)| (first + j as u32, h)).collect();

    // Colours: the front of the neck at the cut (what a front photo shows below the chin)
    // against the cheeks.
    let mid_z = edge
        .iter()
        .map(|&(_, h)| generic.positions[h as usize][2])
        .sum::<f32>()
        / edge.len() as f32;
    let neck: Vec<[f32; 3]> = edge
        .iter()
        .filter(|&&(_, h)| generic.positions[h as usize][2] > mid_z)
        .filter_map(|&(_, h)| mesh.uvs.get(h as usize).map(|uv| texel(head_texture, *uv)))
        .collect();
    let cheeks: Vec<[f32; 3]> = ["cheekbone_l", "cheekbone_r", "jaw_l_2", "jaw_r_2"]
        .iter()
        .filter_map(|n| generic.feature_point(n))
        .filter_map(|f| {
            mesh.uvs
                .get(f.vertex as usize)
                .map(|uv| texel(head_texture, *uv))
        })
        .collect();
    let (neck_c, skin_c) = (median(&neck), median(&cheeks));
    let lum = |c: [f32; 3]| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
    let chroma = |c: [f32; 3]| {
        let l = lum(c).max(1e-4);
        [c[0] / l, c[2] / l]
    };
    let not_skin = |c: [f32; 3]| {
        let (cc, cs) = (chroma(c), chroma(skin_c));
        !cheeks.is_empty()
            && ((lum(c) / lum(skin_c).max(1e-4) - 1.0).abs() > 0.45
                || (cc[0] - cs[0]).abs() > 0.25
                || (cc[1] - cs[1]).abs() > 0.25)
    };
    // The neck's bottom in the texture is clothing (a high collar): all the bust is cloth.
    let collar = !neck.is_empty() && not_skin(neck_c);
    let chest_lin = chest
        .map(|c| c.map(srgb8_to_linear))
        .filter(|&c| not_skin(c));
    let (cloth_lin, cloth_from_photo) = match (chest_lin, collar) {
        (Some(c), _) => (c, true),
        (None, true) => (neck_c, true),
        (None, false) => (DEFAULT_CLOTH.map(srgb8_to_linear), false),
    };
    let skin_lin = if neck.is_empty() { skin_c } else { neck_c };
    // The neck's skin as the head's texture shows it just above the cut, column by column
    // (x, linear colour), so the bust's skin continues it.
    let ring = neck_ring(mesh, nh, &edge, head_texture, mid_z);
    // The neck cut's height at the front, where the neckline dips from.
    let cut_y = edge
        .iter()
        .map(|&(j, _)| bust.positions[j][1])
        .fold(f32::NEG_INFINITY, f32::max);
    let mut rgba = vec![0u8; TEX * TEX * 4];
    for ty in 0..TEX {
        let y = hi[1] - (ty as f32 + 0.5) / TEX as f32 * span[1];
        for tx in 0..TEX {
            let x = lo[0] + (tx as f32 + 0.5) / TEX as f32 * span[0];
            let u = (x / NECKLINE_HALF_WIDTH_M).abs();
            let line = cut_y - NECKLINE_DEPTH_M * (1.0 - u * u).max(0.0) - 0.004;
            // skin above the neckline (soft over 3 mm), cloth below
            let s = if collar {
                0.0
            } else {
                ((y - line) / 0.003 + 0.5).clamp(0.0, 1.0)
            };
            let skin = along(&ring, x).unwrap_or(skin_lin);
            let c: [f32; 3] = std::array::from_fn(|k| s * skin[k] + (1.0 - s) * cloth_lin[k]);
            let p = &mut rgba[(ty * TEX + tx) * 4..(ty * TEX + tx) * 4 + 4];
            for k in 0..3 {
                p[k] = linear_to_srgb8(c[k]);
            }
            p[3] = 255;
        }
    }
    // Pose weights: 0 at the neck cut, 1 at the chin, smooth between; the bust still.
    let chin_y = generic
        .feature_point("chin")
        .map(|f| generic.positions[f.vertex as usize][1])
        .unwrap_or(cut_y + 0.08);
    let weights = (0..mesh.positions.len())
        .map(|i| {
            if i >= first as usize {
                return 0.0;
            }
            // judged on the generic head's heights (the eyes' extra vertices sit above)
            let y = generic
                .positions
                .get(i)
                .map_or(mesh.positions[i][1], |p| p[1]);
            let t = ((y - cut_y) / (chin_y - cut_y).max(1e-3)).clamp(0.0, 1.0);
            t * t * (3.0 - 2.0 * t)
        })
        .collect();
    let hem_y = hem(&bust.triangles, &positions, &seam);
    Ok(Bust {
        hem_y,
        first_vertex: first,
        seam: seam_pairs,
        pose_weights: weights,
        texture: Texture::new(TEX as u32, TEX as u32, rgba)?,
        cloth: cloth_lin.map(linear_to_srgb8),
        cloth_from_photo,
    })
}

/// [`Bust::hem_y`] of a bust's triangles over `positions` (bust vertices; `seam` marks the
/// neck's, which are not the hem).
fn hem(triangles: &[[u32; 3]], positions: &[[f32; 3]], seam: &[Option<u32>]) -> f32 {
    // An open edge belongs to one triangle only.
    let mut edges: std::collections::HashMap<(u32, u32), u32> = std::collections::HashMap::new();
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *edges.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    let low = positions.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min);
    edges
        .iter()
        .filter(|&(_, &n)| n == 1)
        .flat_map(|(&(a, b), _)| [a, b])
        .filter(|&v| seam.get(v as usize).is_some_and(|s| s.is_none()))
        .filter_map(|v| positions.get(v as usize))
        .filter(|p| p[0].abs() < HEM_HALF_WIDTH_M)
        .map(|p| p[1])
        .fold(low, f32::max)
}

/// The head's texture one ring above the front of the neck cut: for each seam vertex in
/// front of `mid_z` (z, metres), its x (metres) and the mean texel (linear light) of its
/// head neighbours above it (the cut's own texels lie on the texture island's edge),
/// sorted by x.
fn neck_ring(
    mesh: &HeadMesh,
    head_vertices: usize,
    edge: &[(usize, u32)],
    texture: &Texture,
    mid_z: f32,
) -> Vec<(f32, [f32; 3])> {
    let on_cut: std::collections::HashSet<u32> = edge.iter().map(|&(_, h)| h).collect();
    let mut above: std::collections::HashMap<u32, Vec<u32>> = std::collections::HashMap::new();
    for t in &mesh.triangles {
        if t.iter().any(|&v| v as usize >= head_vertices) {
            continue;
        }
        for &a in t.iter().filter(|a| on_cut.contains(a)) {
            for &b in t {
                if !on_cut.contains(&b)
                    && mesh.positions[b as usize][1] > mesh.positions[a as usize][1]
                {
                    above.entry(a).or_default().push(b);
                }
            }
        }
    }
    let mut ring: Vec<(f32, [f32; 3])> = edge
        .iter()
        .filter(|&&(_, h)| mesh.positions[h as usize][2] > mid_z)
        .filter_map(|&(_, h)| {
            let up = above.get(&h)?;
            let mut sum = [0.0f32; 3];
            for &b in up {
                let c = texel(texture, *mesh.uvs.get(b as usize)?);
                for k in 0..3 {
                    sum[k] += c[k] / up.len() as f32;
                }
            }
            Some((mesh.positions[h as usize][0], sum))
        })
        .collect();
    ring.sort_by(|a, b| a.0.total_cmp(&b.0));
    ring
}

/// The ring's colour at `x` (metres), linear between its two neighbours, the end's beyond
/// the ends; `None` for an empty ring.
fn along(ring: &[(f32, [f32; 3])], x: f32) -> Option<[f32; 3]> {
    let (first, last) = (ring.first()?, ring.last()?);
    if x <= first.0 {
        return Some(first.1);
    }
    if x >= last.0 {
        return Some(last.1);
    }
    let i = ring.partition_point(|p| p.0 <= x);
    let (a, b) = (ring[i - 1], ring[i]);
    let t = ((x - a.0) / (b.0 - a.0).max(1e-9)).clamp(0.0, 1.0);
    Some(std::array::from_fn(|k| a.1[k] + t * (b.1[k] - a.1[k])))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn generic_mesh(g: &GenericModel) -> (HeadMesh, Texture) {
        (
            HeadMesh::generic(g),
            omokage_person::generic_texture(g).unwrap(),
        )
    }

    #[test]
    fn the_clothing_colour_is_the_photos_below_the_chin_when_it_shows_clothing() {
        let g = GenericModel::load().unwrap();
        let (mut mesh, texture) = generic_mesh(&g);
        let plain = attach_bust(&mut mesh, &texture, &g, None).unwrap();
        assert!(!plain.cloth_from_photo);
        assert_eq!(plain.cloth, DEFAULT_CLOTH);
        let n = g.positions.len();
        assert_eq!(
            mesh.positions.len(),
            n + GenericBust::load().unwrap().positions.len()
        );
        // The seam copies sit on the head's vertices.
        for &(b, h) in &plain.seam {
            assert_eq!(mesh.positions[b as usize], mesh.positions[h as usize]);
        }
        // Paint the texture red around the neck's lowest ring: a red top.
        let (mut mesh, _) = generic_mesh(&g);
        let (w, h) = (texture.width() as usize, texture.height() as usize);
        let mut rgba = texture.rgba().to_vec();
        for &(_, v) in &plain.seam {
            let uv = g.uvs[v as usize];
            let (x, y) = ((uv[0] * w as f32) as i64, (uv[1] * h as f32) as i64);
            for dy in -3..=3 {
                for dx in -3..=3 {
                    let (px, py) = (
                        (x + dx).clamp(0, w as i64 - 1),
                        (y + dy).clamp(0, h as i64 - 1),
                    );
                    let i = (py as usize * w + px as usize) * 4;
                    rgba[i..i + 3].copy_from_slice(&[200, 30, 30]);
                }
            }
        }
        let red = Texture::new(w as u32, h as u32, rgba).unwrap();
        let dressed = attach_bust(&mut mesh, &red, &g, None).unwrap();
        assert!(dressed.cloth_from_photo);
        let [r, gr, b] = dressed.cloth;
        assert!(r > 180 && gr < 60 && b < 60, "cloth {:?}", dressed.cloth);
    }

    #[test]
    fn the_bust_skin_continues_the_necks_texture_above_the_cut() {
        // The texture's texels on the cut itself lie on the texture island's edge (often
        // the fill, not the photo): the bust's skin takes the neck's colour above them.
        let g = GenericModel::load().unwrap();
        let (mut mesh, texture) = generic_mesh(&g);
        let plain = attach_bust(&mut mesh, &texture, &g, None).unwrap();
        let (w, h) = (texture.width() as usize, texture.height() as usize);
        let above = [150u8, 100, 80];
        // a lighter skin (not so light that it reads as a collar)
        let on_cut = [170u8, 115, 92];
        let mut rgba = texture.rgba().to_vec();
        for px in rgba.chunks_exact_mut(4) {
            px[..3].copy_from_slice(&above);
        }
        for &(_, v) in &plain.seam {
            let uv = g.uvs[v as usize];
            let (x, y) = ((uv[0] * w as f32) as usize, (uv[1] * h as f32) as usize);
            let i = (y.min(h - 1) * w + x.min(w - 1)) * 4;
            rgba[i..i + 3].copy_from_slice(&on_cut);
        }
        let painted = Texture::new(w as u32, h as u32, rgba).unwrap();
        let (mut mesh, _) = generic_mesh(&g);
        let bust = attach_bust(&mut mesh, &painted, &g, None).unwrap();
        assert!(!bust.cloth_from_photo);
        // the bust's texel 1 cm below the front of the cut, on the midline (skin: above
        // the neckline, which dips 2.8 cm there)
        let first = bust.first_vertex as usize;
        let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for p in &mesh.positions[first..] {
            lo = [lo[0].min(p[0]), lo[1].min(p[1])];
            hi = [hi[0].max(p[0]), hi[1].max(p[1])];
        }
        let cut_y = bust
            .seam
            .iter()
            .map(|&(b, _)| mesh.positions[b as usize][1])
            .fold(f32::NEG_INFINITY, f32::max);
        let tx = ((0.0 - lo[0]) / (hi[0] - lo[0]) * TEX as f32) as u32;
        let ty = ((hi[1] - (cut_y - 0.01)) / (hi[1] - lo[1]) * TEX as f32) as u32;
        let got = bust.texture.nearest(
            (tx as f32 + 0.5) / TEX as f32,
            (ty as f32 + 0.5) / TEX as f32,
        );
        for k in 0..3 {
            assert!(
                got[k].abs_diff(above[k]) <= 3,
                "the bust's skin {got:?}, the neck above the cut {above:?}, on the cut {on_cut:?}"
            );
        }
    }

    #[test]
    fn a_person_whose_neck_moved_carries_the_bust_with_it_near_the_seam_only() {
        let g = GenericModel::load().unwrap();
        let (mut mesh, texture) = generic_mesh(&g);
        // A neck 1 cm further forward.
        let bust = GenericBust::load().unwrap();
        for h in bust.seam(&g).into_iter().flatten() {
            mesh.positions[h as usize][2] += 0.01;
        }
        let first = mesh.positions.len();
        let b = attach_bust(&mut mesh, &texture, &g, None).unwrap();
        let seam: Vec<[f32; 3]> = b
            .seam
            .iter()
            .map(|&(_, h)| g.positions[h as usize])
            .collect();
        let mut far = 0;
        for (j, p) in bust.positions.iter().enumerate() {
            let q = mesh.positions[first + j];
            let dz = q[2] - p[2];
            assert!((-1e-4..=0.0101).contains(&dz), "bust vertex {j} moved {dz}");
            // two fade lengths from the neck the shoulders are where they were
            let near = seam
                .iter()
                .map(|s| dist(*s, *p))
                .fold(f32::INFINITY, f32::min);
            if near > 2.0 * FADE_M {
                far += 1;
                assert!(
                    dz.abs() < 2e-4,
                    "vertex {j}, {near} m from the neck, moved {dz}"
                );
            }
        }
        assert!(far > 100, "{far} vertices far from the neck");
        assert!(
            b.seam
                .iter()
                .all(|&(s, h)| mesh.positions[s as usize] == mesh.positions[h as usize])
        );
    }
}
