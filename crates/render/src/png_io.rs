//! PNG encoding and decoding (pure Rust `png` crate); files are read and written through
//! `omokage-files` (bounded regular-file input, atomic output).

use std::io::Cursor;
use std::path::Path;

use omokage_files::{Limit, input};

use crate::texture::Texture;
use crate::{MAX_TEXTURE_SIZE, RenderError};

fn check_rgba(width: u32, height: u32, rgba: &[u8]) -> Result<(), RenderError> {
    if width == 0 || height == 0 {
        return Err(RenderError::InvalidImageSize { width, height });
    }
    let expected = width as usize * height as usize * 4;
    if rgba.len() != expected {
        return Err(RenderError::RgbaSizeMismatch {
            what: "image",
            width,
            height,
            expected,
            actual: rgba.len(),
        });
    }
    Ok(())
}

/// Encodes `width x height` RGBA8 pixels (row-major from the top row) as a PNG file's bytes.
pub fn encode_png(width: u32, height: u32, rgba: &[u8]) -> Result<Vec<u8>, RenderError> {
    check_rgba(width, height, rgba)?;
    let mut out = Vec::with_capacity(rgba.len() / 2 + 1024);
    let mut enc = png::Encoder::new(&mut out, width, height);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    let mut w = enc
        .write_header()
        .map_err(|e| RenderError::Png(e.to_string()))?;
    w.write_image_data(rgba)
        .map_err(|e| RenderError::Png(e.to_string()))?;
    w.finish().map_err(|e| RenderError::Png(e.to_string()))?;
    Ok(out)
}

/// Writes `width x height` RGBA8 pixels as a PNG file at `path` through
/// [`omokage_files::write_bytes`]: to an exclusive hidden temporary in the same folder, then
/// renamed into place, so `path` is never half-written; a character device (`/dev/null`) or
/// a FIFO is written through, and a folder is refused.
///
/// # Errors
/// [`RenderError::InvalidImageSize`], [`RenderError::RgbaSizeMismatch`], or
/// [`RenderError::File`] naming `path` when it cannot be written.
pub fn write_png(
    path: impl AsRef<Path>,
    width: u32,
    height: u32,
    rgba: &[u8],
) -> Result<(), RenderError> {
    let path = path.as_ref();
    let bytes = encode_png(width, height, rgba)?;
    omokage_files::write_bytes(path, &bytes)?;
    Ok(())
}

/// Decodes a PNG (any colour type and bit depth) into an RGBA8 texture (wrap: clamp).
/// Images with a side above [`MAX_TEXTURE_SIZE`] are rejected before decoding, and the
/// decoder allocates at most `MAX_TEXTURE_SIZE^2 * 4` bytes (a decompression bomb stops
/// there). A PNG that ends before its last chunk (`IEND`) is refused as truncated.
pub fn decode_png(bytes: &[u8]) -> Result<Texture, RenderError> {
    let png_err = |e: png::DecodingError| RenderError::Png(describe(e));
    let mut dec = png::Decoder::new(Cursor::new(bytes));
    dec.set_transformations(png::Transformations::normalize_to_color8());
    dec.set_limits(png::Limits {
        bytes: MAX_TEXTURE_SIZE as usize * MAX_TEXTURE_SIZE as usize * 4,
    });
    let mut reader = dec.read_info().map_err(png_err)?;
    let (width, height) = {
        let info = reader.info();
        (info.width, info.height)
    };
    if width == 0 || height == 0 || width > MAX_TEXTURE_SIZE || height > MAX_TEXTURE_SIZE {
        return Err(RenderError::InvalidTextureSize { width, height });
    }
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| RenderError::Png("image too large".into()))?;
    // Deflate expands at most 1032-fold, and the 8-bit expansion of a 1-bit palette image
    // into RGBA at most 32-fold: a header claiming more than that is not believed (a tiny
    // file never makes the decoder allocate a gigabyte).
    let plausible = bytes
        .len()
        .saturating_mul(1032 * 32)
        .saturating_add(1 << 16);
    if size > plausible {
        return Err(RenderError::Png(format!(
            "the header claims a {width}x{height} image, more than {} bytes of compressed \
             data can hold (a damaged or hostile file)",
            bytes.len()
        )));
    }
    let mut buf = vec![0u8; size];
    let info = reader.next_frame(&mut buf).map_err(png_err)?;
    // the chunks after the image data, up to IEND: a missing end is a truncated file
    reader.finish().map_err(png_err)?;
    buf.truncate(info.buffer_size());
    let n = width as usize * height as usize;
    let rgba = match info.color_type {
        png::ColorType::Rgba => buf,
        png::ColorType::Rgb => buf
            .chunks_exact(3)
            .flat_map(|p| [p[0], p[1], p[2], 255])
            .collect(),
        png::ColorType::GrayscaleAlpha => buf
            .chunks_exact(2)
            .flat_map(|p| [p[0], p[0], p[0], p[1]])
            .collect(),
        png::ColorType::Grayscale => buf.iter().flat_map(|&g| [g, g, g, 255]).collect(),
        png::ColorType::Indexed => {
            return Err(RenderError::Png("palette image was not expanded".into()));
        }
    };
    if rgba.len() != n * 4 {
        return Err(RenderError::Png(format!(
            "decoded {} bytes for a {width}x{height} image",
            rgba.len()
        )));
    }
    Texture::new(width, height, rgba)
}

