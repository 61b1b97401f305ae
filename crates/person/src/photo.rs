//! Photos: PNG or JPEG, read through the bounded input reader, checked for size from the
//! header before any pixel is decoded, checked for truncation (the decoders fill a cut-off
//! image with grey instead of failing), and turned upright by their EXIF orientation (all
//! eight values), so pixel positions in a points file refer to the photo as it is shown.
//! The EXIF 35 mm equivalent focal length, when the photo has one, is kept: it tells the fit
//! how strong the photo's perspective is ([`Photo::focal_px`]).

use std::io::Cursor;
use std::path::{Path, PathBuf};

use image::{DynamicImage, ImageDecoder, ImageReader};
use omokage_files::{FilesError, Limit, input};

/// Largest accepted photo side, pixels.
pub const MAX_PHOTO_SIDE: u32 = 8192;
/// Largest accepted photo area, pixels (50 megapixels).
pub const MAX_PHOTO_PIXELS: u64 = 50_000_000;

/// Why a photo could not be read. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum PhotoError {
    /// The file could not be read (missing, not a regular file, too large, ...).
    #[error("cannot read the photo: {0}")]
    File(#[from] FilesError),
    /// The bytes are neither PNG nor JPEG.
    #[error("{path}: not a PNG or JPEG image")]
    NotAnImage {
        /// The photo.
        path: PathBuf,
    },
    /// Larger than [`MAX_PHOTO_SIDE`] or [`MAX_PHOTO_PIXELS`].
    #[error(
        "{path}: the photo is {width} x {height} px, too large (at most {MAX_PHOTO_SIDE} px a side and {} megapixels); scale it down first",
        MAX_PHOTO_PIXELS / 1_000_000
    )]
    TooLarge {
        /// The photo.
        path: PathBuf,
        /// Width, pixels.
        width: u32,
        /// Height, pixels.
        height: u32,
    },
    /// Zero width or height.
    #[error("{path}: the photo has no pixels")]
    Empty {
        /// The photo.
        path: PathBuf,
    },
    /// The file ends before the image does.
    #[error("{path}: the photo is truncated ({message}); copy it again from its source")]
    Truncated {
        /// The photo.
        path: PathBuf,
        /// What is missing.
        message: String,
    },
    /// A person matte of another size than the photo.
    #[error("a person matte of {len} values for a {width} x {height} photo")]
    MatteSize {
        /// The photo's width, pixels.
        width: u32,
        /// The photo's height, pixels.
        height: u32,
        /// Values given.
        len: usize,
    },
    /// The decoder refused the bytes.
    #[error("{path}: cannot decode the photo: {message}")]
    Decode {
        /// The photo.
        path: PathBuf,
        /// The decoder's message.
        message: String,
    },
}

/// An RGB8 photo, upright, rows top to bottom.
#[derive(Clone, PartialEq, Eq)]
pub struct Photo {
    /// Width, pixels (after the EXIF orientation).
    pub width: u32,
    /// Height, pixels (after the EXIF orientation).
    pub height: u32,
    /// `width * height * 3` bytes (sRGB).
    pub rgb: Vec<u8>,
    /// The lens's focal length as the EXIF data gives it, millimetres of the 35 mm
    /// equivalent (tag `FocalLengthIn35mmFilm`), when it is there and plausible
    /// ([`FOCAL_35MM_RANGE_MM`]).
    pub focal_35mm_mm: Option<u16>,
    /// Where the photo shows the person rather than what is behind them: per pixel, row by
    /// row, 0 the background to 255 the person (a segmentation's, [`Photo::with_matte`]);
    /// `None` when not known. The texture takes no colour from the background.
    pub matte: Option<Vec<u8>>,
}

/// The 35 mm equivalent focal lengths taken as real, millimetres (a fisheye to a long
/// telephoto); a value outside is ignored.
pub const FOCAL_35MM_RANGE_MM: (u16, u16) = (8, 1200);

/// The diagonal of the 35 mm frame (36 x 24 mm), millimetres: the 35 mm equivalent focal
/// length is defined by it.
const FRAME_35MM_DIAGONAL_MM: f64 = 43.266_615;

