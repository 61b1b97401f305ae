//! Reading WAV files into mono `f64` samples.

use std::io::ErrorKind;
use std::path::{Path, PathBuf};

use crate::PitchError;

/// Mono audio: a sample rate and samples in `[-1, 1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Audio {
    /// Sample rate, in Hz (samples per second).
    pub sample_rate_hz: u32,
    /// Mono samples, nominally in `[-1, 1]` (full scale = 1.0). Sample `i` is at
    /// time `i / sample_rate_hz` seconds.
    pub samples: Vec<f64>,
}

impl Audio {
    /// Wraps mono samples taken at `sample_rate_hz` (Hz).
    ///
    /// Nothing is checked here; [`extract_f0`](crate::extract_f0) rejects a zero
    /// sample rate and non-finite samples with a typed error. The level does not
    /// matter to the F0 extractors, but keep samples in `[-1, 1]` like
    /// [`read_wav`] does.
    pub fn from_samples(sample_rate_hz: u32, samples: Vec<f64>) -> Self {
        Self {
            sample_rate_hz,
            samples,
        }
    }

    /// Length in seconds (`samples.len() / sample_rate_hz`; 0.0 if the rate is 0).
    pub fn duration_s(&self) -> f64 {
        if self.sample_rate_hz == 0 {
            0.0
        } else {
            self.samples.len() as f64 / f64::from(self.sample_rate_hz)
        }
    }
}

/// Reads a WAV file and mixes it down to mono.
///
/// Accepted: any sample rate; integer PCM of 8, 16, 24 or 32 bits (also inside
/// `WAVE_FORMAT_EXTENSIBLE`), or 32-bit IEEE float; any number of channels,
/// which are averaged into one (so stereo becomes `(L + R) / 2`).
/// Integer samples are scaled by `2^-(bits-1)`, so they land in `[-1, 1)`;
/// finite float samples outside `[-1, 1]` are clipped to it.
///
/// Memory: the whole file is decoded at once, 8 bytes per mono sample
/// (one hour at 48 kHz is 1.4 GB).
///
/// # Errors
/// Each error names `path`: [`PitchError::NotFound`], [`PitchError::Io`],
/// [`PitchError::NotWav`] (not RIFF/WAVE, or a broken header),
/// [`PitchError::UnsupportedFormat`] (ADPCM, mu-law, 64-bit float, ...),
/// [`PitchError::BrokenData`] (truncated data, NaN/infinite float samples) and
/// [`PitchError::NoSamples`].
pub fn read_wav(path: impl AsRef<Path>) -> Result<Audio, PitchError> {
    let path = path.as_ref();
    let owned = || path.to_path_buf();

    let file = std::fs::File::open(path).map_err(|e| io_error(owned(), e))?;
    let file_len = file.metadata().map(|m| m.len()).unwrap_or(u64::MAX);
    let mut reader = hound::WavReader::new(std::io::BufReader::new(file))
        .map_err(|e| header_error(owned(), e))?;
    let spec = reader.spec();

    let channels = usize::from(spec.channels);
    if channels == 0 {
        return Err(PitchError::NotWav {
            path: owned(),
            reason: "the header says 0 channels".into(),
        });
    }
    if spec.sample_rate == 0 {
        return Err(PitchError::NotWav {
            path: owned(),
            reason: "the header says the sample rate is 0 Hz".into(),
        });
    }

    // hound's length comes from the data chunk header: do not trust it for
    // the allocation beyond what the file can actually hold.
    let bytes_per_sample = u64::from(spec.bits_per_sample.div_ceil(8).max(1));
    let declared = u64::from(reader.len());
    let plausible = declared.min(file_len / bytes_per_sample);
    let frames_hint = usize::try_from(plausible / channels as u64).unwrap_or(0);
    let mut mono = Vec::with_capacity(frames_hint);

    match spec.sample_format {
        hound::SampleFormat::Int => {
            if !matches!(spec.bits_per_sample, 8 | 16 | 24 | 32) {
                return Err(PitchError::UnsupportedFormat {
                    path: owned(),
                    reason: format!(
                        "{}-bit integer samples (supported: 8, 16, 24 and 32 bits)",
                        spec.bits_per_sample
                    ),
                });
            }
            let scale = 1.0 / f64::from(1u32 << (spec.bits_per_sample - 1));
            mix_down(
                reader.samples::<i32>(),
                channels,
                |s| Ok(f64::from(s) * scale),
                &mut mono,
                path,
            )?;
        }
        hound::SampleFormat::Float => {
            mix_down(
                reader.samples::<f32>(),
                channels,
                |s| {
                    if s.is_finite() {
                        Ok(f64::from(s).clamp(-1.0, 1.0))
                    } else {
                        Err(format!("non-finite float sample ({s})"))
                    }
                },
                &mut mono,
                path,
            )?;
        }
    }

    if mono.is_empty() {
        return Err(PitchError::NoSamples { path: owned() });
    }
    Ok(Audio {
        sample_rate_hz: spec.sample_rate,
        samples: mono,
    })
}

