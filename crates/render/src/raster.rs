//! The renderer: vertex transform, clipping, triangle setup and the pixel loop.

use crate::dirty::Tiles;
use crate::scene::{Background, Camera, Light, Mesh};
use crate::texture::{ENCODE_SIZE, Sampler, Texture, encode, encode_lut, fmax};
use crate::transform::{Mat4, apply4, cofactor3, cross3, mul, normalize3, sub3};
use crate::{MAX_IMAGE_SIZE, RenderError};

/// Sub-pixel precision of the rasterizer: vertex positions snap to 1/256 pixel.
const SUBPIXEL_BITS: u32 = 8;
const SUBPIXEL: i64 = 1 << SUBPIXEL_BITS;
const HALF: i64 = SUBPIXEL / 2;
/// Guard band: triangles are clipped to `|x|, |y| <= GUARD * w` in clip space (4x the
/// visible half-extent), which keeps fixed-point edge functions far from overflow while
/// leaving everything on screen untouched.
const GUARD: f32 = 4.0;
/// Bit for "this vertex has a non-finite clip-space position".
const NONFINITE: u8 = 0x80;
/// Number of interpolated attributes besides depth: u, v, nx, ny, nz, occlusion, specular.
const NA: usize = 7;

/// Per-call drawing options.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DrawOptions {
    /// Skip triangles whose back faces the camera. When `false` back faces are drawn and
    /// lit with their normal flipped (two-sided lighting). Default `true`.
    pub cull_back_faces: bool,
}

impl Default for DrawOptions {
    fn default() -> Self {
        DrawOptions {
            cull_back_faces: true,
        }
    }
}

/// Counts from one draw call.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DrawStats {
    /// Triangles in the mesh.
    pub triangles: usize,
    /// Triangles entirely outside the view (or behind the near plane).
    pub outside: usize,
    /// Triangles that crossed the near plane or the guard band and were clipped.
    pub clipped: usize,
    /// Back-facing triangles skipped.
    pub culled: usize,
    /// Triangles skipped for non-finite vertex positions.
    pub non_finite: usize,
    /// Pixels written (passed the depth and alpha tests), counting overdraw.
    pub pixels: usize,
}

#[derive(Clone, Copy, Default)]
struct ClipVert {
    c: [f32; 4],
    a: [f32; NA],
}

#[derive(Clone, Copy, Default)]
struct ScreenVert {
    /// Fixed-point pixel coordinates (SUBPIXEL_BITS fraction).
    x: i64,
    y: i64,
    /// z / w: depth key, grows with distance.
    z: f32,
    /// 1 / w.
    iw: f32,
    /// Attributes divided by w (perspective-correct interpolation).
    a: [f32; NA],
}

#[derive(Clone, Copy, Default)]
struct Vert {
    clip: ClipVert,
    out: u8,
    screen: ScreenVert,
}

/// A reusable frame: RGBA colour and depth buffers of a fixed size.
#[derive(Debug)]
pub struct Renderer {
    width: u32,
    height: u32,
    color: Vec<u8>,
    depth: Vec<f32>,
    verts: Vec<VertBox>,
    normals: Vec<[f32; 3]>,
    batch: Box<Batch>,
    /// Whether the last draw's model matrix mirrored (for its triangles' facing).
    mirrored: bool,
    /// Per-pixel distances and the mesh's edges for [`Renderer::smooth_outline`].
    outline_scratch: Vec<f32>,
    /// The nearest interior edge per pixel, for [`Renderer::smooth_interior_edges`].
    contour_owner: Vec<u32>,
    outline_edges: crate::outline::Edges,
    /// The layer the frame equals outside `dirty` (set by [`Renderer::layer`] and
    /// [`Renderer::restore`]), so that the next restore copies only that rectangle.
    base: Option<u64>,
    /// The tiles written since the frame equalled `base`.
    dirty: Tiles,
    /// Draws so far: numbers the last one, for what the anti-aliasing passes share.
    draws: u64,
    /// The last draw's vertices on the screen ([`Renderer::screen_points`]), and the
    /// number of the draw they are from.
    screen: Vec<Option<[f32; 3]>>,
    screen_of: Option<u64>,
}

/// A kept frame, colour and depth ([`Renderer::layer`], [`Renderer::restore`]).
#[derive(Clone)]
pub struct Layer {
    /// Tells layers apart (a clone is the same layer: the same pixels).
    id: u64,
    width: u32,
    height: u32,
    color: Vec<u8>,
    depth: Vec<f32>,
}

/// The next [`Layer::id`].
static NEXT_LAYER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

impl std::fmt::Debug for Layer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Layer({} x {})", self.width, self.height)
    }
}

/// `Vert` behind a newtype so `Renderer` can derive `Debug` without printing buffers.
#[derive(Clone, Copy, Default)]
struct VertBox(Vert);

impl std::fmt::Debug for VertBox {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Vert")
    }
}

/// State shared by the triangles of one draw call.
struct Ctx<'a> {
    width: i64,
    height: i64,
    color: &'a mut [u8],
    depth: &'a mut [f32],
    lights: Lights,
    enc: &'a [u8; ENCODE_SIZE],
    cull: bool,
    mirrored: bool,
    stats: DrawStats,
    batch: &'a mut Batch,
    /// The tiles the draw's triangles cover (their bounding boxes).
    touched: &'a mut Tiles,
}

impl Renderer {
    /// A renderer for `width x height` pixels (each `1..=MAX_IMAGE_SIZE`), cleared to
    /// opaque black.
    pub fn new(width: u32, height: u32) -> Result<Self, RenderError> {
        if width == 0 || height == 0 || width > MAX_IMAGE_SIZE || height > MAX_IMAGE_SIZE {
            return Err(RenderError::InvalidImageSize { width, height });
        }
        let n = width as usize * height as usize;
        let mut color = vec![0u8; n * 4];
        for p in color.chunks_exact_mut(4) {
            p[3] = 255;
        }
        Ok(Renderer {
            width,
            height,
            color,
            depth: vec![f32::INFINITY; n],
            verts: Vec::new(),
            normals: Vec::new(),
            batch: Batch::new(),
            mirrored: false,
            outline_scratch: Vec::new(),
            contour_owner: Vec::new(),
            outline_edges: Default::default(),
            base: None,
            dirty: Tiles::new(width as usize, height as usize),
            draws: 0,
            screen: Vec::new(),
            screen_of: None,
        })
    }

    /// Image width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The frame: `width * height` RGBA8 pixels (sRGB), row-major from the top row.
    pub fn image(&self) -> &[u8] {
        &self.color
    }

    /// The depth buffer, one value per pixel: `z / w` of the nearest surface (perspective:
    /// `1 - near / distance`; orthographic: `distance - near`, model units), `+inf` where
    /// nothing was drawn.
    pub fn depth(&self) -> &[f32] {
        &self.depth
    }

    /// Anti-aliases the outline of what the last [`Renderer::draw_with`] of `mesh` drew
    /// against `background` (the one the frame was cleared with): each pixel the
    /// silhouette crosses is blended with the background by the part of it the silhouette
    /// covers, measured from the exact silhouette edges (the mesh's edges with one
    /// front-facing triangle). Edges inside the drawing (a nose over a cheek) are left as
    /// they are. Over a transparent background the alpha carries the coverage. Does
    /// nothing when `mesh` is not the mesh last drawn (another vertex count).
    pub fn smooth_outline(&mut self, mesh: &Mesh, background: &Background) {
        if mesh.positions.len() != self.verts.len() {
            return;
        }
        self.screen_points();
        let (w, h) = (self.width, self.height);
        let back = |i: usize, j: usize| match background {
            Background::Color(c) => *c,
            Background::Image(t) => stretched_pixel(t, w, h, i, j),
        };
        crate::outline::smooth_outline(
            &mut self.color,
            &self.depth,
            w as usize,
            h as usize,
            &self.screen,
            (mesh.triangles, self.mirrored, self.draws),
            back,
            &mut self.outline_scratch,
            &mut self.outline_edges,
            &mut self.dirty,
        );
    }

