//! Heads of the generic model's topology with other vertex positions (synthetic people for
//! ground-truth tests), and the distance between two such heads.

use crate::{GenericModel, LoadError};

/// A head with the generic model's vertices, triangles and UVs but its own positions.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// The variant's name.
    pub name: String,
    /// Vertex positions, metres (the generic model's frame).
    pub positions: Vec<[f32; 3]>,
}

/// Magic of a variants file.
const VARIANTS_MAGIC: &[u8; 4] = b"OMG2";

impl GenericModel {
    /// Reads a variants file: `OMG2`, u32 variants, u32 vertices (must be this model's),
    /// then per variant u32 name length, the name (UTF-8, padded to 4 bytes), and vertices
    /// x 3 i16: each vertex's displacement from the generic position in units of 10
    /// micrometres; little endian. Such files are written by
    /// `tools/generic-head/build_generic_head.py` (the synthetic people of the tests).
    ///
    /// ```
    /// use omokage_generic_model::GenericModel;
    ///
    /// let model = GenericModel::load()?;
    /// let n = model.positions.len() as u32;
    /// let mut bin = b"OMG2".to_vec();
    /// bin.extend(1u32.to_le_bytes());
    /// bin.extend(n.to_le_bytes());
    /// bin.extend(4u32.to_le_bytes());
    /// bin.extend(b"flat");
    /// for _ in 0..n {
    ///     bin.extend(100i16.to_le_bytes()); // 1 mm to the subject's left
    ///     bin.extend([0; 4]);
    /// }
    /// let people = model.read_variants(&bin)?;
    /// assert_eq!(people[0].name, "flat");
    /// assert!((people[0].positions[0][0] - model.positions[0][0] - 0.001).abs() < 1e-6);
    /// # Ok::<(), omokage_generic_model::LoadError>(())
    /// ```
    pub fn read_variants(&self, bin: &[u8]) -> Result<Vec<Variant>, LoadError> {
        let bad = |m: String| LoadError::Binary(format!("variants: {m}"));
        let take = |at: usize, n: usize| {
            at.checked_add(n)
                .and_then(|end| bin.get(at..end))
                .ok_or_else(|| bad(format!("truncated at byte {at}")))
        };
        let u32_at = |at: usize| -> Result<u32, LoadError> {
            let b = take(at, 4)?;
            Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        };
        if take(0, 4)? != VARIANTS_MAGIC {
            return Err(bad("not a variants file (no OMG2 magic)".into()));
        }
        let (count, vertices) = (u32_at(4)? as usize, u32_at(8)? as usize);
        if vertices != self.positions.len() {
            return Err(bad(format!(
                "{vertices} vertices, the generic model has {}",
                self.positions.len()
            )));
        }
        let mut at = 12;
        let mut out = Vec::new();
        for _ in 0..count {
            let len = u32_at(at)? as usize;
            at += 4;
            let name = String::from_utf8(take(at, len)?.to_vec())
                .map_err(|_| bad(format!("a name at byte {at} is not UTF-8")))?;
            at += len.div_ceil(4) * 4;
            let deltas = take(at, vertices * 6)?;
            at += vertices * 6;
            let positions = self
                .positions
                .iter()
                .zip(deltas.chunks_exact(6))
                .map(|(p, d)| {
                    std::array::from_fn(|k| {
                        p[k] + i16::from_le_bytes([d[2 * k], d[2 * k + 1]]) as f32 * 1e-5
                    })
                })
                .collect();
            out.push(Variant { name, positions });
        }
        if at != bin.len() {
            return Err(bad(format!(
                "{} bytes after the last variant",
                bin.len() - at
            )));
        }
        Ok(out)
    }
}

/// Mean distance between corresponding vertices of `a` and `b` after the best uniform
/// scale and translation of `a` onto `b` (least squares), in the positions' units (metres
/// for heads): how far a fitted head is from the true one, its size and place aside.
pub fn mean_distance_after_similarity(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    let n = a.len().min(b.len()) as f64;
    if n == 0.0 {
        return 0.0;
    }
    let mut ma = [0.0; 3];
    let mut mb = [0.0; 3];
    for (p, q) in a.iter().zip(b) {
        for k in 0..3 {
            ma[k] += p[k] as f64 / n;
            mb[k] += q[k] as f64 / n;
        }
    }
    let (mut num, mut den) = (0.0, 0.0);
    for (p, q) in a.iter().zip(b) {
        for k in 0..3 {
            num += (p[k] as f64 - ma[k]) * (q[k] as f64 - mb[k]);
            den += (p[k] as f64 - ma[k]).powi(2);
        }
    }
    let s = if den > 0.0 { num / den } else { 1.0 };
    a.iter()
        .zip(b)
        .map(|(p, q)| {
            (0..3)
                .map(|k| (s * (p[k] as f64 - ma[k]) + mb[k] - q[k] as f64).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .sum::<f64>()
        / n
}
