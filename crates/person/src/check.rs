//! The check overlay of a marked photo (`omokage face check`): every marked feature point
//! next to where the generic head's point lands after the photo's alignment (scale and
//! translation), joined by a line. A point marked in the wrong place, or under the wrong
//! name, shows as a long line and heads the list of misfits.
//!
//! When the points file carries confidences (the automatic point finder writes them), each
//! point is drawn in the colour of its confidence instead: green at least [`CONFIDENT`],
//! yellow at least [`DOUBTFUL`], red below (white: a point without one, e.g. marked by
//! hand in a file of found points). A file's outline (a side photo's is found with the
//! points) is drawn as a cyan trail.

use omokage_face_fit::{PointsFile, ViewFit, project};
use omokage_generic_model::{GenericModel, View};

use crate::PersonError;
use crate::font::Canvas;
use crate::photo::Photo;

const MARKED: [u8; 4] = [230, 40, 40, 255];
const GENERIC: [u8; 4] = [40, 120, 255, 255];
const LINK: [u8; 4] = [255, 220, 40, 255];
/// The link's colour when the points are coloured by confidence (yellow is taken).
const LINK_GREY: [u8; 4] = [190, 190, 190, 255];
/// A confidence of at least this is drawn green.
pub const CONFIDENT: f64 = 0.7;
/// A confidence of at least this (and under [`CONFIDENT`]) is drawn yellow; under it, red.
pub const DOUBTFUL: f64 = 0.4;
const HIGH: [u8; 4] = [40, 210, 60, 255];
const MEDIUM: [u8; 4] = [250, 220, 30, 255];
const LOW: [u8; 4] = [235, 35, 35, 255];
const NO_CONFIDENCE: [u8; 4] = [255, 255, 255, 255];
const SHADOW: [u8; 4] = [0, 0, 0, 255];
/// The outline's colour (cyan).
const OUTLINE: [u8; 4] = [60, 220, 230, 255];
const LABEL: [u8; 4] = [255, 255, 255, 255];
/// Height of the overlay: the points' region is zoomed to about this many pixels.
const CHECK_HEIGHT_PX: f64 = 900.0;

/// A marked point's distance from the aligned generic point, pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct Misfit {
    /// The point's name.
    pub name: String,
    /// Where the file puts it, photo pixels.
    pub marked_px: [f64; 2],
    /// Where the aligned generic head's point lands, photo pixels.
    pub generic_px: [f64; 2],
    /// The distance between the two, pixels.
    pub distance_px: f64,
    /// The point's confidence in the file, if it gives one.
    pub confidence: Option<f64>,
}

/// The colour a point of the given confidence is drawn in (RGBA): green at least
/// [`CONFIDENT`], yellow at least [`DOUBTFUL`], red below; white without a confidence.
pub fn confidence_colour(confidence: Option<f64>) -> [u8; 4] {
    match confidence {
        None => NO_CONFIDENCE,
        Some(c) if c >= CONFIDENT => HIGH,
        Some(c) if c >= DOUBTFUL => MEDIUM,
        Some(_) => LOW,
    }
}