    /// Anti-aliases the edges inside what the last [`Renderer::draw_with`] of `mesh` drew:
    /// the contours and open borders that have the drawing on both sides (an eyelid over
    /// the eye, the lips over the teeth, the nose over the far cheek), each pixel they
    /// cross blended with the surface across the edge by the part of it the edge leaves
    /// it, measured from the exact edges. Call it before [`Renderer::smooth_outline`].
    /// Does nothing when `mesh` is not the mesh last drawn (another vertex count).
    pub fn smooth_interior_edges(&mut self, mesh: &Mesh) {
        if mesh.positions.len() != self.verts.len() {
            return;
        }
        self.screen_points();
        crate::outline::smooth_contours(
            &mut self.color,
            &self.depth,
            self.width as usize,
            self.height as usize,
            &self.screen,
            (mesh.triangles, self.mirrored, self.draws),
            &mut self.outline_scratch,
            &mut self.contour_owner,
            &mut self.outline_edges,
            &mut self.dirty,
        );
    }

    /// Brings `screen` up to the last draw's vertices on the screen: pixel x, y and the
    /// depth buffer's value; `None` for a vertex the draw clipped.
    fn screen_points(&mut self) {
        if self.screen_of == Some(self.draws) {
            return;
        }
        let s = SUBPIXEL as f32;
        self.screen.clear();
        self.screen.extend(self.verts.iter().map(|v| {
            let p = &v.0.screen;
            (v.0.out == 0).then(|| [p.x as f32 / s, p.y as f32 / s, p.z])
        }));
        self.screen_of = Some(self.draws);
    }

    /// A copy of the frame as it is now, colour and depth: what a still part of the scene
    /// (drawn once) looks like, to start later frames from ([`Renderer::restore`]).
    pub fn layer(&mut self) -> Layer {
        let id = NEXT_LAYER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.base = Some(id);
        self.dirty.clear();
        Layer {
            id,
            width: self.width,
            height: self.height,
            color: self.color.clone(),
            depth: self.depth.clone(),
        }
    }

    /// Starts a frame from `layer` instead of [`Renderer::clear`]: its colour and depth
    /// become the frame's, so what is drawn next is hidden behind the layer's surfaces
    /// where they are nearer. Drawing the still triangles once, keeping the layer, and
    /// drawing only the moving ones per frame gives the frame that drawing them all gives
    /// (up to pixels where two surfaces have exactly the same depth). When the frame was
    /// started from (or kept as) the same layer, only the 16 px tiles drawn on since are
    /// copied back.
    ///
    /// # Errors
    /// [`RenderError::LayerSize`] when the layer is not this renderer's size.
    pub fn restore(&mut self, layer: &Layer) -> Result<(), RenderError> {
        if layer.width != self.width || layer.height != self.height {
            return Err(RenderError::LayerSize {
                layer_width: layer.width,
                layer_height: layer.height,
                width: self.width,
                height: self.height,
            });
        }
        if self.base == Some(layer.id) {
            self.dirty
                .copy_back(&mut self.color, &mut self.depth, &layer.color, &layer.depth);
        } else {
            self.color.copy_from_slice(&layer.color);
            self.depth.copy_from_slice(&layer.depth);
            self.dirty.clear();
        }
        self.base = Some(layer.id);
        Ok(())
    }

    /// Fills the image with the background and resets the depth buffer.
    pub fn clear(&mut self, background: &Background) {
        self.base = None;
        match background {
            Background::Color(c) => {
                for p in self.color.chunks_exact_mut(4) {
                    p.copy_from_slice(c);
                }
            }
            Background::Image(t) => {
                if t.width() == self.width && t.height() == self.height {
                    self.color.copy_from_slice(t.rgba());
                } else {
                    stretch(t, self.width, self.height, &mut self.color);
                }
            }
        }
        self.depth.fill(f32::INFINITY);
    }

    /// Draws `mesh` with one texture, back faces culled. `transform` is the model matrix
    /// (model -> world, see [`crate::transform`]).
    pub fn draw(
        &mut self,
        mesh: &Mesh,
        texture: &Texture,
        camera: &Camera,
        light: &Light,
        transform: Mat4,
    ) -> Result<DrawStats, RenderError> {
        self.draw_with(
            mesh,
            &[texture],
            camera,
            light,
            transform,
            &DrawOptions::default(),
        )
    }

    /// Draws `mesh`; triangle `t` uses `textures[mesh.material[t]]` (`textures[0]` without
    /// materials). Nothing is drawn if any input is invalid.
    pub fn draw_with(
        &mut self,
        mesh: &Mesh,
        textures: &[&Texture],
        camera: &Camera,
        light: &Light,
        transform: Mat4,
        options: &DrawOptions,
    ) -> Result<DrawStats, RenderError> {
        self.draw_on(mesh, textures, camera, light, transform, options, true)
    }

