//! Photos like the ones people bring, with exact feature points: a phone camera at arm's
//! length (perspective), the head slightly turned, a room or outdoor background, varied skin
//! tone, light and clothes, sensor noise and JPEG.
//!
//! # Conventions
//! - World coordinates are the model's (metres, y up, z toward the front camera, x to the
//!   subject's left); the head turns about its *pivot*, the midpoint of the two tragus
//!   vertices (between the ears), which stays in place.
//! - Head rotation `R = Ry(yaw) * Rx(-pitch) * Rz(roll)` (roll applied first), degrees:
//!   **yaw > 0** turns the face toward the subject's left (the nose moves toward +x: to the
//!   image's right in a front photo); **pitch > 0** lifts the chin (the face looks up);
//!   **roll > 0** tilts the head toward the subject's right shoulder (the subject's left
//!   side goes up: counter-clockwise in a front photo).
//! - Cameras are level (no tilt or roll), looking along the view's axis: front along -z
//!   (from +z), side right along +x (from the subject's right, face toward the image's
//!   right), side left along -x (from the subject's left, face toward the image's left).
//!   The camera stands `distance_m` from the pivot along that axis, shifted sideways and
//!   up or down so that the pivot appears at `head_centre` (a head high in the frame is
//!   seen from a little below, as with a phone held at chest height).
//! - Pixels: x to the right, y downward, (0, 0) the top-left corner of the image, pixel
//!   `(i, j)` centred at `(i + 0.5, j + 0.5)`: the convention of [`PointsFile`] and of the
//!   renderer. The principal point is the image centre; pixels are square.
//! - The photo is rendered at [`SUPERSAMPLE`] times its size and box-filtered down in
//!   linear light (anti-aliased edges); a final pixel is the mean of its sub-pixels, whose
//!   centres average to the pixel's centre, so the convention holds exactly.

use std::path::Path;

use omokage_face_fit::PointsFile;
use omokage_generic_model::{GenericModel, Material, View};
use omokage_render::transform::{self, Mat4};
use omokage_render::{
    Background, Camera, DrawOptions, Light, Mesh, Renderer, Texture, linear_to_srgb8,
    srgb8_to_linear,
};

use super::background::{BackgroundKind, background_linear};
use super::body::{self, Body};
use super::rng::Rng;
use crate::PersonError;
use crate::photo::Photo;

/// Render resolution factor: the photo is rendered at `SUPERSAMPLE x` its size, then
/// box-filtered down.
pub const SUPERSAMPLE: u32 = 2;
/// Largest side of a shot, pixels.
pub const MAX_SHOT_SIDE: u32 = 4096;
/// The diagonal of a 36 x 24 mm frame, millimetres: a 35 mm-equivalent focal length `F`
/// is `F / 43.27` image diagonals.
pub const FULL_FRAME_DIAGONAL_MM: f32 = 43.266_615;
/// Height of a typical head (chin to crown) in metres, used by [`CameraShot::random`] to
/// frame the head.
const HEAD_HEIGHT_M: f32 = 0.23;

/// Where the camera stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ShotView {
    /// In front of the face, looking along -z.
    Front,
    /// At the subject's right, looking along +x: the right profile, face toward the image's
    /// right (the side view's reference orientation).
    SideRight,
    /// At the subject's left, looking along -x: the left profile, face toward the image's
    /// left (face fit mirrors it).
    SideLeft,
}

impl ShotView {
    /// All three views.
    pub const ALL: [ShotView; 3] = [ShotView::Front, ShotView::SideRight, ShotView::SideLeft];

    /// The points-file view: front or side.
    pub fn view(self) -> View {
        match self {
            ShotView::Front => View::Front,
            _ => View::Side,
        }
    }

    /// Unit vectors of the optical axis (forward) and of the image's right, world.
    fn axes(self) -> ([f64; 3], [f64; 3]) {
        match self {
            ShotView::Front => ([0.0, 0.0, -1.0], [1.0, 0.0, 0.0]),
            ShotView::SideRight => ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
            ShotView::SideLeft => ([-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]),
        }
    }

    fn index(self) -> u64 {
        match self {
            ShotView::Front => 0,
            ShotView::SideRight => 1,
            ShotView::SideLeft => 2,
        }
    }
}

/// The light of a shot: one directional key light plus ambient light, in linear units
/// (1 = full), each with a colour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShotLight {
    /// Direction toward the key light, degrees from the optical axis toward the image's
    /// right (as the camera sees it).
    pub azimuth_deg: f32,
    /// Direction toward the key light, degrees above the horizontal.
    pub elevation_deg: f32,
    /// Key light intensity (Lambert diffuse), linear.
    pub key: f32,
    /// Ambient intensity, linear.
    pub ambient: f32,
    /// Linear RGB colour of the key light (white = `[1, 1, 1]`): warm or cool.
    pub key_colour: [f32; 3],
    /// Linear RGB colour of the ambient light (and of the background's cast).
    pub ambient_colour: [f32; 3],
}

impl Default for ShotLight {
    /// White light from the upper left of the camera, key 0.7, ambient 0.35.
    fn default() -> Self {
        ShotLight {
            azimuth_deg: -25.0,
            elevation_deg: 25.0,
            key: 0.7,
            ambient: 0.35,
            key_colour: [1.0; 3],
            ambient_colour: [1.0; 3],
        }
    }
}

impl ShotLight {
    /// Unit direction toward the key light in the camera's frame: (right, up, toward the
    /// camera).
    fn camera_direction(&self) -> [f64; 3] {
        let (a, e) = (
            (self.azimuth_deg as f64).to_radians(),
            (self.elevation_deg as f64).to_radians(),
        );
        [a.sin() * e.cos(), e.sin(), a.cos() * e.cos()]
    }
}

/// One synthetic photo: camera, head pose, light, person, background and sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraShot {
    /// Where the camera stands.
    pub view: ShotView,
    /// Distance from the camera to the head's pivot (between the ears) along the optical
    /// axis, metres (phone photos: about 0.6-1.5).
    pub distance_m: f32,
    /// Focal length as a 35 mm equivalent, millimetres (phone main cameras: about 24-28;
    /// 2x / 3x tele or a cropped photo: 45-80). In pixels it is
    /// `focal_35mm / 43.27 * image diagonal` ([`CameraShot::focal_px`]), so the framing does
    /// not depend on the resolution.
    pub focal_35mm: f32,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Head rotation, degrees (see the module's conventions for the signs).
    pub yaw_deg: f32,
    /// Head rotation, degrees.
    pub pitch_deg: f32,
    /// Head rotation, degrees.
    pub roll_deg: f32,
    /// Where the head's pivot appears, as fractions of the image width and height from the
    /// top-left corner (`[0.5, 0.5]` is the centre).
    pub head_centre: [f32; 2],
    /// The light.
    pub light: ShotLight,
    /// Linear RGB multiplier on the skin texels of the texture (`[1, 1, 1]`: unchanged);
    /// eyes, teeth and tongue keep their colour.
    pub skin_tone: [f32; 3],
    /// What is behind the person.
    pub background: BackgroundKind,
    /// Seed of the background.
    pub background_seed: u64,
    /// Neck and clothes under the head; `None`: the head alone.
    pub body: Option<Body>,
    /// Lens and processing softness: Gaussian blur sigma, pixels (0: none).
    pub blur_px: f32,
    /// Sensor noise standard deviation, sRGB 8-bit units (0: none).
    pub noise_sigma: f32,
    /// Seed of the noise.
    pub noise_seed: u64,
    /// JPEG quality 1-100 of a compression round trip; `None`: no compression.
    pub jpeg_quality: Option<u8>,
    /// Thickness of hair over the scalp, metres (0: the skull's own outline, as the generic
    /// texture's painted hair shows it). The generic texture's scalp is drawn this far out
    /// along the surface, thinning to nothing at the hairline ([`hair_weights`]), so the
    /// photo's outline is the hair's while the true points (the skull's top, the back of
    /// the head) stay on the skull, hidden under it.
    pub hair_m: f32,
}

