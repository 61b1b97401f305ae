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
//! texture_size = 1024
//! photo_coverage = 0.41             # skin texels mostly from the photos
//!
//! [front]                           # and [side] when there is a side photo
//! photo = "/path/front.jpg"
//! points = "/path/front.points.json"
//! image_size = [512, 512]
//! scale_px_per_m = 702.3            # weak-perspective alignment: pixel = s * (x, -y) + t
//! translation_px = [225.1, 108.3]
//! mirrored = false
//! rms_residual_px = 3.2
//! ```
//!
//! [`Person::save`] writes everything into a temporary sibling directory, then renames it
//! into place (an existing person directory is replaced; any other existing, non-empty
//! path is refused). [`Person::load`] validates every file.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::meshfile::HeadMesh;
use crate::{Person, PersonError};

/// Version of the person directory layout.
pub const FORMAT_VERSION: u32 = 1;
pub const INFO_FILE: &str = "person.toml";
pub const MESH_FILE: &str = "mesh.bin";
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
}

/// Fit options and results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitInfo {
    pub k_per_metre: f64,
    pub k_times_head_height: f64,
    pub affine: bool,
    pub texture_size: u32,
    pub photo_coverage: f64,
}

/// One source photo and the alignment found for it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceView {
    pub photo: String,
    pub points: String,
    pub image_size: [u32; 2],
    /// Pixels per metre.
    pub scale_px_per_m: f64,
    /// Pixel position of the model plane's origin.
    pub translation_px: [f64; 2],
    /// The side photo showed the left profile and was mirrored.
    pub mirrored: bool,
    pub rms_residual_px: f64,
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
        if !(self.fit.k_per_metre.is_finite() && self.fit.k_per_metre > 0.0) {
            return Err(format!("fit.k_per_metre = {}", self.fit.k_per_metre));
        }
        Ok(())
    }
}

/// A read error naming the file: [`PersonError::Missing`] when it does not exist.
pub(crate) fn io_read(path: &Path, source: std::io::Error) -> PersonError {
    if source.kind() == std::io::ErrorKind::NotFound {
        PersonError::Missing {
            path: path.to_path_buf(),
        }
    } else {
        PersonError::Read {
            path: path.to_path_buf(),
            source,
        }
    }
}

impl Person {
    /// Loads and validates a person directory.
    pub fn load(dir: &Path) -> Result<Person, PersonError> {
        let info_path = dir.join(INFO_FILE);
        let text = std::fs::read_to_string(&info_path).map_err(|e| io_read(&info_path, e))?;
        let info: PersonInfo = toml::from_str(&text).map_err(|e| PersonError::Corrupt {
            path: info_path.clone(),
            message: e.to_string(),
        })?;
        info.validate().map_err(|message| PersonError::Corrupt {
            path: info_path.clone(),
            message,
        })?;
        let mesh_path = dir.join(&info.mesh);
        let mesh = HeadMesh::read(&mesh_path)?;
        let tex_path = dir.join(&info.texture);
        let bytes = std::fs::read(&tex_path).map_err(|e| io_read(&tex_path, e))?;
        let texture = omokage_render::decode_png(&bytes).map_err(|e| PersonError::Corrupt {
            path: tex_path.clone(),
            message: e.to_string(),
        })?;
        Ok(Person {
            info,
            mesh,
            texture,
        })
    }

    /// Writes the person directory atomically (see the module documentation).
    pub fn save(&self, dir: &Path) -> Result<(), PersonError> {
        self.mesh
            .validate()
            .map_err(|m| PersonError::Invalid(format!("mesh: {m}")))?;
        self.info.validate().map_err(PersonError::Invalid)?;
        let name = dir
            .file_name()
            .ok_or_else(|| {
                PersonError::Invalid(format!("{}: not a directory name", dir.display()))
            })?
            .to_string_lossy()
            .into_owned();
        let parent = match dir.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let werr = |path: &Path| {
            let path = path.to_path_buf();
            move |source| PersonError::Write { path, source }
        };
        // refuse to replace something that is not a person directory
        let replace = match std::fs::symlink_metadata(dir) {
            Ok(m) if m.is_dir() => {
                let empty = std::fs::read_dir(dir).map_err(werr(dir))?.next().is_none();
                if !empty && !dir.join(INFO_FILE).is_file() {
                    return Err(PersonError::NotAPersonDir {
                        path: dir.to_path_buf(),
                    });
                }
                true
            }
            Ok(_) => {
                return Err(PersonError::NotAPersonDir {
                    path: dir.to_path_buf(),
                });
            }
            Err(_) => false,
        };
        let pid = std::process::id();
        let tmp = parent.join(format!(".{name}.tmp-{pid}"));
        let _ = std::fs::remove_dir_all(&tmp);
        let result = (|| -> Result<(), PersonError> {
            std::fs::create_dir(&tmp).map_err(werr(&tmp))?;
            let text = toml::to_string_pretty(&self.info)
                .map_err(|e| PersonError::Invalid(format!("person.toml: {e}")))?;
            let write = |file: &str, bytes: &[u8]| -> Result<(), PersonError> {
                let p = tmp.join(file);
                let mut f = std::fs::File::create(&p).map_err(werr(&p))?;
                std::io::Write::write_all(&mut f, bytes).map_err(werr(&p))?;
                f.sync_all().map_err(werr(&p))
            };
            write(INFO_FILE, text.as_bytes())?;
            write(&self.info.mesh, &self.mesh.to_bytes())?;
            let png = omokage_render::encode_png(
                self.texture.width(),
                self.texture.height(),
                self.texture.rgba(),
            )?;
            write(&self.info.texture, &png)?;
            if replace {
                let old = parent.join(format!(".{name}.old-{pid}"));
                let _ = std::fs::remove_dir_all(&old);
                std::fs::rename(dir, &old).map_err(werr(dir))?;
                if let Err(e) = std::fs::rename(&tmp, dir) {
                    let _ = std::fs::rename(&old, dir);
                    return Err(PersonError::Write {
                        path: dir.to_path_buf(),
                        source: e,
                    });
                }
                let _ = std::fs::remove_dir_all(&old);
            } else {
                std::fs::rename(&tmp, dir).map_err(werr(dir))?;
            }
            Ok(())
        })();
        if result.is_err() {
            let _ = std::fs::remove_dir_all(&tmp);
        }
        result
    }
}
