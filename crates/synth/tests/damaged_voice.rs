//! Loading damaged voice files never panics: truncations at every section and at seeded
//! random points, seeded byte corruptions, and special files all end in an error (or, for
//! corruption inside the model numbers that no structure check can see, a loaded voice).

use std::path::Path;

use omokage_data::{Cache, Quiet, Voice as VoiceId};
use omokage_synth::{SynthError, Voice};

fn mei_bytes() -> Vec<u8> {
    let cache = Cache::new(None).unwrap();
    std::fs::read(cache.voice(VoiceId::Mei, &Quiet).unwrap()).unwrap()
}

/// A small seeded generator (xorshift64*), so that failures can be replayed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Loads `bytes` as a voice file; panics (failing the test) only if `Voice::load` unwinds.
fn load(dir: &Path, bytes: &[u8]) -> Result<Voice, SynthError> {
    let path = dir.join("v.htsvoice");
    std::fs::write(&path, bytes).unwrap();
    Voice::load(&path)
}

fn message(r: Result<Voice, SynthError>) -> String {
    match r {
        Ok(_) => "loaded".into(),
        Err(e) => e.to_string(),
    }
}

#[test]
fn truncated_voices_are_errors_naming_the_problem() {
    let bytes = mei_bytes();
    let dir = tempfile::tempdir().unwrap();
    let data = bytes
        .windows(8)
        .position(|w| w == b"\n[DATA]\n")
        .expect("[DATA]");
    let mut cuts = vec![0, 1, 9, 100, data, data + 1, data + 8, data + 9];
    cuts.extend([bytes.len() / 2, bytes.len() - 1000, bytes.len() - 1]);
    let mut rng = Rng(0x5eed_0001);
    cuts.extend((0..40).map(|_| rng.below(bytes.len())));
    let mut caught_by_check = 0;
    for &cut in &cuts {
        let msg = message(load(dir.path(), &bytes[..cut]));
        assert!(msg != "loaded", "cut at {cut} loaded");
        assert!(msg.contains("v.htsvoice"), "{msg}");
        caught_by_check += usize::from(!msg.contains("parser failed"));
    }
    // The structure check, not the panic guard, finds every truncation.
    assert_eq!(caught_by_check, cuts.len());
    let msg = message(load(dir.path(), &bytes[..bytes.len() - 1000]));
    assert!(
        msg.contains("lies outside the") && msg.contains("truncated"),
        "{msg}"
    );
    // The whole file still loads.
    assert!(load(dir.path(), &bytes).is_ok());
}

#[test]
fn corrupted_voices_never_panic() {
    let bytes = mei_bytes();
    let dir = tempfile::tempdir().unwrap();
    let data = bytes.windows(8).position(|w| w == b"\n[DATA]\n").unwrap();
    let mut rng = Rng(0x5eed_0002);
    let (mut errors, mut loaded) = (0, 0);
    for round in 0..60 {
        let mut b = bytes.clone();
        // Half the rounds hit the text header, half anywhere (trees, windows, numbers).
        let span = if round % 2 == 0 { data + 8 } else { b.len() };
        for _ in 0..1 + rng.below(8) {
            let at = rng.below(span);
            b[at] = match rng.below(3) {
                0 => b'\n',
                1 => rng.below(256) as u8,
                _ => b"0123456789-,:[]"[rng.below(15)],
            };
        }
        match load(dir.path(), &b) {
            Ok(_) => loaded += 1,
            Err(e) => {
                assert!(matches!(
                    e,
                    SynthError::Voice { .. } | SynthError::VoiceOption(_)
                ));
                errors += 1;
            }
        }
    }
    eprintln!("corrupted voices: {errors} refused, {loaded} loaded (0 panics)");
    assert!(errors > 10, "{errors} refused");
}

#[test]
fn special_and_foreign_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("fifo.htsvoice");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success());
    assert!(made || std::env::var_os("CI").is_none(), "mkfifo failed");
    let mut special = vec![Path::new("/dev/zero"), dir.path()];
    if made {
        special.push(&fifo);
    }
    for path in special {
        let msg = message(Voice::load(path));
        assert!(msg.contains("not a regular file"), "{msg}");
        assert!(msg.contains(&path.display().to_string()), "{msg}");
    }
    let msg = message(load(dir.path(), b"RIFF\0\0\0\0WAVEfmt "));
    assert!(msg.contains("does not start with [GLOBAL]"), "{msg}");
    let msg = message(load(
        dir.path(),
        b"[GLOBAL]\nSAMPLING_FREQUENCY:0\n[STREAM]\n[POSITION]\n[DATA]\n",
    ));
    assert!(msg.contains("SAMPLING_FREQUENCY:0"), "{msg}");
}
