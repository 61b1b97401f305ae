//! Side photos: the head's profile outline from the selfie segmentation, the generic head's
//! profile aligned to it, and the side-view points placed on the outline by their shape.

use std::collections::BTreeMap;
use std::sync::OnceLock;

use omokage_generic_model::{GenericModel, Material, SideSilhouette};

use crate::{
    FrontPoints, Image, LandmarkError, Mask, Models, Point, SEGMENTATION_SIDE, Source, Warning,
};

/// Which way a profile faces in the photo.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Facing {
    /// The face toward the image's right: the subject's right profile (face fit's reference
    /// orientation).
    Right,
    /// The face toward the image's left: the subject's left profile (face fit mirrors it).
    Left,
}

/// What a photo shows, as [`Models::view`] judges it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PhotoView {
    /// A face seen from the front (within about 35 degrees).
    Front,
    /// A profile, facing the given way.
    Side(Facing),
}

/// The result of [`Models::view`].
#[derive(Debug, Clone, PartialEq)]
pub struct ViewGuess {
    /// The view.
    pub view: PhotoView,
    /// The head's yaw from the face mesh, degrees, when the detector found a face.
    pub yaw_deg: Option<f64>,
    /// Why, in a few words (for messages).
    pub reason: String,
}

/// The required side-view points, in the order of the generic head's list.
pub const SIDE_POINT_NAMES: [&str; 18] = [
    "eye_r_outer",
    "nose_tip",
    "nose_r_wing",
    "subnasale",
    "mouth_r_corner",
    "upper_lip",
    "lower_lip",
    "chin",
    "jaw_r_3",
    "head_top",
    "forehead",
    "nasion",
    "ear_top",
    "ear_bottom",
    "tragus",
    "back_of_head",
    "neck_front",
    "neck_back",
];

/// The side view's optional outline points (face fit uses them when given); [`SidePoints`]
/// has them too.
pub const SIDE_OUTLINE_POINT_NAMES: [&str; 6] = [
    "throat",
    "under_chin",
    "nape",
    "occiput_upper",
    "crown",
    "upper_forehead",
];

/// The two views, as [`Models::find`] is told which to expect.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViewKind {
    /// A front photo.
    Front,
    /// A profile, either way.
    Side,
}

/// The points of a photo, of the view [`Models::find`] judged.
#[derive(Debug, Clone)]
pub enum Found {
    /// A front photo's.
    Front(FrontPoints),
    /// A profile's.
    Side(SidePoints),
}

/// What [`Models::judge`] found: the judgement, and the face and the profile found on the
/// way (for [`Models::find`]).
struct Judged {
    guess: ViewGuess,
    face: Option<crate::FoundFace>,
    profile: Option<Result<SidePoints, LandmarkError>>,
}

/// The result of [`Models::side`].
#[derive(Debug, Clone)]
pub struct SidePoints {
    /// `[width, height]` of the photo, pixels.
    pub image_size: [u32; 2],
    /// Which way the profile faces.
    pub facing: Facing,
    /// Every name of [`SIDE_POINT_NAMES`] with its point, and those of
    /// [`SIDE_OUTLINE_POINT_NAMES`] that are clear of the others; photo pixels as seen (a
    /// left profile is not mirrored: face fit does that).
    pub points: BTreeMap<&'static str, Point>,
    /// The head's outline in the profile, photo pixels, top to bottom: the face's profile
    /// down to the throat, over the top of the head and down its back to the same height
    /// (face fit moves the head's profile contour onto it).
    pub outline: Vec<[f64; 2]>,
    /// How well the generic head's profile matches the outline: the mean distance of its
    /// closest 80 %, millimetres of the generic head (a profile: 1-4; a front photo's
    /// outline: 5 and more).
    pub outline_match_mm: f64,
    /// What the caller should know.
    pub warnings: Vec<Warning>,
}

impl SidePoints {
    /// Whether this is clearly a profile: a close match ([`CLEAR_PROFILE_MM`]) with a clear
    /// direction.
    pub fn is_clear_profile(&self) -> bool {
        self.outline_match_mm <= CLEAR_PROFILE_MM
            && !self.warnings.contains(&Warning::FacingUncertain)
    }

    /// The point named `name`, if it is a side-view name.
    pub fn get(&self, name: &str) -> Option<&Point> {
        self.points.get(name)
    }

    /// The points as a points file for face fit, with the confidences beside them (as
    /// [`FrontPoints::to_points_json`](crate::FrontPoints::to_points_json), `"view": "side"`)
    /// and the profile's [`outline`](SidePoints::outline), which face fit moves the head's
    /// profile onto.
    pub fn to_points_json(&self, photo: &str) -> String {
        crate::points_json(photo, self.image_size, "side", &self.points, &self.outline)
    }
}

/// Yaw (degrees) up to which a face the mesh sees counts as a front view.
pub const FRONT_MAX_YAW_DEG: f64 = 35.0;

/// Largest [`SidePoints::outline_match_mm`] of a clear profile, millimetres.
pub const CLEAR_PROFILE_MM: f64 = 4.0;

/// Yaw (degrees) under which the mesh's face is taken as a front view without looking at
/// the outline.
pub const CLEARLY_FRONT_YAW_DEG: f64 = 20.0;

/// Smallest accepted head in a side photo: the profile's depth (nose tip to the back of the
/// head), photo pixels.
pub const MIN_PROFILE_DEPTH_PX: f64 = 80.0;

impl Models {
    /// Finds the side-view feature points of the head in a profile photo (either direction).
    ///
    /// A photo that [`Models::view`] judges a front view (a face turned less than
    /// [`CLEARLY_FRONT_YAW_DEG`], or less than [`FRONT_MAX_YAW_DEG`] when the outline is no
    /// clear profile) is refused ([`LandmarkError::FrontAsProfile`]).
    pub fn side(&self, image: Image<'_>) -> Result<SidePoints, LandmarkError> {
        let yaw = self
            .find_face(&image)
            .ok()
            .map(|f| crate::points::mesh_yaw_deg(&f.mesh));
        let front = |limit: f64| yaw.filter(|y| y.abs() < limit);
        if let Some(y) = front(CLEARLY_FRONT_YAW_DEG) {
            return Err(LandmarkError::FrontAsProfile { yaw_deg: y });
        }
        let profile = self.profile(&image);
        // On a true profile the mesh's yaw is no measurement (it has read 34 degrees on
        // one): a clear profile is taken as it is.
        if let Ok(p) = &profile
            && p.is_clear_profile()
        {
            return profile;
        }
        match front(FRONT_MAX_YAW_DEG) {
            Some(y) => Err(LandmarkError::FrontAsProfile { yaw_deg: y }),
            None => profile,
        }
    }

    /// Judges whether a photo shows a face from the front or a profile, and which way.
    ///
    /// Front: the face detector and the mesh find a face turned less than 20 degrees, or
    /// less than [`FRONT_MAX_YAW_DEG`] when the outline is no clear profile. Otherwise a
    /// profile, if the head's outline matches the generic head's profile (the direction is
    /// the better of the two matches). A photo with neither gives the face detector's
    /// error.
    pub fn view(&self, image: Image<'_>) -> Result<ViewGuess, LandmarkError> {
        self.judge(&image).map(|j| j.guess)
    }

    /// The view (as [`Models::view`] judges it) and its points in one pass: the face and
    /// the profile found while judging are not looked for again.
    ///
    /// `wanted`: the view the caller was told. A photo judged to show the other view is
    /// refused ([`LandmarkError::ProfileAsFront`], [`LandmarkError::FrontAsProfile`]); a
    /// photo that cannot be judged is analysed as `wanted` says (that analysis reports what
    /// is wrong). Returns the judgement too, `None` in that last case.
    pub fn find(
        &self,
        image: Image<'_>,
        wanted: Option<ViewKind>,
    ) -> Result<(Found, Option<ViewGuess>), LandmarkError> {
        let judged = match self.judge(&image) {
            Ok(j) => j,
            Err(e) => {
                return match wanted {
                    Some(ViewKind::Front) => self.front(image).map(|f| (Found::Front(f), None)),
                    Some(ViewKind::Side) => self.side(image).map(|s| (Found::Side(s), None)),
                    None => Err(e),
                };
            }
        };
        let Judged {
            guess,
            face,
            profile,
        } = judged;
        match (guess.view, wanted) {
            (PhotoView::Front, Some(ViewKind::Side)) => Err(LandmarkError::FrontAsProfile {
                yaw_deg: guess.yaw_deg.unwrap_or(0.0),
            }),
            (PhotoView::Side(_), Some(ViewKind::Front)) => Err(LandmarkError::ProfileAsFront {
                reason: guess.reason,
            }),
            (PhotoView::Front, _) => {
                let points = match face {
                    Some(face) => self.front_from(&image, face)?,
                    None => self.front(image)?,
                };
                Ok((Found::Front(points), Some(guess)))
            }
            (PhotoView::Side(_), _) => {
                let points = match profile {
                    Some(p) => p?,
                    None => self.profile(&image)?,
                };
                Ok((Found::Side(points), Some(guess)))
            }
        }
    }

