//! Hostile photos: every EXIF orientation turned upright (measured against the upright
//! original), truncations at many offsets, CMYK, 16-bit, grey, palette and transparent
//! images, special files and decompression bombs. No panic, and every refusal names the file
//! and the problem.

use std::io::Cursor;
use std::path::{Path, PathBuf};

use image::{ExtendedColorType, ImageEncoder};
use omokage_generic_model::{GenericModel, View};
use omokage_person::{Photo, PhotoError, check, synthetic};

/// A small deterministic random generator (xorshift64*), so the suite is reproducible.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "omokage-hostile-photos-{name}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A TIFF (EXIF) block holding only the orientation tag; `big`: big-endian byte order.
fn exif_orientation(value: u16, big: bool) -> Vec<u8> {
    let u16b = |x: u16| {
        if big {
            x.to_be_bytes()
        } else {
            x.to_le_bytes()
        }
    };
    let u32b = |x: u32| {
        if big {
            x.to_be_bytes()
        } else {
            x.to_le_bytes()
        }
    };
    let mut b = Vec::new();
    b.extend_from_slice(if big { b"MM" } else { b"II" });
    b.extend_from_slice(&u16b(42));
    b.extend_from_slice(&u32b(8)); // first IFD
    b.extend_from_slice(&u16b(1)); // one entry
    b.extend_from_slice(&u16b(0x0112)); // Orientation
    b.extend_from_slice(&u16b(3)); // SHORT
    b.extend_from_slice(&u32b(1)); // count
    b.extend_from_slice(&u16b(value));
    b.extend_from_slice(&[0, 0]);
    b.extend_from_slice(&u32b(0)); // no next IFD
    b
}

/// The stored (camera) image of an upright `w x h` RGB image for EXIF orientation `o`,
/// following the standard's meaning of each value (where the stored 0th row and 0th column
/// are in the upright picture), independently of the decoder's implementation.
fn stored_from_upright(o: u16, up: &[u8], w: usize, h: usize) -> (usize, usize, Vec<u8>) {
    let (sw, sh) = if o >= 5 { (h, w) } else { (w, h) };
    let mut s = vec![0u8; sw * sh * 3];
    for y in 0..sh {
        for x in 0..sw {
            let (ux, uy) = match o {
                1 => (x, y),
                2 => (w - 1 - x, y),
                3 => (w - 1 - x, h - 1 - y),
                4 => (x, h - 1 - y),
                5 => (y, x),
                6 => (w - 1 - y, x),
                7 => (w - 1 - y, h - 1 - x),
                8 => (y, h - 1 - x),
                _ => unreachable!(),
            };
            let (d, u) = ((y * sw + x) * 3, (uy * w + ux) * 3);
            s[d..d + 3].copy_from_slice(&up[u..u + 3]);
        }
    }
    (sw, sh, s)
}

fn jpeg(w: usize, h: usize, rgb: &[u8], exif: Option<Vec<u8>>) -> Vec<u8> {
    let mut out = Vec::new();
    let mut enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 95);
    if let Some(e) = exif {
        enc.set_exif_metadata(e).unwrap();
    }
    enc.write_image(rgb, w as u32, h as u32, ExtendedColorType::Rgb8)
        .unwrap();
    out
}

fn png(
    w: usize,
    h: usize,
    data: &[u8],
    color: ExtendedColorType,
    exif: Option<Vec<u8>>,
) -> Vec<u8> {
    let mut out = Vec::new();
    let mut enc = image::codecs::png::PngEncoder::new(Cursor::new(&mut out));
    if let Some(e) = exif {
        enc.set_exif_metadata(e).unwrap();
    }
    enc.write_image(data, w as u32, h as u32, color).unwrap();
    out
}

fn mean_abs_diff(a: &[u8], b: &[u8]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(&x, &y)| (x as f64 - y as f64).abs())
        .sum::<f64>()
        / a.len() as f64
}