/// The 35 mm equivalent focal length in EXIF data (`Exif\0\0` and / or the TIFF structure),
/// when present and within [`FOCAL_35MM_RANGE_MM`].
fn exif_focal_35mm(raw: Vec<u8>) -> Option<u16> {
    let raw = match raw.strip_prefix(b"Exif\0\0") {
        Some(rest) => rest.to_vec(),
        None => raw,
    };
    let mut reader = exif::Reader::new();
    reader.continue_on_error(true);
    let data = match reader.read_raw(raw) {
        Ok(e) => e,
        Err(exif::Error::PartialResult(partial)) => partial.into_inner().0,
        Err(_) => return None,
    };
    let field = data.get_field(exif::Tag::FocalLengthIn35mmFilm, exif::In::PRIMARY)?;
    let mm = u16::try_from(field.value.get_uint(0)?).ok()?;
    (FOCAL_35MM_RANGE_MM.0..=FOCAL_35MM_RANGE_MM.1)
        .contains(&mm)
        .then_some(mm)
}

impl std::fmt::Debug for Photo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Photo({} x {})", self.width, self.height)
    }
}

impl Photo {
    /// Reads a PNG or JPEG file (detected from its content, not its name): a regular file of
    /// at most [`Limit::IMAGE`] bytes, turned upright by its EXIF orientation.
    ///
    /// # Errors
    /// [`PhotoError`] naming `path` and the problem.
    pub fn read(path: &Path) -> Result<Photo, PhotoError> {
        let bytes = input::read(path, Limit::IMAGE)?;
        Photo::decode(&bytes, path)
    }

    /// Decodes PNG or JPEG bytes and applies their EXIF orientation; `path` is only used in
    /// errors. Grey, palette, 16-bit and CMYK images are converted to RGB; transparent pixels
    /// are composited over white.
    ///
    /// # Errors
    /// [`PhotoError`] naming `path`: not an image, too large, truncated, undecodable.
    pub fn decode(bytes: &[u8], path: &Path) -> Result<Photo, PhotoError> {
        let p = || path.to_path_buf();
        let decode_err = |e: image::ImageError| PhotoError::Decode {
            path: p(),
            message: e.to_string(),
        };
        let reader = || {
            ImageReader::new(Cursor::new(bytes))
                .with_guessed_format()
                .map_err(|e| PhotoError::Decode {
                    path: p(),
                    message: e.to_string(),
                })
        };
        let r = reader()?;
        let format = r.format();
        if !matches!(
            format,
            Some(image::ImageFormat::Png) | Some(image::ImageFormat::Jpeg)
        ) {
            return Err(PhotoError::NotAnImage { path: p() });
        }
        // the size from the header alone, before any pixel is decoded
        let (width, height) = r.into_dimensions().map_err(decode_err)?;
        check_size(width, height, path)?;
        let complete = if format == Some(image::ImageFormat::Png) {
            png_complete(bytes)
        } else {
            jpeg_complete(bytes)
        };
        complete.map_err(|message| PhotoError::Truncated { path: p(), message })?;
        let mut r = reader()?;
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(MAX_PHOTO_SIDE);
        limits.max_image_height = Some(MAX_PHOTO_SIDE);
        limits.max_alloc = Some(MAX_PHOTO_PIXELS * 8 + (64 << 20));
        r.limits(limits);
        let mut decoder = r.into_decoder().map_err(decode_err)?;
        // Unreadable EXIF data only loses the focal length, never the photo.
        let focal_35mm_mm = decoder
            .exif_metadata()
            .ok()
            .flatten()
            .and_then(exif_focal_35mm);
        let orientation = decoder
            .orientation()
            .unwrap_or(image::metadata::Orientation::NoTransforms);
        let mut img = DynamicImage::from_decoder(decoder).map_err(decode_err)?;
        img.apply_orientation(orientation);
        let rgb = if img.color().has_alpha() {
            over_white(&img.to_rgba8())
        } else {
            img.to_rgb8().into_raw()
        };
        Ok(Photo {
            width: img.width(),
            height: img.height(),
            rgb,
            focal_35mm_mm,
            matte: None,
        })
    }

