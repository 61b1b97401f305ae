//! The person directory:
//!
//! ```text
//! person/
//!   person.toml    what this is: name, source photos and their alignment, fit options
//!   mesh.bin       fitted mesh + mouth shapes (see `meshfile`)
//!   texture.png    the projected texture in the mesh's UV layout
//! ```
//!
//! `person.toml` (unknown fields are an error):
//!
//! ```toml
//! format_version = 1
//! name = "astronaut"
//! mesh = "mesh.bin"
//! texture = "texture.png"
//! views = ["front"]                 # or ["front", "side"]
//!
//! [fit]
//! k_per_metre = 26.19               # K of f(r) = exp(-K r)
//! k_times_head_height = 6.0
//! affine = true
//! smoothing = 1.0                   # lambda of the smoothed RBF (0: exact, the paper's)
//! texture_size = 1024
//! photo_coverage = 0.41             # skin texels mostly from the photos
//! shape_space = [0.8, -0.3, ...]    # the shape space's coefficients (standard deviations)
//!
//! [front]                           # and [side] when there is a side photo
//! photo = "front.jpg"               # file names only: no folder is recorded
//! points = "front.points.json"
//! image_size = [512, 512]
//! scale_px_per_m = 702.3            # weak-perspective alignment: pixel = s * (x, -y) + t
//! translation_px = [225.1, 108.3]
//! mirrored = false
//! rms_residual_px = 3.2
//!
//! [front.camera]                    # the photo's perspective camera, when one was solved
//! centre_m = [0.0, 0.05, 0.02]      # the model point the head turns about
//! angles_rad = [0.01, -0.03, 0.0]   # pitch, yaw, roll of the head as the photo shows it
//! offset_px = [3.1, -20.4]          # the centre's image, from the image centre
//! scale_px_per_m = 702.3            # magnification at the centre
//! distance_m = 0.92                 # camera to centre (focal length = scale * distance)
//! image_centre_px = [256.0, 256.0]  # principal point
//! ```
//!
//! [`Person::save`] writes everything into an exclusive temporary sibling folder, then puts
//! it in place in one atomic exchange ([`omokage_files::OutputDir`]): an existing person
//! directory (or an empty folder) is replaced, anything else is refused, and concurrent
//! writers of the same directory each leave a complete one. [`Person::load`] reads every
//! file bounded and regular-only, and validates it; a folder holding anything but the
//! person's files (hidden files aside) is refused, naming the stray entry.

use std::path::Path;

use omokage_files::{Limit, OutputDir, input};
use serde::{Deserialize, Serialize};

use crate::meshfile::HeadMesh;
use crate::{Person, PersonError};

/// Version of the person directory layout.
pub const FORMAT_VERSION: u32 = 1;
/// The description file of a person directory.
pub const INFO_FILE: &str = "person.toml";
/// The mesh file of a person directory.
pub const MESH_FILE: &str = "mesh.bin";
/// The texture file of a person directory.
pub const TEXTURE_FILE: &str = "texture.png";

/// `person.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PersonInfo {
    pub format_version: u32,
    pub name: String,
    /// File name of the mesh inside the directory.
    pub mesh: String,
    /// File name of the texture inside the directory.
    pub texture: String,
    /// `"front"`, and `"side"` if a side photo was used.
    pub views: Vec<String>,
    pub fit: FitInfo,
    pub front: SourceView,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub side: Option<SourceView>,
    /// The front photo's colour (sRGB) at the chest below the chin
    /// ([`crate::clothing::chest_colour`]), when the photo reaches that far down: the
    /// talking head's clothing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chest_colour: Option<[u8; 3]>,
}

/// Fit options and results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitInfo {
    pub k_per_metre: f64,
    pub k_times_head_height: f64,
    pub affine: bool,
    /// The smoothing lambda of the interpolation (before a point's confidence divides it);
    /// 0 is the paper's exact interpolation (and what files without it were made with).
    #[serde(default)]
    pub smoothing: f64,
    pub texture_size: u32,
    pub photo_coverage: f64,
    /// The generic head's shape-space coefficients the fit found, standard deviations
    /// (empty, and left out of the file, when the shape space was not used).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub shape_space: Vec<f64>,
}

