//! Output files and folders that appear whole or not at all, and never destroy what they
//! should not.

use std::fs::File;
use std::io::{BufWriter, Cursor, Seek, SeekFrom, Write};
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::cleanup::{Registered, temp_name};
use crate::error::{FilesError, Result};

/// How long [`OutputFile::commit`] waits for a reader to open a FIFO target.
pub const FIFO_WAIT: Duration = Duration::from_secs(5);

/// Where an output goes once it is complete.
#[derive(Debug)]
enum Sink {
    /// A regular file (or a new one): written to an exclusive, hidden temporary beside the
    /// target and renamed onto it.
    Replace {
        file: File,
        temp: TempGuard,
        /// The permission bits of the file being replaced, kept for the new one.
        mode: Option<u32>,
    },
    /// A character device (`/dev/null`, a terminal) or a FIFO: the bytes are gathered in
    /// memory and written through at commit time; the target itself is never replaced.
    WriteThrough(Cursor<Vec<u8>>),
}

/// One output file under construction. Write into it (it is `Write + Seek`), then
/// [`commit`](OutputFile::commit) it; dropped without a commit it leaves nothing behind.
///
/// A regular target is replaced atomically by a rename, so a reader sees the old file or the
/// new one, never a part. A symbolic link is followed: the file it points to is replaced and
/// the link stays. A character device or a FIFO is written through (never replaced by a
/// regular file). A folder, a block device, a socket or a dangling link is refused.
#[derive(Debug)]
pub struct OutputFile {
    /// The path as the user gave it (for messages).
    shown: PathBuf,
    /// The file that is finally written (symbolic links resolved).
    target: PathBuf,
    sink: Sink,
}

/// Resolves `path` for writing: the final path (links followed) and, when it exists, its
/// metadata. Refuses folders, block devices, sockets and dangling links.
fn resolve(path: &Path) -> Result<(PathBuf, Option<std::fs::Metadata>)> {
    if path.as_os_str().is_empty() || path.file_name().is_none() {
        return Err(FilesError::unusable(path, "is not a file name"));
    }
    let link = std::fs::symlink_metadata(path);
    let target = match &link {
        Ok(m) if m.file_type().is_symlink() => std::fs::canonicalize(path).map_err(|_| {
            FilesError::unusable(path, "is a symbolic link to nothing (a dangling link)")
        })?,
        _ => path.to_path_buf(),
    };
    let meta = match std::fs::metadata(&target) {
        Ok(m) => Some(m),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => return Err(FilesError::io("write", path)(e)),
    };
    if let Some(m) = &meta {
        let ft = m.file_type();
        let problem = if ft.is_dir() {
            Some("is a folder, not a file")
        } else if ft.is_block_device() {
            Some("is a block device; omokage does not write to devices of that kind")
        } else if ft.is_socket() {
            Some("is a socket, not a file")
        } else {
            None
        };
        if let Some(p) = problem {
            return Err(FilesError::unusable(path, p));
        }
    }
    let dir = parent_of(&target);
    match std::fs::metadata(&dir) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => {
            return Err(FilesError::unusable(
                path,
                format!("{} is not a folder", dir.display()),
            ));
        }
        Err(_) => {
            return Err(FilesError::unusable(
                path,
                format!("its folder {} does not exist", dir.display()),
            ));
        }
    }
    Ok((target, meta))
}

