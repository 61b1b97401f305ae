//! MFCC features on the 5 ms frame grid, at any sample rate.

use std::f64::consts::PI;

/// How [`mfcc`] computes its features. Times in seconds, frequencies in Hz.
#[derive(Debug, Clone, PartialEq)]
pub struct MfccConfig {
    /// Analysis window length (Hann), seconds. Default 0.025.
    pub window_s: f64,
    /// Frame period, seconds. Default 0.005, the frame grid of the whole project.
    pub hop_s: f64,
    /// Number of triangular mel filters. Default 40.
    pub mel_bands: usize,
    /// Lowest filter edge, Hz. Default 20.
    pub low_hz: f64,
    /// Highest filter edge, Hz (clamped to the Nyquist frequency). Default 8000.
    pub high_hz: f64,
    /// Cepstral coefficients kept, c0 included (at most `mel_bands`). Default 8: fewer
    /// than the usual 13, because the higher cepstra carry the speaker more than the
    /// phoneme (across voices 8 gave 12 ms mean boundary error where 13 gave 26 ms).
    pub cepstra: usize,
    /// Delta regression half-width in frames; 0 = no deltas. Default 2 (±10 ms).
    pub delta_frames: usize,
    /// Pre-emphasis coefficient (`x[n] - a x[n-1]`); 0 = none. Default 0.97.
    pub preemphasis: f64,
    /// Cepstral mean and variance normalisation over the utterance. Default true.
    pub cmvn: bool,
    /// Frequency warping factor (vocal tract length normalisation): the filterbank's edges
    /// are multiplied by it before being clamped to the Nyquist frequency. 1 = no warping;
    /// above 1 maps a shorter vocal tract (higher formants) onto a longer one. Default 1.
    pub warp: f64,
}

impl Default for MfccConfig {
    fn default() -> Self {
        MfccConfig {
            window_s: 0.025,
            hop_s: 0.005,
            mel_bands: 40,
            low_hz: 20.0,
            high_hz: 8000.0,
            cepstra: 8,
            delta_frames: 2,
            preemphasis: 0.97,
            cmvn: true,
            warp: 1.0,
        }
    }
}

/// Feature frames of one utterance.
///
/// Frame `k` is centred at `k * hop_s` seconds (frame 0 at the first sample; samples
/// outside the audio count as zeros), and there are `floor(duration / hop_s) + 1` frames,
/// so the last one is centred at or just before the end. For audio from our synthesizer
/// (240 samples per 5 ms frame) a phoneme boundary at synthesizer frame edge `k` is the
/// centre of feature frame `k`.
#[derive(Debug, Clone, PartialEq)]
pub struct Features {
    /// Frame period, seconds.
    pub hop_s: f64,
    /// Values per frame: `cepstra` statics, then as many deltas if enabled.
    pub dim: usize,
    /// `len() * dim` values, frame after frame.
    pub data: Vec<f64>,
    /// Level of each frame, dB: `10 log10(sum (w x)^2 / sum w^2)` over the Hann window `w`
    /// (before pre-emphasis), so a full-scale square wave is 0 dB and a full-scale sine
    /// -3 dB; about -120 dB for digital silence. Not normalised.
    pub energy_db: Vec<f64>,
    /// Length of the audio, seconds.
    pub duration_s: f64,
    /// The settings that made these features (alignment checks that both sides agree).
    pub config: MfccConfig,
}

impl Features {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.energy_db.len()
    }

    /// True if there are no frames.
    pub fn is_empty(&self) -> bool {
        self.energy_db.is_empty()
    }

    /// Frame `k`'s values.
    pub fn frame(&self, k: usize) -> &[f64] {
        &self.data[k * self.dim..(k + 1) * self.dim]
    }

    /// Centre of frame `k`, seconds.
    pub fn time_s(&self, k: usize) -> f64 {
        k as f64 * self.hop_s
    }
}

