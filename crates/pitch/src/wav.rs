//! Reading WAV files into mono `f64` samples, with memory bounded by the real file size.
//!
//! The file is opened through `omokage_files::input` (regular files only, at most
//! [`Limit::RECORDING`] bytes), so a FIFO, a device or a folder is refused at once instead of
//! blocking or flooding. The header is parsed by hand: sizes written in the header are checked
//! against the real file size before anything is allocated, so a 60-byte file claiming 4 GB of
//! samples costs nothing.

use std::fs::File;
use std::io::{BufReader, ErrorKind, Read, Seek, SeekFrom};
use std::path::Path;

use omokage_files::{FilesError, Limit};

use crate::PitchError;

/// The lowest sample rate [`read_wav`] accepts, in Hz (telephone speech is 8000 Hz).
pub const MIN_SAMPLE_RATE_HZ: u32 = 4_000;
/// The highest sample rate [`read_wav`] accepts, in Hz (studio recorders go up to 384 kHz).
pub const MAX_SAMPLE_RATE_HZ: u32 = 384_000;
/// The most channels [`read_wav`] mixes down.
pub const MAX_CHANNELS: u16 = 256;
/// The longest recording [`read_wav`] reads, in seconds (3 hours). At 48 kHz that is
/// 518 million mono samples, 4.1 GB as `f64`; use [`read_wav_limited`] for another bound.
pub const MAX_RECORDING_S: f64 = 3.0 * 3600.0;

/// At most this many chunks are looked at before the sample data (a file of nothing but
/// empty chunks is refused instead of being walked for minutes).
const MAX_CHUNKS: u32 = 10_000;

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

/// How one sample is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Sample {
    /// 8-bit unsigned integer PCM (128 is silence).
    U8,
    /// Signed little-endian integer PCM of 2, 3 or 4 bytes.
    Int(usize),
    /// 32-bit IEEE float.
    F32,
    /// 64-bit IEEE float.
    F64,
}

impl Sample {
    fn bytes(self) -> usize {
        match self {
            Sample::U8 => 1,
            Sample::Int(n) => n,
            Sample::F32 => 4,
            Sample::F64 => 8,
        }
    }
}

/// What the fmt chunk says.
#[derive(Debug, Clone, Copy)]
struct Format {
    channels: u16,
    rate_hz: u32,
    sample: Sample,
}

const SUPPORTED: &str =
    "supported: 8/16/24/32-bit integer PCM and 32/64-bit float, also as WAVE_FORMAT_EXTENSIBLE";

/// The tail every standard `WAVE_FORMAT_EXTENSIBLE` sub-format GUID shares after its
/// 2-byte format tag (`xxxxxxxx-0000-0010-8000-00AA00389B71`).
const GUID_TAIL: [u8; 14] = [
    0x00, 0x00, 0x00, 0x00, 0x10, 0x00, 0x80, 0x00, 0x00, 0xAA, 0x00, 0x38, 0x9B, 0x71,
];

/// The GUID opening a Sony Wave64 file (`riff-912E-11CF-A5D6-28DB04C10000`).
const W64_RIFF: [u8; 16] = [
    0x72, 0x69, 0x66, 0x66, 0x2E, 0x91, 0xCF, 0x11, 0xA5, 0xD6, 0x28, 0xDB, 0x04, 0xC1, 0x00, 0x00,
];

