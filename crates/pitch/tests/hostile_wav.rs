//! A seeded suite of hostile WAV inputs for `read_wav`: every encoding, rate and channel
//! count, truncation in every region, random header mutations, lying sizes, unsupported
//! containers and special files. Every case runs on its own thread with a deadline, so a
//! panic or a hang is counted, not fatal; the suite asserts 0 panics, 0 hangs, exact samples
//! for every valid file and a refusal naming the file and the problem for every bad one.

mod common;

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use common::TempDir;
use common::wavgen::{ALL_ENCS, Built, Enc, RATES, Rng, Spec, build};
use omokage_pitch::{Audio, PitchError, read_wav};

/// How long one read may take before it counts as a hang (debug build, 2 busy cores).
const DEADLINE: Duration = Duration::from_secs(20);

/// What a case must give.
#[derive(Debug, Clone)]
enum Expect {
    /// Exactly these samples at this rate.
    Samples(u32, Vec<f64>),
    /// A refusal; the string must appear in the message.
    Refused(&'static str),
    /// Either, but a success must be plausible (finite, in [-1, 1], bounded by the file).
    Either,
}

#[derive(Default)]
struct Tally {
    cases: usize,
    ok: usize,
    refused: usize,
    failures: Vec<String>,
}

impl Tally {
    fn fail(&mut self, path: &Path, what: String) {
        self.failures.push(format!("{}: {what}", path.display()));
    }
}

/// Reads `path` on a worker thread: `None` for a panic, `Err` for a hang.
fn read_guarded(path: &Path) -> Result<Option<Result<Audio, PitchError>>, ()> {
    let (tx, rx) = mpsc::channel();
    let p = path.to_path_buf();
    std::thread::spawn(move || {
        let r = std::panic::catch_unwind(|| read_wav(&p));
        let _ = tx.send(r.ok());
    });
    rx.recv_timeout(DEADLINE).map_err(|_| ())
}

fn check(tally: &mut Tally, path: &Path, file_len: u64, expect: Expect) {
    tally.cases += 1;
    let start = Instant::now();
    let result = match read_guarded(path) {
        Err(()) => return tally.fail(path, format!("no answer within {DEADLINE:?} (a hang)")),
        Ok(None) => return tally.fail(path, "read_wav panicked".into()),
        Ok(Some(r)) => r,
    };
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    match (&result, &expect) {
        (Ok(audio), Expect::Samples(rate, samples)) => {
            tally.ok += 1;
            if audio.sample_rate_hz != *rate {
                tally.fail(
                    path,
                    format!("rate {} instead of {rate}", audio.sample_rate_hz),
                );
            } else if audio.samples.len() != samples.len() {
                tally.fail(
                    path,
                    format!(
                        "{} samples instead of {}",
                        audio.samples.len(),
                        samples.len()
                    ),
                );
            } else if let Some(i) =
                (0..samples.len()).find(|&i| (audio.samples[i] - samples[i]).abs() > 1e-12)
            {
                tally.fail(
                    path,
                    format!(
                        "sample {i} is {} instead of {}",
                        audio.samples[i], samples[i]
                    ),
                );
            }
        }
        (Ok(audio), Expect::Either) => {
            tally.ok += 1;
            if audio.samples.len() as u64 > file_len {
                tally.fail(
                    path,
                    format!("{} samples from {file_len} bytes", audio.samples.len()),
                );
            }
            if audio
                .samples
                .iter()
                .any(|s| !s.is_finite() || s.abs() > 1.0)
            {
                tally.fail(path, "a sample outside [-1, 1]".into());
            }
            if !(4_000..=384_000).contains(&audio.sample_rate_hz) {
                tally.fail(path, format!("accepted rate {}", audio.sample_rate_hz));
            }
        }
        (Ok(_), Expect::Refused(why)) => {
            tally.ok += 1;
            tally.fail(path, format!("accepted, but should be refused ({why})"));
        }
        (Err(e), _) => {
            tally.refused += 1;
            let msg = e.to_string();
            let shown = path.display().to_string();
            if !msg.contains(&name) {
                tally.fail(path, format!("the message does not name the file: {msg}"));
            } else if msg.len() < shown.len() + 10 {
                tally.fail(
                    path,
                    format!("the message does not say what is wrong: {msg}"),
                );
            }
            match &expect {
                Expect::Samples(..) => tally.fail(path, format!("refused a valid file: {msg}")),
                Expect::Refused(why) if !msg.contains(why) => {
                    tally.fail(path, format!("message lacks {why:?}: {msg}"))
                }
                _ => {}
            }
        }
    }
    if start.elapsed() > Duration::from_secs(5) {
        tally.fail(path, format!("took {:?}", start.elapsed()));
    }
}

fn write(dir: &TempDir, name: String, bytes: &[u8]) -> (PathBuf, u64) {
    let path = dir.path(&name);
    std::fs::write(&path, bytes).unwrap();
    (path, bytes.len() as u64)
}

fn put_u32(bytes: &mut [u8], at: usize, v: u32) {
    bytes[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

/// Valid files over every encoding x layout, then random specs: read exactly.
fn valid_files(dir: &TempDir, rng: &mut Rng, tally: &mut Tally) {
    let mut n = 0;
    for enc in ALL_ENCS {
        for extensible in [false, true] {
            for channels in [1u16, 2, 3, 6] {
                let spec = Spec {
                    enc,
                    extensible,
                    channels,
                    rate_hz: rng.pick(&RATES),
                    frames: 1 + rng.below(200) as usize,
                    list_first: rng.chance(0.5),
                    fact: rng.chance(0.5),
                    trailer: rng.chance(0.5),
                    streaming: None,
                    rf64: false,
                };
                let b = build(&spec, rng);
                let (p, len) = write(dir, format!("valid-{n:03}.wav"), &b.bytes);
                check(tally, &p, len, Expect::Samples(spec.rate_hz, b.expected));
                n += 1;
            }
        }
    }
    for _ in 0..100 {
        let mut spec = Spec::random(rng);
        if rng.chance(0.15) {
            spec.streaming = Some(rng.pick(&[0, u32::MAX]));
        }
        if rng.chance(0.1) {
            spec.rf64 = true;
        }
        let b = build(&spec, rng);
        let (p, len) = write(dir, format!("valid-{n:03}.wav"), &b.bytes);
        check(tally, &p, len, Expect::Samples(spec.rate_hz, b.expected));
        n += 1;
    }
}

/// Cuts valid files at random points of every region; each cut must be refused with the
/// right kind of message.
fn truncations(dir: &TempDir, rng: &mut Rng, tally: &mut Tally) {
    let mut n = 0;
    for _ in 0..30 {
        let mut spec = Spec::random(rng);
        spec.list_first = true;
        spec.trailer = false;
        let b: Built = build(&spec, rng);
        let list_at = b.list_at.unwrap();
        let regions: [(usize, usize, &'static str); 5] = [
            (0, 12, "not a WAV file"),
            (list_at, b.fmt_at, "WAV"),
            (b.fmt_at, b.data_header_at, "WAV"),
            (b.data_header_at, b.data_at, "no data chunk"),
            (b.data_at, b.data_end, "truncated"),
        ];
        for (from, to, says) in regions {
            let cut = from + rng.below((to - from) as u64) as usize;
            let (p, len) = write(dir, format!("cut-{n:03}-at-{cut}.wav"), &b.bytes[..cut]);
            let expect = if cut == b.data_at && b.data_at == b.data_end {
                Expect::Either
            } else {
                Expect::Refused(says)
            };
            check(tally, &p, len, expect);
            n += 1;
        }
    }
}

/// Flips random bytes of the header, or writes random or extreme values into its fields.
fn mutations(dir: &TempDir, rng: &mut Rng, tally: &mut Tally) {
    for n in 0..160 {
        let spec = Spec::random(rng);
        let mut b = build(&spec, rng).bytes;
        let header = (b.len()).min(120);
        for _ in 0..1 + rng.below(4) {
            let at = rng.below(header as u64) as usize;
            if rng.chance(0.5) && at + 4 <= b.len() {
                let random = rng.next() as u32;
                let v = rng.pick(&[
                    0,
                    1,
                    0x7FFF_FFFF,
                    0xFFFF_FFFE,
                    u32::MAX,
                    random,
                    0x8000_0000,
                ]);
                put_u32(&mut b, at, v);
            } else {
                b[at] ^= 1 << rng.below(8);
            }
        }
        let (p, len) = write(dir, format!("mutated-{n:03}.wav"), &b);
        check(tally, &p, len, Expect::Either);
    }
}

/// Size fields that lie, and the formats and values that must be refused by name.
fn lies_and_refusals(dir: &TempDir, rng: &mut Rng, tally: &mut Tally) {
    let base = |rng: &mut Rng, enc: Enc| {
        let spec = Spec {
            enc,
            extensible: false,
            channels: 2,
            rate_hz: 16_000,
            frames: 50,
            list_first: false,
            fact: false,
            trailer: false,
            streaming: None,
            rf64: false,
        };
        (build(&spec, rng), spec)
    };
    let mut n = 0;
    let mut case = |tally: &mut Tally, bytes: &[u8], expect: Expect| {
        let (p, len) = write(dir, format!("lie-{n:03}.wav"), bytes);
        check(tally, &p, len, expect);
        n += 1;
    };
    for enc in ALL_ENCS {
        let (b, spec) = base(rng, enc);
        let frames = b.expected.clone();
        let exact = Expect::Samples(spec.rate_hz, frames.clone());
        // data sizes bigger than the file: refused as truncated, never allocated
        for claim in [
            0xFFFF_FFFE,
            0x7FFF_FFFF,
            0x8000_0000,
            (b.data_end - b.data_at + 1) as u32,
            (b.data_end - b.data_at) as u32 * 1000,
        ] {
            let mut x = b.bytes.clone();
            put_u32(&mut x, b.data_header_at + 4, claim);
            case(tally, &x, Expect::Refused("truncated"));
        }
        // streaming sizes: up to the end of the file
        for claim in [0, u32::MAX] {
            let mut x = b.bytes.clone();
            put_u32(&mut x, b.data_header_at + 4, claim);
            case(tally, &x, exact.clone());
        }
        // a smaller data size: only that much is read
        let mut x = b.bytes.clone();
        let block = 2 * enc.bytes();
        put_u32(&mut x, b.data_header_at + 4, (10 * block) as u32);
        case(tally, &x, Expect::Samples(16_000, frames[..10].to_vec()));
        // a data size that is not a whole number of frames: the partial frame is dropped
        let mut x = b.bytes.clone();
        put_u32(&mut x, b.data_header_at + 4, (10 * block + 1) as u32);
        case(tally, &x, Expect::Samples(16_000, frames[..10].to_vec()));
        // RIFF sizes that lie are ignored
        for riff in [0, 4, u32::MAX, 0x7FFF_FFFF] {
            let mut x = b.bytes.clone();
            put_u32(&mut x, 4, riff);
            case(tally, &x, exact.clone());
        }
        // a fmt size past the end of the file
        let mut x = b.bytes.clone();
        put_u32(&mut x, b.fmt_at + 4, 0xFFFF_FFF0);
        case(tally, &x, Expect::Refused("past the end of the file"));
        // a fmt chunk too short
        let mut x = b.bytes.clone();
        put_u32(&mut x, b.fmt_at + 4, 8);
        case(tally, &x, Expect::Refused("fmt chunk is 8 bytes"));
        // a wrong block size
        let mut x = b.bytes.clone();
        x[b.fmt_at + 8 + 12] ^= 0x40;
        case(tally, &x, Expect::Refused("block size"));
        // header only: an empty data chunk, and one whose samples were cut off
        let mut x = b.bytes[..b.data_at].to_vec();
        put_u32(&mut x, b.data_header_at + 4, 0);
        case(tally, &x, Expect::Refused("zero samples"));
        case(tally, &b.bytes[..b.data_at], Expect::Refused("truncated"));
        // no data chunk at all
        case(
            tally,
            &b.bytes[..b.data_header_at],
            Expect::Refused("no data chunk"),
        );
        // absurd rates and channel counts
        for rate in [0u32, 1, 3_999, 384_001, 10_000_000, u32::MAX] {
            let mut x = b.bytes.clone();
            put_u32(&mut x, b.fmt_at + 8 + 4, rate);
            case(tally, &x, Expect::Refused("sample rate"));
        }
        for ch in [0u16, 257, u16::MAX] {
            let mut x = b.bytes.clone();
            x[b.fmt_at + 10..b.fmt_at + 12].copy_from_slice(&ch.to_le_bytes());
            case(tally, &x, Expect::Refused("channel"));
        }
    }
    // non-finite float samples, at a known sample index
    for (enc, value) in [
        (Enc::F32, f64::NAN),
        (Enc::F32, f64::INFINITY),
        (Enc::F64, f64::NEG_INFINITY),
        (Enc::F64, f64::NAN),
    ] {
        let (b, _) = base(rng, enc);
        let mut x = b.bytes.clone();
        let at = b.data_at + 7 * enc.bytes();
        if enc == Enc::F32 {
            x[at..at + 4].copy_from_slice(&(value as f32).to_le_bytes());
        } else {
            x[at..at + 8].copy_from_slice(&value.to_le_bytes());
        }
        case(tally, &x, Expect::Refused("sample 7: a non-finite"));
    }
    // encodings that are not decoded, each named
    for (tag, bits, says) in [
        (2u16, 4u16, "ADPCM"),
        (6, 8, "A-law"),
        (7, 8, "mu-law"),
        (0x11, 4, "IMA ADPCM"),
        (0x55, 0, "MPEG"),
        (1, 12, "12-bit integer"),
        (1, 64, "64-bit integer"),
        (3, 16, "16-bit float"),
        (0x1234, 16, "unknown encoding"),
    ] {
        let (b, _) = base(rng, Enc::I16);
        let mut x = b.bytes.clone();
        x[b.fmt_at + 8..b.fmt_at + 10].copy_from_slice(&tag.to_le_bytes());
        x[b.fmt_at + 22..b.fmt_at + 24].copy_from_slice(&bits.to_le_bytes());
        case(tally, &x, Expect::Refused(says));
    }
    // an extensible file with a foreign sub-format GUID
    let spec = Spec {
        enc: Enc::I16,
        extensible: true,
        channels: 1,
        rate_hz: 8_000,
        frames: 10,
        list_first: false,
        fact: false,
        trailer: false,
        streaming: None,
        rf64: false,
    };
    let b = build(&spec, rng);
    let mut x = b.bytes.clone();
    x[b.fmt_at + 8 + 30] ^= 0xFF;
    case(tally, &x, Expect::Refused("sub-format GUID"));
    // containers that are not RIFF/WAVE
    let (b, _) = base(rng, Enc::I16);
    let mut x = b.bytes.clone();
    x[0..4].copy_from_slice(b"RIFX");
    case(tally, &x, Expect::Refused("big-endian RIFX"));
    let mut w64 = vec![
        0x72, 0x69, 0x66, 0x66, 0x2E, 0x91, 0xCF, 0x11, 0xA5, 0xD6, 0x28, 0xDB, 0x04, 0xC1, 0x00,
        0x00,
    ];
    w64.extend_from_slice(&[0; 64]);
    case(tally, &w64, Expect::Refused("Wave64"));
    case(tally, b"FORM\0\0\0\x20AIFFCOMM", Expect::Refused("AIFF"));
    case(
        tally,
        b"RIFF\x10\0\0\0AVI LIST\0\0\0\0",
        Expect::Refused("not WAVE"),
    );
    case(tally, b"", Expect::Refused("empty"));
    case(tally, b"RIFF", Expect::Refused("RIFF header"));
    case(tally, &[0u8; 4096], Expect::Refused("not a WAV file"));
    // 60 bytes claiming 4 GB of samples, and an RF64 ds64 claiming 2^60 bytes
    let mut tiny = b.bytes[..b.data_at].to_vec();
    put_u32(&mut tiny, b.data_header_at + 4, 0xFFFF_FFF0);
    tiny.extend_from_slice(&[0; 16]);
    case(tally, &tiny, Expect::Refused("truncated"));
    let spec = Spec { rf64: true, ..spec };
    let b = build(&spec, rng);
    let mut x = b.bytes.clone();
    x[12 + 8 + 8..12 + 8 + 16].copy_from_slice(&(1u64 << 60).to_le_bytes());
    case(tally, &x, Expect::Refused("truncated"));
    // thousands of empty chunks before the data
    let mut many = b"RIFF\0\0\0\0WAVE".to_vec();
    for _ in 0..20_000 {
        many.extend_from_slice(b"junk\0\0\0\0");
    }
    case(tally, &many, Expect::Refused("chunks"));
}

/// Things that are not regular files, and links.
fn special_files(dir: &TempDir, rng: &mut Rng, tally: &mut Tally) {
    let folder = dir.path("folder.wav");
    std::fs::create_dir(&folder).unwrap();
    check(tally, &folder, 0, Expect::Refused("folder"));
    for dev in ["/dev/zero", "/dev/null", "/dev/urandom"] {
        check(
            tally,
            Path::new(dev),
            0,
            Expect::Refused("character device"),
        );
    }
    let fifo = dir.path("fifo.wav");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success());
    assert!(made, "mkfifo is needed for this test");
    check(tally, &fifo, 0, Expect::Refused("FIFO"));
    // a FIFO with a writer waiting on it is refused too, not read; the writer's open
    // returns once the reader opened it (the thread is not joined, so it cannot hang us)
    let writer_path = fifo.clone();
    std::thread::spawn(move || {
        use std::io::Write;
        if let Ok(mut f) = std::fs::OpenOptions::new().write(true).open(&writer_path) {
            let _ = f.write_all(b"RIFF\0\0\0\0WAVE");
        }
    });
    std::thread::sleep(Duration::from_millis(100));
    check(tally, &fifo, 0, Expect::Refused("FIFO"));
    let spec = Spec::random(rng);
    let b = build(&spec, rng);
    let (target, len) = write(dir, "linked-target.wav".into(), &b.bytes);
    let link = dir.path("link.wav");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    check(tally, &link, len, Expect::Samples(spec.rate_hz, b.expected));
    let dangling = dir.path("dangling.wav");
    std::os::unix::fs::symlink(dir.path("nothing-here.wav"), &dangling).unwrap();
    check(tally, &dangling, 0, Expect::Refused("no such file"));
    check(
        tally,
        &dir.path("missing.wav"),
        0,
        Expect::Refused("no such file"),
    );
}

#[test]
fn hostile_wav_suite_never_panics_hangs_or_misreads() {
    let dir = TempDir::new();
    let mut rng = Rng(0x6f6d_6f6b_6167_6509);
    let mut tally = Tally::default();
    valid_files(&dir, &mut rng, &mut tally);
    truncations(&dir, &mut rng, &mut tally);
    mutations(&dir, &mut rng, &mut tally);
    lies_and_refusals(&dir, &mut rng, &mut tally);
    special_files(&dir, &mut rng, &mut tally);
    eprintln!(
        "hostile WAV suite: {} cases, {} read, {} refused, {} failures",
        tally.cases,
        tally.ok,
        tally.refused,
        tally.failures.len()
    );
    assert!(tally.cases >= 500, "only {} cases", tally.cases);
    assert!(
        tally.failures.is_empty(),
        "{} failures:\n{}",
        tally.failures.len(),
        tally.failures.join("\n")
    );
}
