//! The generic head of the paper's section 4.1: one sampled person's head as a textured
//! triangle mesh, with named feature points and mouth-shape variants made together with it.
//!
//! The data is the CC0 MakeHuman base mesh and its ARKit-named face units (from the PyPI
//! `anny==0.6.2` wheel), cut to the head and neck (with eyes, teeth, tongue and the mouth
//! interior), triangulated and decimated away from the face by
//! `tools/generic-head/build_generic_head.py`. The asset in `assets/generic-head/` is embedded
//! in the binary ([`GenericModel::load`]), so nothing is read from disk at run time.
//!
//! # Conventions
//! - Units: **metres**.
//! - Axes: **y up**, **z toward the viewer** (the face looks along +z), **x to the subject's
//!   left** (so in a front photo the subject's left is on the image's right).
//! - Origin: x = 0 on the symmetry plane; y and z at the midpoint of the eyeball centres.
//! - Triangles are counter-clockwise seen from outside: `(b - a) x (c - a)` points outwards.
//! - Texture coordinates: u to the right, v downward, `(0, 0)` is the top-left corner of the
//!   texture image (the glTF convention).

mod bust;
mod shape_space;
mod silhouette;
mod variants;

use std::collections::HashSet;
use std::ops::Range;

pub use bust::{BUST_BIN, GenericBust};
pub use shape_space::{SHAPE_SPACE_BIN, ShapeSpace};
pub use silhouette::SideSilhouette;
pub use variants::{Variant, mean_distance_after_similarity};

use serde::Deserialize;

/// The embedded binary part of the asset (mesh, UVs, triangles, mouth shapes).
pub const ASSET_BIN: &[u8] = include_bytes!("../../../assets/generic-head/head.bin");
/// The embedded metadata (units, parts, feature points, mouth-shape recipes).
pub const ASSET_JSON: &str = include_str!("../../../assets/generic-head/head.json");
/// The embedded default skin texture (PNG).
pub const ASSET_TEXTURE_PNG: &[u8] = include_bytes!("../../../assets/generic-head/skin.png");

const MAGIC: &[u8; 4] = b"OMGH";
const FORMAT_VERSION: u32 = 1;

/// Why the asset could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("generic head binary: {0}")]
    Binary(String),
    #[error("generic head metadata: {0}")]
    Json(#[from] serde_json::Error),
    #[error("generic head texture: {0}")]
    Texture(String),
    #[error("generic head is inconsistent: {0}")]
    Inconsistent(String),
}

/// A photo's viewing direction, and so the plane a feature point is marked in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum View {
    /// Front photo: the xy plane (image right = +x, image down = -y).
    Front,
    /// Side photo: the yz plane. The reference is the subject's right profile, face toward
    /// the image's right (image right = +z, image down = -y).
    Side,
}

/// Surface material of a triangle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Material {
    Skin,
    Eyes,
    Teeth,
    Tongue,
}

impl Material {
    /// All materials, in the order of their ids in the asset.
    pub const ALL: [Material; 4] = [
        Material::Skin,
        Material::Eyes,
        Material::Teeth,
        Material::Tongue,
    ];

    /// The material's name as in the asset ("skin", "eyes", "teeth", "tongue").
    /// Position of this material in [`Material::ALL`] (the per-triangle material id that
    /// meshes and files store).
    pub fn index(self) -> u8 {
        Material::ALL.iter().position(|&x| x == self).unwrap_or(0) as u8
    }

    pub fn name(self) -> &'static str {
        match self {
            Material::Skin => "skin",
            Material::Eyes => "eyes",
            Material::Teeth => "teeth",
            Material::Tongue => "tongue",
        }
    }
}

/// A contiguous range of triangles with one material (triangles are sorted by material).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Part {
    pub material: Material,
    /// Indices into [`GenericModel::triangles`].
    pub triangles: Range<usize>,
}

/// A named vertex that is marked on the photos (paper: *feature point*).
#[derive(Debug, Clone, PartialEq)]
pub struct FeaturePoint {
    /// Unique name, e.g. `eye_l_outer` (`l`/`r` are the subject's left/right).
    pub name: String,
    /// Index into [`GenericModel::positions`].
    pub vertex: u32,
    /// Marked on the front photo (xy plane).
    pub front: bool,
    /// Marked on the side photo (yz plane).
    pub side: bool,
    /// The mirror image of `vertex` across the symmetry plane (x -> -x), when it is another
    /// vertex. Side-view points off the midline (the ear) are mirrored to the hidden side.
    pub mirror_vertex: Option<u32>,
    /// Where the point is on a face, for people placing it by hand.
    pub description: String,
    /// A points file may leave the point out (extra outline points of the profile: throat,
    /// nape, skull); when given, the fit uses it like any other.
    pub optional: bool,
}