/// sRGB skin colours from light to dark (cheek, under white light), for
/// [`CameraShot::random`].
const SKIN_TONES: [[u8; 3]; 8] = [
    [246, 222, 204],
    [232, 196, 170],
    [222, 178, 145],
    [200, 150, 112],
    [176, 122, 88],
    [140, 94, 66],
    [104, 68, 48],
    [74, 48, 36],
];

/// Clothing colours, sRGB.
const CLOTHES: [[u8; 3]; 16] = [
    [30, 32, 38],
    [40, 50, 80],
    [70, 75, 85],
    [235, 235, 230],
    [150, 150, 155],
    [120, 30, 40],
    [40, 80, 60],
    [190, 170, 140],
    [80, 110, 150],
    [200, 80, 60],
    [220, 190, 80],
    [110, 70, 110],
    [220, 150, 160],
    [60, 120, 130],
    [90, 60, 40],
    [170, 200, 220],
];

/// Approximate linear RGB of a black body at `kelvin`, normalised to green = 1 (2000 to
/// 10000 K).
fn blackbody(kelvin: f32) -> [f32; 3] {
    // Tanner Helland's fit, in sRGB bytes, then linearised.
    let t = (kelvin / 100.0).clamp(20.0, 100.0);
    let r = if t <= 66.0 {
        255.0
    } else {
        329.7 * (t - 60.0).powf(-0.1332)
    };
    let g = if t <= 66.0 {
        99.47 * t.ln() - 161.1
    } else {
        288.1 * (t - 60.0).powf(-0.0755)
    };
    let b = if t >= 66.0 {
        255.0
    } else if t <= 19.0 {
        0.0
    } else {
        138.5 * (t - 10.0).ln() - 305.0
    };
    let c = [r, g, b].map(|v| srgb8_to_linear(v.clamp(0.0, 255.0) as u8));
    c.map(|v| v / c[1].max(1e-3))
}

/// A light colour at `kelvin` after the camera's automatic white balance, which removes
/// most but not all of the cast (`residual` of it, on a log scale).
fn light_colour(kelvin: f32, residual: f32) -> [f32; 3] {
    let c = blackbody(kelvin).map(|v| v.max(1e-3).powf(residual));
    let luma = 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
    c.map(|v| v / luma)
}

impl CameraShot {
    /// A plain shot: 1 m, 26 mm equivalent, 768 x 1024 px, the head upright at
    /// `[0.5, 0.42]` of the frame, default light, unchanged skin, a room background, the
    /// default body, no blur, noise or JPEG.
    pub fn new(view: ShotView) -> Self {
        CameraShot {
            view,
            distance_m: 1.0,
            focal_35mm: 26.0,
            width: 768,
            height: 1024,
            yaw_deg: 0.0,
            pitch_deg: 0.0,
            roll_deg: 0.0,
            head_centre: [0.5, 0.42],
            light: ShotLight::default(),
            skin_tone: [1.0; 3],
            background: BackgroundKind::Room,
            background_seed: 0,
            body: Some(Body::default()),
            blur_px: 0.0,
            noise_sigma: 0.0,
            noise_seed: 0,
            jpeg_quality: None,
            hair_m: 0.0,
        }
    }

