//! From the mesh, the detection and the silhouette to the named front-view points.

use std::collections::BTreeMap;

use crate::mesh::oval_side;
use crate::{Analysis, Point, Source, Warning};

/// The generic head's proportions used to place points the mesh does not define, in units
/// of the generic head (metres, y up), from `assets/generic-head/head.json` (checked by a
/// test against the model).
pub(crate) mod generic {
    /// Height of the outer eye corners.
    pub const EYE_Y: f64 = 0.0027;
    /// Half the distance between the outer eye corners.
    pub const EYE_HALF_X: f64 = 0.0458;
    /// Height of the subnasale.
    pub const SUBNASALE_Y: f64 = -0.0513;
    /// Height of the chin.
    pub const CHIN_Y: f64 = -0.1084;
    /// Height of the earlobe's bottom (`ear_bottom`).
    pub const EAR_BOTTOM_Y: f64 = -0.0461;
    /// Height of the cheekbone outline points.
    pub const CHEEKBONE_Y: f64 = -0.0109;
    /// Height of the temple outline points.
    pub const TEMPLE_Y: f64 = 0.0327;
    /// Height of the neck outline points (2.5 cm below the chin).
    pub const NECK_Y: f64 = -0.1342;
    /// Half the width of the neck at the neck points.
    pub const NECK_HALF_X: f64 = 0.0511;
    /// Height of the top of the skull.
    pub const HEAD_TOP_Y: f64 = 0.1207;
}

/// The photo's face frame: origin between the outer eye corners, `u` from the subject's
/// right outer eye corner to the left one (image right), `v` perpendicular to it, down.
#[derive(Debug, Clone, Copy)]
struct Frame {
    origin: [f64; 2],
    u: [f64; 2],
    v: [f64; 2],
}

impl Frame {
    fn new(right_eye: [f64; 2], left_eye: [f64; 2]) -> Frame {
        let d = [left_eye[0] - right_eye[0], left_eye[1] - right_eye[1]];
        let n = d[0].hypot(d[1]).max(1e-9);
        let u = [d[0] / n, d[1] / n];
        Frame {
            origin: [
                (right_eye[0] + left_eye[0]) / 2.0,
                (right_eye[1] + left_eye[1]) / 2.0,
            ],
            u,
            v: [-u[1], u[0]],
        }
    }

    /// (across, down) of a photo position, pixels.
    fn local(&self, p: [f64; 2]) -> [f64; 2] {
        let d = [p[0] - self.origin[0], p[1] - self.origin[1]];
        [
            d[0] * self.u[0] + d[1] * self.u[1],
            d[0] * self.v[0] + d[1] * self.v[1],
        ]
    }

    /// Photo position of (across, down), pixels.
    fn photo(&self, a: f64, d: f64) -> [f64; 2] {
        [
            self.origin[0] + a * self.u[0] + d * self.v[0],
            self.origin[1] + a * self.u[1] + d * self.v[1],
        ]
    }
}

/// Confidence factors by kind of point (times the face's base confidence).
const INNER_FACTOR: f64 = 0.95;
const OUTLINE_FACTOR: f64 = 0.8;
const SILHOUETTE_FACTOR: f64 = 0.45;
const PROPORTIONS_FACTOR: f64 = 0.25;
/// The temples' share of the outline's confidence: the oval there runs 0.07-0.1
/// inter-ocular distances from the generic head's temple points, inward or outward with
/// the camera's distance (20 synthetic people), so no fixed offset corrects it.
const TEMPLE_FACTOR: f64 = 0.6;
/// Mesh points whose height is less sure: the nose tip and the subnasale sit 0.06
/// inter-ocular distances above the generic head's on 20 synthetic people, near and far,
/// but not on the astronaut photo, so no offset is applied; their confidence is lowered
/// by [`UNSURE_HEIGHT_FACTOR`] instead.
const UNSURE_HEIGHT: [&str; 2] = ["nose_tip", "subnasale"];
/// See [`UNSURE_HEIGHT`].
const UNSURE_HEIGHT_FACTOR: f64 = 0.6;

