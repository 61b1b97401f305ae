//! GIF, animated-PNG and PNG-sequence writers (no audio), all atomic, on `omokage-files`.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use image::codecs::gif::{GifEncoder, Repeat};
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{Delay, Frame, ImageEncoder, RgbaImage};

use omokage_files::{OutputDir, OutputFile};

use crate::error::{Result, VideoError};
use crate::mp4::{MAX_FPS, validate_size};

fn check_frame(rgba: &[u8], width: u32, height: u32, index: u64) -> Result<()> {
    let expected = width as usize * height as usize * 4;
    if rgba.len() != expected {
        return Err(VideoError::FrameLength {
            index,
            got: rgba.len(),
            expected,
            width,
            height,
        });
    }
    Ok(())
}

/// Streaming animated-GIF writer (loops forever). GIF delays are whole centiseconds, so
/// frame `k` starts at `round(100 k / fps) / 100` s (exact for 25, 50 or 100 fps).
///
/// The GIF goes to an exclusive hidden temporary beside the target
/// ([`omokage_files::OutputFile`]), renamed into place by [`GifWriter::finish`]; a device or
/// FIFO target is written through. Dropped without `finish`, it leaves nothing behind.
pub struct GifWriter {
    width: u32,
    height: u32,
    fps: u32,
    frames: u64,
    path: PathBuf,
    out: SharedWriter,
    encoder: GifEncoder<SharedWriter>,
}

/// A writer shared with the GIF encoder, which writes its trailer only when dropped; the
/// first I/O error is remembered so `finish` can report it.
#[derive(Clone)]
struct SharedWriter(Arc<Mutex<(BufWriter<OutputFile>, Option<std::io::Error>)>>);

impl Write for SharedWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let mut g = self.0.lock().unwrap_or_else(|p| p.into_inner());
        match g.0.write(buf) {
            Ok(n) => Ok(n),
            Err(e) => {
                let copy = std::io::Error::new(e.kind(), e.to_string());
                g.1.get_or_insert(copy);
                Err(e)
            }
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        let mut g = self.0.lock().unwrap_or_else(|p| p.into_inner());
        g.0.flush()
    }
}

impl SharedWriter {
    /// The error of an encoder writing to `path`: the I/O error behind it when there was
    /// one (a full disk), named by the file, else the encoder's own message.
    fn error(&self, path: &Path, e: impl std::fmt::Display) -> VideoError {
        let io = self.0.lock().unwrap_or_else(|p| p.into_inner()).1.take();
        match io {
            Some(io) => VideoError::io(path)(io),
            None => VideoError::Image(format!("{}: {e}", path.display())),
        }
    }

    /// Flushes the temporary file and renames it onto `path`, once the encoder (`what`) has
    /// let go of its handle.
    fn commit(self, path: &Path, what: &str) -> Result<()> {
        let Ok(shared) = Arc::try_unwrap(self.0) else {
            return Err(VideoError::Image(format!(
                "the {what} encoder kept its output open after finishing"
            )));
        };
        let (writer, error) = shared.into_inner().unwrap_or_else(|p| p.into_inner());
        if let Some(e) = error {
            return Err(VideoError::io(path)(e));
        }
        let file = writer
            .into_inner()
            .map_err(|e| VideoError::io(path)(e.into_error()))?;
        file.commit()?;
        Ok(())
    }
}

