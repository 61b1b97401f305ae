//! Temporary files that become the output only on success.

use std::fs::File;
use std::path::{Path, PathBuf};

use crate::error::{Result, VideoError};

/// A sibling path `.<name>.tmp-<pid>-<n>` for the temporary of `target`.
pub(crate) fn temp_sibling(target: &Path) -> PathBuf {
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = target
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".to_owned());
    target.with_file_name(format!(".{name}.tmp-{}-{n}", std::process::id()))
}

/// A temporary file next to its target; removed on drop unless [`TempFile::commit`] ran.
#[derive(Debug)]
pub(crate) struct TempFile {
    temp: PathBuf,
    target: PathBuf,
    committed: bool,
}

impl TempFile {
    /// Creates the temporary file (fails early if the folder is not writable).
    pub(crate) fn create(target: &Path) -> Result<(Self, File)> {
        if target.file_name().is_none() {
            return Err(VideoError::Io {
                path: target.to_path_buf(),
                source: std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    "output path has no file name",
                ),
            });
        }
        let temp = temp_sibling(target);
        let file = File::options()
            .write(true)
            .create_new(true)
            .open(&temp)
            .map_err(VideoError::io(target))?;
        Ok((
            Self {
                temp,
                target: target.to_path_buf(),
                committed: false,
            },
            file,
        ))
    }

    /// Renames the temporary onto the target.
    pub(crate) fn commit(mut self) -> Result<()> {
        std::fs::rename(&self.temp, &self.target).map_err(VideoError::io(&self.target))?;
        self.committed = true;
        Ok(())
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

/// Writes `bytes` to `path` atomically (temporary file + rename).
pub(crate) fn write_atomic(path: &Path, write: impl FnOnce(&mut File) -> Result<()>) -> Result<()> {
    let (temp, mut file) = TempFile::create(path)?;
    write(&mut file)?;
    file.sync_all().map_err(VideoError::io(path))?;
    drop(file);
    temp.commit()
}
