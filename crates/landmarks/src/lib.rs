//! Feature points of a front or a side photo, found automatically: MediaPipe's face detector
//! (BlazeFace short range), its 468-point face mesh and its selfie segmentation, converted to
//! ONNX (`crates/data/src/convert_tflite.md`) and run in pure Rust with `tract-onnx`.
//!
//! The principal types: [`Models`] (the three networks, loaded and optimised once),
//! [`Image`] (an RGB photo the caller owns), [`FrontPoints`] (every front-view point of the
//! generic head by name, [`FRONT_POINT_NAMES`], with a [`Point`]'s position, confidence and
//! [`Source`], plus the faces found, the scores and [`Warning`]s) and [`LandmarkError`].
//!
//! # Data flow ([`Models::front`])
//!
//! 1. **Detector**: the photo fitted into 128 x 128 (aspect kept, centred, black around,
//!    range -1..1); 896 anchors decoded to boxes and 6 keypoints, score = sigmoid, those of at
//!    least [`MIN_DETECTION_SCORE`] merged by weighted non-maximum suppression (IoU 0.3). The
//!    largest face is used ([`Warning::SeveralFaces`] if there are others); narrower than
//!    [`MIN_FACE_WIDTH_PX`] is [`LandmarkError::FaceTooSmall`].
//! 2. **Mesh**, twice: a square crop of the photo (bilinear, supersampled when shrinking,
//!    border replicated) 1.5 times the detection box, rotated level with the detector's eye
//!    keypoints, into the 192 x 192 model; then again on the crop the first mesh gives
//!    (level with its outer eye corners, 1.5 times the box around all its points), as
//!    MediaPipe does when tracking. The 468 points are mapped back to photo pixels. A
//!    face-presence score under [`MIN_PRESENCE_SCORE`] is [`LandmarkError::NotAFace`].
//! 3. **Segmentation**: the photo stretched to 256 x 256; the person probability, read
//!    bilinearly, outlines the head and neck.
//! 4. **Named points** from the mesh, its face oval, the silhouette and the generic head's
//!    proportions (the table below).
//! 5. **Look**: the face's inner region is measured for the signs of a drawing (flat fills
//!    meeting at hard edges: [`Warning::LooksDrawn`], [`PhotoLook`]) and for a photo
//!    without colour ([`Warning::NoColour`]). Profiles get the same check on their cheek.
//!
//! Positions are photo pixels as in face fit's points files: x to the right, y down, (0, 0)
//! the image's top-left corner, pixel centres at half-integers. "l" is the subject's left:
//! the image's right in a front photo.
//!
//! After placement, the points listed in `points.rs` (`FRONT_OFFSETS`: the outer eye
//! corners, the brows' ends, the lower lip, the jaw's middle and back points) are moved by
//! the mean offset of MediaPipe's landmark from the generic head's vertex of that name,
//! measured on 20 synthetic people and checked on the astronaut photo.
//!
//! # Which point is which
//!
//! Heights are measured in the face's frame: perpendicular to the line through the outer eye
//! corners, from that line ("eye line"), so a tilted head keeps its proportions. `E->S` is
//! the eye line's distance to the subnasale. The fractions of `E->S` are the generic head's
//! (`assets/generic-head/head.json`): its earlobe's bottom is at 0.90 `E->S` below the eye
//! line, the cheekbone points 0.25 below, the temples 0.56 above. MediaPipe mesh indices
//! are those of its canonical face mesh; each was checked by eye on the astronaut test photo
//! (an overlay of all 468 numbered points; `src/debug.rs`).
//!
//! | point | from | mesh indices |
//! | --- | --- | --- |
//! | `eye_r_outer`, `eye_r_inner`, `eye_l_inner`, `eye_l_outer` | mesh | 33, 133, 362, 263 |
//! | `brow_r_outer`, `brow_r_inner` | midpoint of the brow's upper and lower edge | 70 + 46, 107 + 55 |
//! | `brow_l_outer`, `brow_l_inner` | same | 300 + 276, 336 + 285 |
//! | `brow_r_top` | highest of the midpoints 70 + 46, 63 + 53, 105 + 52, 66 + 65, 107 + 55 | |
//! | `brow_l_top` | same, 300 + 276, 293 + 283, 334 + 282, 296 + 295, 336 + 285 | |
//! | `nose_tip` | mesh: the most forward nose point (1 is below it, under the tip) | 4 |
//! | `nose_r_wing`, `nose_l_wing` | mesh: the ala's outer edge (129 / 358 lie higher, on the crease beside it; 98 / 327 lower, by the nostril) | 64, 294 |
//! | `subnasale` | mesh | 2 |
//! | `mouth_r_corner`, `mouth_l_corner` | mesh: outer lip contour's corners | 61, 291 |
//! | `upper_lip`, `lower_lip` | mesh: outer lip contour on the midline | 0, 17 |
//! | `chin` | face oval's bottom | 152 |
//! | `jaw_*_1`, `_2`, `_3` | face oval at 0.2, 0.5, 0.75 of the height from the chin to the earlobe's bottom (eye line + 0.90 `E->S`) | oval |
//! | `cheekbone_*` | face oval at eye line + 0.25 `E->S` | oval |
//! | `temple_*` | face oval at eye line - 0.56 `E->S` | oval |
//! | `head_top` | silhouette's top above the forehead's top (10), on the face's vertical; lowered by 1 cm of hair, kept within 2 cm of the generic head's proportion (scaled by eye line to chin), never above the silhouette | 10 |
//! | `neck_r`, `neck_l` | silhouette's edges on the line 2.5 cm below the chin (scaled as above), from the chin's vertical outward; if an edge is missing or beyond 0.4 ..= 1.6 of the generic neck's half-width (scaled by the eye corners' distance), that generic width | |
//!
//! The face oval is MediaPipe's ordered silhouette: 10, 338, 297, 332, 284, 251, 389, 356,
//! 454, 323, 361, 288, 397, 365, 379, 378, 400, 377, 152 (chin) down the subject's left
//! (image right), then 148, 176, 149, 150, 136, 172, 58, 132, 93, 234, 127, 162, 21, 54, 103,
//! 67, 109 up the right; points are interpolated linearly between its vertices.
//!
//! # Confidence
//!
//! `c = sqrt(presence x detection score)`; mesh points `0.95 c` (the nose tip and the
//! subnasale `0.57 c`: their height is less sure); outline points (chin, jaw, cheekbones)
//! `0.8 c`, the temples `0.48 c`, on the side turned away from the camera also times
//! `1 - yaw / 45 deg` (at least 0.3); silhouette points `0.45 c`; points placed by
//! proportions alone `0.25 c`; points that fell outside the photo (moved onto its edge) at
//! most 0.1.
//!
//! # Side photos ([`Models::side`])
//!
//! Landmark models fail on true profiles, so the side view uses the outline:
//!
//! 1. **Where the head is**: the selfie segmentation of the whole photo; its largest
//!    component's top rows down to 1.25 times the widest row (a head is about 1.15 times as
//!    tall as deep). When that does not give a head that matches (below), the same on a
//!    square around the face detector's largest box, then on squares over the photo's
//!    upper part (the model sometimes misses a close-up or bald head in the whole photo).
//! 2. **The outline**: the segmentation again on a square 2.2 head depths wide around the
//!    head (3-6 photo pixels per cell); the edge of its largest component (the 0.5
//!    crossing between neighbouring cells, the normal down the probability's slope), each
//!    edge point then moved along its normal, within 1.5 cells, to the photo's strongest
//!    colour change (the lips and the nose's underside are smaller than a cell).
//! 3. **The generic head's profile** (its side silhouette, rasterised at 1 mm from the
//!    embedded model) aligned to the outline by a similarity (scale, the head's pitch,
//!    shift): started from the head's top, depth and front, then 40 rounds of iterative
//!    closest points with the worst 20 % of pairs left out (hair, collar). Both directions
//!    are tried: the better match is the direction, unless the face detector's box lies on
//!    the other side of the head and the matches differ by less than 1.6 times.
//!    A match worse than 8 mm on average (in generic-head units) is
//!    [`LandmarkError::NoProfile`].
//! 4. **The points**, in the aligned generic frame (upright, face forward): `nose_tip` the
//!    most forward point within 2.5 cm of the generic height; `nasion` the deepest point of
//!    the bridge below the chord from the brow to the nose tip, near the generic height;
//!    `upper_lip` / `lower_lip` the most forward points below; `subnasale` the deepest
//!    point between the nose tip and the upper lip; `chin` (gnathion) the outline's extreme
//!    in the generic silhouette's normal there; `head_top` the outline's top at the generic
//!    top's place less 1 cm of hair (kept within 2 cm of the generic proportion);
//!    `forehead` on the outline a third of the way from the nasion up to the head top;
//!    `back_of_head` on the outline at the generic height; `upper_forehead`, `crown`, `occiput_upper`
//!    the extremes in the generic normals there; `neck_front` / `neck_back` on the outline
//!    2.5 cm below the chin; `throat` the deepest point between the chin and the neck's
//!    front, `under_chin` the outline halfway between; `nape` the deepest point between the
//!    back of the head and the neck's back. The points inside the head (`eye_r_outer`,
//!    `nose_r_wing`, `mouth_r_corner`; `jaw_r_3`, `ear_top`, `ear_bottom`, `tragus`) are
//!    the generic head's, carried by a similarity fitted to the face's profile points (the
//!    first three) or to all the outline's (the rest).
//! 5. **The ear** is then looked for in the photo: a ring of the ear's size (width 0.55 of
//!    its height, open at the front where it joins the head) is slid up to 0.35 ear
//!    heights around that place, scoring the brightness step across the ring (the helix
//!    and lobe against what is behind them); the three ear points move with the best ring
//!    when it scores 15 % above the proportional place (else the ear is taken as under
//!    hair and stays). On the synthetic people this halves the ear's median error at
//!    0.6-1.5 m (0.113 to 0.055 inter-ocular distances; far photos 0.037 to 0.032).
//!
//! Confidence: `b = (1 - residual / 8 mm) x 1.2`, clamped to 0.3 ..= 1 (x 0.6 when the
//! direction is uncertain), times 0.85 for the profile's shape points (nose, lips, nasion,
//! chin), 0.6 for outline points placed by height or direction, 0.45 where hair may cover
//! the skull (head top, crown, back of the head, nape, neck's back), 0.35 for the face's
//! inside points (the eye corner, the nose's wing, the mouth's corner: carried from the
//! profile, they are off the midline, so the head's turn and perspective move them; the
//! eye's is the side view's least accurate point, 0.076 inter-ocular distances median, and
//! at 0.6 the fits were worse, 71 % of the exact points' gain kept against 73 %) and 0.5
//! for the jaw and the ear (as accurate as the outline's on far photos, 0.03-0.05
//! inter-ocular distances, but up to twice that at 0.6-1.5 m, where the jaw and ear are
//! nearer the camera than the profile).
//!
//! [`Models::view`] tells front from profile: the mesh's yaw under [`CLEARLY_FRONT_YAW_DEG`]
//! is a front photo, and so is one under [`FRONT_MAX_YAW_DEG`] whose outline is no clear
//! profile; otherwise the outline analysis decides the direction. [`Models::front`]
//! refuses a head turned that far ([`LandmarkError::ProfileAsFront`]), [`Models::side`] a
//! photo judged a front view ([`LandmarkError::FrontAsProfile`]).
//!
//! # Example
//!
//! ```no_run
//! use std::path::Path;
//! use omokage_landmarks::{Image, Models};
//!
//! // the converted models, as `omokage_data::Cache::face_models` leaves them in the cache
//! let dir = Path::new("face-models");
//! let models = Models::load(
//!     &dir.join("face_detection_short_range.onnx"),
//!     &dir.join("face_landmark.onnx"),
//!     &dir.join("selfie_segmentation.onnx"),
//! )?;
//! let (width, height) = (512, 512);
//! let rgb = vec![128u8; (width * height * 3) as usize]; // a decoded photo
//! let found = models.front(Image::new(width, height, &rgb)?)?;
//! let tip = &found.points["nose_tip"];
//! println!("nose tip at ({:.1}, {:.1}) px, confidence {:.2}", tip.x, tip.y, tip.confidence);
//! for w in &found.warnings {
//!     eprintln!("warning: {w}");
//! }
//! std::fs::write("front.points.json", found.to_points_json("front.jpg"))?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