/// Yaw (degrees) above which a warning is given.
const TURNED_WARNING_DEG: f64 = 15.0;
/// Roll (degrees) above which a warning is given.
const TILTED_WARNING_DEG: f64 = 8.0;

/// The head's yaw from the mesh's depth at the outer eye corners, degrees (positive: the
/// subject's left side is farther from the camera).
pub(crate) fn mesh_yaw_deg(mesh: &[[f64; 3]]) -> f64 {
    let (r, l) = (mesh[33], mesh[263]);
    let gap = (l[0] - r[0]).hypot(l[1] - r[1]);
    (l[2] - r[2]).atan2(gap).to_degrees()
}

/// The named points of a front photo, with the warnings found on the way.
pub(crate) fn front_points(a: &Analysis) -> (BTreeMap<&'static str, Point>, Vec<Warning>) {
    let mut warnings = Vec::new();
    let m = |i: usize| [a.mesh[i][0], a.mesh[i][1]];
    let mid = |i: usize, j: usize| {
        [
            (a.mesh[i][0] + a.mesh[j][0]) / 2.0,
            (a.mesh[i][1] + a.mesh[j][1]) / 2.0,
        ]
    };
    let frame = Frame::new(m(33), m(263));

    // Head pose from the mesh: roll from the eye line, yaw from the depth of the outer eye
    // corners (mesh z is in the same units as x, y).
    let roll_deg = frame.u[1].atan2(frame.u[0]).to_degrees();
    let eye_gap = frame.local(m(263))[0] - frame.local(m(33))[0];
    let yaw_deg = (a.mesh[263][2] - a.mesh[33][2]).atan2(eye_gap).to_degrees();
    if yaw_deg.abs() > TURNED_WARNING_DEG {
        warnings.push(Warning::Turned { yaw_deg });
    }
    if roll_deg.abs() > TILTED_WARNING_DEG {
        warnings.push(Warning::Tilted { roll_deg });
    }

    let base = (a.presence * a.face.score).sqrt();
    // Outline points on the side turned away from the camera are less reliable. Positive
    // yaw: the subject's left eye is farther away.
    let side_factor = |left: bool| {
        let away = if left { yaw_deg } else { -yaw_deg };
        (1.0 - away.max(0.0) / 45.0).max(0.3)
    };
    let mut out = BTreeMap::new();
    let mut put = |name: &'static str, p: [f64; 2], confidence: f64, source: Source| {
        out.insert(
            name,
            Point {
                x: p[0],
                y: p[1],
                confidence: confidence.clamp(0.0, 1.0),
                source,
            },
        );
    };
    let inner = base * INNER_FACTOR;
    for &(name, i) in MESH_POINTS {
        let factor = if UNSURE_HEIGHT.contains(&name) {
            UNSURE_HEIGHT_FACTOR
        } else {
            1.0
        };
        put(name, m(i), inner * factor, Source::Mesh);
    }
    for &(name, i, j) in MESH_MIDPOINTS {
        put(name, mid(i, j), inner, Source::Mesh);
    }
    for (name, upper, lower) in [
        ("brow_r_top", &BROW_R_UPPER, &BROW_R_LOWER),
        ("brow_l_top", &BROW_L_UPPER, &BROW_L_LOWER),
    ] {
        // The highest point of the brow's middle line (between its upper and lower edges):
        // the top of the parabola through its highest mesh point and their neighbours (the
        // mesh points are a quarter of the brow apart).
        let line: Vec<[f64; 2]> = upper
            .iter()
            .zip(lower.iter())
            .map(|(&i, &j)| frame.local(mid(i, j)))
            .collect();
        let Some(k) = (0..line.len()).min_by(|&a, &b| line[a][1].total_cmp(&line[b][1])) else {
            continue;
        };
        let top = if k > 0 && k + 1 < line.len() {
            parabola_top(line[k - 1], line[k], line[k + 1]).unwrap_or(line[k])
        } else {
            line[k]
        };
        put(name, frame.photo(top[0], top[1]), inner, Source::Mesh);
    }

    // Heights in the face frame (pixels, down positive).
    let eye_h = 0.0;
    let subnasale_h = frame.local(m(SUBNASALE))[1];
    let chin_h = frame.local(m(152))[1];
    // Generic-head units to pixels, vertically: from the eye-to-chin distance.
    let px_per_m_v = (chin_h - eye_h) / (generic::EYE_Y - generic::CHIN_Y);
    let px_per_m_u = eye_gap / (2.0 * generic::EYE_HALF_X);
    // A height given in the generic head's terms, placed between the eyes and the subnasale.
    let nose_scale = |y: f64| {
        eye_h
            + (generic::EYE_Y - y) / (generic::EYE_Y - generic::SUBNASALE_Y) * (subnasale_h - eye_h)
    };
    let ear_h = nose_scale(generic::EAR_BOTTOM_Y);
    for left in [true, false] {
        let side = oval_side(left);
        let chain: Vec<[f64; 2]> = side.iter().map(|&i| frame.local(m(i))).collect();
        let outline = base * OUTLINE_FACTOR * side_factor(left);
        let names = if left { JAW_L } else { JAW_R };
        for (&name, f) in names.iter().zip(JAW_FRACTIONS) {
            let h = chin_h + f * (ear_h - chin_h);
            let [x, d] = at_height(&chain, h);
            put(name, frame.photo(x, d), outline, Source::Outline);
        }
        let (cheek, temple) = if left {
            ("cheekbone_l", "temple_l")
        } else {
            ("cheekbone_r", "temple_r")
        };
        let [x, d] = at_height(&chain, nose_scale(generic::CHEEKBONE_Y));
        put(cheek, frame.photo(x, d), outline, Source::Outline);
        let [x, d] = at_height(&chain, nose_scale(generic::TEMPLE_Y));
        put(
            temple,
            frame.photo(x, d),
            outline * TEMPLE_FACTOR,
            Source::Outline,
        );
    }
    put("chin", m(152), base * OUTLINE_FACTOR, Source::Outline);

    // Head top: the silhouette's top above the forehead, less the hair, kept near the
    // generic head's proportions.
    let chin_a = frame.local(m(152))[0];
    let forehead = frame.local(m(10));
    let generic_top = eye_h - (generic::HEAD_TOP_Y - generic::EYE_Y) * px_per_m_v;
    let max_gap = 0.05 * (chin_h - eye_h);
    let top = scan(
        a,
        &frame,
        forehead,
        [0.0, -1.0],
        2.0 * (chin_h - eye_h),
        max_gap,
    );
    match top {
        Some(t) => {
            let silhouette_top = forehead[1] - t;
            let d = head_top_height(silhouette_top, generic_top, px_per_m_v);
            put(
                "head_top",
                frame.photo(forehead[0], d),
                base * SILHOUETTE_FACTOR,
                Source::Silhouette,
            );
        }
        None => {
            warnings.push(Warning::NoSilhouette { point: "head_top" });
            put(
                "head_top",
                frame.photo(forehead[0], generic_top),
                base * PROPORTIONS_FACTOR,
                Source::Proportions,
            );
        }
    }

    // Neck: the silhouette's edges on the line 2.5 cm below the chin.
    let neck_h = chin_h + (generic::CHIN_Y - generic::NECK_Y) * px_per_m_v;
    for left in [true, false] {
        let name = if left { "neck_l" } else { "neck_r" };
        let sign = if left { 1.0 } else { -1.0 };
        let generic_half = generic::NECK_HALF_X * px_per_m_u;
        let found = scan(
            a,
            &frame,
            [chin_a, neck_h],
            [sign, 0.0],
            2.0 * generic_half,
            0.0,
        )
        .filter(|&w| (0.4 * generic_half..=1.6 * generic_half).contains(&w));
        match found {
            Some(w) => put(
                name,
                frame.photo(chin_a + sign * w, neck_h),
                base * SILHOUETTE_FACTOR,
                Source::Silhouette,
            ),
            None => {
                warnings.push(Warning::NoSilhouette { point: name });
                put(
                    name,
                    frame.photo(chin_a + sign * generic_half, neck_h),
                    base * PROPORTIONS_FACTOR,
                    Source::Proportions,
                );
            }
        }
    }
    // The mesh's landmarks sit a little apart from the generic head's vertices of the same
    // name: moved by the mean offsets measured (see FRONT_OFFSETS).
    for &(name, across, down) in FRONT_OFFSETS {
        if let Some(p) = out.get_mut(name) {
            let [a, d] = frame.local([p.x, p.y]);
            let [x, y] = frame.photo(a + across * eye_gap, d + down * eye_gap);
            (p.x, p.y) = (x, y);
        }
    }
    // Points off the photo (a face at the edge) are clamped onto it: face fit refuses
    // points outside the image.
    let (w, h) = (a.image_size[0] as f64, a.image_size[1] as f64);
    for (&name, p) in out.iter_mut() {
        if !(0.0..=w).contains(&p.x) || !(0.0..=h).contains(&p.y) {
            p.x = p.x.clamp(0.0, w);
            p.y = p.y.clamp(0.0, h);
            p.confidence = p.confidence.min(OUTSIDE_CONFIDENCE);
            warnings.push(Warning::OutsidePhoto { point: name });
        }
    }
    (out, warnings)
}