    /// [`Renderer::draw_with`], with the AVX2 code only when `simd` (and the CPU has it).
    #[allow(clippy::too_many_arguments)]
    fn draw_on(
        &mut self,
        mesh: &Mesh,
        textures: &[&Texture],
        camera: &Camera,
        light: &Light,
        transform: Mat4,
        options: &DrawOptions,
        simd: bool,
    ) -> Result<DrawStats, RenderError> {
        validate(mesh, textures)?;
        let [key, fill, rim] = light.unit_directions()?;
        self.draws += 1;
        let half = normalize3(crate::transform::add3(key, camera.toward_eye())).unwrap_or(key);
        let vp = camera.view_projection(self.width as f32 / self.height as f32)?;
        let mvp = mul(vp, transform);
        let (cof, det) = cofactor3(&transform);
        let sign = if det < 0.0 { -1.0 } else { 1.0 };

        let n = mesh.positions.len();
        if mesh.normals.is_none() {
            smooth_normals(mesh, &mut self.normals);
        }
        let normals: &[[f32; 3]] = mesh.normals.unwrap_or(&self.normals);
        self.verts.clear();
        self.verts.resize(n, VertBox::default());
        let (w, h) = (self.width as f32, self.height as f32);
        for (i, vb) in self.verts.iter_mut().enumerate() {
            let c = apply4(&mvp, mesh.positions[i]);
            let nm = normals[i];
            let nw = [
                sign * (cof[0][0] * nm[0] + cof[0][1] * nm[1] + cof[0][2] * nm[2]),
                sign * (cof[1][0] * nm[0] + cof[1][1] * nm[1] + cof[1][2] * nm[2]),
                sign * (cof[2][0] * nm[0] + cof[2][1] * nm[1] + cof[2][2] * nm[2]),
            ];
            let nw = normalize3(nw).unwrap_or([0.0; 3]);
            let uv = mesh.uvs[i];
            let occ = mesh.occlusion.map_or(1.0, |o| o[i].clamp(0.0, 1.0));
            let spec = mesh.specular.map_or(1.0, |s| s[i].max(0.0));
            let clip = ClipVert {
                c,
                a: [uv[0], uv[1], nw[0], nw[1], nw[2], occ, spec],
            };
            let out = outcode(&c);
            let screen = if out == 0 {
                project(&clip, w, h)
            } else {
                ScreenVert::default()
            };
            vb.0 = Vert { clip, out, screen };
        }

        self.mirrored = det < 0.0;
        let enc = encode_lut();
        let mut ctx = Ctx {
            width: self.width as i64,
            height: self.height as i64,
            color: &mut self.color,
            depth: &mut self.depth,
            lights: Lights {
                key,
                fill,
                rim,
                half,
                diffuse: light.diffuse,
                fill_colour: light.fill,
                rim_colour: light.rim,
                ambient: light.ambient,
                specular: light.specular,
            },
            enc,
            cull: options.cull_back_faces,
            mirrored: det < 0.0,
            stats: DrawStats {
                triangles: mesh.triangles.len(),
                ..DrawStats::default()
            },
            batch: &mut self.batch,
            touched: &mut self.dirty,
        };
        // Samplers are tiny; keep a small fixed set when there are few materials.
        let samplers: Vec<Sampler> = textures.iter().map(|t| Sampler::new(t)).collect();
        let verts = &self.verts;
        #[cfg(target_arch = "x86_64")]
        {
            if simd && has_avx2() {
                // SAFETY: the CPU supports AVX2 and FMA, checked just above.
                unsafe { triangles_avx2(&mut ctx, mesh, verts, &samplers, w, h) };
            } else {
                triangles_generic(&mut ctx, mesh, verts, &samplers, w, h);
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = simd;
            triangles_generic(&mut ctx, mesh, verts, &samplers, w, h);
        }
        Ok(ctx.stats)
    }
}

/// Whether this CPU runs the AVX2 + FMA build of the triangle loop.
#[cfg(target_arch = "x86_64")]
fn has_avx2() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// The triangle loop: clipping, then rasterization. Compiled twice (below) so that CPUs
/// with AVX2 and FMA get code that uses them.
#[inline(always)]
fn triangles<const SIMD: bool>(
    ctx: &mut Ctx,
    mesh: &Mesh,
    verts: &[VertBox],
    samplers: &[Sampler],
    w: f32,
    h: f32,
) {
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let m = mesh.material.map_or(0, |m| m[t] as usize);
        let sampler = &samplers[m];
        let v = [
            &verts[tri[0] as usize].0,
            &verts[tri[1] as usize].0,
            &verts[tri[2] as usize].0,
        ];
        let any = v[0].out | v[1].out | v[2].out;
        if any & NONFINITE != 0 {
            ctx.stats.non_finite += 1;
            continue;
        }
        if any == 0 {
            raster_triangle::<SIMD>(ctx, [v[0].screen, v[1].screen, v[2].screen], sampler);
            continue;
        }
        if v[0].out & v[1].out & v[2].out != 0 {
            ctx.stats.outside += 1;
            continue;
        }
        ctx.stats.clipped += 1;
        let mut poly = [ClipVert::default(); 12];
        poly[0] = v[0].clip;
        poly[1] = v[1].clip;
        poly[2] = v[2].clip;
        let count = clip_polygon(&mut poly, 3, any);
        if count < 3 {
            continue;
        }
        let s0 = project(&poly[0], w, h);
        for k in 1..count - 1 {
            let s1 = project(&poly[k], w, h);
            let s2 = project(&poly[k + 1], w, h);
            raster_triangle::<SIMD>(ctx, [s0, s1, s2], sampler);
        }
    }
}

fn triangles_generic(
    ctx: &mut Ctx,
    mesh: &Mesh,
    verts: &[VertBox],
    samplers: &[Sampler],
    w: f32,
    h: f32,
) {
    triangles::<false>(ctx, mesh, verts, samplers, w, h);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn triangles_avx2(
    ctx: &mut Ctx,
    mesh: &Mesh,
    verts: &[VertBox],
    samplers: &[Sampler],
    w: f32,
    h: f32,
) {
    triangles::<true>(ctx, mesh, verts, samplers, w, h);
}

fn validate(mesh: &Mesh, textures: &[&Texture]) -> Result<(), RenderError> {
    validate_geometry(mesh)?;
    if let Some(m) = mesh.material
        && m.len() != mesh.triangles.len()
    {
        return Err(RenderError::AttributeLength {
            attribute: "material",
            expected: mesh.triangles.len(),
            actual: m.len(),
        });
    }
    for t in 0..mesh.triangles.len() {
        let m = mesh.material.map_or(0, |m| m[t]);
        if m as usize >= textures.len() {
            return Err(RenderError::MaterialOutOfRange {
                triangle: t,
                material: m,
                textures: textures.len(),
            });
        }
    }
    Ok(())
}

/// Checks the per-vertex attribute lengths and the triangles' vertex indices.
pub(crate) fn validate_geometry(mesh: &Mesh) -> Result<(), RenderError> {
    let n = mesh.positions.len();
    let lengths = [
        ("uvs", Some(mesh.uvs.len())),
        ("normals", mesh.normals.map(|v| v.len())),
        ("occlusion", mesh.occlusion.map(|v| v.len())),
        ("specular", mesh.specular.map(|v| v.len())),
    ];
    for (attribute, len) in lengths {
        if let Some(actual) = len
            && actual != n
        {
            return Err(RenderError::AttributeLength {
                attribute,
                expected: n,
                actual,
            });
        }
    }
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for &i in tri {
            if i as usize >= n {
                return Err(RenderError::IndexOutOfRange {
                    triangle: t,
                    index: i,
                    vertices: n,
                });
            }
        }
    }
    Ok(())
}

/// Area-weighted vertex normals of `mesh` (indices already validated).
pub(crate) fn smooth_normals(mesh: &Mesh, out: &mut Vec<[f32; 3]>) {
    vertex_normals(mesh.positions, mesh.triangles, out);
}

/// Area-weighted unit vertex normals of a triangle mesh into `out` (one per position; zero
/// for a vertex no triangle uses, and triangles with an index out of range are skipped).
/// The normals [`Mesh::normals`] `= None` draws with: compute them yourself to change some
/// before drawing.
pub fn vertex_normals(positions: &[[f32; 3]], triangles: &[[u32; 3]], out: &mut Vec<[f32; 3]>) {
    out.clear();
    out.resize(positions.len(), [0.0; 3]);
    for tri in triangles {
        if tri.iter().any(|&i| i as usize >= positions.len()) {
            continue;
        }
        let [a, b, c] = tri.map(|i| positions[i as usize]);
        let f = cross3(sub3(b, a), sub3(c, a));
        if !f.iter().all(|x| x.is_finite()) {
            continue;
        }
        for &i in tri {
            let n = &mut out[i as usize];
            n[0] += f[0];
            n[1] += f[1];
            n[2] += f[2];
        }
    }
    for n in out.iter_mut() {
        *n = normalize3(*n).unwrap_or([0.0; 3]);
    }
}

/// Signed distance of clip-space point `c` to clipping plane `p` (>= 0 inside).
#[inline(always)]
fn plane_dist(p: u32, c: &[f32; 4]) -> f32 {
    match p {
        0 => c[2],
        1 => GUARD * c[3] - c[0],
        2 => GUARD * c[3] + c[0],
        3 => GUARD * c[3] - c[1],
        _ => GUARD * c[3] + c[1],
    }
}

