//! BlazeFace short-range decoding: the 896 anchors, boxes and 6 keypoints, the score,
//! weighted non-maximum suppression (crates/data/src/convert_tflite.md).

use crate::sample::Affine;

/// Side of the detector's square input, pixels.
pub(crate) const DETECTOR_SIDE: usize = 128;
/// Number of anchors (= rows of `regressors`).
pub(crate) const ANCHORS: usize = 896;
/// Values per anchor in `regressors`: box (4) + 6 keypoints x (x, y).
pub(crate) const REGRESSOR_WIDTH: usize = 16;
/// Intersection over union above which two boxes are the same face.
const NMS_IOU: f64 = 0.3;

/// One detected face, photo pixels.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Detection {
    /// Face probability, 0..1.
    pub score: f64,
    /// Box centre, photo pixels.
    pub centre: [f64; 2],
    /// Box width and height, photo pixels.
    pub size: [f64; 2],
    /// Keypoints, photo pixels: subject's right eye, left eye, nose tip, mouth centre,
    /// right tragion, left tragion.
    pub keypoints: [[f64; 2]; 6],
}

impl Detection {
    fn corners(&self) -> [f64; 4] {
        [
            self.centre[0] - self.size[0] / 2.0,
            self.centre[1] - self.size[1] / 2.0,
            self.centre[0] + self.size[0] / 2.0,
            self.centre[1] + self.size[1] / 2.0,
        ]
    }

    fn iou(&self, other: &Detection) -> f64 {
        let a = self.corners();
        let b = other.corners();
        let iw = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
        let ih = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
        let inter = iw * ih;
        let union = self.size[0] * self.size[1] + other.size[0] * other.size[1] - inter;
        if union > 0.0 { inter / union } else { 0.0 }
    }
}

/// The anchor centres, normalised to the 128 input: stride 8 (16 x 16 cells, 2 each), then
/// stride 16 (8 x 8 cells, 6 each); cells row by row.
pub(crate) fn anchors() -> Vec<[f64; 2]> {
    let mut out = Vec::with_capacity(ANCHORS);
    for (n, per_cell) in [(16usize, 2usize), (8, 6)] {
        for y in 0..n {
            for x in 0..n {
                for _ in 0..per_cell {
                    out.push([(x as f64 + 0.5) / n as f64, (y as f64 + 0.5) / n as f64]);
                }
            }
        }
    }
    out
}

/// The letterbox: the whole photo fitted into the square input, centred, black around.
/// Returns the map from input pixels to photo pixels.
pub(crate) fn letterbox(width: u32, height: u32) -> Affine {
    let side = DETECTOR_SIDE as f64;
    let long = width.max(height) as f64;
    let photo_per_input = long / side;
    // Input position of the photo's top-left corner.
    let off_x = (side - width as f64 / photo_per_input) / 2.0;
    let off_y = (side - height as f64 / photo_per_input) / 2.0;
    Affine {
        origin: [-off_x * photo_per_input, -off_y * photo_per_input],
        du: [photo_per_input, 0.0],
        dv: [0.0, photo_per_input],
    }
}

/// Numerically safe logistic function of a logit clamped to +-100.
pub(crate) fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x.clamp(-100.0, 100.0)).exp())
}

/// Decodes every anchor whose score reaches `min_score` (boxes and keypoints mapped to the
/// photo through `letterbox`), and returns them with the best score of all anchors.
pub(crate) fn decode(
    regressors: &[f32],
    scores: &[f32],
    letterbox: &Affine,
    min_score: f64,
) -> (Vec<Detection>, f64) {
    let side = DETECTOR_SIDE as f64;
    let mut best = 0.0f64;
    let mut out = Vec::new();
    for (i, a) in anchors().iter().enumerate() {
        let score = sigmoid(scores[i] as f64);
        if score.is_nan() {
            continue;
        }
        best = best.max(score);
        if score < min_score {
            continue;
        }
        let r = &regressors[i * REGRESSOR_WIDTH..(i + 1) * REGRESSOR_WIDTH];
        let to_photo = |nx: f64, ny: f64| letterbox.apply(nx * side, ny * side);
        let centre = to_photo(r[0] as f64 / side + a[0], r[1] as f64 / side + a[1]);
        let size = [r[2] as f64 * letterbox.du[0], r[3] as f64 * letterbox.dv[1]];
        let mut keypoints = [[0.0; 2]; 6];
        for (k, kp) in keypoints.iter_mut().enumerate() {
            *kp = to_photo(
                r[4 + 2 * k] as f64 / side + a[0],
                r[5 + 2 * k] as f64 / side + a[1],
            );
        }
        let finite = centre.iter().chain(&size).all(|v| v.is_finite())
            && keypoints.iter().flatten().all(|v| v.is_finite());
        if finite && size[0] > 0.0 && size[1] > 0.0 {
            out.push(Detection {
                score,
                centre,
                size,
                keypoints,
            });
        }
    }
    (out, best)
}