    /// The focal length in pixels of this photo, from its EXIF 35 mm equivalent: that
    /// focal length over the 35 mm frame's diagonal is this photo's over its own diagonal
    /// (so it survives cropping to another aspect ratio, not cropping to a part).
    pub fn focal_px(&self) -> Option<f64> {
        let diagonal = f64::from(self.width).hypot(f64::from(self.height));
        self.focal_35mm_mm
            .map(|mm| f64::from(mm) * diagonal / FRAME_35MM_DIAGONAL_MM)
    }

    /// A photo from RGB8 pixels.
    pub fn from_rgb(width: u32, height: u32, rgb: Vec<u8>) -> Result<Photo, PhotoError> {
        check_size(width, height, Path::new("<memory>"))?;
        if rgb.len() != width as usize * height as usize * 3 {
            return Err(PhotoError::Decode {
                path: PathBuf::from("<memory>"),
                message: format!("{} bytes for {width} x {height} RGB pixels", rgb.len()),
            });
        }
        Ok(Photo {
            width,
            height,
            rgb,
            focal_35mm_mm: None,
            matte: None,
        })
    }

    /// The photo mirrored left to right.
    pub fn mirrored(&self) -> Photo {
        let (w, h) = (self.width as usize, self.height as usize);
        let mut rgb = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                let s = (y * w + x) * 3;
                let d = (y * w + (w - 1 - x)) * 3;
                rgb[d..d + 3].copy_from_slice(&self.rgb[s..s + 3]);
            }
        }
        let matte = self.matte.as_ref().map(|m| {
            m.chunks_exact(w)
                .flat_map(|row| row.iter().rev().copied())
                .collect()
        });
        Photo {
            width: self.width,
            height: self.height,
            rgb,
            focal_35mm_mm: self.focal_35mm_mm,
            matte,
        }
    }

    /// The photo with its person matte (see [`Photo::matte`]): `width * height` values,
    /// row by row, 0 the background to 255 the person.
    pub fn with_matte(self, matte: Vec<u8>) -> Result<Photo, PhotoError> {
        if matte.len() != self.width as usize * self.height as usize {
            return Err(PhotoError::MatteSize {
                width: self.width,
                height: self.height,
                len: matte.len(),
            });
        }
        Ok(Photo {
            matte: Some(matte),
            ..self
        })
    }

    /// How surely photo position `(x, y)` (pixels, centres at half-integers) shows the
    /// person, 0..1: the matte's value, nearest pixel, clamped to the edge; 1 without a
    /// matte (or with one of the wrong size).
    pub fn person(&self, x: f32, y: f32) -> f32 {
        let xi = (x.max(0.0) as usize).min(self.width.saturating_sub(1) as usize);
        let yi = (y.max(0.0) as usize).min(self.height.saturating_sub(1) as usize);
        self.matte
            .as_ref()
            .and_then(|m| m.get(yi * self.width as usize + xi))
            .map_or(1.0, |&a| f32::from(a) / 255.0)
    }

    /// Bilinear sample at pixel position `(x, y)` (pixel centres at half-integers), clamped
    /// to the edge; sRGB values 0..255.
    pub fn sample(&self, x: f32, y: f32) -> [f32; 3] {
        let (w, h) = (self.width as i64, self.height as i64);
        let fx = x - 0.5;
        let fy = y - 0.5;
        let x0 = fx.floor();
        let y0 = fy.floor();
        let (tx, ty) = (fx - x0, fy - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let at = |xi: i64, yi: i64| {
            let xi = xi.clamp(0, w - 1) as usize;
            let yi = yi.clamp(0, h - 1) as usize;
            let i = (yi * w as usize + xi) * 3;
            [
                self.rgb[i] as f32,
                self.rgb[i + 1] as f32,
                self.rgb[i + 2] as f32,
            ]
        };
        let (a, b, c, d) = (
            at(x0, y0),
            at(x0 + 1, y0),
            at(x0, y0 + 1),
            at(x0 + 1, y0 + 1),
        );
        let mut out = [0.0; 3];
        for k in 0..3 {
            let top = a[k] + (b[k] - a[k]) * tx;
            let bot = c[k] + (d[k] - c[k]) * tx;
            out[k] = top + (bot - top) * ty;
        }
        out
    }
}