/// Corrections `(name, across, down)` added to the points found, in inter-ocular
/// distances (outer eye corners) of the face frame: across toward the image's right, down
/// perpendicular to the eye line. They undo the mean offset of MediaPipe's landmark (or our
/// rule) from the generic head's vertex of that name, measured on 20 synthetic people
/// photographed as phones do and from ten times as far
/// (`crates/landmarks/tests/synthetic.rs`), kept only where the two agree and the
/// astronaut photo's hand-placed points show the same offset: the outer eye corners lie
/// inside and below the mesh's, the brows' ends outside it, the lower lip's border above
/// it, the jaw's middle and back points below the mesh's oval. The nose tip and the
/// subnasale are the exception: the generic head's vertices of those names (the most
/// anterior midline point, the deepest point under the nose) project 0.05 and 0.066
/// inter-ocular distances below the mesh's landmarks, measured on the generic head itself
/// (ten random and ten far shots: `offsets_on_the_generic_head` in the synthetic test), while
/// a person marking the astronaut by hand puts them where the mesh does, at the tip one sees.
const FRONT_OFFSETS: &[(&str, f64, f64)] = &[
    ("eye_l_outer", 0.02, -0.02),
    ("eye_r_outer", -0.028, -0.02),
    ("brow_l_inner", 0.033, 0.0),
    ("brow_r_inner", -0.04, 0.0),
    ("brow_l_outer", -0.06, 0.0),
    ("brow_r_outer", 0.052, 0.0),
    ("nose_tip", 0.0, 0.05),
    ("subnasale", 0.0, 0.066),
    ("lower_lip", 0.0, -0.053),
    ("jaw_l_2", 0.0, 0.08),
    ("jaw_r_2", 0.0, 0.085),
    ("jaw_l_3", 0.0, 0.085),
    ("jaw_r_3", 0.0, 0.088),
];

