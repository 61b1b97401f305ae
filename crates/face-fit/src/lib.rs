//! Deforming the generic head to a person from two photos (paper section 4.2, eq. 2-5).
//!
//! 1. Per photo, the generic model's feature points are projected onto the photo's plane
//!    (front: xy, side: yz) and aligned to the marked points by a scale and a translation
//!    (weak perspective, least squares). The marked points are mapped back into model units
//!    with that alignment, so the fitted head keeps the generic model's overall size (photos
//!    carry no absolute scale). The side photo's scale is not fitted on its own: it is the
//!    front photo's times the ratio of the image heights of the points marked in both (nose,
//!    lips, chin, ...), so a deeper or longer head stays deeper or longer instead of each
//!    view being normalised to the generic spread separately. With
//!    [`Projection::Perspective`] (the default) the side camera's magnification follows the
//!    front camera's instead: the points marked in both photos must back-project to the
//!    heights the front camera gives them ([`camera::CameraPrior::heights`]).
//! 2. The feature points' displacements `U_fea^i` in that plane are interpolated to every
//!    vertex with radial basis functions `f(r) = exp(-K r)` over 3D distances between
//!    generic-model vertices: solve `U_fea^k = sum_i f(r_ik) u^i` (eq. 3, an m x m system),
//!    then `U^j = sum_i f(r_ij) u^i` (eq. 2). See [`Rbf`]. By default ([`Method::Smooth`])
//!    eq. 3 gets a smoothing term, `U_fea^k = sum_i f(r_ik) u^i + lambda_k u^k`, so the field
//!    meets each point only as far as its neighbours agree ([`Method::Rbf`]: exactly).
//!    A side photo's outline adds targets on the generic head's profile contour, a front
//!    photo's on the face's edge (see [`outline`]).
//! 3. Front gives `(x_front, y_front)`, side `(y_side, z_side)`; combined by eq. 5:
//!    `x = x_front`, `y = (y_front + y_side) / 2`, `z = z_side`. With a front photo only,
//!    `y = y_front` and z stays the generic model's.
//!
//! # Shape prior
//!
//! Before step 2 (not with [`Method::Rbf`], the paper's method alone), the generic model's
//! shape space ([`GenericModel::shape_space`]: 32 principal components of the CC0 MakeHuman
//! phenotype and head modifier targets, without the whole head's shift, turn and scale) is
//! fitted to the marked points of both photos at once: ridge regression, the posterior mean
//! under the space's N(0, 1) prior with point noise [`SHAPE_NOISE_M`], with a free affine
//! map per photo plane that is not kept (the field's affine term carries it), and scaled
//! down when the space explains little of the points' deviation ([`SPACE_EXPLAINS_ALL`]: a
//! head unlike the targets the space was made from). The head so
//! shaped replaces the generic one as the base of the displacements: the radial basis
//! functions interpolate only what the space leaves, so a wider jaw or a longer face moves
//! the whole region the way heads vary rather than only near each point. A fold the shape
//! or a generic mouth shape would leave (a sliver at an eye corner, in front of an ear) is
//! relaxed locally afterwards (see [`turned_triangles`]). [`FitOptions::shape_space`]
//! switches the prior off.
//!
//! `K` defaults to [`DEFAULT_K_TIMES_HEAD_HEIGHT`] / head height (see [`default_k`]): the
//! influence of a feature point falls to 1/e at about a sixth of the head's height
//! (≈ 3.8 cm on the generic head), about the spacing of the feature points. Its effect on
//! the 20 synthetic people of the ground-truth test (tests/ground_truth.rs; mean reduction
//! of the vertex error against the generic head, front + side, with / without the affine
//! term): K x height 2: 28 / 29 %, 4: 29 / 29 %, 6: 30 / 28 %, 10: 29 / 24 %, 16: 26 / 17 %.
//! A small K spreads each point's displacement over the whole head (smooth, but local
//! features blur into their surroundings); a large one keeps it local and, without the
//! affine term, lets everything between the points fall back to the generic shape.
//!
//! The eyeballs are the exception: each moves rigidly by the field's mean over it, so the
//! eyes stay round (see [`FittedHead::positions`]).
//!
//! Mouth shapes are deformed by the same displacement field: a shape's vertex at `p + d`
//! (generic neutral `p`, generic delta `d`) goes to `p + d + U(p + d)`, so its fitted delta is
//! `d + U(p + d) - U(p)` (the field evaluated at the shaped position; for a smooth field this
//! is the delta carried through the field's local Jacobian).
//!
//! The side photo's reference is the subject's right profile with the face toward the
//! image's right; a left profile (face toward the left) is detected from the nose tip and the
//! back of the head and mirrored. Side points off the midline (the ear) are also applied to
//! their mirror vertices, so both ears follow.

pub mod camera;
mod folds;
pub mod outline;
mod prior;

use std::collections::{BTreeMap, HashSet};

pub use camera::{Camera, CameraPrior, DEFAULT_DISTANCE_M};
pub use folds::{COLLAPSED_AREA, SLIVER_AREA, turned_triangles};
pub use omokage_generic_model::View;
use omokage_generic_model::{GenericModel, Material, MouthShape};
pub use prior::{
    DETECTED_FRONT_NOISE_FACTOR, DETECTED_SIDE_NOISE_FACTOR, SHAPE_NOISE_M, SPACE_EXPLAINS_ALL,
    SPACE_EXPLAINS_NOTHING,
};

/// `K * head height` of the default interpolation constant.
pub const DEFAULT_K_TIMES_HEAD_HEIGHT: f64 = 6.0;
/// Largest image side accepted in a points file, pixels.
pub const MAX_IMAGE_SIDE: u32 = 65_535;
/// Two marked points closer than this (pixels) are "coincident".
pub const MIN_POINT_DISTANCE_PX: f64 = 0.5;
/// Largest accepted condition number of the interpolation system.
pub const MAX_CONDITION: f64 = 1e12;
/// Largest accepted RMS residual of the scale + translation alignment, as a fraction of the
/// RMS spread of the generic feature points: beyond it the points do not describe a face.
pub const MAX_RELATIVE_ALIGNMENT_RESIDUAL: f64 = 0.35;

/// Largest accepted RMS misfit between the heights of the points marked in both photos (after
/// the side photo's scale and offset), as a fraction of their RMS spread. A head pitched by
/// 15 degrees between the photos gives about 0.1; 0.2 is a 2x longer lower face.
pub const MAX_RELATIVE_HEIGHT_MISFIT: f64 = 0.2;

/// Why a fit (or a points file) was refused.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    #[error("points file is not valid JSON: {0}")]
    Json(#[from] serde_json::Error),
    #[error("points file: image size {0} x {1} is not in 1..={MAX_IMAGE_SIDE}")]
    BadImageSize(u32, u32),
    #[error("points file: focal_px = {0} is not a focal length (a positive number of pixels)")]
    BadFocal(f64),
    #[error("point {name} = ({x}, {y}) is not a finite pixel position")]
    NotFinite { name: String, x: f64, y: f64 },
    #[error("point {name} = ({x:.1}, {y:.1}) is outside the {w} x {h} image")]
    OutsideImage {
        name: String,
        x: f64,
        y: f64,
        w: u32,
        h: u32,
    },
    #[error("points {a} and {b} coincide (less than {MIN_POINT_DISTANCE_PX} px apart)")]
    Coincident { a: String, b: String },
    #[error("confidence of {name} = {value} is not a number in 0..=1")]
    BadConfidence { name: String, value: f64 },
    #[error("a confidence is given for {name}, which is not among the points")]
    ConfidenceWithoutPoint { name: String },
    #[error("{view:?} points file lacks the point {name}")]
    MissingPoint { view: View, name: String },
    #[error("{view:?} points file has an unknown point {name}")]
    UnknownPoint { view: View, name: String },
    #[error("expected a {expected:?} points file, got {got:?}")]
    WrongView { expected: View, got: View },
    #[error("contradictory points: {0}")]
    Contradictory(String),
    #[error("generic feature points {a} and {b} coincide in 3D")]
    CoincidentModelPoints { a: String, b: String },
    #[error("the interpolation system is singular")]
    Singular,
    #[error("the interpolation system is ill-conditioned (condition number {0:.3e})")]
    IllConditioned(f64),
    #[error("K must be positive and finite, got {0}")]
    BadK(f64),
    #[error("the smoothing must be a number >= 0, got {0}")]
    BadSmoothing(f64),
    #[error("the generic head's shape space: {0}")]
    ShapeSpace(String),
    #[error("outline point ({x}, {y}) is not a pixel position inside the {w} x {h} image")]
    BadOutline { x: f64, y: f64, w: u32, h: u32 },
}