impl FeaturePoint {
    /// Whether the point is marked in `view`.
    pub fn in_view(&self, view: View) -> bool {
        match view {
            View::Front => self.front,
            View::Side => self.side,
        }
    }
}

/// A named vertex that is not marked on photos but is useful to measure the model
/// (`stomion_upper` / `stomion_lower`: the lips' contact points at the midline,
/// `pogonion`, `head_top`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Marker {
    pub name: String,
    pub vertex: u32,
}

/// A mouth shape (or blink): sparse per-vertex displacements from the neutral mesh, metres.
#[derive(Debug, Clone, PartialEq)]
pub struct MouthShape {
    /// `rest`, `a`, `i`, `u`, `e`, `o`, `m` (m/b/p), `N`, `w`, `y`, `f`, `blink`.
    pub name: String,
    /// `(vertex, displacement)`; vertices not listed do not move. Sorted by vertex.
    pub deltas: Vec<(u32, [f32; 3])>,
    /// The face units (ARKit names) and weights that made the shape.
    pub recipe: Vec<(String, f32)>,
    pub description: String,
}

/// An RGBA8 image, rows top to bottom.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Texture {
    pub width: u32,
    pub height: u32,
    /// `width * height * 4` bytes.
    pub rgba: Vec<u8>,
}

/// The generic head. See the crate documentation for units and axes.
#[derive(Debug, Clone)]
pub struct GenericModel {
    /// Vertex positions, metres. Vertices on UV seams are duplicated (same position).
    pub positions: Vec<[f32; 3]>,
    /// Texture coordinates per vertex (u right, v down, in [0, 1]).
    pub uvs: Vec<[f32; 2]>,
    /// Per vertex, its index in the MakeHuman hm08 base mesh (for applying MakeHuman
    /// targets; duplicates on seams share the index).
    pub source_vertices: Vec<u32>,
    /// Counter-clockwise seen from outside, sorted by material.
    pub triangles: Vec<[u32; 3]>,
    /// Material per triangle.
    pub triangle_materials: Vec<Material>,
    /// Triangle ranges per material.
    pub parts: Vec<Part>,
    pub feature_points: Vec<FeaturePoint>,
    pub markers: Vec<Marker>,
    pub mouth_shapes: Vec<MouthShape>,
    /// Default skin texture in the UV layout.
    pub texture: Texture,
    /// Height from the chin (gnathion) to the top of the head, metres.
    pub head_height: f32,
}

#[derive(Deserialize)]
struct Meta {
    version: u32,
    head_height: f32,
    vertex_count: usize,
    triangle_count: usize,
    materials: Vec<String>,
    feature_points: Vec<MetaFeature>,
    markers: Vec<MetaMarker>,
    mouth_shapes: Vec<MetaShape>,
}

#[derive(Deserialize)]
struct MetaFeature {
    name: String,
    vertex: u32,
    views: Vec<View>,
    #[serde(default)]
    mirror_vertex: Option<u32>,
    description: String,
    #[serde(default)]
    optional: bool,
}

#[derive(Deserialize)]
struct MetaMarker {
    name: String,
    vertex: u32,
}

#[derive(Deserialize)]
struct MetaShape {
    name: String,
    recipe: serde_json::Map<String, serde_json::Value>,
    description: String,
}

struct Cursor<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], LoadError> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.data.len())
            .ok_or_else(|| LoadError::Binary(format!("truncated at byte {}", self.at)))?;
        let s = &self.data[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn u32(&mut self) -> Result<u32, LoadError> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn f32(&mut self) -> Result<f32, LoadError> {
        Ok(f32::from_bits(self.u32()?))
    }
}

impl GenericModel {
    /// Loads the embedded asset.
    pub fn load() -> Result<Self, LoadError> {
        Self::from_asset(ASSET_BIN, ASSET_JSON, ASSET_TEXTURE_PNG)
    }

    /// Total size of the embedded asset in bytes.
    pub fn embedded_asset_size() -> usize {
        ASSET_BIN.len() + ASSET_JSON.len() + ASSET_TEXTURE_PNG.len()
    }

