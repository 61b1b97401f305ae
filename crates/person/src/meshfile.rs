//! The fitted mesh with its mouth shapes: `mesh.bin`.
//!
//! Layout (little endian, every field 4-byte aligned):
//!
//! ```text
//! "OMPM"            magic
//! u32 version       (1)
//! u32 V, u32 T, u32 S   vertices, triangles, mouth shapes
//! V x 3 f32         positions, metres (y up, z toward the viewer, x to the subject's left)
//! V x 2 f32         texture coordinates (u right, v down)
//! T x 3 u32         triangles, counter-clockwise seen from outside
//! T x u8            material per triangle (0 skin, 1 eyes, 2 teeth, 3 tongue), zero-padded to 4
//! S x shape:        u32 name length L, L bytes UTF-8 name zero-padded to 4,
//!                   u32 N, N x (u32 vertex, 3 f32 displacement in metres), vertices ascending
//! u64               FNV-1a 64 hash of every byte before it
//! ```

use std::path::Path;

use omokage_files::Limit;

use crate::PersonError;

const MAGIC: &[u8; 4] = b"OMPM";
/// Version of the `mesh.bin` layout.
pub const MESH_VERSION: u32 = 1;
/// Upper bounds that keep a corrupt header from allocating wildly.
const MAX_VERTICES: u32 = 1 << 22;
const MAX_TRIANGLES: u32 = 1 << 23;
const MAX_SHAPES: u32 = 1024;
/// Largest accepted coordinate or displacement, metres: a head is well inside 10 m.
const MAX_COORDINATE_M: f32 = 10.0;
/// Largest accepted texture coordinate magnitude.
const MAX_UV: f32 = 16.0;

/// A mouth shape (or blink): sparse displacements from the neutral mesh, metres.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    pub name: String,
    pub deltas: Vec<(u32, [f32; 3])>,
}

/// The person's mesh: the generic topology with fitted positions, and the fitted mouth
/// shapes.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadMesh {
    pub positions: Vec<[f32; 3]>,
    pub uvs: Vec<[f32; 2]>,
    pub triangles: Vec<[u32; 3]>,
    /// Per triangle: 0 skin, 1 eyes, 2 teeth, 3 tongue.
    pub materials: Vec<u8>,
    pub shapes: Vec<Shape>,
}

impl HeadMesh {
    /// The generic head as a head mesh: its positions, uvs, triangles, materials and mouth
    /// shapes.
    pub fn generic(model: &omokage_generic_model::GenericModel) -> HeadMesh {
        HeadMesh {
            positions: model.positions.clone(),
            uvs: model.uvs.clone(),
            triangles: model.triangles.clone(),
            materials: model.triangle_materials.iter().map(|m| m.index()).collect(),
            shapes: model
                .mouth_shapes
                .iter()
                .map(|s| Shape {
                    name: s.name.clone(),
                    deltas: s.deltas.clone(),
                })
                .collect(),
        }
    }

    /// The shape called `name`.
    pub fn shape(&self, name: &str) -> Option<&Shape> {
        self.shapes.iter().find(|s| s.name == name)
    }

    /// Neutral positions plus `weight` times the shape's displacements.
    pub fn shaped(&self, shape: Option<&Shape>, weight: f32) -> Vec<[f32; 3]> {
        let mut p = self.positions.clone();
        if let Some(s) = shape {
            for &(v, d) in &s.deltas {
                if let Some(q) = p.get_mut(v as usize) {
                    for k in 0..3 {
                        q[k] += weight * d[k];
                    }
                }
            }
        }
        p
    }

