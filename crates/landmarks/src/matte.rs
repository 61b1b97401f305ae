//! The person matte of a photo: where it shows the person (hair, face, ears, neck, clothing)
//! rather than what is behind them, from the selfie segmentation.
//!
//! The segmentation runs twice: on the whole photo (its 256 x 256 grid stretched over it),
//! then on a square around the head that the first run finds (2.2 head widths a side, as
//! the side view's outline does; four face-detector boxes when the head's rows run into
//! wide clothing), for four to eight times the resolution where the texture needs it. The
//! head's square is blended into the whole photo's over its outer 8 % so the two meet
//! without a step.
//!
//! A matte is only given when the segmentation is sure of itself: over the head's square
//! its cells are on average within [`MAX_UNSURE`] of 0 or 1, and the person fills a head's
//! share of the square ([`HEAD_SHARE`]). A background close to the skin's
//! colour (a plain peach wall behind a profile) can leave the network guessing; a guessed
//! matte would cut holes into the face's texture, so none is better.

use crate::side::head_box;
use crate::{Image, LandmarkError, Mask, Models};

/// Fraction of the head square's side, at each of its edges, over which its mask fades
/// into the whole photo's.
const CROP_BLEND: f64 = 0.08;
/// A head's width from the segmentation outside this many times the face detector's box
/// is taken for head and clothing run together, or for something else than the head (on
/// 30 synthetic photos the ratio was 1.0-1.4; the astronaut's head and suit, 5.4).
const HEAD_PER_FACE: (f64, f64) = (0.6, 3.0);
/// The head's square from the detector's face: this many times the box's side.
const FACE_SQUARE: f64 = 4.0;
/// Largest mean uncertainty, min(p, 1 - p), of the head square's cells for a matte.
/// Measured on 30 synthetic photos: 0.002-0.036 where the matte was right, 0.057 and 0.067
/// where it had holes in the face.
pub const MAX_UNSURE: f64 = 0.05;
/// Share of the head's square (2.2 head widths a side, from a little above the head) that
/// a person fills, at 0.5, for a matte: 0.31-0.36 where it was right (0.46 for the
/// astronaut's square from her face, her suit filling its lower half), 0.00-0.16 where the
/// network lost the head.
pub const HEAD_SHARE: (f64, f64) = (0.2, 0.75);

/// Person probability per photo pixel: 0 the background, 255 the person.
#[derive(Debug, Clone, PartialEq)]
pub struct Matte {
    /// Width, pixels (the photo's).
    pub width: u32,
    /// Height, pixels (the photo's).
    pub height: u32,
    /// `width * height` values, row by row.
    pub alpha: Vec<u8>,
    /// Mean uncertainty, min(p, 1 - p), over the head's square (at most [`MAX_UNSURE`]).
    pub unsure: f64,
    /// Share of the head's square the person fills (within [`HEAD_SHARE`]).
    pub head_share: f64,
}