    /// A realistic random shot of `view`. The person, clothes, room, light (relative to the
    /// camera), phone (image size, lens, noise, JPEG) and the approximate distance depend
    /// on `seed` only, so the front and side shots of one seed look like one photo session
    /// (the subject turned in front of the same camera); the exact distance, head pose and
    /// framing also depend on the view.
    ///
    /// Drawn: distance 0.6-1.5 m; 24-28 mm (70 %) or 45-78 mm (tele); half of the photos
    /// cropped so the head is 30-55 % of the image height, and any photo cropped or widened
    /// so the head is 18-60 % of it; yaw, pitch and roll normal with
    /// sigma 2.5 deg, clamped to +-5 deg; the head's pivot at 38-62 % of the width and
    /// 30-50 % of the height, the head inside the frame; key light within +-55 deg of the
    /// axis and 0-45 deg up, 2700-7000 K after white balance; one of 8 skin tones with a
    /// little hue jitter; a room (55 %), outdoor (20 %) or wall (25 %) background; blur
    /// 0.2-0.7 px, noise 0.8-3.5, JPEG quality 72-95.
    pub fn random(seed: u64, view: ShotView) -> Self {
        let mut s = Rng::new(seed, 1);
        let mut v = Rng::new(seed, 2 + view.index());
        // phone and framing habits of the session
        let (w, h) = {
            let long = [640u32, 800, 960, 1024, 1280][s.index(5)];
            let short = long * 3 / 4;
            match s.index(10) {
                0 => (long, long),
                1 | 2 => (long, short),
                _ => (short, long),
            }
        };
        let base_distance = s.range(0.6, 1.5);
        let tele = s.chance(0.3);
        let focal = if tele {
            s.range(45.0, 78.0)
        } else {
            s.range(24.0, 28.0)
        };
        // half of the people crop their photo to the head and shoulders
        let crop = s.chance(0.5).then(|| s.range(0.3, 0.55));
        let kind = match s.index(20) {
            0..=10 => BackgroundKind::Room,
            11..=14 => BackgroundKind::Outdoor,
            _ => BackgroundKind::Wall,
        };
        let background_seed = s.next_u64();
        // the person
        let t = s.range(0.0, (SKIN_TONES.len() - 1) as f32);
        let (i, f) = (t.floor() as usize, t.fract());
        let a = SKIN_TONES[i].map(srgb8_to_linear);
        let b = SKIN_TONES[(i + 1).min(SKIN_TONES.len() - 1)].map(srgb8_to_linear);
        let base = GENERIC_SKIN.map(srgb8_to_linear);
        let hue = [s.range(-0.05, 0.05), 0.0, s.range(-0.06, 0.06)];
        let skin_tone: [f32; 3] =
            std::array::from_fn(|k| (a[k] + (b[k] - a[k]) * f) / base[k] * (1.0 + hue[k]));
        let cloth = CLOTHES[s.index(CLOTHES.len())];
        let cj = s.range(0.85, 1.15);
        let body = Body {
            clothing: cloth.map(|c| (c as f32 * cj).clamp(0.0, 255.0) as u8),
            neck_length_m: s.range(0.012, 0.032),
            shoulder_half_width_m: s.range(0.19, 0.245),
            chest_half_depth_m: s.range(0.095, 0.125),
            shoulder_slope_deg: s.range(14.0, 26.0),
            chest_forward_m: s.range(0.0, 0.03),
            collar_scale: s.range(1.06, 1.2),
            arm_radius_m: s.range(0.042, 0.058),
        };
        // the light of the session
        let outdoor = kind == BackgroundKind::Outdoor;
        let kelvin = if outdoor {
            s.range(5000.0, 7000.0)
        } else {
            s.range(2700.0, 6500.0)
        };
        let sky = if outdoor {
            s.range(6500.0, 10000.0)
        } else {
            kelvin + s.range(-800.0, 800.0)
        };
        let residual = s.range(0.15, 0.4);
        let key = s.range(0.45, 0.95);
        let ambient = (s.range(0.8, 1.25) - key).clamp(0.15, 0.5);
        let light = ShotLight {
            azimuth_deg: s.range(-55.0, 55.0),
            elevation_deg: s.range(0.0, 45.0),
            key,
            ambient,
            key_colour: light_colour(kelvin, residual),
            ambient_colour: light_colour(sky, residual),
        };
        let blur_px = s.range(0.2, 0.7);
        let noise_sigma = s.range(0.8, 3.5);
        let jpeg_quality = Some(s.range(72.0, 96.0) as u8);
        // this view
        let distance_m = (base_distance * v.range(0.93, 1.07)).clamp(0.6, 1.5);
        let diag = ((w as f32).powi(2) + (h as f32).powi(2)).sqrt();
        let fpx = |f: f32| f / FULL_FRAME_DIAGONAL_MM * diag;
        let mut focal_35mm = focal;
        let hf = HEAD_HEIGHT_M * fpx(focal_35mm) / (distance_m * h as f32);
        let target = crop.unwrap_or(hf).clamp(0.18, 0.6);
        focal_35mm *= target / hf;
        let fp = fpx(focal_35mm);
        let ext_x = 0.125 * fp / (distance_m * w as f32);
        let (lo, hi) = ((ext_x + 0.04).max(0.38), (1.0 - ext_x - 0.04).min(0.62));
        let cx = if lo < hi { v.range(lo, hi) } else { 0.5 };
        let top = 0.15 * fp / (distance_m * h as f32);
        let (lo, hi) = ((top + 0.05).max(0.3), 0.5f32);
        let cy = if lo < hi {
            v.range(lo, hi)
        } else {
            lo.min(0.6)
        };
        CameraShot {
            view,
            distance_m,
            focal_35mm,
            width: w,
            height: h,
            yaw_deg: v.normal_clamped(2.5, 5.0),
            pitch_deg: v.normal_clamped(2.5, 5.0),
            roll_deg: v.normal_clamped(2.5, 5.0),
            head_centre: [cx, cy],
            light,
            skin_tone,
            background: kind,
            background_seed,
            body: Some(body),
            blur_px,
            noise_sigma,
            noise_seed: v.next_u64(),
            jpeg_quality,
            hair_m: 0.0,
        }
    }

    /// The same shot at another resolution. With the same aspect ratio the framing is the
    /// same (the focal length is a 35 mm equivalent, relative to the image diagonal) and
    /// the blur (pixels) scales with the diagonal, so the photo looks the same, only smaller
    /// or larger; the noise (8-bit units per pixel) stays.
    pub fn with_size(mut self, width: u32, height: u32) -> Self {
        let old = (self.width as f32 * self.width as f32 + self.height as f32 * self.height as f32)
            .sqrt();
        let new = (width as f32 * width as f32 + height as f32 * height as f32).sqrt();
        if old > 0.0 && new > 0.0 {
            self.blur_px *= new / old;
        }
        self.width = width;
        self.height = height;
        self
    }

    /// Focal length in pixels (`focal_35mm / 43.27 * image diagonal`).
    pub fn focal_px(&self) -> f64 {
        let d = (self.width as f64).hypot(self.height as f64);
        self.focal_35mm as f64 / FULL_FRAME_DIAGONAL_MM as f64 * d
    }

    /// Head rotation matrix (model frame), see the module's conventions.
    pub fn rotation(&self) -> Mat4 {
        transform::mul(
            transform::rotate_y(self.yaw_deg.to_radians()),
            transform::mul(
                transform::rotate_x(-self.pitch_deg.to_radians()),
                transform::rotate_z(self.roll_deg.to_radians()),
            ),
        )
    }

    fn validate(&self) -> Result<(), PersonError> {
        let bad = |m: String| Err(PersonError::Invalid(format!("camera shot: {m}")));
        let (w, h) = (self.width, self.height);
        if w == 0 || h == 0 || w > MAX_SHOT_SIDE || h > MAX_SHOT_SIDE {
            return bad(format!(
                "image size {w} x {h} px (each side 1..={MAX_SHOT_SIDE})"
            ));
        }
        if !(self.distance_m.is_finite() && self.distance_m >= 0.1) {
            return bad(format!("distance {} m (at least 0.1)", self.distance_m));
        }
        if !(self.focal_35mm.is_finite() && self.focal_35mm > 1.0) {
            return bad(format!("focal length {} mm", self.focal_35mm));
        }
        if !(self.hair_m.is_finite() && (0.0..=MAX_HAIR_M).contains(&self.hair_m)) {
            return bad(format!("hair {} m (0..={MAX_HAIR_M})", self.hair_m));
        }
        let l = &self.light;
        let finite = [
            self.yaw_deg,
            self.pitch_deg,
            self.roll_deg,
            self.head_centre[0],
            self.head_centre[1],
            l.azimuth_deg,
            l.elevation_deg,
            l.key,
            l.ambient,
        ]
        .into_iter()
        .chain(l.key_colour)
        .chain(l.ambient_colour)
        .chain(self.skin_tone)
        .all(f32::is_finite);
        if !finite {
            return bad("a non-finite angle, position, light or skin tone".into());
        }
        if !(self.blur_px.is_finite() && (0.0..=20.0).contains(&self.blur_px)) {
            return bad(format!("blur {} px (0..=20)", self.blur_px));
        }
        if !(self.noise_sigma.is_finite() && (0.0..=64.0).contains(&self.noise_sigma)) {
            return bad(format!("noise {} (0..=64)", self.noise_sigma));
        }
        if self.jpeg_quality.is_some_and(|q| !(1..=100).contains(&q)) {
            return bad(format!("JPEG quality {:?} (1..=100)", self.jpeg_quality));
        }
        Ok(())
    }
}

/// sRGB colour of the generic texture's plain skin (cheeks, neck): what
/// [`CameraShot::skin_tone`] multiplies.
pub const GENERIC_SKIN: [u8; 3] = [226, 184, 156];