#[cfg(test)]
mod debug;
#[cfg(test)]
mod tests {
    #[test]
    fn models_can_be_shared_between_threads() {
        fn send_sync<T: Send + Sync>() {}
        send_sync::<crate::Models>();
        send_sync::<crate::FrontPoints>();
    }

    #[test]
    fn front_point_names_are_the_generic_heads_front_points_in_order() {
        let model = omokage_generic_model::GenericModel::load().expect("embedded generic head");
        let theirs: Vec<&str> = model
            .feature_points_in(omokage_generic_model::View::Front)
            .map(|p| p.name.as_str())
            .collect();
        assert_eq!(theirs, crate::FRONT_POINT_NAMES);
    }
}
mod detect;
mod drawn;
mod matte;
mod mesh;
mod points;
mod sample;
mod side;

pub use drawn::{
    DRAWN_MIN_FLAT, DRAWN_MIN_PALETTE, DRAWN_MIN_STEPS, GREY_MIN_SHARE, INKED_MIN_FLAT,
    INKED_MIN_STEPS, PhotoLook,
};
pub use matte::Matte;
pub use side::{
    CLEAR_PROFILE_MM, CLEARLY_FRONT_YAW_DEG, FRONT_MAX_YAW_DEG, Facing, Found,
    MIN_PROFILE_DEPTH_PX, PhotoView, SIDE_OUTLINE_POINT_NAMES, SIDE_POINT_NAMES, SidePoints,
    ViewGuess, ViewKind,
};