/// A photo's marked feature points, as stored in a JSON points file:
///
/// ```json
/// { "photo": "front.jpg", "image_size": [1024, 1024], "view": "front",
///   "points": { "eye_l_outer": [612.0, 401.5], "nose_tip": [512.3, 520.0] } }
/// ```
///
/// `points` maps feature-point names (see the generic model's `feature_points`) to pixel
/// positions `[x, y]`: x to the right, y downward, (0, 0) the top-left corner of the image,
/// pixel centres at half-integers. `view` is `"front"` or `"side"`. For a front photo the
/// subject's left (`_l_` names) is on the image's right. Every point of the view is
/// required except the optional ones (`FeaturePoint::optional`: the side view's throat,
/// under-chin, nape and skull-outline points), which are used when present.
///
/// Files written by the automatic point finder (`omokage face points`) also carry
/// `"confidence": { "nose_tip": 0.93, ... }`: how much each point can be trusted, 0..=1,
/// for a point of `points`. The fit gives unsure points less weight
/// ([`FitOptions::use_confidence`]); `omokage face check` colours the points by it.
///
/// [`PointsFile::from_json`] accepts a file with only some of the view's points (such a
/// file can correct a few points found automatically); [`PointsFile::validate_for`] is what
/// demands every required point.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointsFile {
    /// The photo's file name (relative to the points file), for the caller; not read here.
    pub photo: String,
    /// `[width, height]` of the photo, pixels.
    pub image_size: [u32; 2],
    pub view: View,
    /// Pixel position `[x, y]` of each marked point, by name; a name given twice is refused.
    #[serde(deserialize_with = "unique_points")]
    pub points: BTreeMap<String, [f64; 2]>,
    /// How much each point can be trusted, 0..=1, by name (only names of `points`; not
    /// every point needs one). Written by the automatic point finder; weighs the points in
    /// the fit ([`FitOptions::use_confidence`]).
    #[serde(
        default,
        skip_serializing_if = "BTreeMap::is_empty",
        deserialize_with = "unique_confidences"
    )]
    pub confidence: BTreeMap<String, f64>,
    /// The photo's focal length, pixels, when known (from the photo's EXIF data): the
    /// perspective fit then starts its camera from it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub focal_px: Option<f64>,
    /// Pixel positions `[x, y]` on the head's outline in the photo (any order, any density;
    /// the automatic point finder writes the edge of the person's segmentation in a side
    /// photo). The smoothed fit ([`Method::Smooth`]) moves the generic head's profile
    /// contour onto a side photo's outline, and the face's edge (temples, cheeks, jaw) onto
    /// a front photo's (see [`outline`]); the paper's exact
    /// interpolation ([`Method::Rbf`]) does not use it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub outline: Vec<[f64; 2]>,
}

/// Deserializes the `confidence` object, refusing a name that occurs twice.
fn unique_confidences<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<BTreeMap<String, f64>, D::Error> {
    unique_names(
        d,
        "an object of point names and confidences 0..=1",
        |name| format!("the confidence of {name:?}"),
        |_, c: f64| Ok(c),
    )
}

/// Deserializes the `points` object, refusing a point name that occurs twice (JSON allows
/// repeated keys; a plain map would silently keep the last one).
fn unique_points<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<BTreeMap<String, [f64; 2]>, D::Error> {
    unique_names(
        d,
        "an object of point names and [x, y] pixel positions",
        |name| format!("the point {name:?}"),
        |name, at: Vec<f64>| {
            let n = at.len();
            at.try_into()
                .map_err(|_| format!("the point {name:?} has {n} coordinates, [x, y] expected"))
        },
    )
}

/// An object of names to values, each read as `R` and converted by `convert`; a name given
/// twice is refused. `label` names an entry in messages ("the point \"nose_tip\"").
fn unique_names<'de, D, R, T>(
    d: D,
    expecting: &'static str,
    label: fn(&str) -> String,
    convert: fn(&str, R) -> Result<T, String>,
) -> Result<BTreeMap<String, T>, D::Error>
where
    D: serde::Deserializer<'de>,
    R: serde::Deserialize<'de>,
{
    struct Unique<R, T> {
        expecting: &'static str,
        label: fn(&str) -> String,
        convert: fn(&str, R) -> Result<T, String>,
    }
    impl<'de, R: serde::Deserialize<'de>, T> serde::de::Visitor<'de> for Unique<R, T> {
        type Value = BTreeMap<String, T>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str(self.expecting)
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(
            self,
            mut a: A,
        ) -> Result<Self::Value, A::Error> {
            use serde::de::Error;
            let mut out = BTreeMap::new();
            while let Some(name) = a.next_key::<String>()? {
                let raw: R = a
                    .next_value()
                    .map_err(|e| A::Error::custom(format!("{}: {e}", (self.label)(&name))))?;
                let value = (self.convert)(&name, raw).map_err(A::Error::custom)?;
                if out.insert(name.clone(), value).is_some() {
                    return Err(A::Error::custom(format!(
                        "{} is given twice",
                        (self.label)(&name)
                    )));
                }
            }
            Ok(out)
        }
    }
    d.deserialize_map(Unique {
        expecting,
        label,
        convert,
    })
}

impl PointsFile {
    /// Parses and validates (image size, finite points inside the image, no coincident
    /// points) a points file.
    pub fn from_json(text: &str) -> Result<Self, FitError> {
        let p: PointsFile = serde_json::from_str(text)?;
        p.validate()?;
        Ok(p)
    }

    /// Pretty JSON of the file.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("points serialise")
    }

    /// Checks the image size, that every point is finite and inside the image, that no
    /// two points coincide, and that every confidence is in 0..=1 and belongs to a point.
    /// A file with only some of a view's points passes (see [`PointsFile::validate_for`]).
    pub fn validate(&self) -> Result<(), FitError> {
        let [w, h] = self.image_size;
        if w == 0 || h == 0 || w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE {
            return Err(FitError::BadImageSize(w, h));
        }
        if let Some(f) = self.focal_px
            && !(f.is_finite() && f > 0.0)
        {
            return Err(FitError::BadFocal(f));
        }
        for (name, &[x, y]) in &self.points {
            if !x.is_finite() || !y.is_finite() {
                return Err(FitError::NotFinite {
                    name: name.clone(),
                    x,
                    y,
                });
            }
            if x < 0.0 || y < 0.0 || x > w as f64 || y > h as f64 {
                return Err(FitError::OutsideImage {
                    name: name.clone(),
                    x,
                    y,
                    w,
                    h,
                });
            }
        }
        if let Some(&[x, y]) = self.outline.iter().find(|&&[x, y]| {
            !(x.is_finite()
                && y.is_finite()
                && x >= 0.0
                && y >= 0.0
                && x <= w as f64
                && y <= h as f64)
        }) {
            return Err(FitError::BadOutline { x, y, w, h });
        }
        for (name, &c) in &self.confidence {
            if !self.points.contains_key(name) {
                return Err(FitError::ConfidenceWithoutPoint { name: name.clone() });
            }
            if !(c.is_finite() && (0.0..=1.0).contains(&c)) {
                return Err(FitError::BadConfidence {
                    name: name.clone(),
                    value: c,
                });
            }
        }
        let pts: Vec<_> = self.points.iter().collect();
        for i in 0..pts.len() {
            for j in i + 1..pts.len() {
                let (a, pa) = pts[i];
                let (b, pb) = pts[j];
                if (pa[0] - pb[0]).hypot(pa[1] - pb[1]) < MIN_POINT_DISTANCE_PX {
                    return Err(FitError::Coincident {
                        a: a.clone(),
                        b: b.clone(),
                    });
                }
            }
        }
        Ok(())
    }

    /// Validates the file and checks that it has every required point of `view` and no
    /// point that `view` does not know.
    pub fn validate_for(&self, model: &GenericModel, view: View) -> Result<(), FitError> {
        self.validate_partial_for(model, view)?;
        if let Some(name) = self.missing_for(model, view).into_iter().next() {
            return Err(FitError::MissingPoint { view, name });
        }
        Ok(())
    }

    /// Validates the file as one with some of `view`'s points: the view matches, and every
    /// point is one that `view` knows (missing points are allowed).
    pub fn validate_partial_for(&self, model: &GenericModel, view: View) -> Result<(), FitError> {
        if self.view != view {
            return Err(FitError::WrongView {
                expected: view,
                got: self.view,
            });
        }
        self.validate()?;
        for name in self.points.keys() {
            if !model.feature_point(name).is_some_and(|f| f.in_view(view)) {
                return Err(FitError::UnknownPoint {
                    view,
                    name: name.clone(),
                });
            }
        }
        Ok(())
    }

    /// The required points of `view` that the file lacks, in the generic model's order.
    pub fn missing_for(&self, model: &GenericModel, view: View) -> Vec<String> {
        model
            .required_points_in(view)
            .filter(|f| !self.points.contains_key(&f.name))
            .map(|f| f.name.clone())
            .collect()
    }
}