fn outcode(c: &[f32; 4]) -> u8 {
    if !c.iter().all(|v| v.is_finite()) {
        return NONFINITE;
    }
    let mut out = 0u8;
    for p in 0..5 {
        if plane_dist(p, c) < 0.0 {
            out |= 1 << p;
        }
    }
    out
}

/// Sutherland-Hodgman clipping of the convex polygon `poly[..count]` against the planes in
/// `mask`, in place. Each plane adds at most one vertex: 3 + 5 <= 12.
fn clip_polygon(poly: &mut [ClipVert; 12], mut count: usize, mask: u8) -> usize {
    let mut tmp = [ClipVert::default(); 12];
    for p in 0..5u32 {
        if mask & (1 << p) == 0 {
            continue;
        }
        let mut n = 0;
        for i in 0..count {
            let a = poly[i];
            let b = poly[(i + 1) % count];
            let da = plane_dist(p, &a.c);
            let db = plane_dist(p, &b.c);
            if da >= 0.0 {
                tmp[n] = a;
                n += 1;
            }
            if (da >= 0.0) != (db >= 0.0) {
                let t = da / (da - db);
                let mut v = ClipVert::default();
                for k in 0..4 {
                    v.c[k] = a.c[k] + (b.c[k] - a.c[k]) * t;
                }
                for k in 0..NA {
                    v.a[k] = a.a[k] + (b.a[k] - a.a[k]) * t;
                }
                tmp[n] = v;
                n += 1;
            }
        }
        count = n;
        poly[..n].copy_from_slice(&tmp[..n]);
        if count < 3 {
            return count;
        }
    }
    count
}

/// Clip space -> screen (w > 0 inside the clip volume).
#[inline]
fn project(v: &ClipVert, w: f32, h: f32) -> ScreenVert {
    let iw = 1.0 / v.c[3];
    let sx = (v.c[0] * iw * 0.5 + 0.5) * w;
    let sy = (0.5 - v.c[1] * iw * 0.5) * h;
    let mut a = [0.0f32; NA];
    for k in 0..NA {
        a[k] = v.a[k] * iw;
    }
    ScreenVert {
        x: (sx * SUBPIXEL as f32).round() as i64,
        y: (sy * SUBPIXEL as f32).round() as i64,
        z: v.c[2] * iw,
        iw,
        a,
    }
}

/// Edge function setup for the directed edge `a -> b`:
/// `E(p) = (b.x - a.x) (p.y - a.y) - (b.y - a.y) (p.x - a.x)`, positive inside a
/// triangle of positive area. Returns (value at `(px, py)`, step per pixel in x, in y).
/// Top-left rule: on an edge that is neither top nor left, `E = 0` is outside (bias -1).
#[inline]
fn edge(a: &ScreenVert, b: &ScreenVert, px: i64, py: i64) -> (i64, i64, i64) {
    let dx = b.x - a.x;
    let dy = b.y - a.y;
    // With positive area (clockwise on a y-down screen) a top edge runs in +x with dy = 0
    // and a left edge runs upward (dy < 0).
    let top_left = dy < 0 || (dy == 0 && dx > 0);
    let bias = if top_left { 0 } else { -1 };
    let e = dx * (py - a.y) - dy * (px - a.x) + bias;
    (e, -dy * SUBPIXEL, dx * SUBPIXEL)
}

