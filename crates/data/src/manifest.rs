//! Checksums of everything built into the cache, recorded when a folder is built and checked
//! when it is used.
//!
//! A finished folder holds a manifest (`.omokage-manifest`): one line per file with its
//! SHA-256, its size in bytes, its modification time (nanoseconds since the Unix epoch) and
//! its path relative to the folder. The quick check done on every use compares each file's
//! type, size and modification time with the manifest (a few `stat` calls); a file whose
//! time differs (it was written to, or the cache was copied without keeping times) is
//! hashed in full and compared with its SHA-256. A truncated or rewritten file therefore
//! never reaches the loaders. The full check hashes every file.

use std::fs::{self, File};
use std::io::{self, Read};
use std::path::{Path, PathBuf};
use std::time::UNIX_EPOCH;

use sha2::{Digest, Sha256};

use crate::{DataError, io_err};

/// The manifest's file name inside a finished folder.
pub(crate) const MANIFEST: &str = ".omokage-manifest";
/// First line of a manifest (its format version).
const HEADER: &str = "omokage-data manifest 1";

/// One file of a finished folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Entry {
    /// Path relative to the folder, with `/` separators.
    pub(crate) path: String,
    /// Size in bytes.
    pub(crate) size: u64,
    /// Modification time, nanoseconds since the Unix epoch (0 if unknown).
    pub(crate) mtime_ns: u128,
    /// SHA-256, lower-case hex.
    pub(crate) sha256: String,
}

/// What is wrong with a file of a finished folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Damage {
    /// The damaged (or missing) file.
    pub(crate) file: PathBuf,
    /// What is wrong with it.
    pub(crate) problem: String,
}

/// How thoroughly to check.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Depth {
    /// Sizes and times; hash only the files whose time changed.
    Quick,
    /// Hash every file.
    Full,
}

