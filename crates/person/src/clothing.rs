//! The colour of a person's clothing, read off the front photo below the chin.

use omokage_face_fit::ViewFit;
use omokage_generic_model::{GenericBust, GenericModel, View};

use crate::photo::Photo;

/// How far below the front of the neck (the generic head's `neck_front` point) the chest is
/// sampled, metres.
pub const CHEST_BELOW_NECK_M: f32 = 0.07;
/// Half side of the sampled square, pixels.
const PATCH: i64 = 4;

/// The median sRGB colour of the front photo at the chest, 7 cm below the front of the
/// fitted neck on the generic bust's surface, if the photo reaches that far down; `None`
/// when it does not (or the fit has no neck point). Whether that colour is clothing (and
/// not skin) is for the caller to judge.
pub fn chest_colour(
    model: &GenericModel,
    positions: &[[f32; 3]],
    photo: &Photo,
    fit: &ViewFit,
) -> Option<[u8; 3]> {
    if fit.view != View::Front || fit.mirrored {
        return None;
    }
    let neck = model.feature_point("neck_front")?.vertex as usize;
    let (g, p) = (model.positions.get(neck)?, positions.get(neck)?);
    let bust = GenericBust::load().ok()?;
    let y = g[1] - CHEST_BELOW_NECK_M;
    // the bust's front at that height, on the midline
    let chest = bust
        .positions
        .iter()
        .filter(|q| q[0].abs() < 0.015 && (q[1] - y).abs() < 0.012)
        .max_by(|a, b| a[2].total_cmp(&b[2]))?;
    let q: [f64; 3] = std::array::from_fn(|k| (chest[k] + p[k] - g[k]) as f64);
    let px = match &fit.camera {
        Some(c) => c.project(q)?,
        None => {
            omokage_face_fit::project(View::Front, q.map(|v| v as f32), fit.scale, fit.translation)
        }
    };
    let (x, y) = (px[0].round() as i64, px[1].round() as i64);
    let (w, h) = (photo.width as i64, photo.height as i64);
    if x - PATCH < 0 || y - PATCH < 0 || x + PATCH >= w || y + PATCH >= h {
        return None;
    }
    let mut c: [Vec<u8>; 3] = [Vec::new(), Vec::new(), Vec::new()];
    for yy in y - PATCH..=y + PATCH {
        for xx in x - PATCH..=x + PATCH {
            let i = (yy as usize * w as usize + xx as usize) * 3;
            for k in 0..3 {
                c[k].push(photo.rgb[i + k]);
            }
        }
    }
    Some(std::array::from_fn(|k| {
        c[k].sort_unstable();
        c[k][c[k].len() / 2]
    }))
}
