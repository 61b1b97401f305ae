//! The colour of a person's clothing, read off the front photo below the chin.

use omokage_face_fit::ViewFit;
use omokage_generic_model::{GenericBust, GenericModel, View};

use crate::photo::Photo;

/// How far below the front of the neck (the generic head's `neck_front` point) the chest
/// is sampled, metres: three heights, so a collar, a necklace or a suit's neck ring at one
/// of them does not decide the colour.
pub const CHEST_BELOW_NECK_M: [f32; 3] = [0.07, 0.10, 0.13];
/// Sideways offsets of the samples from the midline, metres.
const ACROSS_M: [f32; 3] = [-0.03, 0.0, 0.03];
/// Half side of each sampled square, pixels.
const PATCH: i64 = 3;

/// The commonest sRGB colour of the front photo over the chest: squares at 7, 10 and 13 cm
/// below the front of the fitted neck, on the midline and 3 cm either side, on the generic
/// bust's surface moved as the fitted neck moved. `None` when fewer than 3 of the 9 squares
/// are inside the photo (it does not reach the chest) or the fit has no neck point. Whether
/// that colour is clothing (and not skin) is for the caller to judge.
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
    let (w, h) = (photo.width as i64, photo.height as i64);
    let mut c: [Vec<u8>; 3] = [Vec::new(), Vec::new(), Vec::new()];
    let mut squares = 0;
    for below in CHEST_BELOW_NECK_M {
        for across in ACROSS_M {
            let y = g[1] - below;
            // the bust's front at that height and offset
            let Some(chest) = bust
                .positions
                .iter()
                .filter(|q| (q[0] - across).abs() < 0.012 && (q[1] - y).abs() < 0.012)
                .max_by(|a, b| a[2].total_cmp(&b[2]))
            else {
                continue;
            };
            let q: [f64; 3] = std::array::from_fn(|k| (chest[k] + p[k] - g[k]) as f64);
            let px = match &fit.camera {
                Some(cam) => match cam.project(q) {
                    Some(px) => px,
                    None => continue,
                },
                None => omokage_face_fit::project(
                    View::Front,
                    q.map(|v| v as f32),
                    fit.scale,
                    fit.translation,
                ),
            };
            let (x, y) = (px[0].round() as i64, px[1].round() as i64);
            if x - PATCH < 0 || y - PATCH < 0 || x + PATCH >= w || y + PATCH >= h {
                continue;
            }
            squares += 1;
            for yy in y - PATCH..=y + PATCH {
                for xx in x - PATCH..=x + PATCH {
                    let i = (yy as usize * w as usize + xx as usize) * 3;
                    for k in 0..3 {
                        c[k].push(photo.rgb[i + k]);
                    }
                }
            }
        }
    }
    if squares < 3 {
        return None;
    }
    // The commonest colour (bins of 32 levels a channel), averaged within its bin: a top
    // under a collar or a ring is the colour most of the chest has, not a channel-wise
    // median of the mix.
    let mut bins = vec![(0u32, [0u64; 3]); 512];
    for i in 0..c[0].len() {
        let px = [c[0][i], c[1][i], c[2][i]];
        let b = (px[0] as usize >> 5) << 6 | (px[1] as usize >> 5) << 3 | (px[2] as usize >> 5);
        bins[b].0 += 1;
        for k in 0..3 {
            bins[b].1[k] += px[k] as u64;
        }
    }
    let (n, sum) = bins.into_iter().max_by_key(|b| b.0)?;
    (n > 0).then(|| sum.map(|s| (s / n as u64) as u8))
}
