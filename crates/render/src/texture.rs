//! Textures (sRGB RGBA8), sRGB <-> linear conversion and bilinear sampling.

use std::sync::OnceLock;

use crate::{MAX_TEXTURE_SIZE, RenderError};

/// What happens to texture coordinates outside `[0, 1]`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Wrap {
    /// The texture repeats (tiles).
    Repeat,
    /// Coordinates are clamped to the edge texels.
    #[default]
    Clamp,
}

/// An RGBA8 image in sRGB, row-major from the top row; sampled bilinearly in linear light.
///
/// Built only through [`Texture::new`] (or [`Texture::solid`], [`crate::decode_png`]), so
/// its size always matches its pixels. The first draw that samples it builds a linear-light
/// copy in 16-bit steps (8 bytes per texel: finer than any 8-bit sRGB step, half the memory
/// traffic of `f32`) that later draws reuse.
#[derive(Clone)]
pub struct Texture {
    width: u32,
    height: u32,
    rgba: Vec<u8>,
    wrap: Wrap,
    linear: OnceLock<Vec<[u16; 4]>>,
}

impl Texture {
    /// A texture of `width x height` pixels (each `1..=MAX_TEXTURE_SIZE`) from
    /// `width * height * 4` bytes of R, G, B (sRGB) and A (coverage), top row first; wrap
    /// mode [`Wrap::Clamp`].
    pub fn new(width: u32, height: u32, rgba: Vec<u8>) -> Result<Self, RenderError> {
        if width == 0 || height == 0 || width > MAX_TEXTURE_SIZE || height > MAX_TEXTURE_SIZE {
            return Err(RenderError::InvalidTextureSize { width, height });
        }
        let expected = width as usize * height as usize * 4;
        if rgba.len() != expected {
            return Err(RenderError::RgbaSizeMismatch {
                what: "texture",
                width,
                height,
                expected,
                actual: rgba.len(),
            });
        }
        Ok(Texture {
            width,
            height,
            rgba,
            wrap: Wrap::Clamp,
            linear: OnceLock::new(),
        })
    }

    /// A 1x1 texture of one colour (sRGB RGBA8).
    pub fn solid(rgba: [u8; 4]) -> Self {
        Texture {
            width: 1,
            height: 1,
            rgba: rgba.to_vec(),
            wrap: Wrap::Clamp,
            linear: OnceLock::new(),
        }
    }

    /// The same texture with another wrap mode.
    pub fn with_wrap(mut self, wrap: Wrap) -> Self {
        self.wrap = wrap;
        self
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The RGBA8 sRGB pixels, top row first.
    pub fn rgba(&self) -> &[u8] {
        &self.rgba
    }

    /// Addressing outside `[0, 1]`.
    pub fn wrap(&self) -> Wrap {
        self.wrap
    }

    /// The sRGB RGBA texel under texture coordinates `(u, v)` (nearest, no filtering;
    /// coordinates outside `[0, 1]` are clamped to the edge).
    pub fn nearest(&self, u: f32, v: f32) -> [u8; 4] {
        let (w, h) = (self.width as usize, self.height as usize);
        let x = ((u.clamp(0.0, 1.0) * w as f32) as usize).min(w - 1);
        let y = ((v.clamp(0.0, 1.0) * h as f32) as usize).min(h - 1);
        let i = (y * w + x) * 4;
        [
            self.rgba[i],
            self.rgba[i + 1],
            self.rgba[i + 2],
            self.rgba[i + 3],
        ]
    }

    /// The pixels, giving the texture up.
    pub fn into_rgba(self) -> Vec<u8> {
        self.rgba
    }

    /// Linear-light RGB and alpha per texel in steps of [`LINEAR_STEP`], built on first use.
    fn linear(&self) -> &[[u16; 4]] {
        self.linear.get_or_init(|| {
            let lut = linear_u16_lut();
            self.rgba
                .chunks_exact(4)
                .map(|p| {
                    [
                        lut[p[0] as usize],
                        lut[p[1] as usize],
                        lut[p[2] as usize],
                        u16::from(p[3]) * 257,
                    ]
                })
                .collect()
        })
    }
}

impl PartialEq for Texture {
    fn eq(&self, other: &Self) -> bool {
        self.width == other.width
            && self.height == other.height
            && self.wrap == other.wrap
            && self.rgba == other.rgba
    }
}

impl Eq for Texture {}

impl std::fmt::Debug for Texture {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Texture")
            .field("width", &self.width)
            .field("height", &self.height)
            .field("wrap", &self.wrap)
            .finish_non_exhaustive()
    }
}

