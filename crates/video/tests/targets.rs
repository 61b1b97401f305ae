//! Output targets as a careless or hostile user gives them, for every writer of this crate
//! (MP4, GIF, single PNG, PNG sequence): `/dev/null`, a FIFO with a reader, a symbolic link,
//! a folder, a read-only and a full file system, an interruption by SIGTERM. Nothing is
//! destroyed and no temporary is left behind.

mod common;

use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::scratch;
use omokage_video::{
    GifWriter, Mp4Writer, PngSequenceWriter, RateControl, VideoConfig, VideoError, png_frame_name,
    write_png,
};

const W: u32 = 64;
const H: u32 = 48;

/// Frame `k` of noise (incompressible, so a few frames fill a small file system).
fn noise(k: u32) -> Vec<u8> {
    let mut s = 0x9e37_79b9_7f4a_7c15u64 ^ u64::from(k);
    (0..W * H * 4)
        .map(|i| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            if i % 4 == 3 { 255 } else { (s >> 24) as u8 }
        })
        .collect()
}

/// The writers under test, each writing `frames` frames to `path`.
#[derive(Clone, Copy, Debug)]
enum Kind {
    Mp4,
    Gif,
    Png,
}

const FILE_KINDS: [Kind; 3] = [Kind::Mp4, Kind::Gif, Kind::Png];

fn write(kind: Kind, path: &Path, frames: u32) -> Result<(), VideoError> {
    match kind {
        Kind::Mp4 => {
            let config = VideoConfig {
                rate: RateControl::ConstantQp(20),
                ..VideoConfig::new(W, H, 25)
            };
            let mut w = Mp4Writer::create(path, config, None)?;
            for k in 0..frames {
                w.push_frame(&noise(k))?;
            }
            w.finish().map(|_| ())
        }
        Kind::Gif => {
            let mut w = GifWriter::create(path, W, H, 25)?;
            for k in 0..frames {
                w.push_frame(&noise(k))?;
            }
            w.finish().map(|_| ())
        }
        Kind::Png => write_png(path, &noise(frames), W, H),
    }
}

fn sequence(dir: &Path, frames: u32) -> Result<u64, VideoError> {
    let mut w = PngSequenceWriter::create(dir, W, H)?;
    for k in 0..frames {
        w.push_frame(&noise(k))?;
    }
    w.finish()
}

/// The magic bytes each kind of file starts with (MP4: `ftyp` after the box size).
fn looks_right(kind: Kind, bytes: &[u8]) -> bool {
    match kind {
        Kind::Mp4 => bytes.get(4..8) == Some(b"ftyp"),
        Kind::Gif => bytes.starts_with(b"GIF89a"),
        Kind::Png => bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
    }
}

/// Hidden names in `dir` (our temporaries start with a dot).
fn hidden(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect()
}

fn mkfifo(path: &Path) {
    let ok = Command::new("mkfifo")
        .arg(path)
        .status()
        .is_ok_and(|s| s.success());
    assert!(ok, "mkfifo failed for {}", path.display());
}

#[test]
fn dev_null_is_written_through_and_stays_a_device() {
    let null = Path::new("/dev/null");
    let before = std::fs::metadata(null).unwrap();
    for kind in FILE_KINDS {
        write(kind, null, 3).unwrap_or_else(|e| panic!("{kind:?}: {e}"));
        let after = std::fs::metadata(null).unwrap();
        assert!(after.file_type().is_char_device(), "{kind:?}");
        assert_eq!((before.dev(), before.ino()), (after.dev(), after.ino()));
    }
    // a sequence needs a folder: /dev/null is refused and untouched
    let e = sequence(null, 2).unwrap_err();
    assert!(e.to_string().contains("/dev/null"), "{e}");
    assert!(
        std::fs::metadata(null)
            .unwrap()
            .file_type()
            .is_char_device()
    );
    // a device that refuses the bytes is an error naming it
    let e = write(Kind::Gif, Path::new("/dev/full"), 2).unwrap_err();
    assert!(e.to_string().contains("/dev/full"), "{e}");
}

