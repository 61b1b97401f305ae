//! What is drawn and how it is seen: mesh, camera, light, background.

use crate::RenderError;
use crate::texture::Texture;
use crate::transform::{Mat4, cross3, dot3, normalize3, sub3};

/// A triangle mesh borrowed from the caller. All per-vertex slices have one entry per
/// position.
#[derive(Clone, Copy, Debug)]
pub struct Mesh<'a> {
    /// Vertex positions in model units.
    pub positions: &'a [[f32; 3]],
    /// Per-vertex normals (any length; normalised here). `None`: smooth normals are
    /// computed from the triangles (area-weighted face normals).
    pub normals: Option<&'a [[f32; 3]]>,
    /// Per-vertex texture coordinates; `(0, 0)` is the texture's top-left corner.
    pub uvs: &'a [[f32; 2]],
    /// Vertex indices, counter-clockwise for the front side.
    pub triangles: &'a [[u32; 3]],
    /// Per-triangle material: an index into the textures given to
    /// [`Renderer::draw_with`](crate::Renderer::draw_with). `None`: material 0 everywhere.
    pub material: Option<&'a [u16]>,
    /// Per-vertex openness to ambient light in `[0, 1]` (1 = open; see
    /// [`Occlusion`](crate::Occlusion)), multiplying the lit colour. `None`: 1 everywhere.
    pub occlusion: Option<&'a [f32]>,
    /// Per-vertex highlight factor (scales [`Light::specular`]; lips shinier than skin).
    /// `None`: 1 everywhere.
    pub specular: Option<&'a [f32]>,
}

/// How the camera projects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// Perspective with a vertical field of view in radians, in `(0, pi)`.
    Perspective { fov_y: f32 },
    /// Orthographic (parallel) projection showing `height` model units vertically; the
    /// horizontal extent follows the image's aspect ratio. For exact front and side views.
    Orthographic { height: f32 },
}

/// A look-at camera.
///
/// Depth: everything nearer than `near` (model units in front of the eye, along the view
/// direction) is clipped; there is no far plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position, model (world) units.
    pub eye: [f32; 3],
    /// Point looked at; it appears at the image centre.
    pub target: [f32; 3],
    /// Up direction; need not be unit length or orthogonal to the view direction, but not
    /// parallel to it.
    pub up: [f32; 3],
    /// Perspective or orthographic.
    pub projection: Projection,
    /// Near clipping distance in model units (> 0 for perspective; any finite value for
    /// orthographic, where it may be negative to keep things behind the eye).
    pub near: f32,
}

impl Camera {
    /// A perspective camera with vertical field of view `fov_y` (radians); the near plane
    /// is at 1 % of the eye-target distance.
    pub fn perspective(eye: [f32; 3], target: [f32; 3], up: [f32; 3], fov_y: f32) -> Self {
        let d = sub3(target, eye);
        Camera {
            eye,
            target,
            up,
            projection: Projection::Perspective { fov_y },
            near: 0.01 * dot3(d, d).sqrt(),
        }
    }

    /// An orthographic camera showing `height` model units vertically; the near plane is
    /// at the eye.
    pub fn orthographic(eye: [f32; 3], target: [f32; 3], up: [f32; 3], height: f32) -> Self {
        Camera {
            eye,
            target,
            up,
            projection: Projection::Orthographic { height },
            near: 0.0,
        }
    }

    /// Unit direction from the target toward the eye (for highlights); `+z` if they meet.
    pub(crate) fn toward_eye(&self) -> [f32; 3] {
        normalize3(sub3(self.eye, self.target)).unwrap_or([0.0, 0.0, 1.0])
    }

    /// The world -> clip matrix for an image of aspect `width / height`.
    ///
    /// Clip space: `w` is the distance in front of the eye (perspective) or 1
    /// (orthographic); `z = distance - near` (perspective `z / w` is `1 - near/distance`),
    /// so `z >= 0` is the visible side of the near plane and `z / w` grows with distance.
    pub(crate) fn view_projection(&self, aspect: f32) -> Result<Mat4, RenderError> {
        let finite = |v: [f32; 3]| v.iter().all(|c| c.is_finite());
        if !finite(self.eye) || !finite(self.target) || !finite(self.up) {
            return Err(RenderError::InvalidCamera(
                "eye, target and up must be finite",
            ));
        }
        if !self.near.is_finite() {
            return Err(RenderError::InvalidCamera("near must be finite"));
        }
        let f = normalize3(sub3(self.target, self.eye))
            .ok_or(RenderError::InvalidCamera("eye and target coincide"))?;
        let r = normalize3(cross3(f, self.up)).ok_or(RenderError::InvalidCamera(
            "up is zero or parallel to the view direction",
        ))?;
        let u = cross3(r, f);
        let e = self.eye;
        // View space: x = right, y = up, distance = forward.
        let right = [r[0], r[1], r[2], -dot3(r, e)];
        let up = [u[0], u[1], u[2], -dot3(u, e)];
        let fwd = [f[0], f[1], f[2], -dot3(f, e)];
        let scaled = |v: [f32; 4], s: f32| [v[0] * s, v[1] * s, v[2] * s, v[3] * s];
        match self.projection {
            Projection::Perspective { fov_y } => {
                if !(fov_y > 0.0 && fov_y < std::f32::consts::PI) {
                    return Err(RenderError::InvalidCamera(
                        "perspective fov_y must be in (0, pi) radians",
                    ));
                }
                if self.near <= 0.0 {
                    return Err(RenderError::InvalidCamera("perspective near must be > 0"));
                }
                let sy = 1.0 / (fov_y * 0.5).tan();
                let sx = sy / aspect;
                let mut z = fwd;
                z[3] -= self.near;
                Ok([scaled(right, sx), scaled(up, sy), z, fwd])
            }
            Projection::Orthographic { height } => {
                if !(height.is_finite() && height > 0.0) {
                    return Err(RenderError::InvalidCamera(
                        "orthographic height must be finite and > 0",
                    ));
                }
                let sy = 2.0 / height;
                let sx = sy / aspect;
                let mut z = fwd;
                z[3] -= self.near;
                Ok([scaled(right, sx), scaled(up, sy), z, [0.0, 0.0, 0.0, 1.0]])
            }
        }
    }
}