use std::collections::BTreeMap;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use tract_onnx::prelude::*;

use detect::{ANCHORS, DETECTOR_SIDE, Detection, REGRESSOR_WIDTH};
use mesh::{Crop, MESH_POINTS, MESH_SIDE};
use sample::{Affine, Border};

/// Side of the segmentation model's square input (and output), pixels.
pub(crate) const SEGMENTATION_SIDE: usize = 256;

/// Smallest accepted image side, pixels.
pub const MIN_IMAGE_SIDE_PX: u32 = 80;
/// Largest accepted image side, pixels (as in a points file).
pub const MAX_IMAGE_SIDE_PX: u32 = 65_535;
/// Smallest accepted face: the detection box's width, photo pixels.
pub const MIN_FACE_WIDTH_PX: f64 = 80.0;
/// Smallest detector score that counts as a face (MediaPipe's default).
pub const MIN_DETECTION_SCORE: f64 = 0.5;
/// Smallest face-mesh presence score (sigmoid of its logit) accepted (MediaPipe's).
pub const MIN_PRESENCE_SCORE: f64 = 0.5;

/// An RGB photo borrowed from the caller: 8 bits per channel, rows top to bottom, no padding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Image<'a> {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width * height * 3` bytes: R, G, B of each pixel, row by row.
    pub rgb: &'a [u8],
}

impl<'a> Image<'a> {
    /// An image, checking that `rgb` holds exactly `width * height` RGB pixels.
    ///
    /// ```
    /// use omokage_landmarks::{Image, LandmarkError};
    ///
    /// let rgb = vec![0u8; 4 * 2 * 3];
    /// assert!(Image::new(4, 2, &rgb).is_ok());
    /// assert!(matches!(Image::new(4, 3, &rgb), Err(LandmarkError::BadImage { len: 24, .. })));
    /// ```
    pub fn new(width: u32, height: u32, rgb: &'a [u8]) -> Result<Self, LandmarkError> {
        let img = Image { width, height, rgb };
        img.check_layout()?;
        Ok(img)
    }

    fn check_layout(&self) -> Result<(), LandmarkError> {
        let expected = self.width as u64 * self.height as u64 * 3;
        if self.rgb.len() as u64 != expected {
            return Err(LandmarkError::BadImage {
                width: self.width,
                height: self.height,
                len: self.rgb.len(),
            });
        }
        Ok(())
    }
}

