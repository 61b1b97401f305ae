//! A person's head (paper section 4.2 and Fig. 4): the generic head fitted to the person's
//! marked photos, its mouth shapes deformed the same way, and a texture projected from the
//! photos.
//!
//! - [`photo`]: reading PNG / JPEG photos with size checks before decoding.
//! - [`build_person`] / [`build_person_from`]: points files + photos -> [`Person`] (fit with
//!   `omokage-face-fit`, then [`texture::project_texture`]).
//! - [`Person::save`] / [`Person::load`]: the person directory (`person.toml`, `mesh.bin`,
//!   `texture.png`; see [`dir`] and [`meshfile`]), written atomically, loaded with
//!   validation.
//! - [`glb::export_glb`]: a glTF 2.0 binary with the mouth shapes as morph targets.
//! - [`preview`]: software-rendered front / side views; [`template`]: the labelled diagram
//!   of where each feature point belongs.
//!
//! Units and axes are the generic model's: metres, y up, z toward the viewer, x to the
//! subject's left; UV v downward.

#![allow(clippy::needless_range_loop)]

pub mod check;
pub mod clothing;
pub mod dir;
mod font;
pub mod glb;
pub mod meshfile;
pub mod photo;
pub mod preview;
pub mod synthetic;
pub mod template;
pub mod texture;

pub use texture::generic_texture;

use std::path::{Path, PathBuf};

pub use dir::{PersonInfo, SourceView};
pub use meshfile::{HeadMesh, Shape};
use omokage_face_fit::{FitError, FitOptions, PointsFile, ViewFit};
/// The shared file input and output module, re-exported for callers of this crate.
pub use omokage_files as files;
use omokage_generic_model::{GenericModel, View};
pub use omokage_render::Texture;
pub use photo::{MAX_PHOTO_PIXELS, MAX_PHOTO_SIDE, Photo, PhotoError};

/// Default side of the person's texture, pixels (the generic skin's size).
pub const DEFAULT_TEXTURE_SIZE: u32 = 1024;

/// Everything that can go wrong in this crate.
#[derive(Debug, thiserror::Error)]
pub enum PersonError {
    #[error(transparent)]
    Photo(#[from] PhotoError),
    #[error(transparent)]
    File(#[from] omokage_files::FilesError),
    #[error("{path}: cannot read: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: cannot write: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Points {
        path: PathBuf,
        #[source]
        source: FitError,
    },
    #[error(
        "{points}: the points file says the photo is {points_size:?} px, but {photo} is {photo_size:?} px"
    )]
    PhotoSizeMismatch {
        points: PathBuf,
        photo: PathBuf,
        points_size: [u32; 2],
        photo_size: [u32; 2],
    },
    #[error("fitting the generic head failed: {0}")]
    Fit(#[source] FitError),
    #[error("{path}: {message}")]
    Corrupt { path: PathBuf, message: String },
    #[error("{path} is missing (not a person directory?)")]
    Missing { path: PathBuf },
    #[error("rendering failed: {0}")]
    Render(#[from] omokage_render::RenderError),
    #[error("the generic head could not be loaded: {0}")]
    Model(#[from] omokage_generic_model::LoadError),
    #[error("{0}")]
    Invalid(String),
}

/// A person's head, in memory.
#[derive(Debug, Clone)]
pub struct Person {
    /// What `person.toml` holds.
    pub info: PersonInfo,
    /// Fitted mesh and mouth shapes.
    pub mesh: HeadMesh,
    /// Texture in the mesh's UV layout (sRGB RGBA8).
    pub texture: Texture,
}

/// One photo and its marked feature points, in memory.
pub struct MarkedPhoto<'a> {
    pub photo: &'a Photo,
    pub points: &'a PointsFile,
    /// Where the photo and points came from (their file names are stored in `person.toml`).
    pub photo_path: PathBuf,
    pub points_path: PathBuf,
}

/// Options of [`build_person`].
#[derive(Debug, Clone, PartialEq)]
pub struct BuildOptions {
    /// The person's name (for `person.toml` and the glTF node).
    pub name: String,
    /// `K * head height` (see `omokage_face_fit::DEFAULT_K_TIMES_HEAD_HEIGHT`); `None`: the
    /// default.
    pub k_times_head_height: Option<f64>,
    /// Add the affine term to the interpolation (face-fit's default: `true`).
    pub affine: bool,
    /// Side of the square texture, pixels (16..=8192).
    pub texture_size: u32,
    /// Weigh the points by their confidences, when the points have them
    /// (`omokage_face_fit::FitOptions::use_confidence`; default `true`).
    pub use_confidence: bool,
    /// How the photos are taken to show the head (face-fit's default: a perspective
    /// camera per photo).
    pub projection: omokage_face_fit::Projection,
    /// How the field meets the points (face-fit's default: smoothed radial basis
    /// functions).
    pub method: omokage_face_fit::Method,
    /// Fit the generic head's shape space first (`omokage_face_fit::FitOptions::shape_space`;
    /// default `true`).
    pub shape_space: bool,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            name: "person".into(),
            k_times_head_height: None,
            affine: true,
            texture_size: DEFAULT_TEXTURE_SIZE,
            use_confidence: true,
            projection: omokage_face_fit::Projection::Perspective,
            method: omokage_face_fit::Method::Smooth,
            shape_space: true,
        }
    }
}