    /// [`Models::view`], keeping the face and the profile it found.
    fn judge(&self, image: &Image<'_>) -> Result<Judged, LandmarkError> {
        let face = self.find_face(image);
        let yaw = face
            .as_ref()
            .ok()
            .map(|f| crate::points::mesh_yaw_deg(&f.mesh));
        let clearly_front = yaw.is_some_and(|y| y.abs() < CLEARLY_FRONT_YAW_DEG);
        // The profile is looked for at most once.
        let profile = (!clearly_front).then(|| self.profile(image));
        let clear_profile = profile
            .as_ref()
            .is_some_and(|p| p.as_ref().is_ok_and(SidePoints::is_clear_profile));
        if let Some(y) = yaw
            && (clearly_front || (y.abs() < FRONT_MAX_YAW_DEG && !clear_profile))
        {
            return Ok(Judged {
                guess: ViewGuess {
                    view: PhotoView::Front,
                    yaw_deg: yaw,
                    reason: format!("a face seen from the front, turned {:.0} degrees", y.abs()),
                },
                face: face.ok(),
                profile,
            });
        }
        match (face, profile) {
            (_, Some(Ok(p))) => Ok(Judged {
                guess: ViewGuess {
                    view: PhotoView::Side(p.facing),
                    yaw_deg: yaw,
                    reason: match yaw {
                        Some(y) => format!(
                            "the face is turned {:.0} degrees; the head's profile faces {}",
                            y.abs(),
                            p.facing.word()
                        ),
                        None => format!(
                            "no front face; the head's profile faces {}",
                            p.facing.word()
                        ),
                    },
                },
                face: None,
                profile: Some(Ok(p)),
            }),
            (Err(e), _) => Err(e),
            (Ok(_), Some(Err(e))) => Err(e),
            // (not reached: a face that is not clearly frontal has its profile looked for)
            (Ok(_), None) => Err(LandmarkError::NoProfile {
                width: image.width,
                height: image.height,
                reason: "no profile looked for".into(),
            }),
        }
    }

    /// The head in the segmentation of the whole photo, the best first guess of where it is.
    fn whole_head(&self, img: &Image<'_>) -> Result<Option<HeadBox>, LandmarkError> {
        let (w, h) = (img.width as f64, img.height as f64);
        let mask = self.segment(img, [0.0, 0.0], [w, h])?;
        Ok(head_box(&mask))
    }

    /// Squares `(origin, side)` (photo pixels) to look for the head in when the whole
    /// photo's segmentation did not show it, best guess first: a square around the face
    /// detector's largest box (the selfie model sometimes misses a bald or close-up head in
    /// the whole photo); squares over the photo's upper part (a small person in a large
    /// photo).
    fn head_squares(&self, img: &Image<'_>) -> Result<Vec<([f64; 2], f64)>, LandmarkError> {
        let (w, h) = (img.width as f64, img.height as f64);
        let mut squares = Vec::new();
        let (faces, _) = self.detect(img)?;
        if let Some(f) = faces
            .iter()
            .max_by(|a, b| (a.size[0] * a.size[1]).total_cmp(&(b.size[0] * b.size[1])))
        {
            let side = 4.0 * f.size[0].max(f.size[1]);
            squares.push(([f.centre[0] - side / 2.0, f.centre[1] - side / 2.5], side));
        }
        let side = 0.6 * w.min(h);
        for fy in [0.0, 0.3] {
            for fx in [0.5, 0.15, 0.85] {
                squares.push(([fx * (w - side), fy * (h - side)], side));
            }
        }
        Ok(squares)
    }

    /// The head in the segmentation of one square of [`Models::head_squares`], unless it
    /// runs off the square's top.
    fn head_in(
        &self,
        img: &Image<'_>,
        origin: [f64; 2],
        side: f64,
    ) -> Result<Option<HeadBox>, LandmarkError> {
        let mask = self.segment(img, origin, [side, side])?;
        Ok(head_box(&mask).filter(|b| b.top_y > origin[1] + mask.scale[1]))
    }

    /// One try at the profile: the crop around `head`, its edge, the generic profile
    /// aligned both ways (the better first).
    fn try_profile(
        &self,
        img: &Image<'_>,
        head: &HeadBox,
    ) -> Result<Option<(Edges, Alignment, Alignment)>, LandmarkError> {
        let (w, h) = (img.width as f64, img.height as f64);
        // A square crop around the head, for four to eight times the resolution.
        let side = 2.2 * head.depth_px;
        let mut origin = [head.centre_x - side / 2.0, head.top_y - 0.3 * head.depth_px];
        let mut mask = self.segment(img, origin, [side, side])?;
        // The head reaching the crop's top (the whole photo's mask missed the hair): once
        // more, higher, unless that is the photo's top already.
        let n = SEGMENTATION_SIDE;
        if origin[1] > 0.0 && mask.prob[..n].iter().any(|&p| p >= 0.5) {
            origin[1] = (origin[1] - 0.35 * side).max(-0.1 * side);
            mask = self.segment(img, origin, [side, side])?;
        }
        let mut edges = edge_points(&mask, [w, h]);
        if edges.points.len() < 50 {
            return Ok(None);
        }
        refine_edges(img, &mut edges, mask.scale[0].max(mask.scale[1]));
        let generic = generic_profile();
        let right = align(generic, &edges, Facing::Right, head);
        let left = align(generic, &edges, Facing::Left, head);
        Ok(Some(if right.residual_m <= left.residual_m {
            (edges, right, left)
        } else {
            (edges, left, right)
        }))
    }

    /// The direction of the photo's profile, if it shows one.
    /// (A clear direction only: a head seen from the front matches the generic profile
    /// about equally badly both ways.)
    pub(crate) fn profile_facing(&self, img: &Image<'_>) -> Option<Facing> {
        self.profile(img)
            .ok()
            .filter(SidePoints::is_clear_profile)
            .map(|p| p.facing)
    }

