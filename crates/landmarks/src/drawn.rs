//! Does the face look photographed or drawn? A cartoon or a line drawing can pass the face
//! detector and the mesh (they look for a face's layout, not for a photo), and a head
//! fitted to it is not a person's. Three measures over the face's inner region:
//!
//! * **flat**: the share of pixels within 2 levels (every channel) of both their right and
//!   lower neighbours;
//! * **palette**: the share of the region in its 4 most common colours, quantised to 64
//!   levels per channel;
//! * **steps**: the share of pixels at least 24 levels (some channel) from their right or
//!   lower neighbour: ink lines and fills meeting.
//!
//! Flat and palette alone do not separate drawings from photos: a smooth, evenly lit face
//! with little noise (a rendered head; a phone photo with strong noise reduction) is
//! locally as flat as a cartoon's fill, and its skin may fall in a few colours. What a
//! drawing has besides is hard edges between its fills. So a face is called drawn when
//! it is flat, in few colours *and* has steps (a colour drawing), or when it is fairly
//! flat and full of steps (ink on paper). Measured on the tests' images (flat / palette
//! / steps): a flat cartoon 0.96 / 0.90 / 0.032, a cel-shaded cartoon saved as JPEG 0.73
//! / 0.68 / 0.051, a line drawing 0.45 / 0.69 / 0.45; the astronaut photo 0.04 / 0.04 /
//! 0.16; 80 synthetic photos: flat up to 0.91 and palette up to 0.78, but where both pass
//! the thresholds, steps at most 0.007. The thresholds come from these few drawings:
//! drawings unlike them (soft airbrushed art) may pass unwarned.
//!
//! A face with no colour (nearly every pixel grey) is reported on its own: a black-and-white
//! photo fits, but its texture is grey.

/// The measures of a face region, shares 0..1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhotoLook {
    /// Share of pixels within 2 levels (every channel) of both their right and lower
    /// neighbours.
    pub flat: f64,
    /// Share of the region in its 4 most common colours (64 levels per channel).
    pub palette: f64,
    /// Share of pixels at least 24 levels (some channel) from their right or lower
    /// neighbour.
    pub steps: f64,
    /// Share of pixels whose channels differ by at most 6 levels (grey).
    pub grey: f64,
}

/// A colour drawing: at least this flat ...
pub const DRAWN_MIN_FLAT: f64 = 0.6;
/// ... in at least this share of 4 colours ...
pub const DRAWN_MIN_PALETTE: f64 = 0.6;
/// ... with at least this share of steps.
pub const DRAWN_MIN_STEPS: f64 = 0.02;
/// Ink on paper: at least this flat ...
pub const INKED_MIN_FLAT: f64 = 0.3;
/// ... with at least this share of steps.
pub const INKED_MIN_STEPS: f64 = 0.2;
/// Grey share above which the photo is taken as having no colour.
pub const GREY_MIN_SHARE: f64 = 0.97;

impl PhotoLook {
    /// Whether the face looks drawn (see the module's rules).
    pub fn is_drawn(&self) -> bool {
        let colour = self.flat >= DRAWN_MIN_FLAT
            && self.palette >= DRAWN_MIN_PALETTE
            && self.steps >= DRAWN_MIN_STEPS;
        let inked = self.flat >= INKED_MIN_FLAT && self.steps >= INKED_MIN_STEPS;
        colour || inked
    }

    /// Whether the photo has no colour.
    pub fn is_grey(&self) -> bool {
        self.grey >= GREY_MIN_SHARE
    }
}