/// Reads and validates a points file: a regular UTF-8 file of at most
/// [`omokage_files::Limit::SETTINGS`] bytes.
pub fn read_points(path: &Path) -> Result<PointsFile, PersonError> {
    let text = omokage_files::input::read_text(path, omokage_files::Limit::SETTINGS)?;
    PointsFile::from_json(&text).map_err(|source| PersonError::Points {
        path: path.to_path_buf(),
        source,
    })
}

/// Paths of one view's inputs.
#[derive(Debug, Clone)]
pub struct ViewPaths {
    pub photo: PathBuf,
    pub points: PathBuf,
}

/// Builds a person from files: reads the photos (PNG / JPEG) and points files, checks that
/// they belong together, fits and projects the texture. `progress` gets one line per step.
pub fn build_person(
    model: &GenericModel,
    front: &ViewPaths,
    side: Option<&ViewPaths>,
    options: &BuildOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<Person, PersonError> {
    let load = |v: &ViewPaths, view: View| -> Result<(Photo, PointsFile), PersonError> {
        let points = read_points(&v.points)?;
        points
            .validate_for(model, view)
            .map_err(|source| PersonError::Points {
                path: v.points.clone(),
                source,
            })?;
        let photo = Photo::read(&v.photo)?;
        if [photo.width, photo.height] != points.image_size {
            return Err(PersonError::PhotoSizeMismatch {
                points: v.points.clone(),
                photo: v.photo.clone(),
                points_size: points.image_size,
                photo_size: [photo.width, photo.height],
            });
        }
        Ok((photo, points))
    };
    progress(&format!("reading {}", front.photo.display()));
    let (fp, fpts) = load(front, View::Front)?;
    let side_data = match side {
        Some(s) => {
            progress(&format!("reading {}", s.photo.display()));
            Some(load(s, View::Side)?)
        }
        None => None,
    };
    let front_in = MarkedPhoto {
        photo: &fp,
        points: &fpts,
        photo_path: front.photo.clone(),
        points_path: front.points.clone(),
    };
    let side_in = side_data
        .as_ref()
        .zip(side)
        .map(|((p, pts), s)| MarkedPhoto {
            photo: p,
            points: pts,
            photo_path: s.photo.clone(),
            points_path: s.points.clone(),
        });
    build_person_from(model, &front_in, side_in.as_ref(), options, progress)
}

/// Builds a person from photos and points in memory (see [`build_person`]).
pub fn build_person_from<'a>(
    model: &GenericModel,
    front: &MarkedPhoto<'a>,
    side: Option<&MarkedPhoto<'a>>,
    options: &BuildOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<Person, PersonError> {
    if !(16..=8192).contains(&options.texture_size) {
        return Err(PersonError::Invalid(format!(
            "texture size {} is not in 16..=8192",
            options.texture_size
        )));
    }
    for m in std::iter::once(front).chain(side) {
        if [m.photo.width, m.photo.height] != m.points.image_size {
            return Err(PersonError::PhotoSizeMismatch {
                points: m.points_path.clone(),
                photo: m.photo_path.clone(),
                points_size: m.points.image_size,
                photo_size: [m.photo.width, m.photo.height],
            });
        }
    }
    let k = match options.k_times_head_height {
        Some(c) if !(c.is_finite() && c > 0.0) => {
            return Err(PersonError::Invalid(format!(
                "K x head height must be positive, got {c}"
            )));
        }
        Some(c) => Some(c / model.head_height as f64),
        None => None,
    };
    let fit_options = FitOptions {
        k,
        affine: options.affine,
        use_confidence: options.use_confidence,
        projection: options.projection,
        method: options.method,
        shape_space: options.shape_space,
    };
    progress(&format!(
        "fitting the generic head to {} feature points{}",
        front.points.points.len(),
        side.map_or(String::new(), |s| format!(
            " (front) and {} (side)",
            s.points.points.len()
        ))
    ));
    // The photo's EXIF focal length starts its camera, unless the points file gives one.
    let mut with_focal = |m: &MarkedPhoto<'a>, which: &str| -> std::borrow::Cow<'a, PointsFile> {
        match (m.points.focal_px, m.photo.focal_px()) {
            (None, Some(f)) if options.projection == omokage_face_fit::Projection::Perspective => {
                progress(&format!(
                    "the {which} photo's EXIF focal length: {} mm (35 mm equivalent), {f:.0} px",
                    m.photo.focal_35mm_mm.unwrap_or_default()
                ));
                std::borrow::Cow::Owned(PointsFile {
                    focal_px: Some(f),
                    ..m.points.clone()
                })
            }
            _ => std::borrow::Cow::Borrowed(m.points),
        }
    };
    let front_points = with_focal(front, "front");
    let side_points = side.map(|s| with_focal(s, "side"));
    let head = omokage_face_fit::fit(model, &front_points, side_points.as_deref(), &fit_options)
        .map_err(PersonError::Fit)?;
    progress(&format!(
        "projecting the photo{} into a {} px texture",
        if side.is_some() { "s" } else { "" },
        options.texture_size
    ));
    let uvs = person_uvs(model);
    let tex = texture::project_texture(
        model,
        &head.positions,
        &uvs,
        texture::ProjectionView {
            photo: front.photo,
            fit: &head.front,
        },
        side.zip(head.side.as_ref())
            .map(|(s, f)| texture::ProjectionView {
                photo: s.photo,
                fit: f,
            }),
        options.texture_size,
    )?;
    let mesh = HeadMesh {
        positions: head.positions.clone(),
        uvs,
        triangles: model.triangles.clone(),
        materials: model.triangle_materials.iter().map(|m| m.index()).collect(),
        shapes: head
            .mouth_shapes
            .iter()
            .map(|s| Shape {
                name: s.name.clone(),
                deltas: s.deltas.clone(),
            })
            .collect(),
    };
    let source = |m: &MarkedPhoto, f: &ViewFit| SourceView {
        photo: file_name_of(&m.photo_path),
        points: file_name_of(&m.points_path),
        image_size: [m.photo.width, m.photo.height],
        scale_px_per_m: f.scale,
        translation_px: f.translation,
        mirrored: f.mirrored,
        rms_residual_px: f.rms_residual_px,
        camera: f.camera.as_ref().map(dir::SourceCamera::of),
    };
    let info = PersonInfo {
        format_version: dir::FORMAT_VERSION,
        name: options.name.clone(),
        mesh: dir::MESH_FILE.into(),
        texture: dir::TEXTURE_FILE.into(),
        views: if side.is_some() {
            vec!["front".into(), "side".into()]
        } else {
            vec!["front".into()]
        },
        fit: dir::FitInfo {
            k_per_metre: head.k,
            k_times_head_height: head.k * model.head_height as f64,
            affine: options.affine,
            smoothing: options.method.smoothing(),
            texture_size: options.texture_size,
            photo_coverage: tex.photo_coverage,
            shape_space: head.shape.clone(),
        },
        front: source(front, &head.front),
        side: side.zip(head.side.as_ref()).map(|(s, f)| source(s, f)),
        chest_colour: clothing::chest_colour(model, &head.positions, front.photo, &head.front),
    };
    Ok(Person {
        info,
        mesh,
        texture: tex.texture,
    })
}

/// The last component of `path` (what `person.toml` records of an input: never its folder).
fn file_name_of(path: &Path) -> String {
    path.file_name()
        .map_or_else(|| "unnamed".into(), |n| n.to_string_lossy().into_owned())
}

/// The person's texture coordinates: the generic head's, except that each eyeball gets its
/// own, 5.5 times larger area in a part of the texture the generic layout leaves empty
/// (u 0.60-0.96, v 0.18-0.44). In the generic layout both eyeballs share one small area
/// (about 60 x 17 texels at 1024 px), too small and ambiguous for the photo's eyes.
/// Falls back to the generic UVs if the layout is not the expected one.
pub fn person_uvs(model: &GenericModel) -> Vec<[f32; 2]> {
    use omokage_generic_model::Material;
    let mut uvs = model.uvs.clone();
    let mut eye = vec![false; uvs.len()];
    let mut other = vec![false; uvs.len()];
    for (t, m) in model.triangles.iter().zip(&model.triangle_materials) {
        for &i in t {
            if *m == Material::Eyes {
                eye[i as usize] = true;
            } else {
                other[i as usize] = true;
            }
        }
    }
    if eye.iter().zip(&other).any(|(&e, &o)| e && o) {
        return uvs;
    }
    const SCALE: f32 = 5.5;
    for (left, v_base) in [(true, 0.18f32), (false, 0.31)] {
        let verts: Vec<usize> = (0..uvs.len())
            .filter(|&i| eye[i] && (model.positions[i][0] > 0.0) == left)
            .collect();
        let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for &i in &verts {
            for k in 0..2 {
                lo[k] = lo[k].min(model.uvs[i][k]);
                hi[k] = hi[k].max(model.uvs[i][k]);
            }
        }
        if verts.is_empty() || (hi[0] - lo[0]) * SCALE > 0.36 || (hi[1] - lo[1]) * SCALE > 0.125 {
            return model.uvs.clone();
        }
        for &i in &verts {
            uvs[i] = [
                0.60 + (model.uvs[i][0] - lo[0]) * SCALE,
                v_base + (model.uvs[i][1] - lo[1]) * SCALE,
            ];
        }
    }
    uvs
}

/// Area-weighted unit vertex normals; vertices without area get `(0, 0, 1)`.
pub fn vertex_normals(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let mut n = vec![[0.0f32; 3]; positions.len()];
    for t in triangles {
        let c = omokage_generic_model::triangle_normal(positions, *t);
        for &i in t {
            for k in 0..3 {
                n[i as usize][k] += c[k];
            }
        }
    }
    for v in &mut n {
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if l > 1e-20 && l.is_finite() {
            for x in v.iter_mut() {
                *x /= l;
            }
        } else {
            *v = [0.0, 0.0, 1.0];
        }
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eyes_get_their_own_texture_areas() {
        let m = GenericModel::load().unwrap();
        let uvs = person_uvs(&m);
        let eye = omokage_generic_model::Material::Eyes;
        let mut moved = 0;
        for (t, mat) in m.triangles.iter().zip(&m.triangle_materials) {
            for &i in t {
                let uv = uvs[i as usize];
                if *mat == eye {
                    assert!(
                        uv[0] >= 0.6 && uv[0] <= 0.96 && uv[1] >= 0.18 && uv[1] <= 0.44,
                        "{uv:?}"
                    );
                    moved += 1;
                } else {
                    assert_eq!(uv, m.uvs[i as usize]);
                }
            }
        }
        assert!(moved > 100);
    }
}