/// Largest confidence of a point that fell outside the photo and was clamped onto its edge.
const OUTSIDE_CONFIDENCE: f64 = 0.1;

/// The skull's top (face-frame height, pixels) from the silhouette's top and the generic
/// head's proportions.
fn head_top_height(silhouette_top: f64, generic_top: f64, px_per_m: f64) -> f64 {
    let hair = HAIR_M * px_per_m;
    let tolerance = HEAD_TOP_TOLERANCE_M * px_per_m;
    // Never above the silhouette; otherwise the silhouette less the hair, within the
    // tolerance of the generic proportions.
    (silhouette_top + hair)
        .clamp(generic_top - tolerance, generic_top + tolerance)
        .max(silhouette_top)
}

/// Thickness of hair assumed over the skull's top, metres.
const HAIR_M: f64 = 0.01;
/// How far the skull's top may be from the generic head's proportions, metres.
const HEAD_TOP_TOLERANCE_M: f64 = 0.02;

/// Walks from `start` (face frame) along `dir` (unit, face frame) while the silhouette holds
/// (probability >= 0.5, gaps up to `max_gap` px bridged), up to `max_len` px; returns the
/// distance to the silhouette's edge, or `None` if `start` is outside it, the walk ran out,
/// or it reached the photo's border first (the silhouette is cut off there).
fn scan(
    a: &Analysis,
    frame: &Frame,
    start: [f64; 2],
    dir: [f64; 2],
    max_len: f64,
    max_gap: f64,
) -> Option<f64> {
    const STEP: f64 = 0.5;
    let (w, h) = (a.image_size[0] as f64, a.image_size[1] as f64);
    let at = |t: f64| frame.photo(start[0] + t * dir[0], start[1] + t * dir[1]);
    let prob = |t: f64| {
        let p = at(t);
        a.mask.at(p[0], p[1])
    };
    if prob(0.0) < 0.5 {
        return None;
    }
    let mut last_inside = 0.0;
    let mut t = STEP;
    while t <= max_len {
        let [x, y] = at(t);
        if !(0.0..=w).contains(&x) || !(0.0..=h).contains(&y) {
            return None;
        }
        if prob(t) >= 0.5 {
            last_inside = t;
        } else if t - last_inside > max_gap {
            // Refine the crossing between last_inside and last_inside + STEP.
            let (p0, p1) = (prob(last_inside), prob(last_inside + STEP));
            let f = if p0 > p1 {
                ((p0 - 0.5) / (p0 - p1)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            return Some(last_inside + f * STEP);
        }
        t += STEP;
    }
    None
}

/// The point of a chain (face frame, from the chin upward) at height `h`, linearly
/// interpolated; the nearest end if the chain does not reach it.
fn at_height(chain: &[[f64; 2]], h: f64) -> [f64; 2] {
    for w in chain.windows(2) {
        let (a, b) = (w[0], w[1]);
        if (a[1] - h) * (b[1] - h) <= 0.0 && a[1] != b[1] {
            let t = (h - a[1]) / (b[1] - a[1]);
            return [a[0] + t * (b[0] - a[0]), h];
        }
    }
    let nearest = chain
        .iter()
        .min_by(|p, q| (p[1] - h).abs().total_cmp(&(q[1] - h).abs()));
    nearest.copied().unwrap_or([0.0, h])
}

/// Named points that are one mesh point.
const MESH_POINTS: &[(&str, usize)] = &[
    ("eye_r_outer", 33),
    ("eye_r_inner", 133),
    ("eye_l_inner", 362),
    ("eye_l_outer", 263),
    ("nose_tip", 4),
    ("nose_r_wing", 64),
    ("nose_l_wing", 294),
    ("subnasale", SUBNASALE),
    ("mouth_r_corner", 61),
    ("mouth_l_corner", 291),
    ("upper_lip", 0),
    ("lower_lip", 17),
];

/// The subnasale's mesh point.
const SUBNASALE: usize = 2;

/// The extreme of the parabola `y(x)` through three points (`b` the extreme one of them),
/// kept between `a` and `c`; `None` when they are in a line or not ordered along x.
fn parabola_top(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> Option<[f64; 2]> {
    let (d1, d2) = (b[0] - a[0], c[0] - b[0]);
    if d1 * d2 <= 0.0 {
        return None;
    }
    // y = y_b + s (x - x_b) + q (x - x_b)^2 through a and c
    let (s1, s2) = ((b[1] - a[1]) / d1, (c[1] - b[1]) / d2);
    let q = (s2 - s1) / (d1 + d2);
    if q.abs() < 1e-12 {
        return None;
    }
    let s = s1 + q * d1;
    let lo = a[0].min(c[0]);
    let hi = a[0].max(c[0]);
    let x = (b[0] - s / (2.0 * q)).clamp(lo, hi);
    let t = x - b[0];
    Some([x, b[1] + s * t + q * t * t])
}

/// Named points halfway between two mesh points (the brow's ends, between its upper and
/// lower edges).
const MESH_MIDPOINTS: &[(&str, usize, usize)] = &[
    ("brow_r_outer", 70, 46),
    ("brow_r_inner", 107, 55),
    ("brow_l_outer", 300, 276),
    ("brow_l_inner", 336, 285),
];

/// The brows' upper and lower edges, outer to inner (pairs across the brow).
const BROW_R_UPPER: [usize; 5] = [70, 63, 105, 66, 107];
const BROW_R_LOWER: [usize; 5] = [46, 53, 52, 65, 55];
const BROW_L_UPPER: [usize; 5] = [300, 293, 334, 296, 336];
const BROW_L_LOWER: [usize; 5] = [276, 283, 282, 295, 285];

/// Jaw points: fractions of the way from the chin's height to the earlobe's (the generic
/// head's). On perspective photos the mesh's oval runs about 9 mm above the projected jaw
/// points (0.1 inter-ocular distances on 20 synthetic people; 0.1-0.18 on the astronaut);
/// lower fractions (0.15, 0.36, 0.6) fix that but make the fit from far, nearly
/// orthographic photos worse (old_wide: 2.14 -> 2.62 mm), so they stay the generic's until
/// the fit models perspective.
const JAW_FRACTIONS: [f64; 3] = [0.2, 0.5, 0.75];
const JAW_L: &[&str; 3] = &["jaw_l_1", "jaw_l_2", "jaw_l_3"];
const JAW_R: &[&str; 3] = &["jaw_r_1", "jaw_r_2", "jaw_r_3"];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generic_proportions_are_the_generic_heads() {
        let model = omokage_generic_model::GenericModel::load().unwrap();
        let at = |name: &str| {
            let f = model.feature_point(name).unwrap();
            model.positions[f.vertex as usize]
        };
        let close = |a: f64, b: f32| (a - b as f64).abs() < 2e-4;
        assert!(close(generic::EYE_Y, at("eye_l_outer")[1]));
        assert!(close(generic::EYE_HALF_X, at("eye_l_outer")[0]));
        assert!(close(generic::SUBNASALE_Y, at("subnasale")[1]));
        assert!(close(generic::CHIN_Y, at("chin")[1]));
        assert!(close(generic::EAR_BOTTOM_Y, at("ear_bottom")[1]));
        assert!(close(generic::CHEEKBONE_Y, at("cheekbone_l")[1]));
        assert!(close(generic::TEMPLE_Y, at("temple_l")[1]));
        assert!(close(generic::NECK_Y, at("neck_l")[1]));
        assert!(close(generic::NECK_HALF_X, at("neck_l")[0]));
        assert!(close(generic::HEAD_TOP_Y, at("head_top")[1]));
    }

    #[test]
    fn at_height_interpolates_along_the_chain() {
        let chain = [[0.0, 10.0], [4.0, 6.0], [5.0, 0.0]];
        assert_eq!(at_height(&chain, 8.0), [2.0, 8.0]);
        assert_eq!(at_height(&chain, 3.0), [4.5, 3.0]);
        assert_eq!(at_height(&chain, -5.0), [5.0, 0.0]);
    }

    #[test]
    fn head_top_stays_under_the_silhouette_and_near_the_proportions() {
        // 1000 px per metre: hair 10 px, tolerance 20 px; heights negative = up.
        assert_eq!(head_top_height(-100.0, -95.0, 1000.0), -90.0);
        // Big hair: the silhouette far above, the proportions hold.
        assert_eq!(head_top_height(-200.0, -95.0, 1000.0), -115.0);
        // A silhouette cut low (a bald head lost in the background): never above it.
        assert_eq!(head_top_height(-60.0, -95.0, 1000.0), -60.0);
    }
}