/// The lights: a key light, ambient light, and optionally a fill light, a rim light and
/// the key's highlight. In linear light, per pixel with the unit normal `n`:
///
/// `colour = occ * (texture * (ambient + diffuse max(0, n.l) + fill max(0, n.f) + rim max(0, n.r))
///           + specular * s * max(0, n.h)^16)`
///
/// with `l`, `f`, `r` the unit directions toward the key, fill and rim lights, `h` the unit
/// half-way vector between `l` and the direction toward the camera (its view direction, also
/// for a perspective camera), `occ` and `s` the mesh's per-vertex occlusion and specular
/// factors (1 when it has none). [`Light::new`] gives the key and ambient alone (Lambert).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    /// Direction from the surface *toward* the key light, world space; any non-zero length.
    pub direction: [f32; 3],
    /// Linear RGB intensity of the key light (1 = full).
    pub diffuse: [f32; 3],
    /// Linear RGB intensity of the ambient light.
    pub ambient: [f32; 3],
    /// Direction toward the fill light (used when `fill` is not zero).
    pub fill_direction: [f32; 3],
    /// Linear RGB intensity of the fill light: a second, weaker light from the other side
    /// that softens the key's shadows.
    pub fill: [f32; 3],
    /// Direction toward the rim light (used when `rim` is not zero), usually from behind.
    pub rim_direction: [f32; 3],
    /// Linear RGB intensity of the rim light, which brightens the edges turned from the
    /// camera and sets the head off the background.
    pub rim: [f32; 3],
    /// Strength of the key light's white highlight (Blinn-Phong, exponent 16); 0 for none.
    pub specular: f32,
}

impl Light {
    /// A white key light toward `direction` with scalar intensities, and ambient light; no
    /// fill, rim or highlight.
    pub fn new(direction: [f32; 3], diffuse: f32, ambient: f32) -> Self {
        Light {
            direction,
            diffuse: [diffuse; 3],
            ambient: [ambient; 3],
            fill_direction: [1.0, 0.0, 0.0],
            fill: [0.0; 3],
            rim_direction: [0.0, 0.0, -1.0],
            rim: [0.0; 3],
            specular: 0.0,
        }
    }

    /// A soft portrait set for faces seen from the front (+z toward the camera, y up): the
    /// key of [`Light::default`] a little weaker, a fill from the other side and below at a
    /// third of it, a rim from behind above the subject's right, and a mild highlight.
    pub fn studio() -> Self {
        Light {
            direction: [-0.4, 0.5, 1.0],
            diffuse: [0.68, 0.67, 0.65],
            ambient: [0.24, 0.245, 0.255],
            fill_direction: [0.8, -0.1, 0.7],
            fill: [0.2, 0.21, 0.23],
            rim_direction: [-0.7, 0.5, -0.6],
            rim: [0.35, 0.35, 0.34],
            specular: 0.22,
        }
    }

    /// Unit directions (key, fill, rim), checked.
    pub(crate) fn unit_directions(&self) -> Result<[[f32; 3]; 3], RenderError> {
        if !self
            .diffuse
            .iter()
            .chain(self.ambient.iter())
            .chain(self.fill.iter())
            .chain(self.rim.iter())
            .chain(std::iter::once(&self.specular))
            .all(|c| c.is_finite())
        {
            return Err(RenderError::InvalidLight("intensities must be finite"));
        }
        let bad = RenderError::InvalidLight("direction must be finite and non-zero");
        let key = normalize3(self.direction).ok_or(bad)?;
        let other = |d: [f32; 3], on: &[f32; 3], what| -> Result<[f32; 3], RenderError> {
            if on.iter().all(|&c| c == 0.0) {
                Ok([0.0; 3])
            } else {
                normalize3(d).ok_or(RenderError::InvalidLight(what))
            }
        };
        let fill = other(
            self.fill_direction,
            &self.fill,
            "fill direction must be finite and non-zero",
        )?;
        let rim = other(
            self.rim_direction,
            &self.rim,
            "rim direction must be finite and non-zero",
        )?;
        Ok([key, fill, rim])
    }
}

impl Default for Light {
    /// Key light from the upper left front (+z is toward a viewer in front of a face that
    /// looks along +z), diffuse 0.8, ambient 0.3.
    fn default() -> Self {
        Light::new([-0.4, 0.5, 1.0], 0.8, 0.3)
    }
}

/// What [`Renderer::clear`](crate::Renderer::clear) fills the image with.
#[derive(Clone, Debug, PartialEq)]
pub enum Background {
    /// One RGBA colour (sRGB).
    Color([u8; 4]),
    /// An image, stretched bilinearly to the output size (copied as is, fastest, when it
    /// has the output size).
    Image(Texture),
}