/// Computes MFCCs (plus deltas, normalised per utterance) of mono `samples` taken at
/// `rate_hz`. The mel filterbank is built for the given rate: no resampling. With the
/// defaults: 25 ms Hann window, 5 ms hop, 40 mel bands from 20 Hz to min(8 kHz, Nyquist),
/// 8 cepstra (c0 to c7) and their deltas, 16 values per frame.
///
/// Never fails: a zero rate or empty input gives no frames; out-of-range settings are
/// clamped (at least one band, at most `mel_bands` cepstra, window at least one sample,
/// hop at least 0.1 ms). Non-finite samples are treated as zeros.
pub fn mfcc(samples: &[f64], rate_hz: u32, config: &MfccConfig) -> Features {
    let warp = config.warp;
    mfcc_warped(samples, rate_hz, config, &[warp])
        .pop()
        .expect("one warp, one feature set")
}

/// [`mfcc`] for several filterbank warps at once (`config.warp` is ignored): one FFT per
/// frame, one filterbank per warp. Returns one feature set per warp, in order.
pub(crate) fn mfcc_warped(
    samples: &[f64],
    rate_hz: u32,
    config: &MfccConfig,
    warps: &[f64],
) -> Vec<Features> {
    let mut config = config.clone();
    config.mel_bands = config.mel_bands.max(1);
    config.cepstra = config.cepstra.clamp(1, config.mel_bands);
    if config.hop_s.is_nan() || config.hop_s < 1e-4 {
        config.hop_s = 1e-4;
    }
    if config.window_s.is_nan() || config.window_s <= 0.0 {
        config.window_s = config.hop_s;
    }
    let dim = config.cepstra * if config.delta_frames > 0 { 2 } else { 1 };
    let empty = |config: MfccConfig| Features {
        hop_s: config.hop_s,
        dim,
        data: Vec::new(),
        energy_db: Vec::new(),
        duration_s: 0.0,
        config,
    };
    let with_warp = |config: &MfccConfig, warp: f64| MfccConfig {
        warp,
        ..config.clone()
    };
    if rate_hz == 0 || samples.is_empty() {
        return warps
            .iter()
            .map(|&w| empty(with_warp(&config, w)))
            .collect();
    }
    let rate = f64::from(rate_hz);
    let duration_s = samples.len() as f64 / rate;
    let n_frames = (duration_s / config.hop_s + 1e-9).floor() as usize + 1;

    let win_len = ((config.window_s * rate).round() as usize).max(1);
    let n_fft = win_len.next_power_of_two().max(512);
    let window: Vec<f64> = (0..win_len)
        .map(|n| 0.5 - 0.5 * (2.0 * PI * (n as f64 + 0.5) / win_len as f64).cos())
        .collect();
    let window_power = window.iter().map(|w| w * w).sum::<f64>() / win_len as f64;
    let banks: Vec<MelBank> = warps
        .iter()
        .map(|&w| MelBank::new(&with_warp(&config, w), rate, n_fft))
        .collect();
    let fft = Fft::new(n_fft);
    let dct = dct_matrix(config.mel_bands, config.cepstra);

    // Pre-emphasised signal, non-finite values as zeros.
    let clean = |x: f64| if x.is_finite() { x } else { 0.0 };
    let mut x = Vec::with_capacity(samples.len());
    let mut prev = 0.0;
    for &s in samples {
        let s = clean(s);
        x.push(s - config.preemphasis * prev);
        prev = s;
    }

    let mut statics = vec![vec![0.0; n_frames * config.cepstra]; warps.len()];
    let mut energy_db = vec![0.0; n_frames];
    let mut re = vec![0.0; n_fft];
    let mut im = vec![0.0; n_fft];
    let mut power = vec![0.0; n_fft / 2 + 1];
    let mut mel = vec![0.0; config.mel_bands];
    // Floor of the mel energies: about -100 dB below full scale, so digital silence gives
    // finite, equal features rather than -inf.
    let mel_floor = 1e-10 * n_fft as f64 * win_len as f64;
    for k in 0..n_frames {
        let centre = k as f64 * config.hop_s * rate;
        let start = (centre - win_len as f64 / 2.0).round() as i64;
        re.iter_mut().for_each(|v| *v = 0.0);
        im.iter_mut().for_each(|v| *v = 0.0);
        let mut raw_energy = 0.0;
        for (n, w) in window.iter().enumerate() {
            let idx = start + n as i64;
            if idx >= 0 && (idx as usize) < x.len() {
                let s = clean(samples[idx as usize]) * w;
                raw_energy += s * s;
                re[n] = x[idx as usize] * w;
            }
        }
        energy_db[k] = 10.0 * (raw_energy / (win_len as f64 * window_power) + 1e-12).log10();
        fft.forward(&mut re, &mut im);
        for (b, p) in power.iter_mut().enumerate() {
            *p = re[b] * re[b] + im[b] * im[b];
        }
        for (bank, statics) in banks.iter().zip(statics.iter_mut()) {
            bank.apply(&power, &mut mel);
            for m in mel.iter_mut() {
                *m = (*m + mel_floor).ln();
            }
            let out = &mut statics[k * config.cepstra..(k + 1) * config.cepstra];
            for (c, o) in out.iter_mut().enumerate() {
                *o = dct[c * config.mel_bands..(c + 1) * config.mel_bands]
                    .iter()
                    .zip(&mel)
                    .map(|(a, b)| a * b)
                    .sum();
            }
        }
    }
    warps
        .iter()
        .zip(statics)
        .map(|(&w, statics)| {
            finish(
                &statics,
                energy_db.clone(),
                duration_s,
                with_warp(&config, w),
            )
        })
        .collect()
}

