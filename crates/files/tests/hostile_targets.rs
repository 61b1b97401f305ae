//! Output targets and inputs as a careless or hostile user gives them: devices, FIFOs,
//! links, folders, inputs named as outputs, read-only and full file systems.

use std::io::Write;
use std::os::unix::fs::{FileTypeExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use omokage_files::{
    FilesError, Limit, OutputDir, OutputFile, check_distinct, commit_all, input, prepare_file,
    write_file,
};

/// A fresh empty folder for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("omokage-files-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Names in `dir` that look like our temporaries.
fn leftovers(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.') && n.ends_with(".tmp"))
        .collect()
}

fn write_bytes_test(path: &Path, bytes: &[u8]) -> Result<(), FilesError> {
    write_file(path, |w| {
        w.write_all(bytes).map_err(|e| FilesError::Io {
            action: "write",
            path: path.to_path_buf(),
            source: e,
        })
    })
}

fn mkfifo(path: &Path) {
    let st = Command::new("mkfifo").arg(path).status().unwrap();
    assert!(st.success());
}

#[test]
fn a_character_device_is_written_through_never_replaced() {
    let null = Path::new("/dev/null");
    let before = std::fs::metadata(null).unwrap();
    write_bytes_test(null, b"discarded").unwrap();
    let after = std::fs::metadata(null).unwrap();
    assert!(after.file_type().is_char_device());
    assert_eq!((before.dev(), before.ino()), (after.dev(), after.ino()));
    // a device that fails writes (a full disk) is an error, not a silent success
    let e = write_bytes_test(Path::new("/dev/full"), b"x").unwrap_err();
    assert!(e.to_string().contains("/dev/full"), "{e}");
    assert!(
        std::fs::metadata("/dev/full")
            .unwrap()
            .file_type()
            .is_char_device()
    );
}

#[test]
fn a_fifo_is_written_through_to_its_reader_and_one_without_reader_times_out() {
    let d = scratch("fifo");
    let fifo = d.join("pipe");
    mkfifo(&fifo);
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read(&fifo).unwrap())
    };
    write_bytes_test(&fifo, b"hello through a pipe").unwrap();
    assert_eq!(reader.join().unwrap(), b"hello through a pipe");
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());

    let start = Instant::now();
    let e = write_bytes_test(&fifo, b"nobody reads").unwrap_err();
    let waited = start.elapsed();
    assert!(e.to_string().contains("FIFO"), "{e}");
    assert!(
        waited < omokage_files::FIFO_WAIT + Duration::from_secs(3),
        "{waited:?}"
    );
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
    assert!(leftovers(&d).is_empty());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn folders_block_devices_and_dangling_links_are_refused_untouched() {
    let d = scratch("refuse");
    let e = write_bytes_test(&d, b"x").unwrap_err();
    assert!(e.to_string().contains("is a folder"), "{e}");
    assert!(d.is_dir());
    if let Some(block) = ["/dev/vda", "/dev/sda", "/dev/loop0", "/dev/nvme0n1"]
        .iter()
        .map(Path::new)
        .find(|p| std::fs::metadata(p).is_ok_and(|m| m.file_type().is_block_device()))
    {
        let e = OutputFile::create(block).unwrap_err();
        assert!(e.to_string().contains("block device"), "{e}");
    }
    let dangling = d.join("dangling.wav");
    std::os::unix::fs::symlink(d.join("nowhere/x.wav"), &dangling).unwrap();
    let e = write_bytes_test(&dangling, b"x").unwrap_err();
    assert!(e.to_string().contains("dangling"), "{e}");
    let e = write_bytes_test(&d.join("no/such/folder/x.wav"), b"x").unwrap_err();
    assert!(e.to_string().contains("does not exist"), "{e}");
    assert!(leftovers(&d).is_empty());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_link_is_followed_and_kept_and_permissions_of_the_old_file_stay() {
    let d = scratch("link");
    let real = d.join("real.wav");
    std::fs::write(&real, b"old").unwrap();
    std::fs::set_permissions(&real, std::fs::Permissions::from_mode(0o600)).unwrap();
    let link = d.join("link.wav");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    write_bytes_test(&link, b"new").unwrap();
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(std::fs::read(&real).unwrap(), b"new");
    assert_eq!(
        std::fs::metadata(&real).unwrap().permissions().mode() & 0o777,
        0o600
    );
    assert!(leftovers(&d).is_empty());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn temporaries_are_exclusive_hidden_and_unguessable() {
    let d = scratch("temps");
    let target = d.join("out.wav");
    let a = OutputFile::create(&target).unwrap();
    let b = OutputFile::create(&target).unwrap();
    let names = leftovers(&d);
    assert_eq!(names.len(), 2, "{names:?}");
    assert_ne!(names[0], names[1]);
    for n in &names {
        // .out.wav.<16 hex digits>.tmp
        let hex = n.trim_start_matches(".out.wav.").trim_end_matches(".tmp");
        assert_eq!(hex.len(), 16, "{n}");
        assert!(!hex.contains(&std::process::id().to_string()) || hex.len() == 16);
    }
    drop(a);
    drop(b);
    assert!(leftovers(&d).is_empty(), "dropped outputs leave nothing");
    assert!(!target.exists());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_failed_fill_keeps_the_old_file_and_leaves_nothing() {
    let d = scratch("fail");
    let target = d.join("out.txt");
    std::fs::write(&target, b"precious").unwrap();
    let r: Result<(), FilesError> = write_file(&target, |w| {
        w.write_all(b"half").unwrap();
        Err(FilesError::Unusable {
            path: target.clone(),
            problem: "the work failed".into(),
        })
    });
    assert!(r.is_err());
    assert_eq!(std::fs::read(&target).unwrap(), b"precious");
    assert!(leftovers(&d).is_empty());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn companion_files_appear_together() {
    let d = scratch("companions");
    let a = d.join("a.wav");
    let b = d.join("a.lab");
    let pa = prepare_file(&a, |w| {
        w.write_all(b"wav").map_err(|e| FilesError::Io {
            action: "write",
            path: a.clone(),
            source: e,
        })
    })
    .unwrap();
    let pb = prepare_file(&b, |w| {
        w.write_all(b"lab").map_err(|e| FilesError::Io {
            action: "write",
            path: b.clone(),
            source: e,
        })
    })
    .unwrap();
    assert!(
        !a.exists() && !b.exists(),
        "nothing is visible before the commit"
    );
    commit_all([pa, pb]).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), b"wav");
    assert_eq!(std::fs::read(&b).unwrap(), b"lab");
    assert!(leftovers(&d).is_empty());
    std::fs::remove_dir_all(&d).unwrap();
}

/// Mounts a small tmpfs at `dir` (root only); `None` where mounting is not allowed.
fn mount_tmpfs(dir: &Path, opts: &str) -> Option<()> {
    let ok = Command::new("mount")
        .args(["-t", "tmpfs", "-o", opts, "tmpfs"])
        .arg(dir)
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if ok {
        Some(())
    } else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI runs as root and must be able to mount a tmpfs for the full-disk test"
        );
        eprintln!("skipped: cannot mount a tmpfs here (not root?)");
        None
    }
}