#[inline(always)]
fn raster_triangle<const SIMD: bool>(ctx: &mut Ctx, s: [ScreenVert; 3], sampler: &Sampler) {
    let [a, mut b, mut c] = s;
    let mut area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    if area == 0 {
        return;
    }
    // Counter-clockwise as seen (y up) is negative area on the y-down screen.
    let front = (area < 0) != ctx.mirrored;
    if !front && ctx.cull {
        ctx.stats.culled += 1;
        return;
    }
    if area < 0 {
        std::mem::swap(&mut b, &mut c);
        area = -area;
    }
    let lights = if front {
        ctx.lights
    } else {
        ctx.lights.flipped()
    };

    // Pixel bounding box: pixel i is a candidate if its centre i*S + S/2 lies in [min, max].
    let min_x = a.x.min(b.x).min(c.x);
    let max_x = a.x.max(b.x).max(c.x);
    let min_y = a.y.min(b.y).min(c.y);
    let max_y = a.y.max(b.y).max(c.y);
    let x0 = ((min_x - HALF + SUBPIXEL - 1) >> SUBPIXEL_BITS).max(0);
    let x1 = ((max_x - HALF) >> SUBPIXEL_BITS).min(ctx.width - 1);
    let y0 = ((min_y - HALF + SUBPIXEL - 1) >> SUBPIXEL_BITS).max(0);
    let y1 = ((max_y - HALF) >> SUBPIXEL_BITS).min(ctx.height - 1);
    if x0 > x1 || y0 > y1 {
        return;
    }
    ctx.touched
        .mark_rect([x0 as usize, y0 as usize, x1 as usize + 1, y1 as usize + 1]);
    let px = x0 * SUBPIXEL + HALF;
    let py = y0 * SUBPIXEL + HALF;
    // Weight of a is the edge opposite it (b -> c), and so on.
    let (mut r0, sx0, sy0) = edge(&b, &c, px, py);
    let (mut r1, sx1, sy1) = edge(&c, &a, px, py);
    let (mut r2, sx2, sy2) = edge(&a, &b, px, py);

    // Attribute planes over the screen, in pixels: value at the first pixel centre and
    // gradients. Index 0 = depth, 1 = 1/w, 2.. = attributes / w.
    let sf = SUBPIXEL as f64;
    let (xa, ya) = (a.x as f64 / sf, a.y as f64 / sf);
    let (xb, yb) = (b.x as f64 / sf, b.y as f64 / sf);
    let (xc, yc) = (c.x as f64 / sf, c.y as f64 / sf);
    let area_px = area as f64 / (sf * sf);
    let (ox, oy) = (x0 as f64 + 0.5 - xa, y0 as f64 + 0.5 - ya);
    let vals = |v: &ScreenVert| {
        let mut r = [0.0f64; NA + 2];
        r[0] = v.z as f64;
        r[1] = v.iw as f64;
        for k in 0..NA {
            r[k + 2] = v.a[k] as f64;
        }
        r
    };
    let (va, vb, vc) = (vals(&a), vals(&b), vals(&c));
    let mut org = [0.0f32; NA + 2];
    let mut ddx = [0.0f32; NA + 2];
    let mut ddy = [0.0f32; NA + 2];
    for k in 0..NA + 2 {
        let d1 = vb[k] - va[k];
        let d2 = vc[k] - va[k];
        let gx = (d1 * (yc - ya) - d2 * (yb - ya)) / area_px;
        let gy = (d2 * (xb - xa) - d1 * (xc - xa)) / area_px;
        org[k] = (va[k] + gx * ox + gy * oy) as f32;
        ddx[k] = gx as f32;
        ddy[k] = gy as f32;
    }

    let wid = ctx.width as usize;
    let shading = Shading {
        lights,
        enc: ctx.enc,
    };
    let planes = Planes { org, ddx, ddy };
    let batch = &mut *ctx.batch;
    batch.n = 0;
    let mut pixels = 0usize;
    let cols = x1 - x0 + 1;
    let steps = [sx0, sx1, sx2];
    #[cfg(target_arch = "x86_64")]
    if SIMD && cols <= 8 {
        // A triangle at most eight pixels wide: each row's coverage from its eight edge
        // values at once, no span search (the same integer edge values, so the same pixels).
        let rows = y1 - y0 + 1;
        let fits = |r: i64, sx: i64, sy: i64| {
            [
                r,
                r + 7 * sx,
                r + (rows - 1) * sy,
                r + 7 * sx + (rows - 1) * sy,
            ]
            .iter()
            .all(|v| v.abs() < 1 << 30)
        };
        if fits(r0, sx0, sy0) && fits(r1, sx1, sy1) && fits(r2, sx2, sy2) {
            for j in y0..y1 + 1 {
                // SAFETY: `SIMD` is true only inside `triangles_avx2` (AVX2 detected).
                let covered = unsafe { simd::coverage8([r0, r1, r2], steps) };
                r0 += sy0;
                r1 += sy1;
                r2 += sy2;
                if covered == 0 {
                    continue;
                }
                if batch.n + 8 > CHUNK {
                    pixels +=
                        shade::<SIMD>(batch, &planes, sampler, &shading, ctx.color, ctx.depth);
                    batch.n = 0;
                }
                let fy = (j - y0) as f32;
                let base = j as usize * wid + x0 as usize;
                // SAFETY: as above; columns 0 .. cols are in the row, so in the depth buffer.
                unsafe {
                    simd::span8(
                        batch,
                        &ctx.depth[base..base + cols as usize],
                        base,
                        (0, covered),
                        fy,
                        [org[0] + ddy[0] * fy, ddx[0]],
                        [org[1] + ddy[1] * fy, ddx[1]],
                    )
                };
            }
            if batch.n > 0 {
                pixels += shade::<SIMD>(batch, &planes, sampler, &shading, ctx.color, ctx.depth);
            }
            ctx.stats.pixels += pixels;
            return;
        }
    }
    let mut hint = 0i64;
    for j in y0..y1 + 1 {
        let start = find_span_start([r0, r1, r2], steps, cols, hint);
        r0 += sy0;
        r1 += sy1;
        r2 += sy2;
        let Some((k0, [e0, e1, e2])) = start else {
            continue;
        };
        hint = k0;
        // The span runs on while every edge value stays >= 0: an edge whose value falls
        // along the row ends it after e / -step more columns (exact in integers).
        let mut k1 = cols - 1;
        for (e, s) in [(e0, sx0), (e1, sx1), (e2, sx2)] {
            if s < 0 {
                k1 = k1.min(k0 + e / -s);
            }
        }
        let fy = (j - y0) as f32;
        let row_z = org[0] + ddy[0] * fy;
        let row_iw = org[1] + ddy[1] * fy;
        let base = j as usize * wid + x0 as usize;
        // The covered pixels of the row that are nearer than what is there join the
        // triangle's batch (its pixels never overlap, so depth is written when shaded).
        let mut k = k0;
        while k <= k1 {
            #[cfg(target_arch = "x86_64")]
            if SIMD {
                if batch.n + 8 > CHUNK {
                    pixels +=
                        shade::<SIMD>(batch, &planes, sampler, &shading, ctx.color, ctx.depth);
                    batch.n = 0;
                }
                let lanes = (k1 - k + 1).min(8) as usize;
                // SAFETY: `SIMD` is true only inside `triangles_avx2` (AVX2 detected);
                // columns k .. k + lanes are in the row, so in the depth buffer.
                unsafe {
                    simd::span8(
                        batch,
                        &ctx.depth[base + k as usize..base + k as usize + lanes],
                        base + k as usize,
                        (k as i32, 0xff),
                        fy,
                        [row_z, ddx[0]],
                        [row_iw, ddx[1]],
                    )
                };
                k += 8;
                continue;
            }
            let fx = k as f32;
            let idx = base + k as usize;
            let z = row_z + ddx[0] * fx;
            let iw = row_iw + ddx[1] * fx;
            if z < ctx.depth[idx] && iw > 0.0 {
                let n = batch.n;
                batch.idx[n] = idx as u32;
                batch.fx[n] = fx;
                batch.fy[n] = fy;
                batch.z[n] = z;
                batch.n = n + 1;
                if n + 1 == CHUNK {
                    pixels +=
                        shade::<SIMD>(batch, &planes, sampler, &shading, ctx.color, ctx.depth);
                    batch.n = 0;
                }
            }
            k += 1;
        }
    }
    if batch.n > 0 {
        pixels += shade::<SIMD>(batch, &planes, sampler, &shading, ctx.color, ctx.depth);
    }
    ctx.stats.pixels += pixels;
}

/// The first covered column of a row (a convex span), searched from column `hint`: `e` are
/// the three edge values at column 0, `s` their steps per column, `cols` the row length.
/// Returns the column and the edge values there, or `None` for an empty row. Walking from
/// the previous row's start costs about the edge slope per row instead of the bounding box.
#[inline(always)]
fn find_span_start(e: [i64; 3], s: [i64; 3], cols: i64, hint: i64) -> Option<(i64, [i64; 3])> {
    let inside = |v: &[i64; 3]| (v[0] | v[1] | v[2]) >= 0;
    let step = |v: &[i64; 3], d: i64| [v[0] + s[0] * d, v[1] + s[1] * d, v[2] + s[2] * d];
    let mut k = hint.clamp(0, cols - 1);
    let mut v = step(&e, k);
    if !inside(&v) {
        // Outside: an edge whose value grows to the right says the span is to the right.
        let mut dir = 0i64;
        loop {
            let (mut left, mut right) = (false, false);
            for q in 0..3 {
                if v[q] < 0 {
                    match s[q].signum() {
                        1 => right = true,
                        -1 => left = true,
                        _ => return None,
                    }
                }
            }
            let d = match (left, right) {
                (false, true) => 1,
                (true, false) => -1,
                _ => return None,
            };
            if dir != 0 && d != dir {
                return None;
            }
            dir = d;
            k += d;
            if k < 0 || k >= cols {
                return None;
            }
            v = step(&v, d);
            if inside(&v) {
                break;
            }
        }
    }
    // Inside: walk left to the first covered column.
    while k > 0 {
        let w = step(&v, -1);
        if !inside(&w) {
            break;
        }
        k -= 1;
        v = w;
    }
    Some((k, v))
}

/// Pixels per shading batch.
const CHUNK: usize = 64;
// The AVX2 shader reads the batch eight pixels at a time.
const _: () = assert!(CHUNK.is_multiple_of(8));

/// Pixels of one triangle waiting to be shaded; kept by the renderer so nothing is allocated
/// or zeroed per row or frame.
struct Batch {
    n: usize,
    /// Pixel indices (`y * width + x`; 8192 x 8192 frames at most, so they fit).
    idx: [u32; CHUNK],
    /// Pixel offsets from the triangle's first pixel centre (columns, rows).
    fx: [f32; CHUNK],
    fy: [f32; CHUNK],
    z: [f32; CHUNK],
    uv: [[f32; 2]; CHUNK],
    /// w (1 / the interpolated 1 / w) per pixel.
    w: [f32; CHUNK],
    tex: [[f32; 4]; CHUNK],
}

impl std::fmt::Debug for Batch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Batch")
    }
}

impl Batch {
    fn new() -> Box<Self> {
        Box::new(Batch {
            n: 0,
            idx: [0; CHUNK],
            fx: [0.0; CHUNK],
            fy: [0.0; CHUNK],
            z: [0.0; CHUNK],
            uv: [[0.0; 2]; CHUNK],
            w: [0.0; CHUNK],
            tex: [[0.0; 4]; CHUNK],
        })
    }
}