/// The folder a path lives in (`.` for a bare name).
pub(crate) fn parent_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Creates a fresh hidden temporary file beside `target`: exclusive (`O_EXCL`, so a planted
/// name or link is never opened), with an unguessable name; retried on a name collision.
fn create_temp(shown: &Path, target: &Path, mode: u32) -> Result<(File, PathBuf)> {
    let mut last = None;
    for _ in 0..16 {
        let temp = temp_name(target);
        match File::options()
            .read(true)
            .write(true)
            .create_new(true)
            .mode(mode)
            .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
            .open(&temp)
        {
            Ok(f) => return Ok((f, temp)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => last = Some(e),
            Err(e) => return Err(FilesError::io("write", shown)(e)),
        }
    }
    Err(FilesError::io("write", shown)(last.unwrap_or_else(|| {
        std::io::Error::other("no free temporary name")
    })))
}

impl OutputFile {
    /// Starts an output at `path`. Fails early (before any long work) when it could not be
    /// written: no such folder, a folder in its place, an unwritable folder.
    ///
    /// # Errors
    /// [`FilesError::Unusable`] for a target that cannot be an output, [`FilesError::Io`]
    /// when the temporary cannot be created.
    pub fn create(path: &Path) -> Result<OutputFile> {
        let (target, meta) = resolve(path)?;
        let special = meta.as_ref().is_some_and(|m| {
            let ft = m.file_type();
            ft.is_char_device() || ft.is_fifo()
        });
        let sink = if special {
            Sink::WriteThrough(Cursor::new(Vec::new()))
        } else {
            let mode = meta.as_ref().map(|m| m.permissions().mode() & 0o7777);
            let (file, temp) = create_temp(path, &target, 0o666)?;
            Sink::Replace {
                file,
                temp: TempGuard::new(temp),
                mode,
            }
        };
        Ok(OutputFile {
            shown: path.to_path_buf(),
            target,
            sink,
        })
    }

    /// The path as the user gave it.
    pub fn path(&self) -> &Path {
        &self.shown
    }

    /// Makes the output visible: the temporary is flushed to disk and renamed onto the target,
    /// or the gathered bytes are written through to a device or FIFO.
    ///
    /// # Errors
    /// [`FilesError::Io`] when the data cannot be written (a full disk, a FIFO without a
    /// reader for [`FIFO_WAIT`], ...); the target is then unchanged.
    pub fn commit(self) -> Result<()> {
        let OutputFile {
            shown,
            target,
            sink,
        } = self;
        match sink {
            Sink::Replace {
                file,
                mut temp,
                mode,
            } => {
                let result = (|| {
                    if let Some(mode) = mode {
                        file.set_permissions(std::fs::Permissions::from_mode(mode))?;
                    }
                    file.sync_all()?;
                    drop(file);
                    std::fs::rename(&temp.path, &target)
                })();
                // on an error the guard removes the temporary
                result.map_err(FilesError::io("write", &shown))?;
                temp.armed = false;
                Ok(())
            }
            Sink::WriteThrough(bytes) => write_through(&shown, &target, bytes.get_ref()),
        }
    }
}

/// Writes `bytes` to an existing character device or FIFO, waiting up to [`FIFO_WAIT`] for
/// a FIFO's reader.
fn write_through(shown: &Path, target: &Path, bytes: &[u8]) -> Result<()> {
    let start = Instant::now();
    let mut file = loop {
        match File::options()
            .write(true)
            .custom_flags(libc::O_NONBLOCK | libc::O_CLOEXEC)
            .open(target)
        {
            Ok(f) => break f,
            // a FIFO with no reader yet
            Err(e) if e.raw_os_error() == Some(libc::ENXIO) => {
                if start.elapsed() >= FIFO_WAIT {
                    return Err(FilesError::unusable(
                        shown,
                        format!(
                            "is a FIFO that nobody read from within {} s",
                            FIFO_WAIT.as_secs()
                        ),
                    ));
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            Err(e) => return Err(FilesError::io("write", shown)(e)),
        }
    };
    set_blocking(&file).map_err(FilesError::io("write", shown))?;
    file.write_all(bytes)
        .and_then(|()| file.flush())
        .map_err(FilesError::io("write", shown))
}

/// Clears `O_NONBLOCK` on an open file.
fn set_blocking(file: &File) -> std::io::Result<()> {
    use std::os::fd::AsRawFd;
    let fd = file.as_raw_fd();
    // SAFETY: fcntl on a descriptor we own, with integer arguments only.
    let flags = unsafe { libc::fcntl(fd, libc::F_GETFL) };
    if flags < 0 {
        return Err(std::io::Error::last_os_error());
    }
    // SAFETY: as above.
    if unsafe { libc::fcntl(fd, libc::F_SETFL, flags & !libc::O_NONBLOCK) } < 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

impl Write for OutputFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match &mut self.sink {
            Sink::Replace { file, .. } => file.write(buf),
            Sink::WriteThrough(c) => c.write(buf),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        match &mut self.sink {
            Sink::Replace { file, .. } => file.flush(),
            Sink::WriteThrough(c) => c.flush(),
        }
    }
}

impl Seek for OutputFile {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        match &mut self.sink {
            Sink::Replace { file, .. } => file.seek(pos),
            Sink::WriteThrough(c) => c.seek(pos),
        }
    }
}

/// A temporary file that is removed when dropped, unless it was renamed into place.
#[derive(Debug)]
struct TempGuard {
    path: PathBuf,
    armed: bool,
    _registered: Registered,
}

impl TempGuard {
    fn new(path: PathBuf) -> Self {
        let registered = Registered::new(&path, false);
        TempGuard {
            path,
            armed: true,
            _registered: registered,
        }
    }
}

impl Drop for TempGuard {
    fn drop(&mut self) {
        if self.armed {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Writes one output: `fill` writes into a buffered writer over a fresh [`OutputFile`], which
/// is committed only when `fill` succeeded. Errors of `fill` come back unchanged; nothing is
/// left behind either way.
///
/// # Errors
/// `fill`'s error, or the [`FilesError`] of creating, writing or committing the file.
pub fn write_file<E: From<FilesError>>(
    path: &Path,
    fill: impl FnOnce(&mut BufWriter<&mut OutputFile>) -> Result<(), E>,
) -> Result<(), E> {
    prepare_file(path, fill)?.commit()?;
    Ok(())
}

/// Writes `bytes` as one output file (see [`write_file`]).
///
/// # Errors
/// The [`FilesError`] of creating, writing or committing the file.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    write_file(path, |w| {
        w.write_all(bytes).map_err(FilesError::io("write", path))
    })
}

/// Like [`write_file`] but does not commit: the caller commits several companion outputs
/// together with [`commit_all`] once all of them are written.
///
/// # Errors
/// As [`write_file`].
pub fn prepare_file<E: From<FilesError>>(
    path: &Path,
    fill: impl FnOnce(&mut BufWriter<&mut OutputFile>) -> Result<(), E>,
) -> Result<OutputFile, E> {
    let mut out = OutputFile::create(path)?;
    {
        let mut w = BufWriter::new(&mut out);
        fill(&mut w)?;
        w.flush().map_err(FilesError::io("write", path))?;
    }
    Ok(out)
}

/// Commits finished outputs one after another. They are all complete before the first rename,
/// so an error can only come from the renames themselves (the rest are then removed).
///
/// # Errors
/// The first commit that fails.
pub fn commit_all(outputs: impl IntoIterator<Item = OutputFile>) -> Result<()> {
    for out in outputs {
        out.commit()?;
    }
    Ok(())
}

/// An output folder under construction (a person directory, a PNG sequence). Fill the
/// temporary folder at [`path`](OutputDir::path), then [`commit`](OutputDir::commit): the
/// finished folder takes the target's place in one atomic exchange, so concurrent writers of
/// the same target each leave a complete folder, and a reader never sees a mixture.
#[derive(Debug)]
pub struct OutputDir {
    shown: PathBuf,
    target: PathBuf,
    temp: PathBuf,
    _registered: Registered,
    committed: bool,
}

impl OutputDir {
    /// Starts an output folder at `path`. An existing folder is replaced only when
    /// `replaceable` accepts it (it returns why not, e.g. "is not a person directory");
    /// anything else in its place is refused.
    ///
    /// # Errors
    /// [`FilesError::Unusable`] for a target that may not be replaced, [`FilesError::Io`]
    /// when the temporary folder cannot be made.
    pub fn create(
        path: &Path,
        replaceable: impl FnOnce(&Path) -> std::result::Result<(), String>,
    ) -> Result<OutputDir> {
        if path.as_os_str().is_empty() || path.file_name().is_none() {
            return Err(FilesError::unusable(path, "is not a folder name"));
        }
        let target = match std::fs::symlink_metadata(path) {
            Ok(m) if m.file_type().is_symlink() => std::fs::canonicalize(path)
                .map_err(|_| FilesError::unusable(path, "is a dangling symbolic link"))?,
            _ => path.to_path_buf(),
        };
        match std::fs::metadata(&target) {
            Ok(m) if m.is_dir() => {
                replaceable(&target).map_err(|p| FilesError::unusable(path, p))?
            }
            Ok(_) => return Err(FilesError::unusable(path, "is a file, not a folder")),
            Err(_) => {}
        }
        let dir = parent_of(&target);
        if !dir.is_dir() {
            return Err(FilesError::unusable(
                path,
                format!("its folder {} does not exist", dir.display()),
            ));
        }
        let mut last = None;
        for _ in 0..16 {
            let temp = temp_name(&target);
            match std::fs::create_dir(&temp) {
                Ok(()) => {
                    let registered = Registered::new(&temp, true);
                    return Ok(OutputDir {
                        shown: path.to_path_buf(),
                        target,
                        temp,
                        _registered: registered,
                        committed: false,
                    });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => last = Some(e),
                Err(e) => return Err(FilesError::io("write", path)(e)),
            }
        }
        Err(FilesError::io("write", path)(last.unwrap_or_else(|| {
            std::io::Error::other("no free temporary name")
        })))
    }

    /// The temporary folder to fill.
    pub fn path(&self) -> &Path {
        &self.temp
    }

    /// The folder as the user gave it.
    pub fn shown(&self) -> &Path {
        &self.shown
    }

    /// Puts the finished folder in place of the target (exchanging it atomically with an
    /// existing one, whose old contents are then removed).
    ///
    /// # Errors
    /// [`FilesError::Io`] when the folder cannot be moved into place; the target is then
    /// unchanged and the temporary removed.
    pub fn commit(mut self) -> Result<()> {
        sync_dir_files(&self.temp);
        let mut last = None;
        for _ in 0..8 {
            match std::fs::rename(&self.temp, &self.target) {
                Ok(()) => {
                    self.committed = true;
                    return Ok(());
                }
                // the target exists (a folder with something in it)
                Err(e)
                    if matches!(e.raw_os_error(), Some(libc::ENOTEMPTY) | Some(libc::EEXIST)) =>
                {
                    match exchange(&self.temp, &self.target) {
                        Ok(()) => {
                            // The temporary name now holds the old folder; drop removes it.
                            return Ok(());
                        }
                        // the target vanished in between: try the plain rename again
                        Err(e) if e.kind() == std::io::ErrorKind::NotFound => last = Some(e),
                        Err(e) => last = Some(e),
                    }
                }
                Err(e) => {
                    last = Some(e);
                    break;
                }
            }
        }
        Err(FilesError::io("write", &self.shown)(last.unwrap_or_else(
            || std::io::Error::other("the folder kept changing while it was replaced"),
        )))
    }
}

impl Drop for OutputDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.temp);
        }
    }
}

