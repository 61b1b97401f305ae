//! Resampling the photo into the models' input tensors: an affine map from tensor pixels to
//! photo pixels, bilinear interpolation, supersampled when the map shrinks the photo.

use crate::Image;

/// An affine map from a tensor's continuous pixel coordinates `(u, v)` (pixel `(i, j)` covers
/// `[i, i + 1) x [j, j + 1)`, its centre at `+0.5`) to photo pixel coordinates (same
/// convention): `p = origin + u * du + v * dv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Affine {
    /// Photo position of the tensor's top-left corner, pixels.
    pub origin: [f64; 2],
    /// Photo displacement of one tensor pixel to the right, pixels.
    pub du: [f64; 2],
    /// Photo displacement of one tensor pixel down, pixels.
    pub dv: [f64; 2],
}

impl Affine {
    /// Photo position of tensor position `(u, v)`.
    pub fn apply(&self, u: f64, v: f64) -> [f64; 2] {
        [
            self.origin[0] + u * self.du[0] + v * self.dv[0],
            self.origin[1] + u * self.du[1] + v * self.dv[1],
        ]
    }
}

/// What a sample outside the photo reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Border {
    /// Black (the detector's letterbox).
    Black,
    /// The nearest edge pixel (the mesh crop, as MediaPipe does).
    Replicate,
}

/// Bilinear RGB at photo position `(x, y)` (pixels, centres at +0.5), 0..255.
pub(crate) fn bilinear(img: &Image<'_>, x: f64, y: f64, border: Border) -> [f32; 3] {
    let (w, h) = (img.width as f64, img.height as f64);
    if border == Border::Black && (x < 0.0 || y < 0.0 || x > w || y > h) {
        return [0.0; 3];
    }
    let fx = (x - 0.5).clamp(0.0, w - 1.0);
    let fy = (y - 0.5).clamp(0.0, h - 1.0);
    let x0 = fx.floor() as usize;
    let y0 = fy.floor() as usize;
    let x1 = (x0 + 1).min(img.width as usize - 1);
    let y1 = (y0 + 1).min(img.height as usize - 1);
    let tx = (fx - x0 as f64) as f32;
    let ty = (fy - y0 as f64) as f32;
    let stride = img.width as usize * 3;
    let px = |xx: usize, yy: usize, c: usize| img.rgb[yy * stride + xx * 3 + c] as f32;
    let mut out = [0.0f32; 3];
    for (c, o) in out.iter_mut().enumerate() {
        let top = px(x0, y0, c) * (1.0 - tx) + px(x1, y0, c) * tx;
        let bottom = px(x0, y1, c) * (1.0 - tx) + px(x1, y1, c) * tx;
        *o = top * (1.0 - ty) + bottom * ty;
    }
    out
}

/// Largest number of bilinear samples per tensor pixel along each axis.
const MAX_SUPERSAMPLING: usize = 4;

/// An NHWC `[1, height, width, 3]` float tensor of the photo under `map`: each tensor pixel
/// is the mean of `n x n` bilinear samples (`n` = how many photo pixels one tensor pixel
/// spans, 1 ..= [`MAX_SUPERSAMPLING`]), scaled to `value * scale + offset` (`value` 0..255).
pub(crate) fn warp(
    img: &Image<'_>,
    width: usize,
    height: usize,
    map: &Affine,
    border: Border,
    scale: f32,
    offset: f32,
) -> Vec<f32> {
    let span = map.du[0].hypot(map.du[1]).max(map.dv[0].hypot(map.dv[1]));
    let n = (span.ceil() as usize).clamp(1, MAX_SUPERSAMPLING);
    let weight = scale / (n * n) as f32;
    let mut out = Vec::with_capacity(width * height * 3);
    for j in 0..height {
        for i in 0..width {
            let mut sum = [0.0f32; 3];
            for sj in 0..n {
                let v = j as f64 + (sj as f64 + 0.5) / n as f64;
                for si in 0..n {
                    let u = i as f64 + (si as f64 + 0.5) / n as f64;
                    let [x, y] = map.apply(u, v);
                    let s = bilinear(img, x, y, border);
                    sum[0] += s[0];
                    sum[1] += s[1];
                    sum[2] += s[2];
                }
            }
            out.extend(sum.map(|s| s * weight + offset));
        }
    }
    out
}

/// Source pixels and their coverage for each output cell of an axis: cell `i` covers
/// `[origin + i * step, origin + (i + 1) * step)`, clipped to `[0, len)`.
fn coverage(origin: f64, step: f64, cells: usize, len: u32) -> Vec<Vec<(usize, f32)>> {
    (0..cells)
        .map(|i| {
            let a = (origin + i as f64 * step).max(0.0);
            let b = (origin + (i + 1) as f64 * step).min(len as f64);
            let mut out = Vec::new();
            if b > a {
                for p in a.floor() as usize..(b.ceil() as usize).min(len as usize) {
                    let w = (b.min(p as f64 + 1.0) - a.max(p as f64)).max(0.0);
                    if w > 0.0 {
                        out.push((p, w as f32));
                    }
                }
            }
            out
        })
        .collect()
}

