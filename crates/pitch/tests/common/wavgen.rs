//! A seeded generator of WAV files built byte by byte (every encoding, extensible or not,
//! any rate and channel count, extra chunks), with the mono samples `read_wav` must return
//! and the byte offsets of every region, so tests can cut or corrupt them precisely.

#![allow(dead_code)]

/// xorshift64*: a small deterministic generator, so every run builds the same files.
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn pick<T: Copy>(&mut self, items: &[T]) -> T {
        items[self.below(items.len() as u64) as usize]
    }

    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
}

/// Sample encodings a WAV file may hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Enc {
    U8,
    I16,
    I24,
    I32,
    F32,
    F64,
}

pub const ALL_ENCS: [Enc; 6] = [Enc::U8, Enc::I16, Enc::I24, Enc::I32, Enc::F32, Enc::F64];

impl Enc {
    pub fn bytes(self) -> usize {
        match self {
            Enc::U8 => 1,
            Enc::I16 => 2,
            Enc::I24 => 3,
            Enc::I32 | Enc::F32 => 4,
            Enc::F64 => 8,
        }
    }

    pub fn tag(self) -> u16 {
        match self {
            Enc::F32 | Enc::F64 => 3,
            _ => 1,
        }
    }
}

/// Sample rates tried, in Hz (the ordinary ones, the extremes accepted, an odd one).
pub const RATES: [u32; 15] = [
    4_000, 8_000, 11_025, 12_345, 16_000, 22_050, 24_000, 32_000, 44_100, 48_000, 88_200, 96_000,
    176_400, 192_000, 384_000,
];

/// What to build.
#[derive(Clone, Debug)]
pub struct Spec {
    pub enc: Enc,
    pub extensible: bool,
    pub channels: u16,
    pub rate_hz: u32,
    pub frames: usize,
    /// An odd-sized LIST chunk (with its pad byte) before the fmt chunk.
    pub list_first: bool,
    /// A fact chunk between fmt and data.
    pub fact: bool,
    /// A chunk after the data chunk.
    pub trailer: bool,
    /// `Some(0)` or `Some(0xFFFF_FFFF)`: the data size a streaming writer leaves.
    pub streaming: Option<u32>,
    /// Write an RF64 file (ds64 chunk, 0xFFFFFFFF sizes) instead of RIFF.
    pub rf64: bool,
}

impl Spec {
    pub fn random(rng: &mut Rng) -> Spec {
        let enc = rng.pick(&ALL_ENCS);
        let channels = if rng.chance(0.05) {
            rng.pick(&[16u16, 64, 256])
        } else {
            1 + rng.below(8) as u16
        };
        Spec {
            enc,
            extensible: rng.chance(0.4),
            channels,
            rate_hz: rng.pick(&RATES),
            frames: 1 + rng.below(if channels > 8 { 20 } else { 400 }) as usize,
            list_first: rng.chance(0.4),
            fact: rng.chance(0.3),
            trailer: rng.chance(0.3),
            streaming: None,
            rf64: false,
        }
    }
}

/// A built file, the samples `read_wav` must return, and where each part lies.
#[derive(Clone, Debug)]
pub struct Built {
    pub bytes: Vec<u8>,
    pub expected: Vec<f64>,
    /// Offset of the fmt chunk header.
    pub fmt_at: usize,
    /// Offset of the LIST chunk header before fmt, if any.
    pub list_at: Option<usize>,
    /// Offset of the data chunk header.
    pub data_header_at: usize,
    /// Offset of the first sample byte.
    pub data_at: usize,
    /// One past the last sample byte.
    pub data_end: usize,
}

fn chunk(out: &mut Vec<u8>, id: &[u8; 4], body: &[u8]) {
    out.extend_from_slice(id);
    out.extend_from_slice(&(body.len() as u32).to_le_bytes());
    out.extend_from_slice(body);
    if body.len() % 2 == 1 {
        out.push(0);
    }
}

/// The fmt chunk body for `spec`.
pub fn fmt_body(spec: &Spec) -> Vec<u8> {
    let bits = (spec.enc.bytes() * 8) as u16;
    let block = spec.channels as u32 * spec.enc.bytes() as u32;
    let mut f = Vec::new();
    f.extend_from_slice(
        &(if spec.extensible {
            0xFFFE
        } else {
            spec.enc.tag()
        })
        .to_le_bytes(),
    );
    f.extend_from_slice(&spec.channels.to_le_bytes());
    f.extend_from_slice(&spec.rate_hz.to_le_bytes());
    f.extend_from_slice(&(spec.rate_hz.wrapping_mul(block)).to_le_bytes());
    f.extend_from_slice(&(block as u16).to_le_bytes());
    f.extend_from_slice(&bits.to_le_bytes());
    if spec.extensible {
        f.extend_from_slice(&22u16.to_le_bytes());
        let valid = if spec.enc == Enc::I24 { 20u16 } else { bits };
        f.extend_from_slice(&valid.to_le_bytes());
        f.extend_from_slice(&0u32.to_le_bytes()); // channel mask
        f.extend_from_slice(&spec.enc.tag().to_le_bytes());
        f.extend_from_slice(&[
            0x00, 0x00, 0x00, 0x00, 0x10, 0x00, 0x80, 0x00, 0x00, 0xAA, 0x00, 0x38, 0x9B, 0x71,
        ]);
    } else if spec.enc.tag() == 3 {
        f.extend_from_slice(&0u16.to_le_bytes()); // cbSize
    }
    f
}