/// The truth about one feature point of a shot.
#[derive(Debug, Clone, PartialEq)]
pub struct ShotPoint {
    /// The feature point's name (as in the points file).
    pub name: String,
    /// The vertex photographed: the point's own vertex, or its mirror vertex in a left
    /// profile (whose side names mean the visible, left, side).
    pub vertex: u32,
    /// Exact pixel position (pixel centres at half-integers), as in the points file.
    pub pixel: [f64; 2],
    /// Distance from the camera along the optical axis, metres.
    pub distance_m: f64,
    /// Whether the point can be seen: [`ShotPoint::clear_px`] is at most
    /// [`VISIBLE_WITHIN_PX`] or [`OUTLINE_ALLOWANCE_M`] at the point's distance, whichever
    /// is more. So a point on the outline that perspective or the head's turn has just
    /// carried behind it (the midline top or back of the head in a profile seen from a
    /// little below, or turned) still counts as seen, while the far eye's corner in a
    /// profile does not.
    pub visible: bool,
    /// Distance in pixels from the point to the nearest sub-pixel centre where no rendered
    /// surface (head, neck or clothes) is more than [`VISIBILITY_TOLERANCE_M`] (plus three
    /// sub-pixel footprints) nearer the camera than the point: below 0.5 when the point
    /// itself is seen, small for a point just behind the outline, `+inf` when there is none
    /// within [`CLEAR_SEARCH_PX`] (or twice the visibility allowance, if more).
    pub clear_px: f64,
    /// How far the point is behind the surface drawn at its own sub-pixel, metres (about 0
    /// or negative for a point seen, `-inf` when only background is there).
    pub behind_m: f64,
}

/// Everything known about a shot besides the photo and its points file.
#[derive(Debug, Clone)]
pub struct ShotTruth {
    /// The shot.
    pub shot: CameraShot,
    /// Every feature point of the view, in the generic model's order.
    pub points: Vec<ShotPoint>,
    /// The camera that rendered the photo (for an image of the photo's size or any
    /// multiple of it).
    pub camera: Camera,
    /// Model -> world matrix of the head (the rotation about the pivot).
    pub head_transform: Mat4,
    /// The pivot the head turns about (between the ears), metres, model = world.
    pub pivot: [f32; 3],
    /// Focal length, pixels.
    pub focal_px: f64,
    /// Per pixel, the distance (along the optical axis, metres) of the nearest surface
    /// rendered in it (head, neck or clothes; the nearest of its sub-pixels), `+inf` where
    /// only background shows. Row-major, `width * height`.
    pub depth_m: Vec<f32>,
    /// Per pixel, the fraction of it covered by the head (0-255).
    pub head_mask: Vec<u8>,
    /// Per pixel, the fraction of it covered by the head, the neck or the clothes (0-255).
    pub person_mask: Vec<u8>,
    eye: [f64; 3],
    right: [f64; 3],
    up: [f64; 3],
    fwd: [f64; 3],
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn apply(m: &Mat4, p: [f32; 3]) -> [f64; 3] {
    let p = p.map(f64::from);
    std::array::from_fn(|i| {
        m[i][0] as f64 * p[0] + m[i][1] as f64 * p[1] + m[i][2] as f64 * p[2] + m[i][3] as f64
    })
}

/// A point counts as seen when it is within this many pixels of where it would be
/// ([`ShotPoint::clear_px`]), or within [`OUTLINE_ALLOWANCE_M`].
pub const VISIBLE_WITHIN_PX: f64 = 1.5;

/// A point counts as seen when it is within this distance (metres, at the point's depth)
/// of where it would be, or within [`VISIBLE_WITHIN_PX`]: the outline a person marks is at
/// most about this far from the outline point's vertex.
pub const OUTLINE_ALLOWANCE_M: f64 = 0.003;

/// How far [`ShotPoint::clear_px`] looks at least, pixels.
pub const CLEAR_SEARCH_PX: f64 = 8.0;

/// Visibility tolerance, metres: a point counts as seen if the surface drawn near it is at
/// most this much (plus three sub-pixel footprints) nearer the camera.
pub const VISIBILITY_TOLERANCE_M: f64 = 0.004;

impl ShotTruth {
    /// The head's exact outline in the photo: the centre of every pixel at least half
    /// covered by the head with a 4-neighbour that is not (pixels), for a points file's
    /// `outline`.
    pub fn outline_px(&self) -> Vec<[f64; 2]> {
        let (w, h) = (self.shot.width as usize, self.shot.height as usize);
        let inside = |x: usize, y: usize| self.head_mask[y * w + x] >= 128;
        let mut out = Vec::new();
        for y in 0..h {
            for x in 0..w {
                if inside(x, y)
                    && (x == 0
                        || y == 0
                        || x + 1 == w
                        || y + 1 == h
                        || !inside(x - 1, y)
                        || !inside(x + 1, y)
                        || !inside(x, y - 1)
                        || !inside(x, y + 1))
                {
                    out.push([x as f64 + 0.5, y as f64 + 0.5]);
                }
            }
        }
        out
    }

    /// The face's exact outline in a front photo of the head at `positions` (the
    /// photographed vertex positions, metres): the face's edge from the temples down the
    /// cheeks and the jaw to the chin, as
    /// [`omokage_face_fit::outline::face_contour`] finds it on the photographed head
    /// through this camera, without what is hidden, joined into a line of points at most a
    /// pixel apart (pixels, for a points file's `outline`).
    pub fn face_outline_px(&self, model: &GenericModel, positions: &[[f32; 3]]) -> Vec<[f64; 2]> {
        let world: Vec<[f64; 3]> = positions.iter().map(|&p| self.world(p)).collect();
        let eye = self.eye;
        let contour = omokage_face_fit::outline::face_contour(
            model,
            &world,
            |p| [eye[0] - p[0], eye[1] - p[1], eye[2] - p[2]],
            |p| Some(self.project_world(p).0),
        );
        let seen: Vec<[f64; 2]> = contour
            .iter()
            .filter(|(v, _, _)| !self.occluded(positions[*v as usize]))
            .map(|&(_, q, _)| q)
            .collect();
        // neighbours in the contour's order (round the nose) closer than 1 cm are joined
        let join_px = 0.01 * self.focal_px / self.shot.distance_m as f64;
        let mut out = Vec::new();
        for (i, &a) in seen.iter().enumerate() {
            out.push(a);
            if let Some(&b) = seen.get(i + 1) {
                let d = (b[0] - a[0]).hypot(b[1] - a[1]);
                if d < join_px {
                    let n = d.ceil() as usize;
                    for k in 1..n {
                        let t = k as f64 / n as f64;
                        out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
                    }
                }
            }
        }
        out
    }

    /// Model -> world.
    pub fn world(&self, p: [f32; 3]) -> [f64; 3] {
        apply(&self.head_transform, p)
    }