/// An upright test picture that no rotation or flip maps onto itself: a red ramp to the
/// right, a green ramp downward, a blue block in the top-left corner.
fn upright(w: usize, h: usize) -> Vec<u8> {
    let mut rgb = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        for x in 0..w {
            let blue = if x < w / 4 && y < h / 3 { 230 } else { 20 };
            rgb.extend_from_slice(&[(x * 255 / (w - 1)) as u8, (y * 255 / (h - 1)) as u8, blue]);
        }
    }
    rgb
}

#[test]
fn every_exif_orientation_is_turned_upright() {
    let (w, h) = (48usize, 32usize);
    let up = upright(w, h);
    for o in 1..=8u16 {
        let (sw, sh, stored) = stored_from_upright(o, &up, w, h);
        for (kind, bytes) in [
            (
                "jpeg",
                jpeg(sw, sh, &stored, Some(exif_orientation(o, o % 2 == 0))),
            ),
            (
                "png",
                png(
                    sw,
                    sh,
                    &stored,
                    ExtendedColorType::Rgb8,
                    Some(exif_orientation(o, o % 2 == 1)),
                ),
            ),
        ] {
            let photo = Photo::decode(&bytes, Path::new("phone.jpg")).unwrap();
            assert_eq!(
                (photo.width as usize, photo.height as usize),
                (w, h),
                "{kind} orientation {o}"
            );
            let d = mean_abs_diff(&photo.rgb, &up);
            // the same pixels, up to JPEG's loss; any other orientation differs by > 40
            println!("{kind} orientation {o}: mean difference from upright {d:.2} levels");
            assert!(d < 4.0, "{kind} orientation {o}: {d}");
        }
        // without the tag, the stored (sideways) picture is what one gets
        if o >= 5 {
            let plain = Photo::decode(&jpeg(sw, sh, &stored, None), Path::new("x.jpg")).unwrap();
            assert_eq!((plain.width as usize, plain.height as usize), (sw, sh));
        }
    }
    // any wrong orientation is far from upright: the measurement above can fail
    for o in 2..=4u16 {
        let (_, _, s) = stored_from_upright(o, &up, w, h);
        assert!(mean_abs_diff(&s, &up) > 40.0, "orientation {o}");
    }
}

#[test]
fn a_phone_photo_held_upright_is_checked_upright() {
    // A synthetic face photo (exact points, widened with background on the right so it is
    // not square), stored the way a phone held upright stores it: rotated, EXIF
    // Orientation 6. Its upright points fit it, and the check overlay shows the upright
    // face: the overlay sampled from the decoded photo matches the one from the original.
    let model = GenericModel::load().unwrap();
    let tex = omokage_person::generic_texture(&model).unwrap();
    let (sq, mut points) =
        synthetic::photograph(&model, &model.positions, &tex, View::Front, 320).unwrap();
    let (w, h) = (384usize, 320usize);
    let mut rgb = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        for x in 0..w {
            if x < 320 {
                let i = (y * 320 + x) * 3;
                rgb.extend_from_slice(&sq.rgb[i..i + 3]);
            } else {
                rgb.extend_from_slice(&synthetic::PHOTO_BACKGROUND[..3]);
            }
        }
    }
    points.image_size = [w as u32, h as u32];
    let upright_photo = Photo::from_rgb(w as u32, h as u32, rgb.clone()).unwrap();
    let (sw, sh, stored) = stored_from_upright(6, &rgb, w, h);
    let bytes = jpeg(sw, sh, &stored, Some(exif_orientation(6, false)));
    let dir = scratch("phone");
    let path = dir.join("IMG_0001.jpg");
    std::fs::write(&path, &bytes).unwrap();
    let photo = Photo::read(&path).unwrap();
    assert_eq!([photo.width, photo.height], points.image_size);
    let fit = omokage_face_fit::align_view(&model, &points, View::Front).unwrap();
    let (cw, ch, ours, misfits) = check::draw_check(&model, &photo, &points, &fit).unwrap();
    let (rw, rh, reference, _) = check::draw_check(&model, &upright_photo, &points, &fit).unwrap();
    assert_eq!((cw, ch), (rw, rh));
    let d = mean_abs_diff(&ours, &reference);
    println!("EXIF 6 check overlay vs the upright original: {d:.2} levels");
    assert!(d < 4.0, "{d}");
    assert!(misfits[0].distance_px < 1e-6);
    // and the sideways reading would not have matched at all
    let sideways = Photo::from_rgb(sw as u32, sh as u32, stored).unwrap();
    assert_ne!([sideways.width, sideways.height], points.image_size);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Asserts a refusal names the file.