/// Deltas and normalisation of the static cepstra.
fn finish(statics: &[f64], energy_db: Vec<f64>, duration_s: f64, config: MfccConfig) -> Features {
    let n_frames = energy_db.len();
    let dim = config.cepstra * if config.delta_frames > 0 { 2 } else { 1 };

    let nc = config.cepstra;
    let mut data = vec![0.0; n_frames * dim];
    for k in 0..n_frames {
        data[k * dim..k * dim + nc].copy_from_slice(&statics[k * nc..(k + 1) * nc]);
    }
    if config.delta_frames > 0 {
        let w = config.delta_frames as i64;
        let denom: f64 = 2.0 * (1..=w).map(|n| (n * n) as f64).sum::<f64>();
        let last = n_frames as i64 - 1;
        for k in 0..n_frames as i64 {
            for c in 0..nc {
                let mut acc = 0.0;
                for n in 1..=w {
                    let a = (k + n).min(last) as usize;
                    let b = (k - n).max(0) as usize;
                    acc += n as f64 * (statics[a * nc + c] - statics[b * nc + c]);
                }
                data[k as usize * dim + nc + c] = acc / denom;
            }
        }
    }
    if config.cmvn {
        for c in 0..dim {
            let mean = (0..n_frames).map(|k| data[k * dim + c]).sum::<f64>() / n_frames as f64;
            let var = (0..n_frames)
                .map(|k| (data[k * dim + c] - mean).powi(2))
                .sum::<f64>()
                / n_frames as f64;
            let scale = if var > 1e-12 { 1.0 / var.sqrt() } else { 0.0 };
            for k in 0..n_frames {
                data[k * dim + c] = (data[k * dim + c] - mean) * scale;
            }
        }
    }
    Features {
        hop_s: config.hop_s,
        dim,
        data,
        energy_db,
        duration_s,
        config,
    }
}

/// Triangular filters on the HTK mel scale, stored sparsely (first bin + weights).
struct MelBank {
    filters: Vec<(usize, Vec<f64>)>,
}

fn hz_to_mel(hz: f64) -> f64 {
    1127.0 * (1.0 + hz / 700.0).ln()
}