/// A draw call's lights, directions unit length in world space.
#[derive(Clone, Copy)]
struct Lights {
    key: [f32; 3],
    fill: [f32; 3],
    rim: [f32; 3],
    /// Half-way between the key and the direction toward the camera.
    half: [f32; 3],
    diffuse: [f32; 3],
    fill_colour: [f32; 3],
    rim_colour: [f32; 3],
    ambient: [f32; 3],
    specular: f32,
}

impl Lights {
    /// The same lights for a back face drawn with its normal flipped.
    fn flipped(self) -> Lights {
        let neg = |v: [f32; 3]| [-v[0], -v[1], -v[2]];
        Lights {
            key: neg(self.key),
            fill: neg(self.fill),
            rim: neg(self.rim),
            half: neg(self.half),
            ..self
        }
    }
}

struct Shading<'a> {
    lights: Lights,
    enc: &'a [u8; ENCODE_SIZE],
}

/// A triangle's attribute planes over the screen: the value at its first pixel centre and
/// the steps per pixel in x and in y. Index 0 = depth, 1 = 1/w, 2.. = attributes / w.
struct Planes {
    org: [f32; NA + 2],
    ddx: [f32; NA + 2],
    ddy: [f32; NA + 2],
}

impl Planes {
    /// Attribute `k` at pixel offset `(fx, fy)`: the row's value, then the step along it
    /// (the order both shaders keep, so that they agree to the bit).
    #[inline(always)]
    fn at(&self, k: usize, fx: f32, fy: f32) -> f32 {
        (self.org[k] + self.ddy[k] * fy) + self.ddx[k] * fx
    }
}

/// Shades the batch's pixels and writes those whose texture is opaque enough; returns how
/// many were written. With `SIMD` (only instantiated where AVX2 and FMA were detected)
/// eight pixels at a time, with the same arithmetic in the same order as the scalar
/// shader, so both write the same bytes.
#[inline(always)]
fn shade<const SIMD: bool>(
    b: &mut Batch,
    planes: &Planes,
    sampler: &Sampler,
    sh: &Shading,
    color: &mut [u8],
    depth: &mut [f32],
) -> usize {
    #[cfg(target_arch = "x86_64")]
    if SIMD {
        // SAFETY: `SIMD` is true only inside `triangles_avx2`, called after the CPU was
        // found to have AVX2 and FMA.
        return unsafe { simd::shade(b, planes, sampler, sh, color, depth) };
    }
    shade_scalar(b, planes, sampler, sh, color, depth)
}

/// The scalar shader: passes whose iterations are independent (texture coordinates,
/// texture samples, lighting and output), so the CPU overlaps neighbouring pixels.
#[inline(always)]
fn shade_scalar(
    b: &mut Batch,
    planes: &Planes,
    sampler: &Sampler,
    sh: &Shading,
    color: &mut [u8],
    depth: &mut [f32],
) -> usize {
    let n = b.n.min(CHUNK);
    for k in 0..n {
        let (fx, fy) = (b.fx[k], b.fy[k]);
        let w = 1.0 / planes.at(1, fx, fy);
        b.w[k] = w;
        b.uv[k] = [planes.at(2, fx, fy) * w, planes.at(3, fx, fy) * w];
    }
    for k in 0..n {
        b.tex[k] = sampler.sample(b.uv[k][0], b.uv[k][1]);
    }
    let li = &sh.lights;
    let [dr, dg, db] = li.diffuse;
    let [fr, fg, fb] = li.fill_colour;
    let [rr, rg, rb] = li.rim_colour;
    let [ar, ag, ab] = li.ambient;
    let (l, lf, lr, h) = (li.key, li.fill, li.rim, li.half);
    let ks = li.specular;
    let mut written = 0;
    for k in 0..n {
        let t = b.tex[k];
        if t[3] < 0.5 {
            continue;
        }
        let (fx, fy) = (b.fx[k], b.fy[k]);
        // The interpolated normal / w: only its direction matters.
        let nx = planes.at(4, fx, fy);
        let ny = planes.at(5, fx, fy);
        let nz = planes.at(6, fx, fy);
        let n2 = nx * nx + ny * ny + nz * nz;
        let inv = 1.0 / (n2 + 1e-30).sqrt();
        let dot = |d: [f32; 3]| fmax((nx * d[0] + ny * d[1] + nz * d[2]) * inv, 0.0);
        let (ndl, ndf, ndr, ndh) = (dot(l), dot(lf), dot(lr), dot(h));
        let s2 = ndh * ndh;
        let s4 = s2 * s2;
        let s8 = s4 * s4;
        // Occlusion and specular / w, times w: the interpolated values.
        let w = b.w[k];
        let occ = planes.at(7, fx, fy) * w;
        let spec = ks * planes.at(8, fx, fy) * w * s8 * s8;
        let idx = b.idx[k] as usize;
        let p = &mut color[idx * 4..idx * 4 + 4];
        p[0] = encode(
            sh.enc,
            occ * (t[0] * (ar + dr * ndl + fr * ndf + rr * ndr) + spec),
        );
        p[1] = encode(
            sh.enc,
            occ * (t[1] * (ag + dg * ndl + fg * ndf + rg * ndr) + spec),
        );
        p[2] = encode(
            sh.enc,
            occ * (t[2] * (ab + db * ndl + fb * ndf + rb * ndr) + spec),
        );
        p[3] = 255;
        depth[idx] = b.z[k];
        written += 1;
    }
    written
}

/// The shader eight pixels at a time (AVX2). Every step is the scalar shader's operation
/// on eight lanes, unfused and in the same order: the two write the same bytes (tested).
#[cfg(target_arch = "x86_64")]
mod simd {
    use std::arch::x86_64::*;

    use super::{Batch, CHUNK, Planes, Shading};
    use crate::texture::{ENCODE_SIZE, Sampler, round_small_avx2};

