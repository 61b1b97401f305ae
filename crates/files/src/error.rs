//! The errors of file input and output, each naming the path and the problem.

use std::path::PathBuf;

/// A failed file operation. Every variant names the path the user gave.
#[derive(Debug, thiserror::Error)]
pub enum FilesError {
    /// The operating system refused an operation on `path`.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// What was being done ("read", "write", "create a temporary file beside", ...).
        action: &'static str,
        /// The path as the user gave it.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// `path` exists but is not something this operation can use (a folder, a FIFO as an
    /// input, a block device, a socket, ...).
    #[error("{}: {problem}", path.display())]
    Unusable {
        /// The path as the user gave it.
        path: PathBuf,
        /// What is wrong with it, in words ("is a folder, not a file", ...).
        problem: String,
    },
    /// An input is larger than the limit for its kind.
    #[error("{} is too large: {size} bytes, at most {limit} bytes are read for {what}", path.display())]
    TooLarge {
        /// The path as the user gave it.
        path: PathBuf,
        /// Its size in bytes (at least `limit + 1` when the size was not known up front).
        size: u64,
        /// The limit in bytes.
        limit: u64,
        /// What kind of input it is ("a text", "a photo", ...).
        what: &'static str,
    },
    /// An input ended before the length its own header or size promised.
    #[error("{} is truncated: {got} of {expected} bytes", path.display())]
    Truncated {
        /// The path as the user gave it.
        path: PathBuf,
        /// The promised length in bytes.
        expected: u64,
        /// The length read in bytes.
        got: u64,
    },
    /// A text input is not valid UTF-8.
    #[error("{} is not UTF-8 text (invalid bytes at byte {offset})", path.display())]
    NotUtf8 {
        /// The path as the user gave it.
        path: PathBuf,
        /// Byte offset of the first invalid sequence.
        offset: usize,
    },
    /// An output names the same file as an input, or as another output.
    #[error("{} would overwrite {}: they are the same file", output.display(), other.display())]
    SameFile {
        /// The output path as the user gave it.
        output: PathBuf,
        /// The input (or earlier output) it coincides with, as the user gave it.
        other: PathBuf,
    },
}

impl FilesError {
    /// A function turning an I/O error into [`FilesError::Io`] for `path` and `action`
    /// ("read", "write", ...), for `map_err`.
    pub fn io(action: &'static str, path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.to_path_buf();
        move |source| FilesError::Io {
            action,
            path,
            source,
        }
    }

    /// An [`FilesError::Unusable`] for `path`.
    pub(crate) fn unusable(path: &std::path::Path, problem: impl Into<String>) -> Self {
        FilesError::Unusable {
            path: path.to_path_buf(),
            problem: problem.into(),
        }
    }
}

/// The result type of this crate.
pub type Result<T, E = FilesError> = std::result::Result<T, E>;