fn mel_to_hz(mel: f64) -> f64 {
    700.0 * ((mel / 1127.0).exp() - 1.0)
}

impl MelBank {
    fn new(config: &MfccConfig, rate: f64, n_fft: usize) -> MelBank {
        let nyquist = rate / 2.0;
        let high = config.high_hz.min(nyquist).max(1.0);
        let low = config.low_hz.clamp(0.0, high * 0.5);
        let (ml, mh) = (hz_to_mel(low), hz_to_mel(high));
        let nb = config.mel_bands;
        let edges: Vec<f64> = (0..nb + 2)
            .map(|i| mel_to_hz(ml + (mh - ml) * i as f64 / (nb + 1) as f64))
            .collect();
        let bin_hz = rate / n_fft as f64;
        let n_bins = n_fft / 2 + 1;
        let warp = if config.warp.is_finite() && config.warp > 0.0 {
            config.warp
        } else {
            1.0
        };
        let filters = (0..nb)
            .map(|m| {
                let clamp = |f: f64| (f * warp).min(nyquist);
                let (lo, mid, hi) = (clamp(edges[m]), clamp(edges[m + 1]), clamp(edges[m + 2]));
                let (mid, hi) = (mid.max(lo + 1e-6), hi.max(mid.max(lo + 1e-6) + 1e-6));
                let first = ((lo / bin_hz).floor() as usize + 1).min(n_bins - 1);
                let last = ((hi / bin_hz).ceil() as usize).min(n_bins - 1);
                let mut weights: Vec<f64> = (first..=last.max(first))
                    .map(|b| {
                        let f = b as f64 * bin_hz;
                        if f <= mid {
                            ((f - lo) / (mid - lo)).max(0.0)
                        } else {
                            ((hi - f) / (hi - mid)).max(0.0)
                        }
                    })
                    .collect();
                if weights.iter().all(|&w| w <= 0.0) {
                    // Narrower than a bin (low rates, low bands): take the nearest bin.
                    let b = ((mid / bin_hz).round() as usize).min(n_bins - 1);
                    return (b, vec![1.0]);
                }
                while weights.last() == Some(&0.0) {
                    weights.pop();
                }
                (first, weights)
            })
            .collect();
        MelBank { filters }
    }

    fn apply(&self, power: &[f64], out: &mut [f64]) {
        for ((first, w), o) in self.filters.iter().zip(out.iter_mut()) {
            *o = w.iter().zip(&power[*first..]).map(|(a, b)| a * b).sum();
        }
    }
}

/// Orthonormal DCT-II rows `c = 0..cepstra` over `bands` inputs, row-major.
fn dct_matrix(bands: usize, cepstra: usize) -> Vec<f64> {
    let mut m = vec![0.0; bands * cepstra];
    for c in 0..cepstra {
        let scale = if c == 0 {
            (1.0 / bands as f64).sqrt()
        } else {
            (2.0 / bands as f64).sqrt()
        };
        for b in 0..bands {
            m[c * bands + b] = scale * (PI * c as f64 * (b as f64 + 0.5) / bands as f64).cos();
        }
    }
    m
}

/// In-place iterative radix-2 complex FFT of a fixed power-of-two size.
pub(crate) struct Fft {
    n: usize,
    cos: Vec<f64>,
    sin: Vec<f64>,
    rev: Vec<usize>,
}

impl Fft {
    pub(crate) fn new(n: usize) -> Fft {
        assert!(n.is_power_of_two());
        let bits = n.trailing_zeros();
        let rev = (0..n)
            .map(|i| {
                if bits == 0 {
                    0
                } else {
                    i.reverse_bits() >> (usize::BITS - bits)
                }
            })
            .collect();
        let cos = (0..n / 2)
            .map(|k| (2.0 * PI * k as f64 / n as f64).cos())
            .collect();
        let sin = (0..n / 2)
            .map(|k| -(2.0 * PI * k as f64 / n as f64).sin())
            .collect();
        Fft { n, cos, sin, rev }
    }

