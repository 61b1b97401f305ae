//! Times the cache checks: the quick check done on every use (sizes and times of every file)
//! and the full check of `omokage fetch --rebuild` (SHA-256 of every file).
//!
//! `cargo run --release -p omokage-data --example check_cost -- [CACHE_DIR]`

use std::time::Instant;

use omokage_data::{Cache, Quiet, Voice};

fn main() -> Result<(), omokage_data::DataError> {
    let cache = Cache::new(std::env::args_os().nth(1).map(Into::into))?;
    // Built first if needed, so that the timings below are of checks only.
    cache.fetch_all(&Quiet)?;
    let runs = 20;
    let started = Instant::now();
    for _ in 0..runs {
        cache.dictionary(&Quiet)?;
        cache.voice(Voice::Mei, &Quiet)?;
    }
    let quick = started.elapsed().as_secs_f64() / runs as f64;
    let started = Instant::now();
    cache.repair_dictionary(&Quiet)?;
    cache.repair_voice(Voice::Mei, &Quiet)?;
    let full = started.elapsed().as_secs_f64();
    println!(
        "quick check (dictionary + Mei): {:.3} ms per use; full SHA-256 check: {:.0} ms",
        quick * 1e3,
        full * 1e3
    );
    Ok(())
}