/// One source photo and the alignment found for it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceView {
    /// The photo's file name (no folder: the person directory does not record where the
    /// user keeps their photos).
    pub photo: String,
    /// The points file's file name (no folder); `"automatic"` when the points were found
    /// automatically and not saved to a file.
    pub points: String,
    /// `[width, height]` of the upright photo, pixels.
    pub image_size: [u32; 2],
    /// Pixels per metre.
    pub scale_px_per_m: f64,
    /// Pixel position of the model plane's origin.
    pub translation_px: [f64; 2],
    /// The side photo showed the left profile and was mirrored.
    pub mirrored: bool,
    /// Root-mean-square distance of the fitted feature points from the marked ones, pixels.
    pub rms_residual_px: f64,
    /// The photo's perspective camera, when the fit solved one (`scale_px_per_m` and
    /// `translation_px` are then its weak-perspective equivalent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<SourceCamera>,
}

/// A photo's perspective camera in `person.toml` (see `omokage_face_fit::Camera`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceCamera {
    /// The model point the head turns about, metres.
    pub centre_m: [f64; 3],
    /// Head rotation in the view's frame (pitch, yaw, roll as the photo shows it), radians.
    pub angles_rad: [f64; 3],
    /// Pixel offset of the centre's image from the image centre.
    pub offset_px: [f64; 2],
    /// Magnification at the centre, pixels per metre.
    pub scale_px_per_m: f64,
    /// Camera to centre, metres.
    pub distance_m: f64,
    /// The principal point, pixels.
    pub image_centre_px: [f64; 2],
}

impl SourceCamera {
    /// The record of `camera`.
    pub fn of(camera: &omokage_face_fit::Camera) -> SourceCamera {
        SourceCamera {
            centre_m: camera.centre,
            angles_rad: camera.angles,
            offset_px: camera.offset_px,
            scale_px_per_m: camera.scale,
            distance_m: camera.distance_m,
            image_centre_px: camera.image_centre,
        }
    }

    /// The camera again, for `view`.
    pub fn camera(&self, view: omokage_face_fit::View) -> omokage_face_fit::Camera {
        omokage_face_fit::Camera {
            view,
            centre: self.centre_m,
            angles: self.angles_rad,
            offset_px: self.offset_px,
            scale: self.scale_px_per_m,
            distance_m: self.distance_m,
            image_centre: self.image_centre_px,
        }
    }

    fn validate(&self, which: &str) -> Result<(), String> {
        let finite = self
            .centre_m
            .iter()
            .chain(&self.angles_rad)
            .chain(&self.offset_px)
            .chain(&self.image_centre_px)
            .all(|x| x.is_finite());
        if !finite {
            return Err(format!("{which}.camera has a value that is not a number"));
        }
        if self
            .angles_rad
            .iter()
            .any(|a| a.abs() > std::f64::consts::FRAC_PI_2)
        {
            return Err(format!(
                "{which}.camera.angles_rad = {:?} (more than a quarter turn)",
                self.angles_rad
            ));
        }
        positive(
            &format!("{which}.camera.scale_px_per_m"),
            self.scale_px_per_m,
        )?;
        positive(&format!("{which}.camera.distance_m"), self.distance_m)?;
        Ok(())
    }
}

/// `Ok` when `x` is a positive number; otherwise the message naming the field.
fn positive(name: &str, x: f64) -> Result<(), String> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(format!("{name} = {x} (a positive number is expected)"))
    }
}

fn file_name_ok(name: &str) -> bool {
    !name.is_empty()
        && !name.contains(['/', '\\'])
        && name != "."
        && name != ".."
        && !name.starts_with('.')
}