/// Like [`warp`] for a map without rotation that shrinks the photo (one tensor pixel spans
/// at least one photo pixel each way): each tensor pixel is the mean of the photo pixels it
/// covers, weighted by the area covered (a box filter). With [`Border::Black`] the part
/// outside the photo counts as black; with [`Border::Replicate`] it is left out.
pub(crate) fn shrink(
    img: &Image<'_>,
    width: usize,
    height: usize,
    map: &Affine,
    border: Border,
    scale: f32,
    offset: f32,
) -> Vec<f32> {
    let (sx, sy) = (map.du[0], map.dv[1]);
    let cols = coverage(map.origin[0], sx, width, img.width);
    let rows = coverage(map.origin[1], sy, height, img.height);
    let stride = img.width as usize * 3;
    let mut out = Vec::with_capacity(width * height * 3);
    for (j, row) in rows.iter().enumerate() {
        for (i, col) in cols.iter().enumerate() {
            let mut sum = [0.0f32; 3];
            let mut total = 0.0f32;
            for &(y, wy) in row {
                let line = &img.rgb[y * stride..(y + 1) * stride];
                for &(x, wx) in col {
                    let w = wx * wy;
                    let px = &line[x * 3..x * 3 + 3];
                    sum[0] += w * px[0] as f32;
                    sum[1] += w * px[1] as f32;
                    sum[2] += w * px[2] as f32;
                    total += w;
                }
            }
            let norm = match border {
                Border::Black => (sx * sy) as f32,
                Border::Replicate => total,
            };
            if norm > 0.0 && (total > 0.0 || border == Border::Black) {
                out.extend(sum.map(|s| s / norm * scale + offset));
            } else {
                // Wholly outside the photo, replicated: the nearest edge pixel.
                let [x, y] = map.apply(i as f64 + 0.5, j as f64 + 0.5);
                out.extend(bilinear(img, x, y, border).map(|s| s * scale + offset));
            }
        }
    }
    out
}

/// [`shrink`] when the map is unrotated and shrinks, else [`warp`].
pub(crate) fn resample(
    img: &Image<'_>,
    width: usize,
    height: usize,
    map: &Affine,
    border: Border,
    scale: f32,
    offset: f32,
) -> Vec<f32> {
    let unrotated = map.du[1] == 0.0 && map.dv[0] == 0.0;
    if unrotated && map.du[0] >= 1.0 && map.dv[1] >= 1.0 {
        shrink(img, width, height, map, border, scale, offset)
    } else {
        warp(img, width, height, map, border, scale, offset)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_map_reads_pixel_centres() {
        let rgb: Vec<u8> = (0..4 * 3 * 3).map(|i| i as u8).collect();
        let img = Image::new(4, 3, &rgb).unwrap();
        let map = Affine {
            origin: [0.0, 0.0],
            du: [1.0, 0.0],
            dv: [0.0, 1.0],
        };
        let t = warp(&img, 4, 3, &map, Border::Black, 1.0, 0.0);
        let back: Vec<u8> = t.iter().map(|&v| v.round() as u8).collect();
        assert_eq!(back, rgb);
    }

    #[test]
    fn black_border_outside_replicate_border_copies_the_edge() {
        let rgb = vec![200u8; 2 * 2 * 3];
        let img = Image::new(2, 2, &rgb).unwrap();
        let map = Affine {
            origin: [-2.0, 0.0],
            du: [1.0, 0.0],
            dv: [0.0, 1.0],
        };
        let black = warp(&img, 1, 1, &map, Border::Black, 1.0, 0.0);
        assert_eq!(black, vec![0.0; 3]);
        let edge = warp(&img, 1, 1, &map, Border::Replicate, 1.0, 0.0);
        assert_eq!(edge, vec![200.0; 3]);
    }

    #[test]
    fn shrink_averages_the_covered_pixels() {
        // 4 x 2 photo: left half 0, right half 200; shrunk to 2 x 1.
        let mut rgb = vec![0u8; 4 * 2 * 3];
        for y in 0..2 {
            for x in 2..4 {
                for c in 0..3 {
                    rgb[(y * 4 + x) * 3 + c] = 200;
                }
            }
        }
        let img = Image::new(4, 2, &rgb).unwrap();
        let map = Affine {
            origin: [0.0, 0.0],
            du: [2.0, 0.0],
            dv: [0.0, 2.0],
        };
        assert_eq!(
            shrink(&img, 2, 1, &map, Border::Black, 1.0, 0.0),
            vec![0.0, 0.0, 0.0, 200.0, 200.0, 200.0]
        );
        // Shifted by half a cell: one pixel of 0 and one of 200 in the first; the second is
        // half outside (black) with Border::Black, all 200 with Border::Replicate.
        let map = Affine {
            origin: [1.0, 0.0],
            ..map
        };
        let black = shrink(&img, 2, 1, &map, Border::Black, 1.0, 0.0);
        assert_eq!(black, vec![100.0, 100.0, 100.0, 100.0, 100.0, 100.0]);
        let kept = shrink(&img, 2, 1, &map, Border::Replicate, 1.0, 0.0);
        assert_eq!(kept, vec![100.0, 100.0, 100.0, 200.0, 200.0, 200.0]);
    }
}