/// Flushes the files directly inside `dir` to disk (best effort).
fn sync_dir_files(dir: &Path) {
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            if let Ok(f) = File::open(e.path()) {
                let _ = f.sync_all();
            }
        }
    }
}

/// Exchanges two paths atomically (Linux `renameat2(RENAME_EXCHANGE)`); elsewhere moves the
/// old one aside first.
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        use std::ffi::CString;
        use std::os::unix::ffi::OsStrExt;
        let ca = CString::new(a.as_os_str().as_bytes())?;
        let cb = CString::new(b.as_os_str().as_bytes())?;
        // SAFETY: two valid NUL-terminated paths, relative to the current folder.
        let r = unsafe {
            libc::renameat2(
                libc::AT_FDCWD,
                ca.as_ptr(),
                libc::AT_FDCWD,
                cb.as_ptr(),
                libc::RENAME_EXCHANGE,
            )
        };
        if r == 0 {
            return Ok(());
        }
        let e = std::io::Error::last_os_error();
        if e.raw_os_error() != Some(libc::EINVAL) && e.raw_os_error() != Some(libc::ENOSYS) {
            return Err(e);
        }
    }
    // No atomic exchange on this system or file system: move the old folder aside.
    let aside = temp_name(b);
    std::fs::rename(b, &aside)?;
    if let Err(e) = std::fs::rename(a, b) {
        let _ = std::fs::rename(&aside, b);
        return Err(e);
    }
    std::fs::rename(&aside, a)
}