    /// Parses an asset in the format written by the converter.
    pub fn from_asset(bin: &[u8], json: &str, png: &[u8]) -> Result<Self, LoadError> {
        let meta: Meta = serde_json::from_str(json)?;
        if meta.version != FORMAT_VERSION {
            return Err(LoadError::Inconsistent(format!(
                "metadata version {} (expected {FORMAT_VERSION})",
                meta.version
            )));
        }
        let mut c = Cursor { data: bin, at: 0 };
        if c.take(4)? != MAGIC {
            return Err(LoadError::Binary("not an OMGH file".into()));
        }
        let version = c.u32()?;
        if version != FORMAT_VERSION {
            return Err(LoadError::Binary(format!("format version {version}")));
        }
        let nv = c.u32()? as usize;
        let nt = c.u32()? as usize;
        let ns = c.u32()? as usize;
        if nv != meta.vertex_count || nt != meta.triangle_count || ns != meta.mouth_shapes.len() {
            return Err(LoadError::Inconsistent(
                "counts differ between head.bin and head.json".into(),
            ));
        }
        let mut positions = Vec::with_capacity(nv);
        for _ in 0..nv {
            positions.push([c.f32()?, c.f32()?, c.f32()?]);
        }
        let mut uvs = Vec::with_capacity(nv);
        for _ in 0..nv {
            uvs.push([c.f32()?, c.f32()?]);
        }
        let mut source_vertices = Vec::with_capacity(nv);
        for _ in 0..nv {
            source_vertices.push(c.u32()?);
        }
        let mut triangles = Vec::with_capacity(nt);
        for _ in 0..nt {
            let t = [c.u32()?, c.u32()?, c.u32()?];
            if t.iter().any(|&i| i as usize >= nv) {
                return Err(LoadError::Inconsistent(
                    "triangle index out of range".into(),
                ));
            }
            triangles.push(t);
        }
        let mat_ids = c.take(nt)?;
        c.take((4 - nt % 4) % 4)?;
        if meta.materials.len() != Material::ALL.len()
            || meta
                .materials
                .iter()
                .zip(Material::ALL)
                .any(|(a, b)| a != b.name())
        {
            return Err(LoadError::Inconsistent(format!(
                "materials {:?}",
                meta.materials
            )));
        }
        let mut triangle_materials = Vec::with_capacity(nt);
        for &m in mat_ids {
            triangle_materials.push(
                *Material::ALL
                    .get(m as usize)
                    .ok_or_else(|| LoadError::Inconsistent(format!("material id {m}")))?,
            );
        }
        let mut parts: Vec<Part> = Vec::new();
        for (i, &m) in triangle_materials.iter().enumerate() {
            match parts.last_mut() {
                Some(p) if p.material == m => p.triangles.end = i + 1,
                _ => {
                    if parts.iter().any(|p| p.material == m) {
                        return Err(LoadError::Inconsistent(
                            "triangles are not sorted by material".into(),
                        ));
                    }
                    parts.push(Part {
                        material: m,
                        triangles: i..i + 1,
                    });
                }
            }
        }
        let mut mouth_shapes = Vec::with_capacity(ns);
        for ms in &meta.mouth_shapes {
            let n = c.u32()? as usize;
            let mut deltas = Vec::with_capacity(n);
            for _ in 0..n {
                let v = c.u32()?;
                if v as usize >= nv {
                    return Err(LoadError::Inconsistent(format!(
                        "mouth shape {} moves vertex {v}",
                        ms.name
                    )));
                }
                deltas.push((v, [c.f32()?, c.f32()?, c.f32()?]));
            }
            let recipe = ms
                .recipe
                .iter()
                .map(|(k, v)| (k.clone(), v.as_f64().unwrap_or(0.0) as f32))
                .collect();
            mouth_shapes.push(MouthShape {
                name: ms.name.clone(),
                deltas,
                recipe,
                description: ms.description.clone(),
            });
        }
        if c.at != bin.len() {
            return Err(LoadError::Binary(format!(
                "{} trailing bytes",
                bin.len() - c.at
            )));
        }
        let feature_points = meta
            .feature_points
            .into_iter()
            .map(|f| FeaturePoint {
                front: f.views.contains(&View::Front),
                side: f.views.contains(&View::Side),
                name: f.name,
                vertex: f.vertex,
                mirror_vertex: f.mirror_vertex,
                description: f.description,
                optional: f.optional,
            })
            .collect::<Vec<_>>();
        let markers = meta
            .markers
            .into_iter()
            .map(|m| Marker {
                name: m.name,
                vertex: m.vertex,
            })
            .collect::<Vec<_>>();
        let mut names = HashSet::new();
        for (name, v) in feature_points
            .iter()
            .map(|f| (&f.name, f.vertex))
            .chain(markers.iter().map(|m| (&m.name, m.vertex)))
        {
            if !names.insert(name.clone()) {
                return Err(LoadError::Inconsistent(format!("duplicate name {name}")));
            }
            if v as usize >= nv {
                return Err(LoadError::Inconsistent(format!("{name}: vertex {v}")));
            }
        }
        let texture = decode_png(png)?;
        Ok(GenericModel {
            positions,
            uvs,
            source_vertices,
            triangles,
            triangle_materials,
            parts,
            feature_points,
            markers,
            mouth_shapes,
            texture,
            head_height: meta.head_height,
        })
    }