/// Reads a WAV file and mixes it down to mono; at most [`MAX_RECORDING_S`] seconds.
///
/// Accepted: RIFF/WAVE and RF64/BW64 files; sample rates of [`MIN_SAMPLE_RATE_HZ`] to
/// [`MAX_SAMPLE_RATE_HZ`] Hz; integer PCM of 8, 16, 24 or 32 bits, or 32/64-bit IEEE float,
/// also inside `WAVE_FORMAT_EXTENSIBLE`; 1 to [`MAX_CHANNELS`] channels, which are averaged
/// into one (so stereo becomes `(L + R) / 2`); any other chunks (LIST, fact, odd-sized ones
/// with their pad byte) are skipped. A data size of 0 or `0xFFFFFFFF` (written by a
/// program that streamed the file and never went back) means "up to the end of the file".
/// Integer samples are scaled by `2^-(bits-1)`, so they land in `[-1, 1)`; finite float
/// samples outside `[-1, 1]` are clipped to it.
///
/// Refused with a message naming the file: not a regular file (a FIFO, a device, a folder),
/// over 4 GiB, Sony Wave64 and big-endian RIFX files, compressed encodings, a data chunk
/// claiming more bytes than the file holds (a truncated file), NaN or infinite float samples,
/// no samples at all.
///
/// Memory: only the mono result is allocated, 8 bytes per sample frame, and never more than
/// the file really holds (one hour at 48 kHz is 1.4 GB).
///
/// # Errors
/// Each error names `path`: [`PitchError::NotFound`], [`PitchError::Io`],
/// [`PitchError::File`] (not a regular file, too large), [`PitchError::NotWav`] (not a WAV
/// file, or a broken header), [`PitchError::UnsupportedFormat`] (ADPCM, mu-law, W64, an
/// absurd sample rate, ...), [`PitchError::BrokenData`] (truncated data, NaN/infinite float
/// samples), [`PitchError::RecordingTooLong`] and [`PitchError::NoSamples`].
pub fn read_wav(path: impl AsRef<Path>) -> Result<Audio, PitchError> {
    read_wav_limited(path, MAX_RECORDING_S)
}

/// Like [`read_wav`], refusing recordings longer than `max_duration_s` seconds before any
/// sample is decoded.
///
/// # Errors
/// As [`read_wav`].
pub fn read_wav_limited(path: impl AsRef<Path>, max_duration_s: f64) -> Result<Audio, PitchError> {
    let path = path.as_ref();
    let (file, size) =
        omokage_files::input::open(path, Limit::RECORDING).map_err(|e| file_error(path, e))?;
    let mut reader = Reader {
        inner: BufReader::with_capacity(1 << 16, file),
        pos: 0,
        size,
        path,
    };
    let (format, data_start, data_len) = reader.header()?;

    let block = usize::from(format.channels) * format.sample.bytes();
    let frames = data_len / block as u64;
    if frames == 0 {
        return Err(PitchError::NoSamples {
            path: path.to_path_buf(),
        });
    }
    let duration_s = frames as f64 / f64::from(format.rate_hz);
    if max_duration_s.is_nan() || duration_s > max_duration_s {
        return Err(PitchError::RecordingTooLong {
            path: path.to_path_buf(),
            duration_s,
            max_s: max_duration_s,
        });
    }
    // frames <= file size, so this allocation is bounded by what the file really holds
    let frames = usize::try_from(frames).map_err(|_| PitchError::RecordingTooLong {
        path: path.to_path_buf(),
        duration_s,
        max_s: max_duration_s,
    })?;
    reader.seek_to(data_start)?;
    let samples = reader.samples(format, frames)?;
    Ok(Audio {
        sample_rate_hz: format.rate_hz,
        samples,
    })
}

/// Maps an error of opening the file.
fn file_error(path: &Path, e: FilesError) -> PitchError {
    match e {
        FilesError::Io { source, .. } if source.kind() == ErrorKind::NotFound => {
            PitchError::NotFound {
                path: path.to_path_buf(),
            }
        }
        FilesError::Io { source, .. } => PitchError::Io {
            path: path.to_path_buf(),
            source,
        },
        other => PitchError::File(other),
    }
}

/// Reads little-endian fields from the file, knowing its size.
struct Reader<'a> {
    inner: BufReader<File>,
    /// Byte offset of the next read.
    pos: u64,
    /// The file's size in bytes when it was opened.
    size: u64,
    path: &'a Path,
}