/// Options of [`fit`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// `K` of `f(r) = exp(-K r)`, per metre; `None` = [`default_k`].
    pub k: Option<f64>,
    /// Add an affine term in the view's plane to the interpolation (see [`Rbf`]); `false`
    /// is the paper's pure eq. 2-3. Default `true`.
    pub affine: bool,
    /// Use the points' confidences (when a file has them): a point's weight in the photo's
    /// alignment and the share of its displacement that the field carries are
    /// [`confidence_weight`] of its confidence, so an unsure point pulls the head toward
    /// itself less and the generic shape fills in; with [`Method::Smooth`] it is also
    /// smoothed more. Points without a confidence (marked by hand) count fully. Default
    /// `true`; `false` treats every point as certain.
    pub use_confidence: bool,
    /// How a photo is taken to show the head. Default [`Projection::Perspective`].
    pub projection: Projection,
    /// How the field meets the points. Default [`Method::Smooth`].
    pub method: Method,
    /// Fit the generic model's shape space ([`GenericModel::shape_space`]) to the points
    /// first and interpolate only the rest (see the [shape prior](crate#shape-prior)). Not used
    /// with [`Method::Rbf`], the paper's method alone. Default `true`.
    pub shape_space: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            k: None,
            affine: true,
            use_confidence: true,
            projection: Projection::Perspective,
            method: Method::Smooth,
            shape_space: true,
        }
    }
}

/// How the displacement field meets the feature points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// The paper's interpolation (eq. 2-3): the field passes exactly through every point's
    /// displacement; a side photo's outline is not used, so this is the paper's method alone.
    Rbf,
    /// The same radial basis functions with a smoothing term: `(A + lambda I) u = U_fea`
    /// instead of `A u = U_fea` (eq. 3), lambda = [`DEFAULT_SMOOTHING`] (divided by the
    /// point's confidence weight, so an unsure point is smoothed more, and times
    /// [`DETECTED_SMOOTHING_FACTOR`] for a found one). A point's
    /// displacement is then met only as far as its neighbours agree with it, so a point
    /// placed a millimetre off (a click, a detector, a camera not quite solved) dents the
    /// head less; the affine term is still met exactly. This is the posterior mean of a
    /// Gaussian-process prior with the kernel `exp(-K r)` and point noise of variance
    /// lambda times the kernel's: a smooth prior for the displacement field.
    Smooth,
    /// As [`Method::Smooth`] with another lambda (0 is [`Method::Rbf`]).
    SmoothWith(f64),
}

impl Method {
    /// The smoothing lambda added to the interpolation matrix's diagonal.
    pub fn smoothing(self) -> f64 {
        match self {
            Method::Rbf => 0.0,
            Method::Smooth => DEFAULT_SMOOTHING,
            Method::SmoothWith(l) => l,
        }
    }
}

/// The default smoothing of [`Method::Smooth`], in units of the kernel's value at zero
/// distance. Measured on 24 synthetic people photographed at 0.6 / 1.0 / 1.5 m
/// (`crates/person/tests/perspective_fit.rs`, face region below the generic head's error, on
/// average): exact points 14 / 23 / 21 % with the paper's exact interpolation, 24 / 25 / 24 %
/// with lambda = 1; with +-3 px click noise -12 / 0 / -6 % and 13 / 19 / 17 %. lambda 0.3
/// and 3 do worse with noise (12 % and 19 % at 1 m) or exact points (26 % and 22 %).
pub const DEFAULT_SMOOTHING: f64 = 1.0;

/// A found point (one with a confidence, from a detector) is smoothed this many times more
/// than a marked one in [`Method::Smooth`]: the finder's errors (a few millimetres, see
/// [`DETECTED_FRONT_NOISE_FACTOR`]) are larger than a careful click's, so its neighbours
/// decide more of its displacement. Measured on the 20 synthetic people of
/// `crates/landmarks/tests/synthetic.rs` (found points, whole head, mean vertex error,
/// phone-like / far shots; front and side factor): 2.14 / 1.96 mm at 1 (as marked points),
/// 2.11 / 1.92 at 2, 2.10 / 1.90 at 3, 2.10 / 1.89 at 5, 2.11 / 1.89 at 10; front 5 and side
/// 1: 2.09 / 1.95, front 1 and side 5: 2.16 / 1.90.
pub const DETECTED_SMOOTHING_FACTOR: f64 = 3.0;

/// A point of weight `w` ([`confidence_weight`]) is smoothed by `lambda / max(w, this)`.
const MIN_SMOOTHING_WEIGHT: f64 = 0.1;

/// How a photo is taken to show the head.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Projection {
    /// Weak perspective of an upright head facing the camera: a scale and a shift per
    /// photo (the paper's set-up).
    Orthographic,
    /// A perspective camera per photo with the head's rotation in it, solved from the
    /// points (see [`camera`]); the photos' depths are exchanged in [`CAMERA_ROUNDS`]
    /// rounds.
    Perspective,
}

/// Fewest marked (not detected) points shown by both photos for the side camera's
/// magnification to follow the front camera's heights (see
/// [`camera::SHARED_HEIGHT_WEIGHT`]); with fewer, the side photo's scale is the pixel
/// heights' ratio times the front photo's weak-perspective scale.
const MIN_SHARED_HEIGHTS: usize = 3;

/// Rounds of the perspective fit: cameras solved, displacements interpolated, each photo's
/// depths taken from the other's fit.
pub const CAMERA_ROUNDS: usize = 3;

/// Confidence at and above which a point counts fully ([`confidence_weight`] 1).
pub const FULL_CONFIDENCE: f64 = 0.7;
/// Confidence at and below which a point's displacement is dropped (weight 0: the generic
/// head's shape there).
pub const NO_CONFIDENCE: f64 = 0.2;

/// The weight of a point of confidence `c` in the fit: 0 up to [`NO_CONFIDENCE`], rising
/// linearly to 1 at [`FULL_CONFIDENCE`].
///
/// ```
/// use omokage_face_fit::confidence_weight;
/// assert_eq!(confidence_weight(0.9), 1.0);
/// assert_eq!(confidence_weight(0.1), 0.0);
/// assert!((confidence_weight(0.45) - 0.5).abs() < 1e-12);
/// ```
pub fn confidence_weight(c: f64) -> f64 {
    ((c - NO_CONFIDENCE) / (FULL_CONFIDENCE - NO_CONFIDENCE)).clamp(0.0, 1.0)
}

/// The default `K` for a model: [`DEFAULT_K_TIMES_HEAD_HEIGHT`] / head height (per metre).
pub fn default_k(model: &GenericModel) -> f64 {
    DEFAULT_K_TIMES_HEAD_HEIGHT / model.head_height as f64
}

