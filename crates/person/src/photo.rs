//! Photos: PNG or JPEG, checked for size from the header before any pixel is decoded.

use std::io::Cursor;
use std::path::{Path, PathBuf};

use image::ImageReader;

/// Largest accepted photo side, pixels.
pub const MAX_PHOTO_SIDE: u32 = 8192;
/// Largest accepted photo area, pixels (50 megapixels).
pub const MAX_PHOTO_PIXELS: u64 = 50_000_000;

/// Why a photo could not be read.
#[derive(Debug, thiserror::Error)]
pub enum PhotoError {
    #[error("{path}: cannot read the photo: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not a PNG or JPEG image")]
    NotAnImage { path: PathBuf },
    #[error(
        "{path}: the photo is {width} x {height} px, too large (at most {MAX_PHOTO_SIDE} px a side and {} megapixels); scale it down first",
        MAX_PHOTO_PIXELS / 1_000_000
    )]
    TooLarge {
        path: PathBuf,
        width: u32,
        height: u32,
    },
    #[error("{path}: the photo has no pixels")]
    Empty { path: PathBuf },
    #[error("{path}: cannot decode the photo: {message}")]
    Decode { path: PathBuf, message: String },
}

/// An RGB8 photo, rows top to bottom.
#[derive(Clone, PartialEq, Eq)]
pub struct Photo {
    pub width: u32,
    pub height: u32,
    /// `width * height * 3` bytes (sRGB).
    pub rgb: Vec<u8>,
}

impl std::fmt::Debug for Photo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Photo({} x {})", self.width, self.height)
    }
}

impl Photo {
    /// Reads a PNG or JPEG file (detected from its content, not its name).
    pub fn read(path: &Path) -> Result<Photo, PhotoError> {
        let bytes = std::fs::read(path).map_err(|source| PhotoError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Photo::decode(&bytes, path)
    }

    /// Decodes PNG or JPEG bytes; `path` is only used in errors.
    pub fn decode(bytes: &[u8], path: &Path) -> Result<Photo, PhotoError> {
        let p = || path.to_path_buf();
        let reader = || {
            ImageReader::new(Cursor::new(bytes))
                .with_guessed_format()
                .map_err(|source| PhotoError::Io { path: p(), source })
        };
        let r = reader()?;
        match r.format() {
            Some(image::ImageFormat::Png) | Some(image::ImageFormat::Jpeg) => {}
            _ => return Err(PhotoError::NotAnImage { path: p() }),
        }
        let (width, height) = r.into_dimensions().map_err(|e| PhotoError::Decode {
            path: p(),
            message: e.to_string(),
        })?;
        check_size(width, height, path)?;
        let mut r = reader()?;
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(MAX_PHOTO_SIDE);
        limits.max_image_height = Some(MAX_PHOTO_SIDE);
        r.limits(limits);
        let img = r.decode().map_err(|e| PhotoError::Decode {
            path: p(),
            message: e.to_string(),
        })?;
        let rgb = img.to_rgb8();
        let (w, h) = rgb.dimensions();
        Ok(Photo {
            width: w,
            height: h,
            rgb: rgb.into_raw(),
        })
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
        Ok(Photo { width, height, rgb })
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
        Photo {
            width: self.width,
            height: self.height,
            rgb,
        }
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