    /// Checks indices, lengths, finiteness and shape names.
    pub fn validate(&self) -> Result<(), String> {
        let nv = self.positions.len();
        if nv < 3 || self.triangles.is_empty() {
            return Err(format!(
                "{nv} vertices and {} triangles: a head needs at least one triangle",
                self.triangles.len()
            ));
        }
        if self.uvs.len() != nv {
            return Err(format!("{} uvs for {nv} vertices", self.uvs.len()));
        }
        if self.materials.len() != self.triangles.len() {
            return Err("one material per triangle expected".into());
        }
        if let Some(m) = self.materials.iter().find(|&&m| m > 3) {
            return Err(format!("unknown material id {m}"));
        }
        if let Some(t) = self
            .triangles
            .iter()
            .find(|t| t.iter().any(|&i| i as usize >= nv))
        {
            return Err(format!("triangle {t:?} refers to a missing vertex"));
        }
        if let Some(i) = self.positions.iter().position(|p| {
            p.iter()
                .any(|x| !x.is_finite() || x.abs() > MAX_COORDINATE_M)
        }) {
            return Err(format!(
                "vertex {i} is at {:?} m (finite coordinates within {MAX_COORDINATE_M} m are expected)",
                self.positions[i]
            ));
        }
        if let Some(i) = self
            .uvs
            .iter()
            .position(|p| p.iter().any(|x| !x.is_finite() || x.abs() > MAX_UV))
        {
            return Err(format!(
                "vertex {i} has the texture coordinates {:?}",
                self.uvs[i]
            ));
        }
        let mut names = std::collections::HashSet::new();
        for s in &self.shapes {
            if s.name.is_empty() || !names.insert(&s.name) {
                return Err(format!("empty or duplicate shape name {:?}", s.name));
            }
            let mut last = None;
            for &(v, d) in &s.deltas {
                if v as usize >= nv || last.is_some_and(|l| l >= v) {
                    return Err(format!("shape {}: bad vertex {v}", s.name));
                }
                if d.iter()
                    .any(|x| !x.is_finite() || x.abs() > MAX_COORDINATE_M)
                {
                    return Err(format!("shape {}: vertex {v} moves by {d:?} m", s.name));
                }
                last = Some(v);
            }
        }
        Ok(())
    }