impl Reader<'_> {
    fn not_wav(&self, reason: impl Into<String>) -> PitchError {
        PitchError::NotWav {
            path: self.path.to_path_buf(),
            reason: reason.into(),
        }
    }

    fn unsupported(&self, reason: impl Into<String>) -> PitchError {
        PitchError::UnsupportedFormat {
            path: self.path.to_path_buf(),
            reason: reason.into(),
        }
    }

    fn io(&self, e: std::io::Error) -> PitchError {
        PitchError::Io {
            path: self.path.to_path_buf(),
            source: e,
        }
    }

    /// Reads exactly `buf.len()` bytes of the header; `what` names the part for a message
    /// when the file ends first.
    fn fill(&mut self, buf: &mut [u8], what: &str) -> Result<(), PitchError> {
        match self.inner.read_exact(buf) {
            Ok(()) => {
                self.pos += buf.len() as u64;
                Ok(())
            }
            Err(e) if e.kind() == ErrorKind::UnexpectedEof => Err(self.not_wav(format!(
                "the file ends inside {what} (at byte {} of {}; a truncated file)",
                self.pos, self.size
            ))),
            Err(e) => Err(self.io(e)),
        }
    }

    fn seek_to(&mut self, pos: u64) -> Result<(), PitchError> {
        let delta = pos as i64 - self.pos as i64;
        if (-(1 << 16)..(1 << 16)).contains(&delta) {
            self.inner.seek_relative(delta).map_err(|e| self.io(e))?;
        } else {
            self.inner
                .seek(SeekFrom::Start(pos))
                .map_err(|e| self.io(e))?;
        }
        self.pos = pos;
        Ok(())
    }

    /// Parses the header: the format, where the sample data starts and how many bytes of it
    /// the file really holds.
    fn header(&mut self) -> Result<(Format, u64, u64), PitchError> {
        if self.size == 0 {
            return Err(self.not_wav("the file is empty"));
        }
        let mut head = [0u8; 12];
        let n = usize::try_from(self.size.min(12)).unwrap_or(12);
        self.fill(&mut head[..n], "the RIFF header")?;
        let id = &head[0..4];
        let kind = &head[8..12];
        if self.size >= 16 && id == b"riff" {
            let mut rest = [0u8; 4];
            self.fill(&mut rest, "the Wave64 header")?;
            if head[..12] == W64_RIFF[..12] && rest == W64_RIFF[12..16] {
                return Err(self.unsupported(
                    "a Sony Wave64 (W64) file; convert it to WAV, e.g. \
                     `ffmpeg -i in.w64 out.wav` or `sox in.w64 out.wav`",
                ));
            }
        }
        let rf64 = match id {
            b"RIFF" => false,
            b"RF64" | b"BW64" => true,
            b"RIFX" => {
                return Err(self.unsupported(
                    "a big-endian RIFX file; convert it to an ordinary (little-endian) WAV",
                ));
            }
            b"FORM" => return Err(self.not_wav("an AIFF file (FORM), not a WAV file")),
            _ => {
                return Err(self.not_wav(
                    "it does not start with RIFF....WAVE (not a WAV file, or a damaged one)",
                ));
            }
        };
        if n < 12 {
            return Err(self.not_wav(format!(
                "the file ends inside the RIFF header ({} bytes)",
                self.size
            )));
        }
        if kind != b"WAVE" {
            return Err(self.not_wav(format!(
                "a RIFF file of type '{}', not WAVE",
                printable(kind)
            )));
        }

        let mut format = None;
        let mut data: Option<(u64, u64, bool)> = None;
        let mut ds64_data = None;
        let mut overrun = None;
        let mut chunks = 0u32;
        while self.pos + 8 <= self.size {
            let mut ch = [0u8; 8];
            self.fill(&mut ch, "a chunk header")?;
            let id: [u8; 4] = [ch[0], ch[1], ch[2], ch[3]];
            let len = u32::from_le_bytes([ch[4], ch[5], ch[6], ch[7]]);
            chunks += 1;
            if chunks > MAX_CHUNKS {
                return Err(self.not_wav(format!(
                    "more than {MAX_CHUNKS} chunks before the sample data (a damaged file)"
                )));
            }
            let body = self.pos;
            let end = body + u64::from(len) + u64::from(len & 1);
            match &id {
                b"ds64" if rf64 && ds64_data.is_none() => {
                    if len < 16 {
                        return Err(self.not_wav(format!(
                            "the RF64 ds64 chunk is {len} bytes, at least 16 are needed"
                        )));
                    }
                    let mut b = [0u8; 16];
                    self.fill(&mut b, "the RF64 ds64 chunk")?;
                    ds64_data = Some(u64::from_le_bytes([
                        b[8], b[9], b[10], b[11], b[12], b[13], b[14], b[15],
                    ]));
                }
                b"fmt " if format.is_none() => {
                    if len < 16 {
                        return Err(
                            self.not_wav(format!("the fmt chunk is {len} bytes, at least 16"))
                        );
                    }
                    let take = usize::try_from(len.min(40)).unwrap_or(40);
                    let mut b = [0u8; 40];
                    self.fill(&mut b[..take], "the fmt chunk")?;
                    format = Some(self.parse_fmt(&b[..take])?);
                }
                b"data" => {
                    let (claimed, streaming) = if rf64 && len == u32::MAX {
                        match ds64_data {
                            Some(d) => (d, false),
                            None => (0, true),
                        }
                    } else {
                        (u64::from(len), !rf64 && (len == 0 || len == u32::MAX))
                    };
                    data = Some((body, claimed, streaming));
                    if format.is_some() || streaming || end > self.size {
                        break;
                    }
                }
                _ => {}
            }
            if end > self.size {
                overrun = Some(format!(
                    "the '{}' chunk at byte {} claims {len} bytes, past the end of the file \
                     ({} bytes)",
                    printable(&id),
                    body - 8,
                    self.size
                ));
                break;
            }
            if format.is_some() && data.is_some() {
                break;
            }
            self.seek_to(end)?;
        }
        let why = |base: &str| match &overrun {
            Some(o) => format!("{base}; {o}"),
            None => base.to_string(),
        };
        let Some(format) = format else {
            return Err(self.not_wav(why("no fmt chunk before the sample data")));
        };
        let Some((start, claimed, streaming)) = data else {
            return Err(self.not_wav(why("no data chunk (a header without samples)")));
        };
        let available = self.size - start;
        let len = if streaming {
            available
        } else if claimed > available {
            return Err(PitchError::BrokenData {
                path: self.path.to_path_buf(),
                reason: format!(
                    "the data chunk claims {claimed} bytes, but the file holds only \
                     {available} after byte {start} (a truncated file)"
                ),
            });
        } else {
            claimed
        };
        Ok((format, start, len))
    }

    /// Parses the first (up to 40) bytes of a fmt chunk.
    fn parse_fmt(&self, b: &[u8]) -> Result<Format, PitchError> {
        let u16_at = |i: usize| u16::from_le_bytes([b[i], b[i + 1]]);
        let u32_at = |i: usize| u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        let mut tag = u16_at(0);
        let channels = u16_at(2);
        let rate_hz = u32_at(4);
        let block_align = u16_at(12);
        let bits = u16_at(14);
        let mut valid_bits = bits;
        if tag == 0xFFFE {
            if b.len() < 40 {
                return Err(self.not_wav(format!(
                    "a WAVE_FORMAT_EXTENSIBLE fmt chunk of {} bytes; 40 are needed",
                    b.len()
                )));
            }
            valid_bits = u16_at(18);
            if b[26..40] != GUID_TAIL {
                return Err(self.unsupported(format!(
                    "WAVE_FORMAT_EXTENSIBLE with a non-standard sub-format GUID ({SUPPORTED})"
                )));
            }
            tag = u16_at(24);
        }
        if channels == 0 {
            return Err(self.not_wav("the header says 0 channels"));
        }
        if channels > MAX_CHANNELS {
            return Err(self.unsupported(format!(
                "{channels} channels (at most {MAX_CHANNELS} are mixed down)"
            )));
        }
        if rate_hz == 0 {
            return Err(self.not_wav("the header says the sample rate is 0 Hz"));
        }
        if !(MIN_SAMPLE_RATE_HZ..=MAX_SAMPLE_RATE_HZ).contains(&rate_hz) {
            return Err(self.unsupported(format!(
                "a sample rate of {rate_hz} Hz (supported: {MIN_SAMPLE_RATE_HZ} to \
                 {MAX_SAMPLE_RATE_HZ} Hz)"
            )));
        }
        let sample = match tag {
            1 => match bits {
                8 => Sample::U8,
                16 | 24 | 32 => Sample::Int(usize::from(bits / 8)),
                _ => {
                    return Err(self.unsupported(format!("{bits}-bit integer PCM ({SUPPORTED})")));
                }
            },
            3 => match bits {
                32 => Sample::F32,
                64 => Sample::F64,
                _ => return Err(self.unsupported(format!("{bits}-bit float ({SUPPORTED})"))),
            },
            _ => {
                let name = match tag {
                    0x0002 => "Microsoft ADPCM",
                    0x0006 => "A-law",
                    0x0007 => "mu-law",
                    0x0011 => "IMA ADPCM",
                    0x0031 => "GSM 6.10",
                    0x0050 | 0x0055 => "MPEG audio",
                    0x00FF | 0x1610 => "AAC",
                    0xF1AC => "FLAC",
                    _ => "a compressed or unknown encoding",
                };
                return Err(self.unsupported(format!(
                    "{name}, format tag 0x{tag:04X} ({SUPPORTED}); convert it to PCM WAV, \
                     e.g. `ffmpeg -i in.wav -c:a pcm_s16le out.wav`"
                )));
            }
        };
        if valid_bits > bits {
            return Err(self.not_wav(format!("{valid_bits} valid bits in {bits}-bit samples")));
        }
        let need = u32::from(channels) * sample.bytes() as u32;
        if u32::from(block_align) != need {
            return Err(self.not_wav(format!(
                "the block size is {block_align} bytes, but {channels} channel(s) of \
                 {bits}-bit samples take {need}"
            )));
        }
        Ok(Format {
            channels,
            rate_hz,
            sample,
        })
    }

    /// Decodes `frames` frames from the current position and mixes them to mono.
    fn samples(&mut self, format: Format, frames: usize) -> Result<Vec<f64>, PitchError> {
        let channels = usize::from(format.channels);
        let width = format.sample.bytes();
        let block = channels * width;
        let inv = 1.0 / channels as f64;
        let per_read = ((1 << 16) / block).max(1);
        let mut buf = vec![0u8; per_read * block];
        let mut out = Vec::with_capacity(frames);
        let mut done = 0usize;
        while done < frames {
            let n = per_read.min(frames - done);
            let bytes = &mut buf[..n * block];
            if let Err(e) = self.inner.read_exact(bytes) {
                if e.kind() == ErrorKind::UnexpectedEof {
                    return Err(PitchError::BrokenData {
                        path: self.path.to_path_buf(),
                        reason: format!(
                            "the file ends at sample frame {done} of {frames}: it became \
                             shorter while it was read (a truncated file)"
                        ),
                    });
                }
                return Err(self.io(e));
            }
            for (f, frame) in bytes.chunks_exact(block).enumerate() {
                let mut acc = 0.0;
                for (c, s) in frame.chunks_exact(width).enumerate() {
                    acc += convert(format.sample, s).ok_or_else(|| PitchError::BrokenData {
                        path: self.path.to_path_buf(),
                        reason: format!(
                            "sample {}: a non-finite float sample (NaN or infinity)",
                            (done + f) * channels + c
                        ),
                    })?;
                }
                out.push(if channels == 1 { acc } else { acc * inv });
            }
            done += n;
        }
        Ok(out)
    }
}