    /// The profile analysis of [`Models::side`], without the front-face check.
    fn profile(&self, img: &Image<'_>) -> Result<SidePoints, LandmarkError> {
        Self::check_image(img)?;
        let (w, h) = (img.width, img.height);
        let no_profile = |reason: String| LandmarkError::NoProfile {
            width: w,
            height: h,
            reason,
        };
        // The first head candidate whose outline matches the generic head's profile.
        let mut best_try: Option<(Edges, Alignment, Alignment)> = None;
        let mut small = None;
        // The whole photo's head first; then the squares, each segmented only when the
        // ones before it gave no good outline (each costs a segmentation, ~20 ms).
        let mut whole = self.whole_head(img)?;
        let mut squares: Option<std::vec::IntoIter<([f64; 2], f64)>> = None;
        loop {
            let head = match whole.take() {
                Some(head) => head,
                None => {
                    let pending = match &mut squares {
                        Some(pending) => pending,
                        None => squares.insert(self.head_squares(img)?.into_iter()),
                    };
                    let Some((origin, side)) = pending.next() else {
                        break;
                    };
                    match self.head_in(img, origin, side)? {
                        Some(head) => head,
                        None => continue,
                    }
                }
            };
            if head.depth_px < MIN_PROFILE_DEPTH_PX {
                small = Some(head.depth_px);
                continue;
            }
            let Some(t) = self.try_profile(img, &head)? else {
                continue;
            };
            let good = t.1.residual_m <= GOOD_ALIGN_RESIDUAL_M;
            if best_try
                .as_ref()
                .is_none_or(|b| t.1.residual_m < b.1.residual_m)
            {
                best_try = Some(t);
            }
            if good {
                break;
            }
        }
        let Some((edges, mut best, mut other)) = best_try else {
            return Err(match small {
                Some(d) => LandmarkError::FaceTooSmall { width_px: d },
                None => no_profile("no person's outline found".into()),
            });
        };
        if !best.residual_m.is_finite() || best.residual_m > MAX_ALIGN_RESIDUAL_M {
            return Err(no_profile(format!(
                "the outline does not look like a head in profile (it is {:.1} mm from the generic head's on average)",
                1000.0 * best.residual_m
            )));
        }
        // A second opinion on the direction: the face detector's box (it often finds a
        // profile's face, though the mesh cannot use it) lies on the face's side of the head.
        let (faces, _) = self.detect(img)?;
        let head_mid = {
            let (lo, hi) = edges
                .points
                .iter()
                .fold((f64::MAX, f64::MIN), |(lo, hi), e| {
                    (lo.min(e.at[0]), hi.max(e.at[0]))
                });
            (lo + hi) / 2.0
        };
        let detected = faces
            .iter()
            .filter(|f| {
                let q = best.generic_of(f.centre);
                q[1] > -0.05 && q[1] < 0.2
            })
            .max_by(|a, b| a.score.total_cmp(&b.score))
            .map(|f| {
                if f.centre[0] > head_mid {
                    Facing::Right
                } else {
                    Facing::Left
                }
            });
        let margin = other.residual_m / best.residual_m.max(1e-6);
        if detected.is_some_and(|d| d != best.facing)
            && margin < DETECTOR_OVERRULES_BELOW
            && other.residual_m <= 1.5 * MAX_ALIGN_RESIDUAL_M
        {
            std::mem::swap(&mut best, &mut other);
        }
        let generic = generic_profile();
        let mut warnings = Vec::new();
        if edges.touches_top {
            warnings.push(Warning::CutOff);
        }
        let agrees = detected.is_some_and(|d| d == best.facing);
        if margin < FACING_MARGIN && !agrees {
            warnings.push(Warning::FacingUncertain);
        }
        let mut found = place_points(generic, &edges, &best);
        find_ear(img, &best, &mut found);
        for &(name, forward, down) in SIDE_OFFSETS {
            if let Some((q, _)) = found.get_mut(name) {
                q[0] += forward * GENERIC_IOD_M;
                q[1] += down * GENERIC_IOD_M;
            }
        }
        // Confidence: how well the outline matches the generic profile, and how sure the
        // direction is.
        let base = ((1.0 - best.residual_m / MAX_ALIGN_RESIDUAL_M) * 1.2).clamp(0.3, 1.0)
            * if margin < FACING_MARGIN && !agrees {
                0.6
            } else {
                1.0
            };
        let (wf, hf) = (w as f64, h as f64);
        let mut points = BTreeMap::new();
        for (name, (q, kind)) in found {
            let [x, y] = best.photo_of(q);
            let mut p = Point {
                x,
                y,
                confidence: (base * kind.factor()).clamp(0.0, 1.0),
                source: kind.source(),
            };
            if !(0.0..=wf).contains(&p.x) || !(0.0..=hf).contains(&p.y) {
                p.x = p.x.clamp(0.0, wf);
                p.y = p.y.clamp(0.0, hf);
                p.confidence = p.confidence.min(0.1);
                warnings.push(Warning::OutsidePhoto { point: name });
            }
            points.insert(name, p);
        }
        // An optional outline point that falls on another point (a short chin, a neck
        // hidden by the collar) is left out: face fit refuses coincident points.
        for name in SIDE_OUTLINE_POINT_NAMES {
            let Some(p) = points.get(name).copied() else {
                continue;
            };
            let crowded = points
                .iter()
                .any(|(&n, q)| n != name && (q.x - p.x).hypot(q.y - p.y) < MIN_GAP_PX);
            if crowded {
                points.remove(name);
            }
        }
        // The face's skin between the eye, the nose's wing, the mouth's corner and the jaw.
        let skin = ["eye_r_outer", "nose_r_wing", "mouth_r_corner", "jaw_r_3"];
        let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
        for p in skin.iter().filter_map(|n| points.get(n)) {
            lo = [lo[0].min(p.x), lo[1].min(p.y)];
            hi = [hi[0].max(p.x), hi[1].max(p.y)];
        }
        warnings.extend(crate::drawn::warning(
            img.rgb,
            w,
            h,
            [lo[0], lo[1], hi[0], hi[1]],
        ));
        // The whole outline above the throat, the back of the head included: on 20
        // synthetic people the fit keeps 80 % of the exact points' gain with it and 74 %
        // with only the face's profile (far shots; `tests/synthetic.rs`).
        let mut above: Vec<[f64; 2]> = edges
            .points
            .iter()
            .map(|e| best.generic_of(e.at))
            .filter(|q| q[1] < best.chin_y + 0.04)
            .collect();
        above.sort_by(|a, b| a[1].total_cmp(&b[1]));
        let outline = above.into_iter().map(|q| best.photo_of(q)).collect();
        Ok(SidePoints {
            image_size: [w, h],
            facing: best.facing,
            points,
            outline,
            outline_match_mm: 1000.0 * best.residual_m,
            warnings,
        })
    }
}

impl Facing {
    /// "right" or "left".
    pub fn word(self) -> &'static str {
        match self {
            Facing::Right => "right",
            Facing::Left => "left",
        }
    }
}

/// Optional outline points closer than this to another point are left out, photo pixels
/// (face fit refuses points closer than 0.5 px).
const MIN_GAP_PX: f64 = 2.0;

/// Largest mean distance (after trimming) between the aligned generic profile and the
/// photo's outline that still counts as a head, metres (of the generic head).
const MAX_ALIGN_RESIDUAL_M: f64 = 0.008;
/// A match this close is taken without trying the other head candidates, metres.
const GOOD_ALIGN_RESIDUAL_M: f64 = 0.004;
/// The worse direction's residual must exceed the better one's by this factor, else the
/// direction is reported uncertain.
const FACING_MARGIN: f64 = 1.15;
/// The face detector's box decides the direction against the outline's match when the
/// worse direction's residual is less than this factor above the better one's.
const DETECTOR_OVERRULES_BELOW: f64 = 1.6;

/// Where the head is in the whole photo's mask.
#[derive(Debug, Clone, Copy)]
pub(crate) struct HeadBox {
    /// Photo y of the silhouette's top, pixels.
    pub(crate) top_y: f64,
    /// Photo x of the middle of the skull's rows, pixels.
    pub(crate) centre_x: f64,
    /// Largest width of the skull's rows (the profile's depth), pixels.
    pub(crate) depth_px: f64,
}

/// Thresholded cells of a mask: the largest 4-connected component of probability >= 0.5.
fn largest_component(mask: &Mask) -> Vec<bool> {
    let n = SEGMENTATION_SIDE;
    let inside: Vec<bool> = mask.prob.iter().map(|&p| p >= 0.5).collect();
    let mut label = vec![0u32; n * n];
    let (mut best, mut best_size, mut next) = (0u32, 0usize, 0u32);
    let mut stack = Vec::new();
    for start in 0..n * n {
        if !inside[start] || label[start] != 0 {
            continue;
        }
        next += 1;
        label[start] = next;
        stack.push(start);
        let mut size = 0;
        while let Some(c) = stack.pop() {
            size += 1;
            let (i, j) = (c % n, c / n);
            let mut visit = |k: usize| {
                if inside[k] && label[k] == 0 {
                    label[k] = next;
                    stack.push(k);
                }
            };
            if i > 0 {
                visit(c - 1);
            }
            if i + 1 < n {
                visit(c + 1);
            }
            if j > 0 {
                visit(c - n);
            }
            if j + 1 < n {
                visit(c + n);
            }
        }
        if size > best_size {
            (best, best_size) = (next, size);
        }
    }
    label.iter().map(|&l| l != 0 && l == best).collect()
}