/// Weighted non-maximum suppression (MediaPipe's): the best remaining box and every box
/// overlapping it by more than [`NMS_IOU`] become one face, their boxes and keypoints
/// averaged with the scores as weights; the face keeps the best score.
pub(crate) fn weighted_nms(mut candidates: Vec<Detection>) -> Vec<Detection> {
    candidates.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut faces = Vec::new();
    while let Some(top) = candidates.first().cloned() {
        let (cluster, rest): (Vec<Detection>, Vec<Detection>) = candidates
            .into_iter()
            .partition(|d| d.iou(&top) > NMS_IOU || *d == top);
        candidates = rest;
        let total: f64 = cluster.iter().map(|d| d.score).sum();
        let mut merged = Detection {
            score: top.score,
            centre: [0.0; 2],
            size: [0.0; 2],
            keypoints: [[0.0; 2]; 6],
        };
        // Average the corners (as MediaPipe does), then back to centre and size.
        let mut corners = [0.0; 4];
        for d in &cluster {
            let w = d.score / total;
            for (c, v) in corners.iter_mut().zip(d.corners()) {
                *c += w * v;
            }
            for (m, k) in merged.keypoints.iter_mut().zip(&d.keypoints) {
                m[0] += w * k[0];
                m[1] += w * k[1];
            }
        }
        merged.centre = [
            (corners[0] + corners[2]) / 2.0,
            (corners[1] + corners[3]) / 2.0,
        ];
        merged.size = [corners[2] - corners[0], corners[3] - corners[1]];
        faces.push(merged);
    }
    faces
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn anchors_are_896_in_the_unit_square() {
        let a = anchors();
        assert_eq!(a.len(), ANCHORS);
        assert_eq!(a[0], [0.5 / 16.0, 0.5 / 16.0]);
        assert_eq!(a[1], a[0]);
        assert_eq!(a[2], [1.5 / 16.0, 0.5 / 16.0]);
        assert_eq!(a[512], [0.5 / 8.0, 0.5 / 8.0]);
        assert_eq!(a[895], [7.5 / 8.0, 7.5 / 8.0]);
    }

    #[test]
    fn letterbox_centres_a_wide_photo() {
        let m = letterbox(256, 128);
        // Input (0, 32) is the photo's top-left corner; (128, 96) its bottom-right.
        assert_eq!(m.apply(0.0, 32.0), [0.0, 0.0]);
        assert_eq!(m.apply(128.0, 96.0), [256.0, 128.0]);
    }

    #[test]
    fn nms_merges_overlapping_boxes_and_keeps_separate_ones() {
        let d = |score: f64, x: f64| Detection {
            score,
            centre: [x, 50.0],
            size: [20.0, 20.0],
            keypoints: [[x, 50.0]; 6],
        };
        let faces = weighted_nms(vec![d(0.6, 12.0), d(0.9, 10.0), d(0.7, 100.0)]);
        assert_eq!(faces.len(), 2);
        assert_eq!(faces[0].score, 0.9);
        let x = (0.9 * 10.0 + 0.6 * 12.0) / 1.5;
        assert!((faces[0].centre[0] - x).abs() < 1e-9);
        assert!((faces[0].keypoints[2][0] - x).abs() < 1e-9);
        assert_eq!(faces[1].centre[0], 100.0);
    }
}
