//! Inputs read with a bound: regular files only (a FIFO or a device never blocks or floods
//! the process), at most a size limit per kind of input, and a file that changes size while
//! it is read is reported as truncated.

use std::fs::File;
use std::io::Read;
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::Path;

use crate::error::{FilesError, Result};

/// The largest size each kind of input is read up to, in bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limit {
    /// At most this many bytes.
    pub bytes: u64,
    /// What kind of input this is, for messages ("a text", "a photo", ...).
    pub what: &'static str,
}

impl Limit {
    /// Japanese text to speak or analyse: 4 MiB (several hours of speech).
    pub const TEXT: Limit = Limit {
        bytes: 4 << 20,
        what: "a text",
    };
    /// Small settings files (style TOML, feature points JSON, person.toml, label files):
    /// 16 MiB.
    pub const SETTINGS: Limit = Limit {
        bytes: 16 << 20,
        what: "a settings or label file",
    };
    /// Photos and other images (PNG, JPEG): 256 MiB.
    pub const IMAGE: Limit = Limit {
        bytes: 256 << 20,
        what: "an image",
    };
    /// Recordings (WAV): 4 GiB, the format's own limit.
    pub const RECORDING: Limit = Limit {
        bytes: 4 << 30,
        what: "a recording",
    };
    /// A person's mesh file: 256 MiB.
    pub const MESH: Limit = Limit {
        bytes: 256 << 20,
        what: "a mesh",
    };
}

/// Describes a file type that is not a regular file, in words.
fn kind_of(ft: std::fs::FileType) -> &'static str {
    if ft.is_dir() {
        "a folder"
    } else if ft.is_fifo() {
        "a FIFO (named pipe)"
    } else if ft.is_char_device() {
        "a character device"
    } else if ft.is_block_device() {
        "a block device"
    } else if ft.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// Opens `path` for reading if it is a regular file of at most `limit` bytes; returns the file
/// and its size in bytes. Opening never blocks (a FIFO is refused, not waited on).
///
/// # Errors
/// [`FilesError::Io`] when it cannot be opened (with "not found" and the like),
/// [`FilesError::Unusable`] when it is not a regular file, [`FilesError::TooLarge`] above the
/// limit.
pub fn open(path: &Path, limit: Limit) -> Result<(File, u64)> {
    let file = File::options()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_CLOEXEC)
        .open(path)
        .map_err(FilesError::io("read", path))?;
    let meta = file.metadata().map_err(FilesError::io("read", path))?;
    if !meta.file_type().is_file() {
        return Err(FilesError::unusable(
            path,
            format!("is {}, not a regular file", kind_of(meta.file_type())),
        ));
    }
    let size = meta.len();
    if size > limit.bytes {
        return Err(FilesError::TooLarge {
            path: path.to_path_buf(),
            size,
            limit: limit.bytes,
            what: limit.what,
        });
    }
    Ok((file, size))
}

/// Reads a whole regular file of at most `limit` bytes.
///
/// # Errors
/// As [`open`], and [`FilesError::Truncated`] when the file shrank while it was read (or
/// [`FilesError::TooLarge`] when it grew past the limit).
pub fn read(path: &Path, limit: Limit) -> Result<Vec<u8>> {
    let (file, size) = open(path, limit)?;
    read_sized(file, size, path, limit)
}

/// Reads `size` bytes from `file`, checking it did not shrink or grow past the limit.
fn read_sized(file: File, size: u64, path: &Path, limit: Limit) -> Result<Vec<u8>> {
    let cap = usize::try_from(size).unwrap_or(usize::MAX);
    let mut bytes = Vec::with_capacity(cap);
    file.take(limit.bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(FilesError::io("read", path))?;
    let got = bytes.len() as u64;
    if got > limit.bytes {
        return Err(FilesError::TooLarge {
            path: path.to_path_buf(),
            size: got,
            limit: limit.bytes,
            what: limit.what,
        });
    }
    if got < size {
        return Err(FilesError::Truncated {
            path: path.to_path_buf(),
            expected: size,
            got,
        });
    }
    Ok(bytes)
}

/// Reads a whole regular file of at most `limit` bytes as UTF-8 text (a leading byte-order
/// mark is dropped).
///
/// # Errors
/// As [`read`], and [`FilesError::NotUtf8`] for bytes that are not UTF-8.
pub fn read_text(path: &Path, limit: Limit) -> Result<String> {
    let bytes = read(path, limit)?;
    text_from(bytes, path)
}

/// Turns bytes into text, naming `path` on invalid UTF-8.
fn text_from(bytes: Vec<u8>, path: &Path) -> Result<String> {
    let mut s = String::from_utf8(bytes).map_err(|e| FilesError::NotUtf8 {
        path: path.to_path_buf(),
        offset: e.utf8_error().valid_up_to(),
    })?;
    if s.starts_with('\u{feff}') {
        s.drain(..'\u{feff}'.len_utf8());
    }
    Ok(s)
}

/// Reads UTF-8 text from any reader (standard input) up to `limit` bytes; `name` names it in
/// errors (e.g. "standard input").
///
/// # Errors
/// [`FilesError::TooLarge`] past the limit, [`FilesError::NotUtf8`], [`FilesError::Io`].
pub fn read_text_from(reader: impl Read, name: &Path, limit: Limit) -> Result<String> {
    let mut bytes = Vec::new();
    reader
        .take(limit.bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(FilesError::io("read", name))?;
    if bytes.len() as u64 > limit.bytes {
        return Err(FilesError::TooLarge {
            path: name.to_path_buf(),
            size: bytes.len() as u64,
            limit: limit.bytes,
            what: limit.what,
        });
    }
    text_from(bytes, name)
}