/// Why no points were found.
#[derive(Debug, thiserror::Error)]
pub enum LandmarkError {
    /// A model file could not be read, is not the expected model, or tract refused it.
    #[error("face model {path}: {message}")]
    Model {
        /// The model file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The RGB buffer does not match the stated size.
    #[error("image {width} x {height} needs {} bytes of RGB, got {len}", *width as u64 * *height as u64 * 3)]
    BadImage {
        /// Stated width, pixels.
        width: u32,
        /// Stated height, pixels.
        height: u32,
        /// Bytes given.
        len: usize,
    },
    /// The image is smaller than [`MIN_IMAGE_SIDE_PX`] or larger than [`MAX_IMAGE_SIDE_PX`].
    #[error(
        "the image is {width} x {height} px: each side must be {MIN_IMAGE_SIDE_PX} ..= {MAX_IMAGE_SIDE_PX} px"
    )]
    ImageSize {
        /// Width, pixels.
        width: u32,
        /// Height, pixels.
        height: u32,
    },
    /// The detector found no face.
    #[error(
        "no face found in the {width} x {height} px photo (best detector score {best_score:.2}, {MIN_DETECTION_SCORE} needed)"
    )]
    NoFace {
        /// Photo width, pixels.
        width: u32,
        /// Photo height, pixels.
        height: u32,
        /// Best score of any anchor, 0..1.
        best_score: f64,
    },
    /// The (largest) face is too small for reliable points.
    #[error(
        "the face is {width_px:.0} px wide, less than {MIN_FACE_WIDTH_PX} px: use a larger photo or one taken closer"
    )]
    FaceTooSmall {
        /// Width of the detection box, photo pixels.
        width_px: f64,
    },
    /// The face mesh does not see a face in the detected box: a drawing, an animal, a
    /// profile given as a front photo, a face covered by something.
    #[error(
        "the face mesh does not see a front face (presence {presence:.2}, {MIN_PRESENCE_SCORE} needed; detector score {detection_score:.2}): is it a real face seen from the front?"
    )]
    NotAFace {
        /// Face-presence score, 0..1.
        presence: f64,
        /// Detector score of the face, 0..1.
        detection_score: f64,
    },
    /// A front photo was asked for, but the photo shows a profile (or a head turned far to
    /// one side).
    #[error(
        "this looks like a profile, not a front photo ({reason}): give it as the side photo (`--view side`), or take the front photo facing the camera"
    )]
    ProfileAsFront {
        /// What showed it.
        reason: String,
    },
    /// A side photo was asked for, but the photo shows a face from the front.
    #[error(
        "this looks like a front photo, not a profile (the face mesh sees both eyes, head turned {yaw_deg:.0} degrees): give it as the front photo (`--view front`), or take the side photo from the person's side"
    )]
    FrontAsProfile {
        /// Yaw of the head estimated from the mesh, degrees.
        yaw_deg: f64,
    },
    /// No head outline was found in a side photo (no person, or the head is cut off).
    #[error("no head profile found in the {width} x {height} px photo: {reason}")]
    NoProfile {
        /// Photo width, pixels.
        width: u32,
        /// Photo height, pixels.
        height: u32,
        /// What was missing.
        reason: String,
    },
    /// The selfie segmentation does not tell the person from the background clearly enough
    /// for a matte ([`Models::matte`]).
    #[error("the person is not told clearly from the background: {reason}")]
    UnclearMatte {
        /// What was unclear.
        reason: String,
    },
    /// tract failed while running a model, or a model gave non-finite numbers.
    #[error("face model {model}: {message}")]
    Inference {
        /// Which model.
        model: &'static str,
        /// What went wrong.
        message: String,
    },
}

/// The front-view feature points, in the order of the generic head's list
/// (`assets/generic-head/head.json`). [`FrontPoints::points`] has every one of them.
pub const FRONT_POINT_NAMES: [&str; 32] = [
    "eye_l_inner",
    "eye_l_outer",
    "eye_r_inner",
    "eye_r_outer",
    "brow_l_inner",
    "brow_l_outer",
    "brow_l_top",
    "brow_r_inner",
    "brow_r_outer",
    "brow_r_top",
    "nose_tip",
    "nose_l_wing",
    "nose_r_wing",
    "subnasale",
    "mouth_l_corner",
    "mouth_r_corner",
    "upper_lip",
    "lower_lip",
    "chin",
    "jaw_l_1",
    "jaw_l_2",
    "jaw_l_3",
    "cheekbone_l",
    "temple_l",
    "jaw_r_1",
    "jaw_r_2",
    "jaw_r_3",
    "cheekbone_r",
    "temple_r",
    "neck_l",
    "neck_r",
    "head_top",
];

/// How a point was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// A mesh point, or the midpoint of two (eyes, brows, nose, mouth).
    Mesh,
    /// Interpolated along the mesh's face oval (chin, jaw, cheekbones, temples).
    Outline,
    /// Found on the selfie segmentation's silhouette (head top, neck).
    Silhouette,
    /// Placed by the generic head's proportions because the silhouette did not show it.
    Proportions,
    /// Found on the profile outline of a side photo by its shape (nose tip, nasion, lips,
    /// chin, forehead, back of the head, neck).
    Profile,
    /// Placed inside a side photo's head by the profile's proportions (eye, nose wing,
    /// mouth corner, jaw, ear).
    Inside,
}

