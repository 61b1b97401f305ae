//! PNG files read and written by `read_png` / `write_png` as a careless or hostile user
//! gives them: truncated at every point, damaged, claiming huge sizes, not regular files;
//! outputs to devices, folders and links.

use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use omokage_render::{RenderError, encode_png, read_png, write_png};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("omokage-render-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small image with some detail, as PNG bytes.
fn sample_png() -> (Vec<u8>, Vec<u8>) {
    let (w, h) = (23u32, 17u32);
    let rgba: Vec<u8> = (0..w * h * 4).map(|i| (i * 37 % 251) as u8).collect();
    (encode_png(w, h, &rgba).unwrap(), rgba)
}

/// CRC-32 (ISO-HDLC) as PNG chunks use it.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 == 1 {
                (c >> 1) ^ 0xEDB8_8320
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// `png` with its IHDR width and height replaced (and the CRC fixed).
fn with_size(png: &[u8], width: u32, height: u32) -> Vec<u8> {
    let mut x = png.to_vec();
    // signature (8), IHDR length (4), "IHDR" (4), width, height
    x[16..20].copy_from_slice(&width.to_be_bytes());
    x[20..24].copy_from_slice(&height.to_be_bytes());
    let crc = crc32(&x[12..29]);
    x[29..33].copy_from_slice(&crc.to_be_bytes());
    x
}

fn refused(path: &Path) -> String {
    let start = Instant::now();
    let e = match read_png(path) {
        Ok(t) => panic!("{} read as {}x{}", path.display(), t.width(), t.height()),
        Err(e) => e.to_string(),
    };
    assert!(
        start.elapsed() < Duration::from_secs(5),
        "{}",
        path.display()
    );
    let name = path.file_name().unwrap().to_string_lossy();
    assert!(
        e.contains(&*name),
        "the message does not name the file: {e}"
    );
    e
}

#[test]
fn a_png_read_back_is_exact() {
    let d = scratch("exact");
    let (png, rgba) = sample_png();
    let p = d.join("ok.png");
    std::fs::write(&p, &png).unwrap();
    let t = read_png(&p).unwrap();
    assert_eq!((t.width(), t.height()), (23, 17));
    assert_eq!(t.rgba(), &rgba[..]);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn every_truncation_and_damage_is_refused_naming_the_file() {
    let d = scratch("cut");
    let (png, _) = sample_png();
    let mut cuts = 0;
    // every fourth cut point, and every one in the last chunks (IDAT's end, IEND)
    for cut in (0..png.len()).filter(|c| c % 4 == 0 || c + 40 > png.len()) {
        let p = d.join(format!("cut-{cut:04}.png"));
        std::fs::write(&p, &png[..cut]).unwrap();
        let e = refused(&p);
        // past the header, a cut is called what it is
        if cut > 33 {
            assert!(e.contains("truncated"), "{e}");
        }
        cuts += 1;
    }
    eprintln!("{cuts} truncations refused");
    // single flipped bits: caught by the chunk CRCs or the decoder, never a panic
    let mut s = 12345u64;
    let mut damaged = 0;
    for i in 0..200 {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        let mut x = png.clone();
        let at = 8 + (s as usize % (x.len() - 8));
        x[at] ^= 1 << ((s >> 40) % 8);
        let p = d.join(format!("flip-{i:03}.png"));
        std::fs::write(&p, &x).unwrap();
        if read_png(&p).is_err() {
            damaged += 1;
            refused(&p);
        }
    }
    eprintln!("{damaged} of 200 one-bit damages refused");
    assert!(damaged >= 190, "{damaged}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn sizes_the_file_cannot_hold_are_refused_before_decoding() {
    let d = scratch("huge");
    let (png, _) = sample_png();
    // above the texture limit
    let p = d.join("wide.png");
    std::fs::write(&p, with_size(&png, 20_000, 10)).unwrap();
    assert!(matches!(
        read_png(&p),
        Err(RenderError::InvalidTextureSize { width: 20_000, .. })
    ));
    // within the limit, but a few hundred bytes cannot inflate to a gigabyte
    let p = d.join("bomb.png");
    std::fs::write(&p, with_size(&png, 16_384, 16_384)).unwrap();
    let start = Instant::now();
    let e = refused(&p);
    assert!(e.contains("compressed data"), "{e}");
    assert!(
        start.elapsed() < Duration::from_secs(1),
        "{:?}",
        start.elapsed()
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn inputs_that_are_not_regular_files_are_refused_at_once() {
    let d = scratch("special");
    for dev in ["/dev/zero", "/dev/null"] {
        let e = refused(Path::new(dev));
        assert!(e.contains("character device"), "{e}");
    }
    let fifo = d.join("pipe.png");
    let ok = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success());
    assert!(ok);
    assert!(refused(&fifo).contains("FIFO"));
    let folder = d.join("folder.png");
    std::fs::create_dir(&folder).unwrap();
    assert!(refused(&folder).contains("folder"));
    assert!(refused(&d.join("missing.png")).contains("missing.png"));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn write_png_goes_through_devices_follows_links_and_refuses_folders() {
    let d = scratch("write");
    write_png("/dev/null", 2, 2, &[9; 16]).unwrap();
    assert!(
        std::fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device()
    );
    let real = d.join("real.png");
    std::fs::write(&real, b"old").unwrap();
    let link = d.join("link.png");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    write_png(&link, 2, 2, &[9; 16]).unwrap();
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(read_png(&real).unwrap().rgba(), &[9; 16]);
    let folder = d.join("folder.png");
    std::fs::create_dir(&folder).unwrap();
    std::fs::write(folder.join("inside"), b"kept").unwrap();
    let e = write_png(&folder, 2, 2, &[9; 16]).unwrap_err();
    assert!(e.to_string().contains("folder"), "{e}");
    assert_eq!(std::fs::read(folder.join("inside")).unwrap(), b"kept");
    let hidden: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "{hidden:?}");
    std::fs::remove_dir_all(&d).unwrap();
}