/// The alignment and displacements found for one photo.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewFit {
    pub view: View,
    /// Pixels per metre of the weak-perspective alignment. With a front photo, the side
    /// photo's scale is the front's times the ratio of the heights of the points marked in
    /// both (so the two views agree on the head's proportions).
    pub scale: f64,
    /// Pixel position of the model plane's origin.
    pub translation: [f64; 2],
    /// The side photo showed the left profile and was mirrored.
    pub mirrored: bool,
    /// RMS distance (pixels) between the aligned generic points and the marked points.
    pub rms_residual_px: f64,
    /// Per feature point: `(vertex, displacement in the view's plane, metres)` that the
    /// interpolation carries (beyond the shape space's, [`FittedHead::shape`]); for the
    /// front `(dx, dy)`, for the side `(dy, dz)`. Mirror vertices of side points included.
    pub displacements: Vec<(u32, [f64; 2])>,
    /// Condition number of the interpolation system.
    pub condition: f64,
    /// The photo's camera, when the fit solved one ([`Projection::Perspective`]).
    pub camera: Option<Camera>,
}

/// The person's head: the generic mesh (same topology, UVs, triangles) with new positions.
#[derive(Debug, Clone)]
pub struct FittedHead {
    /// Metres, generic model's frame and overall size. The eyeballs are the generic ones,
    /// translated (each by the mean of the field over it).
    pub positions: Vec<[f32; 3]>,
    /// The generic mouth shapes deformed by the same field (same vertices as the generic).
    pub mouth_shapes: Vec<MouthShape>,
    pub front: ViewFit,
    pub side: Option<ViewFit>,
    /// `K` used, per metre.
    pub k: f64,
    /// The shape space's coefficients, standard deviations (empty when it was not used).
    pub shape: Vec<f64>,
}

/// Radial basis interpolation with `f(r) = exp(-K r)` (paper eq. 2-4) of 2D values given
/// at 3D centres, optionally with an affine term in a view's plane coordinates.
///
/// Without the affine term (`affine: None`) this is the paper's interpolation: solve
/// `A u = U_fea` with `A_ik = f(r_ik)` (eq. 3), evaluate `sum_i f(r_i) u^i` (eq. 2). Far
/// from every feature point that displacement decays to zero.
///
/// With `affine: Some(view)` the interpolant is `sum_i f(r_i) u^i + d_0 + d_1 a + d_2 b`
/// where `(a, b)` are the point's coordinates in the view's plane, with the usual side
/// conditions `sum_i u^i = 0`, `sum_i u^i a_i = 0`, `sum_i u^i b_i = 0`: an (m+3) x (m+3)
/// system. It still reproduces the feature displacements exactly, and reproduces an
/// affine reshaping of the plane (a wider or longer face) everywhere, the back of the head
/// included, instead of letting it decay.
#[derive(Debug, Clone)]
pub struct Rbf {
    centres: Vec<[f64; 3]>,
    coefficients: Vec<[f64; 2]>,
    affine: Option<(View, [[f64; 2]; 3])>,
    k: f64,
    condition: f64,
}

impl Rbf {
    /// Solves for the coefficients so that the interpolant reproduces `values` at `centres`
    /// exactly (`smoothing` empty or all 0) or, with a smoothing `lambda_i` per centre,
    /// solves `(A + diag(lambda)) u = U_fea` (see [`Method::Smooth`]). Errors when two
    /// centres coincide (`names` label them), a `lambda_i` is negative or not finite, or the
    /// system is singular or ill-conditioned.
    pub fn new(
        centres: Vec<[f64; 3]>,
        values: &[[f64; 2]],
        k: f64,
        affine: Option<View>,
        names: &[String],
        smoothing: &[f64],
    ) -> Result<Self, FitError> {
        if !(k.is_finite() && k > 0.0) {
            return Err(FitError::BadK(k));
        }
        if let Some(&bad) = smoothing.iter().find(|l| !(l.is_finite() && **l >= 0.0)) {
            return Err(FitError::BadSmoothing(bad));
        }
        let m = centres.len();
        assert_eq!(values.len(), m);
        let n = m + if affine.is_some() { 3 } else { 0 };
        let mut a = vec![0.0; n * n];
        for i in 0..m {
            for j in 0..m {
                let r = dist(centres[i], centres[j]);
                if i != j && r < 1e-7 {
                    let label = |n: usize| names.get(n).cloned().unwrap_or_else(|| n.to_string());
                    return Err(FitError::CoincidentModelPoints {
                        a: label(i),
                        b: label(j),
                    });
                }
                a[i * n + j] = (-k * r).exp();
            }
            a[i * n + i] += smoothing.get(i).copied().unwrap_or(0.0);
            if let Some(view) = affine {
                let q = plane(view, centres[i]);
                for (c, x) in [1.0, q[0], q[1]].into_iter().enumerate() {
                    a[i * n + m + c] = x;
                    a[(m + c) * n + i] = x;
                }
            }
        }
        let inv = invert(&a, n).ok_or(FitError::Singular)?;
        let condition = norm1(&a, n) * norm1(&inv, n);
        if !condition.is_finite() || condition > MAX_CONDITION {
            return Err(FitError::IllConditioned(condition));
        }
        let mut sol = vec![[0.0; 2]; n];
        for (i, row) in sol.iter_mut().enumerate() {
            for (j, v) in values.iter().enumerate() {
                row[0] += inv[i * n + j] * v[0];
                row[1] += inv[i * n + j] * v[1];
            }
        }
        if sol.iter().flatten().any(|x| !x.is_finite()) {
            return Err(FitError::Singular);
        }
        let affine = affine.map(|view| (view, [sol[m], sol[m + 1], sol[m + 2]]));
        sol.truncate(m);
        Ok(Rbf {
            centres,
            coefficients: sol,
            affine,
            k,
            condition,
        })
    }

    /// The interpolated value at `p` (eq. 2, plus the affine term if any).
    pub fn eval(&self, p: [f64; 3]) -> [f64; 2] {
        let mut out = [0.0; 2];
        for (c, u) in self.centres.iter().zip(&self.coefficients) {
            let w = (-self.k * dist(p, *c)).exp();
            out[0] += w * u[0];
            out[1] += w * u[1];
        }
        if let Some((view, d)) = &self.affine {
            let q = plane(*view, p);
            for (c, x) in [1.0, q[0], q[1]].into_iter().enumerate() {
                out[0] += d[c][0] * x;
                out[1] += d[c][1] * x;
            }
        }
        out
    }

    /// 1-norm condition number of the system matrix.
    pub fn condition(&self) -> f64 {
        self.condition
    }
}

/// Inverse by Gauss-Jordan elimination with partial pivoting; None if (numerically)
/// singular.
fn invert(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut m = a.to_vec();
    let mut inv = vec![0.0; n * n];
    for i in 0..n {
        inv[i * n + i] = 1.0;
    }
    let scale = a.iter().fold(0.0f64, |s, x| s.max(x.abs()));
    for col in 0..n {
        let piv =
            (col..n).max_by(|&i, &j| m[i * n + col].abs().total_cmp(&m[j * n + col].abs()))?;
        let pivot = m[piv * n + col].abs();
        if pivot.is_nan() || pivot <= 1e-14 * scale {
            return None;
        }
        if piv != col {
            for j in 0..n {
                m.swap(piv * n + j, col * n + j);
                inv.swap(piv * n + j, col * n + j);
            }
        }
        let d = m[col * n + col];
        for j in 0..n {
            m[col * n + j] /= d;
            inv[col * n + j] /= d;
        }
        for i in 0..n {
            if i != col {
                let f = m[i * n + col];
                if f != 0.0 {
                    for j in 0..n {
                        m[i * n + j] -= f * m[col * n + j];
                        inv[i * n + j] -= f * inv[col * n + j];
                    }
                }
            }
        }
    }
    Some(inv)
}