fn refused(bytes: &[u8], name: &str) -> PhotoError {
    let p = Path::new(name);
    match Photo::decode(bytes, p) {
        Ok(ph) => panic!("{name}: accepted ({} x {})", ph.width, ph.height),
        Err(e) => {
            assert!(e.to_string().contains(name), "{e}");
            e
        }
    }
}

#[test]
fn truncated_photos_are_refused_at_every_offset() {
    let (w, h) = (40usize, 30usize);
    let up = upright(w, h);
    let j = jpeg(w, h, &up, Some(exif_orientation(6, false)));
    let p = png(w, h, &up, ExtendedColorType::Rgb8, None);
    let mut rng = Rng(0x5eed_1234);
    let mut n = 0;
    for (kind, full) in [("jpeg", &j), ("png", &p)] {
        // every offset near the end (the last scan rows, the end marker) and 60 random ones
        let mut offsets: Vec<usize> = (full.len().saturating_sub(40)..full.len()).collect();
        offsets.extend((0..60).map(|_| rng.below(full.len())));
        for cut in offsets {
            let name = format!("cut-{cut}.{kind}");
            let e = refused(&full[..cut], &name);
            let msg = e.to_string();
            if cut > 64 {
                assert!(
                    matches!(e, PhotoError::Truncated { .. }) || msg.contains("decode"),
                    "{msg}"
                );
            }
            n += 1;
        }
    }
    println!("{n} truncated photos refused");
    // the message says what is wrong
    let e = refused(&j[..j.len() - 2], "short.jpg");
    assert!(matches!(e, PhotoError::Truncated { .. }), "{e}");
    assert!(e.to_string().contains("truncated"), "{e}");
}

#[test]
fn random_byte_damage_never_panics_and_names_the_file() {
    let (w, h) = (40usize, 30usize);
    let up = upright(w, h);
    let j = jpeg(w, h, &up, None);
    let p = png(w, h, &up, ExtendedColorType::Rgb8, None);
    let mut rng = Rng(0xdead_beef);
    let (mut ok, mut refused_n) = (0, 0);
    for round in 0..300 {
        let mut b = if round % 2 == 0 { j.clone() } else { p.clone() };
        for _ in 0..1 + rng.below(6) {
            let i = rng.below(b.len());
            b[i] = rng.next() as u8;
        }
        match Photo::decode(&b, Path::new("damaged.img")) {
            Ok(ph) => {
                assert_eq!(ph.rgb.len(), (ph.width * ph.height * 3) as usize);
                ok += 1;
            }
            Err(e) => {
                assert!(e.to_string().contains("damaged.img"), "{e}");
                refused_n += 1;
            }
        }
    }
    println!("random damage: {ok} decoded (damage in pixel data), {refused_n} refused");
}

