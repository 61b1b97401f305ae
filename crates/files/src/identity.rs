//! Inputs and outputs compared by file identity (device and inode), not by spelling, so
//! `rec.wav`, `./rec.wav` and a link to it are one file.

use std::ffi::OsString;
use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::{Path, PathBuf};

use crate::error::{FilesError, Result};
use crate::output::parent_of;

/// What a path will be once written: an existing file's identity, or a name in a folder.
#[derive(Debug, PartialEq, Eq)]
enum Key {
    /// An existing file: (device, inode).
    File(u64, u64),
    /// A file still to be made: the folder's (device, inode) and the name in it.
    New(u64, u64, OsString),
}

/// The identity of `path`; `None` for character devices and FIFOs (writing the same device
/// twice destroys nothing) and for paths that cannot be resolved at all.
fn key(path: &Path) -> Option<Key> {
    match std::fs::metadata(path) {
        Ok(m) => {
            let ft = m.file_type();
            if ft.is_char_device() || ft.is_fifo() {
                None
            } else {
                Some(Key::File(m.dev(), m.ino()))
            }
        }
        Err(_) => {
            // A dangling link writes where it points; resolve one level for the name.
            let path: PathBuf = match std::fs::read_link(path) {
                Ok(t) if t.is_absolute() => t,
                Ok(t) => parent_of(path).join(t),
                Err(_) => path.to_path_buf(),
            };
            let dir = std::fs::metadata(parent_of(&path)).ok()?;
            Some(Key::New(
                dir.dev(),
                dir.ino(),
                path.file_name()?.to_os_string(),
            ))
        }
    }
}

/// Refuses outputs that would overwrite one of the inputs, or each other. Call it before any
/// work, with every file the command reads and every file it writes.
///
/// # Errors
/// [`FilesError::SameFile`] naming the output and the input (or earlier output) it coincides
/// with.
pub fn check_distinct(inputs: &[&Path], outputs: &[&Path]) -> Result<()> {
    let ins: Vec<(Key, &Path)> = inputs.iter().filter_map(|p| Some((key(p)?, *p))).collect();
    let mut outs: Vec<(Key, &Path)> = Vec::new();
    for &out in outputs {
        let Some(k) = key(out) else { continue };
        if let Some((_, other)) = ins.iter().chain(outs.iter()).find(|(ik, _)| *ik == k) {
            return Err(FilesError::SameFile {
                output: out.to_path_buf(),
                other: other.to_path_buf(),
            });
        }
        outs.push((k, out));
    }
    Ok(())
}