const ENCODE_BITS: usize = 13;
pub(crate) const ENCODE_SIZE: usize = 1 << ENCODE_BITS;

fn srgb_decode(c: f64) -> f64 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn srgb_encode(l: f64) -> f64 {
    if l <= 0.003_130_8 {
        l * 12.92
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    }
}

/// sRGB byte -> linear value in `[0, 1]`, 256 entries.
pub(crate) fn decode_lut() -> &'static [f32; 256] {
    static LUT: OnceLock<[f32; 256]> = OnceLock::new();
    LUT.get_or_init(|| {
        let mut t = [0.0f32; 256];
        for (i, v) in t.iter_mut().enumerate() {
            *v = srgb_decode(i as f64 / 255.0) as f32;
        }
        t
    })
}

/// The size of a step of a texture's linear copy: 16-bit fixed point over `[0, 1]`.
const LINEAR_STEP: f32 = 1.0 / 65535.0;

/// sRGB byte -> linear intensity in steps of [`LINEAR_STEP`], rounded.
fn linear_u16_lut() -> &'static [u16; 256] {
    static LUT: OnceLock<[u16; 256]> = OnceLock::new();
    LUT.get_or_init(|| {
        std::array::from_fn(|i| (srgb_decode(i as f64 / 255.0) * 65535.0).round() as u16)
    })
}

/// Linear value quantised to `ENCODE_SIZE` steps -> sRGB byte. Fine enough that every
/// decoded byte encodes back to itself (checked in a test).
pub(crate) fn encode_lut() -> &'static [u8; ENCODE_SIZE] {
    static LUT: OnceLock<[u8; ENCODE_SIZE]> = OnceLock::new();
    LUT.get_or_init(|| {
        let mut t = [0u8; ENCODE_SIZE];
        for (i, v) in t.iter_mut().enumerate() {
            let l = i as f64 / (ENCODE_SIZE - 1) as f64;
            *v = (srgb_encode(l) * 255.0).round().clamp(0.0, 255.0) as u8;
        }
        t
    })
}

/// Linear `[0, 1]` (clamped; NaN gives 0) -> sRGB byte, through the lookup table.
#[inline(always)]
pub(crate) fn encode(lut: &[u8; ENCODE_SIZE], l: f32) -> u8 {
    // `max` maps NaN to 0; the mask keeps the index in range whatever happens.
    let l = fmin(fmax(l, 0.0), 1.0) * (ENCODE_SIZE - 1) as f32;
    lut[round_small(l) as usize & (ENCODE_SIZE - 1)]
}

/// An sRGB byte as a linear intensity in `[0, 1]`.
pub fn srgb8_to_linear(c: u8) -> f32 {
    decode_lut()[c as usize]
}

/// A linear intensity (clamped to `[0, 1]`) as an sRGB byte; the exact inverse of
/// [`srgb8_to_linear`] on its 256 values.
pub fn linear_to_srgb8(l: f32) -> u8 {
    encode(encode_lut(), l)
}

/// `1.5 * 2^23`: adding it to a float of magnitude below `2^22` leaves the value rounded to
/// the nearest integer in the low mantissa bits. Cheaper than `as i32`, whose saturating
/// semantics cost several instructions per conversion.
const MAGIC: f32 = 12_582_912.0;

/// `max(a, b)`, `b` if `a` is NaN; compiles to one instruction (unlike `f32::max`).
#[inline(always)]
pub(crate) fn fmax(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

/// `min(a, b)`, `b` if `a` is NaN; compiles to one instruction (unlike `f32::min`).
#[inline(always)]
pub(crate) fn fmin(a: f32, b: f32) -> f32 {
    if a < b { a } else { b }
}

/// `round(t)` (ties to even) for `|t| <= 2^21`; callers bound `t` first.
#[inline(always)]
fn round_small(t: f32) -> i32 {
    ((t + MAGIC).to_bits() as i32).wrapping_sub(MAGIC.to_bits() as i32)
}

/// `floor(t)` as an integer; values beyond `+-2^21` (and NaN) are bounded first.
#[inline(always)]
fn floor_i(t: f32) -> i32 {
    let t = fmin(fmax(t, -2_097_152.0), 2_097_152.0);
    let r = round_small(t);
    r - (t < r as f32) as i32
}

/// Texture coordinates are bounded to this magnitude before sampling (far beyond any
/// sensible repeat count), which keeps the fixed-point arithmetic below exact.
const UV_LIMIT: f32 = 1024.0;

/// A texture prepared for sampling in one draw call.
pub(crate) struct Sampler<'a> {
    /// Linear light in steps of [`LINEAR_STEP`].
    px: &'a [[u16; 4]],
    w: i32,
    h: i32,
    wf: f32,
    hf: f32,
    repeat: bool,
}