/// A decoding error in words; running out of data is called a truncated file.
fn describe(e: png::DecodingError) -> String {
    match e {
        png::DecodingError::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            "the PNG data ends early (a truncated file)".to_string()
        }
        png::DecodingError::LimitsExceeded => format!(
            "the image would need more memory than the limit of a {MAX_TEXTURE_SIZE}x\
             {MAX_TEXTURE_SIZE} texture"
        ),
        other => other.to_string(),
    }
}

/// Reads a PNG file into an RGBA8 texture; see [`decode_png`]. The file is read through
/// `omokage_files::input` with `Limit::IMAGE`: a regular file of at most 256 MiB (a FIFO, a
/// device or a folder is refused at once, never waited on), and a file that shrinks while it
/// is read is reported as truncated.
///
/// # Errors
/// [`RenderError::File`] when the file cannot be read, [`RenderError::PngFile`] naming
/// `path` when it is not a usable PNG image, [`RenderError::InvalidTextureSize`].
pub fn read_png(path: impl AsRef<Path>) -> Result<Texture, RenderError> {
    let path = path.as_ref();
    let bytes = input::read(path, Limit::IMAGE)?;
    decode_png(&bytes).map_err(|e| match e {
        RenderError::Png(reason) => RenderError::PngFile {
            path: path.to_path_buf(),
            reason,
        },
        other => other,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trip() {
        let rgba: Vec<u8> = (0..3 * 2 * 4).map(|i| (i * 11) as u8).collect();
        let bytes = encode_png(3, 2, &rgba).unwrap();
        let t = decode_png(&bytes).unwrap();
        assert_eq!((t.width(), t.height()), (3, 2));
        assert_eq!(t.rgba(), &rgba[..]);
        assert!(matches!(
            encode_png(3, 2, &rgba[1..]),
            Err(RenderError::RgbaSizeMismatch { .. })
        ));
        assert!(matches!(decode_png(b"not a png"), Err(RenderError::Png(_))));
    }

    #[test]
    fn write_png_is_atomic_and_reports_bad_paths() {
        let dir = std::env::temp_dir().join(format!("omokage-render-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.png");
        write_png(&p, 1, 1, &[1, 2, 3, 4]).unwrap();
        assert_eq!(read_png(&p).unwrap().rgba(), &[1, 2, 3, 4]);
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(leftovers.len(), 1, "{leftovers:?}");
        let bad = dir.join("no-such-dir").join("b.png");
        let e = write_png(&bad, 1, 1, &[0; 4]).unwrap_err();
        assert!(matches!(e, RenderError::File(_)), "{e:?}");
        assert!(e.to_string().contains("no-such-dir"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
