//! Fetches and builds everything into a cache, with progress on stderr.
//!
//! `cargo run -p omokage-data --example fetch -- [CACHE_DIR]`

use omokage_data::{Cache, StderrProgress};

fn main() -> std::process::ExitCode {
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), omokage_data::DataError> {
    let cache = Cache::new(std::env::args_os().nth(1).map(Into::into))?;
    eprintln!("cache: {}", cache.root().display());
    let fetched = cache.fetch_all(&StderrProgress::new())?;
    println!("dictionary: {}", fetched.dictionary.display());
    for (voice, path) in &fetched.voices {
        println!("voice {voice}: {}", path.display());
    }
    Ok(())
}