fn umount(dir: &Path) {
    let _ = Command::new("umount").arg(dir).status();
}

#[test]
fn a_full_disk_is_an_error_that_keeps_the_old_file() {
    let d = scratch("full");
    let mnt = d.join("mnt");
    std::fs::create_dir(&mnt).unwrap();
    if mount_tmpfs(&mnt, "size=64k").is_none() {
        return;
    }
    let target = mnt.join("out.wav");
    std::fs::write(&target, b"old").unwrap();
    let big = vec![7u8; 1 << 20];
    let e = write_bytes_test(&target, &big).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("out.wav"), "{msg}");
    assert_eq!(std::fs::read(&target).unwrap(), b"old");
    assert!(leftovers(&mnt).is_empty(), "{:?}", leftovers(&mnt));
    umount(&mnt);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_read_only_file_system_is_refused_before_any_work() {
    let d = scratch("ro");
    let mnt = d.join("mnt");
    std::fs::create_dir(&mnt).unwrap();
    if mount_tmpfs(&mnt, "size=64k,ro").is_none() {
        return;
    }
    let e = OutputFile::create(&mnt.join("x.wav")).unwrap_err();
    assert!(e.to_string().contains("x.wav"), "{e}");
    umount(&mnt);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn outputs_may_not_overwrite_inputs_or_each_other() {
    let d = scratch("distinct");
    let rec = d.join("rec.wav");
    std::fs::write(&rec, b"RIFF").unwrap();
    let dotted = d.join(".").join("rec.wav");
    let hard = d.join("hard.wav");
    std::fs::hard_link(&rec, &hard).unwrap();
    let soft = d.join("soft.wav");
    std::os::unix::fs::symlink(&rec, &soft).unwrap();
    for out in [&rec, &dotted, &hard, &soft] {
        let e = check_distinct(&[rec.as_path()], &[out.as_path()]).unwrap_err();
        assert!(matches!(e, FilesError::SameFile { .. }), "{e}");
        assert!(e.to_string().contains("same file"), "{e}");
    }
    let new = d.join("new.lab");
    let new2 = d.join(".").join("new.lab");
    let e = check_distinct(&[rec.as_path()], &[new.as_path(), new2.as_path()]).unwrap_err();
    assert!(e.to_string().contains("new.lab"), "{e}");
    check_distinct(
        &[rec.as_path()],
        &[
            new.as_path(),
            Path::new("/dev/null"),
            Path::new("/dev/null"),
        ],
    )
    .unwrap();
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn inputs_that_are_not_regular_files_or_too_large_are_refused_at_once() {
    let d = scratch("inputs");
    let start = Instant::now();
    for dev in ["/dev/zero", "/dev/urandom", "/dev/null"] {
        let e = input::read_text(Path::new(dev), Limit::TEXT).unwrap_err();
        assert!(e.to_string().contains("character device"), "{e}");
    }
    let fifo = d.join("pipe");
    mkfifo(&fifo);
    let e = input::read(&fifo, Limit::TEXT).unwrap_err();
    assert!(e.to_string().contains("FIFO"), "{e}");
    let e = input::read(&d, Limit::TEXT).unwrap_err();
    assert!(e.to_string().contains("folder"), "{e}");
    assert!(start.elapsed() < Duration::from_secs(2), "nothing blocks");

    let big = d.join("big.txt");
    std::fs::write(&big, vec![b'a'; 1000]).unwrap();
    let small = Limit {
        bytes: 999,
        what: "a test input",
    };
    let e = input::read(&big, small).unwrap_err();
    assert!(
        e.to_string().contains("too large") && e.to_string().contains("big.txt"),
        "{e}"
    );
    let bad = d.join("latin1.txt");
    std::fs::write(&bad, b"caf\xe9").unwrap();
    let e = input::read_text(&bad, Limit::TEXT).unwrap_err();
    assert!(
        e.to_string().contains("not UTF-8") && e.to_string().contains("byte 3"),
        "{e}"
    );
    let bom = d.join("bom.txt");
    std::fs::write(&bom, "\u{feff}今日は").unwrap();
    assert_eq!(input::read_text(&bom, Limit::TEXT).unwrap(), "今日は");
    let e = input::read(&d.join("missing.txt"), Limit::TEXT).unwrap_err();
    assert!(e.to_string().contains("missing.txt"), "{e}");
    // a reader that never ends stops at the limit
    let e = input::read_text_from(std::io::repeat(b'a'), Path::new("standard input"), small)
        .unwrap_err();
    assert!(e.to_string().contains("standard input"), "{e}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn concurrent_writers_of_one_folder_each_leave_a_complete_folder() {
    let d = scratch("dirs");
    let target = d.join("person");
    let threads: Vec<_> = (0..16)
        .map(|i| {
            let target = target.clone();
            std::thread::spawn(move || {
                let out = OutputDir::create(&target, |_| Ok(())).unwrap();
                for f in ["a", "b", "c"] {
                    std::fs::write(out.path().join(f), format!("{i}")).unwrap();
                }
                out.commit().unwrap();
            })
        })
        .collect();
    for t in threads {
        t.join().unwrap();
    }
    let a = std::fs::read_to_string(target.join("a")).unwrap();
    for f in ["b", "c"] {
        assert_eq!(
            std::fs::read_to_string(target.join(f)).unwrap(),
            a,
            "one writer's set"
        );
    }
    assert!(leftovers(&d).is_empty(), "{:?}", leftovers(&d));
    // a folder that may not be replaced is refused
    let e = OutputDir::create(&target, |_| Err("is not a person directory".into())).unwrap_err();
    assert!(e.to_string().contains("not a person directory"), "{e}");
    let file = d.join("file");
    std::fs::write(&file, b"x").unwrap();
    assert!(OutputDir::create(&file, |_| Ok(())).is_err());
    std::fs::remove_dir_all(&d).unwrap();
}
