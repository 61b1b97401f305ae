//! Synthetic photos of a head with the generic topology (e.g. the generic head itself or a
//! ground-truth person), with exact feature points: for tests and benchmarks.
//!
//! - [`photograph`]: an orthographic, upright head on a flat grey background (the points
//!   are exactly the weak-perspective model face fit assumes).
//! - [`texture_of`]: the texture of the person fitted from such photos.
//! - [`photograph_shot`]: a photo like the ones people bring, described by a
//!   [`CameraShot`] (perspective phone camera at 0.6-1.5 m, the head slightly turned, a
//!   room or outdoor background, neck and clothes, varied skin and light, noise and JPEG),
//!   with the exact points and a [`ShotTruth`] saying which of them are visible.
//!   [`CameraShot::random`] draws realistic shots from a seed.

mod background;
mod body;
mod rng;
mod shot;

pub use background::{BackgroundKind, background_rgb};
pub use body::Body;
pub use shot::{
    CLEAR_SEARCH_PX, CameraShot, FULL_FRAME_DIAGONAL_MM, GENERIC_SKIN, MAX_HAIR_M, MAX_SHOT_SIDE,
    OUTLINE_ALLOWANCE_M, SUPERSAMPLE, ShotLight, ShotPoint, ShotTruth, ShotView,
    VISIBILITY_TOLERANCE_M, VISIBLE_WITHIN_PX, hair_weights, photograph_shot,
};

use omokage_face_fit::{PointsFile, synthetic_points};
use omokage_generic_model::{GenericModel, View};
use omokage_render::{Background, Light, Mesh, Renderer, Texture};

use crate::PersonError;
use crate::photo::Photo;
use crate::preview::photo_camera;

/// Background of synthetic photos (sRGB).
pub const PHOTO_BACKGROUND: [u8; 4] = [180, 190, 200, 255];

/// The texture of the person fitted from `taken`: a front photo and its points, then
/// optionally a side photo and its (default build options, a `size` px texture). For
/// tests that compare textures made from photos that differ in one respect.
pub fn texture_of(
    model: &GenericModel,
    taken: &[(Photo, PointsFile)],
    size: u32,
) -> Result<Texture, PersonError> {
    let marked: Vec<crate::MarkedPhoto> = taken
        .iter()
        .map(|(photo, points)| crate::MarkedPhoto {
            photo,
            points,
            photo_path: "photo.png".into(),
            points_path: "points.json".into(),
        })
        .collect();
    let Some(front) = marked.first() else {
        return Err(PersonError::Invalid("no front photo".into()));
    };
    let options = crate::BuildOptions {
        texture_size: size,
        ..Default::default()
    };
    Ok(crate::build_person_from(model, front, marked.get(1), &options, &mut |_| {})?.texture)
}

/// Photographs `positions` (generic topology) textured with `texture` from `view`
/// (orthographic, the head filling about 80 % of the height of a `size` px square photo),
/// and returns the photo with its exact feature points.
pub fn photograph(
    model: &GenericModel,
    positions: &[[f32; 3]],
    texture: &Texture,
    view: View,
    size: u32,
) -> Result<(Photo, PointsFile), PersonError> {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in positions {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let c: [f32; 3] = std::array::from_fn(|k| (lo[k] + hi[k]) / 2.0);
    let n = size as f32;
    let scale = 0.8 * n / (hi[1] - lo[1]).max(1e-6);
    let a = if view == View::Front { c[0] } else { c[2] };
    let t = [n / 2.0 - scale * a, n / 2.0 + scale * c[1]];
    let cam = photo_camera(view, scale, t, n, n);
    let mesh = Mesh {
        positions,
        normals: None,
        uvs: &model.uvs,
        triangles: &model.triangles,
        material: None,
        occlusion: None,
        specular: None,
    };
    let mut r = Renderer::new(size, size)?;
    r.clear(&Background::Color(PHOTO_BACKGROUND));
    r.draw(
        &mesh,
        texture,
        &cam,
        &Light::new([-0.3, 0.4, 1.0], 0.6, 0.45),
        omokage_render::transform::identity(),
    )?;
    let rgb: Vec<u8> = r
        .image()
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    let photo = Photo::from_rgb(size, size, rgb)?;
    let points = synthetic_points(
        model,
        positions,
        view,
        scale as f64,
        [t[0] as f64, t[1] as f64],
        [size, size],
    );
    Ok((photo, points))
}