impl std::fmt::Debug for GifWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GifWriter")
            .field("width", &self.width)
            .field("height", &self.height)
            .field("fps", &self.fps)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl GifWriter {
    /// Creates the temporary file next to `path` (`width` x `height` pixels, `fps` frames
    /// per second).
    ///
    /// # Errors
    /// [`VideoError::BadSize`], [`VideoError::BadFps`], or [`VideoError::File`] when `path`
    /// cannot be an output (a folder, a missing folder, ...).
    pub fn create(path: impl AsRef<Path>, width: u32, height: u32, fps: u32) -> Result<Self> {
        let path = path.as_ref();
        validate_size(width, height)?;
        if width > u32::from(u16::MAX) || height > u32::from(u16::MAX) {
            return Err(VideoError::BadSize {
                width,
                height,
                reason: "GIF sizes are at most 65535",
            });
        }
        if fps == 0 || fps > MAX_FPS {
            return Err(VideoError::BadFps(fps));
        }
        let file = OutputFile::create(path)?;
        // Speed 10 of 1..=30: NeuQuant quality good enough for a preview, ~3x faster than 1.
        let out = SharedWriter(Arc::new(Mutex::new((BufWriter::new(file), None))));
        let mut encoder = GifEncoder::new_with_speed(out.clone(), 10);
        encoder
            .set_repeat(Repeat::Infinite)
            .map_err(|e| VideoError::Image(e.to_string()))?;
        Ok(Self {
            width,
            height,
            fps,
            frames: 0,
            path: path.to_path_buf(),
            out,
            encoder,
        })
    }

    /// Appends one RGBA frame.
    pub fn push_frame(&mut self, rgba: &[u8]) -> Result<()> {
        check_frame(rgba, self.width, self.height, self.frames)?;
        let fps = u64::from(self.fps);
        // Centisecond boundaries of this frame, rounded, so the delays add up without drift.
        let start = (self.frames * 100 + fps / 2) / fps;
        let end = ((self.frames + 1) * 100 + fps / 2) / fps;
        let cs = (end - start).max(1) as u32;
        let image = RgbaImage::from_raw(self.width, self.height, rgba.to_vec())
            .expect("length checked above");
        let frame = Frame::from_parts(image, 0, 0, Delay::from_numer_denom_ms(cs * 10, 1));
        if let Err(e) = self.encoder.encode_frame(frame) {
            return Err(self.out.error(&self.path, e));
        }
        self.frames += 1;
        Ok(())
    }

    /// Flushes the GIF and renames it into place.
    pub fn finish(self) -> Result<u64> {
        if self.frames == 0 {
            return Err(VideoError::NoFrames);
        }
        let GifWriter {
            encoder,
            frames,
            out,
            path,
            ..
        } = self;
        drop(encoder); // writes the GIF trailer and drops its handle on `out`
        out.commit(&path, "GIF")?;
        Ok(frames)
    }
}

/// Streaming animated-PNG (APNG) writer: RGBA with its alpha kept, so a head rendered on a
/// transparent background can be laid over other footage. Loops forever; every frame lasts
/// `1 / fps` s. The number of frames is given up front (APNG's header holds it).
///
/// Atomic like [`GifWriter`]: an exclusive temporary beside the target, renamed into place
/// by [`ApngWriter::finish`] once every announced frame is written.
pub struct ApngWriter {
    width: u32,
    height: u32,
    frames: u64,
    announced: u32,
    path: PathBuf,
    out: SharedWriter,
    encoder: png::Writer<SharedWriter>,
}

impl std::fmt::Debug for ApngWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ApngWriter")
            .field("width", &self.width)
            .field("height", &self.height)
            .field("frames", &self.frames)
            .field("announced", &self.announced)
            .finish_non_exhaustive()
    }
}