fn norm1(a: &[f64], n: usize) -> f64 {
    (0..n)
        .map(|j| (0..n).map(|i| a[i * n + j].abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The model plane coordinates of a 3D point for a view: front (x, y), side (z, y).
fn plane(view: View, p: [f64; 3]) -> [f64; 2] {
    match view {
        View::Front => [p[0], p[1]],
        View::Side => [p[2], p[1]],
    }
}

fn to_f64(p: [f32; 3]) -> [f64; 3] {
    [p[0] as f64, p[1] as f64, p[2] as f64]
}

/// Pairs that must be ordered left/right in a front photo: (subject's left, right).
const FRONT_LR_PAIRS: &[(&str, &str)] = &[
    ("eye_l_outer", "eye_r_outer"),
    ("eye_l_inner", "eye_r_inner"),
    ("eye_l_outer", "eye_l_inner"),
    ("eye_r_inner", "eye_r_outer"),
    ("brow_l_outer", "brow_r_outer"),
    ("mouth_l_corner", "mouth_r_corner"),
    ("nose_l_wing", "nose_r_wing"),
    ("cheekbone_l", "cheekbone_r"),
    ("jaw_l_2", "jaw_r_2"),
];
/// Names that must be ordered from top to bottom (image y increasing).
const FRONT_TOP_DOWN: &[&str] = &[
    "brow_l_top",
    "eye_l_inner",
    "nose_tip",
    "mouth_l_corner",
    "chin",
];
const SIDE_TOP_DOWN: &[&str] = &[
    "forehead",
    "nasion",
    "nose_tip",
    "upper_lip",
    "lower_lip",
    "chin",
];

fn check_layout(points: &BTreeMap<String, [f64; 2]>, view: View) -> Result<(), FitError> {
    let get = |n: &str| points.get(n).copied();
    if view == View::Front {
        for (l, r) in FRONT_LR_PAIRS {
            if let (Some(a), Some(b)) = (get(l), get(r))
                && a[0] <= b[0]
            {
                return Err(FitError::Contradictory(format!(
                    "{l} is not to the right of {r} in the front photo (the subject's left \
                     is on the image's right; is the photo mirrored?)"
                )));
            }
        }
    }
    let order = if view == View::Front {
        FRONT_TOP_DOWN
    } else {
        SIDE_TOP_DOWN
    };
    for w in order.windows(2) {
        if let (Some(a), Some(b)) = (get(w[0]), get(w[1]))
            && a[1] >= b[1]
        {
            return Err(FitError::Contradictory(format!(
                "{} is not above {} in the {view:?} photo",
                w[0], w[1]
            )));
        }
    }
    if view == View::Side
        && let (Some(n), Some(t), Some(b)) = (get("nose_tip"), get("tragus"), get("back_of_head"))
        && !(n[0] > t[0] && t[0] > b[0])
    {
        return Err(FitError::Contradictory(
            "in the side photo the ear is not between the nose tip and the back of the head".into(),
        ));
    }
    Ok(())
}

/// How a photo's displacements are interpolated: `K` (per metre), the affine term, the
/// smoothing lambda (see [`Method`]).
#[derive(Debug, Clone, Copy)]
struct Interp {
    k: f64,
    affine: bool,
    smoothing: f64,
}

/// One photo's points, checked and aligned to the generic model by a scale and a shift.
struct ViewPoints {
    view: View,
    mirrored: bool,
    /// The view's feature points that the file has: (vertex, mirror vertex, name).
    points: Vec<(u32, Option<u32>, String)>,
    /// Their marked pixel positions (a left profile mirrored).
    pixels: Vec<[f64; 2]>,
    /// Their weights (confidences).
    weights: Vec<f64>,
    /// Per point: it came with a confidence (found by a detector, not marked by hand).
    detected: Vec<bool>,
    /// The weak-perspective alignment: pixels per metre, pixel position of the origin.
    scale: f64,
    translation: [f64; 2],
    rms_residual_px: f64,
    image_size: [u32; 2],
    focal_px: Option<f64>,
    /// The photo's outline, pixels (a left profile mirrored).
    outline: Vec<[f64; 2]>,
}

/// Checks one photo's points and aligns them to the generic model by a scale and a shift
/// (least squares; `fixed_scale` holds the scale).
fn prepare_view(
    model: &GenericModel,
    file: &PointsFile,
    view: View,
    fixed_scale: Option<f64>,
    use_confidence: bool,
) -> Result<ViewPoints, FitError> {
    file.validate_for(model, view)?;
    let mut pts = file.points.clone();
    let mut mirrored = false;
    if view == View::Side {
        let (n, b) = (pts["nose_tip"], pts["back_of_head"]);
        if n[0] < b[0] {
            mirrored = true;
            let w = file.image_size[0] as f64;
            for p in pts.values_mut() {
                p[0] = w - p[0];
            }
        }
    }
    check_layout(&pts, view)?;
    // the view's points that the file has (the optional ones may be missing)
    let fps: Vec<_> = model
        .feature_points_in(view)
        .filter(|f| pts.contains_key(&f.name))
        .collect();
    let m = fps.len();
    // model plane coordinates with the plane's second axis pointing down like the image
    let a: Vec<[f64; 2]> = fps
        .iter()
        .map(|f| {
            let q = plane(view, to_f64(model.positions[f.vertex as usize]));
            [q[0], -q[1]]
        })
        .collect();
    let b: Vec<[f64; 2]> = fps.iter().map(|f| pts[&f.name]).collect();
    // Each point's weight: 1 without a confidence (or when confidences are not used).
    let w: Vec<f64> = fps
        .iter()
        .map(|f| match file.confidence.get(&f.name) {
            Some(&c) if use_confidence => confidence_weight(c),
            _ => 1.0,
        })
        .collect();
    // The alignment weighs the points too (never all zero: a tenth at least).
    let wa: Vec<f64> = w.iter().map(|&x| x.max(0.1)).collect();
    let total: f64 = wa.iter().sum();
    let mean = |v: &[[f64; 2]]| {
        let mut s = [0.0; 2];
        for (p, &k) in v.iter().zip(&wa) {
            s[0] += k * p[0];
            s[1] += k * p[1];
        }
        [s[0] / total, s[1] / total]
    };
    let (ma, mb) = (mean(&a), mean(&b));
    let (mut num, mut den) = (0.0, 0.0);
    for ((p, q), &k) in a.iter().zip(&b).zip(&wa) {
        num += k * ((p[0] - ma[0]) * (q[0] - mb[0]) + (p[1] - ma[1]) * (q[1] - mb[1]));
        den += k * ((p[0] - ma[0]).powi(2) + (p[1] - ma[1]).powi(2));
    }
    let den_unweighted: f64 = a
        .iter()
        .map(|p| (p[0] - ma[0]).powi(2) + (p[1] - ma[1]).powi(2))
        .sum();
    let s = fixed_scale.unwrap_or(num / den);
    if !(s.is_finite() && s > 0.0) {
        return Err(FitError::Contradictory(format!(
            "the {view:?} points do not match the face's layout (alignment scale {s:.3})"
        )));
    }
    let t = [mb[0] - s * ma[0], mb[1] - s * ma[1]];
    let mut sq = 0.0;
    for (p, q) in a.iter().zip(&b) {
        sq += (s * p[0] + t[0] - q[0]).powi(2) + (s * p[1] + t[1] - q[1]).powi(2);
    }
    let rms = (sq / m as f64).sqrt();
    let spread = (den_unweighted / m as f64).sqrt() * s;
    if rms > MAX_RELATIVE_ALIGNMENT_RESIDUAL * spread {
        return Err(FitError::Contradictory(format!(
            "the {view:?} points are far from any face layout (residual {rms:.1} px for a \
             spread of {spread:.1} px)"
        )));
    }
    Ok(ViewPoints {
        view,
        mirrored,
        points: fps
            .iter()
            .map(|f| (f.vertex, f.mirror_vertex, f.name.clone()))
            .collect(),
        pixels: b,
        weights: w,
        detected: fps
            .iter()
            .map(|f| use_confidence && file.confidence.contains_key(&f.name))
            .collect(),
        scale: s,
        translation: t,
        rms_residual_px: rms,
        image_size: file.image_size,
        focal_px: file.focal_px,
        outline: file
            .outline
            .iter()
            .map(|&[x, y]| {
                if mirrored {
                    [file.image_size[0] as f64 - x, y]
                } else {
                    [x, y]
                }
            })
            .collect(),
    })
}

impl ViewPoints {
    /// Each point's target position under the weak-perspective alignment, model plane
    /// coordinates (first axis, second axis up).
    fn orthographic_targets(&self) -> Vec<[f64; 2]> {
        let (s, t) = (self.scale, self.translation);
        self.pixels
            .iter()
            .map(|q| [(q[0] - t[0]) / s, -((q[1] - t[1]) / s)])
            .collect()
    }

    /// Each point's target position seen through `camera` at the depth its vertex has in
    /// `current` (model positions, metres), model plane coordinates.
    fn camera_targets(&self, camera: &Camera, current: &[[f64; 3]]) -> Vec<[f64; 2]> {
        self.points
            .iter()
            .zip(&self.pixels)
            .map(|((v, _, _), &px)| plane(self.view, camera.back_project(px, current[*v as usize])))
            .collect()
    }

    /// Solves this photo's camera with the vertices at `current` (metres).
    fn camera(
        &self,
        current: &[[f64; 3]],
        fixed_scale: Option<f64>,
        heights: &[(usize, f64, f64)],
    ) -> Camera {
        let model: Vec<[f64; 3]> = self
            .points
            .iter()
            .map(|(v, _, _)| current[*v as usize])
            .collect();
        let weights: Vec<f64> = self.weights.iter().map(|&x| x.max(0.1)).collect();
        camera::solve(
            self.view,
            &camera::Seen {
                model: &model,
                pixels: &self.pixels,
                weights: &weights,
                image_size: self.image_size,
            },
            self.scale,
            self.translation,
            &CameraPrior {
                focal_px: self.focal_px,
                fixed_scale,
                heights,
            },
        )
    }

    /// The interpolation of the displacements from the generic points to `targets` (model
    /// plane coordinates), each carried in proportion to its point's weight.
    fn interpolate(
        &self,
        model: &GenericModel,
        base: &[[f64; 3]],
        targets: &[[f64; 2]],
        how: Interp,
        camera: Option<Camera>,
        extra: &[(u32, [f64; 2])],
    ) -> Result<(ViewFit, Rbf), FitError> {
        let Interp {
            k,
            affine,
            smoothing,
        } = how;
        let view = self.view;
        let mut centres = Vec::new();
        let mut values = Vec::new();
        let mut names = Vec::new();
        let mut displacements = Vec::new();
        let mut used = HashSet::new();
        let mut lambdas = Vec::new();
        for (i, (vertex, mirror, name)) in self.points.iter().enumerate() {
            let g = plane(view, base[*vertex as usize]);
            // An unsure point carries only part of its displacement (the rest: generic).
            let w = self.weights[i];
            // ... and is smoothed more: its neighbours decide more of its displacement.
            let found = if self.detected[i] {
                DETECTED_SMOOTHING_FACTOR
            } else {
                1.0
            };
            let lambda = found * smoothing / w.max(MIN_SMOOTHING_WEIGHT);
            let d = [w * (targets[i][0] - g[0]), w * (targets[i][1] - g[1])];
            // plane -> (first, second) value layout: front (dx, dy), side (dy, dz)
            let val = match view {
                View::Front => [d[0], d[1]],
                View::Side => [d[1], d[0]],
            };
            let mut push = |v: u32, names: &mut Vec<String>, label: String| {
                if used.insert(v) {
                    lambdas.push(lambda);
                    centres.push(to_f64(model.positions[v as usize]));
                    values.push(val);
                    names.push(label);
                    displacements.push((v, val));
                }
            };
            push(*vertex, &mut names, name.clone());
            if view == View::Side
                && let Some(mv) = mirror
            {
                push(*mv, &mut names, format!("{name} (mirror)"));
            }
        }
        // Outline targets (model plane coordinates) of vertices that are not points.
        for &(v, target) in extra {
            if used.insert(v) {
                let g = plane(view, base[v as usize]);
                let d = [target[0] - g[0], target[1] - g[1]];
                let val = match view {
                    View::Front => [d[0], d[1]],
                    View::Side => [d[1], d[0]],
                };
                lambdas.push(match view {
                    View::Front => outline::FACE_OUTLINE_SMOOTHING,
                    View::Side => outline::OUTLINE_SMOOTHING,
                });
                centres.push(to_f64(model.positions[v as usize]));
                values.push(val);
                names.push(format!("outline at vertex {v}"));
                displacements.push((v, val));
            }
        }
        let rbf = Rbf::new(
            centres,
            &values,
            k,
            affine.then_some(view),
            &names,
            &lambdas,
        )?;
        Ok((
            ViewFit {
                view,
                scale: self.scale,
                translation: self.translation,
                mirrored: self.mirrored,
                rms_residual_px: self.rms_residual_px,
                displacements,
                condition: rbf.condition(),
                camera,
            },
            rbf,
        ))
    }

    /// The side photo's interpolation with its outline: `first` (from the points alone)
    /// when the photo has none or the interpolation is the paper's exact one; else again
    /// with the outline's targets for the generic head's profile contour (see [`outline`]),
    /// seen where `first` and the front field put it (on top of `base`), through `camera`
    /// or the weak-perspective alignment.
    #[allow(clippy::too_many_arguments)]
    fn with_outline(
        &self,
        model: &GenericModel,
        base: &[[f64; 3]],
        first: (ViewFit, Rbf),
        front: &Rbf,
        targets: &[[f64; 2]],
        how: Interp,
        camera: Option<Camera>,
    ) -> Result<(ViewFit, Rbf), FitError> {
        if self.outline.is_empty() || self.view != View::Side || how.smoothing == 0.0 {
            return Ok(first);
        }
        let contour = outline::profile_contour(model);
        let mut current = vec![[0.0; 3]; model.positions.len()];
        for &v in &contour {
            let (g, b) = (to_f64(model.positions[v as usize]), base[v as usize]);
            let u = field(front, Some(&first.1), g);
            current[v as usize] = [b[0] + u[0], b[1] + u[1], b[2] + u[2]];
        }
        let (s, t) = (self.scale, self.translation);
        let extra = match &camera {
            Some(c) => outline::outline_targets(
                &contour,
                &current,
                &self.outline,
                c.scale,
                |p| c.project(p),
                |px, p| c.back_project(px, p),
            ),
            None => outline::outline_targets(
                &contour,
                &current,
                &self.outline,
                s,
                |p| Some([s * p[2] + t[0], -s * p[1] + t[1]]),
                |px, p| [p[0], -(px[1] - t[1]) / s, (px[0] - t[0]) / s],
            ),
        };
        self.interpolate(model, base, targets, how, camera, &extra)
    }

    /// The front photo's interpolation with its outline: `first` (from the points alone)
    /// when the photo has none or the interpolation is the paper's exact one; else again
    /// with the outline's targets for the face's contour (see [`outline::face_contour`]) of
    /// the head where `first` puts it (on top of `base`), at the depths of `depths` (model
    /// positions, metres), through `camera` or the weak-perspective alignment.
    #[allow(clippy::too_many_arguments)]
    fn with_face_outline(
        &self,
        model: &GenericModel,
        base: &[[f64; 3]],
        first: (ViewFit, Rbf),
        depths: &[[f64; 3]],
        targets: &[[f64; 2]],
        how: Interp,
        camera: Option<Camera>,
    ) -> Result<(ViewFit, Rbf), FitError> {
        if self.outline.is_empty() || self.view != View::Front || how.smoothing == 0.0 {
            return Ok(first);
        }
        let current: Vec<[f64; 3]> = model
            .positions
            .iter()
            .zip(depths)
            .zip(base)
            .map(|((&g, d), b)| {
                let u = first.1.eval(to_f64(g));
                [b[0] + u[0], b[1] + u[1], d[2]]
            })
            .collect();
        let (s, t) = (self.scale, self.translation);
        let extra = match &camera {
            Some(c) => {
                let eye = c.pose().0;
                let contour = outline::face_contour(
                    model,
                    &current,
                    |p| [eye[0] - p[0], eye[1] - p[1], eye[2] - p[2]],
                    |p| c.project(p),
                );
                outline::face_outline_targets(
                    &contour,
                    &current,
                    &self.outline,
                    c.scale,
                    |px, p| c.back_project(px, p),
                )
            }
            None => {
                let contour = outline::face_contour(
                    model,
                    &current,
                    |_| [0.0, 0.0, 1.0],
                    |p| Some([s * p[0] + t[0], -s * p[1] + t[1]]),
                );
                outline::face_outline_targets(&contour, &current, &self.outline, s, |px, p| {
                    [(px[0] - t[0]) / s, -(px[1] - t[1]) / s, p[2]]
                })
            }
        };
        self.interpolate(model, base, targets, how, camera, &extra)
    }
}

/// The side photo's scale relative to the front photo's, from the image heights of the
/// points marked in both (least squares of side y on front y): both photos see the same
/// vertical extent, so this keeps the head's proportions (height against depth and width)
/// instead of normalising each photo's spread separately. `None` with fewer than 3 shared
/// points. Errors when the shared points' heights do not agree between the photos (RMS
/// misfit beyond [`MAX_RELATIVE_HEIGHT_MISFIT`] of their spread): points mislabelled, or
/// very different head poses.
fn side_to_front_scale(
    front: &PointsFile,
    side: &PointsFile,
    use_confidence: bool,
) -> Result<Option<f64>, FitError> {
    let pairs: Vec<(&String, f64, f64)> = front
        .points
        .iter()
        .filter_map(|(name, f)| side.points.get(name).map(|s| (name, f[1], s[1])))
        .collect();
    if pairs.len() < 3 {
        return Ok(None);
    }
    // The less sure of a pair's two points weighs the pair (a tenth at least).
    let weight = |name: &String| {
        let w = |f: &PointsFile| match f.confidence.get(name) {
            Some(&c) if use_confidence => confidence_weight(c),
            _ => 1.0,
        };
        w(front).min(w(side)).max(0.1)
    };
    let n = pairs.len() as f64;
    let total: f64 = pairs.iter().map(|p| weight(p.0)).sum();
    let mf = pairs.iter().map(|p| weight(p.0) * p.1).sum::<f64>() / total;
    let ms = pairs.iter().map(|p| weight(p.0) * p.2).sum::<f64>() / total;
    let (mut num, mut den, mut spread) = (0.0, 0.0, 0.0);
    for (name, f, s) in &pairs {
        let k = weight(name);
        num += k * (f - mf) * (s - ms);
        den += k * (f - mf).powi(2);
        spread += (s - ms).powi(2);
    }
    let ratio = num / den;
    if !(ratio.is_finite() && ratio > 0.0) {
        return Err(FitError::Contradictory(
            "the points marked in both photos are not in the same vertical order".into(),
        ));
    }
    let misfit = |&(_, f, s): &(&String, f64, f64)| (ms + ratio * (f - mf) - s).abs();
    let rms = (pairs
        .iter()
        .map(|p| weight(p.0) * misfit(p).powi(2))
        .sum::<f64>()
        / total)
        .sqrt();
    if rms > MAX_RELATIVE_HEIGHT_MISFIT * (spread / n).sqrt() {
        let worst = pairs
            .iter()
            .max_by(|a, b| misfit(a).total_cmp(&misfit(b)))
            .map_or(String::new(), |p| p.0.clone());
        return Err(FitError::Contradictory(format!(
            "the front and side photos disagree on the heights of the points marked in both \
             (RMS misfit {rms:.1} px in the side photo, worst at {worst}): are the points \
             labelled alike, and the head level in both photos?"
        )));
    }
    Ok(Some(ratio))
}

/// Aligns one photo's points to the generic model on their own (scale + translation, as
/// the fit does; a side photo takes its own scale here) and checks them: for showing how
/// well marked points match the generic layout before fitting.
pub fn align_view(
    model: &GenericModel,
    file: &PointsFile,
    view: View,
) -> Result<ViewFit, FitError> {
    let points = prepare_view(model, file, view, None, true)?;
    let targets = points.orthographic_targets();
    let generic: Vec<[f64; 3]> = model.positions.iter().map(|&p| to_f64(p)).collect();
    points
        .interpolate(
            model,
            &generic,
            &targets,
            Interp {
                k: default_k(model),
                affine: true,
                smoothing: 0.0,
            },
            None,
            &[],
        )
        .map(|(v, _)| v)
}

/// The combined 3D displacement (eq. 5) of the front and side fields at `p`.
fn field(front: &Rbf, side: Option<&Rbf>, p: [f64; 3]) -> [f64; 3] {
    let f = front.eval(p);
    match side {
        Some(s) => {
            let v = s.eval(p);
            [f[0], (f[1] + v[0]) / 2.0, v[1]]
        }
        None => [f[0], f[1], 0.0],
    }
}

/// Moves each eyeball (the vertices of the eye material on either side of the midline)
/// rigidly by the mean of the field over it, so the eyes stay spheres of the generic size
/// (adult eyeballs vary little) instead of being stretched with a wider or longer face.
/// Returns which vertices were so moved.
fn rigid_eyeballs(model: &GenericModel, fields: &mut [[f64; 3]]) -> Vec<bool> {
    let eyes = model.part(Material::Eyes);
    let mut side = vec![None; model.positions.len()];
    for t in &model.triangles[eyes] {
        for &v in t {
            side[v as usize] = Some(usize::from(model.positions[v as usize][0] > 0.0));
        }
    }
    let mut sum = [[0.0f64; 3]; 2];
    let mut count = [0usize; 2];
    for (s, u) in side.iter().zip(fields.iter()) {
        if let Some(s) = *s {
            for k in 0..3 {
                sum[s][k] += u[k];
            }
            count[s] += 1;
        }
    }
    for (s, u) in side.iter().zip(fields.iter_mut()) {
        if let Some(s) = *s {
            *u = std::array::from_fn(|k| sum[s][k] / count[s] as f64);
        }
    }
    side.iter().map(Option::is_some).collect()
}

/// Fits the generic model to a person's front photo points and, optionally, side photo
/// points (see the crate documentation).
pub fn fit(
    model: &GenericModel,
    front: &PointsFile,
    side: Option<&PointsFile>,
    options: &FitOptions,
) -> Result<FittedHead, FitError> {
    let k = options.k.unwrap_or_else(|| default_k(model));
    if !(k.is_finite() && k > 0.0) {
        return Err(FitError::BadK(k));
    }
    let how = Interp {
        k,
        affine: options.affine,
        smoothing: options.method.smoothing(),
    };
    let front_points = prepare_view(model, front, View::Front, None, options.use_confidence)?;
    let side_points = side
        .map(|s| {
            let ratio = side_to_front_scale(front, s, options.use_confidence)?;
            let fixed = ratio.map(|r| r * front_points.scale);
            prepare_view(model, s, View::Side, fixed, options.use_confidence).map(|p| (p, fixed))
        })
        .transpose()?;
    let generic: Vec<[f64; 3]> = model.positions.iter().map(|&p| to_f64(p)).collect();
    let space = if options.shape_space && how.smoothing > 0.0 {
        Some(
            model
                .shape_space()
                .map_err(|e| FitError::ShapeSpace(e.to_string()))?,
        )
    } else {
        None
    };
    // The generic head moved by the shape space's fit to the photos' targets (the generic
    // head itself without a space).
    let shaped = |targets: &[(&ViewPoints, &[[f64; 2]])]| -> (Vec<[f64; 3]>, Vec<f64>) {
        let Some(space) = space else {
            return (generic.clone(), Vec::new());
        };
        let mut observations = Vec::new();
        for (points, t) in targets {
            for ((((vertex, mirror, _), target), &weight), &detected) in points
                .points
                .iter()
                .zip(t.iter())
                .zip(&points.weights)
                .zip(&points.detected)
            {
                for v in
                    std::iter::once(*vertex).chain(mirror.filter(|_| points.view == View::Side))
                {
                    observations.push(prior::Observation {
                        vertex: v,
                        view: points.view,
                        target: *target,
                        weight,
                        detected,
                    });
                }
            }
        }
        let a = prior::coefficients(space, &generic, &observations, SHAPE_NOISE_M);
        let base = generic
            .iter()
            .zip(space.displacements(&a))
            .map(|(g, d)| [g[0] + d[0], g[1] + d[1], g[2] + d[2]])
            .collect();
        (base, a)
    };
    let (front_fit, front_rbf, side_fit, base, shape) = match options.projection {
        Projection::Orthographic => {
            let front_targets = front_points.orthographic_targets();
            let side_targets = side_points.as_ref().map(|(p, _)| p.orthographic_targets());
            let mut seen = vec![(&front_points, front_targets.as_slice())];
            if let (Some((p, _)), Some(t)) = (&side_points, &side_targets) {
                seen.push((p, t.as_slice()));
            }
            let (base, shape) = shaped(&seen);
            let first = front_points.interpolate(model, &base, &front_targets, how, None, &[])?;
            let f = front_points.with_face_outline(
                model,
                &base,
                first,
                &base,
                &front_targets,
                how,
                None,
            )?;
            let s = side_points
                .as_ref()
                .zip(side_targets.as_ref())
                .map(|((p, _), targets)| {
                    let first = p.interpolate(model, &base, targets, how, None, &[])?;
                    p.with_outline(model, &base, first, &f.1, targets, how, None)
                })
                .transpose()?;
            (f.0, f.1, s, base, shape)
        }
        Projection::Perspective => {
            // Cameras from the generic head, then each photo's depths from the other photo's
            // fit, a few rounds (see `camera`).
            let mut current = generic.clone();
            let mut result = None;
            // The marked points both photos show: `(side index, front index, weight)`. The
            // side camera's magnification follows the heights the front camera gives them;
            // the pixel heights' ratio when they are too few. (Found points' heights
            // disagree between the photos by a few millimetres, a few per cent over the
            // short span from the nose to the chin that both find well: on the synthetic
            // people of the landmarks crate, fits from found points came out 2.14 ->
            // 2.38-2.54 mm with their heights.)
            let shared: Vec<(usize, usize, f64)> = side_points
                .as_ref()
                .map(|(p, _)| {
                    p.points
                        .iter()
                        .enumerate()
                        .filter(|&(i, _)| !p.detected[i])
                        .filter_map(|(i, (v, _, _))| {
                            front_points
                                .points
                                .iter()
                                .position(|(f, _, _)| f == v)
                                .filter(|&j| !front_points.detected[j])
                                .map(|j| (i, j, p.weights[i] * front_points.weights[j]))
                        })
                        .filter(|h| h.2 > 0.0)
                        .collect()
                })
                .unwrap_or_default();
            for round in 0..CAMERA_ROUNDS {
                // The front camera sees the current depths (z) at the generic x and y; the
                // side camera the current widths (x) at the generic y and z.
                let front_view: Vec<[f64; 3]> = generic
                    .iter()
                    .zip(&current)
                    .map(|(g, c)| [g[0], g[1], c[2]])
                    .collect();
                let side_view: Vec<[f64; 3]> = generic
                    .iter()
                    .zip(&current)
                    .map(|(g, c)| [c[0], g[1], g[2]])
                    .collect();
                let fc = front_points.camera(&front_view, None, &[]);
                let front_targets = front_points.camera_targets(&fc, &front_view);
                let side_seen = side_points.as_ref().map(|(p, fixed)| {
                    let heights: Vec<(usize, f64, f64)> = shared
                        .iter()
                        .map(|&(i, j, w)| (i, front_targets[j][1], w))
                        .collect();
                    let sc = if heights.len() >= MIN_SHARED_HEIGHTS {
                        p.camera(&side_view, None, &heights)
                    } else {
                        p.camera(&side_view, *fixed, &[])
                    };
                    (p, sc, p.camera_targets(&sc, &side_view))
                });
                let mut seen = vec![(&front_points, front_targets.as_slice())];
                if let Some((p, _, t)) = &side_seen {
                    seen.push((p, t.as_slice()));
                }
                let (base, shape) = shaped(&seen);
                let first =
                    front_points.interpolate(model, &base, &front_targets, how, Some(fc), &[])?;
                let f = front_points.with_face_outline(
                    model,
                    &base,
                    first,
                    &front_view,
                    &front_targets,
                    how,
                    Some(fc),
                )?;
                let s = side_seen
                    .as_ref()
                    .map(|(p, sc, targets)| {
                        let first = p.interpolate(model, &base, targets, how, Some(*sc), &[])?;
                        p.with_outline(model, &base, first, &f.1, targets, how, Some(*sc))
                    })
                    .transpose()?;
                // The next round's depths (the last round's fields are applied below).
                if round + 1 < CAMERA_ROUNDS {
                    for ((c, g), b) in current.iter_mut().zip(&generic).zip(&base) {
                        let u = field(&f.1, s.as_ref().map(|x| &x.1), *g);
                        *c = [b[0] + u[0], b[1] + u[1], b[2] + u[2]];
                    }
                }
                result = Some((f.0, f.1, s, base, shape));
            }
            result.ok_or(FitError::Singular)?
        }
    };
    let side_rbf = side_fit.as_ref().map(|(_, r)| r);
    // Each vertex's displacement from the generic head: the shape space's and the field's.
    let interpolated: Vec<[f64; 3]> = model
        .positions
        .iter()
        .map(|&p| field(&front_rbf, side_rbf, to_f64(p)))
        .collect();
    let mut fields: Vec<[f64; 3]> = model
        .positions
        .iter()
        .zip(&base)
        .zip(&interpolated)
        .map(|((&p, b), u)| {
            let p = to_f64(p);
            [b[0] - p[0] + u[0], b[1] - p[1] + u[1], b[2] - p[2] + u[2]]
        })
        .collect();
    let rigid = rigid_eyeballs(model, &mut fields);
    // Each mouth shape's fitted deltas: the generic ones carried through the field.
    let mut deltas: Vec<folds::ShapeDeltas> = model
        .mouth_shapes
        .iter()
        .map(|shape| {
            let fitted = shape
                .deltas
                .iter()
                .map(|&(v, d)| {
                    if rigid[v as usize] {
                        return (v, d); // an eyeball moves as a whole
                    }
                    let p = to_f64(model.positions[v as usize]);
                    let q = [p[0] + d[0] as f64, p[1] + d[1] as f64, p[2] + d[2] as f64];
                    let uq = field(&front_rbf, side_rbf, q);
                    let up = interpolated[v as usize];
                    let nd = [
                        d[0] as f64 + uq[0] - up[0],
                        d[1] as f64 + uq[1] - up[1],
                        d[2] as f64 + uq[2] - up[2],
                    ];
                    (v, [nd[0] as f32, nd[1] as f32, nd[2] as f32])
                })
                .collect();
            (shape.deltas.clone(), fitted)
        })
        .collect();
    if how.smoothing > 0.0 {
        folds::relax(
            model,
            &folds::Graph::new(model),
            &mut fields,
            &rigid,
            &mut deltas,
        );
    }
    let mouth_shapes: Vec<MouthShape> = model
        .mouth_shapes
        .iter()
        .zip(deltas)
        .map(|(shape, (_, deltas))| MouthShape {
            deltas,
            ..shape.clone()
        })
        .collect();
    let positions: Vec<[f32; 3]> = model
        .positions
        .iter()
        .zip(&fields)
        .map(|(&p, u)| {
            let p = to_f64(p);
            [
                (p[0] + u[0]) as f32,
                (p[1] + u[1]) as f32,
                (p[2] + u[2]) as f32,
            ]
        })
        .collect();
    if positions.iter().flatten().any(|x| !x.is_finite()) {
        return Err(FitError::Singular);
    }
    Ok(FittedHead {
        positions,
        mouth_shapes,
        front: front_fit,
        side: side_fit.map(|(f, _)| f),
        k,
        shape,
    })
}

/// Projects model points to a photo for `view` with `scale` (pixels per metre) and
/// `translation` (pixel position of the model origin): front `(s x + tx, -s y + ty)`,
/// side (right profile) `(s z + tx, -s y + ty)`. Useful for making synthetic points files
/// and for drawing the generic points over a photo.
pub fn project(view: View, p: [f32; 3], scale: f64, translation: [f64; 2]) -> [f64; 2] {
    let q = plane(view, to_f64(p));
    [
        scale * q[0] + translation[0],
        -scale * q[1] + translation[1],
    ]
}

/// A points file of the generic model's own feature points for `view`, projected with
/// [`project`] from `positions` (e.g. the generic mesh, or a synthetic person with the same
/// topology).
pub fn synthetic_points(
    model: &GenericModel,
    positions: &[[f32; 3]],
    view: View,
    scale: f64,
    translation: [f64; 2],
    image_size: [u32; 2],
) -> PointsFile {
    let points = model
        .feature_points_in(view)
        .map(|f| {
            (
                f.name.clone(),
                project(view, positions[f.vertex as usize], scale, translation),
            )
        })
        .collect();
    PointsFile {
        photo: String::new(),
        image_size,
        view,
        points,
        confidence: BTreeMap::new(),
        focal_px: None,
        outline: Vec::new(),
    }
}
