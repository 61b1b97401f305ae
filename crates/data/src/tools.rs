//! Running the package clients (pip, apt-get, dpkg-deb) and unpacking what they fetch.

use std::fs::{self, File};
use std::io::{self, Read};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use crate::{DataError, Progress, io_err};

/// A command-line program, possibly with leading arguments (`python3 -m pip`).
#[derive(Debug, Clone)]
pub(crate) struct Tool {
    argv: Vec<String>,
}

impl Tool {
    /// The first candidate that runs `--version` successfully.
    pub(crate) fn find(candidates: &[&[&str]]) -> Option<Tool> {
        candidates.iter().find_map(|argv| {
            let (prog, args) = argv.split_first()?;
            let ok = Command::new(prog)
                .args(args)
                .arg("--version")
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status()
                .is_ok_and(|s| s.success());
            ok.then(|| Tool {
                argv: argv.iter().map(|s| s.to_string()).collect(),
            })
        })
    }

    /// A command running this tool; add the arguments.
    pub(crate) fn command(&self) -> Command {
        let mut cmd = Command::new(&self.argv[0]);
        cmd.args(&self.argv[1..]);
        cmd
    }
}

/// pip, run through the first Python that has it.
pub(crate) fn pip() -> Option<Tool> {
    Tool::find(&[
        &["python3", "-m", "pip"],
        &["python", "-m", "pip"],
        &["pip3"],
        &["pip"],
    ])
}

fn describe(cmd: &Command) -> String {
    let mut s = cmd.get_program().to_string_lossy().into_owned();
    for a in cmd.get_args() {
        s.push(' ');
        s.push_str(&a.to_string_lossy());
    }
    s
}

/// Runs `cmd` to completion. Its output goes to stderr if the reporter shows tool output,
/// else it is captured and the end of it is put in the error on failure.
pub(crate) fn run(cmd: &mut Command, progress: &dyn Progress) -> Result<(), DataError> {
    let command = describe(cmd);
    cmd.stdin(Stdio::null());
    let spawn_err = |e: io::Error| DataError::Io {
        context: format!("running `{command}`"),
        source: e,
    };
    let (status, output) = if progress.show_tool_output() {
        cmd.stdout(Stdio::from(io::stderr()))
            .stderr(Stdio::inherit());
        (cmd.status().map_err(spawn_err)?, String::new())
    } else {
        let out = cmd.output().map_err(spawn_err)?;
        let mut text = String::from_utf8_lossy(&out.stdout).into_owned();
        text.push_str(&String::from_utf8_lossy(&out.stderr));
        (out.status, text)
    };
    if status.success() {
        return Ok(());
    }
    let lines: Vec<&str> = output.lines().filter(|l| !l.trim().is_empty()).collect();
    let tail = lines[lines.len().saturating_sub(12)..].join("\n");
    Err(DataError::Tool {
        command,
        status: status.to_string(),
        output: tail,
    })
}