/// One named point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// Photo x, pixels to the right of the left edge (pixel centres at `i + 0.5`).
    pub x: f64,
    /// Photo y, pixels down from the top edge (pixel centres at `j + 0.5`).
    pub y: f64,
    /// How much to trust it, 0..1: at most 0.95 on the mesh, lower on the outline, at most
    /// 0.45 for points estimated from the silhouette, 0.25 from proportions alone.
    pub confidence: f64,
    /// How it was found.
    pub source: Source,
}

/// Something the caller should know about a result that was still given.
#[derive(Debug, Clone, PartialEq)]
pub enum Warning {
    /// The detector found several faces; the largest was used.
    SeveralFaces {
        /// Faces found.
        faces: usize,
    },
    /// The head is turned left or right; the points assume a front view.
    Turned {
        /// Yaw estimated from the mesh's depth, degrees (positive: the subject's left side
        /// is farther from the camera).
        yaw_deg: f64,
    },
    /// The head is tilted sideways in the picture (face fit aligns the photo without
    /// rotation).
    Tilted {
        /// Angle of the eye line from the horizontal, degrees (positive: clockwise on screen).
        roll_deg: f64,
    },
    /// The silhouette did not show this point; it was placed by proportions.
    NoSilhouette {
        /// The point's name.
        point: &'static str,
    },
    /// The head's silhouette reaches the photo's top edge: the top of the head is cut off
    /// and the points there are guesses.
    CutOff,
    /// The side photo's profile matches the generic head's almost as well facing either way:
    /// the direction may be wrong (the confidences are lowered).
    FacingUncertain,
    /// The point fell outside the photo and was moved onto its edge (confidence at most 0.1).
    OutsidePhoto {
        /// The point's name.
        point: &'static str,
    },
    /// The face looks drawn, not photographed (flat fills, a few colours: a drawing, a
    /// cartoon, a rendered character): the points may be wrong and the head is not a
    /// person's. See [`PhotoLook`].
    LooksDrawn {
        /// The face region's measures.
        look: PhotoLook,
    },
    /// The photo has no colour: the head's texture will be grey.
    NoColour,
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Warning::SeveralFaces { faces } => {
                write!(f, "{faces} faces found: the largest was used")
            }
            Warning::Turned { yaw_deg } => write!(
                f,
                "the head is turned by about {:.0} degrees: a front photo should face the camera",
                yaw_deg.abs()
            ),
            Warning::Tilted { roll_deg } => write!(
                f,
                "the head is tilted by about {:.0} degrees: the eyes should be level",
                roll_deg.abs()
            ),
            Warning::NoSilhouette { point } => write!(
                f,
                "{point}: not found on the person's silhouette, placed by the face's proportions"
            ),
            Warning::CutOff => write!(
                f,
                "the head reaches the photo's top edge: leave some space above the head"
            ),
            Warning::FacingUncertain => write!(
                f,
                "the profile's direction is uncertain: check that the points are on the face's side"
            ),
            Warning::OutsidePhoto { point } => {
                write!(f, "{point}: outside the photo, moved onto its edge")
            }
            Warning::LooksDrawn { look } => write!(
                f,
                "the face looks drawn, not photographed ({:.0} % flat pixels, {:.0} % in 4 \
                 colours, {:.1} % on hard edges): the points may be wrong and the head will \
                 not be a real person's",
                100.0 * look.flat,
                100.0 * look.palette,
                100.0 * look.steps
            ),
            Warning::NoColour => write!(
                f,
                "the photo has no colour: the head's texture will be grey"
            ),
        }
    }
}

/// The result of [`Models::front`].
#[derive(Debug, Clone)]
pub struct FrontPoints {
    /// `[width, height]` of the photo, pixels.
    pub image_size: [u32; 2],
    /// Every name of [`FRONT_POINT_NAMES`] with its point.
    pub points: BTreeMap<&'static str, Point>,
    /// Faces the detector found (the largest was used).
    pub faces: usize,
    /// The detector's score of the face used, 0..1.
    pub detection_score: f64,
    /// The face mesh's face-presence score, 0..1.
    pub presence_score: f64,
    /// The detection box of the face used, `[left, top, right, bottom]`, photo pixels.
    pub face_box: [f64; 4],
    /// The 468 points of MediaPipe's face mesh, photo pixels `[x, y, z]` (z: relative depth
    /// in the same scale, negative toward the camera).
    pub mesh: Vec<[f64; 3]>,
    /// What the caller should know (several faces, a turned or tilted head, points placed
    /// by proportions).
    pub warnings: Vec<Warning>,
}

impl FrontPoints {
    /// The point named `name`, if it is a front-view name.
    pub fn get(&self, name: &str) -> Option<&Point> {
        self.points.get(name)
    }

    /// The points as a points file for face fit, with the confidences beside them:
    /// `{ "photo", "image_size", "view": "front", "points": { name: [x, y] },
    /// "confidence": { name: c } }` (pixels to 0.01, confidences to 0.001).
    pub fn to_points_json(&self, photo: &str) -> String {
        points_json(photo, self.image_size, "front", &self.points, &[])
    }
}