/// Random samples for `spec`: their bytes and the mono mix `read_wav` computes.
fn samples(spec: &Spec, rng: &mut Rng) -> (Vec<u8>, Vec<f64>) {
    let ch = usize::from(spec.channels);
    let mut bytes = Vec::with_capacity(spec.frames * ch * spec.enc.bytes());
    let mut mono = Vec::with_capacity(spec.frames);
    for _ in 0..spec.frames {
        let mut acc = 0.0;
        for _ in 0..ch {
            let v = match spec.enc {
                Enc::U8 => {
                    let b = rng.below(256) as u8;
                    bytes.push(b);
                    (f64::from(b) - 128.0) / 128.0
                }
                Enc::I16 => {
                    let q = rng.next() as i16;
                    bytes.extend_from_slice(&q.to_le_bytes());
                    f64::from(q) / 32_768.0
                }
                Enc::I24 => {
                    let q = (rng.next() as i32) >> 8;
                    bytes.extend_from_slice(&q.to_le_bytes()[..3]);
                    f64::from(q) / 8_388_608.0
                }
                Enc::I32 => {
                    let q = rng.next() as i32;
                    bytes.extend_from_slice(&q.to_le_bytes());
                    f64::from(q) / 2_147_483_648.0
                }
                Enc::F32 => {
                    let v = ((rng.unit() * 2.0 - 1.0) * 1.2) as f32;
                    bytes.extend_from_slice(&v.to_le_bytes());
                    f64::from(v).clamp(-1.0, 1.0)
                }
                Enc::F64 => {
                    let v = (rng.unit() * 2.0 - 1.0) * 1.2;
                    bytes.extend_from_slice(&v.to_le_bytes());
                    v.clamp(-1.0, 1.0)
                }
            };
            acc += v;
        }
        mono.push(if ch == 1 {
            acc
        } else {
            acc * (1.0 / ch as f64)
        });
    }
    (bytes, mono)
}

/// Builds the file described by `spec` with random samples.
pub fn build(spec: &Spec, rng: &mut Rng) -> Built {
    let (data, expected) = samples(spec, rng);
    let mut out = Vec::new();
    out.extend_from_slice(if spec.rf64 { b"RF64" } else { b"RIFF" });
    out.extend_from_slice(&[0; 4]); // filled in below
    out.extend_from_slice(b"WAVE");
    if spec.rf64 {
        let mut ds64 = Vec::new();
        ds64.extend_from_slice(&0u64.to_le_bytes()); // RIFF size, filled in below
        ds64.extend_from_slice(&(data.len() as u64).to_le_bytes());
        ds64.extend_from_slice(&(spec.frames as u64).to_le_bytes());
        ds64.extend_from_slice(&0u32.to_le_bytes()); // no table
        chunk(&mut out, b"ds64", &ds64);
    }
    let mut list_at = None;
    if spec.list_first {
        list_at = Some(out.len());
        let n = 1 + 2 * rng.below(20) as usize; // odd
        let body: Vec<u8> = (0..n).map(|_| rng.below(256) as u8).collect();
        chunk(&mut out, b"LIST", &body);
    }
    let fmt_at = out.len();
    chunk(&mut out, b"fmt ", &fmt_body(spec));
    if spec.fact {
        chunk(&mut out, b"fact", &(spec.frames as u32).to_le_bytes());
    }
    let data_header_at = out.len();
    out.extend_from_slice(b"data");
    let size = match (spec.rf64, spec.streaming) {
        (true, _) => u32::MAX,
        (false, Some(s)) => s,
        (false, None) => data.len() as u32,
    };
    out.extend_from_slice(&size.to_le_bytes());
    let data_at = out.len();
    out.extend_from_slice(&data);
    let data_end = out.len();
    if spec.streaming.is_none() {
        if data.len() % 2 == 1 {
            out.push(0);
        }
        if spec.trailer {
            chunk(&mut out, b"LIST", b"INFOISFT\x05\0\0\0test\0\0");
        }
    }
    let riff = if spec.rf64 {
        u32::MAX
    } else {
        (out.len() - 8) as u32
    };
    out[4..8].copy_from_slice(&riff.to_le_bytes());
    if spec.rf64 {
        let at = 12 + 8;
        let riff64 = (out.len() - 8) as u64;
        out[at..at + 8].copy_from_slice(&riff64.to_le_bytes());
    }
    Built {
        bytes: out,
        expected,
        fmt_at,
        list_at,
        data_header_at,
        data_at,
        data_end,
    }
}
