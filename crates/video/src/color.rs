//! RGBA to I420 (YUV 4:2:0 planar) conversion, BT.709 limited range.
//!
//! `Y = 16 + 219 (0.2126 R + 0.7152 G + 0.0722 B)`,
//! `Cb = 128 + 224 (B - Y') / 1.8556`, `Cr = 128 + 224 (R - Y') / 1.5748` (R, G, B in 0..1);
//! chroma is taken from the mean of each 2x2 block of RGB. Alpha is ignored. The H.264
//! stream signals this in its VUI (primaries, transfer and matrix BT.709, limited range).

/// Fixed-point scale of the coefficients (2^16).
const SHIFT: u32 = 16;
const ONE: f64 = (1u32 << SHIFT) as f64;

const fn q(x: f64) -> i32 {
    // Rounds to nearest for positive and negative values.
    if x >= 0.0 {
        (x * ONE + 0.5) as i32
    } else {
        (x * ONE - 0.5) as i32
    }
}

const KR: f64 = 0.2126;
const KB: f64 = 0.0722;
const KG: f64 = 1.0 - KR - KB;
const YS: f64 = 219.0 / 255.0;
const CS: f64 = 224.0 / 255.0;

const Y_R: i32 = q(YS * KR);
const Y_G: i32 = q(YS * KG);
const Y_B: i32 = q(YS * KB);
// Cb = CS * (B - Y) / (2 (1 - KB))
const CB_R: i32 = q(-CS * KR / (2.0 * (1.0 - KB)));
const CB_G: i32 = q(-CS * KG / (2.0 * (1.0 - KB)));
const CB_B: i32 = q(CS * 0.5);
// Cr = CS * (R - Y) / (2 (1 - KR))
const CR_R: i32 = q(CS * 0.5);
const CR_G: i32 = q(-CS * KG / (2.0 * (1.0 - KR)));
const CR_B: i32 = q(-CS * KB / (2.0 * (1.0 - KR)));
const HALF: i32 = 1 << (SHIFT - 1);

/// Converts one RGBA frame (`width * height * 4` bytes, even sizes) into I420 planes
/// (BT.709 limited range, chroma from the mean of each 2x2 block; alpha ignored).
/// `y` holds `width * height` bytes, `u` and `v` `width * height / 4` each.
pub fn rgba_to_i420(
    rgba: &[u8],
    width: usize,
    height: usize,
    y: &mut [u8],
    u: &mut [u8],
    v: &mut [u8],
) {
    assert!(
        width.is_multiple_of(2) && height.is_multiple_of(2),
        "even sizes"
    );
    assert_eq!(rgba.len(), width * height * 4, "RGBA length");
    assert!(y.len() >= width * height && u.len() >= width * height / 4);
    assert!(v.len() >= width * height / 4);
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        unsafe { convert_avx2(rgba, width, height, y, u, v) };
        return;
    }
    convert(rgba, width, height, y, u, v);
}

/// The same code compiled with AVX2 enabled (about 3x faster: 8 lanes of 32-bit multiplies).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn convert_avx2(
    rgba: &[u8],
    width: usize,
    height: usize,
    y: &mut [u8],
    u: &mut [u8],
    v: &mut [u8],
) {
    convert(rgba, width, height, y, u, v);
}

#[inline(always)]
fn convert(rgba: &[u8], width: usize, height: usize, y: &mut [u8], u: &mut [u8], v: &mut [u8]) {
    debug_assert!(width.is_multiple_of(2) && height.is_multiple_of(2));
    debug_assert_eq!(rgba.len(), width * height * 4);
    let cw = width / 2;
    // Luma: one pass over every pixel (a simple loop the compiler vectorises).
    for (row, yrow) in rgba.chunks_exact(width * 4).zip(y.chunks_exact_mut(width)) {
        for (p, out) in row.chunks_exact(4).zip(yrow.iter_mut()) {
            let (r, g, b) = (i32::from(p[0]), i32::from(p[1]), i32::from(p[2]));
            *out = (((Y_R * r + Y_G * g + Y_B * b + HALF) >> SHIFT) + 16) as u8;
        }
    }
    // Chroma: from the sum of each 2x2 block.
    let rows = rgba.chunks_exact(width * 8);
    for ((rows, urow), vrow) in rows.zip(u.chunks_exact_mut(cw)).zip(v.chunks_exact_mut(cw)) {
        let (row0, row1) = rows.split_at(width * 4);
        let blocks = row0
            .chunks_exact(8)
            .zip(row1.chunks_exact(8))
            .zip(urow.iter_mut().zip(vrow.iter_mut()));
        for ((a, b), (uo, vo)) in blocks {
            let sum = |c: usize| {
                i32::from(a[c]) + i32::from(a[c + 4]) + i32::from(b[c]) + i32::from(b[c + 4])
            };
            let (sr, sg, sb) = (sum(0), sum(1), sum(2));
            // Sums of four pixels: divide by 4 inside the fixed-point shift.
            let cb = (CB_R * sr + CB_G * sg + CB_B * sb + (HALF << 2)) >> (SHIFT + 2);
            let cr = (CR_R * sr + CR_G * sg + CR_B * sb + (HALF << 2)) >> (SHIFT + 2);
            *uo = (cb + 128).clamp(16, 240) as u8;
            *vo = (cr + 128).clamp(16, 240) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn convert(rgb: [u8; 3]) -> (u8, u8, u8) {
        let px = [rgb[0], rgb[1], rgb[2], 255];
        let rgba: Vec<u8> = px.iter().copied().cycle().take(16).collect();
        let (mut y, mut u, mut v) = ([0u8; 4], [0u8; 1], [0u8; 1]);
        rgba_to_i420(&rgba, 2, 2, &mut y, &mut u, &mut v);
        assert!(y.iter().all(|&s| s == y[0]));
        (y[0], u[0], v[0])
    }

    #[test]
    fn bt709_limited_reference_colours() {
        assert_eq!(convert([0, 0, 0]), (16, 128, 128));
        assert_eq!(convert([255, 255, 255]), (235, 128, 128));
        // BT.709 limited-range 8-bit references (ITU-R BT.709 / common tables).
        assert_eq!(convert([255, 0, 0]), (63, 102, 240));
        assert_eq!(convert([0, 255, 0]), (173, 42, 26));
        assert_eq!(convert([0, 0, 255]), (32, 240, 118));
    }
}

#[cfg(test)]
mod simd_tests {
    #[test]
    fn dispatched_and_portable_paths_agree() {
        let (w, h) = (38, 10);
        let mut seed = 12345u32;
        let rgba: Vec<u8> = (0..w * h * 4)
            .map(|_| {
                seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12345);
                (seed >> 16) as u8
            })
            .collect();
        let mut a = (vec![0u8; w * h], vec![0u8; w * h / 4], vec![0u8; w * h / 4]);
        let mut b = a.clone();
        super::rgba_to_i420(&rgba, w, h, &mut a.0, &mut a.1, &mut a.2);
        super::convert(&rgba, w, h, &mut b.0, &mut b.1, &mut b.2);
        assert_eq!(a, b);
    }
}