    /// A world point's pixel position and distance along the optical axis (metres).
    pub fn project_world(&self, p: [f64; 3]) -> ([f64; 2], f64) {
        let d = [p[0] - self.eye[0], p[1] - self.eye[1], p[2] - self.eye[2]];
        let (x, y, z) = (dot(d, self.right), dot(d, self.up), dot(d, self.fwd));
        let (w, h) = (self.shot.width as f64, self.shot.height as f64);
        (
            [
                w / 2.0 + self.focal_px * x / z,
                h / 2.0 - self.focal_px * y / z,
            ],
            z,
        )
    }

    /// A model point (e.g. a vertex of the photographed positions) projected into the
    /// photo: pixel position and distance (metres).
    pub fn project(&self, p: [f32; 3]) -> ([f64; 2], f64) {
        self.project_world(self.world(p))
    }

    /// The truth about the feature point `name`.
    pub fn point(&self, name: &str) -> Option<&ShotPoint> {
        self.points.iter().find(|p| p.name == name)
    }

    /// Whether a model point is hidden, tested like [`ShotPoint::visible`] but against
    /// [`ShotTruth::depth_m`] (whole pixels: the 3 x 3 around it). Outside the image:
    /// hidden.
    pub fn occluded(&self, p: [f32; 3]) -> bool {
        let ([x, y], z) = self.project(p);
        let (w, h) = (self.shot.width as i64, self.shot.height as i64);
        if !(x >= 0.0 && y >= 0.0 && x < w as f64 && y < h as f64) {
            return true;
        }
        let tol = VISIBILITY_TOLERANCE_M + 3.0 * z / self.focal_px;
        behind(&self.depth_m, w, h, x, y, z, 1) > tol
    }
}

/// How far `z` is behind the farthest surface in the `(2 r + 1)^2` pixels around `(x, y)`.
fn behind(depth: &[f32], w: i64, h: i64, x: f64, y: f64, z: f64, r: i64) -> f64 {
    let (i, j) = (x.floor() as i64, y.floor() as i64);
    let mut far = f64::NEG_INFINITY;
    for dj in -r..=r {
        for di in -r..=r {
            let (ii, jj) = ((i + di).clamp(0, w - 1), (j + dj).clamp(0, h - 1));
            far = far.max(depth[(jj * w + ii) as usize] as f64);
        }
    }
    z - far
}

/// Distance (final pixels) from `pixel` to the nearest sub-pixel centre of the
/// supersampled distance buffer `dist` (`wh x hh`) whose surface is at least `z` away,
/// searched within `radius` pixels; `+inf` if there is none.
fn clear_distance(dist: &[f32], wh: usize, hh: usize, pixel: [f64; 2], z: f64, radius: f64) -> f64 {
    let s = SUPERSAMPLE as f64;
    let (px, py) = (pixel[0] * s, pixel[1] * s);
    let r = (radius * s).ceil() as i64;
    let (ci, cj) = (px.floor() as i64, py.floor() as i64);
    let mut best = f64::INFINITY;
    for j in (cj - r).max(0)..=(cj + r).min(hh as i64 - 1) {
        for i in (ci - r).max(0)..=(ci + r).min(wh as i64 - 1) {
            if (dist[j as usize * wh + i as usize] as f64) < z {
                continue;
            }
            let d = ((i as f64 + 0.5 - px).powi(2) + (j as f64 + 0.5 - py).powi(2)).sqrt() / s;
            best = best.min(d);
        }
    }
    if best <= radius { best } else { f64::INFINITY }
}

/// Thickest hair [`CameraShot::hair_m`] takes, metres.
pub const MAX_HAIR_M: f32 = 0.05;

/// How much hair each vertex of the generic head carries, 0 to 1: how far its texel lies
/// from the cheek's colour toward the scalp's (at `head_top`) in `texture`, on the scalp
/// only (over the brows' tops by 1 cm, or behind the ears' front), smoothed over the mesh
/// so the hair thins out over a few triangles at the hairline.
pub fn hair_weights(model: &GenericModel, texture: &Texture) -> Vec<f32> {
    let n = model.positions.len();
    let at = |name: &str| model.feature_point(name).map(|f| f.vertex as usize);
    let (Some(top), Some(cheek), Some(brow), Some(tragus)) = (
        at("head_top"),
        at("cheekbone_r"),
        at("brow_r_top"),
        at("tragus"),
    ) else {
        return vec![0.0; n];
    };
    let (tw, th) = (texture.width() as usize, texture.height() as usize);
    let colour = |v: usize| -> [f32; 3] {
        let uv = model.uvs[v];
        let x = ((uv[0] * tw as f32) as usize).min(tw - 1);
        let y = ((uv[1] * th as f32) as usize).min(th - 1);
        let t = &texture.rgba()[(y * tw + x) * 4..];
        [t[0], t[1], t[2]].map(srgb8_to_linear)
    };
    let (scalp, skin) = (colour(top), colour(cheek));
    let axis: [f32; 3] = std::array::from_fn(|k| scalp[k] - skin[k]);
    let len2: f32 = axis.iter().map(|a| a * a).sum();
    if len2 < 1e-6 {
        return vec![0.0; n];
    }
    let (brow_y, tragus_z) = (model.positions[brow][1] + 0.01, model.positions[tragus][2]);
    let mut is_skin = vec![false; n];
    for t in &model.triangles[model.part(Material::Skin)] {
        for &v in t {
            is_skin[v as usize] = true;
        }
    }
    let mut w: Vec<f32> = (0..n)
        .map(|v| {
            let p = model.positions[v];
            if !is_skin[v] || !(p[1] > brow_y || p[2] < tragus_z) {
                return 0.0;
            }
            let c = colour(v);
            let t = (0..3).map(|k| (c[k] - skin[k]) * axis[k]).sum::<f32>() / len2;
            t.clamp(0.0, 1.0)
        })
        .collect();
    // a few rounds of averaging with the neighbours: a smooth edge, no stray tufts
    let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); n];
    for t in &model.triangles[model.part(Material::Skin)] {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            neighbours[a as usize].push(b);
            neighbours[b as usize].push(a);
        }
    }
    for _ in 0..3 {
        w = (0..n)
            .map(|v| {
                let nb = &neighbours[v];
                if nb.is_empty() {
                    return w[v];
                }
                let s: f32 = nb.iter().map(|&u| w[u as usize]).sum();
                0.5 * w[v] + 0.5 * s / nb.len() as f32
            })
            .collect();
    }
    // under a trace, none: the skull's own surface there, no shell to fight it
    w.iter().map(|&x| if x < 0.05 { 0.0 } else { x }).collect()
}

/// [`smooth_normals`], shared by the vertices at one position (a UV seam's copies), so a
/// surface moved along them does not open at the seam.
fn welded_normals(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let normals = smooth_normals(positions, triangles);
    let key = |p: [f32; 3]| p.map(|x| (x * 1e5).round() as i64);
    let mut sum: std::collections::HashMap<[i64; 3], [f32; 3]> = Default::default();
    for (p, n) in positions.iter().zip(&normals) {
        let e = sum.entry(key(*p)).or_default();
        for k in 0..3 {
            e[k] += n[k];
        }
    }
    positions
        .iter()
        .map(|p| {
            let n = sum[&key(*p)];
            let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt().max(1e-12);
            n.map(|x| x / l)
        })
        .collect()
}

