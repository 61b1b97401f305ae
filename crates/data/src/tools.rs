//! Running the package clients (pip, apt-get, dpkg-deb) and unpacking what they fetch.
//!
//! Every program is run with a time limit and stopped when it overruns it; its output is
//! kept (the last [`OUTPUT_CAP`] bytes of each stream) for the error message.

use std::fs::{self, File};
use std::io::{self, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::thread;
use std::time::{Duration, Instant};

use crate::{DataError, Progress, io_err};

/// Time limit of a `pip download` (a 33 MB wheel: about a minute on a slow line).
pub(crate) const PIP_TIMEOUT: Duration = Duration::from_secs(15 * 60);
/// Time limit of an `apt-get update` of one package list.
pub(crate) const APT_UPDATE_TIMEOUT: Duration = Duration::from_secs(5 * 60);
/// Time limit of an `apt-get download` of one package (at most 16 MB).
pub(crate) const APT_DOWNLOAD_TIMEOUT: Duration = Duration::from_secs(10 * 60);
/// Time limit of a local program (`dpkg-deb -x`, `apt-cache show`).
pub(crate) const LOCAL_TIMEOUT: Duration = Duration::from_secs(2 * 60);
/// Time limit of a `--version` probe.
const PROBE_TIMEOUT: Duration = Duration::from_secs(30);
/// Bytes of each output stream kept for error messages.
pub(crate) const OUTPUT_CAP: usize = 256 * 1024;

/// A command-line program, possibly with leading arguments (`python3 -m pip`).
#[derive(Debug, Clone)]
pub(crate) struct Tool {
    argv: Vec<String>,
}

impl Tool {
    /// The first candidate that runs `--version` successfully (within a time limit).
    pub(crate) fn find(candidates: &[&[&str]]) -> Option<Tool> {
        candidates.iter().find_map(|argv| {
            let (prog, args) = argv.split_first()?;
            let child = Command::new(prog)
                .args(args)
                .arg("--version")
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .ok()?;
            let ok = wait_limited(child, PROBE_TIMEOUT)
                .ok()
                .flatten()
                .is_some_and(|s| s.success());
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

/// The first Python (`python3`, else `python`) that has pip, as the bare interpreter: run
/// pip with `-m pip`, and programs with the same interpreter, so both see the same packages.
pub(crate) fn python_with_pip() -> Option<Tool> {
    ["python3", "python"].iter().find_map(|&py| {
        Tool::find(&[&[py, "-m", "pip"]]).map(|_| Tool {
            argv: vec![py.to_string()],
        })
    })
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

/// Waits for `child` at most `limit`; a child still running then is killed and reaped, and
/// `Ok(None)` returned.
fn wait_limited(mut child: Child, limit: Duration) -> io::Result<Option<ExitStatus>> {
    let deadline = Instant::now() + limit;
    let mut pause = Duration::from_millis(5);
    loop {
        if let Some(status) = child.try_wait()? {
            return Ok(Some(status));
        }
        let now = Instant::now();
        if now >= deadline {
            kill_tree(&mut child);
            let _ = child.wait();
            return Ok(None);
        }
        thread::sleep(pause.min(deadline - now));
        pause = (pause * 2).min(Duration::from_millis(100));
    }
}

/// Kills `child` and every process it started (found through `/proc` by parent id before
/// the child dies, since its children are then adopted by another process).
fn kill_tree(child: &mut Child) {
    let root = child.id();
    let mut parents = Vec::new();
    if let Ok(dir) = fs::read_dir("/proc") {
        for e in dir.flatten() {
            let Some(pid) = e.file_name().to_str().and_then(|n| n.parse::<u32>().ok()) else {
                continue;
            };
            // /proc/PID/stat: "pid (comm) state ppid ..."; comm may hold spaces or ')'.
            let Ok(stat) = fs::read_to_string(e.path().join("stat")) else {
                continue;
            };
            let ppid = stat
                .rsplit_once(')')
                .and_then(|(_, rest)| rest.split_whitespace().nth(1))
                .and_then(|p| p.parse::<u32>().ok());
            if let Some(ppid) = ppid {
                parents.push((pid, ppid));
            }
        }
    }
    let mut tree = vec![root];
    let mut i = 0;
    while i < tree.len() {
        let parent = tree[i];
        tree.extend(
            parents
                .iter()
                .filter(|&&(pid, ppid)| ppid == parent && !tree.contains(&pid))
                .map(|&(pid, _)| pid)
                .collect::<Vec<_>>(),
        );
        i += 1;
    }
    let _ = child.kill();
    for &pid in &tree[1..] {
        if let Ok(pid) = libc::pid_t::try_from(pid) {
            // SAFETY: kill(2) takes no pointers; a pid that has gone is an ESRCH error.
            unsafe {
                libc::kill(pid, libc::SIGKILL);
            }
        }
    }
}

/// Reads a stream to its end in a thread, keeping its last [`OUTPUT_CAP`] bytes.
fn collect(mut r: impl Read + Send + 'static) -> mpsc::Receiver<Vec<u8>> {
    let (tx, rx) = mpsc::channel();
    thread::spawn(move || {
        let mut kept = Vec::new();
        let mut buf = [0u8; 8192];
        while let Ok(n) = r.read(&mut buf) {
            if n == 0 {
                break;
            }
            kept.extend_from_slice(&buf[..n]);
            if kept.len() > 2 * OUTPUT_CAP {
                kept.drain(..kept.len() - OUTPUT_CAP);
            }
        }
        if kept.len() > OUTPUT_CAP {
            kept.drain(..kept.len() - OUTPUT_CAP);
        }
        let _ = tx.send(kept);
    });
    rx
}

/// The end of a program's output: its last 12 non-empty lines.
fn last_lines(output: &str) -> String {
    let lines: Vec<&str> = output.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(12)..].join("\n")
}

/// Runs `cmd` to completion, stopping it after `limit`. Its output goes to stderr if the
/// reporter shows tool output, else it is captured and the end of it is put in the error on
/// failure.
pub(crate) fn run(
    cmd: &mut Command,
    limit: Duration,
    progress: &dyn Progress,
) -> Result<(), DataError> {
    run_output(cmd, limit, progress.show_tool_output()).map(|_| ())
}

/// Runs `cmd` like [`run`] and returns its standard output (captured unless `show`).
pub(crate) fn run_output(
    cmd: &mut Command,
    limit: Duration,
    show: bool,
) -> Result<String, DataError> {
    let ran = run_limited(cmd, limit, show)?;
    match ran.status {
        Some(s) if s.success() => Ok(ran.stdout),
        Some(s) => Err(DataError::Tool {
            command: ran.command,
            status: s.to_string(),
            output: ran.tail,
        }),
        None => Err(DataError::Timeout {
            command: ran.command,
            seconds: limit.as_secs(),
            output: ran.tail,
        }),
    }
}

/// A program that ran to its end (or was stopped).
pub(crate) struct Ran {
    /// The command line.
    pub(crate) command: String,
    /// How it ended; `None` if it overran its time limit and was stopped.
    pub(crate) status: Option<ExitStatus>,
    /// Its standard output (captured, at most [`OUTPUT_CAP`] bytes).
    pub(crate) stdout: String,
    /// The end of its output, both streams: its last 12 non-empty lines.
    pub(crate) tail: String,
}

/// Runs `cmd` to completion, stopping it after `limit`, and tells how it ended (output
/// captured unless `show`); only a failure to start or wait for it is an error.
pub(crate) fn run_limited(
    cmd: &mut Command,
    limit: Duration,
    show: bool,
) -> Result<Ran, DataError> {
    let command = describe(cmd);
    cmd.stdin(Stdio::null());
    if show {
        cmd.stdout(Stdio::from(io::stderr()))
            .stderr(Stdio::inherit());
    } else {
        cmd.stdout(Stdio::piped()).stderr(Stdio::piped());
    }
    let mut child = cmd.spawn().map_err(|e| DataError::Io {
        context: format!("running `{command}`"),
        source: e,
    })?;
    let out = child.stdout.take().map(collect);
    let err = child.stderr.take().map(collect);
    let status = wait_limited(child, limit).map_err(|e| DataError::Io {
        context: format!("waiting for `{command}`"),
        source: e,
    })?;
    // A program's own children may keep the pipes open after it was stopped: wait a little.
    let grace = Duration::from_secs(if status.is_some() { 30 } else { 2 });
    let take = |rx: Option<mpsc::Receiver<Vec<u8>>>| {
        rx.and_then(|rx| rx.recv_timeout(grace).ok())
            .map(|b| String::from_utf8_lossy(&b).into_owned())
            .unwrap_or_default()
    };
    let stdout = take(out);
    let mut text = stdout.clone();
    text.push_str(&take(err));
    Ok(Ran {
        command,
        status,
        stdout,
        tail: last_lines(&text),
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
    fn extracts_from_zip() {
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
    }

    #[test]
    fn missing_tool_is_none() {
        assert!(Tool::find(&[&["omokage-no-such-program-xyz"]]).is_none());
    }

    #[test]
    fn overrunning_programs_are_stopped() {
        let started = Instant::now();
        let mut cmd = Command::new("sh");
        cmd.args(["-c", "echo started; sleep 30"]);
        let err = run_output(&mut cmd, Duration::from_secs(1), false).unwrap_err();
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "{:?}",
            started.elapsed()
        );
        let msg = err.to_string();
        assert!(matches!(err, DataError::Timeout { .. }), "{msg}");
        assert!(
            msg.contains("did not finish within 1 s") && msg.ends_with("started"),
            "{msg}"
        );

        let mut cmd = Command::new("sh");
        cmd.args(["-c", "echo out; echo bad >&2; exit 3"]);
        let msg = run_output(&mut cmd, Duration::from_secs(30), false)
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("exit status: 3") && msg.ends_with("out\nbad"),
            "{msg}"
        );
        let mut cmd = Command::new("sh");
        cmd.args(["-c", "echo fine"]);
        assert_eq!(
            run_output(&mut cmd, Duration::from_secs(30), false).unwrap(),
            "fine\n"
        );
    }

    #[test]
    fn endless_output_is_capped() {
        // `yes` writes without end: memory stays bounded and the limit stops it.
        let mut cmd = Command::new("yes");
        let err = run_output(&mut cmd, Duration::from_millis(500), false).unwrap_err();
        let DataError::Timeout { output, .. } = err else {
            panic!("{err}")
        };
        assert_eq!(output.lines().count(), 12);
    }
}