/// The SHA-256 of a file's content, lower-case hex.
pub(crate) fn sha256_file(path: &Path) -> io::Result<String> {
    let mut f = File::open(path)?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
    }
    Ok(hex(&hasher.finalize()))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn mtime_ns(meta: &fs::Metadata) -> u128 {
    meta.modified()
        .ok()
        .and_then(|t| t.duration_since(UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_nanos())
}

/// Lists the regular files under `dir` (relative paths, sorted), leaving out the marker and
/// the manifest themselves. Symbolic links and other special files are refused.
fn files_under(dir: &Path, skip: &[&str]) -> Result<Vec<String>, DataError> {
    let mut out = Vec::new();
    let mut stack = vec![(dir.to_path_buf(), String::new())];
    while let Some((abs, rel)) = stack.pop() {
        let entries =
            fs::read_dir(&abs).map_err(|e| io_err(format!("reading {}", abs.display()), e))?;
        for e in entries {
            let e = e.map_err(|e| io_err(format!("reading {}", abs.display()), e))?;
            let name = e.file_name().to_string_lossy().into_owned();
            let rel_name = if rel.is_empty() {
                name.clone()
            } else {
                format!("{rel}/{name}")
            };
            let ty = e
                .file_type()
                .map_err(|err| io_err(format!("reading {}", e.path().display()), err))?;
            if ty.is_dir() {
                stack.push((e.path(), rel_name));
            } else if ty.is_file() {
                if !(rel.is_empty() && skip.contains(&name.as_str())) {
                    out.push(rel_name);
                }
            } else {
                return Err(DataError::Format {
                    file: e.path().display().to_string(),
                    message: "is not a regular file (a link or special file) in a folder \
                              being built"
                        .into(),
                });
            }
        }
    }
    out.sort();
    Ok(out)
}

/// Hashes every file of `dir` (except `skip`, at the top level) and writes the manifest.
pub(crate) fn record(dir: &Path, skip: &[&str]) -> Result<Vec<Entry>, DataError> {
    let mut skip = skip.to_vec();
    skip.push(MANIFEST);
    let mut entries = Vec::new();
    for rel in files_under(dir, &skip)? {
        if rel.contains(['\n', '\r', '\t']) {
            return Err(DataError::Format {
                file: dir.join(&rel).display().to_string(),
                message: "has a control character in its name".into(),
            });
        }
        let path = dir.join(&rel);
        let meta =
            fs::metadata(&path).map_err(|e| io_err(format!("reading {}", path.display()), e))?;
        let sha256 =
            sha256_file(&path).map_err(|e| io_err(format!("reading {}", path.display()), e))?;
        entries.push(Entry {
            path: rel,
            size: meta.len(),
            mtime_ns: mtime_ns(&meta),
            sha256,
        });
    }
    write(dir, &entries)?;
    Ok(entries)
}

/// Writes the manifest of `dir` (through a temporary file renamed into place).
pub(crate) fn write(dir: &Path, entries: &[Entry]) -> Result<(), DataError> {
    let mut text = format!("{HEADER}\n");
    for e in entries {
        text.push_str(&format!(
            "{}\t{}\t{}\t{}\n",
            e.sha256, e.size, e.mtime_ns, e.path
        ));
    }
    let path = dir.join(MANIFEST);
    let mut tmp = tempfile::Builder::new()
        .prefix(".manifest-")
        .tempfile_in(dir)
        .map_err(|e| io_err(format!("writing {}", path.display()), e))?;
    io::Write::write_all(&mut tmp, text.as_bytes())
        .and_then(|()| tmp.as_file().sync_all())
        .map_err(|e| io_err(format!("writing {}", path.display()), e))?;
    tmp.persist(&path)
        .map_err(|e| io_err(format!("writing {}", path.display()), e.error))?;
    Ok(())
}

/// Reads the manifest of `dir`; `None` if there is none (a folder built before checksums
/// were recorded), `Err` if it is unreadable or malformed.
pub(crate) fn read(dir: &Path) -> Result<Option<Vec<Entry>>, Damage> {
    let path = dir.join(MANIFEST);
    let text = match fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(e) => {
            return Err(Damage {
                file: path,
                problem: format!("cannot be read ({e})"),
            });
        }
    };
    let malformed = |what: &str| Damage {
        file: path.clone(),
        problem: format!("is malformed ({what})"),
    };
    let mut lines = text.lines();
    if lines.next() != Some(HEADER) {
        return Err(malformed("unknown header"));
    }
    let mut entries = Vec::new();
    for (i, line) in lines.enumerate() {
        let mut parts = line.splitn(4, '\t');
        let (Some(sha), Some(size), Some(mtime), Some(rel)) =
            (parts.next(), parts.next(), parts.next(), parts.next())
        else {
            return Err(malformed(&format!("line {} has too few fields", i + 2)));
        };
        let valid_sha = sha.len() == 64 && sha.bytes().all(|b| b.is_ascii_hexdigit());
        let (Ok(size), Ok(mtime_ns)) = (size.parse(), mtime.parse()) else {
            return Err(malformed(&format!("line {} has a bad number", i + 2)));
        };
        let safe_path = !rel.is_empty()
            && !rel.starts_with('/')
            && rel
                .split('/')
                .all(|c| !c.is_empty() && c != "." && c != "..");
        if !valid_sha || !safe_path {
            return Err(malformed(&format!("line {}", i + 2)));
        }
        entries.push(Entry {
            path: rel.to_string(),
            size,
            mtime_ns,
            sha256: sha.to_ascii_lowercase(),
        });
    }
    if entries.is_empty() {
        return Err(malformed("no files listed"));
    }
    Ok(Some(entries))
}

/// Checks the files of `dir` against `entries`. Returns whether any file had to be hashed
/// because its time had changed (so the caller may record the new times).
pub(crate) fn check(dir: &Path, entries: &[Entry], depth: Depth) -> Result<bool, Damage> {
    let mut rehashed = false;
    for e in entries {
        let file = dir.join(&e.path);
        let damage = |problem: String| Damage {
            file: file.clone(),
            problem,
        };
        let meta = match fs::symlink_metadata(&file) {
            Ok(m) => m,
            Err(err) if err.kind() == io::ErrorKind::NotFound => {
                return Err(damage("is missing".into()));
            }
            Err(err) => return Err(damage(format!("cannot be read ({err})"))),
        };
        if !meta.file_type().is_file() {
            return Err(damage("is not a regular file".into()));
        }
        if meta.len() != e.size {
            let how = if meta.len() < e.size {
                "is truncated"
            } else {
                "has grown"
            };
            return Err(damage(format!(
                "{how}: {} bytes where {} were written",
                meta.len(),
                e.size
            )));
        }
        let changed = mtime_ns(&meta) != e.mtime_ns;
        if depth == Depth::Full || changed {
            rehashed |= changed;
            let sha =
                sha256_file(&file).map_err(|err| damage(format!("cannot be read ({err})")))?;
            if sha != e.sha256 {
                return Err(damage(format!(
                    "is corrupted: its SHA-256 is {sha}, {} was recorded when it was built",
                    e.sha256
                )));
            }
        }
    }
    Ok(rehashed)
}

