//! Temporary files and folders that are removed however the process ends: on error (their
//! owner's `Drop`), and on SIGINT, SIGTERM or SIGHUP (a watcher thread).

use std::collections::BTreeMap;
use std::hash::{BuildHasher, Hasher};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

/// The live temporaries of this process: id -> (path, is a folder).
static LIVE: Mutex<BTreeMap<u64, (PathBuf, bool)>> = Mutex::new(BTreeMap::new());
static NEXT_ID: AtomicU64 = AtomicU64::new(0);

/// A registered temporary. Removing it from the registry does not remove the path; the owner
/// does that (or renames it into place) and then drops the registration.
#[derive(Debug)]
pub(crate) struct Registered(u64);

impl Registered {
    /// Registers `path` (a file, or a folder when `dir`) for removal on a signal.
    pub(crate) fn new(path: &Path, dir: bool) -> Self {
        let id = NEXT_ID.fetch_add(1, Ordering::Relaxed);
        if let Ok(mut live) = LIVE.lock() {
            live.insert(id, (path.to_path_buf(), dir));
        }
        Registered(id)
    }
}

impl Drop for Registered {
    fn drop(&mut self) {
        if let Ok(mut live) = LIVE.lock() {
            live.remove(&self.0);
        }
    }
}

/// Removes every live temporary now (the signal path).
fn remove_all() {
    // A poisoned lock still holds the paths: clean up regardless.
    let live = match LIVE.lock() {
        Ok(l) => l,
        Err(p) => p.into_inner(),
    };
    for (path, dir) in live.values() {
        if *dir {
            let _ = std::fs::remove_dir_all(path);
        } else {
            let _ = std::fs::remove_file(path);
        }
    }
}

/// Installs the handlers that remove this process's temporary files and folders when it is
/// interrupted (SIGINT), terminated (SIGTERM) or loses its terminal (SIGHUP), then end it the
/// way the signal would have (exit status 128 + signal number). Call once, early in `main`;
/// later calls do nothing.
///
/// # Errors
/// When the handlers cannot be installed (the operating system's error).
pub fn remove_temporaries_on_signal() -> std::io::Result<()> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    static INSTALLED: std::sync::Once = std::sync::Once::new();
    let mut result = Ok(());
    INSTALLED.call_once(|| {
        match signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) {
            Ok(mut signals) => {
                let spawned = std::thread::Builder::new()
                    .name("omokage-signals".into())
                    .spawn(move || {
                        if let Some(sig) = signals.forever().next() {
                            remove_all();
                            // Leave the way the signal would have.
                            let _ = signal_hook::low_level::emulate_default_handler(sig);
                            std::process::exit(128 + sig);
                        }
                    });
                if let Err(e) = spawned {
                    result = Err(e);
                }
            }
            Err(e) => result = Err(e),
        }
    });
    result
}

/// A fresh, unguessable hidden name beside `target`: `.<name>.<16 hex digits>.tmp`.
pub(crate) fn temp_name(target: &Path) -> PathBuf {
    // RandomState is seeded from the operating system's random source once per thread and
    // stepped per call; mixed with the time and a counter it is not predictable from outside.
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u128(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0),
    );
    h.write_u64(NEXT_ID.fetch_add(1, Ordering::Relaxed));
    h.write_u32(std::process::id());
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    // Keep the whole name within the usual 255-byte limit.
    let short: String = name.chars().take(180).collect();
    target.with_file_name(format!(".{short}.{:016x}.tmp", h.finish()))
}