/// `cells` (a [`SEGMENTATION_SIDE`] square, row by row) with its holes filled: the cells
/// outside it that no path of outside cells joins to the square's border. A patch of hair
/// or a shine that the segmentation took for background is no edge of the head (on the
/// synthetic people of `tests/synthetic.rs`, random shots: the side outline's 90th
/// percentile error 0.226 -> 0.205 inter-ocular distances, the fit from found points
/// 2.26 -> 2.20 mm).
fn fill_holes(mut cells: Vec<bool>) -> Vec<bool> {
    let n = SEGMENTATION_SIDE;
    let mut open = vec![false; n * n];
    let mut stack: Vec<usize> = (0..n)
        .flat_map(|k| [k, (n - 1) * n + k, k * n, k * n + n - 1])
        .filter(|&c| !cells[c])
        .collect();
    for &c in &stack {
        open[c] = true;
    }
    while let Some(c) = stack.pop() {
        let (i, j) = (c % n, c / n);
        let neighbours = [
            (i > 0).then(|| c - 1),
            (i + 1 < n).then_some(c + 1),
            (j > 0).then(|| c - n),
            (j + 1 < n).then_some(c + n),
        ];
        for k in neighbours.into_iter().flatten() {
            if !cells[k] && !open[k] {
                open[k] = true;
                stack.push(k);
            }
        }
    }
    for (c, o) in cells.iter_mut().zip(&open) {
        *c |= !*o;
    }
    cells
}

/// The head in the whole photo's mask: the largest component's top rows, down to 1.25 times
/// the widest row seen so far (a head is about 1.15 times as tall as it is deep).
pub(crate) fn head_box(mask: &Mask) -> Option<HeadBox> {
    let n = SEGMENTATION_SIDE;
    let cells = largest_component(mask);
    let rows: Vec<Option<(usize, usize)>> = (0..n)
        .map(|j| {
            let row = &cells[j * n..(j + 1) * n];
            let first = row.iter().position(|&c| c)?;
            let last = row.iter().rposition(|&c| c)?;
            Some((first, last))
        })
        .collect();
    let j0 = rows.iter().position(Option::is_some)?;
    let (sx, sy) = (mask.scale[0], mask.scale[1]);
    let (mut widest, mut sum_x, mut count) = (0.0f64, 0.0, 0.0);
    for (j, r) in rows.iter().enumerate().skip(j0) {
        let Some((a, b)) = r else { break };
        let width = (b - a + 1) as f64 * sx;
        let down = (j - j0) as f64 * sy;
        if down > 1.25 * widest && widest > 0.0 {
            break;
        }
        // The skull's rows (above the face's lower half) centre the crop.
        if down < 0.6 * widest.max(width) {
            sum_x += mask.origin[0] + (*a as f64 + *b as f64 + 1.0) / 2.0 * sx;
            count += 1.0;
        }
        widest = widest.max(width);
    }
    if count == 0.0 {
        return None;
    }
    Some(HeadBox {
        top_y: mask.origin[1] + j0 as f64 * sy,
        centre_x: sum_x / count,
        depth_px: widest,
    })
}

/// One point of a silhouette's edge.
#[derive(Debug, Clone, Copy)]
struct EdgePoint {
    /// Photo pixels (or, for the generic head, side-view metres: x forward, y down).
    at: [f64; 2],
    /// Outward unit normal (from inside to outside), same frame.
    normal: [f64; 2],
}

/// The edge of a mask's largest component.
#[derive(Debug, Clone)]
struct Edges {
    points: Vec<EdgePoint>,
    /// The silhouette reaches the photo's top edge (the head is cut off).
    touches_top: bool,
}

/// The largest component's edge: between each inside cell and each 4-neighbour outside it,
/// the point where the probability crosses 0.5 (linearly between the cells' centres).
/// Edges against the mask's border or beyond the photo are left out.
fn edge_points(mask: &Mask, photo: [f64; 2]) -> Edges {
    let n = SEGMENTATION_SIDE;
    let cells = fill_holes(largest_component(mask));
    let centre = |i: usize, j: usize| {
        [
            mask.origin[0] + (i as f64 + 0.5) * mask.scale[0],
            mask.origin[1] + (j as f64 + 0.5) * mask.scale[1],
        ]
    };
    let mut points = Vec::new();
    let mut touches_top = false;
    for j in 0..n {
        for i in 0..n {
            if !cells[j * n + i] {
                continue;
            }
            let c = centre(i, j);
            if c[1] < mask.scale[1] {
                touches_top = true;
            }
            let p_in = mask.prob[j * n + i] as f64;
            for (di, dj) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                let (ni, nj) = (i as i64 + di, j as i64 + dj);
                if ni < 0 || nj < 0 || ni >= n as i64 || nj >= n as i64 {
                    continue;
                }
                let (ni, nj) = (ni as usize, nj as usize);
                if cells[nj * n + ni] {
                    continue;
                }
                let o = centre(ni, nj);
                if !(0.0..photo[0]).contains(&o[0]) || !(0.0..photo[1]).contains(&o[1]) {
                    continue;
                }
                let p_out = mask.prob[nj * n + ni] as f64;
                let t = if p_in > p_out {
                    ((p_in - 0.5) / (p_in - p_out)).clamp(0.0, 1.0)
                } else {
                    0.5
                };
                // The normal: down the probability's slope (central differences over the
                // two cells, in photo units), or the neighbour's direction where flat.
                let grad = |i: usize, j: usize| {
                    let p = |i: usize, j: usize| mask.prob[j.min(n - 1) * n + i.min(n - 1)] as f64;
                    let gx = (p(i + 1, j) - p(i.saturating_sub(1), j)) / mask.scale[0];
                    let gy = (p(i, j + 1) - p(i, j.saturating_sub(1))) / mask.scale[1];
                    [gx, gy]
                };
                let (g0, g1) = (grad(i, j), grad(ni, nj));
                let g = [-(g0[0] + g1[0]), -(g0[1] + g1[1])];
                let len = g[0].hypot(g[1]);
                let normal = if len > 1e-9 && g[0] * di as f64 + g[1] * dj as f64 > 0.0 {
                    [g[0] / len, g[1] / len]
                } else {
                    [di as f64, dj as f64]
                };
                points.push(EdgePoint {
                    at: [c[0] + t * (o[0] - c[0]), c[1] + t * (o[1] - c[1])],
                    normal,
                });
            }
        }
    }
    Edges {
        points,
        touches_top,
    }
}

/// Moves each edge point along its normal (within 1.5 mask cells either way) to the
/// strongest colour change of the photo there: the segmentation is smooth at the scale of
/// its cells (3-6 photo pixels), and the lips, the nose's underside and the nasion are
/// smaller than that.
fn refine_edges(img: &Image<'_>, edges: &mut Edges, cell_px: f64) {
    let reach = 1.5 * cell_px;
    let steps = (2.0 * reach).ceil().max(2.0) as i64;
    let step = reach / steps as f64;
    for e in edges.points.iter_mut() {
        let at = |t: f64| {
            let p = [e.at[0] + t * e.normal[0], e.at[1] + t * e.normal[1]];
            crate::sample::bilinear(img, p[0], p[1], crate::sample::Border::Replicate)
        };
        let contrast = |t: f64| {
            let (a, b) = (at(t - 1.0), at(t + 1.0));
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt() as f64
        };
        let mut values = Vec::with_capacity(2 * steps as usize + 1);
        for k in -steps..=steps {
            let t = k as f64 * step;
            // A mild preference for the segmentation's own edge.
            values.push(contrast(t) * (1.0 - 0.2 * (t / reach).abs()));
        }
        let (best, &v) = values
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .unwrap_or((steps as usize, &0.0));
        // No clear edge (a background of the skin's colour): keep the segmentation's.
        if v < 12.0 {
            continue;
        }
        let mut t = (best as i64 - steps) as f64 * step;
        if best > 0 && best + 1 < values.len() {
            let (l, c, r) = (values[best - 1], values[best], values[best + 1]);
            let den = l - 2.0 * c + r;
            if den < 0.0 {
                t += 0.5 * (l - r) / den * step;
            }
        }
        e.at = [e.at[0] + t * e.normal[0], e.at[1] + t * e.normal[1]];
    }
}

/// The generic head's profile: its side silhouette's edge and its named side points, in
/// side-view metres (x = the model's z, forward; y = minus the model's y, down).
#[derive(Debug)]
struct GenericProfile {
    /// Edge points from the top of the head down to 4 cm below the chin.
    edge: Vec<EdgePoint>,
    /// Every side-view feature point (and the mirror-free positions of those off the
    /// midline, as a right profile shows them).
    points: BTreeMap<String, [f64; 2]>,
    /// Outward normal of the silhouette at the points on it.
    normals: BTreeMap<String, [f64; 2]>,
}

