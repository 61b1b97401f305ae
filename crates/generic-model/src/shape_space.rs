//! The generic head's shape space: a low-dimensional Gaussian prior for how heads differ,
//! made from the CC0 MakeHuman phenotype and head modifier targets by
//! `tools/generic-head/build_shape_space.py`.

use std::sync::OnceLock;

use crate::{GenericModel, LoadError};

/// The embedded shape space (`assets/generic-head/shape_space.bin`).
pub const SHAPE_SPACE_BIN: &[u8] = include_bytes!("../../../assets/generic-head/shape_space.bin");

const MAGIC: &[u8; 4] = b"OMSS";
const VERSION: u32 = 1;

/// Principal components of head shape around the generic head. Component `c` moves vertex
/// `v` by [`ShapeSpace::displacement`]`(c, v)` metres per unit coefficient, and a coefficient
/// is one standard deviation of the prior: a head is `generic + sum_c a_c B_c` with every
/// `a_c` drawn from N(0, 1). The components carry no shift, turn or uniform scale of the
/// whole head (a photo's camera takes those).
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeSpace {
    vertices: usize,
    /// Component-major: `basis[(c * vertices + v) * 3 + axis]`, metres.
    basis: Vec<f32>,
}

impl ShapeSpace {
    /// Parses a shape space file (see the build script for the layout) for a head of
    /// `vertices` vertices.
    pub fn parse(bin: &[u8], vertices: usize) -> Result<Self, LoadError> {
        let bad = |m: String| LoadError::Binary(format!("shape space: {m}"));
        let word = |at: usize| -> Result<[u8; 4], LoadError> {
            bin.get(at..at + 4)
                .and_then(|b| b.try_into().ok())
                .ok_or_else(|| bad(format!("truncated at byte {at}")))
        };
        if &word(0)? != MAGIC {
            return Err(bad("no OMSS magic".into()));
        }
        let version = u32::from_le_bytes(word(4)?);
        if version != VERSION {
            return Err(bad(format!("format version {version}")));
        }
        let nv = u32::from_le_bytes(word(8)?) as usize;
        let nc = u32::from_le_bytes(word(12)?) as usize;
        if nv != vertices {
            return Err(LoadError::Inconsistent(format!(
                "the shape space has {nv} vertices, the head {vertices}"
            )));
        }
        let values = nc
            .checked_mul(nv)
            .and_then(|x| x.checked_mul(3))
            .ok_or_else(|| bad("sizes overflow".into()))?;
        let expected = 16 + 4 * nc + 2 * values;
        if bin.len() != expected {
            return Err(bad(format!("{} bytes, expected {expected}", bin.len())));
        }
        let scales: Vec<f32> = (0..nc)
            .map(|c| word(16 + 4 * c).map(f32::from_le_bytes))
            .collect::<Result<_, _>>()?;
        let start = 16 + 4 * nc;
        let basis = bin[start..]
            .chunks_exact(2)
            .enumerate()
            .map(|(i, b)| scales[i / (3 * nv)] * f32::from(i16::from_le_bytes([b[0], b[1]])))
            .collect();
        Ok(ShapeSpace {
            vertices: nv,
            basis,
        })
    }

    /// Number of components.
    pub fn components(&self) -> usize {
        self.basis.len() / (3 * self.vertices).max(1)
    }

    /// Component `c`'s displacement of vertex `v` for a coefficient of 1, metres.
    pub fn displacement(&self, c: usize, v: usize) -> [f32; 3] {
        let i = (c * self.vertices + v) * 3;
        [self.basis[i], self.basis[i + 1], self.basis[i + 2]]
    }

    /// The displacement of every vertex for the coefficients `a` (one per component, in
    /// standard deviations; missing ones are 0), metres.
    pub fn displacements(&self, a: &[f64]) -> Vec<[f64; 3]> {
        let mut out = vec![[0.0; 3]; self.vertices];
        for (c, &ac) in a.iter().enumerate().take(self.components()) {
            if ac == 0.0 {
                continue;
            }
            let component = &self.basis[c * self.vertices * 3..(c + 1) * self.vertices * 3];
            for (o, d) in out.iter_mut().zip(component.chunks_exact(3)) {
                for k in 0..3 {
                    o[k] += ac * f64::from(d[k]);
                }
            }
        }
        out
    }
}

impl GenericModel {
    /// The embedded shape space of this head (parsed once per process).
    ///
    /// ```
    /// use omokage_generic_model::GenericModel;
    ///
    /// let model = GenericModel::load()?;
    /// let space = model.shape_space()?;
    /// assert!(space.components() >= 8);
    /// // one standard deviation of the first component moves the head by millimetres
    /// let d = space.displacements(&[1.0]);
    /// let rms = (d.iter().map(|p| p.iter().map(|x| x * x).sum::<f64>()).sum::<f64>()
    ///     / d.len() as f64)
    ///     .sqrt();
    /// assert!(rms > 0.001 && rms < 0.02, "{rms} m");
    /// # Ok::<(), omokage_generic_model::LoadError>(())
    /// ```
    pub fn shape_space(&self) -> Result<&'static ShapeSpace, LoadError> {
        static SPACE: OnceLock<Result<ShapeSpace, String>> = OnceLock::new();
        // Parsed for the vertex count the file itself gives, so that the first caller's head
        // (which may be another asset) does not decide what every later one gets.
        let parsed = SPACE.get_or_init(|| {
            let vertices = SHAPE_SPACE_BIN
                .get(8..12)
                .map_or(0, |b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
            ShapeSpace::parse(SHAPE_SPACE_BIN, vertices).map_err(|e| e.to_string())
        });
        match parsed {
            Ok(s) if s.vertices == self.positions.len() => Ok(s),
            Ok(s) => Err(LoadError::Inconsistent(format!(
                "the shape space has {} vertices, the head {}",
                s.vertices,
                self.positions.len()
            ))),
            Err(e) => Err(LoadError::Binary(e.clone())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_space_is_the_heads_and_has_no_whole_head_shift() {
        let model = GenericModel::load().unwrap();
        let space = model.shape_space().unwrap();
        let n = model.positions.len();
        for c in 0..space.components() {
            let mut mean = [0.0f64; 3];
            let mut rms = 0.0f64;
            for v in 0..n {
                let d = space.displacement(c, v);
                for k in 0..3 {
                    mean[k] += f64::from(d[k]) / n as f64;
                    rms += f64::from(d[k]).powi(2) / n as f64;
                }
            }
            let rms = rms.sqrt();
            assert!(rms > 1e-4, "component {c}: RMS {rms} m");
            for m in mean {
                assert!(
                    m.abs() < 0.02 * rms,
                    "component {c} shifts the head by {m} m"
                );
            }
        }
    }

    #[test]
    fn a_broken_file_is_refused_with_its_problem() {
        let e = ShapeSpace::parse(b"OMSX", 10).unwrap_err().to_string();
        assert!(e.contains("magic"), "{e}");
        let mut bin = SHAPE_SPACE_BIN.to_vec();
        bin.truncate(bin.len() - 2);
        let e = ShapeSpace::parse(&bin, 4036).unwrap_err().to_string();
        assert!(e.contains("bytes") || e.contains("vertices"), "{e}");
        let e = ShapeSpace::parse(SHAPE_SPACE_BIN, 7)
            .unwrap_err()
            .to_string();
        assert!(e.contains("7"), "{e}");
    }
}
