//! The bust: the shoulders and upper chest of the same CC0 MakeHuman base mesh, below the
//! generic head's neck cut (`tools/generic-bust/build_generic_bust.py`). Its top edge is
//! made of the very hm08 vertices the head's neck cut has, so a head and its bust weld into
//! one surface by [`GenericBust::source_vertices`] and [`GenericModel::source_vertices`].

use crate::{GenericModel, LoadError};

/// The embedded bust asset.
pub const BUST_BIN: &[u8] = include_bytes!("../../../assets/generic-bust/bust.bin");

const MAGIC: &[u8; 4] = b"OMGB";
const FORMAT_VERSION: u32 = 1;

/// The bust mesh, in the generic head's frame (metres, y up, z toward the viewer, origin
/// between the eyeball centres).
#[derive(Debug, Clone)]
pub struct GenericBust {
    /// Vertex positions, metres.
    pub positions: Vec<[f32; 3]>,
    /// The base mesh (hm08) vertex of each vertex.
    pub source_vertices: Vec<u32>,
    /// Triangles, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

impl GenericBust {
    /// Loads the embedded bust.
    pub fn load() -> Result<Self, LoadError> {
        Self::parse(BUST_BIN)
    }

    fn parse(b: &[u8]) -> Result<Self, LoadError> {
        let bad = |m: &str| LoadError::Binary(format!("bust: {m}"));
        if b.len() < 16 || &b[..4] != MAGIC {
            return Err(bad("not a bust file"));
        }
        let u = |o: usize| -> Result<u32, LoadError> {
            b.get(o..o + 4)
                .map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
                .ok_or_else(|| bad("truncated"))
        };
        if u(4)? != FORMAT_VERSION {
            return Err(bad("unknown version"));
        }
        let (nv, nt) = (u(8)? as usize, u(12)? as usize);
        let need = 16 + nv * 12 + nv * 4 + nt * 12;
        if b.len() != need {
            return Err(bad(&format!("{} bytes, expected {need}", b.len())));
        }
        let f = |o: usize| f32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
        let mut o = 16;
        let mut positions = Vec::with_capacity(nv);
        for _ in 0..nv {
            positions.push([f(o), f(o + 4), f(o + 8)]);
            o += 12;
        }
        let mut source_vertices = Vec::with_capacity(nv);
        for _ in 0..nv {
            source_vertices.push(u(o)?);
            o += 4;
        }
        let mut triangles = Vec::with_capacity(nt);
        for _ in 0..nt {
            let t = [u(o)?, u(o + 4)?, u(o + 8)?];
            if t.iter().any(|&i| i as usize >= nv) {
                return Err(bad("triangle index out of range"));
            }
            triangles.push(t);
            o += 12;
        }
        if positions.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(bad("non-finite position"));
        }
        Ok(GenericBust {
            positions,
            source_vertices,
            triangles,
        })
    }

    /// For each bust vertex, the head vertex it is welded to (the same hm08 vertex on the
    /// neck cut), if any.
    pub fn seam(&self, head: &GenericModel) -> Vec<Option<u32>> {
        let mut by_source = std::collections::HashMap::new();
        for (i, &s) in head.source_vertices.iter().enumerate() {
            by_source.entry(s).or_insert(i as u32);
        }
        self.source_vertices
            .iter()
            .map(|s| by_source.get(s).copied())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bust_hangs_below_the_neck_cut_and_shares_its_edge() {
        let head = GenericModel::load().unwrap();
        let bust = GenericBust::load().unwrap();
        let seam = bust.seam(&head);
        let welded: Vec<usize> = (0..seam.len()).filter(|&i| seam[i].is_some()).collect();
        assert!(welded.len() >= 30, "{} seam vertices", welded.len());
        for &i in &welded {
            let h = head.positions[seam[i].unwrap() as usize];
            let b = bust.positions[i];
            let d = ((h[0] - b[0]).powi(2) + (h[1] - b[1]).powi(2) + (h[2] - b[2]).powi(2)).sqrt();
            assert!(d < 1e-5, "seam vertex {i} is {d} m from the head's");
        }
        // Below the head (the lowest neck vertex) and wider than it: shoulders.
        let head_low = head
            .positions
            .iter()
            .map(|p| p[1])
            .fold(f32::INFINITY, f32::min);
        let low = bust
            .positions
            .iter()
            .map(|p| p[1])
            .fold(f32::INFINITY, f32::min);
        let wide = bust
            .positions
            .iter()
            .map(|p| p[0].abs())
            .fold(0.0, f32::max);
        assert!(low < head_low - 0.1, "bust bottom {low} vs head {head_low}");
        assert!(wide > 0.18, "bust half width {wide} m");
        assert!(GenericBust::parse(&BUST_BIN[..100]).is_err());
    }
}