    /// The `mesh.bin` bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::new();
        b.extend_from_slice(MAGIC);
        let u = |b: &mut Vec<u8>, x: u32| b.extend_from_slice(&x.to_le_bytes());
        let f = |b: &mut Vec<u8>, x: f32| b.extend_from_slice(&x.to_le_bytes());
        u(&mut b, MESH_VERSION);
        u(&mut b, self.positions.len() as u32);
        u(&mut b, self.triangles.len() as u32);
        u(&mut b, self.shapes.len() as u32);
        for p in &self.positions {
            p.iter().for_each(|&x| f(&mut b, x));
        }
        for t in &self.uvs {
            t.iter().for_each(|&x| f(&mut b, x));
        }
        for t in &self.triangles {
            t.iter().for_each(|&x| u(&mut b, x));
        }
        b.extend_from_slice(&self.materials);
        b.resize(b.len().next_multiple_of(4), 0);
        for s in &self.shapes {
            u(&mut b, s.name.len() as u32);
            b.extend_from_slice(s.name.as_bytes());
            b.resize(b.len().next_multiple_of(4), 0);
            u(&mut b, s.deltas.len() as u32);
            for &(v, d) in &s.deltas {
                u(&mut b, v);
                d.iter().for_each(|&x| f(&mut b, x));
            }
        }
        let h = fnv1a(&b);
        b.extend_from_slice(&h.to_le_bytes());
        b
    }

    /// Parses and validates `mesh.bin` bytes.
    pub fn from_bytes(bytes: &[u8]) -> Result<HeadMesh, String> {
        if bytes.len() < 28 {
            return Err(format!("too short ({} bytes)", bytes.len()));
        }
        if &bytes[..4] != MAGIC {
            return Err("not an omokage mesh file (bad magic)".into());
        }
        let (body, tail) = bytes.split_at(bytes.len() - 8);
        let mut c = Reader { b: body, at: 4 };
        let version = c.u32()?;
        if version != MESH_VERSION {
            return Err(format!(
                "mesh format version {version}, this build reads {MESH_VERSION}"
            ));
        }
        let stored = u64::from_le_bytes(tail.try_into().expect("8 bytes"));
        if stored != fnv1a(body) {
            return Err("checksum mismatch (the file is corrupt or truncated)".into());
        }
        let (nv, nt, ns) = (c.u32()?, c.u32()?, c.u32()?);
        if nv > MAX_VERTICES || nt > MAX_TRIANGLES || ns > MAX_SHAPES {
            return Err(format!("implausible counts {nv} / {nt} / {ns}"));
        }
        let (nv, nt) = (nv as usize, nt as usize);
        let need = nv * 20 + nt * 13;
        if body.len() < 20 + need {
            return Err(format!(
                "truncated: {nv} vertices and {nt} triangles need at least {} bytes, the file has {}",
                28 + need,
                bytes.len()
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
        let mut triangles = Vec::with_capacity(nt);
        for _ in 0..nt {
            triangles.push([c.u32()?, c.u32()?, c.u32()?]);
        }
        let materials = c.take(nt)?.to_vec();
        c.take((4 - nt % 4) % 4)?;
        let mut shapes = Vec::new();
        for _ in 0..ns {
            let l = c.u32()? as usize;
            if l > 256 {
                return Err("shape name too long".into());
            }
            let name = std::str::from_utf8(c.take(l)?)
                .map_err(|_| "shape name is not UTF-8".to_string())?
                .to_string();
            c.take((4 - l % 4) % 4)?;
            let n = c.u32()? as usize;
            if n > nv {
                return Err(format!("shape {name}: {n} displacements"));
            }
            let mut deltas = Vec::with_capacity(n);
            for _ in 0..n {
                deltas.push((c.u32()?, [c.f32()?, c.f32()?, c.f32()?]));
            }
            shapes.push(Shape { name, deltas });
        }
        if c.at != body.len() {
            return Err(format!(
                "{} bytes after the last mouth shape (padded or spliced)",
                body.len() - c.at
            ));
        }
        let mesh = HeadMesh {
            positions,
            uvs,
            triangles,
            materials,
            shapes,
        };
        mesh.validate()?;
        Ok(mesh)
    }

    /// Reads `mesh.bin`: a regular file of at most [`Limit::MESH`] bytes, validated.
    ///
    /// # Errors
    /// [`PersonError::File`] when it cannot be read, [`PersonError::Corrupt`] naming the file
    /// and the problem.
    pub fn read(path: &Path) -> Result<HeadMesh, PersonError> {
        let bytes = crate::dir::read_member(path, Limit::MESH)?;
        HeadMesh::from_bytes(&bytes).map_err(|message| PersonError::Corrupt {
            path: path.to_path_buf(),
            message,
        })
    }
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.b.len())
            .ok_or_else(|| format!("truncated at byte {}", self.at))?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }
    fn f32(&mut self) -> Result<f32, String> {
        Ok(f32::from_bits(self.u32()?))
    }
}

/// FNV-1a, 64 bit.
pub(crate) fn fnv1a(b: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &x in b {
        h ^= x as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> HeadMesh {
        HeadMesh {
            positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            uvs: vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
            triangles: vec![[0, 1, 2]],
            materials: vec![0],
            shapes: vec![Shape {
                name: "a".into(),
                deltas: vec![(1, [0.0, -0.01, 0.0])],
            }],
        }
    }

    #[test]
    fn round_trip_and_corruption() {
        let m = tiny();
        let b = m.to_bytes();
        assert_eq!(b.len() % 4, 0);
        assert_eq!(HeadMesh::from_bytes(&b).unwrap(), m);
        // every single flipped byte is detected
        for i in 0..b.len() {
            let mut c = b.clone();
            c[i] ^= 0x10;
            assert!(HeadMesh::from_bytes(&c).is_err(), "byte {i}");
        }
        assert!(HeadMesh::from_bytes(&b[..b.len() - 3]).is_err());
        let mut bad = m.clone();
        bad.triangles[0][2] = 7;
        assert!(
            HeadMesh::from_bytes(&bad.to_bytes())
                .unwrap_err()
                .contains("missing vertex")
        );
    }
}