/// The entries with the files' current times (after a check that hashed them all as equal).
pub(crate) fn with_current_times(dir: &Path, entries: &[Entry]) -> Vec<Entry> {
    entries
        .iter()
        .map(|e| {
            let mut e = e.clone();
            if let Ok(meta) = fs::metadata(dir.join(&e.path)) {
                e.mtime_ns = mtime_ns(&meta);
            }
            e
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_of_a_known_text() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("abc");
        fs::write(&f, b"abc").unwrap();
        assert_eq!(
            sha256_file(&f).unwrap(),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn records_and_detects_damage() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        fs::create_dir_all(d.join("sub")).unwrap();
        fs::write(d.join("a.bin"), vec![7u8; 1000]).unwrap();
        fs::write(d.join("sub/b.txt"), "hello").unwrap();
        fs::write(d.join("marker"), "x").unwrap();
        let entries = record(d, &["marker"]).unwrap();
        let names: Vec<&str> = entries.iter().map(|e| e.path.as_str()).collect();
        assert_eq!(names, ["a.bin", "sub/b.txt"]);
        let read_back = read(d).unwrap().unwrap();
        assert_eq!(read_back, entries);
        assert_eq!(check(d, &entries, Depth::Quick), Ok(false));
        assert_eq!(check(d, &entries, Depth::Full), Ok(false));

        // Same size, new content: the changed time makes the quick check hash it.
        fs::write(d.join("a.bin"), vec![8u8; 1000]).unwrap();
        let err = check(d, &entries, Depth::Quick).unwrap_err();
        assert_eq!(err.file, d.join("a.bin"));
        assert!(err.problem.contains("corrupted"), "{}", err.problem);

        // Rewritten with the same content: accepted, reported as rehashed.
        fs::write(d.join("a.bin"), vec![7u8; 1000]).unwrap();
        assert_eq!(check(d, &entries, Depth::Quick), Ok(true));
        let updated = with_current_times(d, &entries);
        assert_eq!(check(d, &updated, Depth::Quick), Ok(false));

        // Truncated, missing, replaced by a link.
        fs::write(d.join("sub/b.txt"), "hel").unwrap();
        let err = check(d, &entries, Depth::Quick).unwrap_err();
        assert!(
            err.problem.contains("truncated: 3 bytes where 5"),
            "{err:?}"
        );
        fs::remove_file(d.join("sub/b.txt")).unwrap();
        let err = check(d, &entries, Depth::Quick).unwrap_err();
        assert_eq!(err.problem, "is missing");
        std::os::unix::fs::symlink(d.join("a.bin"), d.join("sub/b.txt")).unwrap();
        let err = check(d, &entries, Depth::Quick).unwrap_err();
        assert_eq!(err.problem, "is not a regular file");
    }

    #[test]
    fn malformed_manifests_are_damage() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        assert_eq!(read(d), Ok(None));
        for text in [
            "garbage\n",
            "omokage-data manifest 1\n",
            "omokage-data manifest 1\nabc\t1\t2\tx\n",
            &format!("omokage-data manifest 1\n{}\t1\t2\t../x\n", "a".repeat(64)),
            &format!("omokage-data manifest 1\n{}\tx\t2\tx\n", "a".repeat(64)),
        ] {
            fs::write(d.join(MANIFEST), text).unwrap();
            let err = read(d).unwrap_err();
            assert!(err.problem.starts_with("is malformed"), "{text:?}: {err:?}");
        }
    }
}