/// A points file (face fit's format) with a `confidence` object beside `points`.
pub(crate) fn points_json(
    photo: &str,
    image_size: [u32; 2],
    view: &str,
    found: &BTreeMap<&'static str, Point>,
    outline: &[[f64; 2]],
) -> String {
    let round = |v: f64, k: f64| (v * k).round() / k;
    let points: BTreeMap<&str, [f64; 2]> = found
        .iter()
        .map(|(&n, p)| (n, [round(p.x, 100.0), round(p.y, 100.0)]))
        .collect();
    let confidence: BTreeMap<&str, f64> = found
        .iter()
        .map(|(&n, p)| (n, round(p.confidence, 1000.0)))
        .collect();
    /// The file's fields, in the order face fit writes them.
    #[derive(serde::Serialize)]
    struct File<'a> {
        photo: &'a str,
        image_size: [u32; 2],
        view: &'a str,
        points: BTreeMap<&'a str, [f64; 2]>,
        confidence: BTreeMap<&'a str, f64>,
        #[serde(skip_serializing_if = "Vec::is_empty")]
        outline: Vec<[f64; 2]>,
    }
    let [w, h] = image_size.map(f64::from);
    let file = File {
        photo,
        image_size,
        view,
        points,
        confidence,
        outline: outline
            .iter()
            .map(|p| {
                [
                    round(p[0].clamp(0.0, w), 10.0),
                    round(p[1].clamp(0.0, h), 10.0),
                ]
            })
            .collect(),
    };
    // Strings and finite numbers always serialise.
    serde_json::to_string_pretty(&file).unwrap_or_default()
}

type Plan = Arc<TypedRunnableModel>;

/// The three MediaPipe models, loaded and optimised once; [`Models::front`] can be called any
/// number of times (and from several threads).
#[derive(Debug, Clone)]
pub struct Models {
    detector: Plan,
    mesh: Plan,
    segmentation: Plan,
}

/// Loads an ONNX model with a fixed `[1, side_h, side_w, 3]` input and checks the element
/// counts of its outputs.
fn load_model(path: &Path, input: [usize; 4], outputs: &[usize]) -> Result<Plan, LandmarkError> {
    let err = |message: String| LandmarkError::Model {
        path: path.to_path_buf(),
        message,
    };
    if !path.is_file() {
        return Err(err("not found (or not a file)".into()));
    }
    let plan = tract_onnx::onnx()
        .model_for_path(path)
        .and_then(|m| m.with_input_fact(0, f32::fact(input).into()))
        .and_then(|m| m.into_optimized())
        .and_then(|m| {
            let mut got = Vec::new();
            for i in 0..m.outputs.len() {
                let fact = m.output_fact(i)?;
                got.push(
                    fact.shape
                        .as_concrete()
                        .map(|s| s.iter().product::<usize>()),
                );
            }
            let want: Vec<_> = outputs.iter().map(|&n| Some(n)).collect();
            if got != want {
                return Err(TractError::msg(format!(
                    "outputs of {got:?} elements, expected {want:?}: not the expected model"
                )));
            }
            m.into_runnable()
        })
        .map_err(|e| err(format!("{e:#}")))?;
    Ok(plan)
}

/// Runs a plan on one NHWC input and returns its outputs as float vectors, in the order of
/// `sizes` (their element counts, all different).
fn run(
    plan: &Plan,
    model: &'static str,
    shape: [usize; 4],
    data: &[f32],
    sizes: &[usize],
) -> Result<Vec<Vec<f32>>, LandmarkError> {
    let fail = |message: String| LandmarkError::Inference { model, message };
    let err = |e: TractError| fail(format!("{e:#}"));
    let input = Tensor::from_shape(&shape, data).map_err(err)?;
    let outputs = plan.run(tvec!(input.into())).map_err(err)?;
    let mut got = Vec::with_capacity(outputs.len());
    for o in outputs.iter() {
        let v = o
            .try_as_plain_ram()
            .and_then(|p| p.as_slice::<f32>().map(|s| s.to_vec()))
            .map_err(err)?;
        if v.iter().any(|x| !x.is_finite()) {
            return Err(fail("non-finite output".into()));
        }
        got.push(v);
    }
    let mut out = Vec::with_capacity(sizes.len());
    for &n in sizes {
        let k = got.iter().position(|v| v.len() == n).ok_or_else(|| {
            let lens: Vec<_> = got.iter().map(Vec::len).collect();
            fail(format!("outputs of {lens:?} elements, none of {n}"))
        })?;
        out.push(got.swap_remove(k));
    }
    Ok(out)
}

/// The raw findings of [`Models::analyse`], before the named points.
#[derive(Debug, Clone)]
pub(crate) struct Analysis {
    pub image_size: [u32; 2],
    pub faces: Vec<Detection>,
    pub face: Detection,
    pub mesh: Vec<[f64; 3]>,
    pub presence: f64,
    pub mask: Mask,
}

/// The face the detector and the mesh found.
#[derive(Debug, Clone)]
pub(crate) struct FoundFace {
    pub faces: Vec<Detection>,
    pub face: Detection,
    pub mesh: Vec<[f64; 3]>,
    pub presence: f64,
}

/// The person probability of the selfie segmentation, on its 256 x 256 grid stretched over
/// the photo.
#[derive(Debug, Clone)]
pub(crate) struct Mask {
    /// Person probability per mask cell, row by row, [`SEGMENTATION_SIDE`] square.
    pub prob: Vec<f32>,
    /// Photo position of the mask's top-left corner, pixels.
    pub origin: [f64; 2],
    /// Photo pixels per mask pixel, x and y.
    pub scale: [f64; 2],
}

