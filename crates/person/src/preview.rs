//! Software-rendered views of a person's head: orthographic front and side views, neutral
//! or with a mouth shape, and the head as seen by one of its source photos.

use omokage_generic_model::View;
use omokage_render::{Background, Camera, Light, Mesh, Renderer, Texture};

use crate::font::Canvas;
use crate::{Person, PersonError, SourceView};

/// Background of previews (sRGB).
pub const BACKGROUND: [u8; 4] = [206, 208, 214, 255];

/// Where an orthographic view looks and how much it shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Framing {
    /// Centre of the bounding box, metres.
    pub centre: [f32; 3],
    /// Shown height (and width), metres.
    pub extent: f32,
}

/// A framing that shows the whole head (bounding box plus a margin).
pub fn framing(positions: &[[f32; 3]]) -> Framing {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in positions {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let centre = std::array::from_fn(|k| (lo[k] + hi[k]) / 2.0);
    let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.0f32, f32::max) * 1.08;
    Framing {
        centre,
        extent: if extent.is_finite() && extent > 0.0 {
            extent
        } else {
            1.0
        },
    }
}

/// The orthographic camera of a view: front looks along -z, side (the subject's right
/// profile, face toward the image's right) looks along +x.
pub fn view_camera(view: View, f: &Framing) -> Camera {
    let c = f.centre;
    match view {
        View::Front => {
            Camera::orthographic([c[0], c[1], c[2] + 10.0], c, [0.0, 1.0, 0.0], f.extent)
        }
        View::Side => Camera::orthographic([c[0] - 10.0, c[1], c[2]], c, [0.0, 1.0, 0.0], f.extent),
    }
}

/// The perspective camera of a solved photo camera `c`, for an image `h` pixels high: the
/// same eye, direction and field of view, the principal point at the image centre.
pub fn solved_camera(c: &omokage_face_fit::Camera, h: f32) -> Camera {
    let (eye, fwd, up) = c.pose();
    let d = c.distance_m;
    let target: [f64; 3] = std::array::from_fn(|k| eye[k] + fwd[k] * d);
    let fov_y = 2.0 * ((h as f64 / 2.0) / c.focal_px()).atan();
    Camera::perspective(
        eye.map(|v| v as f32),
        target.map(|v| v as f32),
        up.map(|v| v as f32),
        fov_y as f32,
    )
}

/// The camera that sees the model as a photo of `w x h` pixels with the weak-perspective
/// alignment `pixel = scale * (a, -b) + translation` ((a, b) = (x, y) front, (z, y) side).
pub fn photo_camera(view: View, scale: f32, t: [f32; 2], w: f32, h: f32) -> Camera {
    let a = (w / 2.0 - t[0]) / scale;
    let b = (t[1] - h / 2.0) / scale;
    let height = h / scale;
    match view {
        View::Front => Camera::orthographic([a, b, 10.0], [a, b, 0.0], [0.0, 1.0, 0.0], height),
        View::Side => Camera::orthographic([-10.0, b, a], [0.0, b, a], [0.0, 1.0, 0.0], height),
    }
}

/// Renders `positions` (the person's topology) with the person's texture: RGBA8, `w x h`.
pub fn render_positions(
    person: &Person,
    positions: &[[f32; 3]],
    camera: &Camera,
    light: &Light,
    w: u32,
    h: u32,
) -> Result<Vec<u8>, PersonError> {
    let mesh = Mesh {
        positions,
        normals: None,
        uvs: &person.mesh.uvs,
        triangles: &person.mesh.triangles,
        material: None,
        occlusion: None,
        specular: None,
    };
    let mut r = Renderer::new(w, h)?;
    r.clear(&Background::Color(BACKGROUND));
    r.draw(
        &mesh,
        &person.texture,
        camera,
        light,
        omokage_render::transform::identity(),
    )?;
    Ok(r.image().to_vec())
}

/// One `size x size` orthographic view, with the mouth shape `shape` at full weight (or
/// neutral).
pub fn render_view(
    person: &Person,
    view: View,
    shape: Option<&str>,
    size: u32,
) -> Result<Vec<u8>, PersonError> {
    let s = match shape {
        Some(name) => Some(person.mesh.shape(name).ok_or_else(|| {
            PersonError::Invalid(format!(
                "no mouth shape {name:?} (have: {})",
                person
                    .mesh
                    .shapes
                    .iter()
                    .map(|s| s.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })?),
        None => None,
    };
    let positions = person.mesh.shaped(s, 1.0);
    let f = framing(&person.mesh.positions);
    render_positions(
        person,
        &positions,
        &view_camera(view, &f),
        &Light::default(),
        size,
        size,
    )
}

/// A 2 x 2 grid of `size` px views: front and side, neutral (top) and with `shape`
/// (bottom), labelled. Returns `(width, height, rgba)`.
pub fn render_preview(
    person: &Person,
    size: u32,
    shape: &str,
) -> Result<(u32, u32, Vec<u8>), PersonError> {
    let n = size as usize;
    let mut c = Canvas::new(2 * n, 2 * n, BACKGROUND);
    let scale = (size as i64 / 256).max(1);
    for (row, sh) in [None, Some(shape)].into_iter().enumerate() {
        for (col, view) in [View::Front, View::Side].into_iter().enumerate() {
            let img = render_view(person, view, sh, size)?;
            c.blit(col * n, row * n, n, n, &img);
            let label = format!(
                "{}{}",
                if view == View::Front { "front" } else { "side" },
                sh.map_or(String::from(" neutral"), |s| format!(" mouth {s}"))
            );
            c.text(
                (col * n) as i64 + 6 * scale,
                (row * n) as i64 + 6 * scale,
                &label,
                scale,
                [30, 30, 40, 255],
            );
        }
    }
    Ok((2 * size, 2 * size, c.rgba))
}

/// The head as the source photo of `view` saw it: same size and alignment as the photo,
/// through its solved perspective camera when it has one (mirrored back if the side photo
/// was a left profile).
pub fn render_as_photo(
    person: &Person,
    source: &SourceView,
    view: View,
    light: &Light,
) -> Result<Vec<u8>, PersonError> {
    let [w, h] = source.image_size;
    let cam = match &source.camera {
        Some(c) => solved_camera(&c.camera(view), h as f32),
        None => photo_camera(
            view,
            source.scale_px_per_m as f32,
            [
                source.translation_px[0] as f32,
                source.translation_px[1] as f32,
            ],
            w as f32,
            h as f32,
        ),
    };
    let img = render_positions(person, &person.mesh.positions, &cam, light, w, h)?;
    if !source.mirrored {
        return Ok(img);
    }
    let (w, h) = (w as usize, h as usize);
    let mut out = vec![0u8; img.len()];
    for y in 0..h {
        for x in 0..w {
            let s = (y * w + x) * 4;
            let d = (y * w + w - 1 - x) * 4;
            out[d..d + 4].copy_from_slice(&img[s..s + 4]);
        }
    }
    Ok(out)
}

/// A texture of one colour, for tests and placeholders.
pub fn solid_texture(c: [u8; 4]) -> Texture {
    Texture::solid(c)
}
