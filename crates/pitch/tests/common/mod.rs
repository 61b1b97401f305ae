//! Helpers shared by the integration tests: synthetic signals, temp WAVs.

#![allow(dead_code)]

pub mod wavgen;

use std::f64::consts::TAU;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// A directory under the system temp dir, removed on drop.
pub struct TempDir(PathBuf);

impl TempDir {
    pub fn new() -> Self {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir =
            std::env::temp_dir().join(format!("omokage-pitch-test-{}-{n}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Harmonic tone following `f0_at(t)` (Hz), 10 harmonics with 1/h amplitude
/// (those above 0.45 fs left out), RMS 0.15, plus white noise of RMS 0.00017
/// (59 dB down). `f0_at` returning 0 gives just the noise there.
pub fn harmonic_tone(fs: u32, duration_s: f64, f0_at: impl Fn(f64) -> f64) -> Vec<f64> {
    harmonic_tone_in_noise(fs, duration_s, f0_at, 0.0003)
}

/// Like [`harmonic_tone`] with uniform white noise of peak `noise` (RMS
/// `noise / sqrt(3)`).
pub fn harmonic_tone_in_noise(
    fs: u32,
    duration_s: f64,
    f0_at: impl Fn(f64) -> f64,
    noise: f64,
) -> Vec<f64> {
    let n = (duration_s * f64::from(fs)).round() as usize;
    let norm: f64 = (1..=10).map(|h| 1.0 / f64::from(h)).sum();
    let mut phase = 0.0f64;
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    (0..n)
        .map(|i| {
            let t = i as f64 / f64::from(fs);
            let f0 = f0_at(t);
            phase = (phase + TAU * f0 / f64::from(fs)) % TAU;
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            let white = (rng >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
            let mut s = 0.0;
            if f0 > 0.0 {
                for h in 1..=10 {
                    if f64::from(h) * f0 < 0.45 * f64::from(fs) {
                        s += (phase * f64::from(h)).sin() / f64::from(h);
                    }
                }
            }
            0.5 * s / norm + noise * white
        })
        .collect()
}

#[derive(Clone, Copy, Debug)]
pub enum Enc {
    Int8,
    Int16,
    Int24,
    Int32,
    Float32,
}

/// Writes `mono` as a WAV with `channels` channels (channel c scaled by
/// `1 / (c + 1)`, so a stereo mix is 0.75 x the mono signal).
pub fn write_wav(path: &Path, fs: u32, channels: u16, enc: Enc, mono: &[f64]) {
    let (bits, format) = match enc {
        Enc::Int8 => (8, hound::SampleFormat::Int),
        Enc::Int16 => (16, hound::SampleFormat::Int),
        Enc::Int24 => (24, hound::SampleFormat::Int),
        Enc::Int32 => (32, hound::SampleFormat::Int),
        Enc::Float32 => (32, hound::SampleFormat::Float),
    };
    let spec = hound::WavSpec {
        channels,
        sample_rate: fs,
        bits_per_sample: bits,
        sample_format: format,
    };
    let mut w = hound::WavWriter::create(path, spec).unwrap();
    for &s in mono {
        for c in 0..channels {
            let v = s / f64::from(c + 1);
            match enc {
                Enc::Float32 => w.write_sample(v as f32).unwrap(),
                _ => {
                    let full = f64::from(1u32 << (bits - 1));
                    let q = (v * full).round().clamp(-full, full - 1.0) as i32;
                    if bits == 8 {
                        w.write_sample(q as i8).unwrap();
                    } else if bits == 16 {
                        w.write_sample(q as i16).unwrap();
                    } else {
                        w.write_sample(q).unwrap();
                    }
                }
            }
        }
    }
    w.finalize().unwrap();
}

/// A hand-made RIFF/WAVE file with an arbitrary fmt chunk (for formats hound
/// cannot write).
pub fn raw_wav(format_tag: u16, channels: u16, fs: u32, bits: u16, data: &[u8]) -> Vec<u8> {
    let block_align = channels * bits.div_ceil(8);
    let mut fmt = Vec::new();
    fmt.extend_from_slice(&format_tag.to_le_bytes());
    fmt.extend_from_slice(&channels.to_le_bytes());
    fmt.extend_from_slice(&fs.to_le_bytes());
    fmt.extend_from_slice(&(fs * u32::from(block_align)).to_le_bytes());
    fmt.extend_from_slice(&block_align.to_le_bytes());
    fmt.extend_from_slice(&bits.to_le_bytes());
    if format_tag != 1 {
        fmt.extend_from_slice(&0u16.to_le_bytes()); // cbSize
    }
    let mut out = Vec::new();
    out.extend_from_slice(b"RIFF");
    let riff_len = 4 + 8 + fmt.len() + 8 + data.len();
    out.extend_from_slice(&(riff_len as u32).to_le_bytes());
    out.extend_from_slice(b"WAVE");
    out.extend_from_slice(b"fmt ");
    out.extend_from_slice(&(fmt.len() as u32).to_le_bytes());
    out.extend_from_slice(&fmt);
    out.extend_from_slice(b"data");
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(data);
    out
}

/// Median of a non-empty slice.
pub fn median(values: &[f64]) -> f64 {
    assert!(!values.is_empty(), "median of nothing");
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        (v[m - 1] + v[m]) / 2.0
    }
}