impl GenericProfile {
    fn at(&self, name: &str) -> [f64; 2] {
        self.points.get(name).copied().unwrap_or([0.0, 0.0])
    }
    fn normal(&self, name: &str) -> [f64; 2] {
        self.normals.get(name).copied().unwrap_or([0.0, -1.0])
    }
}

/// Grid step of the generic silhouette, metres.
const GENERIC_CELL_M: f64 = 0.001;

/// The generic profile, computed once (about 10 ms).
fn generic_profile() -> &'static GenericProfile {
    static PROFILE: OnceLock<GenericProfile> = OnceLock::new();
    PROFILE.get_or_init(|| {
        // The embedded asset is checked by the generic-model crate's own tests.
        let model = GenericModel::load().ok();
        build_generic_profile(model.as_ref())
    })
}

fn build_generic_profile(model: Option<&GenericModel>) -> GenericProfile {
    let Some(model) = model else {
        return GenericProfile {
            edge: Vec::new(),
            points: BTreeMap::new(),
            normals: BTreeMap::new(),
        };
    };
    let side = |v: u32| {
        let p = model.positions[v as usize];
        [p[2] as f64, -(p[1] as f64)]
    };
    let skin = model.part(Material::Skin);
    let mask = SideSilhouette::new(model, &model.triangles[skin], GENERIC_CELL_M);
    let mut points = BTreeMap::new();
    for f in model.feature_points_in(omokage_generic_model::View::Side) {
        points.insert(f.name.clone(), side(f.vertex));
    }
    // the mask is in (z, y) with y up; this frame has y down
    let chin_y = points.get("chin").map_or(f64::MAX, |p| p[1]);
    let edge: Vec<EdgePoint> = mask
        .boundary()
        .map(|(at, normal)| EdgePoint {
            at: [at[0], -at[1]],
            normal: [normal[0], -normal[1]],
        })
        .filter(|e| e.at[1] <= chin_y + 0.04)
        .collect();
    // The silhouette's normal at each named point on it: the mean of the edge's normals
    // within 4 mm.
    let mut normals = BTreeMap::new();
    for (name, p) in &points {
        let mut sum = [0.0, 0.0];
        for e in &edge {
            if dist(e.at, *p) < 0.004 {
                sum[0] += e.normal[0];
                sum[1] += e.normal[1];
            }
        }
        let len = sum[0].hypot(sum[1]);
        if len > 0.0 {
            normals.insert(name.clone(), [sum[0] / len, sum[1] / len]);
        }
    }
    GenericProfile {
        edge,
        points,
        normals,
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// A similarity from the generic profile (side-view metres) to the photo: `p = s R q + t`,
/// after mirroring the photo's x when the profile faces left.
#[derive(Debug, Clone, Copy)]
struct Alignment {
    facing: Facing,
    /// Photo pixels per metre.
    scale: f64,
    /// Rotation, radians (the head's pitch in the photo).
    angle: f64,
    /// Translation, photo pixels (mirrored x for a left profile).
    shift: [f64; 2],
    /// Trimmed mean distance of the generic edge to the photo's, metres.
    residual_m: f64,
    /// The generic chin's height, metres (side-view frame).
    chin_y: f64,
}

impl Alignment {
    fn mirror(&self, p: [f64; 2]) -> [f64; 2] {
        match self.facing {
            Facing::Right => p,
            Facing::Left => [-p[0], p[1]],
        }
    }
    /// Photo pixels of a generic-frame position.
    fn photo_of(&self, q: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.angle.sin_cos();
        let p = [
            self.scale * (c * q[0] - s * q[1]) + self.shift[0],
            self.scale * (s * q[0] + c * q[1]) + self.shift[1],
        ];
        self.mirror(p)
    }
    /// Generic-frame position of photo pixels.
    fn generic_of(&self, p: [f64; 2]) -> [f64; 2] {
        let p = self.mirror(p);
        let d = [
            (p[0] - self.shift[0]) / self.scale,
            (p[1] - self.shift[1]) / self.scale,
        ];
        let (s, c) = self.angle.sin_cos();
        [c * d[0] + s * d[1], -s * d[0] + c * d[1]]
    }
    /// A photo normal in the generic frame.
    fn normal_to_generic(&self, n: [f64; 2]) -> [f64; 2] {
        let n = self.mirror(n);
        let (s, c) = self.angle.sin_cos();
        [c * n[0] + s * n[1], -s * n[0] + c * n[1]]
    }
}

/// Aligns the generic profile to the photo's edge for one direction: a start from the
/// head's box (top, depth, the front at the nose), then trimmed iterative closest points
/// with a similarity.
fn align(g: &GenericProfile, edges: &Edges, facing: Facing, head: &HeadBox) -> Alignment {
    let mirror = |p: [f64; 2]| match facing {
        Facing::Right => p,
        Facing::Left => [-p[0], p[1]],
    };
    let photo: Vec<[f64; 2]> = edges.points.iter().map(|e| mirror(e.at)).collect();
    let (gtop, gfront, gback) = g
        .edge
        .iter()
        .fold((f64::MAX, f64::MIN, f64::MAX), |(t, f, b), e| {
            (t.min(e.at[1]), f.max(e.at[0]), b.min(e.at[0]))
        });
    let gdepth = gfront - gback;
    let mut a = Alignment {
        facing,
        scale: head.depth_px / gdepth.max(1e-3),
        angle: 0.0,
        shift: [0.0, 0.0],
        residual_m: f64::INFINITY,
        chin_y: g.at("chin")[1],
    };
    // Start: the tops level, the fronts of the skull's rows level.
    let skull_front = photo
        .iter()
        .filter(|p| p[1] < head.top_y + 0.8 * head.depth_px)
        .map(|p| p[0])
        .fold(f64::MIN, f64::max);
    a.shift = [skull_front - a.scale * gfront, head.top_y - a.scale * gtop];
    // Every other generic edge point is plenty (2 mm apart).
    let model: Vec<[f64; 2]> = g.edge.iter().step_by(2).map(|e| e.at).collect();
    if model.is_empty() || photo.is_empty() {
        return a;
    }
    let grid = PointGrid::new(&photo, 0.02 * head.depth_px.max(1.0));
    for iteration in 0..40 {
        let mut pairs: Vec<([f64; 2], [f64; 2], f64)> = model
            .iter()
            .map(|&q| {
                let p = a.photo_of(q);
                let p = a.mirror(p);
                let (near, d) = grid.nearest(&photo, p);
                (q, near, d)
            })
            .collect();
        pairs.sort_by(|x, y| x.2.total_cmp(&y.2));
        // Trim the worst 20 % (hair, the collar, an arm).
        let keep = (pairs.len() * 4 / 5).max(3);
        pairs.truncate(keep);
        a.residual_m = pairs.iter().map(|p| p.2).sum::<f64>() / keep as f64 / a.scale;
        if iteration == 39 {
            break;
        }
        let Some((scale, angle, shift)) = similarity(&pairs) else {
            break;
        };
        a.scale = scale;
        a.angle = angle.clamp(-0.35, 0.35);
        a.shift = shift;
    }
    a
}

/// Least-squares similarity `p = s R q + t` for pairs `(q, p, _)`.
fn similarity(pairs: &[([f64; 2], [f64; 2], f64)]) -> Option<(f64, f64, [f64; 2])> {
    let n = pairs.len() as f64;
    if n < 3.0 {
        return None;
    }
    let mut mq = [0.0; 2];
    let mut mp = [0.0; 2];
    for (q, p, _) in pairs {
        for k in 0..2 {
            mq[k] += q[k] / n;
            mp[k] += p[k] / n;
        }
    }
    let (mut sxx, mut sxy, mut qq) = (0.0, 0.0, 0.0);
    for (q, p, _) in pairs {
        let (a, b) = ([q[0] - mq[0], q[1] - mq[1]], [p[0] - mp[0], p[1] - mp[1]]);
        sxx += a[0] * b[0] + a[1] * b[1];
        sxy += a[0] * b[1] - a[1] * b[0];
        qq += a[0] * a[0] + a[1] * a[1];
    }
    if qq <= 0.0 {
        return None;
    }
    let angle = sxy.atan2(sxx);
    let scale = sxx.hypot(sxy) / qq;
    let (s, c) = angle.sin_cos();
    let shift = [
        mp[0] - scale * (c * mq[0] - s * mq[1]),
        mp[1] - scale * (s * mq[0] + c * mq[1]),
    ];
    (scale.is_finite() && scale > 0.0).then_some((scale, angle, shift))
}

/// A uniform grid over points, for nearest-point queries.
struct PointGrid {
    cell: f64,
    origin: [f64; 2],
    dims: [usize; 2],
    /// Indices of the points in each cell.
    cells: Vec<Vec<usize>>,
}

impl PointGrid {
    fn new(points: &[[f64; 2]], cell: f64) -> PointGrid {
        let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
        for p in points {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let dims = [
            (((hi[0] - lo[0]) / cell) as usize + 1).min(4096),
            (((hi[1] - lo[1]) / cell) as usize + 1).min(4096),
        ];
        let cell = cell
            .max((hi[0] - lo[0]) / dims[0] as f64)
            .max((hi[1] - lo[1]) / dims[1] as f64);
        let mut g = PointGrid {
            cell,
            origin: lo,
            dims,
            cells: vec![Vec::new(); dims[0] * dims[1]],
        };
        for (k, p) in points.iter().enumerate() {
            let [i, j] = g.index(*p);
            g.cells[j * dims[0] + i].push(k);
        }
        g
    }

    fn index(&self, p: [f64; 2]) -> [usize; 2] {
        let f =
            |v: f64, o: f64, n: usize| (((v - o) / self.cell).floor().max(0.0) as usize).min(n - 1);
        [
            f(p[0], self.origin[0], self.dims[0]),
            f(p[1], self.origin[1], self.dims[1]),
        ]
    }

    /// The nearest point to `p` and its distance (rings of cells outward until the best
    /// cannot improve; each ring's cells only, row by row, so a point far outside the grid
    /// costs the rings' perimeters and not their areas).
    fn nearest(&self, points: &[[f64; 2]], p: [f64; 2]) -> ([f64; 2], f64) {
        let [ci, cj] = self.index(p);
        // (the nearest so far, its squared distance)
        let mut best = ([0.0, 0.0], f64::INFINITY);
        let max_ring = self.dims[0].max(self.dims[1]);
        let scan = |i: usize, j: usize, best: &mut ([f64; 2], f64)| {
            for &k in &self.cells[j * self.dims[0] + i] {
                let (dx, dy) = (points[k][0] - p[0], points[k][1] - p[1]);
                let d2 = dx * dx + dy * dy;
                if d2 < best.1 {
                    *best = (points[k], d2);
                }
            }
        };
        for ring in 0..=max_ring {
            let (i0, i1) = (ci.saturating_sub(ring), (ci + ring).min(self.dims[0] - 1));
            let (j0, j1) = (cj.saturating_sub(ring), (cj + ring).min(self.dims[1] - 1));
            for j in j0..=j1 {
                if j.abs_diff(cj) == ring {
                    (i0..=i1).for_each(|i| scan(i, j, &mut best));
                } else {
                    if ci >= ring {
                        scan(ci - ring, j, &mut best);
                    }
                    if ring > 0 && ci + ring < self.dims[0] {
                        scan(ci + ring, j, &mut best);
                    }
                }
            }
            // Everything beyond this ring is at least `ring * cell` away (less the offset of
            // p inside its cell).
            let reach = ring as f64 * self.cell;
            if best.1 <= reach * reach {
                break;
            }
        }
        (best.0, dist(best.0, p))
    }
}

/// How a side point was placed (its confidence factor and source).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// An extreme of the face's profile (nose tip, lips, nasion, subnasale, chin).
    Shape,
    /// On the outline at a height or direction (forehead, neck).
    OnOutline,
    /// On the outline where hair may cover the skull (head top, back of the head, nape).
    UnderHair,
    /// Inside the head, from the face's profile points (eye, nose wing, mouth corner).
    FaceInside,
    /// Inside the head, from the whole profile (jaw, ear).
    HeadInside,
}

impl Kind {
    fn factor(self) -> f64 {
        match self {
            Kind::Shape => 0.85,
            Kind::OnOutline => 0.6,
            Kind::UnderHair => 0.45,
            // Under 0.2 (the fit leaves such a point to the generic head): carried from the
            // generic head by the profile's similarity, these say nothing the profile does
            // not, and they miss by the near side's perspective and the head's turn, which
            // the fit's camera knows and the carry does not (mean kept on the synthetic
            // people 76.7 -> 77.4 % phone-like, 80.3 -> 81.7 % far, against 0.35).
            Kind::FaceInside => 0.15,
            Kind::HeadInside => 0.5,
        }
    }
    fn source(self) -> Source {
        match self {
            Kind::Shape | Kind::OnOutline | Kind::UnderHair => Source::Profile,
            Kind::FaceInside | Kind::HeadInside => Source::Inside,
        }
    }
}

/// The generic head's distance between the outer eye corners, metres.
const GENERIC_IOD_M: f64 = 0.0916;

/// Corrections `(name, forward, down)` added to the side points, in inter-ocular distances
/// (toward the face, down): the mean offset of our rule from the generic head's vertex of
/// that name on 20 synthetic people photographed as phones do and from ten times as far
/// (`crates/landmarks/tests/synthetic.rs`), where the two agree: the back of the head's
/// vertex lies above the outline at the generic head's height, the forehead's above a
/// third of the way up, the upper forehead's behind the outline's extreme, the neck's front
/// higher and further forward, the under-chin point further back.
const SIDE_OFFSETS: &[(&str, f64, f64)] = &[
    ("back_of_head", 0.0, -0.045),
    ("forehead", 0.0, -0.09),
    ("upper_forehead", -0.09, 0.0),
    ("neck_front", 0.04, 0.055),
    ("under_chin", -0.055, 0.0),
];

/// Thickness of hair assumed over the skull's top and back, metres (as in the front view).
const HAIR_M: f64 = 0.01;

/// Places every side point, in the generic frame (metres, x forward, y down).
fn place_points(
    g: &GenericProfile,
    edges: &Edges,
    a: &Alignment,
) -> BTreeMap<&'static str, ([f64; 2], Kind)> {
    // The photo's edge in the generic frame.
    let cloud: Vec<EdgePoint> = edges
        .points
        .iter()
        .map(|e| EdgePoint {
            at: a.generic_of(e.at),
            normal: a.normal_to_generic(e.normal),
        })
        .collect();
    let gp = |n: &str| g.at(n);
    // Forward-facing edge points within a height band.
    let front_in = |y0: f64, y1: f64| {
        cloud
            .iter()
            .filter(move |e| e.normal[0] > 0.2 && e.at[1] >= y0 && e.at[1] <= y1)
            .map(|e| e.at)
    };
    let back_in = |y0: f64, y1: f64| {
        cloud
            .iter()
            .filter(move |e| e.normal[0] < -0.2 && e.at[1] >= y0 && e.at[1] <= y1)
            .map(|e| e.at)
    };
    let max_by = |it: &mut dyn Iterator<Item = [f64; 2]>, f: &dyn Fn([f64; 2]) -> f64| {
        it.max_by(|p, q| f(*p).total_cmp(&f(*q)))
    };
    // The deepest point below the chord from `a` to `b` among `pts` (depth measured toward
    // `inward`, a unit vector).
    let deepest = |pts: &mut dyn Iterator<Item = [f64; 2]>, a: [f64; 2], b: [f64; 2]| {
        let d = [b[0] - a[0], b[1] - a[1]];
        let len = d[0].hypot(d[1]).max(1e-9);
        max_by(pts, &|p| {
            // signed distance to the left of a->b in a y-down frame is behind the profile
            -((d[0] * (p[1] - a[1]) - d[1] * (p[0] - a[0])) / len)
        })
    };

    let mut out = BTreeMap::new();
    let nose_y = gp("nose_tip")[1];
    let nt =
        max_by(&mut front_in(nose_y - 0.025, nose_y + 0.025), &|p| p[0]).unwrap_or(gp("nose_tip"));
    out.insert("nose_tip", (nt, Kind::Shape));
    // The face's profile lies within a few centimetres behind the nose tip (the outline
    // faces forward elsewhere too: behind the ear, at the nape).
    let front_in = |y0: f64, y1: f64| front_in(y0, y1).filter(move |p| p[0] > nt[0] - 0.045);
    let gl = max_by(&mut front_in(nt[1] - 0.075, nt[1] - 0.025), &|p| p[0])
        .unwrap_or([nt[0] - 0.02, nt[1] - 0.045]);
    // Nasion: the deepest point of the bridge near the generic head's height for it (a
    // straight bridge has no clear deepest point).
    let prior = nt[1] + (gp("nasion")[1] - gp("nose_tip")[1]);
    let na = {
        let d = [gl[0] - nt[0], gl[1] - nt[1]];
        let len = d[0].hypot(d[1]).max(1e-9);
        max_by(
            &mut front_in(prior - 0.01, (prior + 0.01).min(nt[1] - 0.008)),
            &|p| {
                let depth = -(d[0] * (p[1] - nt[1]) - d[1] * (p[0] - nt[0])) / len;
                depth - 0.5 * (p[1] - prior).abs()
            },
        )
        .unwrap_or(gp("nasion"))
    };
    out.insert("nasion", (na, Kind::Shape));
    // Under the nose: the subnasale is the deepest point below the chord from the nose
    // tip to where the generic head has the upper lip; the upper lip is the most forward
    // point below it; the lips' parting (stomion) the deepest below the chord to where the
    // generic head has the lower lip, the lower lip the most forward point below that.
    let offset = |p: [f64; 2], from: &str, to: &str| {
        let (f, t) = (gp(from), gp(to));
        [p[0] + t[0] - f[0], p[1] + t[1] - f[1]]
    };
    let ul_guess = offset(nt, "nose_tip", "upper_lip");
    let sn = deepest(
        &mut front_in(nt[1] + 0.002, ul_guess[1] + 0.004),
        ul_guess,
        nt,
    )
    .unwrap_or(gp("subnasale"));
    out.insert("subnasale", (sn, Kind::Shape));
    let ul =
        max_by(&mut front_in(sn[1] + 0.003, ul_guess[1] + 0.012), &|p| p[0]).unwrap_or(ul_guess);
    out.insert("upper_lip", (ul, Kind::Shape));
    let ll_guess = offset(ul, "upper_lip", "lower_lip");
    let stomion = deepest(
        &mut front_in(ul[1] + 0.002, ll_guess[1] + 0.004),
        ll_guess,
        ul,
    )
    .unwrap_or([ul[0], (ul[1] + ll_guess[1]) / 2.0]);
    let ll = max_by(
        &mut front_in(stomion[1] + 0.002, ll_guess[1] + 0.012),
        &|p| p[0],
    )
    .unwrap_or(ll_guess);
    out.insert("lower_lip", (ll, Kind::Shape));
    // Chin: the outline's extreme in the generic silhouette's normal at its chin.
    let chin_n = g.normal("chin");
    let chin_guess = {
        let (c, l) = (gp("chin"), gp("lower_lip"));
        [ll[0] + c[0] - l[0], ll[1] + c[1] - l[1]]
    };
    let ch = max_by(
        &mut cloud
            .iter()
            .filter(|e| {
                e.at[1] > ll[1] + 0.015
                    && e.at[1] < ll[1] + 0.09
                    && dist(e.at, chin_guess) < 0.03
                    && e.normal[0] * chin_n[0] + e.normal[1] * chin_n[1] > 0.0
            })
            .map(|e| e.at),
        &|p| p[0] * chin_n[0] + p[1] * chin_n[1],
    )
    .unwrap_or(gp("chin"));
    out.insert("chin", (ch, Kind::Shape));

    // Top of the head: the silhouette's top, less the hair, near the generic proportions.
    // (At the generic head's top's place: the top is too flat to place it by its shape.)
    let top_x = gp("head_top")[0];
    let top = cloud
        .iter()
        .filter(|e| e.normal[1] < -0.2 && (e.at[0] - top_x).abs() < 0.004 && e.at[1] < na[1] - 0.04)
        .map(|e| e.at)
        .min_by(|p, q| p[1].total_cmp(&q[1]))
        .map(|p| [top_x, p[1]])
        .unwrap_or(gp("head_top"));
    let generic_top = gp("head_top")[1];
    let ht_y = (top[1] + HAIR_M)
        .clamp(generic_top - 0.02, generic_top + 0.02)
        .max(top[1]);
    let ht = [top[0], ht_y];
    out.insert("head_top", (ht, Kind::UnderHair));
    // Forehead: a third of the way from the nasion up to the top of the head.
    let fy = na[1] + (ht[1] - na[1]) / 3.0;
    let fh = max_by(&mut front_in(fy - 0.0015, fy + 0.0015), &|p| p[0])
        .map(|p| [p[0], fy])
        .unwrap_or(gp("forehead"));
    out.insert("forehead", (fh, Kind::OnOutline));
    // The back of the head: the outline at the generic head's height (the back is too flat
    // to place it by its shape: its most posterior point wanders up and down by 0.1
    // inter-ocular distances; at the generic height it is off by half that).
    let boh_y = gp("back_of_head")[1];
    let bo = max_by(&mut back_in(boh_y - 0.002, boh_y + 0.002), &|p| -p[0])
        .map(|p| [p[0], boh_y])
        .unwrap_or(gp("back_of_head"));
    out.insert("back_of_head", (bo, Kind::UnderHair));
    // The skull's outline points: the extreme in the generic normal there.
    for (name, kind) in [
        ("upper_forehead", Kind::OnOutline),
        ("crown", Kind::UnderHair),
        ("occiput_upper", Kind::UnderHair),
    ] {
        let n = g.normal(name);
        let guess = gp(name);
        let p = max_by(
            &mut cloud
                .iter()
                .filter(|e| {
                    e.normal[0] * n[0] + e.normal[1] * n[1] > 0.3
                        && dist(e.at, guess) < 0.05
                        && e.at[1] < na[1]
                })
                .map(|e| e.at),
            &|p| p[0] * n[0] + p[1] * n[1],
        )
        .unwrap_or(guess);
        out.insert(name, (p, kind));
    }
    // Neck: 2.5 cm below the chin, front and back.
    let neck_y = ch[1] + (gp("neck_front")[1] - gp("chin")[1]);
    let nf = max_by(
        &mut front_in(neck_y - 0.002, neck_y + 0.002).filter(|p| p[0] < ch[0]),
        &|p| p[0],
    )
    .map(|p| [p[0], neck_y])
    .unwrap_or([gp("neck_front")[0], neck_y]);
    out.insert("neck_front", (nf, Kind::OnOutline));
    let neck_back_y = ch[1] + (gp("neck_back")[1] - gp("chin")[1]);
    let nb = max_by(
        &mut back_in(neck_back_y - 0.002, neck_back_y + 0.002),
        &|p| -p[0],
    )
    .map(|p| [p[0], neck_back_y])
    .unwrap_or([gp("neck_back")[0], neck_back_y]);
    out.insert("neck_back", (nb, Kind::UnderHair));
    // Throat: the deepest point between the chin and the neck's front.
    let th = deepest(
        &mut cloud
            .iter()
            .filter(|e| {
                e.at[1] > ch[1]
                    && e.at[1] < nf[1] + 0.01
                    && e.at[0] < ch[0]
                    && e.at[0] > nf[0] - 0.01
                    && (e.normal[0] > 0.2 || e.normal[1] > 0.2)
            })
            .map(|e| e.at),
        nf,
        ch,
    )
    .unwrap_or(gp("throat"));
    out.insert("throat", (th, Kind::OnOutline));
    let mid = [(ch[0] + th[0]) / 2.0, (ch[1] + th[1]) / 2.0];
    let uc = cloud
        .iter()
        .filter(|e| e.normal[1] > 0.2)
        .map(|e| e.at)
        .min_by(|p, q| dist(*p, mid).total_cmp(&dist(*q, mid)))
        .unwrap_or(gp("under_chin"));
    out.insert("under_chin", (uc, Kind::OnOutline));
    // (Only near the back: under the chin the outline can face backward too.)
    // The nape: the outline at the generic head's height below the neck's back (the
    // deepest point of the curve between the back of the head and the neck, as it was
    // placed before, sat 0.18 inter-ocular distances above the vertex on 20 synthetic
    // people: the curve is shallow, its deepest point wanders).
    let nape_y = nb[1] + (gp("nape")[1] - gp("neck_back")[1]);
    let np = max_by(&mut back_in(nape_y - 0.002, nape_y + 0.002), &|p| -p[0])
        .map(|p| [p[0], nape_y])
        .unwrap_or([gp("nape")[0], nape_y]);
    out.insert("nape", (np, Kind::UnderHair));

    // Inside points: the generic head's, carried by a similarity fitted to the points
    // found on the profile (the face's for the face's, all for the jaw and the ear).
    let carry = |names: &[&str],
                 targets: &[&str],
                 kind: Kind,
                 out: &mut BTreeMap<&'static str, ([f64; 2], Kind)>| {
        let pairs: Vec<([f64; 2], [f64; 2], f64)> = names
            .iter()
            .filter_map(|n| out.get(n).map(|(p, _)| (gp(n), *p, 0.0)))
            .collect();
        let (s, ang, t) = similarity(&pairs).unwrap_or((1.0, 0.0, [0.0, 0.0]));
        let (sn, cs) = ang.sin_cos();
        for &name in targets {
            let q = gp(name);
            let p = [
                s * (cs * q[0] - sn * q[1]) + t[0],
                s * (sn * q[0] + cs * q[1]) + t[1],
            ];
            out.insert(static_name(name), (p, kind));
        }
    };
    carry(
        &[
            "nasion",
            "nose_tip",
            "subnasale",
            "upper_lip",
            "lower_lip",
            "chin",
        ],
        &["eye_r_outer", "nose_r_wing", "mouth_r_corner"],
        Kind::FaceInside,
        &mut out,
    );
    carry(
        &[
            "nasion",
            "nose_tip",
            "chin",
            "forehead",
            "back_of_head",
            "head_top",
            "neck_front",
            "neck_back",
        ],
        &["jaw_r_3", "ear_top", "ear_bottom", "tragus"],
        Kind::HeadInside,
        &mut out,
    );
    out
}