impl PersonInfo {
    fn validate(&self) -> Result<(), String> {
        if self.format_version != FORMAT_VERSION {
            return Err(format!(
                "format_version {} (this build reads {FORMAT_VERSION})",
                self.format_version
            ));
        }
        if !file_name_ok(&self.mesh) || !file_name_ok(&self.texture) {
            return Err("mesh and texture must be plain file names in the directory".into());
        }
        positive("fit.k_per_metre", self.fit.k_per_metre)?;
        positive("fit.k_times_head_height", self.fit.k_times_head_height)?;
        if !(self.fit.smoothing.is_finite() && self.fit.smoothing >= 0.0) {
            return Err(format!(
                "fit.smoothing = {} (a number >= 0)",
                self.fit.smoothing
            ));
        }
        if !(16..=8192).contains(&self.fit.texture_size) {
            return Err(format!(
                "fit.texture_size = {} (16 to 8192 pixels)",
                self.fit.texture_size
            ));
        }
        if let Some(a) = self.fit.shape_space.iter().find(|a| !a.is_finite()) {
            return Err(format!(
                "fit.shape_space holds {a} (coefficients are finite numbers)"
            ));
        }
        if !(0.0..=1.0).contains(&self.fit.photo_coverage) {
            return Err(format!(
                "fit.photo_coverage = {} (a fraction 0 to 1)",
                self.fit.photo_coverage
            ));
        }
        let expected: &[&str] = if self.side.is_some() {
            &["front", "side"]
        } else {
            &["front"]
        };
        if self.views != expected {
            return Err(format!(
                "views = {:?}, but the file describes {:?}",
                self.views, expected
            ));
        }
        for (which, v) in
            std::iter::once(("front", &self.front)).chain(self.side.iter().map(|s| ("side", s)))
        {
            if v.image_size[0] == 0 || v.image_size[1] == 0 {
                return Err(format!("{which}.image_size = {:?}", v.image_size));
            }
            positive(&format!("{which}.scale_px_per_m"), v.scale_px_per_m)?;
            if !v.translation_px.iter().all(|x| x.is_finite()) {
                return Err(format!("{which}.translation_px = {:?}", v.translation_px));
            }
            if !(v.rms_residual_px.is_finite() && v.rms_residual_px >= 0.0) {
                return Err(format!("{which}.rms_residual_px = {}", v.rms_residual_px));
            }
            if let Some(c) = &v.camera {
                c.validate(which)?;
            }
        }
        Ok(())
    }
}

/// Whether the folder `dir` may be replaced by a person directory: it is empty, or holds
/// only a person directory's files (with its `person.toml`). A folder with anything else in
/// it (the user's photos, another program's files) is never replaced.
///
/// Another fit writing the same directory swaps its folder in atomically and then empties
/// the old one; a listing that began just before the swap reads the old folder as it is
/// being emptied (a `mesh.bin` without its `person.toml`), so a refusal is looked at again
/// a few times before it stands.
fn replaceable(dir: &Path) -> Result<(), String> {
    let mut result = replaceable_now(dir);
    for _ in 0..REPLACEABLE_RETRIES {
        if result.is_ok() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
        result = replaceable_now(dir);
    }
    result
}

/// How many times [`replaceable`] looks again at a folder it would refuse.
const REPLACEABLE_RETRIES: usize = 3;

/// One look of [`replaceable`].
fn replaceable_now(dir: &Path) -> Result<(), String> {
    let entries = std::fs::read_dir(dir).map_err(|e| format!("cannot list it: {e}"))?;
    let mut has_info = false;
    for e in entries {
        let e = e.map_err(|e| format!("cannot list it: {e}"))?;
        let name = e.file_name();
        match name.to_str() {
            Some(INFO_FILE) => has_info = true,
            Some(MESH_FILE) | Some(TEXTURE_FILE) => {}
            _ => {
                return Err(format!(
                    "exists and is not a person directory (it holds {:?}); refusing to replace it",
                    name
                ));
            }
        }
    }
    if has_info
        || std::fs::read_dir(dir)
            .map(|mut d| d.next().is_none())
            .unwrap_or(false)
    {
        Ok(())
    } else {
        Err("exists and is not a person directory (no person.toml); refusing to replace it".into())
    }
}

/// Reads a file of a person directory (bounded, regular files only); a missing file is
/// [`PersonError::Missing`].
pub(crate) fn read_member(path: &Path, limit: Limit) -> Result<Vec<u8>, PersonError> {
    input::read(path, limit).map_err(|e| match e {
        omokage_files::FilesError::Io { source, .. }
            if source.kind() == std::io::ErrorKind::NotFound =>
        {
            PersonError::Missing {
                path: path.to_path_buf(),
            }
        }
        e => PersonError::File(e),
    })
}