/// The only regular file in `dir` (what a `pip download -d dir` saved).
pub(crate) fn single_file(dir: &Path, what: &str) -> Result<PathBuf, DataError> {
    let mut files: Vec<PathBuf> = fs::read_dir(dir)
        .map_err(|e| io_err(format!("reading {}", dir.display()), e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    files.pop().ok_or_else(|| DataError::Missing {
        file: "the downloaded archive".into(),
        package: what.into(),
    })
}

/// A file wanted from an archive: the member whose path is `suffix` or ends in `/suffix`,
/// to be written to `dest`.
pub(crate) struct Wanted {
    pub(crate) suffix: String,
    pub(crate) dest: PathBuf,
}

fn matches(name: &str, suffix: &str) -> bool {
    name == suffix
        || name
            .strip_suffix(suffix)
            .is_some_and(|head| head.ends_with('/'))
}

fn copy_to(mut r: impl Read, dest: &Path) -> Result<(), DataError> {
    if let Some(parent) = dest.parent() {
        fs::create_dir_all(parent)
            .map_err(|e| io_err(format!("creating {}", parent.display()), e))?;
    }
    let mut f =
        File::create(dest).map_err(|e| io_err(format!("creating {}", dest.display()), e))?;
    io::copy(&mut r, &mut f).map_err(|e| io_err(format!("writing {}", dest.display()), e))?;
    f.sync_all()
        .map_err(|e| io_err(format!("writing {}", dest.display()), e))
}

/// Extracts `wanted` members of a wheel or other zip archive; returns which were found.
pub(crate) fn extract_zip(archive: &Path, wanted: &[Wanted]) -> Result<Vec<bool>, DataError> {
    let file =
        File::open(archive).map_err(|e| io_err(format!("opening {}", archive.display()), e))?;
    let bad = |e: zip::result::ZipError| DataError::Format {
        file: archive.display().to_string(),
        message: e.to_string(),
    };
    let mut zip = zip::ZipArchive::new(file).map_err(bad)?;
    let mut found = vec![false; wanted.len()];
    for i in 0..zip.len() {
        let entry = zip.by_index(i).map_err(bad)?;
        if !entry.is_file() {
            continue;
        }
        let name = entry.name().to_string();
        if let Some(k) = wanted.iter().position(|w| matches(&name, &w.suffix))
            && !found[k]
        {
            copy_to(entry, &wanted[k].dest)?;
            found[k] = true;
        }
    }
    Ok(found)
}

/// Extracts `wanted` members of a `.tar.gz` (a source distribution); returns which were found.
pub(crate) fn extract_tar_gz(archive: &Path, wanted: &[Wanted]) -> Result<Vec<bool>, DataError> {
    let file =
        File::open(archive).map_err(|e| io_err(format!("opening {}", archive.display()), e))?;
    let read_err = |e: io::Error| io_err(format!("reading {}", archive.display()), e);
    let mut tar = tar::Archive::new(flate2::read::GzDecoder::new(file));
    let mut found = vec![false; wanted.len()];
    for entry in tar.entries().map_err(read_err)? {
        let entry = entry.map_err(read_err)?;
        if !entry.header().entry_type().is_file() {
            continue;
        }
        let name = entry
            .path()
            .map_err(read_err)?
            .to_string_lossy()
            .into_owned();
        if let Some(k) = wanted.iter().position(|w| matches(&name, &w.suffix))
            && !found[k]
        {
            copy_to(entry, &wanted[k].dest)?;
            found[k] = true;
        }
    }
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn member_matching() {
        assert!(matches(
            "pyopenjtalk/dictionary/sys.dic",
            "pyopenjtalk/dictionary/sys.dic"
        ));
        assert!(matches(
            "pyopenjtalk-0.4.1/pyopenjtalk/htsvoice/a",
            "pyopenjtalk/htsvoice/a"
        ));
        assert!(!matches(
            "x/notpyopenjtalk/htsvoice/a",
            "pyopenjtalk/htsvoice/a"
        ));
    }

    #[test]
    fn extracts_from_zip_and_tar() {
        let dir = tempfile::tempdir().unwrap();
        let zpath = dir.path().join("a.whl");
        {
            let mut w = zip::ZipWriter::new(File::create(&zpath).unwrap());
            let opts = zip::write::SimpleFileOptions::default()
                .compression_method(zip::CompressionMethod::Deflated);
            w.start_file("pkg/data/x.bin", opts).unwrap();
            w.write_all(b"hello").unwrap();
            w.finish().unwrap();
        }
        let want = [
            Wanted {
                suffix: "pkg/data/x.bin".into(),
                dest: dir.path().join("out/x.bin"),
            },
            Wanted {
                suffix: "pkg/data/none".into(),
                dest: dir.path().join("out/none"),
            },
        ];
        assert_eq!(extract_zip(&zpath, &want).unwrap(), vec![true, false]);
        assert_eq!(fs::read(dir.path().join("out/x.bin")).unwrap(), b"hello");

        let tpath = dir.path().join("a.tar.gz");
        {
            let gz = flate2::write::GzEncoder::new(
                File::create(&tpath).unwrap(),
                flate2::Compression::fast(),
            );
            let mut b = tar::Builder::new(gz);
            let mut h = tar::Header::new_gnu();
            h.set_size(3);
            h.set_mode(0o644);
            h.set_cksum();
            b.append_data(&mut h, "p-1.0/pkg/data/x.bin", &b"abc"[..])
                .unwrap();
            b.into_inner().unwrap().finish().unwrap();
        }
        assert_eq!(extract_tar_gz(&tpath, &want).unwrap(), vec![true, false]);
        assert_eq!(fs::read(dir.path().join("out/x.bin")).unwrap(), b"abc");
    }

    #[test]
    fn missing_tool_is_none() {
        assert!(Tool::find(&[&["omokage-no-such-program-xyz"]]).is_none());
    }
}