/// Ear search: how far (fractions of the ear's height) the ear may lie from where the
/// proportions put it, either way.
const EAR_REACH: f64 = 0.35;
/// The ear's width as a fraction of its height (adult ears: 0.5-0.6).
const EAR_WIDTH: f64 = 0.55;
/// The ring's score must beat the proportional place's by this factor to move the ear.
const EAR_MIN_GAIN: f64 = 1.15;
/// ... and be at least this mean brightness step, 8-bit levels (an ear under hair or in
/// shadow shows none).
const EAR_MIN_STEP: f64 = 4.0;

/// Moves the ear's points (top, bottom, tragus) to the ear seen in the photo: the ear's rim
/// is a ring of edges running along it (the helix against the skin or hair behind it,
/// the lobe). A ring of the ear's size, open at the front where the ear joins the head, is
/// slid over the photo within [`EAR_REACH`] of the proportional place; its score is the
/// mean brightness step across the ring (between points just inside and just outside it,
/// along its normal, so strokes that run across the ring, like hair's, score little). The ear moves to the best place when that beats
/// the proportional one by [`EAR_MIN_GAIN`] and stays under hair otherwise.
fn find_ear(
    img: &Image<'_>,
    align: &Alignment,
    found: &mut BTreeMap<&'static str, ([f64; 2], Kind)>,
) {
    let (Some(&(top, _)), Some(&(bottom, _)), Some(&(tragus, _))) = (
        found.get("ear_top"),
        found.get("ear_bottom"),
        found.get("tragus"),
    ) else {
        return;
    };
    // In the generic frame (metres, x toward the face): the ear's height, axis and the
    // ring's centre behind the tragus.
    let height = (top[0] - bottom[0]).hypot(top[1] - bottom[1]);
    if height <= 0.0 {
        return;
    }
    let up = [(top[0] - bottom[0]) / height, (top[1] - bottom[1]) / height];
    let back = [-up[1], up[0]];
    let back = if back[0] > 0.0 {
        [-back[0], -back[1]]
    } else {
        back
    };
    let (a, b) = (EAR_WIDTH * height / 2.0, height / 2.0);
    let mid = [(top[0] + bottom[0]) / 2.0, (top[1] + bottom[1]) / 2.0];
    // the front of the ring at the tragus's depth
    let along = (tragus[0] - mid[0]) * back[0] + (tragus[1] - mid[1]) * back[1];
    let centre = [
        mid[0] + (along + a) * back[0],
        mid[1] + (along + a) * back[1],
    ];
    // The ring, from 50 degrees above the front round the back to 50 below: photo points
    // and their outward normals.
    let ring: Vec<([f64; 2], [f64; 2])> = (0..48)
        .map(|k| {
            let t = (50.0 + 260.0 * k as f64 / 47.0).to_radians();
            // t = 0 toward the face (-back), 90 deg up
            let (st, ct) = t.sin_cos();
            let q = [
                centre[0] - a * ct * back[0] + b * st * up[0],
                centre[1] - a * ct * back[1] + b * st * up[1],
            ];
            let nq = [
                -b * ct * back[0] + a * st * up[0],
                -b * ct * back[1] + a * st * up[1],
            ];
            let p = align.photo_of(q);
            let p2 = align.photo_of([q[0] + 1e-3 * nq[0], q[1] + 1e-3 * nq[1]]);
            let n = [p2[0] - p[0], p2[1] - p[1]];
            let l = n[0].hypot(n[1]).max(1e-12);
            (p, [n[0] / l, n[1] / l])
        })
        .collect();
    let px_per_m = align.scale;
    let reach = EAR_REACH * height * px_per_m;
    let luma = |x: f64, y: f64| {
        let c = crate::sample::bilinear(img, x, y, crate::sample::Border::Replicate);
        0.3 * c[0] as f64 + 0.59 * c[1] as f64 + 0.11 * c[2] as f64
    };
    let h = (0.04 * height * px_per_m).max(1.0);
    let score = |d: [f64; 2]| {
        let mut sum = 0.0;
        for (p, n) in &ring {
            let (x, y) = (p[0] + d[0], p[1] + d[1]);
            sum += (luma(x - h * n[0], y - h * n[1]) - luma(x + h * n[0], y + h * n[1])).abs();
        }
        sum / ring.len() as f64
    };
    let step = (reach / 12.0).max(1.0);
    let n = (reach / step).ceil() as i64;
    let here = score([0.0, 0.0]);
    let mut best = ([0.0, 0.0], here);
    for j in -n..=n {
        for i in -n..=n {
            let d = [i as f64 * step, j as f64 * step];
            if d[0].hypot(d[1]) > reach {
                continue;
            }
            let v = score(d);
            if v > best.1 {
                best = (d, v);
            }
        }
    }
    if best.1 < EAR_MIN_GAIN * here || best.1 < EAR_MIN_STEP {
        return;
    }
    // The shift back in the generic frame.
    let o = align.generic_of([0.0, 0.0]);
    let g = align.generic_of(best.0);
    let dg = [g[0] - o[0], g[1] - o[1]];
    for name in ["ear_top", "ear_bottom", "tragus"] {
        if let Some((q, _)) = found.get_mut(name) {
            q[0] += dg[0];
            q[1] += dg[1];
        }
    }
}