fn check_size(width: u32, height: u32, path: &Path) -> Result<(), PhotoError> {
    if width == 0 || height == 0 {
        return Err(PhotoError::Empty {
            path: path.to_path_buf(),
        });
    }
    if width > MAX_PHOTO_SIDE
        || height > MAX_PHOTO_SIDE
        || width as u64 * height as u64 > MAX_PHOTO_PIXELS
    {
        return Err(PhotoError::TooLarge {
            path: path.to_path_buf(),
            width,
            height,
        });
    }
    Ok(())
}

/// RGBA8 pixels composited over white, as RGB8.
fn over_white(rgba: &image::RgbaImage) -> Vec<u8> {
    let mut out = Vec::with_capacity(rgba.len() / 4 * 3);
    for px in rgba.pixels() {
        let a = px[3] as u32;
        for k in 0..3 {
            out.push(((px[k] as u32 * a + 255 * (255 - a) + 127) / 255) as u8);
        }
    }
    out
}

/// Checks that a PNG file is whole: its chunks follow one another up to `IEND`. (A PNG cut
/// inside its image data decodes with the missing rows left grey, or fails late.)
fn png_complete(b: &[u8]) -> Result<(), String> {
    let mut at = 8usize;
    let mut seen_data = false;
    loop {
        let Some(head) = b.get(at..at + 8) else {
            return Err(format!(
                "it ends at byte {} inside the chunk list, before the IEND chunk",
                b.len()
            ));
        };
        let len = u32::from_be_bytes([head[0], head[1], head[2], head[3]]) as usize;
        let kind = &head[4..8];
        let end = at
            .checked_add(12)
            .and_then(|e| e.checked_add(len))
            .ok_or("a chunk length is impossible")?;
        if end > b.len() {
            return Err(format!(
                "the {} chunk at byte {at} needs {} bytes, the file has {}",
                String::from_utf8_lossy(kind),
                end - at,
                b.len() - at
            ));
        }
        if kind == b"IDAT" {
            seen_data = true;
        }
        if kind == b"IEND" {
            return if seen_data {
                Ok(())
            } else {
                Err("it has no image data".into())
            };
        }
        at = end;
    }
}

/// Checks that a JPEG file is whole: its segments follow one another and the entropy-coded
/// data of its scans runs up to an end-of-image marker. (The JPEG decoder fills a cut-off
/// scan with grey without an error.)
fn jpeg_complete(b: &[u8]) -> Result<(), String> {
    let mut at = 2usize; // after SOI
    let mut scans = 0;
    loop {
        // find the next marker (fill bytes 0xFF may precede it)
        while b.get(at) == Some(&0xFF) && b.get(at + 1) == Some(&0xFF) {
            at += 1;
        }
        let (Some(&ff), Some(&m)) = (b.get(at), b.get(at + 1)) else {
            return Err(format!(
                "it ends at byte {} without an end-of-image marker{}",
                b.len(),
                if scans > 0 {
                    " (the image data is cut off)"
                } else {
                    ""
                }
            ));
        };
        if ff != 0xFF {
            return Err(format!("no segment marker at byte {at}"));
        }
        at += 2;
        match m {
            0xD9 => {
                return if scans > 0 {
                    Ok(())
                } else {
                    Err("it has no image data".into())
                };
            }
            0x01 | 0xD0..=0xD7 => continue,
            _ => {}
        }
        let Some(len) = b
            .get(at..at + 2)
            .map(|l| u16::from_be_bytes([l[0], l[1]]) as usize)
        else {
            return Err(format!(
                "it ends at byte {} inside a segment header",
                b.len()
            ));
        };
        if len < 2 || at + len > b.len() {
            return Err(format!(
                "the segment at byte {} needs {len} bytes, the file has {}",
                at - 2,
                b.len() - at
            ));
        }
        at += len;
        if m == 0xDA {
            scans += 1;
            // entropy-coded data up to the next marker that is not a stuffed byte or a restart
            loop {
                match b.get(at..at + 2) {
                    None => {
                        return Err(format!(
                            "it ends at byte {} inside the image data (scan {scans})",
                            b.len()
                        ));
                    }
                    Some([0xFF, n]) if *n != 0x00 && !(0xD0..=0xD7).contains(n) && *n != 0xFF => {
                        break;
                    }
                    _ => at += 1,
                }
            }
        }
    }
}