/// Measures the region `[left, top, right, bottom]` (photo pixels, clamped to the photo) of
/// a `width` x `height` RGB image. `None` when the region holds under 16 x 16 pixels.
pub fn measure(rgb: &[u8], width: u32, height: u32, region: [f64; 4]) -> Option<PhotoLook> {
    let (w, h) = (width as usize, height as usize);
    let clamp = |v: f64, hi: usize| (v.max(0.0) as usize).min(hi);
    let (x0, y0) = (clamp(region[0], w), clamp(region[1], h));
    let (x1, y1) = (clamp(region[2], w), clamp(region[3], h));
    if x1 < x0 + 17 || y1 < y0 + 17 || rgb.len() < w * h * 3 {
        return None;
    }
    let px = |x: usize, y: usize| {
        let o = (y * w + x) * 3;
        [rgb[o], rgb[o + 1], rgb[o + 2]]
    };
    let diff = |a: [u8; 3], b: [u8; 3]| (0..3).map(|c| a[c].abs_diff(b[c])).max().unwrap_or(0);
    let mut colours = std::collections::HashMap::<u32, u32>::new();
    let (mut flat, mut steps, mut grey, mut n) = (0usize, 0usize, 0usize, 0usize);
    for y in y0..y1 - 1 {
        for x in x0..x1 - 1 {
            let p = px(x, y);
            n += 1;
            let (right, down) = (diff(p, px(x + 1, y)), diff(p, px(x, y + 1)));
            flat += usize::from(right <= 2 && down <= 2);
            steps += usize::from(right >= 24 || down >= 24);
            let lo = p[0].min(p[1]).min(p[2]);
            let hi = p[0].max(p[1]).max(p[2]);
            grey += usize::from(hi - lo <= 6);
            let key = (p[0] as u32 >> 2) << 16 | (p[1] as u32 >> 2) << 8 | (p[2] as u32 >> 2);
            *colours.entry(key).or_default() += 1;
        }
    }
    let mut counts: Vec<u32> = colours.into_values().collect();
    counts.sort_unstable_by(|a, b| b.cmp(a));
    let top: u32 = counts.iter().take(4).sum();
    let n = n as f64;
    Some(PhotoLook {
        flat: flat as f64 / n,
        palette: top as f64 / n,
        steps: steps as f64 / n,
        grey: grey as f64 / n,
    })
}

/// The warning the region's look calls for: drawn, or no colour (a grey drawing is
/// reported as drawn).
pub(crate) fn warning(
    rgb: &[u8],
    width: u32,
    height: u32,
    region: [f64; 4],
) -> Option<crate::Warning> {
    let look = measure(rgb, width, height, region)?;
    if look.is_drawn() {
        Some(crate::Warning::LooksDrawn { look })
    } else if look.is_grey() {
        Some(crate::Warning::NoColour)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 64 x 64 image from a colour function.
    fn image(f: impl Fn(usize, usize) -> [u8; 3]) -> Vec<u8> {
        let mut v = Vec::with_capacity(64 * 64 * 3);
        for y in 0..64 {
            for x in 0..64 {
                v.extend_from_slice(&f(x, y));
            }
        }
        v
    }

    #[test]
    fn fills_with_edges_are_drawn_and_shading_or_noise_is_not() {
        let all = [0.0, 0.0, 64.0, 64.0];
        // Fills meeting at hard edges (stripes 4 px wide: 1 pixel in 4 on a step).
        let cartoon = image(|x, _| {
            if (x / 4) % 2 == 0 {
                [240, 200, 170]
            } else {
                [90, 50, 30]
            }
        });
        let look = measure(&cartoon, 64, 64, all).unwrap();
        assert!(look.is_drawn() && !look.is_grey(), "{look:?}");
        // A smooth gradient is as flat but has no steps.
        let smooth = image(|x, y| [150 + x as u8 / 4, 110 + y as u8 / 8, 90]);
        let look = measure(&smooth, 64, 64, all).unwrap();
        assert!(look.flat > 0.9 && !look.is_drawn(), "{look:?}");
        // Shading with sensor noise: neither flat nor few colours.
        let photo = image(|x, y| {
            let n = ((x * 7919 + y * 104_729) % 13) as u8;
            [150 + (x as u8) + n, 110 + (y as u8) / 2 + n, 90 + n]
        });
        let look = measure(&photo, 64, 64, all).unwrap();
        assert!(!look.is_drawn(), "{look:?}");
        let grey = image(|x, y| [(x + y) as u8 * 2; 3]);
        assert!(measure(&grey, 64, 64, all).unwrap().is_grey());
        assert_eq!(measure(&grey, 64, 64, [0.0, 0.0, 10.0, 64.0]), None);
    }
}