/// The `'static` name of a side point.
fn static_name(name: &str) -> &'static str {
    SIDE_POINT_NAMES
        .iter()
        .chain(SIDE_OUTLINE_POINT_NAMES.iter())
        .find(|&&n| n == name)
        .copied()
        .unwrap_or("?")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holes_are_filled_and_bays_are_not() {
        let n = SEGMENTATION_SIDE;
        // A ring (rows and columns 50..150) with a hole (80..120) and a bay cut in from the
        // ring's right side (rows 60..70, columns 130..150).
        let cells: Vec<bool> = (0..n * n)
            .map(|c| {
                let (i, j) = (c % n, c / n);
                let ring = (50..150).contains(&i) && (50..150).contains(&j);
                let hole = (80..120).contains(&i) && (80..120).contains(&j);
                let bay = (130..150).contains(&i) && (60..70).contains(&j);
                ring && !hole && !bay
            })
            .collect();
        let filled = fill_holes(cells.clone());
        assert!(filled[100 * n + 100], "the hole is filled");
        assert!(!filled[65 * n + 140], "the bay stays open");
        assert!(!filled[10 * n + 10], "outside stays outside");
        let added = filled
            .iter()
            .zip(&cells)
            .filter(|(f, c)| **f && !**c)
            .count();
        assert_eq!(added, 40 * 40);
    }
}