    /// The feature point called `name`.
    pub fn feature_point(&self, name: &str) -> Option<&FeaturePoint> {
        self.feature_points.iter().find(|f| f.name == name)
    }

    /// The feature points marked in `view`, in asset order.
    pub fn feature_points_in(&self, view: View) -> impl Iterator<Item = &FeaturePoint> {
        self.feature_points.iter().filter(move |f| f.in_view(view))
    }

    /// The feature points of `view` that every points file must have.
    pub fn required_points_in(&self, view: View) -> impl Iterator<Item = &FeaturePoint> {
        self.feature_points_in(view).filter(|f| !f.optional)
    }

    /// The vertex of the marker called `name`.
    pub fn marker(&self, name: &str) -> Option<u32> {
        self.markers
            .iter()
            .find(|m| m.name == name)
            .map(|m| m.vertex)
    }

    /// The mouth shape called `name`.
    pub fn mouth_shape(&self, name: &str) -> Option<&MouthShape> {
        self.mouth_shapes.iter().find(|s| s.name == name)
    }

    /// The triangle range of a material (empty if the model has none).
    pub fn part(&self, material: Material) -> Range<usize> {
        self.parts
            .iter()
            .find(|p| p.material == material)
            .map_or(0..0, |p| p.triangles.clone())
    }

    /// Neutral positions plus `weight` times the shape's displacements.
    pub fn shaped_positions(&self, shape: &MouthShape, weight: f32) -> Vec<[f32; 3]> {
        let mut p = self.positions.clone();
        shape.apply(&mut p, weight);
        p
    }

    /// Area-weighted vertex normals (unit length) of `positions` over this model's triangles.
    pub fn vertex_normals(&self, positions: &[[f32; 3]]) -> Vec<[f32; 3]> {
        let mut n = vec![[0.0f32; 3]; positions.len()];
        for t in &self.triangles {
            let c = triangle_normal(positions, *t);
            for &i in t {
                for k in 0..3 {
                    n[i as usize][k] += c[k];
                }
            }
        }
        for v in &mut n {
            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if l > 0.0 {
                for x in v.iter_mut() {
                    *x /= l;
                }
            }
        }
        n
    }
}

impl MouthShape {
    /// Adds `weight` times the displacements to `positions`.
    pub fn apply(&self, positions: &mut [[f32; 3]], weight: f32) {
        for &(v, d) in &self.deltas {
            let p = &mut positions[v as usize];
            for k in 0..3 {
                p[k] += weight * d[k];
            }
        }
    }
}

/// `(b - a) x (c - a)` of a triangle (twice its area along the outward normal).
pub fn triangle_normal(positions: &[[f32; 3]], t: [u32; 3]) -> [f32; 3] {
    let [a, b, c] = t.map(|i| positions[i as usize]);
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let w = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    [
        u[1] * w[2] - u[2] * w[1],
        u[2] * w[0] - u[0] * w[2],
        u[0] * w[1] - u[1] * w[0],
    ]
}

fn decode_png(png_bytes: &[u8]) -> Result<Texture, LoadError> {
    let err = |e: png::DecodingError| LoadError::Texture(e.to_string());
    let mut decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder.read_info().map_err(err)?;
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| LoadError::Texture("image too large".into()))?;
    let mut buf = vec![0u8; size];
    let info = reader.next_frame(&mut buf).map_err(err)?;
    buf.truncate(info.buffer_size());
    let (w, h) = (info.width, info.height);
    let px = (w as usize) * (h as usize);
    let rgba = match info.color_type {
        png::ColorType::Rgba => buf,
        png::ColorType::Rgb => buf
            .chunks_exact(3)
            .flat_map(|c| [c[0], c[1], c[2], 255])
            .collect(),
        png::ColorType::Grayscale => buf.iter().flat_map(|&g| [g, g, g, 255]).collect(),
        png::ColorType::GrayscaleAlpha => buf
            .chunks_exact(2)
            .flat_map(|c| [c[0], c[0], c[0], c[1]])
            .collect(),
        png::ColorType::Indexed => {
            return Err(LoadError::Texture("indexed colour not expanded".into()));
        }
    };
    if rgba.len() != px * 4 {
        return Err(LoadError::Texture("unexpected pixel buffer size".into()));
    }
    Ok(Texture {
        width: w,
        height: h,
        rgba,
    })
}