    /// Up to eight pixels of a row span, from column `k` (`depth.len()` of them, at pixel
    /// index `idx` on): those of the lanes `covered` (a bit per lane) nearer than `depth`
    /// (and in front of the eye) join the batch, which has room for eight more. `z` and `iw` are the row's value and step per
    /// column of depth and 1 / w: the scalar loop's arithmetic, lane by lane. The joining
    /// lanes are packed to the front ([`PACK`]) and stored eight at a time.
    /// Safety: the CPU must have AVX2.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) unsafe fn span8(
        b: &mut Batch,
        depth: &[f32],
        idx: usize,
        (k, covered): (i32, u32),
        fy: f32,
        z: [f32; 2],
        iw: [f32; 2],
    ) {
        let lanes = depth.len().min(8);
        let iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let fx = _mm256_cvtepi32_ps(_mm256_add_epi32(_mm256_set1_epi32(k), iota));
        let zs = _mm256_add_ps(
            _mm256_set1_ps(z[0]),
            _mm256_mul_ps(_mm256_set1_ps(z[1]), fx),
        );
        let ws = _mm256_add_ps(
            _mm256_set1_ps(iw[0]),
            _mm256_mul_ps(_mm256_set1_ps(iw[1]), fx),
        );
        let live = _mm256_cmpgt_epi32(_mm256_set1_epi32(lanes as i32), iota);
        // SAFETY: only the `lanes` lanes that `depth` has are read.
        let d = unsafe { _mm256_maskload_ps(depth.as_ptr(), live) };
        let nearer = _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_LT_OQ>(zs, d),
            _mm256_cmp_ps::<_CMP_GT_OQ>(ws, _mm256_setzero_ps()),
        );
        let bits = (_mm256_movemask_ps(_mm256_and_ps(nearer, _mm256_castsi256_ps(live))) as u32
            & covered) as usize;
        let n = b.n;
        if bits == 0 || n + 8 > CHUNK {
            return; // (the caller leaves room for eight)
        }
        // SAFETY: PACK has 256 rows of 8 lanes; bits < 256.
        let perm = unsafe { _mm256_loadu_si256(PACK[bits & 255].as_ptr().cast()) };
        let idx = _mm256_add_epi32(_mm256_set1_epi32(idx as i32), iota);
        // SAFETY: n + 8 <= CHUNK, so each 8-lane store stays in its array.
        unsafe {
            _mm256_storeu_ps(b.z.as_mut_ptr().add(n), _mm256_permutevar8x32_ps(zs, perm));
            _mm256_storeu_ps(b.fx.as_mut_ptr().add(n), _mm256_permutevar8x32_ps(fx, perm));
            _mm256_storeu_ps(b.fy.as_mut_ptr().add(n), _mm256_set1_ps(fy));
            _mm256_storeu_si256(
                b.idx.as_mut_ptr().add(n).cast(),
                _mm256_permutevar8x32_epi32(idx, perm),
            );
        }
        b.n = n + bits.count_ones() as usize;
    }

    /// The lanes (a bit each) of the eight columns from a row's first whose three edge values
    /// are all `>= 0`: `e` at the first column, `s` their steps per column; every value
    /// must fit in 31 bits. Safety: the CPU must have AVX2.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) unsafe fn coverage8(e: [i64; 3], s: [i64; 3]) -> u32 {
        let iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let at = |q: usize| {
            _mm256_add_epi32(
                _mm256_set1_epi32(e[q] as i32),
                _mm256_mullo_epi32(_mm256_set1_epi32(s[q] as i32), iota),
            )
        };
        let any_negative = _mm256_or_si256(_mm256_or_si256(at(0), at(1)), at(2));
        !(_mm256_movemask_ps(_mm256_castsi256_ps(any_negative)) as u32) & 0xff
    }

    /// Row `m` lists the lanes whose bit is set in `m`, lowest first (the rest 0): the
    /// permutation that packs those lanes to the front.
    static PACK: [[i32; 8]; 256] = {
        let mut t = [[0i32; 8]; 256];
        let mut m = 0;
        while m < 256 {
            let (mut lane, mut n) = (0, 0);
            while lane < 8 {
                if m & (1 << lane) != 0 {
                    t[m][n] = lane;
                    n += 1;
                }
                lane += 1;
            }
            m += 1;
        }
        t
    };

    /// See [`super::shade`]. Safety: the CPU must have AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn shade(
        b: &mut Batch,
        planes: &Planes,
        sampler: &Sampler,
        sh: &Shading,
        color: &mut [u8],
        depth: &mut [f32],
    ) -> usize {
        let n = b.n.min(CHUNK);
        let li = &sh.lights;
        let splat = _mm256_set1_ps;
        let zero = _mm256_setzero_ps();
        let one = splat(1.0);
        let top = splat((ENCODE_SIZE - 1) as f32);
        let mask = _mm256_set1_epi32((ENCODE_SIZE - 1) as i32);
        let dir = |d: [f32; 3]| [splat(d[0]), splat(d[1]), splat(d[2])];
        let (l, lf, lr, h) = (dir(li.key), dir(li.fill), dir(li.rim), dir(li.half));
        let (kd, kf, kr, ka) = (
            dir(li.diffuse),
            dir(li.fill_colour),
            dir(li.rim_colour),
            dir(li.ambient),
        );
        let ks = splat(li.specular);
        let mut written = 0;
        let mut g = 0;
        while g < n {
            // Lanes past `n` hold stale offsets: shaded (every index stays in range) and
            // never written.
            // SAFETY: g + 8 <= CHUNK (CHUNK is a multiple of 8).
            let fx = unsafe { _mm256_loadu_ps(b.fx.as_ptr().add(g)) };
            let fy = unsafe { _mm256_loadu_ps(b.fy.as_ptr().add(g)) };
            let at = |k: usize| {
                _mm256_add_ps(
                    _mm256_add_ps(
                        splat(planes.org[k]),
                        _mm256_mul_ps(splat(planes.ddy[k]), fy),
                    ),
                    _mm256_mul_ps(splat(planes.ddx[k]), fx),
                )
            };
            let w = _mm256_div_ps(one, at(1));
            let u = _mm256_mul_ps(at(2), w);
            let v = _mm256_mul_ps(at(3), w);
            // SAFETY: the CPU has AVX2 (this function's contract).
            let t = unsafe { sampler.sample_avx2(u, v) };
            let (nx, ny, nz) = (at(4), at(5), at(6));
            let n2 = _mm256_add_ps(
                _mm256_add_ps(_mm256_mul_ps(nx, nx), _mm256_mul_ps(ny, ny)),
                _mm256_mul_ps(nz, nz),
            );
            let inv = _mm256_div_ps(one, _mm256_sqrt_ps(_mm256_add_ps(n2, splat(1e-30))));
            let dot = |d: &[__m256; 3]| {
                let s = _mm256_add_ps(
                    _mm256_add_ps(_mm256_mul_ps(nx, d[0]), _mm256_mul_ps(ny, d[1])),
                    _mm256_mul_ps(nz, d[2]),
                );
                // max(a, b) is `a > b ? a : b`, as the scalar `fmax`
                _mm256_max_ps(_mm256_mul_ps(s, inv), zero)
            };
            let (ndl, ndf, ndr, ndh) = (dot(&l), dot(&lf), dot(&lr), dot(&h));
            let s2 = _mm256_mul_ps(ndh, ndh);
            let s4 = _mm256_mul_ps(s2, s2);
            let s8 = _mm256_mul_ps(s4, s4);
            let occ = _mm256_mul_ps(at(7), w);
            let spec = _mm256_mul_ps(
                _mm256_mul_ps(_mm256_mul_ps(_mm256_mul_ps(ks, at(8)), w), s8),
                s8,
            );
            let mut codes = [[0i32; 8]; 3];
            for c in 0..3 {
                let light = _mm256_add_ps(
                    _mm256_add_ps(
                        _mm256_add_ps(ka[c], _mm256_mul_ps(kd[c], ndl)),
                        _mm256_mul_ps(kf[c], ndf),
                    ),
                    _mm256_mul_ps(kr[c], ndr),
                );
                let lin = _mm256_mul_ps(occ, _mm256_add_ps(_mm256_mul_ps(t[c], light), spec));
                // encode: min(max(l, 0), 1), scaled, rounded, masked
                let lin = _mm256_mul_ps(_mm256_min_ps(_mm256_max_ps(lin, zero), one), top);
                let code = _mm256_and_si256(round_small_avx2(lin), mask);
                // SAFETY: an 8-lane store into an 8-element array.
                unsafe { _mm256_storeu_si256(codes[c].as_mut_ptr().cast(), code) };
            }
            // drawn unless alpha < 0.5 (a NaN alpha is drawn, as in the scalar shader)
            let drawn = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_NLT_UQ>(t[3], splat(0.5)));
            let lanes = (n - g).min(8);
            for k in 0..lanes {
                if drawn & (1 << k) == 0 {
                    continue;
                }
                let idx = b.idx[g + k] as usize;
                // (the codes are masked into the table already; the mask again lets the
                // compiler drop the bounds checks, and the pixel is one 4-byte store)
                let code = |c: usize| sh.enc[codes[c][k] as usize & (ENCODE_SIZE - 1)];
                color[idx * 4..idx * 4 + 4].copy_from_slice(&[code(0), code(1), code(2), 255]);
                depth[idx] = b.z[g + k];
                written += 1;
            }
            g += 8;
        }
        written
    }
}