impl ApngWriter {
    /// Creates the temporary file next to `path` for `frames` frames of `width` x `height`
    /// pixels at `fps` frames per second, and writes the header.
    ///
    /// # Errors
    /// [`VideoError::BadSize`], [`VideoError::BadFps`], [`VideoError::NoFrames`] for 0
    /// frames, or [`VideoError::File`] when `path` cannot be an output.
    pub fn create(
        path: impl AsRef<Path>,
        width: u32,
        height: u32,
        fps: u32,
        frames: u32,
    ) -> Result<Self> {
        let path = path.as_ref();
        validate_size(width, height)?;
        if fps == 0 || fps > MAX_FPS || fps > u32::from(u16::MAX) {
            return Err(VideoError::BadFps(fps));
        }
        if frames == 0 {
            return Err(VideoError::NoFrames);
        }
        let file = OutputFile::create(path)?;
        let out = SharedWriter(Arc::new(Mutex::new((BufWriter::new(file), None))));
        let image_error = |e: png::EncodingError| out.error(path, e);
        let mut encoder = png::Encoder::new(out.clone(), width, height);
        encoder.set_color(png::ColorType::Rgba);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::Fast);
        encoder.set_animated(frames, 0).map_err(image_error)?;
        encoder
            .set_frame_delay(1, fps as u16)
            .map_err(image_error)?;
        let encoder = encoder.write_header().map_err(image_error)?;
        Ok(Self {
            width,
            height,
            frames: 0,
            announced: frames,
            path: path.to_path_buf(),
            out,
            encoder,
        })
    }

    /// Appends one RGBA frame.
    ///
    /// # Errors
    /// [`VideoError::FrameLength`], [`VideoError::TooManyFrames`] past the announced
    /// number, or the write's error.
    pub fn push_frame(&mut self, rgba: &[u8]) -> Result<()> {
        check_frame(rgba, self.width, self.height, self.frames)?;
        if self.frames >= u64::from(self.announced) {
            return Err(VideoError::TooManyFrames(self.announced));
        }
        if let Err(e) = self.encoder.write_image_data(rgba) {
            return Err(self.out.error(&self.path, e));
        }
        self.frames += 1;
        Ok(())
    }

    /// Writes the end of the APNG and renames it into place; returns the number of frames.
    ///
    /// # Errors
    /// [`VideoError::MissingFrames`] when fewer frames were pushed than announced.
    pub fn finish(self) -> Result<u64> {
        if self.frames < u64::from(self.announced) {
            return Err(VideoError::MissingFrames {
                written: self.frames,
                announced: self.announced,
            });
        }
        let ApngWriter {
            encoder,
            frames,
            out,
            path,
            ..
        } = self;
        if let Err(e) = encoder.finish() {
            return Err(out.error(&path, e));
        }
        out.commit(&path, "PNG")?;
        Ok(frames)
    }
}

/// Writes `frames` (RGBA, `width * height * 4` bytes each) as an animated GIF.
pub fn write_gif<F: AsRef<[u8]>>(
    path: impl AsRef<Path>,
    frames: &[F],
    width: u32,
    height: u32,
    fps: u32,
) -> Result<()> {
    let mut w = GifWriter::create(path, width, height, fps)?;
    for f in frames {
        w.push_frame(f.as_ref())?;
    }
    w.finish().map(|_| ())
}

/// Name of frame `index` in a PNG sequence: `frame_000000.png`, ...
pub fn png_frame_name(index: u64) -> String {
    format!("frame_{index:06}.png")
}

fn is_frame_name(name: &str) -> bool {
    name.strip_prefix("frame_")
        .and_then(|s| s.strip_suffix(".png"))
        .is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
}

/// Streaming PNG-sequence writer: frames go into a hidden temporary folder beside `dir`
/// ([`omokage_files::OutputDir`]) which takes `dir`'s place on `finish`, in one atomic
/// exchange. An existing `dir` is replaced only if it is empty or holds nothing but
/// `frame_*.png` files (an earlier run); anything else is refused with
/// [`VideoError::DirNotEmpty`], by `create` and again by `finish`. Dropped without `finish`
/// (or on SIGINT/SIGTERM, once the binary installed the handler), the temporary folder and
/// its frames are removed.
#[derive(Debug)]
pub struct PngSequenceWriter {
    dir: PathBuf,
    out: OutputDir,
    width: u32,
    height: u32,
    frames: u64,
}