    /// Forward transform `X[k] = sum x[n] exp(-2 pi i k n / N)`.
    pub(crate) fn forward(&self, re: &mut [f64], im: &mut [f64]) {
        let n = self.n;
        for i in 0..n {
            let j = self.rev[i];
            if j > i {
                re.swap(i, j);
                im.swap(i, j);
            }
        }
        let mut len = 2;
        while len <= n {
            let half = len / 2;
            let step = n / len;
            for start in (0..n).step_by(len) {
                for k in 0..half {
                    let (wr, wi) = (self.cos[k * step], self.sin[k * step]);
                    let (a, b) = (start + k, start + k + half);
                    let tr = re[b] * wr - im[b] * wi;
                    let ti = re[b] * wi + im[b] * wr;
                    re[b] = re[a] - tr;
                    im[b] = im[a] - ti;
                    re[a] += tr;
                    im[a] += ti;
                }
            }
            len *= 2;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fft_matches_a_direct_dft() {
        let n = 16;
        let x: Vec<f64> = (0..n).map(|i| ((i * 7 % 5) as f64 - 2.0) * 0.3).collect();
        let (mut re, mut im) = (x.clone(), vec![0.0; n]);
        Fft::new(n).forward(&mut re, &mut im);
        for k in 0..n {
            let (mut r, mut i) = (0.0, 0.0);
            for (t, v) in x.iter().enumerate() {
                let a = -2.0 * PI * (k * t) as f64 / n as f64;
                r += v * a.cos();
                i += v * a.sin();
            }
            assert!(
                (re[k] - r).abs() < 1e-9 && (im[k] - i).abs() < 1e-9,
                "bin {k}"
            );
        }
    }

    #[test]
    fn frame_grid_and_shapes() {
        let rate = 16_000;
        let x: Vec<f64> = (0..rate).map(|i| (i as f64 * 0.05).sin() * 0.5).collect();
        let f = mfcc(&x, rate, &MfccConfig::default());
        assert_eq!(f.len(), 201); // 1 s at 5 ms: frames centred at 0, 5, ..., 1000 ms
        assert_eq!(f.dim, 16);
        assert_eq!(f.data.len(), 201 * 16);
        assert!((f.time_s(200) - 1.0).abs() < 1e-12);
        assert!(f.data.iter().all(|v| v.is_finite()));
        // Half-amplitude sine: mean square 1/8 of a full-scale square, about -9 dB.
        assert!(
            (f.energy_db[100] + 9.03).abs() < 0.3,
            "{}",
            f.energy_db[100]
        );
        // Odd rates work without resampling, and so do rates below 16 kHz.
        for rate in [8_000, 22_050, 44_100] {
            let x: Vec<f64> = (0..rate / 2).map(|i| (i as f64 * 0.3).sin()).collect();
            let f = mfcc(&x, rate, &MfccConfig::default());
            assert_eq!(f.len(), 101, "rate {rate}");
            assert!(f.data.iter().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn degenerate_input_does_not_panic() {
        let c = MfccConfig::default();
        assert!(mfcc(&[], 16_000, &c).is_empty());
        assert!(mfcc(&[0.1; 100], 0, &c).is_empty());
        assert_eq!(mfcc(&[0.1], 16_000, &c).len(), 1);
        let silent = mfcc(&[0.0; 16_000], 16_000, &c);
        assert!(silent.data.iter().all(|v| v.is_finite()));
        assert!(silent.energy_db.iter().all(|&e| e <= -100.0));
        let odd = MfccConfig {
            mel_bands: 0,
            cepstra: 99,
            hop_s: 0.0,
            window_s: -1.0,
            ..c
        };
        let f = mfcc(&[f64::NAN, 0.5, -0.5, 0.25], 8_000, &odd);
        assert!(f.data.iter().all(|v| v.is_finite()));
    }
}