/// Area-weighted vertex normals, as the renderer computes them.
fn smooth_normals(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let mut out = vec![[0.0f32; 3]; positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let f = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        for &i in t {
            for k in 0..3 {
                out[i as usize][k] += f[k];
            }
        }
    }
    for n in &mut out {
        let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if l > 0.0 && l.is_finite() {
            *n = n.map(|x| x / l);
        }
    }
    out
}

/// The texture with the skin texels (everything the eyes, teeth and tongue do not use)
/// multiplied by `tone` in linear light.
fn toned_texture(
    model: &GenericModel,
    texture: &Texture,
    tone: [f32; 3],
) -> Result<Texture, PersonError> {
    if tone == [1.0; 3] {
        return Ok(texture.clone());
    }
    let (tw, th) = (texture.width() as usize, texture.height() as usize);
    let mut keep = vec![false; tw * th];
    for part in &model.parts {
        if part.material == Material::Skin {
            continue;
        }
        for t in &model.triangles[part.triangles.clone()] {
            let uv = t.map(|i| {
                let q = model.uvs[i as usize];
                [q[0] * tw as f32, q[1] * th as f32]
            });
            let x0 = uv
                .iter()
                .map(|p| p[0])
                .fold(f32::INFINITY, f32::min)
                .floor() as i64
                - 2;
            let x1 = uv
                .iter()
                .map(|p| p[0])
                .fold(f32::NEG_INFINITY, f32::max)
                .ceil() as i64
                + 2;
            let y0 = uv
                .iter()
                .map(|p| p[1])
                .fold(f32::INFINITY, f32::min)
                .floor() as i64
                - 2;
            let y1 = uv
                .iter()
                .map(|p| p[1])
                .fold(f32::NEG_INFINITY, f32::max)
                .ceil() as i64
                + 2;
            let area = (uv[1][0] - uv[0][0]) * (uv[2][1] - uv[0][1])
                - (uv[1][1] - uv[0][1]) * (uv[2][0] - uv[0][0]);
            if area.abs() < 1e-9 {
                continue;
            }
            for y in y0.max(0)..=y1.min(th as i64 - 1) {
                for x in x0.max(0)..=x1.min(tw as i64 - 1) {
                    // inside the triangle grown by about 2 texels
                    let p = [x as f32 + 0.5, y as f32 + 0.5];
                    let mut inside = true;
                    for k in 0..3 {
                        let (a, b) = (uv[k], uv[(k + 1) % 3]);
                        let e = [b[0] - a[0], b[1] - a[1]];
                        let len = (e[0] * e[0] + e[1] * e[1]).sqrt().max(1e-6);
                        let s = (e[0] * (p[1] - a[1]) - e[1] * (p[0] - a[0])) / len;
                        if s * area.signum() < -2.0 {
                            inside = false;
                            break;
                        }
                    }
                    if inside {
                        keep[y as usize * tw + x as usize] = true;
                    }
                }
            }
        }
    }
    let mut rgba = texture.rgba().to_vec();
    for (i, p) in rgba.chunks_exact_mut(4).enumerate() {
        if keep[i] {
            continue;
        }
        for k in 0..3 {
            p[k] = linear_to_srgb8(srgb8_to_linear(p[k]) * tone[k]);
        }
    }
    Ok(Texture::new(texture.width(), texture.height(), rgba)?)
}

/// sRGB encoding of a linear value to a float in 0..255 (unclamped above).
fn encode(l: f32) -> f32 {
    let l = l.max(0.0);
    255.0
        * if l <= 0.003_130_8 {
            12.92 * l
        } else {
            1.055 * l.powf(1.0 / 2.4) - 0.055
        }
}

/// Separable Gaussian blur of a linear RGB image (clamped edges).
fn gaussian_blur(img: &mut [[f32; 3]], w: usize, h: usize, sigma: f32) {
    if sigma < 0.05 {
        return;
    }
    let r = (3.0 * sigma).ceil() as i64;
    let k: Vec<f32> = (-r..=r)
        .map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp())
        .collect();
    let s: f32 = k.iter().sum();
    let k: Vec<f32> = k.iter().map(|v| v / s).collect();
    let mut tmp = vec![[0.0f32; 3]; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut acc = [0.0f32; 3];
            for (j, kv) in k.iter().enumerate() {
                let xx = (x as i64 + j as i64 - r).clamp(0, w as i64 - 1) as usize;
                let p = img[y * w + xx];
                for c in 0..3 {
                    acc[c] += kv * p[c];
                }
            }
            tmp[y * w + x] = acc;
        }
    }
    for y in 0..h {
        for x in 0..w {
            let mut acc = [0.0f32; 3];
            for (j, kv) in k.iter().enumerate() {
                let yy = (y as i64 + j as i64 - r).clamp(0, h as i64 - 1) as usize;
                let p = tmp[yy * w + x];
                for c in 0..3 {
                    acc[c] += kv * p[c];
                }
            }
            img[y * w + x] = acc;
        }
    }
}

/// Box blur of a scalar image, radius `r` pixels, `passes` times (clamped edges).
fn box_blur(v: &mut [f32], w: usize, h: usize, r: usize, passes: usize) {
    let mut tmp = vec![0.0f32; w * h];
    let norm = 1.0 / (2 * r + 1) as f32;
    for _ in 0..passes {
        for y in 0..h {
            for x in 0..w {
                let mut s = 0.0;
                for d in 0..=2 * r {
                    let xx = (x + d).saturating_sub(r).min(w - 1);
                    s += v[y * w + xx];
                }
                tmp[y * w + x] = s * norm;
            }
        }
        for y in 0..h {
            for x in 0..w {
                let mut s = 0.0;
                for d in 0..=2 * r {
                    let yy = (y + d).saturating_sub(r).min(h - 1);
                    s += tmp[yy * w + x];
                }
                v[y * w + x] = s * norm;
            }
        }
    }
}