#[test]
fn colour_models_and_bit_depths_are_converted() {
    let (w, h) = (16usize, 8usize);
    // 16-bit RGB: levels scale to 8 bits
    let mut rgb16 = Vec::new();
    for _ in 0..w * h {
        for v in [65535u16, 32896, 0] {
            rgb16.extend_from_slice(&v.to_ne_bytes());
        }
    }
    let ph = Photo::decode(
        &png(w, h, &rgb16, ExtendedColorType::Rgb16, None),
        Path::new("a.png"),
    )
    .unwrap();
    assert_eq!(&ph.rgb[..3], &[255, 128, 0]);
    // 8-bit grey and 16-bit grey
    let grey = vec![77u8; w * h];
    let ph = Photo::decode(
        &png(w, h, &grey, ExtendedColorType::L8, None),
        Path::new("g.png"),
    )
    .unwrap();
    assert_eq!(&ph.rgb[..3], &[77, 77, 77]);
    let grey16: Vec<u8> = (0..w * h).flat_map(|_| 0x8080u16.to_ne_bytes()).collect();
    let ph = Photo::decode(
        &png(w, h, &grey16, ExtendedColorType::L16, None),
        Path::new("g16.png"),
    )
    .unwrap();
    assert_eq!(&ph.rgb[..3], &[128, 128, 128]);
    // transparency is composited over white: half-transparent black is mid grey
    let rgba: Vec<u8> = (0..w * h).flat_map(|_| [0u8, 0, 0, 128]).collect();
    let ph = Photo::decode(
        &png(w, h, &rgba, ExtendedColorType::Rgba8, None),
        Path::new("t.png"),
    )
    .unwrap();
    assert!((ph.rgb[0] as i32 - 127).abs() <= 1, "{:?}", &ph.rgb[..3]);
    // grey JPEG
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 95)
        .write_image(&grey, w as u32, h as u32, ExtendedColorType::L8)
        .unwrap();
    let ph = Photo::decode(&out, Path::new("g.jpg")).unwrap();
    assert!((ph.rgb[0] as i32 - 77).abs() <= 2);
    // a palette PNG (written with the png crate directly)
    let mut pal = Vec::new();
    {
        let mut e = png::Encoder::new(&mut pal, w as u32, h as u32);
        e.set_color(png::ColorType::Indexed);
        e.set_depth(png::BitDepth::Eight);
        e.set_palette(vec![255, 0, 0, 0, 0, 255]);
        let mut wr = e.write_header().unwrap();
        let idx: Vec<u8> = (0..w * h).map(|i| (i % w >= w / 2) as u8).collect();
        wr.write_image_data(&idx).unwrap();
    }
    let ph = Photo::decode(&pal, Path::new("p.png")).unwrap();
    assert_eq!(&ph.rgb[..3], &[255, 0, 0]);
    assert_eq!(&ph.rgb[(w - 1) * 3..w * 3], &[0, 0, 255]);
}

#[test]
fn a_cmyk_jpeg_gives_its_colours() {
    // 48 x 32, saved as CMYK (Adobe) JPEG: top-left red, top-right blue, bottom green
    let b = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/cmyk.jpg"))
        .unwrap();
    let ph = Photo::decode(&b, Path::new("cmyk.jpg")).unwrap();
    assert_eq!((ph.width, ph.height), (48, 32));
    let at = |x: usize, y: usize| {
        let i = (y * 48 + x) * 3;
        [ph.rgb[i] as i32, ph.rgb[i + 1] as i32, ph.rgb[i + 2] as i32]
    };
    let near = |c: [i32; 3], e: [i32; 3]| c.iter().zip(e).all(|(a, b)| (a - b).abs() < 40);
    assert!(near(at(6, 4), [255, 0, 0]), "{:?}", at(6, 4));
    assert!(near(at(40, 4), [0, 0, 255]), "{:?}", at(40, 4));
    assert!(near(at(24, 26), [0, 200, 0]), "{:?}", at(24, 26));
}