impl Person {
    /// Loads and validates a person directory: every file is read bounded and regular-only
    /// ([`Limit::SETTINGS`], [`Limit::MESH`], [`Limit::IMAGE`]).
    ///
    /// # Errors
    /// [`PersonError`] naming the file and the problem: missing, not a regular file, too
    /// large, corrupt (wrong types, counts, non-finite or implausible values, a broken PNG),
    /// or a stray entry in the folder.
    pub fn load(dir: &Path) -> Result<Person, PersonError> {
        match std::fs::metadata(dir) {
            Ok(m) if m.is_dir() => {}
            Ok(_) => {
                return Err(PersonError::Corrupt {
                    path: dir.to_path_buf(),
                    message: "is not a folder (a person directory is a folder)".into(),
                });
            }
            Err(e) => {
                return Err(PersonError::Read {
                    path: dir.to_path_buf(),
                    source: e,
                });
            }
        }
        let info_path = dir.join(INFO_FILE);
        let text = String::from_utf8(read_member(&info_path, Limit::SETTINGS)?).map_err(|e| {
            PersonError::Corrupt {
                path: info_path.clone(),
                message: format!(
                    "is not UTF-8 text (invalid bytes at byte {})",
                    e.utf8_error().valid_up_to()
                ),
            }
        })?;
        let info: PersonInfo = toml::from_str(&text).map_err(|e| PersonError::Corrupt {
            path: info_path.clone(),
            message: e.to_string().trim_end().to_string(),
        })?;
        info.validate().map_err(|message| PersonError::Corrupt {
            path: info_path.clone(),
            message,
        })?;
        let listing = std::fs::read_dir(dir).map_err(|source| PersonError::Read {
            path: dir.to_path_buf(),
            source,
        })?;
        for e in listing {
            let e = e.map_err(|source| PersonError::Read {
                path: dir.to_path_buf(),
                source,
            })?;
            let name = e.file_name();
            let known = name.to_str().is_some_and(|n| {
                n == INFO_FILE || n == info.mesh || n == info.texture || n.starts_with('.')
            });
            if !known {
                return Err(PersonError::Corrupt {
                    path: e.path(),
                    message: format!(
                        "is not part of a person directory (expected only {INFO_FILE}, {} and {})",
                        info.mesh, info.texture
                    ),
                });
            }
        }
        let mesh_path = dir.join(&info.mesh);
        let mesh = HeadMesh::read(&mesh_path)?;
        let tex_path = dir.join(&info.texture);
        let bytes = read_member(&tex_path, Limit::IMAGE)?;
        let texture = omokage_render::decode_png(&bytes).map_err(|e| PersonError::Corrupt {
            path: tex_path.clone(),
            message: format!("not a usable PNG texture: {e}"),
        })?;
        if texture.width() != info.fit.texture_size || texture.height() != info.fit.texture_size {
            return Err(PersonError::Corrupt {
                path: tex_path,
                message: format!(
                    "is {} x {} px, {INFO_FILE} says {} x {}",
                    texture.width(),
                    texture.height(),
                    info.fit.texture_size,
                    info.fit.texture_size
                ),
            });
        }
        Ok(Person {
            info,
            mesh,
            texture,
        })
    }

    /// Writes the person directory atomically (see the module documentation).
    ///
    /// # Errors
    /// [`PersonError::Invalid`] for an invalid mesh or description, [`PersonError::File`]
    /// when the folder cannot be written or may not be replaced.
    pub fn save(&self, dir: &Path) -> Result<(), PersonError> {
        self.mesh
            .validate()
            .map_err(|m| PersonError::Invalid(format!("mesh: {m}")))?;
        self.info.validate().map_err(PersonError::Invalid)?;
        let text = toml::to_string_pretty(&self.info)
            .map_err(|e| PersonError::Invalid(format!("person.toml: {e}")))?;
        let png = omokage_render::encode_png(
            self.texture.width(),
            self.texture.height(),
            self.texture.rgba(),
        )?;
        let out = OutputDir::create(dir, replaceable)?;
        let write = |file: &str, bytes: &[u8]| -> Result<(), PersonError> {
            let p = out.path().join(file);
            std::fs::write(&p, bytes).map_err(|source| PersonError::Write {
                path: dir.join(file),
                source,
            })
        };
        write(INFO_FILE, text.as_bytes())?;
        write(&self.info.mesh, &self.mesh.to_bytes())?;
        write(&self.info.texture, &png)?;
        out.commit()?;
        Ok(())
    }
}