/// One stored sample as a value in `[-1, 1]`; `None` for a non-finite float.
fn convert(kind: Sample, s: &[u8]) -> Option<f64> {
    Some(match kind {
        Sample::U8 => (f64::from(s[0]) - 128.0) / 128.0,
        Sample::Int(2) => f64::from(i16::from_le_bytes([s[0], s[1]])) / 32_768.0,
        Sample::Int(3) => f64::from(i32::from_le_bytes([0, s[0], s[1], s[2]]) >> 8) / 8_388_608.0,
        Sample::Int(_) => f64::from(i32::from_le_bytes([s[0], s[1], s[2], s[3]])) / 2_147_483_648.0,
        Sample::F32 => {
            let v = f32::from_le_bytes([s[0], s[1], s[2], s[3]]);
            if !v.is_finite() {
                return None;
            }
            f64::from(v).clamp(-1.0, 1.0)
        }
        Sample::F64 => {
            let v = f64::from_le_bytes([s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7]]);
            if !v.is_finite() {
                return None;
            }
            v.clamp(-1.0, 1.0)
        }
    })
}

/// A chunk or file type id for a message: ASCII as is, other bytes as `\xNN`.
fn printable(id: &[u8]) -> String {
    id.iter()
        .map(|&b| {
            if b.is_ascii_graphic() || b == b' ' {
                char::from(b).to_string()
            } else {
                format!("\\x{b:02X}")
            }
        })
        .collect()
}