impl Background {
    /// The same background for frames of `width x height` pixels: an image is stretched
    /// to that size once, so that [`Renderer::clear`] copies it instead of stretching it
    /// for every frame. A colour is returned as it is.
    pub fn fitted(&self, width: u32, height: u32) -> Result<Background, RenderError> {
        match self {
            Background::Image(t) if t.width() != width || t.height() != height => {
                let mut rgba = vec![0u8; width as usize * height as usize * 4];
                stretch(t, width, height, &mut rgba);
                Ok(Background::Image(Texture::new(width, height, rgba)?))
            }
            other => Ok(other.clone()),
        }
    }
}

/// Pixel `(i, j)` of [`stretch`]'s `w x h` image of `t`.
fn stretched_pixel(t: &Texture, w: u32, h: u32, i: usize, j: usize) -> [u8; 4] {
    if t.width() == w && t.height() == h {
        let o = (j * w as usize + i) * 4;
        let p = &t.rgba()[o..o + 4];
        return [p[0], p[1], p[2], p[3]];
    }
    let (tw, th) = (t.width() as usize, t.height() as usize);
    let sx = tw as f32 / w as f32;
    let sy = th as f32 / h as f32;
    let rgba = t.rgba();
    let y = ((j as f32 + 0.5) * sy - 0.5).clamp(0.0, (th - 1) as f32);
    let y0 = y as usize;
    let y1 = (y0 + 1).min(th - 1);
    let fy = y - y0 as f32;
    let x = ((i as f32 + 0.5) * sx - 0.5).clamp(0.0, (tw - 1) as f32);
    let x0 = x as usize;
    let x1 = (x0 + 1).min(tw - 1);
    let fx = x - x0 as f32;
    std::array::from_fn(|k| {
        let p = |xx: usize, yy: usize| rgba[(yy * tw + xx) * 4 + k] as f32;
        let top = p(x0, y0) * (1.0 - fx) + p(x1, y0) * fx;
        let bot = p(x0, y1) * (1.0 - fx) + p(x1, y1) * fx;
        (top * (1.0 - fy) + bot * fy + 0.5) as u8
    })
}

/// Bilinear stretch of a texture to `w x h`, in sRGB bytes.
fn stretch(t: &Texture, w: u32, h: u32, out: &mut [u8]) {
    for j in 0..h as usize {
        for i in 0..w as usize {
            let o = (j * w as usize + i) * 4;
            out[o..o + 4].copy_from_slice(&stretched_pixel(t, w, h, i, j));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Wrap;

    /// A small deterministic generator (xorshift) for the scenes below.
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> f32 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 40) as f32 / (1u64 << 24) as f32
        }
    }

    /// A crumpled sphere under perspective, textured with noise (alpha on both sides of
    /// the test's 0.5, uvs beyond 0..1) and lit by the studio lights: the AVX2 shader
    /// writes exactly the scalar shader's bytes and depths, for both wrap modes, culled
    /// and two-sided, and at a size whose rows do not fill the batch evenly.
    #[test]
    fn the_avx2_shader_writes_the_scalar_shaders_bytes() {
        #[cfg(target_arch = "x86_64")]
        if !has_avx2() {
            assert!(
                std::env::var_os("CI").is_none(),
                "CI runs on CPUs with AVX2 and FMA; this one has not"
            );
            return;
        }
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        let (stacks, slices) = (24u32, 40u32);
        let mut positions = Vec::new();
        let mut uvs = Vec::new();
        for s in 0..=stacks {
            let theta = std::f32::consts::PI * s as f32 / stacks as f32;
            for k in 0..=slices {
                let phi = std::f32::consts::TAU * k as f32 / slices as f32;
                let r = 1.0 + 0.08 * (rng.next() - 0.5);
                positions.push([
                    r * theta.sin() * phi.sin(),
                    r * theta.cos(),
                    r * theta.sin() * phi.cos(),
                ]);
                uvs.push([
                    3.0 * k as f32 / slices as f32 - 1.0,
                    2.2 * s as f32 / stacks as f32 - 0.6,
                ]);
            }
        }
        let id = |s: u32, k: u32| s * (slices + 1) + k;
        let mut triangles = Vec::new();
        for s in 0..stacks {
            for k in 0..slices {
                triangles.push([id(s, k), id(s + 1, k), id(s, k + 1)]);
                triangles.push([id(s, k + 1), id(s + 1, k), id(s + 1, k + 1)]);
            }
        }
        let occlusion: Vec<f32> = (0..positions.len())
            .map(|_| 0.3 + 0.7 * rng.next())
            .collect();
        let specular: Vec<f32> = (0..positions.len()).map(|_| rng.next()).collect();
        let (tw, th) = (37u32, 23u32);
        let rgba: Vec<u8> = (0..tw * th * 4)
            .map(|_| (rng.next() * 256.0) as u8)
            .collect();
        let mesh = Mesh {
            positions: &positions,
            normals: None,
            uvs: &uvs,
            triangles: &triangles,
            material: None,
            occlusion: Some(&occlusion),
            specular: Some(&specular),
        };
        // near: triangles of 5 to 15 pixels across (the general span walk and the path for
        // those at most 8 pixels wide); far: all small
        let cameras = [2.5f32, 6.0]
            .map(|d| Camera::perspective([0.5, 0.3, d], [0.0; 3], [0.0, 1.0, 0.0], 0.9));
        let turn = crate::transform::rotate_y(0.3);
        for (camera, wrap) in cameras
            .iter()
            .flat_map(|c| [Wrap::Clamp, Wrap::Repeat].map(|w| (c, w)))
        {
            let texture = Texture::new(tw, th, rgba.clone()).unwrap().with_wrap(wrap);
            for cull in [true, false] {
                let options = DrawOptions {
                    cull_back_faces: cull,
                };
                let frames = [true, false].map(|simd| {
                    let mut r = Renderer::new(203, 157).unwrap();
                    r.clear(&Background::Color([9, 8, 7, 255]));
                    let stats = r
                        .draw_on(
                            &mesh,
                            &[&texture],
                            camera,
                            &Light::studio(),
                            turn,
                            &options,
                            simd,
                        )
                        .unwrap();
                    assert!(stats.pixels > 600, "{wrap:?}: only {} pixels", stats.pixels);
                    r
                });
                let scalar = frames[1].image().to_vec();
                let simd = frames[0].image();
                let differ = simd.iter().zip(&scalar).filter(|(a, b)| a != b).count();
                assert_eq!(differ, 0, "{wrap:?}, cull {cull}: {differ} bytes differ");
                let depth_differ = frames[0]
                    .depth()
                    .iter()
                    .zip(frames[1].depth())
                    .filter(|(a, b)| a.to_bits() != b.to_bits())
                    .count();
                assert_eq!(depth_differ, 0, "{wrap:?}, cull {cull}: depths differ");
                // some texels are cut out by their alpha: the background shows through
                let bg = frames[1]
                    .image()
                    .chunks_exact(4)
                    .filter(|p| p[..3] == [9, 8, 7])
                    .count();
                assert!(bg > 0);
            }
        }
    }
}