impl PngSequenceWriter {
    /// Creates the temporary folder next to `dir` for frames of `width` x `height` pixels.
    ///
    /// # Errors
    /// [`VideoError::BadSize`], [`VideoError::DirNotEmpty`] for a folder holding other files,
    /// [`VideoError::File`] for a file in the folder's place or a missing parent folder.
    pub fn create(dir: impl AsRef<Path>, width: u32, height: u32) -> Result<Self> {
        let dir = dir.as_ref().to_path_buf();
        validate_size(width, height)?;
        check_replaceable(&dir)?;
        let out = OutputDir::create(&dir, |d| {
            only_frames(d).map_err(|e| match e {
                VideoError::DirNotEmpty(_) => {
                    "is not empty and holds files other than frame_*.png".to_string()
                }
                other => other.to_string(),
            })
        })?;
        Ok(Self {
            dir,
            out,
            width,
            height,
            frames: 0,
        })
    }

    /// Writes the next frame as `frame_NNNNNN.png` (RGBA, 8 bit) into the temporary folder.
    pub fn push_frame(&mut self, rgba: &[u8]) -> Result<()> {
        check_frame(rgba, self.width, self.height, self.frames)?;
        let name = png_frame_name(self.frames);
        let path = self.out.path().join(&name);
        let shown = self.dir.join(&name);
        // The folder is our own fresh temporary: a new file in it cannot be a planted link.
        let file = File::options()
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(VideoError::io(&shown))?;
        let mut w = BufWriter::new(file);
        PngEncoder::new_with_quality(&mut w, CompressionType::Fast, FilterType::Sub)
            .write_image(
                rgba,
                self.width,
                self.height,
                image::ExtendedColorType::Rgba8,
            )
            .map_err(|e| VideoError::Image(format!("{}: {e}", shown.display())))?;
        w.flush().map_err(VideoError::io(&shown))?;
        self.frames += 1;
        Ok(())
    }

    /// Moves the finished sequence into place; returns the number of frames.
    pub fn finish(self) -> Result<u64> {
        if self.frames == 0 {
            return Err(VideoError::NoFrames);
        }
        // Someone may have put other files into the target while the frames were rendered.
        check_replaceable(&self.dir)?;
        self.out.commit()?;
        Ok(self.frames)
    }
}

/// Refuses a target folder that holds anything but frame files (a missing one is fine).
fn check_replaceable(dir: &Path) -> Result<()> {
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => only_frames(dir),
        _ => Ok(()),
    }
}

/// Whether folder `dir` holds nothing but `frame_*.png` files.
fn only_frames(dir: &Path) -> Result<()> {
    let entries = std::fs::read_dir(dir).map_err(VideoError::io(dir))?;
    for entry in entries {
        let entry = entry.map_err(VideoError::io(dir))?;
        let ok = entry.file_type().is_ok_and(|t| t.is_file())
            && entry.file_name().to_str().is_some_and(is_frame_name);
        if !ok {
            return Err(VideoError::DirNotEmpty(dir.to_path_buf()));
        }
    }
    Ok(())
}

/// Writes `frames` as `dir/frame_000000.png`, ... (atomically, see [`PngSequenceWriter`]).
pub fn write_png_frames<F: AsRef<[u8]>>(
    dir: impl AsRef<Path>,
    frames: &[F],
    width: u32,
    height: u32,
) -> Result<()> {
    let mut w = PngSequenceWriter::create(dir, width, height)?;
    for f in frames {
        w.push_frame(f.as_ref())?;
    }
    w.finish().map(|_| ())
}

/// Writes one RGBA image of `width` x `height` pixels as a PNG file, atomically (see
/// [`omokage_files::write_file`]).
pub fn write_png(path: impl AsRef<Path>, rgba: &[u8], width: u32, height: u32) -> Result<()> {
    let path = path.as_ref();
    validate_size(width, height)?;
    check_frame(rgba, width, height, 0)?;
    omokage_files::write_file(path, |w| {
        PngEncoder::new_with_quality(w, CompressionType::Fast, FilterType::Sub)
            .write_image(rgba, width, height, image::ExtendedColorType::Rgba8)
            .map_err(|e| VideoError::Image(format!("{}: {e}", path.display())))
    })
}