impl Mask {
    /// Bilinear person probability at photo position `(x, y)` (pixels); 0 outside the photo.
    pub fn at(&self, x: f64, y: f64) -> f64 {
        let n = SEGMENTATION_SIDE;
        let (u, v) = (
            (x - self.origin[0]) / self.scale[0],
            (y - self.origin[1]) / self.scale[1],
        );
        if !(0.0..=n as f64).contains(&u) || !(0.0..=n as f64).contains(&v) {
            return 0.0;
        }
        let fu = (u - 0.5).clamp(0.0, n as f64 - 1.0);
        let fv = (v - 0.5).clamp(0.0, n as f64 - 1.0);
        let (i0, j0) = (fu.floor() as usize, fv.floor() as usize);
        let (i1, j1) = ((i0 + 1).min(n - 1), (j0 + 1).min(n - 1));
        let (tu, tv) = (fu - i0 as f64, fv - j0 as f64);
        let p = |i: usize, j: usize| self.prob[j * n + i] as f64;
        let top = p(i0, j0) * (1.0 - tu) + p(i1, j0) * tu;
        let bottom = p(i0, j1) * (1.0 - tu) + p(i1, j1) * tu;
        top * (1.0 - tv) + bottom * tv
    }
}

impl Models {
    /// Loads the converted MediaPipe models (see `crates/data/src/convert_tflite.md`):
    /// `face_detection_short_range.onnx`, `face_landmark.onnx`, `selfie_segmentation.onnx`.
    pub fn load(
        detector: &Path,
        mesh: &Path,
        segmentation: &Path,
    ) -> Result<Models, LandmarkError> {
        Ok(Models {
            detector: load_model(
                detector,
                [1, DETECTOR_SIDE, DETECTOR_SIDE, 3],
                &[ANCHORS * REGRESSOR_WIDTH, ANCHORS],
            )?,
            mesh: load_model(mesh, [1, MESH_SIDE, MESH_SIDE, 3], &[MESH_POINTS * 3, 1])?,
            segmentation: load_model(
                segmentation,
                [1, SEGMENTATION_SIDE, SEGMENTATION_SIDE, 3],
                &[SEGMENTATION_SIDE * SEGMENTATION_SIDE],
            )?,
        })
    }

    /// Finds the front-view feature points of the largest face in a front photo.
    ///
    /// A face turned [`FRONT_MAX_YAW_DEG`] or more is refused as a profile
    /// ([`LandmarkError::ProfileAsFront`]).
    pub fn front(&self, image: Image<'_>) -> Result<FrontPoints, LandmarkError> {
        match self.find_face(&image) {
            Ok(face) => self.front_from(&image, face),
            // No front face: say so if the photo is a profile.
            Err(e @ (LandmarkError::NoFace { .. } | LandmarkError::NotAFace { .. })) => {
                Err(match self.profile_facing(&image) {
                    Some(facing) => LandmarkError::ProfileAsFront {
                        reason: format!(
                            "no face seen from the front; the head's outline is a profile facing {}",
                            facing.word()
                        ),
                    },
                    None => e,
                })
            }
            Err(e) => Err(e),
        }
    }

    /// The front points from a face already found in `image` (the segmentation and the
    /// named points).
    pub(crate) fn front_from(
        &self,
        image: &Image<'_>,
        face: FoundFace,
    ) -> Result<FrontPoints, LandmarkError> {
        let yaw = points::mesh_yaw_deg(&face.mesh);
        if yaw.abs() >= FRONT_MAX_YAW_DEG {
            return Err(LandmarkError::ProfileAsFront {
                reason: format!(
                    "the face mesh sees the head turned {:.0} degrees",
                    yaw.abs()
                ),
            });
        }
        let (w, h) = (image.width, image.height);
        let a = Analysis {
            image_size: [w, h],
            mask: self.segment(image, [0.0, 0.0], [w as f64, h as f64])?,
            faces: face.faces,
            face: face.face,
            mesh: face.mesh,
            presence: face.presence,
        };
        let (points, mut pose_warnings) = points::front_points(&a);
        let mut warnings = Vec::new();
        if a.faces.len() > 1 {
            warnings.push(Warning::SeveralFaces {
                faces: a.faces.len(),
            });
        }
        warnings.append(&mut pose_warnings);
        let [cx, cy] = a.face.centre;
        let [fw, fh] = a.face.size;
        // The detector's box spans brows to mouth: its inner 80 % is the face's skin.
        let inner = [cx - 0.4 * fw, cy - 0.4 * fh, cx + 0.4 * fw, cy + 0.4 * fh];
        warnings.extend(drawn::warning(image.rgb, w, h, inner));
        Ok(FrontPoints {
            image_size: [w, h],
            points,
            faces: a.faces.len(),
            detection_score: a.face.score,
            presence_score: a.presence,
            face_box: [cx - fw / 2.0, cy - fh / 2.0, cx + fw / 2.0, cy + fh / 2.0],
            mesh: a.mesh,
            warnings,
        })
    }

    /// Detector, mesh and segmentation on a photo (for the debug overlays).
    #[cfg(test)]
    pub(crate) fn analyse(&self, img: Image<'_>) -> Result<Analysis, LandmarkError> {
        let face = self.find_face(&img)?;
        let (w, h) = (img.width, img.height);
        let mask = self.segment(&img, [0.0, 0.0], [w as f64, h as f64])?;
        Ok(Analysis {
            image_size: [w, h],
            faces: face.faces,
            face: face.face,
            mesh: face.mesh,
            presence: face.presence,
            mask,
        })
    }

    /// Checks the image's size.
    fn check_image(img: &Image<'_>) -> Result<(), LandmarkError> {
        img.check_layout()?;
        let (w, h) = (img.width, img.height);
        let side_ok = |s: u32| (MIN_IMAGE_SIDE_PX..=MAX_IMAGE_SIDE_PX).contains(&s);
        if !side_ok(w) || !side_ok(h) {
            return Err(LandmarkError::ImageSize {
                width: w,
                height: h,
            });
        }
        Ok(())
    }