/// Averages interleaved frames of `channels` samples into `out`.
fn mix_down<S, I>(
    samples: I,
    channels: usize,
    convert: impl Fn(S) -> Result<f64, String>,
    out: &mut Vec<f64>,
    path: &Path,
) -> Result<(), PitchError>
where
    I: Iterator<Item = hound::Result<S>>,
{
    let inv = 1.0 / channels as f64;
    let mut acc = 0.0;
    let mut in_frame = 0;
    for (index, sample) in samples.enumerate() {
        let sample = sample.map_err(|e| data_error(path.to_path_buf(), index, e))?;
        acc += convert(sample).map_err(|reason| PitchError::BrokenData {
            path: path.to_path_buf(),
            reason: format!("sample {index}: {reason}"),
        })?;
        in_frame += 1;
        if in_frame == channels {
            out.push(if channels == 1 { acc } else { acc * inv });
            acc = 0.0;
            in_frame = 0;
        }
    }
    Ok(())
}

fn io_error(path: PathBuf, e: std::io::Error) -> PitchError {
    if e.kind() == ErrorKind::NotFound {
        PitchError::NotFound { path }
    } else {
        PitchError::Io { path, source: e }
    }
}

/// hound reports a short read as this `ErrorKind::Other` message, not as
/// `UnexpectedEof` (hound 3.5, read.rs).
fn is_short_read(e: &std::io::Error) -> bool {
    e.kind() == ErrorKind::UnexpectedEof
        || (e.kind() == ErrorKind::Other
            && e.raw_os_error().is_none()
            && e.to_string() == "Failed to read enough bytes.")
}

const SUPPORTED: &str = "supported: 8/16/24/32-bit integer PCM and 32-bit float";

/// Maps an error of `hound::WavReader::new` (which only reads the header).
fn header_error(path: PathBuf, e: hound::Error) -> PitchError {
    match e {
        hound::Error::IoError(e) if is_short_read(&e) => PitchError::NotWav {
            path,
            reason: "the file ends inside the header".into(),
        },
        hound::Error::IoError(e) => io_error(path, e),
        hound::Error::FormatError(_) | hound::Error::Unsupported => {
            // hound checks the bit depth before the encoding and reports
            // either as a format error: look at the fmt chunk to tell a
            // valid-but-unsupported file from a broken one.
            if let Some(reason) = sniff_unsupported(&path) {
                return PitchError::UnsupportedFormat { path, reason };
            }
            let reason = match e {
                hound::Error::FormatError(r) => r.to_string(),
                _ => format!("unknown encoding ({SUPPORTED})"),
            };
            PitchError::NotWav { path, reason }
        }
        other => PitchError::NotWav {
            path,
            reason: other.to_string(),
        },
    }
}

/// Reads the fmt chunk of a RIFF/WAVE file and, if it declares an encoding or
/// bit depth that `read_wav` does not decode, says which.
fn sniff_unsupported(path: &Path) -> Option<String> {
    use std::io::Read;
    let mut head = Vec::new();
    std::fs::File::open(path)
        .ok()?
        .take(1 << 16)
        .read_to_end(&mut head)
        .ok()?;
    if head.len() < 12 || &head[0..4] != b"RIFF" || &head[8..12] != b"WAVE" {
        return None;
    }
    let u16_at = |i: usize| Some(u16::from_le_bytes(head.get(i..i + 2)?.try_into().ok()?));
    let u32_at = |i: usize| Some(u32::from_le_bytes(head.get(i..i + 4)?.try_into().ok()?));
    let mut pos = 12;
    while pos + 8 <= head.len() {
        let len = usize::try_from(u32_at(pos + 4)?).ok()?;
        if &head[pos..pos + 4] == b"fmt " {
            let body = pos + 8;
            let mut tag = u16_at(body)?;
            let bits = u16_at(body + 14)?;
            if tag == 0xFFFE {
                // WAVE_FORMAT_EXTENSIBLE: the real tag opens the SubFormat GUID.
                tag = u16_at(body + 24)?;
            }
            return match tag {
                1 if matches!(bits, 8 | 16 | 24 | 32) => None,
                1 => Some(format!("{bits}-bit integer PCM ({SUPPORTED})")),
                3 if bits == 32 => None,
                3 => Some(format!("{bits}-bit float ({SUPPORTED})")),
                _ => {
                    let name = match tag {
                        0x0002 => "Microsoft ADPCM",
                        0x0006 => "A-law",
                        0x0007 => "mu-law",
                        0x0011 => "IMA ADPCM",
                        0x0050 | 0x0055 => "MPEG audio",
                        _ => "a compressed or unknown encoding",
                    };
                    Some(format!("{name}, format tag 0x{tag:04X} ({SUPPORTED})"))
                }
            };
        }
        pos = pos.checked_add(8 + len + (len & 1))?;
    }
    None
}

/// Maps an error met while decoding sample number `index` (counting all channels).
fn data_error(path: PathBuf, index: usize, e: hound::Error) -> PitchError {
    match e {
        hound::Error::IoError(e) if is_short_read(&e) => PitchError::BrokenData {
            path,
            reason: format!(
                "the file ends at sample {index}, before the end the header announces \
                     (truncated file)"
            ),
        },
        hound::Error::IoError(e) => PitchError::Io { path, source: e },
        other => PitchError::BrokenData {
            path,
            reason: format!("sample {index}: {other}"),
        },
    }
}