fn crc32(b: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &x in b {
        c ^= x as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

fn png_chunk(out: &mut Vec<u8>, kind: &[u8], data: &[u8]) {
    let mut c = kind.to_vec();
    c.extend_from_slice(data);
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    out.extend_from_slice(&c);
    out.extend_from_slice(&crc32(&c).to_be_bytes());
}

#[test]
fn decompression_bombs_and_special_files_are_refused() {
    // PNG headers claiming huge images, with a few bytes of data
    for (w, h) in [(60_000u32, 60_000u32), (8192, 8192), (1, 100_000)] {
        let mut b = vec![0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];
        let mut ihdr = w.to_be_bytes().to_vec();
        ihdr.extend_from_slice(&h.to_be_bytes());
        ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
        png_chunk(&mut b, b"IHDR", &ihdr);
        png_chunk(&mut b, b"IDAT", &[0x78, 0x9c, 0x63, 0, 0]);
        png_chunk(&mut b, b"IEND", &[]);
        let e = refused(&b, "bomb.png");
        assert!(matches!(e, PhotoError::TooLarge { .. }), "{w} x {h}: {e}");
    }
    // a JPEG whose frame header claims 65,500 x 65,500 pixels
    let mut j = jpeg(8, 8, &[128u8; 8 * 8 * 3], None);
    let sof = j.windows(2).position(|m| m == [0xFF, 0xC0]).unwrap();
    j[sof + 5..sof + 7].copy_from_slice(&65_500u16.to_be_bytes());
    j[sof + 7..sof + 9].copy_from_slice(&65_500u16.to_be_bytes());
    let e = refused(&j, "bomb.jpg");
    assert!(matches!(e, PhotoError::TooLarge { .. }), "{e}");
    // special files: refused without blocking or reading without end
    let dir = scratch("special");
    let fifo = dir.join("fifo.jpg");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let link = dir.join("zero.jpg");
    std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
    for p in [
        fifo.as_path(),
        link.as_path(),
        dir.as_path(),
        &dir.join("missing.jpg"),
    ] {
        let e = Photo::read(p).unwrap_err();
        assert!(e.to_string().contains(p.to_str().unwrap()), "{e}");
        println!("{e}");
    }
    // empty and tiny files
    for b in [&b""[..], b"\xff\xd8", b"\x89PNG\r\n\x1a\n"] {
        refused(b, "tiny.jpg");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A TIFF (EXIF) block with the orientation in IFD0 and, in the Exif IFD it points to, the
/// 35 mm equivalent focal length (`FocalLengthIn35mmFilm`, a SHORT), little-endian.
fn exif_with_focal(orientation: u16, focal_35mm: u16) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(b"II");
    b.extend_from_slice(&42u16.to_le_bytes());
    b.extend_from_slice(&8u32.to_le_bytes());
    // IFD0 at 8: two entries (12 bytes each) and the next-IFD offset: 2 + 24 + 4 = 30 bytes.
    let exif_ifd = 8 + 30u32;
    b.extend_from_slice(&2u16.to_le_bytes());
    for (tag, kind, value) in [
        (0x0112u16, 3u16, u32::from(orientation)),
        (0x8769, 4, exif_ifd),
    ] {
        b.extend_from_slice(&tag.to_le_bytes());
        b.extend_from_slice(&kind.to_le_bytes());
        b.extend_from_slice(&1u32.to_le_bytes());
        if kind == 3 {
            b.extend_from_slice(&(value as u16).to_le_bytes());
            b.extend_from_slice(&[0, 0]);
        } else {
            b.extend_from_slice(&value.to_le_bytes());
        }
    }
    b.extend_from_slice(&0u32.to_le_bytes());
    assert_eq!(b.len() as u32, exif_ifd);
    b.extend_from_slice(&1u16.to_le_bytes());
    b.extend_from_slice(&0xa405u16.to_le_bytes());
    b.extend_from_slice(&3u16.to_le_bytes());
    b.extend_from_slice(&1u32.to_le_bytes());
    b.extend_from_slice(&focal_35mm.to_le_bytes());
    b.extend_from_slice(&[0, 0]);
    b.extend_from_slice(&0u32.to_le_bytes());
    b
}

#[test]
fn the_exif_focal_length_gives_the_photos_focal_length_in_pixels() {
    let (w, h) = (60usize, 40usize);
    let up = upright(w, h);
    let dir = scratch("focal");
    // A phone's main camera (26 mm equivalent), stored sideways with orientation 6: the
    // focal length in pixels is 26 mm over the 35 mm frame's diagonal, times the photo's.
    let (sw, sh, stored) = stored_from_upright(6, &up, w, h);
    for (kind, bytes) in [
        ("jpeg", jpeg(sw, sh, &stored, Some(exif_with_focal(6, 26)))),
        (
            "png",
            png(
                sw,
                sh,
                &stored,
                ExtendedColorType::Rgb8,
                Some(exif_with_focal(6, 26)),
            ),
        ),
    ] {
        let path = dir.join(format!("phone.{kind}"));
        std::fs::write(&path, &bytes).unwrap();
        let photo = Photo::read(&path).unwrap();
        assert_eq!([photo.width, photo.height], [w as u32, h as u32], "{kind}");
        assert!(
            mean_abs_diff(&photo.rgb, &up) < 4.0,
            "{kind}: the orientation was lost"
        );
        assert_eq!(photo.focal_35mm_mm, Some(26), "{kind}");
        let expected = 26.0 * (w as f64).hypot(h as f64) / 43.266_615;
        let got = photo.focal_px().unwrap();
        println!("{kind}: 26 mm equivalent on {w} x {h} px = {got:.2} px");
        assert!((got - expected).abs() < 1e-9, "{kind}: {got} vs {expected}");
    }
    // No focal length, an implausible one (0 means unknown in EXIF; 5000 mm), or EXIF data
    // that is not TIFF: the photo reads, without a focal length.
    let cases: [(&str, Option<Vec<u8>>); 4] = [
        ("none", None),
        ("zero", Some(exif_with_focal(1, 0))),
        ("huge", Some(exif_with_focal(1, 5000))),
        ("garbage", Some(b"II*\0\xff\xff\xff\x7fnot an IFD".to_vec())),
    ];
    for (name, exif) in cases {
        let path = dir.join(format!("{name}.jpg"));
        std::fs::write(&path, jpeg(w, h, &up, exif)).unwrap();
        let photo = Photo::read(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(photo.focal_35mm_mm, None, "{name}");
        assert_eq!(photo.focal_px(), None, "{name}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_photos_exif_focal_length_starts_its_camera() {
    // A phone shot from 0.6 m (26 mm equivalent, strong perspective) saved as a JPEG with
    // and without the EXIF focal length: the fit is told it, says so, and its camera's
    // focal length comes out nearer the truth.
    let model = GenericModel::load().unwrap();
    let tex = omokage_person::generic_texture(&model).unwrap();
    let mut shot = synthetic::CameraShot::new(synthetic::ShotView::Front).with_size(384, 512);
    shot.distance_m = 0.6;
    shot.yaw_deg = 3.0;
    let (photo, points, truth) =
        synthetic::photograph_shot(&model, &model.positions, &tex, &shot).unwrap();
    let dir = scratch("exif-fit");
    let mut errors = Vec::new();
    for exif in [Some(exif_with_focal(1, 26)), None] {
        let with = exif.is_some();
        let path = dir.join(format!("front-{with}.jpg"));
        std::fs::write(&path, jpeg(384, 512, &photo.rgb, exif)).unwrap();
        let read = Photo::read(&path).unwrap();
        let marked = omokage_person::MarkedPhoto {
            photo: &read,
            points: &points,
            photo_path: path.clone(),
            points_path: dir.join("front.points.json"),
        };
        let mut log = Vec::new();
        let person = omokage_person::build_person_from(
            &model,
            &marked,
            None,
            &omokage_person::BuildOptions {
                texture_size: 64,
                ..Default::default()
            },
            &mut |m| log.push(m.to_string()),
        )
        .unwrap();
        let said = log.iter().any(|m| m.contains("EXIF focal length: 26 mm"));
        assert_eq!(said, with, "{log:?}");
        let camera = person.info.front.camera.expect("no camera recorded");
        let focal = camera.scale_px_per_m * camera.distance_m;
        let error = (focal / truth.focal_px).ln().abs();
        println!(
            "EXIF focal length {}: solved {focal:.0} px, true {:.0} px ({:.0} % off)",
            if with { "given" } else { "absent" },
            truth.focal_px,
            100.0 * error
        );
        errors.push(error);
    }
    assert!(errors[0] < 0.1, "{:.0} % off with EXIF", 100.0 * errors[0]);
    assert!(errors[0] < errors[1], "{errors:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}
