//! `read_wav` allocates in proportion to the real file, never to a header's claim: measured
//! with a counting global allocator (this file holds one test, so nothing else allocates
//! meanwhile).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::TempDir;
use common::wavgen::{Enc, Rng, Spec, build};
use omokage_pitch::read_wav;

struct Counting;

static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grew(n: usize) {
    let now = CURRENT.fetch_add(n, Ordering::SeqCst) + n;
    PEAK.fetch_max(now, Ordering::SeqCst);
}

// SAFETY: every call is forwarded to the system allocator unchanged; only counted.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded with the caller's layout.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) };
        CURRENT.fetch_sub(layout.size(), Ordering::SeqCst);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: forwarded unchanged.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            CURRENT.fetch_sub(layout.size(), Ordering::SeqCst);
            grew(new_size);
        }
        p
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Peak bytes allocated above the level at the start while `f` runs.
fn peak_during<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let base = CURRENT.load(Ordering::SeqCst);
    PEAK.store(base, Ordering::SeqCst);
    let out = f();
    (out, PEAK.load(Ordering::SeqCst).saturating_sub(base))
}

fn put_u32(bytes: &mut [u8], at: usize, v: u32) {
    bytes[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

#[test]
fn memory_follows_the_file_not_the_header() {
    let dir = TempDir::new();
    let mut rng = Rng(9);
    let spec = Spec {
        enc: Enc::I16,
        extensible: false,
        channels: 1,
        rate_hz: 16_000,
        frames: 8,
        list_first: false,
        fact: false,
        trailer: false,
        streaming: None,
        rf64: false,
    };
    // The reader's own buffers (64 KiB for the file, 64 KiB for a block of samples) and the
    // error message: well under 1 MiB whatever the header says.
    const OVERHEAD: usize = 1 << 20;

    // 60 bytes claiming 4 GB of samples
    let b = build(&spec, &mut rng);
    let mut tiny = b.bytes[..b.data_at].to_vec();
    put_u32(&mut tiny, b.data_header_at + 4, 0xFFFF_FFF0);
    tiny.extend_from_slice(&[0; 16]);
    assert_eq!(tiny.len(), 60);
    let path = dir.path("claims-4-gb.wav");
    std::fs::write(&path, &tiny).unwrap();
    let (r, peak) = peak_during(|| read_wav(&path));
    let e = r.unwrap_err();
    eprintln!("60-byte file claiming 4 GB: peak {peak} bytes: {e}");
    assert!(e.to_string().contains("truncated"), "{e}");
    assert!(peak < OVERHEAD, "peak {peak} bytes");

    // the same with a streaming size: 8 samples, read in full
    put_u32(&mut tiny, b.data_header_at + 4, u32::MAX);
    let path = dir.path("streaming.wav");
    std::fs::write(&path, &tiny).unwrap();
    let (r, peak) = peak_during(|| read_wav(&path));
    assert_eq!(r.unwrap().samples.len(), 8);
    assert!(peak < OVERHEAD, "peak {peak} bytes");

    // RF64 claiming 2^60 bytes in its ds64 chunk
    let b = build(
        &Spec {
            rf64: true,
            ..spec.clone()
        },
        &mut rng,
    );
    let mut x = b.bytes.clone();
    x[28..36].copy_from_slice(&(1u64 << 60).to_le_bytes());
    let path = dir.path("rf64-claims-an-exabyte.wav");
    std::fs::write(&path, &x).unwrap();
    let (r, peak) = peak_during(|| read_wav(&path));
    assert!(r.is_err());
    assert!(peak < OVERHEAD, "peak {peak} bytes");

    // a real 10 s stereo 48 kHz file: the mono result (8 bytes a frame) plus the overhead
    let big = Spec {
        channels: 2,
        rate_hz: 48_000,
        frames: 480_000,
        ..spec
    };
    let b = build(&big, &mut rng);
    let path = dir.path("ten-seconds.wav");
    std::fs::write(&path, &b.bytes).unwrap();
    drop(b);
    let (r, peak) = peak_during(|| read_wav(&path));
    let audio = r.unwrap();
    assert_eq!(audio.samples.len(), 480_000);
    eprintln!(
        "10 s stereo 48 kHz 16-bit ({} bytes): peak {peak} bytes",
        std::fs::metadata(&path).unwrap().len()
    );
    assert!(peak <= 480_000 * 8 + OVERHEAD, "peak {peak} bytes");
}