impl<'a> Sampler<'a> {
    pub(crate) fn new(t: &'a Texture) -> Self {
        Sampler {
            px: t.linear(),
            w: t.width as i32,
            h: t.height as i32,
            wf: t.width as f32,
            hf: t.height as f32,
            repeat: t.wrap == Wrap::Repeat,
        }
    }

    /// Texel indices along one axis for coordinate `c` (0..1 spans the texture) and the
    /// weight of the second texel (a multiple of 1/256).
    #[inline(always)]
    fn axis(&self, c: f32, size: i32, sizef: f32) -> (usize, usize, f32) {
        // NaN becomes -UV_LIMIT here; everything after stays in range.
        let c = fmin(fmax(c, -UV_LIMIT), UV_LIMIT);
        let (a, b, q) = if self.repeat {
            let c = c - floor_i(c) as f32;
            // t + 1 in [0.5, size + 0.5]: 8 fraction bits, rounded, then back by one texel.
            let q = round_small((c * sizef + 0.5) * 256.0) - 256;
            let i = q >> 8;
            let a = if i < 0 { size - 1 } else { i.min(size - 1) };
            let b = if i + 1 >= size { 0 } else { (i + 1).max(0) };
            (a, b, q)
        } else {
            let t = fmin(fmax(c * sizef - 0.5, 0.0), sizef - 1.0);
            // t is in [0, size - 1] (NaN became 0), so i is a valid index.
            let q = round_small(t * 256.0);
            let i = q >> 8;
            (i, (i + 1).min(size - 1), q)
        };
        (a as usize, b as usize, (q & 255) as f32 * (1.0 / 256.0))
    }

    /// Bilinear sample at `(u, v)` in linear light: RGB and alpha in `[0, 1]`; exact at
    /// texel centres.
    #[inline(always)]
    pub(crate) fn sample(&self, u: f32, v: f32) -> [f32; 4] {
        let (x0, x1, fx) = self.axis(u, self.w, self.wf);
        let (y0, y1, fy) = self.axis(v, self.h, self.hf);
        let row0 = y0 * self.w as usize;
        let row1 = y1 * self.w as usize;
        let t00 = self.px[row0 + x0];
        let t10 = self.px[row0 + x1];
        let t01 = self.px[row1 + x0];
        let t11 = self.px[row1 + x1];
        let mut out = [0.0f32; 4];
        for c in 0..4 {
            let (t00, t10) = (f32::from(t00[c]), f32::from(t10[c]));
            let (t01, t11) = (f32::from(t01[c]), f32::from(t11[c]));
            let top = t00 + (t10 - t00) * fx;
            let bottom = t01 + (t11 - t01) * fx;
            out[c] = (top + (bottom - top) * fy) * LINEAR_STEP;
        }
        out
    }
}

/// [`round_small`] on eight lanes.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(crate) fn round_small_avx2(t: std::arch::x86_64::__m256) -> std::arch::x86_64::__m256i {
    use std::arch::x86_64::*;
    _mm256_sub_epi32(
        _mm256_castps_si256(_mm256_add_ps(t, _mm256_set1_ps(MAGIC))),
        _mm256_set1_epi32(MAGIC.to_bits() as i32),
    )
}

