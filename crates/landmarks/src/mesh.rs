//! The face mesh's crop (MediaPipe's: the detection box rotated level with the eyes, x1.5,
//! square) and the mapping of its 468 points back to the photo.

use crate::detect::Detection;
use crate::sample::Affine;

/// Side of the mesh model's square input, pixels.
pub(crate) const MESH_SIDE: usize = 192;
/// Points of the mesh.
pub(crate) const MESH_POINTS: usize = 468;
/// The crop is the detection box's longer side times this.
const CROP_SCALE: f64 = 1.5;

/// A square crop of the photo, rotated: `centre` and `side` in photo pixels, `angle` of its
/// x axis from the photo's x axis, radians (positive turns x toward y, i.e. clockwise on
/// screen).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Crop {
    pub centre: [f64; 2],
    pub side: f64,
    pub angle: f64,
}

impl Crop {
    /// MediaPipe's crop for a detection: rotated so that the line from the right eye to the
    /// left eye keypoint is horizontal.
    pub fn from_detection(d: &Detection) -> Crop {
        let [r, l] = [d.keypoints[0], d.keypoints[1]];
        Crop {
            centre: d.centre,
            side: d.size[0].max(d.size[1]) * CROP_SCALE,
            angle: (l[1] - r[1]).atan2(l[0] - r[0]),
        }
    }

    /// Map from the `n x n` tensor's pixels to the photo.
    pub fn map(&self, n: usize) -> Affine {
        let (s, c) = self.angle.sin_cos();
        let k = self.side / n as f64;
        let du = [c * k, s * k];
        let dv = [-s * k, c * k];
        let half = n as f64 / 2.0;
        Affine {
            origin: [
                self.centre[0] - half * (du[0] + dv[0]),
                self.centre[1] - half * (du[1] + dv[1]),
            ],
            du,
            dv,
        }
    }
}

/// The mesh output (`468 x (x, y, z)`, pixels of the crop) in photo pixels; z (relative
/// depth, negative toward the camera) scaled by the same factor as x and y.
pub(crate) fn to_photo(raw: &[f32], crop: &Crop) -> Vec<[f64; 3]> {
    let map = crop.map(MESH_SIDE);
    let k = crop.side / MESH_SIDE as f64;
    raw.chunks_exact(3)
        .take(MESH_POINTS)
        .map(|p| {
            let [x, y] = map.apply(p[0] as f64, p[1] as f64);
            [x, y, p[2] as f64 * k]
        })
        .collect()
}

/// The face oval of MediaPipe's canonical face mesh, in order: from the forehead's top (10)
/// down the subject's left side (image right) to the chin (152) and up the right side.
pub(crate) const FACE_OVAL: [usize; 36] = [
    10, 338, 297, 332, 284, 251, 389, 356, 454, 323, 361, 288, 397, 365, 379, 378, 400, 377, 152,
    148, 176, 149, 150, 136, 172, 58, 132, 93, 234, 127, 162, 21, 54, 103, 67, 109,
];

/// Position of the chin (152) in [`FACE_OVAL`].
pub(crate) const OVAL_CHIN: usize = 18;

/// The face oval from the chin up one side to the forehead's top (10): `left` = the subject's
/// left (image right in a front photo).
pub(crate) fn oval_side(left: bool) -> Vec<usize> {
    if left {
        FACE_OVAL[..=OVAL_CHIN].iter().rev().copied().collect()
    } else {
        FACE_OVAL[OVAL_CHIN..]
            .iter()
            .copied()
            .chain(std::iter::once(FACE_OVAL[0]))
            .collect()
    }
}

/// The crop MediaPipe tracks with once it has a mesh: rotated level with the outer eye
/// corners (33, 263), centred on the box around all points, x1.5, square.
pub(crate) fn crop_from_mesh(points: &[[f64; 3]]) -> Crop {
    let r = points[33];
    let l = points[263];
    let angle = (l[1] - r[1]).atan2(l[0] - r[0]);
    let (s, c) = angle.sin_cos();
    // Bounding box in the rotated frame.
    let (mut u0, mut u1, mut v0, mut v1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in points {
        let u = p[0] * c + p[1] * s;
        let v = -p[0] * s + p[1] * c;
        u0 = u0.min(u);
        u1 = u1.max(u);
        v0 = v0.min(v);
        v1 = v1.max(v);
    }
    let (uc, vc) = ((u0 + u1) / 2.0, (v0 + v1) / 2.0);
    Crop {
        centre: [uc * c - vc * s, uc * s + vc * c],
        side: (u1 - u0).max(v1 - v0) * CROP_SCALE,
        angle,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crop_map_rotates_about_the_centre() {
        let crop = Crop {
            centre: [100.0, 50.0],
            side: 40.0,
            angle: std::f64::consts::FRAC_PI_2,
        };
        let m = crop.map(4);
        let c = m.apply(2.0, 2.0);
        assert!((c[0] - 100.0).abs() < 1e-9 && (c[1] - 50.0).abs() < 1e-9);
        // The crop's x axis points down the photo.
        let right = m.apply(4.0, 2.0);
        assert!((right[0] - 100.0).abs() < 1e-9 && (right[1] - 70.0).abs() < 1e-9);
    }

    #[test]
    fn oval_sides_run_from_the_chin_to_the_forehead() {
        let l = oval_side(true);
        let r = oval_side(false);
        assert_eq!((l[0], *l.last().unwrap()), (152, 10));
        assert_eq!((r[0], *r.last().unwrap()), (152, 10));
        assert_eq!(l.len() + r.len(), FACE_OVAL.len() + 2);
        assert!(l.contains(&454) && r.contains(&234));
    }

    #[test]
    fn crop_from_mesh_is_rotation_invariant_in_size() {
        let mut pts = vec![[0.0, 0.0, 0.0]; MESH_POINTS];
        pts[33] = [0.0, 0.0, 0.0];
        pts[263] = [10.0, 10.0, 0.0];
        pts[0] = [0.0, 10.0, 0.0];
        let crop = crop_from_mesh(&pts);
        assert!((crop.angle - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        assert!((crop.side - 200f64.sqrt() * CROP_SCALE).abs() < 1e-9);
    }
}