/// Photographs `positions` (generic topology; metres) textured with `texture` (the generic
/// UV layout) as `shot` says: a perspective photo with the exact pixel position of every
/// feature point of the view, and what else is known about it ([`ShotTruth`]: which points
/// are visible, depth, masks, the camera).
///
/// The points file has every feature point of the view, hidden ones included (they are
/// where a careful person would mark them; evaluations skip them with
/// [`ShotPoint::visible`]); its `photo` is empty. A left profile's points carry the side
/// view's names (`eye_r_outer`, `tragus`, ...) but are the mirror vertices, the ones seen,
/// as a person marking a left profile would place them: face fit mirrors the photo.
///
/// # Errors
/// [`PersonError::Invalid`] for an invalid shot, positions that do not have the generic
/// topology, or a feature point outside the image.
pub fn photograph_shot(
    model: &GenericModel,
    positions: &[[f32; 3]],
    texture: &Texture,
    shot: &CameraShot,
) -> Result<(Photo, PointsFile, ShotTruth), PersonError> {
    shot.validate()?;
    if positions.len() != model.positions.len() {
        return Err(PersonError::Invalid(format!(
            "{} positions for a head of {} vertices",
            positions.len(),
            model.positions.len()
        )));
    }
    let (w, h) = (shot.width as usize, shot.height as usize);
    let ss = SUPERSAMPLE as usize;
    let (wh, hh) = (w * ss, h * ss);
    let focal_px = shot.focal_px();

    // pose
    let tragus = model
        .feature_point("tragus")
        .ok_or_else(|| PersonError::Invalid("the head has no tragus point".into()))?;
    let ta = positions[tragus.vertex as usize];
    let tb = positions[tragus.mirror_vertex.unwrap_or(tragus.vertex) as usize];
    let pivot: [f32; 3] = std::array::from_fn(|k| (ta[k] + tb[k]) / 2.0);
    let head_transform = transform::mul(
        transform::translate(pivot),
        transform::mul(shot.rotation(), transform::translate(pivot.map(|v| -v))),
    );

    // camera
    let (fwd, right) = shot.view.axes();
    let up = [0.0, 1.0, 0.0];
    let d = shot.distance_m as f64;
    let off_x = (shot.head_centre[0] as f64 - 0.5) * w as f64 / focal_px * d;
    let off_y = (0.5 - shot.head_centre[1] as f64) * h as f64 / focal_px * d;
    let pv = pivot.map(f64::from);
    let eye: [f64; 3] =
        std::array::from_fn(|k| pv[k] - fwd[k] * d - right[k] * off_x - up[k] * off_y);
    let target: [f64; 3] = std::array::from_fn(|k| eye[k] + fwd[k] * d);
    let fov_y = 2.0 * (h as f64 / 2.0 / focal_px).atan();
    let camera = Camera::perspective(
        eye.map(|v| v as f32),
        target.map(|v| v as f32),
        [0.0, 1.0, 0.0],
        fov_y as f32,
    );

    // light
    let lc = shot.light.camera_direction();
    let toward: [f64; 3] =
        std::array::from_fn(|k| right[k] * lc[0] + up[k] * lc[1] - fwd[k] * lc[2]);
    let light = Light {
        diffuse: shot.light.key_colour.map(|c| c * shot.light.key),
        ambient: shot.light.ambient_colour.map(|c| c * shot.light.ambient),
        ..Light::new(toward.map(|v| v as f32), 0.0, 0.0)
    };

    // background, with the room light's cast
    let cast: [f32; 3] = std::array::from_fn(|k| {
        0.5 * shot.light.key_colour[k] + 0.5 * shot.light.ambient_colour[k]
    });
    let mut bg = background_linear(
        shot.background,
        shot.background_seed,
        shot.width,
        shot.height,
    );
    for p in &mut bg {
        for k in 0..3 {
            p[k] *= cast[k];
        }
    }
    let bg_rgba: Vec<u8> = bg
        .iter()
        .flat_map(|p| {
            let c = p.map(linear_to_srgb8);
            [c[0], c[1], c[2], 255]
        })
        .collect();
    let mut r = Renderer::new(wh as u32, hh as u32)?;
    r.clear(&Background::Image(Texture::new(
        shot.width,
        shot.height,
        bg_rgba,
    )?));

    // head
    let toned = toned_texture(model, texture, shot.skin_tone)?;
    let head = Mesh {
        positions,
        normals: None,
        uvs: &model.uvs,
        triangles: &model.triangles,
        material: None,
        occlusion: None,
        specular: None,
    };
    r.draw(&head, &toned, &camera, &light, head_transform)?;
    let head_depth = r.depth().to_vec();

    // neck and clothes
    if let Some(b) = &shot.body {
        let ring = body::neck_loop(model)?;
        let ring_model: Vec<[f32; 3]> = ring.iter().map(|&v| positions[v as usize]).collect();
        let ring_world: Vec<[f32; 3]> = ring_model
            .iter()
            .map(|&p| apply(&head_transform, p).map(|v| v as f32))
            .collect();
        let bm = body::build(&ring_model, &ring_world, b);
        // back to model coordinates, so the head's matrix draws the body too and the cut's
        // vertices are bit for bit the head's
        let rt = shot.rotation();
        let mut pos: Vec<[f32; 3]> = bm
            .positions
            .iter()
            .map(|q| {
                let o = [q[0] - pivot[0], q[1] - pivot[1], q[2] - pivot[2]];
                // inverse rotation = transpose
                std::array::from_fn(|i| {
                    pivot[i] + rt[0][i] * o[0] + rt[1][i] * o[1] + rt[2][i] * o[2]
                })
            })
            .collect();
        pos[..bm.ring].copy_from_slice(&ring_model);
        let mut normals = smooth_normals(&pos, &bm.triangles);
        let head_normals = smooth_normals(positions, &model.triangles);
        for (i, &v) in ring.iter().enumerate() {
            normals[i] = head_normals[v as usize];
        }
        // the neck's colour: the toned texture along the cut
        let (tw, th) = (toned.width() as usize, toned.height() as usize);
        let mut acc = [0.0f32; 3];
        for &v in &ring {
            let uv = model.uvs[v as usize];
            let x = ((uv[0] * tw as f32) as usize).min(tw - 1);
            let y = ((uv[1] * th as f32) as usize).min(th - 1);
            let t = &toned.rgba()[(y * tw + x) * 4..];
            for k in 0..3 {
                acc[k] += srgb8_to_linear(t[k]);
            }
        }
        let neck = acc.map(|a| linear_to_srgb8(a / ring.len() as f32));
        let skin_tex = Texture::solid([neck[0], neck[1], neck[2], 255]);
        let cloth_tex = body::cloth_texture(b.clothing, shot.background_seed ^ 0xC107);
        // the cloth projected on a vertical plane at 45 degrees to the axes
        let uvs: Vec<[f32; 2]> = bm
            .positions
            .iter()
            .map(|q| {
                [
                    (q[0] + q[2]) / body::CLOTH_TILE_M,
                    -q[1] / body::CLOTH_TILE_M,
                ]
            })
            .collect();
        let mesh = Mesh {
            positions: &pos,
            normals: Some(&normals),
            uvs: &uvs,
            triangles: &bm.triangles,
            material: Some(&bm.material),
            occlusion: None,
            specular: None,
        };
        r.draw_with(
            &mesh,
            &[&skin_tex, &cloth_tex],
            &camera,
            &light,
            head_transform,
            &DrawOptions::default(),
        )?;
    }

    // hair over the scalp, last: the points' visibility is judged without it (they are
    // the skull's, under the hair)
    let seen_depth = r.depth().to_vec();
    if shot.hair_m > 0.0 {
        let weights = hair_weights(model, texture);
        let normals = welded_normals(positions, &model.triangles);
        let shell: Vec<[f32; 3]> = positions
            .iter()
            .zip(&normals)
            .zip(&weights)
            .map(|((p, n), &w)| std::array::from_fn(|k| p[k] + n[k] * shot.hair_m * w))
            .collect();
        let skin = model.part(Material::Skin);
        let triangles: Vec<[u32; 3]> = model.triangles[skin]
            .iter()
            .filter(|t| t.iter().all(|&v| weights[v as usize] > 0.0))
            .copied()
            .collect();
        let hair = Mesh {
            positions: &shell,
            normals: None,
            uvs: &model.uvs,
            triangles: &triangles,
            material: None,
            occlusion: None,
            specular: None,
        };
        r.draw(&hair, &toned, &camera, &light, head_transform)?;
    }

    // truth: depth, masks
    let near = camera.near as f64;
    let hi_depth = r.depth();
    let dist = |zw: f32| -> f32 {
        if zw.is_finite() && zw < 1.0 {
            (near / (1.0 - zw as f64)) as f32
        } else {
            f32::INFINITY
        }
    };
    let hi_dist: Vec<f32> = hi_depth.iter().map(|&z| dist(z)).collect();
    let seen_dist: Vec<f32> = seen_depth.iter().map(|&z| dist(z)).collect();
    let mut depth_m = vec![f32::INFINITY; w * h];
    let mut head_mask = vec![0u8; w * h];
    let mut person_mask = vec![0u8; w * h];
    let mut lin = vec![[0.0f32; 3]; w * h];
    let img = r.image();
    let n = (ss * ss) as f32;
    for y in 0..h {
        for x in 0..w {
            let (mut hc, mut pc) = (0u32, 0u32);
            let mut acc = [0.0f32; 3];
            let mut dm = f32::INFINITY;
            for sy in 0..ss {
                for sx in 0..ss {
                    let i = (y * ss + sy) * wh + x * ss + sx;
                    let z = hi_depth[i];
                    if z.is_finite() {
                        pc += 1;
                        if z == head_depth[i] {
                            hc += 1;
                        }
                    }
                    dm = dm.min(hi_dist[i]);
                    for k in 0..3 {
                        acc[k] += srgb8_to_linear(img[i * 4 + k]);
                    }
                }
            }
            let o = y * w + x;
            lin[o] = acc.map(|a| a / n);
            depth_m[o] = dm;
            head_mask[o] = (hc as f32 / n * 255.0).round() as u8;
            person_mask[o] = (pc as f32 / n * 255.0).round() as u8;
        }
    }

    let mut truth = ShotTruth {
        shot: shot.clone(),
        points: Vec::new(),
        camera,
        head_transform,
        pivot,
        focal_px,
        depth_m,
        head_mask,
        person_mask,
        eye,
        right,
        up,
        fwd,
    };

    // the points
    let view = shot.view.view();
    let mut points = std::collections::BTreeMap::new();
    for f in model.feature_points_in(view) {
        let vertex = if shot.view == ShotView::SideLeft {
            f.mirror_vertex.unwrap_or(f.vertex)
        } else {
            f.vertex
        };
        let (pixel, z) = truth.project(positions[vertex as usize]);
        if !(pixel[0] >= 0.0 && pixel[1] >= 0.0 && pixel[0] <= w as f64 && pixel[1] <= h as f64) {
            return Err(PersonError::Invalid(format!(
                "camera shot: the feature point {} falls outside the {w} x {h} px photo, at ({:.1}, {:.1})",
                f.name, pixel[0], pixel[1]
            )));
        }
        let s = SUPERSAMPLE as f64;
        let b = behind(
            &seen_dist,
            wh as i64,
            hh as i64,
            pixel[0] * s,
            pixel[1] * s,
            z,
            0,
        );
        let tol = VISIBILITY_TOLERANCE_M + 3.0 * z / (focal_px * s);
        let allowance = VISIBLE_WITHIN_PX.max(OUTLINE_ALLOWANCE_M * focal_px / z);
        let radius = CLEAR_SEARCH_PX.max(2.0 * allowance);
        let clear_px = clear_distance(&seen_dist, wh, hh, pixel, z - tol, radius);
        truth.points.push(ShotPoint {
            name: f.name.clone(),
            vertex,
            pixel,
            distance_m: z,
            visible: clear_px <= allowance,
            clear_px,
            behind_m: b,
        });
        points.insert(f.name.clone(), pixel);
    }

    // the person's shadow on a wall close behind
    if shot.background == BackgroundKind::Wall {
        let cov: Vec<f32> = truth
            .person_mask
            .iter()
            .map(|&m| m as f32 / 255.0)
            .collect();
        let s = w.min(h) as f64;
        let k = 0.035 * s / lc[2].max(0.35);
        let (ox, oy) = ((-lc[0] * k).round() as i64, (lc[1] * k).round() as i64);
        let mut shadow = vec![0.0f32; w * h];
        for y in 0..h as i64 {
            for x in 0..w as i64 {
                let (sx, sy) = (x - ox, y - oy);
                if sx >= 0 && sy >= 0 && sx < w as i64 && sy < h as i64 {
                    shadow[(y as usize) * w + x as usize] = cov[sy as usize * w + sx as usize];
                }
            }
        }
        box_blur(&mut shadow, w, h, ((0.012 * s) as usize).max(1), 3);
        let l = &shot.light;
        let strength = 0.6 * l.key / (l.key + l.ambient).max(1e-3);
        for i in 0..w * h {
            let a = (1.0 - cov[i]) * strength * shadow[i];
            for k in 0..3 {
                lin[i][k] = (lin[i][k] - a * bg[i][k]).max(0.0);
            }
        }
    }

    // lens, sensor, compression
    gaussian_blur(&mut lin, w, h, shot.blur_px);
    let mut rng = Rng::new(shot.noise_seed, 7);
    let sigma = shot.noise_sigma;
    let mut rgb = Vec::with_capacity(w * h * 3);
    let mut gauss = || {
        let r = rng.next_u64();
        let u = |k: u32| ((r >> (16 * k)) & 0xFFFF) as f32 / 65536.0;
        (u(0) + u(1) + u(2) + u(3) - 2.0) * 3.0f32.sqrt()
    };
    for p in &lin {
        let g = if sigma > 0.0 { gauss() } else { 0.0 };
        for k in 0..3 {
            let c = if sigma > 0.0 { gauss() } else { 0.0 };
            let v = encode(p[k]) + sigma * (0.6 * g + 0.8 * c);
            rgb.push(v.round().clamp(0.0, 255.0) as u8);
        }
    }
    let photo = match shot.jpeg_quality {
        None => Photo::from_rgb(shot.width, shot.height, rgb)?,
        Some(q) => {
            let mut bytes = Vec::new();
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, q)
                .encode(
                    &rgb,
                    shot.width,
                    shot.height,
                    image::ExtendedColorType::Rgb8,
                )
                .map_err(|e| PersonError::Invalid(format!("JPEG encoding: {e}")))?;
            Photo::decode(&bytes, Path::new("<synthetic shot>"))?
        }
    };
    let file = PointsFile {
        photo: String::new(),
        image_size: [shot.width, shot.height],
        view,
        points,
        confidence: Default::default(),
        focal_px: None,
        outline: Vec::new(),
    };
    Ok((photo, file, truth))
}