impl Models {
    /// The person matte of a photo (see the module's text).
    ///
    /// # Errors
    /// [`LandmarkError::UnclearMatte`] when no head stands out or the segmentation is
    /// unsure of it; the image and model errors of [`Models::front`].
    pub fn matte(&self, image: Image<'_>) -> Result<Matte, LandmarkError> {
        Self::check_image(&image)?;
        let (w, h) = (image.width as f64, image.height as f64);
        let whole = self.segment(&image, [0.0, 0.0], [w, h])?;
        let Some(head) = head_box(&whole) else {
            return Err(LandmarkError::UnclearMatte {
                reason: "no head stands out in the segmentation".into(),
            });
        };
        let mut side = 2.2 * head.depth_px;
        let mut origin = [head.centre_x - side / 2.0, head.top_y - 0.3 * head.depth_px];
        // The head's rows ran into wide clothing (a collar, a suit) without a neck between,
        // or the segmentation's top is not the head: the square from the face the detector
        // finds instead.
        let (faces, _) = self.detect(&image)?;
        if let Some(f) = faces
            .iter()
            .max_by(|a, b| (a.size[0] * a.size[1]).total_cmp(&(b.size[0] * b.size[1])))
            && !(HEAD_PER_FACE.0..=HEAD_PER_FACE.1).contains(&(head.depth_px / f.size[0]))
        {
            side = FACE_SQUARE * f.size[0].max(f.size[1]);
            origin = [f.centre[0] - side / 2.0, f.centre[1] - side / 2.5];
        }
        let crop = self.segment(&image, origin, [side, side])?;
        let (unsure, share) = judge(&crop);
        let mut doubts = Vec::new();
        if unsure > MAX_UNSURE {
            doubts.push(format!(
                "the segmentation is unsure around the head (mean uncertainty {unsure:.3}, at most {MAX_UNSURE})"
            ));
        }
        if !(HEAD_SHARE.0..=HEAD_SHARE.1).contains(&share) {
            doubts.push(format!(
                "a closer look at the head finds the person in {:.0} % of the square around it, not {:.0}-{:.0} %",
                100.0 * share,
                100.0 * HEAD_SHARE.0,
                100.0 * HEAD_SHARE.1
            ));
        }
        if !doubts.is_empty() {
            return Err(LandmarkError::UnclearMatte {
                reason: doubts.join("; "),
            });
        }
        let crop = (crop, origin, side);
        let mut alpha = Vec::with_capacity(image.width as usize * image.height as usize);
        for y in 0..image.height {
            let py = y as f64 + 0.5;
            for x in 0..image.width {
                let px = x as f64 + 0.5;
                let p = blend(&whole, &crop, px, py);
                alpha.push((p.clamp(0.0, 1.0) * 255.0).round() as u8);
            }
        }
        Ok(Matte {
            width: image.width,
            height: image.height,
            alpha,
            unsure,
            head_share: share,
        })
    }
}

/// How unsure a mask is (the mean of min(p, 1 - p) over its cells, 0 when every cell is
/// sure) and the share of its cells at 0.5 or more.
fn judge(mask: &Mask) -> (f64, f64) {
    let n = mask.prob.len().max(1) as f64;
    let unsure: f64 = mask.prob.iter().map(|&p| f64::from(p.min(1.0 - p))).sum();
    let person = mask.prob.iter().filter(|&&p| p >= 0.5).count();
    (unsure / n, person as f64 / n)
}

/// The probability at photo pixel `(x, y)`: the head square's (`crop`: its mask, origin
/// and side, pixels) inside it, faded into the whole photo's near its edges; the whole
/// photo's elsewhere.
fn blend(whole: &Mask, crop: &(Mask, [f64; 2], f64), x: f64, y: f64) -> f64 {
    let p = whole.at(x, y);
    let (mask, origin, side) = crop;
    let (u, v) = ((x - origin[0]) / side, (y - origin[1]) / side);
    let edge = u.min(v).min(1.0 - u).min(1.0 - v);
    if edge <= 0.0 {
        return p;
    }
    let t = (edge / CROP_BLEND).min(1.0);
    let t = t * t * (3.0 - 2.0 * t);
    t * mask.at(x, y) + (1.0 - t) * p
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SEGMENTATION_SIDE;

    fn mask(origin: [f64; 2], side: f64, value: f32) -> Mask {
        let n = SEGMENTATION_SIDE;
        Mask {
            prob: vec![value; n * n],
            origin,
            scale: [side / n as f64; 2],
        }
    }

    #[test]
    fn the_head_square_takes_over_inside_and_fades_at_its_edges() {
        let whole = mask([0.0, 0.0], 1000.0, 0.0);
        let crop = (mask([200.0, 100.0], 400.0, 1.0), [200.0, 100.0], 400.0);
        // outside the square, on its edge, well inside it
        assert_eq!(blend(&whole, &crop, 100.0, 300.0), 0.0);
        assert_eq!(blend(&whole, &crop, 200.0, 300.0), 0.0);
        assert!((blend(&whole, &crop, 400.0, 300.0) - 1.0).abs() < 1e-9);
        // half way into the fade: half of each
        let x = 200.0 + 0.5 * CROP_BLEND * 400.0;
        assert!((blend(&whole, &crop, x, 300.0) - 0.5).abs() < 1e-9);
    }
}
