//! A CPU software rasterizer for omokage's talking head: textured, lit, z-buffered
//! triangles into an RGBA image. No GPU and no system libraries.
//!
//! The caller maps its own mesh into a [`Mesh`] (borrowed slices), gives a [`Texture`]
//! (sRGB RGBA8), a [`Camera`], a [`Light`] and a model matrix, and reads the frame back
//! with [`Renderer::image`]. A [`Renderer`] owns its colour and depth buffers and is reused
//! frame after frame without reallocating.
//!
//! ```
//! use omokage_render::{Background, Camera, Light, Mesh, Renderer, Texture, transform};
//!
//! let positions = [[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, 0.0]];
//! let uvs = [[0.0, 1.0], [1.0, 1.0], [0.5, 0.0]];
//! let triangles = [[0, 1, 2]];
//! let mesh = Mesh { positions: &positions, normals: None, uvs: &uvs, triangles: &triangles, material: None, occlusion: None, specular: None };
//! let texture = Texture::solid([200, 120, 90, 255]);
//! let camera = Camera::perspective([0.0, 0.0, 3.0], [0.0; 3], [0.0, 1.0, 0.0], 0.8);
//! let mut renderer = Renderer::new(64, 64).unwrap();
//! renderer.clear(&Background::Color([0, 0, 0, 255]));
//! renderer.draw(&mesh, &texture, &camera, &Light::default(), transform::identity()).unwrap();
//! assert_eq!(renderer.image().len(), 64 * 64 * 4);
//! ```
//!
//! Conventions (used throughout the API):
//! - World and model space are right-handed, in the caller's *model units*; angles are in
//!   radians.
//! - Screen space is in pixels, origin at the top-left corner of the image, x to the right,
//!   y down; pixel `(i, j)` has its centre at `(i + 0.5, j + 0.5)`.
//! - Texture coordinates: `(0, 0)` is the top-left corner of the texture (its first row),
//!   `(1, 1)` the bottom-right corner (the glTF convention).
//! - Matrices are `[[f32; 4]; 4]` indexed `m[row][column]`, acting on column vectors
//!   (`p' = M p`): a translation lives in `m[0][3]`, `m[1][3]`, `m[2][3]`. See [`transform`].
//! - Front faces are counter-clockwise as seen by the camera, in model space (a model matrix
//!   with a negative determinant, i.e. a mirror, keeps the model's front faces in front).

// Index loops over small fixed-size arrays (vertex attributes, channels, matrix entries)
// read closer to the maths than iterator chains.
#![allow(clippy::needless_range_loop)]

mod dirty;
mod occlusion;
mod outline;
mod png_io;
mod raster;
mod scene;
mod texture;
pub mod transform;

pub use occlusion::Occlusion;
pub use png_io::{decode_png, encode_png, read_png, write_png};
pub use raster::{DrawOptions, DrawStats, Layer, Renderer, vertex_normals};
pub use scene::{Background, Camera, Light, Mesh, Projection};
pub use texture::{Texture, Wrap, linear_to_srgb8, srgb8_to_linear};

/// Largest accepted output image side, in pixels.
pub const MAX_IMAGE_SIZE: u32 = 8192;
/// Largest accepted texture side, in pixels.
pub const MAX_TEXTURE_SIZE: u32 = 16384;

/// Everything that can go wrong; no function of this crate panics on the caller's input.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// An output image side is zero or larger than [`MAX_IMAGE_SIZE`].
    #[error(
        "image size {width}x{height} is not supported: each side must be 1..={max} pixels",
        max = MAX_IMAGE_SIZE
    )]
    InvalidImageSize { width: u32, height: u32 },
    /// A texture side is zero or larger than [`MAX_TEXTURE_SIZE`].
    #[error(
        "texture size {width}x{height} is not supported: each side must be 1..={max} pixels",
        max = MAX_TEXTURE_SIZE
    )]
    InvalidTextureSize { width: u32, height: u32 },
    /// An RGBA buffer does not hold `width * height * 4` bytes.
    #[error(
        "{what} is {width}x{height} pixels, so it needs {expected} RGBA bytes, but has {actual}"
    )]
    RgbaSizeMismatch {
        what: &'static str,
        width: u32,
        height: u32,
        expected: usize,
        actual: usize,
    },
    /// A kept layer ([`Layer`]) is another size than the renderer it is restored into.
    #[error("a layer of {layer_width}x{layer_height} pixels cannot start a {width}x{height} frame")]
    LayerSize {
        layer_width: u32,
        layer_height: u32,
        width: u32,
        height: u32,
    },
    /// A triangle refers to a vertex the mesh does not have.
    #[error("triangle {triangle} refers to vertex {index}, but the mesh has {vertices} vertices")]
    IndexOutOfRange {
        triangle: usize,
        index: u32,
        vertices: usize,
    },
    /// A per-vertex or per-triangle attribute slice has the wrong length.
    #[error("mesh attribute `{attribute}` has {actual} entries, expected {expected}")]
    AttributeLength {
        attribute: &'static str,
        expected: usize,
        actual: usize,
    },
    /// A triangle's material id has no texture.
    #[error("triangle {triangle} has material {material}, but only {textures} textures were given")]
    MaterialOutOfRange {
        triangle: usize,
        material: u16,
        textures: usize,
    },
    /// The camera cannot form a view (e.g. eye equals target, up parallel to the view
    /// direction, field of view outside (0, pi), non-finite values).
    #[error("invalid camera: {0}")]
    InvalidCamera(&'static str),
    /// The light direction is zero or not finite, or an intensity is not finite.
    #[error("invalid light: {0}")]
    InvalidLight(&'static str),
    /// Ambient-occlusion settings out of range, or a mesh with non-finite positions.
    #[error("invalid occlusion bake: {0}")]
    InvalidOcclusion(&'static str),
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// PNG encoding or decoding failed.
    #[error("PNG: {0}")]
    Png(String),
    /// A file could not be read or written (not found, not a regular file, too large, a
    /// missing folder, a full disk, ...); the message names the path.
    #[error(transparent)]
    File(#[from] omokage_files::FilesError),
    /// A PNG file could not be decoded (broken, truncated, too large to decode).
    #[error("{}: not a usable PNG image: {reason}", path.display())]
    PngFile {
        /// The file as the caller named it.
        path: std::path::PathBuf,
        /// What is wrong with it.
        reason: String,
    },
}