#[cfg(target_arch = "x86_64")]
impl Sampler<'_> {
    /// [`Sampler::axis`] on eight lanes: both texel indices and the second one's weight.
    #[target_feature(enable = "avx2,fma")]
    fn axis_avx2(
        &self,
        c: std::arch::x86_64::__m256,
        size: i32,
        sizef: f32,
    ) -> (
        std::arch::x86_64::__m256i,
        std::arch::x86_64::__m256i,
        std::arch::x86_64::__m256,
    ) {
        use std::arch::x86_64::*;
        let splat = _mm256_set1_ps;
        // min(a, b) / max(a, b) are `a < b ? a : b` / `a > b ? a : b`, as fmin / fmax
        let c = _mm256_min_ps(_mm256_max_ps(c, splat(-UV_LIMIT)), splat(UV_LIMIT));
        let last = _mm256_set1_epi32(size - 1);
        let (a, b, q) = if self.repeat {
            // c - floor(c); c is bounded, so floor_i's own bounds change nothing
            let r = round_small_avx2(c);
            let rf = _mm256_cvtepi32_ps(r);
            let below = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(c, rf));
            let floor = _mm256_add_epi32(r, below);
            let c = _mm256_sub_ps(c, _mm256_cvtepi32_ps(floor));
            let scaled = _mm256_mul_ps(
                _mm256_add_ps(_mm256_mul_ps(c, splat(sizef)), splat(0.5)),
                splat(256.0),
            );
            let q = _mm256_sub_epi32(round_small_avx2(scaled), _mm256_set1_epi32(256));
            let i = _mm256_srai_epi32::<8>(q);
            let negative = _mm256_cmpgt_epi32(_mm256_setzero_si256(), i);
            let a = _mm256_blendv_epi8(_mm256_min_epi32(i, last), last, negative);
            let i1 = _mm256_add_epi32(i, _mm256_set1_epi32(1));
            let wraps = _mm256_cmpgt_epi32(i1, last);
            let b = _mm256_andnot_si256(wraps, _mm256_max_epi32(i1, _mm256_setzero_si256()));
            (a, b, q)
        } else {
            let t = _mm256_min_ps(
                _mm256_max_ps(
                    _mm256_sub_ps(_mm256_mul_ps(c, splat(sizef)), splat(0.5)),
                    splat(0.0),
                ),
                splat(sizef - 1.0),
            );
            let q = round_small_avx2(_mm256_mul_ps(t, splat(256.0)));
            let i = _mm256_srai_epi32::<8>(q);
            let b = _mm256_min_epi32(_mm256_add_epi32(i, _mm256_set1_epi32(1)), last);
            (i, b, q)
        };
        let frac = _mm256_mul_ps(
            _mm256_cvtepi32_ps(_mm256_and_si256(q, _mm256_set1_epi32(255))),
            splat(1.0 / 256.0),
        );
        (a, b, frac)
    }

    /// [`Sampler::sample`] on eight lanes: linear-light R, G, B and alpha.
    ///
    /// Safety: the CPU must have AVX2.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(crate) unsafe fn sample_avx2(
        &self,
        u: std::arch::x86_64::__m256,
        v: std::arch::x86_64::__m256,
    ) -> [std::arch::x86_64::__m256; 4] {
        use std::arch::x86_64::*;
        let (x0, x1, fx) = self.axis_avx2(u, self.w, self.wf);
        let (y0, y1, fy) = self.axis_avx2(v, self.h, self.hf);
        let width = _mm256_set1_epi32(self.w);
        let row0 = _mm256_mullo_epi32(y0, width);
        let row1 = _mm256_mullo_epi32(y1, width);
        // Gathers are slow on some CPUs: each pixel's four texels are loaded whole (a
        // texel is 8 bytes) and blended with its own weights, then the eight results
        // are transposed into one vector per channel.
        let mut taps = [[0i32; 8]; 4];
        let mut weights = [[0f32; 8]; 2];
        // SAFETY: 8-lane stores into 8-element arrays.
        unsafe {
            _mm256_storeu_si256(taps[0].as_mut_ptr().cast(), _mm256_add_epi32(row0, x0));
            _mm256_storeu_si256(taps[1].as_mut_ptr().cast(), _mm256_add_epi32(row0, x1));
            _mm256_storeu_si256(taps[2].as_mut_ptr().cast(), _mm256_add_epi32(row1, x0));
            _mm256_storeu_si256(taps[3].as_mut_ptr().cast(), _mm256_add_epi32(row1, x1));
            _mm256_storeu_ps(weights[0].as_mut_ptr(), fx);
            _mm256_storeu_ps(weights[1].as_mut_ptr(), fy);
        }
        // Pixels k and k + 4 are blended together, one in each half of a vector.
        let base = self.px.as_ptr();
        let texels = |tap: &[i32; 8], k: usize| {
            // SAFETY: the axes clamp or wrap every index into the texture, so both indices
            // are texels of `px` (4 u16 = 8 bytes each are read).
            let pair = unsafe {
                let lo = _mm_loadl_epi64(base.add(tap[k] as usize).cast());
                _mm_castpd_si128(_mm_loadh_pd(
                    _mm_castsi128_pd(lo),
                    base.add(tap[k + 4] as usize).cast(),
                ))
            };
            _mm256_cvtepi32_ps(_mm256_cvtepu16_epi32(pair))
        };
        let lanes =
            |w: &[f32; 8], k: usize| _mm256_set_m128(_mm_set1_ps(w[k + 4]), _mm_set1_ps(w[k]));
        let pixel = |k: usize| {
            let (t00, t10) = (texels(&taps[0], k), texels(&taps[1], k));
            let (t01, t11) = (texels(&taps[2], k), texels(&taps[3], k));
            let (fx, fy) = (lanes(&weights[0], k), lanes(&weights[1], k));
            let top = _mm256_add_ps(t00, _mm256_mul_ps(_mm256_sub_ps(t10, t00), fx));
            let bottom = _mm256_add_ps(t01, _mm256_mul_ps(_mm256_sub_ps(t11, t01), fx));
            _mm256_add_ps(top, _mm256_mul_ps(_mm256_sub_ps(bottom, top), fy))
        };
        let (a, b, c, d) = (pixel(0), pixel(1), pixel(2), pixel(3));
        // [r g b a] of pixels (0 | 4), (1 | 5), (2 | 6), (3 | 7) -> r, g, b, a of 0..8
        let rg01 = _mm256_unpacklo_ps(a, b);
        let ba01 = _mm256_unpackhi_ps(a, b);
        let rg23 = _mm256_unpacklo_ps(c, d);
        let ba23 = _mm256_unpackhi_ps(c, d);
        let step = _mm256_set1_ps(LINEAR_STEP);
        [
            _mm256_mul_ps(_mm256_shuffle_ps::<0x44>(rg01, rg23), step),
            _mm256_mul_ps(_mm256_shuffle_ps::<0xEE>(rg01, rg23), step),
            _mm256_mul_ps(_mm256_shuffle_ps::<0x44>(ba01, ba23), step),
            _mm256_mul_ps(_mm256_shuffle_ps::<0xEE>(ba01, ba23), step),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_round_trip_is_exact() {
        for c in 0..=255u8 {
            assert_eq!(linear_to_srgb8(srgb8_to_linear(c)), c);
        }
        assert_eq!(linear_to_srgb8(f32::NAN), 0);
        // the textures' 16-bit linear copy too (what a texel centre samples to)
        for c in 0..=255u8 {
            let l = f32::from(linear_u16_lut()[c as usize]) * LINEAR_STEP;
            assert_eq!(linear_to_srgb8(l), c);
            assert!(
                (l - srgb8_to_linear(c)).abs() <= 0.5 / 65535.0 + 1e-7,
                "{c}"
            );
        }
        assert_eq!(linear_to_srgb8(7.0), 255);
        assert_eq!(linear_to_srgb8(-1.0), 0);
    }

    #[test]
    fn sampling_texel_centres_is_exact_and_wraps() {
        let rgba: Vec<u8> = (0..4 * 2 * 4).map(|i| (i * 7) as u8).collect();
        let t = Texture::new(4, 2, rgba.clone()).unwrap();
        let s = Sampler::new(&t);
        for y in 0..2 {
            for x in 0..4 {
                let v = s.sample((x as f32 + 0.5) / 4.0, (y as f32 + 0.5) / 2.0);
                let i = (y * 4 + x) * 4;
                assert_eq!(linear_to_srgb8(v[0]), rgba[i]);
                assert!((v[3] - rgba[i + 3] as f32 / 255.0).abs() < 1e-6);
            }
        }
        // Clamp: far outside -> edge texel; NaN and infinities do not panic.
        let v = s.sample(-100.0, 0.25);
        assert_eq!(linear_to_srgb8(v[0]), rgba[0]);
        let _ = s.sample(f32::NAN, f32::INFINITY);
        let r = Texture::new(4, 2, rgba.clone())
            .unwrap()
            .with_wrap(Wrap::Repeat);
        let s = Sampler::new(&r);
        let a = s.sample(0.125 + 3.0, 0.25 - 2.0);
        assert_eq!(linear_to_srgb8(a[0]), rgba[0]);
        let _ = s.sample(f32::NAN, -f32::INFINITY);
        let _ = s.sample(1e30, -1e30);
    }

    #[test]
    fn texture_checks_its_size() {
        assert!(matches!(
            Texture::new(2, 2, vec![0; 15]),
            Err(RenderError::RgbaSizeMismatch {
                expected: 16,
                actual: 15,
                ..
            })
        ));
        assert!(matches!(
            Texture::new(0, 2, vec![]),
            Err(RenderError::InvalidTextureSize { .. })
        ));
        assert!(matches!(
            Texture::new(MAX_TEXTURE_SIZE + 1, 1, vec![]),
            Err(RenderError::InvalidTextureSize { .. })
        ));
    }
}