/// Draws the overlay on a dimmed copy of the part of `photo` around the points, zoomed to
/// about 900 pixels high: `(width, height, rgba, misfits)`, the misfits sorted from the
/// largest (their positions in the photo's pixels). `fit` is the alignment of `points` (from
/// `omokage_face_fit::align_view` or a whole fit). With confidences in `points`, the points
/// are coloured by them (see [`confidence_colour`]).
pub fn draw_check(
    model: &GenericModel,
    photo: &Photo,
    points: &PointsFile,
    fit: &ViewFit,
) -> Result<(u32, u32, Vec<u8>, Vec<Misfit>), PersonError> {
    if [photo.width, photo.height] != points.image_size {
        return Err(PersonError::Invalid(format!(
            "the points are for a {} x {} image, the photo is {} x {}",
            points.image_size[0], points.image_size[1], photo.width, photo.height
        )));
    }
    let mut misfits = Vec::new();
    for f in model.feature_points_in(fit.view) {
        let Some(&m) = points.points.get(&f.name) else {
            continue;
        };
        let mut g = project(
            fit.view,
            model.positions[f.vertex as usize],
            fit.scale,
            fit.translation,
        );
        if fit.view == View::Side && fit.mirrored {
            g[0] = photo.width as f64 - g[0];
        }
        misfits.push(Misfit {
            name: f.name.clone(),
            marked_px: m,
            generic_px: g,
            distance_px: (m[0] - g[0]).hypot(m[1] - g[1]),
            confidence: points.confidence.get(&f.name).copied(),
        });
    }
    // The points' region with a margin, zoomed so that it is about CHECK_HEIGHT_PX high.
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for m in &misfits {
        for p in [m.marked_px, m.generic_px] {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    }
    let size = [photo.width as f64, photo.height as f64];
    let pad = 0.25 * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1.0);
    let x0 = (lo[0] - pad).clamp(0.0, size[0] - 1.0);
    let y0 = (lo[1] - pad).clamp(0.0, size[1] - 1.0);
    let x1 = (hi[0] + pad).clamp(x0 + 1.0, size[0]);
    let y1 = (hi[1] + pad).clamp(y0 + 1.0, size[1]);
    let zoom = (CHECK_HEIGHT_PX / (y1 - y0)).clamp(0.25, 8.0);
    let w = (((x1 - x0) * zoom).round() as usize).max(1);
    let h = (((y1 - y0) * zoom).round() as usize).max(1);
    let mut c = Canvas::new(w, h, [0, 0, 0, 255]);
    for (i, px) in c.rgba.chunks_exact_mut(4).enumerate() {
        let (u, v) = ((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
        let rgb = photo.sample((x0 + u / zoom) as f32, (y0 + v / zoom) as f32);
        for k in 0..3 {
            px[k] = (rgb[k] * 0.7) as u8;
        }
    }
    let to_view = |p: [f64; 2]| [((p[0] - x0) * zoom) as f32, ((p[1] - y0) * zoom) as f32];
    let scale = if w.max(h) >= 1400 { 2 } else { 1 };
    let r = 2.5 * scale as f32;
    let by_confidence = !points.confidence.is_empty();
    let link = if by_confidence { LINK_GREY } else { LINK };
    // the outline the fit moves the head's contour onto, under the points
    for &o in &points.outline {
        let q = to_view(o);
        c.disc(q[0], q[1], 0.8 * scale as f32, OUTLINE);
    }
    for m in &misfits {
        c.line(to_view(m.marked_px), to_view(m.generic_px), link);
    }
    for m in &misfits {
        let (g, p) = (to_view(m.generic_px), to_view(m.marked_px));
        c.disc(g[0], g[1], r, GENERIC);
        if by_confidence {
            // a dark ring keeps yellow and white points visible on light skin
            c.disc(p[0], p[1], r + scale as f32, SHADOW);
            c.disc(p[0], p[1], r, confidence_colour(m.confidence));
        } else {
            c.disc(p[0], p[1], r, MARKED);
        }
        let (x, y) = (p[0] as i64 + 4 * scale, p[1] as i64 - 3 * scale);
        c.text(x + 1, y + 1, &m.name, scale, SHADOW);
        c.text(x, y, &m.name, scale, LABEL);
    }
    let legend: &[&str] = if by_confidence {
        &[
            "points by confidence: green 0.7 and up, yellow 0.4 to 0.7, red under 0.4",
            "blue: generic head, aligned   long grey lines: check those points   cyan: outline",
        ]
    } else {
        &["red: marked   blue: generic head, aligned   long yellow lines: check those points"]
    };
    for (i, line) in legend.iter().enumerate() {
        let y = 5 * scale + i as i64 * 10 * scale;
        c.text(5 * scale + 1, y + 1, line, scale, SHADOW);
        c.text(5 * scale, y, line, scale, LABEL);
    }
    misfits.sort_by(|a, b| b.distance_px.total_cmp(&a.distance_px));
    Ok((w as u32, h as u32, c.rgba, misfits))
}
