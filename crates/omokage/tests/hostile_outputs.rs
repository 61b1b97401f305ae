//! The binary's outputs and inputs as a careless or hostile user gives them: devices, FIFOs,
//! links, outputs naming inputs, endless inputs, interruptions. Nothing is destroyed, nothing
//! hangs, no temporary is left, and every refusal names the file and the problem.

mod common;

use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use common::{assert_fails, bin, run, tempdir};

/// Hidden temporaries in `dir`.
fn leftovers(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.') && n.contains(".tmp"))
        .collect()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn a_device_output_is_written_through_and_stays_a_device() {
    let d = tempdir("dev-out");
    let wav = d.join("x.wav");
    let before = std::fs::metadata("/dev/null").unwrap();
    let (ok, err) = run(&[
        "say",
        "テスト",
        "-o",
        s(&wav),
        "--timings",
        "/dev/null",
        "--f0",
        "/dev/null",
    ]);
    assert!(ok, "{err}");
    let after = std::fs::metadata("/dev/null").unwrap();
    assert!(after.file_type().is_char_device(), "/dev/null was replaced");
    assert_eq!(before.ino(), after.ino());
    assert!(std::fs::read(&wav).unwrap().starts_with(b"RIFF"));
    assert!(leftovers(&d).is_empty());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_fifo_output_gets_the_whole_wav_and_stays_a_fifo() {
    let d = tempdir("fifo-out");
    let fifo = d.join("pipe.wav");
    assert!(
        std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read(&fifo).unwrap())
    };
    let (ok, err) = run(&["say", "テスト", "-o", s(&fifo)]);
    assert!(ok, "{err}");
    let bytes = reader.join().unwrap();
    assert!(
        bytes.starts_with(b"RIFF") && bytes.len() > 10_000,
        "{} bytes",
        bytes.len()
    );
    // the RIFF size field is right: the header was completed before the bytes went out
    let riff = u32::from_le_bytes(bytes[4..8].try_into().unwrap()) as usize;
    assert_eq!(riff + 8, bytes.len());
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
    assert!(leftovers(&d).is_empty());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn outputs_that_name_an_input_or_each_other_are_refused_before_work() {
    let d = tempdir("same");
    let text = d.join("text.txt");
    std::fs::write(&text, "今日は。").unwrap();
    let a = d.join("a.wav");
    let (ok, err) = run(&["say", "テスト", "-o", s(&a), "--timings", s(&a)]);
    assert!(!ok);
    assert!(err.contains("same file") && err.contains("a.wav"), "{err}");
    assert!(!a.exists());
    let (ok, err) = run(&[
        "say",
        "--file",
        s(&text),
        "-o",
        s(&d.join("b.wav")),
        "--f0",
        s(&text),
    ]);
    assert!(!ok);
    assert!(
        err.contains("same file") && err.contains("text.txt"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&text).unwrap(), "今日は。");
    let link = d.join("link.txt");
    std::os::unix::fs::symlink(&text, &link).unwrap();
    let (ok, err) = run(&[
        "say",
        "--file",
        s(&text),
        "-o",
        s(&d.join("c.wav")),
        "--timings",
        s(&link),
    ]);
    assert!(!ok, "a link to the input is the input");
    assert!(err.contains("same file"), "{err}");
    assert_eq!(std::fs::read_to_string(&text).unwrap(), "今日は。");
    assert!(leftovers(&d).is_empty());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn endless_and_special_inputs_are_refused_at_once() {
    let start = Instant::now();
    let (ok, err) = run(&["text", "--file", "/dev/zero"]);
    assert!(!ok);
    assert!(
        err.contains("/dev/zero") && err.contains("not a regular file"),
        "{err}"
    );
    let d = tempdir("special-in");
    let fifo = d.join("text.fifo");
    assert!(
        std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let (ok, err) = run(&["text", "--file", s(&fifo)]);
    assert!(!ok);
    assert!(err.contains("FIFO"), "{err}");
    let (ok, err) = run(&["text", "--file", s(&d)]);
    assert!(!ok);
    assert!(err.contains("folder"), "{err}");
    assert!(start.elapsed() < Duration::from_secs(20), "nothing blocks");
    // standard input that never ends stops at the text limit
    let out = bin()
        .args(["text"])
        .stdin(std::fs::File::open("/dev/zero").unwrap())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("standard input") && err.contains("too large"),
        "{err}"
    );
    // a text file that is not UTF-8 names the byte
    let latin = d.join("latin1.txt");
    std::fs::write(&latin, b"abc\xe9").unwrap();
    assert_fails(
        &["say", "--file", s(&latin), "-o", s(&d.join("x.wav"))],
        "not UTF-8",
        &d.join("x.wav"),
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_link_output_writes_where_it_points_and_keeps_the_link() {
    let d = tempdir("link-out");
    let real = d.join("real.wav");
    std::fs::write(&real, b"old").unwrap();
    let link = d.join("link.wav");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    let (ok, err) = run(&["say", "テスト", "-o", s(&link)]);
    assert!(ok, "{err}");
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(std::fs::read(&real).unwrap().starts_with(b"RIFF"));
    let dangling = d.join("dangling.wav");
    std::os::unix::fs::symlink(d.join("missing/x.wav"), &dangling).unwrap();
    let (ok, err) = run(&["say", "テスト", "-o", s(&dangling)]);
    assert!(!ok);
    assert!(err.contains("dangling"), "{err}");
    assert!(leftovers(&d).is_empty());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn an_interrupted_video_leaves_no_temporary() {
    let d = tempdir("interrupt");
    let gif = d.join("long.gif");
    let text = "今日はいい天気ですね。散歩に行きませんか。".repeat(6);
    for signal in ["INT", "TERM"] {
        let mut child = bin()
            .args(["say", &text, "-o", s(&gif), "--size", "256"])
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        // wait until the temporary exists (the video is being written), then interrupt
        let start = Instant::now();
        while leftovers(&d).is_empty() && start.elapsed() < Duration::from_secs(120) {
            if child.try_wait().unwrap().is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(
            !leftovers(&d).is_empty(),
            "no temporary appeared while the GIF was written"
        );
        let kill = std::process::Command::new("kill")
            .args([format!("-{signal}"), child.id().to_string()])
            .status()
            .unwrap();
        assert!(kill.success());
        let status = child.wait().unwrap();
        assert!(!status.success(), "SIG{signal} ends the run");
        assert!(
            leftovers(&d).is_empty(),
            "after SIG{signal}: {:?}",
            leftovers(&d)
        );
        assert!(!gif.exists());
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn progress_to_a_log_is_whole_lines() {
    let d = tempdir("progress");
    let out = bin()
        .args(["say", "今日は。明日は。", "-o", s(&d.join("x.wav"))])
        .output()
        .unwrap();
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains('\r'), "{err:?}");
    for line in err.lines().filter(|l| l.contains("speaking")) {
        assert_eq!(line.matches("speaking").count(), 1, "{err:?}");
    }
    std::fs::remove_dir_all(&d).unwrap();
}