#[test]
fn a_fifo_with_a_reader_gets_the_whole_file_and_stays_a_fifo() {
    let d = scratch("targets-fifo");
    for kind in FILE_KINDS {
        let fifo = d.join(format!("pipe-{kind:?}"));
        mkfifo(&fifo);
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read(&fifo).unwrap())
        };
        write(kind, &fifo, 3).unwrap_or_else(|e| panic!("{kind:?}: {e}"));
        let got = reader.join().unwrap();
        assert!(
            looks_right(kind, &got),
            "{kind:?}: {:?}",
            &got[..got.len().min(12)]
        );
        assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
    }
    // without a reader the write gives up with a message instead of hanging
    let fifo = d.join("nobody-reads");
    mkfifo(&fifo);
    let start = Instant::now();
    let e = write(Kind::Png, &fifo, 1).unwrap_err();
    assert!(e.to_string().contains("FIFO"), "{e}");
    assert!(start.elapsed() < omokage_files::FIFO_WAIT + Duration::from_secs(5));
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
    assert!(hidden(&d).is_empty(), "{:?}", hidden(&d));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_link_is_followed_and_kept() {
    let d = scratch("targets-link");
    for kind in FILE_KINDS {
        let real = d.join(format!("real-{kind:?}"));
        std::fs::write(&real, b"old").unwrap();
        let link = d.join(format!("link-{kind:?}"));
        std::os::unix::fs::symlink(&real, &link).unwrap();
        write(kind, &link, 2).unwrap_or_else(|e| panic!("{kind:?}: {e}"));
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert!(
            looks_right(kind, &std::fs::read(&real).unwrap()),
            "{kind:?}"
        );
    }
    // a link to a folder of earlier frames: the folder is replaced, the link stays
    let frames = d.join("frames-real");
    sequence(&frames, 3).unwrap();
    let link = d.join("frames-link");
    std::os::unix::fs::symlink(&frames, &link).unwrap();
    assert_eq!(sequence(&link, 2).unwrap(), 2);
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    let mut names: Vec<_> = std::fs::read_dir(&frames)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(names, [png_frame_name(0), png_frame_name(1)]);
    // a dangling link is refused
    let dangling = d.join("dangling.mp4");
    std::os::unix::fs::symlink(d.join("nowhere/x.mp4"), &dangling).unwrap();
    let e = write(Kind::Mp4, &dangling, 1).unwrap_err();
    assert!(e.to_string().contains("dangling"), "{e}");
    assert!(hidden(&d).is_empty(), "{:?}", hidden(&d));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_folder_is_never_replaced_by_a_file_and_a_foreign_folder_never_by_frames() {
    let d = scratch("targets-folder");
    let folder = d.join("folder");
    std::fs::create_dir(&folder).unwrap();
    std::fs::write(folder.join("keep.txt"), b"mine").unwrap();
    for kind in FILE_KINDS {
        let e = write(kind, &folder, 1).unwrap_err();
        assert!(e.to_string().contains("folder"), "{kind:?}: {e}");
    }
    let e = sequence(&folder, 2).unwrap_err();
    assert!(matches!(e, VideoError::DirNotEmpty(_)), "{e}");
    // a folder that gets a foreign file while the frames are rendered is not replaced either
    let frames = d.join("frames");
    let mut w = PngSequenceWriter::create(&frames, W, H).unwrap();
    w.push_frame(&noise(0)).unwrap();
    std::fs::create_dir(&frames).unwrap();
    std::fs::write(frames.join("notes.txt"), b"written meanwhile").unwrap();
    let e = w.finish().unwrap_err();
    assert!(matches!(e, VideoError::DirNotEmpty(_)), "{e}");
    assert_eq!(
        std::fs::read(frames.join("notes.txt")).unwrap(),
        b"written meanwhile"
    );
    assert_eq!(std::fs::read(folder.join("keep.txt")).unwrap(), b"mine");
    assert!(hidden(&d).is_empty(), "{:?}", hidden(&d));
    std::fs::remove_dir_all(&d).unwrap();
}

/// Mounts a small tmpfs at `dir` (root only); `None` where mounting is not allowed, which
/// fails under CI.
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
fn a_full_file_system_keeps_the_old_outputs_and_leaves_no_temporaries() {
    let d = scratch("targets-full");
    let mnt = d.join("mnt");
    std::fs::create_dir(&mnt).unwrap();
    if mount_tmpfs(&mnt, "size=96k").is_none() {
        return;
    }
    let result = std::panic::catch_unwind(|| {
        for kind in FILE_KINDS {
            let target = mnt.join(format!("out-{kind:?}"));
            std::fs::write(&target, b"old").unwrap();
            // 100 noise frames, or one 512 x 512 noise PNG: far more than 96 KiB
            let e = match kind {
                Kind::Png => write_png(&target, &noise_big(), 512, 512).unwrap_err(),
                _ => write(kind, &target, 100).unwrap_err(),
            };
            assert!(
                e.to_string().contains(&format!("out-{kind:?}")),
                "{kind:?}: {e}"
            );
            assert_eq!(std::fs::read(&target).unwrap(), b"old", "{kind:?}");
            assert!(hidden(&mnt).is_empty(), "{kind:?}: {:?}", hidden(&mnt));
        }
        let frames = mnt.join("frames");
        std::fs::create_dir(&frames).unwrap();
        std::fs::write(frames.join(png_frame_name(0)), b"old frame").unwrap();
        let e = sequence(&frames, 40).unwrap_err();
        assert!(e.to_string().contains("frames"), "{e}");
        assert_eq!(
            std::fs::read(frames.join(png_frame_name(0))).unwrap(),
            b"old frame"
        );
        assert!(hidden(&mnt).is_empty(), "{:?}", hidden(&mnt));
    });
    umount(&mnt);
    std::fs::remove_dir_all(&d).unwrap();
    if let Err(p) = result {
        std::panic::resume_unwind(p);
    }
}

/// A 512 x 512 noise image (1 MiB of RGBA, about as large as a PNG).
fn noise_big() -> Vec<u8> {
    let mut s = 0x1234_5678_9abc_def1u64;
    (0..512 * 512 * 4)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 24) as u8
        })
        .collect()
}