    /// Detector and mesh (twice) on a photo: the largest face and its 468 points.
    pub(crate) fn find_face(&self, img: &Image<'_>) -> Result<FoundFace, LandmarkError> {
        Self::check_image(img)?;
        let (w, h) = (img.width, img.height);
        let (faces, best_score) = self.detect(img)?;
        let Some(face) = faces
            .iter()
            .max_by(|a, b| (a.size[0] * a.size[1]).total_cmp(&(b.size[0] * b.size[1])))
            .cloned()
        else {
            return Err(LandmarkError::NoFace {
                width: w,
                height: h,
                best_score,
            });
        };
        if face.size[0] < MIN_FACE_WIDTH_PX {
            return Err(LandmarkError::FaceTooSmall {
                width_px: face.size[0],
            });
        }

        // Mesh.
        // Mesh: first on the detection's crop, then again on the crop the first mesh gives
        // (level with its eye corners, around all its points), as MediaPipe does from the
        // second video frame on: the detector's eye keypoints are only roughly level.
        let first = Crop::from_detection(&face);
        let (first_mesh, presence) = self.run_mesh(img, &first)?;
        if presence < MIN_PRESENCE_SCORE {
            return Err(LandmarkError::NotAFace {
                presence,
                detection_score: face.score,
            });
        }
        let crop = mesh::crop_from_mesh(&first_mesh);
        let (mesh, second_presence) = self.run_mesh(img, &crop)?;
        let presence = presence.min(second_presence);
        if presence < MIN_PRESENCE_SCORE {
            return Err(LandmarkError::NotAFace {
                presence,
                detection_score: face.score,
            });
        }

        Ok(FoundFace {
            faces,
            face,
            mesh,
            presence,
        })
    }

    /// The face detector on the whole photo: the faces found (after non-maximum suppression)
    /// and the best score of any anchor. When the whole photo shows no face, the detector
    /// runs again on squares of half the photo's shorter side over its upper two thirds
    /// (the short-range model misses faces under about a sixth of its input's width).
    pub(crate) fn detect(&self, img: &Image<'_>) -> Result<(Vec<Detection>, f64), LandmarkError> {
        let (faces, best) = self.detect_in(img, &detect::letterbox(img.width, img.height))?;
        if !faces.is_empty() {
            return Ok((faces, best));
        }
        let (w, h) = (img.width as f64, img.height as f64);
        let side = 0.5 * w.min(h);
        let step = side / DETECTOR_SIDE as f64;
        let mut all = Vec::new();
        let mut best_all = best;
        for fy in [0.0, 0.3, 0.6] {
            for fx in [0.0, 0.5, 1.0] {
                let origin = [fx * (w - side), fy * (h - side)];
                let map = Affine {
                    origin,
                    du: [step, 0.0],
                    dv: [0.0, step],
                };
                let (found, b) = self.detect_in(img, &map)?;
                best_all = best_all.max(b);
                all.extend(found);
            }
        }
        Ok((detect::weighted_nms(all), best_all))
    }

    /// The face detector on the part of the photo that `map` puts into its input.
    fn detect_in(
        &self,
        img: &Image<'_>,
        map: &Affine,
    ) -> Result<(Vec<Detection>, f64), LandmarkError> {
        let input = sample::resample(
            img,
            DETECTOR_SIDE,
            DETECTOR_SIDE,
            map,
            Border::Black,
            1.0 / 127.5,
            -1.0,
        );
        let out = run(
            &self.detector,
            "face detector",
            [1, DETECTOR_SIDE, DETECTOR_SIDE, 3],
            &input,
            &[ANCHORS * REGRESSOR_WIDTH, ANCHORS],
        )?;
        let (candidates, best_score) = detect::decode(&out[0], &out[1], map, MIN_DETECTION_SCORE);
        Ok((detect::weighted_nms(candidates), best_score))
    }

    /// The selfie segmentation of the photo's rectangle from `origin` (photo pixels) of
    /// `size` (pixels), stretched into the model's square; outside the photo reads the
    /// nearest edge pixel.
    pub(crate) fn segment(
        &self,
        img: &Image<'_>,
        origin: [f64; 2],
        size: [f64; 2],
    ) -> Result<Mask, LandmarkError> {
        let n = SEGMENTATION_SIDE;
        let scale = [size[0] / n as f64, size[1] / n as f64];
        let map = Affine {
            origin,
            du: [scale[0], 0.0],
            dv: [0.0, scale[1]],
        };
        let input = sample::resample(img, n, n, &map, Border::Replicate, 1.0 / 255.0, 0.0);
        let mut out = run(
            &self.segmentation,
            "selfie segmentation",
            [1, n, n, 3],
            &input,
            &[n * n],
        )?;
        Ok(Mask {
            prob: out.swap_remove(0),
            origin,
            scale,
        })
    }

    fn run_mesh(
        &self,
        img: &Image<'_>,
        crop: &Crop,
    ) -> Result<(Vec<[f64; 3]>, f64), LandmarkError> {
        let n = MESH_SIDE;
        let input = sample::warp(img, n, n, &crop.map(n), Border::Replicate, 1.0 / 255.0, 0.0);
        let out = run(
            &self.mesh,
            "face mesh",
            [1, n, n, 3],
            &input,
            &[MESH_POINTS * 3, 1],
        )?;
        Ok((
            mesh::to_photo(&out[0], crop),
            detect::sigmoid(out[1][0] as f64),
        ))
    }
}
