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

/// One directional light plus ambient light, Lambert shading:
/// `colour = texture * (ambient + diffuse * max(0, n . l))`, in linear light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    /// Direction from the surface *toward* the light, world space; any non-zero length.
    pub direction: [f32; 3],
    /// Linear RGB intensity of the directional light (1 = full).
    pub diffuse: [f32; 3],
    /// Linear RGB intensity of the ambient light.
    pub ambient: [f32; 3],
}

impl Light {
    /// A white light toward `direction` with scalar intensities.
    pub fn new(direction: [f32; 3], diffuse: f32, ambient: f32) -> Self {
        Light {
            direction,
            diffuse: [diffuse; 3],
            ambient: [ambient; 3],
        }
    }

    /// Unit direction, checked.
    pub(crate) fn unit_direction(&self) -> Result<[f32; 3], RenderError> {
        if !self
            .diffuse
            .iter()
            .chain(self.ambient.iter())
            .all(|c| c.is_finite())
        {
            return Err(RenderError::InvalidLight("intensities must be finite"));
        }
        normalize3(self.direction).ok_or(RenderError::InvalidLight(
            "direction must be finite and non-zero",
        ))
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