#[test]
fn a_read_only_file_system_is_refused_before_any_frame() {
    let d = scratch("targets-ro");
    let mnt = d.join("mnt");
    std::fs::create_dir(&mnt).unwrap();
    if mount_tmpfs(&mnt, "size=64k,ro").is_none() {
        return;
    }
    let result = std::panic::catch_unwind(|| {
        let e = Mp4Writer::create(mnt.join("x.mp4"), VideoConfig::new(W, H, 25), None).unwrap_err();
        assert!(e.to_string().contains("x.mp4"), "{e}");
        let e = GifWriter::create(mnt.join("x.gif"), W, H, 25).unwrap_err();
        assert!(e.to_string().contains("x.gif"), "{e}");
        let e = write_png(mnt.join("x.png"), &noise(0), W, H).unwrap_err();
        assert!(e.to_string().contains("x.png"), "{e}");
        let e = PngSequenceWriter::create(mnt.join("frames"), W, H).unwrap_err();
        assert!(e.to_string().contains("frames"), "{e}");
    });
    umount(&mnt);
    std::fs::remove_dir_all(&d).unwrap();
    if let Err(p) = result {
        std::panic::resume_unwind(p);
    }
}

/// The child side of [`sigterm_removes_the_gif_and_png_temporaries`]: started by the test
/// with `OMOKAGE_VIDEO_CHILD_DIR` set, it starts a GIF and a PNG sequence in that folder,
/// says so on stdout and waits to be killed.
#[test]
#[ignore = "run by sigterm_removes_the_gif_and_png_temporaries as a child process"]
fn child_writes_until_killed() {
    let Some(dir) = std::env::var_os("OMOKAGE_VIDEO_CHILD_DIR").map(PathBuf::from) else {
        return;
    };
    omokage_files::remove_temporaries_on_signal().unwrap();
    let mut gif = GifWriter::create(dir.join("talk.gif"), W, H, 25).unwrap();
    let mut seq = PngSequenceWriter::create(dir.join("frames"), W, H).unwrap();
    for k in 0..20 {
        gif.push_frame(&noise(k)).unwrap();
        seq.push_frame(&noise(k)).unwrap();
    }
    println!("OMOKAGE-CHILD-READY");
    use std::io::Write;
    std::io::stdout().flush().unwrap();
    std::thread::sleep(Duration::from_secs(60));
    drop((gif, seq));
}

#[test]
fn sigterm_removes_the_gif_and_png_temporaries() {
    use std::io::{BufRead, BufReader};
    let d = scratch("targets-signal");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "child_writes_until_killed",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("OMOKAGE_VIDEO_CHILD_DIR", &d)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let mut ready = false;
    for line in BufReader::new(stdout).lines() {
        let line = line.unwrap();
        if line.contains("OMOKAGE-CHILD-READY") {
            ready = true;
            break;
        }
    }
    assert!(ready, "the child never got going");
    let during = hidden(&d);
    assert_eq!(
        during.len(),
        2,
        "the GIF and the sequence temporaries: {during:?}"
    );
    let killed = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = child.wait().unwrap();
    assert!(!status.success(), "{status:?}");
    assert!(hidden(&d).is_empty(), "left behind: {:?}", hidden(&d));
    assert!(std::fs::read_dir(&d).unwrap().next().is_none());
    std::fs::remove_dir_all(&d).unwrap();
}
