//! The talking head (paper §4.3-4.4): the display plan built from the speech plan's phoneme
//! times, each frame rendered (the head morphed by the frame's mouth-shape and blink weights,
//! turned by its head pose, seen by a front camera) and written with the audio as MP4, GIF,
//! animated PNG or a PNG sequence.
//!
//! Frame `k` is the instant `k / fps` on the audio's clock (sample 0 plays at frame 0); the
//! display plan already leads the sound by its anticipation, so nothing is shifted here.
//! Frames are rendered on up to [`RENDER_THREADS`] threads (an MP4's converted to I420
//! there) while the calling thread encodes them in order; the audio may still be on its way
//! ([`Soundtrack::Coming`]) and an MP4 encodes it on a thread of its own.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Instant;

use omokage_display_plan::{
    DisplayPlan, Gaze, HeadPose, PhonemeTiming, PlanConfig, PlanError, SHAPE_COUNT,
    Shape as MouthShape, Weights,
};
use omokage_generic_model::GenericModel;
use omokage_person::{HeadMesh, Person, PersonError, Shape, Texture};
use omokage_render::transform::{Mat4, mul, rotate_x, rotate_y, rotate_z, translate};
use omokage_render::{Background, Camera, Light, Mesh, Occlusion, RenderError, Renderer};
use omokage_video::{
    ApngWriter, AudioConfig, GifWriter, Mp4Writer, PngSequenceWriter, VideoConfig, VideoError,
};

use crate::bust::{BUST_MATERIAL, Bust, attach_bust};
use crate::engine::{Speech, SpeechPlan};
use crate::eyes::{Eyes, gaze_rotation, replace_eyes};

/// Smallest output side, pixels.
pub const MIN_SIZE: u32 = 16;
/// Largest output side, pixels.
pub const MAX_SIZE: u32 = 2048;
/// Lowest frame rate.
pub const MIN_FPS: u32 = 1;
/// Highest frame rate.
pub const MAX_FPS: u32 = 60;
/// Default extra lead of the mouth over the sound in videos (the display plan's
/// `anticipation_s`), milliseconds. The dominance blending already opens the mouth early:
/// measured in decoded MP4s (tests/video.rs), the mouth is half open about 30 ms before the
/// sound starts with no extra lead, and 70 ms before with the plan's own default of 40 ms,
/// beyond the one-frame sync budget at 25 fps; aligned recordings add ~10 ms of their own.
/// So videos take 15 ms back by default: the mouth still leads (its inside half shown ~25 ms
/// before the sound on average, 12-33 ms per sentence), inside the budget.
pub const DEFAULT_LEAD_MS: f64 = -15.0;
/// Default background (sRGB).
pub const DEFAULT_BACKGROUND: [u8; 4] = [206, 208, 214, 255];

/// Everything that can go wrong while making a talking-head video.
#[derive(Debug, thiserror::Error)]
pub enum TalkError {
    #[error(
        "invalid video size {0}: width and height must be even numbers of pixels in \
         16..=2048 (give one number for a square, or WIDTHxHEIGHT)"
    )]
    BadSize(String),
    #[error("invalid frame rate {0}: must be 1..=60 frames per second")]
    BadFps(u32),
    #[error("invalid background colour {0:?}: use #RRGGBB")]
    BadColour(String),
    #[error("cannot load the person directory {}: {source}", dir.display())]
    Person {
        dir: PathBuf,
        #[source]
        source: PersonError,
    },
    #[error("the person directory {} is not usable: {message}", dir.display())]
    BadPerson { dir: PathBuf, message: String },
    #[error("cannot load the generic head: {0}")]
    Generic(String),
    #[error("the audio is at {0} Hz; the video writer needs 48000 Hz")]
    SampleRate(u32),
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Video(#[from] VideoError),
    #[error("the render thread stopped unexpectedly")]
    Thread,
    #[error("the speech stopped before its audio was ready")]
    NoSound,
}

/// A video frame's size, pixels. Written `640` (a square) or `1920x1080`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameSize {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
}

impl FrameSize {
    /// A square frame `side x side` pixels.
    pub fn square(side: u32) -> Self {
        FrameSize {
            width: side,
            height: side,
        }
    }

    /// Whether both sides are even and in [`MIN_SIZE`]`..=`[`MAX_SIZE`].
    pub fn is_valid(self) -> bool {
        [self.width, self.height]
            .iter()
            .all(|s| (MIN_SIZE..=MAX_SIZE).contains(s) && s.is_multiple_of(2))
    }
}

impl std::fmt::Display for FrameSize {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}", self.width, self.height)
    }
}

impl std::str::FromStr for FrameSize {
    type Err = TalkError;

    /// `N` (a square) or `WxH` (also `W*H`); checked with [`FrameSize::is_valid`].
    fn from_str(s: &str) -> Result<Self, TalkError> {
        let bad = || TalkError::BadSize(s.to_string());
        let t = s.trim();
        let size = match t.split_once(['x', 'X', '*']) {
            Some((w, h)) => FrameSize {
                width: w.trim().parse().map_err(|_| bad())?,
                height: h.trim().parse().map_err(|_| bad())?,
            },
            None => FrameSize::square(t.parse().map_err(|_| bad())?),
        };
        if size.is_valid() {
            Ok(size)
        } else {
            Err(bad())
        }
    }
}

/// Checks a size and a frame rate before anything is computed.
pub fn validate(size: FrameSize, fps: u32) -> Result<(), TalkError> {
    if !size.is_valid() {
        return Err(TalkError::BadSize(size.to_string()));
    }
    if !(MIN_FPS..=MAX_FPS).contains(&fps) {
        return Err(TalkError::BadFps(fps));
    }
    Ok(())
}

/// Parses `#RRGGBB` (or `RRGGBB`).
pub fn parse_colour(s: &str) -> Result<[u8; 4], TalkError> {
    let h = s.strip_prefix('#').unwrap_or(s);
    if h.len() != 6 || !h.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(TalkError::BadColour(s.to_string()));
    }
    let c = |i: usize| u8::from_str_radix(&h[i..i + 2], 16).unwrap_or(0);
    Ok([c(0), c(2), c(4), 255])
}

/// Vertices of the lips (the generic model's topology, shared by every person).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LipVertices {
    pub upper: u32,
    pub lower: u32,
    pub left: u32,
    pub right: u32,
}

/// A head ready to animate: mesh with its mouth shapes, texture, lip vertices and its
/// ambient occlusion.
#[derive(Debug, Clone)]
pub struct Head {
    /// The person's name, or `generic`.
    pub name: String,
    pub mesh: HeadMesh,
    pub texture: Texture,
    pub lips: LipVertices,
    /// Vertices of the teeth, shaded as if they faced the camera (see [`shading_normals`]).
    pub teeth: Vec<u32>,
    /// Per-vertex ambient occlusion with the mouth closed and open.
    pub ambient: AmbientOcclusion,
    /// The fine eyeballs that replaced the mesh's own (`None` when it has none).
    pub eyes: Option<Eyes>,
    /// Per-vertex highlight factor ([`highlights`]).
    pub specular: Vec<f32>,
    /// The neck and shoulders below the head's neck cut (in both framings: in
    /// [`Framing::Head`] they run out of the frame's bottom, so the neck has no visible cut).
    pub bust: Bust,
    /// How much of the person a [`FaceRenderer`] of this head frames.
    pub framing: Framing,
}

/// Highlight factor of the skin (the lips get up to [`LIP_SHINE`]).
pub const SKIN_SHINE: f32 = 0.35;
/// Highlight factor of the bust (cloth, mostly).
pub const CLOTH_SHINE: f32 = 0.12;
/// Highlight factor of the lips, the teeth and the tongue (wet).
pub const LIP_SHINE: f32 = 1.0;

/// Per-vertex highlight factors of a head: [`SKIN_SHINE`] on the skin, rising to
/// [`LIP_SHINE`] on the lips (told by their colour in the texture: redder than skin, a
/// green-to-red ratio under 0.74 against skin's 0.8 or so), [`LIP_SHINE`] on the teeth
/// and tongue, [`CLOTH_SHINE`] on the bust, none on the eyes (their catchlight is painted; a broad highlight would
/// glaze them).
pub fn highlights(mesh: &HeadMesh, texture: &Texture) -> Vec<f32> {
    use omokage_generic_model::Material;
    let mut out: Vec<f32> = mesh
        .uvs
        .iter()
        .map(|uv| {
            let p = texture.nearest(uv[0], uv[1]);
            let ratio = p[1] as f32 / (p[0] as f32).max(1.0);
            let lip = ((0.8 - ratio) / 0.08).clamp(0.0, 1.0);
            SKIN_SHINE + (LIP_SHINE - SKIN_SHINE) * lip
        })
        .collect();
    for (t, m) in mesh.triangles.iter().zip(&mesh.materials) {
        let f = if *m == Material::Eyes.index() {
            0.0
        } else if *m == BUST_MATERIAL {
            CLOTH_SHINE
        } else if *m == Material::Teeth.index() || *m == Material::Tongue.index() {
            LIP_SHINE
        } else {
            continue;
        };
        for &v in t {
            if let Some(s) = out.get_mut(v as usize) {
                *s = f;
            }
        }
    }
    out
}

/// The teeth's vertices of a head mesh (triangles of the generic model's teeth material).
pub fn teeth_vertices(mesh: &HeadMesh) -> Vec<u32> {
    let teeth = omokage_generic_model::Material::Teeth.index();
    let mut v: Vec<u32> = mesh
        .triangles
        .iter()
        .zip(&mesh.materials)
        .filter(|(_, m)| **m == teeth)
        .flat_map(|(t, _)| *t)
        .collect();
    v.sort_unstable();
    v.dedup();
    v
}

/// The normals a head is shaded with: the mesh's smooth normals, except that the teeth's
/// lean toward the viewer (+z). The teeth are a coarse shell whose visible edges face up
/// and down; lit by their own normals the upper teeth, facing down, away from a key light
/// above, came out as grey as the shadowed skin beside them, and real teeth, translucent and
/// lit from every side inside the mouth, are bright across.
pub fn shading_normals(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    teeth: &[u32],
    out: &mut Vec<[f32; 3]>,
) {
    omokage_render::vertex_normals(positions, triangles, out);
    for &v in teeth {
        if let Some(n) = out.get_mut(v as usize) {
            let m = [0.3 * n[0], 0.3 * n[1], 0.3 * n[2] + 1.0];
            let l = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt().max(1e-9);
            *n = [m[0] / l, m[1] / l, m[2] / l];
        }
    }
}

/// The first line of an occlusion cache file (its format's version).
const OCCLUSION_FILE_MAGIC: &[u8] = b"omokage occlusion 1\n";

/// The mouth shape whose opening [`AmbientOcclusion::open`] is baked with (the widest).
pub const OPEN_MOUTH_SHAPE: &str = "a";

/// How much ambient light reaches each vertex (1 = all of it), baked once per head on its
/// neutral mesh and on the mouth wide open ([`OPEN_MOUTH_SHAPE`] at full weight); a frame
/// blends the two by how far its lips are apart. Darkens the creases (nostrils, eyelids,
/// ears, under the jaw) and, above all, the mouth's inside: the cavity goes dark behind the
/// teeth and the tongue as a real one does, brighter the wider the mouth opens.
#[derive(Debug, Clone, Default)]
pub struct AmbientOcclusion {
    /// Openness per vertex, mouth closed, `[0, 1]`.
    pub closed: Vec<f32>,
    /// Openness per vertex, mouth open, `[0, 1]`.
    pub open: Vec<f32>,
    /// Distance between the lips' midpoints (stomion) closed and open, model units.
    pub gap: [f32; 2],
}

impl AmbientOcclusion {
    /// Bakes both states of `mesh` (its `a` shape opens the mouth; without one both states
    /// are the neutral mesh's).
    pub fn bake(mesh: &HeadMesh, lips: LipVertices, teeth: &[u32]) -> Result<Self, TalkError> {
        let bake = |positions: &[[f32; 3]]| -> Result<Vec<f32>, TalkError> {
            let mut normals = Vec::new();
            shading_normals(positions, &mesh.triangles, teeth, &mut normals);
            let m = Mesh {
                positions,
                normals: Some(&normals),
                uvs: &mesh.uvs,
                triangles: &mesh.triangles,
                material: None,
                occlusion: None,
                specular: None,
            };
            Ok(Occlusion::default().bake(&m)?)
        };
        let mut open_pos = mesh.positions.clone();
        if let Some(shape) = mesh.shape(OPEN_MOUTH_SHAPE) {
            for &(i, d) in &shape.deltas {
                if let Some(p) = open_pos.get_mut(i as usize) {
                    p[0] += d[0];
                    p[1] += d[1];
                    p[2] += d[2];
                }
            }
        }
        let gap = |p: &[[f32; 3]]| -> f32 {
            let (a, b) = (p[lips.upper as usize], p[lips.lower as usize]);
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        };
        let closed = bake(&mesh.positions)?;
        let open = bake(&open_pos)?;
        Ok(AmbientOcclusion {
            gap: [gap(&mesh.positions), gap(&open_pos)],
            closed,
            open,
        })
    }

    /// The cache file's bytes ([`Head::bake_occlusion_in`]): a magic line, the vertex
    /// count (u32), the two gaps, then the closed and the open openness per vertex (f32,
    /// little-endian).
    fn to_bytes(&self) -> Vec<u8> {
        let mut out = OCCLUSION_FILE_MAGIC.to_vec();
        out.extend((self.closed.len() as u32).to_le_bytes());
        for x in self.gap.iter().chain(&self.closed).chain(&self.open) {
            out.extend(x.to_le_bytes());
        }
        out
    }

    /// Reads [`AmbientOcclusion::to_bytes`] back for a mesh of `n` vertices; `None` for
    /// anything else (another format, count or length, a value outside `[0, 1]`).
    fn from_bytes(bytes: &[u8], n: usize) -> Option<AmbientOcclusion> {
        let rest = bytes.strip_prefix(OCCLUSION_FILE_MAGIC)?;
        let (count, rest) = rest.split_first_chunk::<4>()?;
        if u32::from_le_bytes(*count) as usize != n || rest.len() != 4 * (2 + 2 * n) {
            return None;
        }
        let v: Vec<f32> = rest
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        let (gap, states) = v.split_at(2);
        if !gap.iter().all(|g| g.is_finite()) || !states.iter().all(|x| (0.0..=1.0).contains(x)) {
            return None;
        }
        Some(AmbientOcclusion {
            closed: states[..n].to_vec(),
            open: states[n..].to_vec(),
            gap: [gap[0], gap[1]],
        })
    }

    /// Blends the two states into `out` for a mesh whose lips are `gap` apart (model
    /// units): closed at or below the neutral gap, open at or beyond the open one.
    pub fn blend(&self, gap: f32, out: &mut Vec<f32>) {
        let [g0, g1] = self.gap;
        let t = if g1 > g0 + 1e-9 {
            ((gap - g0) / (g1 - g0)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.clear();
        out.extend(
            self.closed
                .iter()
                .zip(&self.open)
                .map(|(c, o)| c + t * (o - c)),
        );
    }
}

fn lip_vertices(model: &GenericModel) -> Result<LipVertices, String> {
    let fp = |n: &str| {
        model
            .feature_point(n)
            .map(|f| f.vertex)
            .ok_or_else(|| format!("no feature point {n}"))
    };
    let mk = |n: &str| model.marker(n).ok_or_else(|| format!("no marker {n}"));
    Ok(LipVertices {
        upper: mk("stomion_upper")?,
        lower: mk("stomion_lower")?,
        left: fp("mouth_l_corner")?,
        right: fp("mouth_r_corner")?,
    })
}

impl Head {
    /// The generic head (no `--person`).
    pub fn generic() -> Result<Head, TalkError> {
        Head::generic_framed(Framing::Head)
    }

    /// The generic head (with its bust, as every head), framed as `framing` says.
    pub fn generic_framed(framing: Framing) -> Result<Head, TalkError> {
        let mut head = Head::generic_unbaked(framing)?;
        head.bake_occlusion()?;
        Ok(head)
    }

    /// [`Head::generic_framed`] without the ambient occlusion (see
    /// [`Head::bake_occlusion`]).
    pub fn generic_unbaked(framing: Framing) -> Result<Head, TalkError> {
        let model = GenericModel::load().map_err(|e| TalkError::Generic(e.to_string()))?;
        let lips = lip_vertices(&model).map_err(TalkError::Generic)?;
        let texture = omokage_person::generic_texture(&model)
            .map_err(|e| TalkError::Generic(e.to_string()))?;
        let mesh = HeadMesh::generic(&model);
        Head::assemble("generic".into(), mesh, texture, lips, &model, framing, None)
    }

    /// A person directory written by `omokage face fit`.
    pub fn load(dir: &Path) -> Result<Head, TalkError> {
        Head::load_framed(dir, Framing::Head)
    }

    /// A person directory (with the bust, as every head), framed as `framing` says.
    pub fn load_framed(dir: &Path, framing: Framing) -> Result<Head, TalkError> {
        let mut head = Head::load_unbaked(dir, framing)?;
        head.bake_occlusion()?;
        Ok(head)
    }

    /// [`Head::load_framed`] without the ambient occlusion: everything that can fail on
    /// the person's files is checked, and [`Head::bake_occlusion`] adds the rest (about a
    /// tenth of a second on two cores), for a caller with other work to do meanwhile.
    pub fn load_unbaked(dir: &Path, framing: Framing) -> Result<Head, TalkError> {
        if !dir.is_dir() {
            return Err(TalkError::BadPerson {
                dir: dir.to_path_buf(),
                message: "no such directory".into(),
            });
        }
        let person = Person::load(dir).map_err(|source| TalkError::Person {
            dir: dir.to_path_buf(),
            source,
        })?;
        let model = GenericModel::load().map_err(|e| TalkError::Generic(e.to_string()))?;
        let lips = lip_vertices(&model).map_err(TalkError::Generic)?;
        let n = person.mesh.positions.len();
        if n != model.positions.len() {
            return Err(TalkError::BadPerson {
                dir: dir.to_path_buf(),
                message: format!(
                    "the mesh has {n} vertices, not the generic head's {}",
                    model.positions.len()
                ),
            });
        }
        // The photo's teeth (a smile) off the lips.
        let mut texture = person.texture;
        let region = crate::lips::lip_region(&model, texture.width(), texture.height());
        crate::lips::clean_painted_teeth(&mut texture, &region)?;
        Head::assemble(
            person.info.name.clone(),
            person.mesh,
            texture,
            lips,
            &model,
            framing,
            person.info.chest_colour,
        )
    }

    /// The fine eyes and the bust, then what is baked from the whole mesh.
    fn assemble(
        name: String,
        mut mesh: HeadMesh,
        texture: Texture,
        lips: LipVertices,
        model: &GenericModel,
        framing: Framing,
        chest: Option<[u8; 3]>,
    ) -> Result<Head, TalkError> {
        let eyes = replace_eyes(&mut mesh, &texture)?;
        let bust = attach_bust(&mut mesh, &texture, model, chest)
            .map_err(|e| TalkError::Generic(e.to_string()))?;
        let teeth = teeth_vertices(&mesh);
        let specular = highlights(&mesh, &texture);
        Ok(Head {
            name,
            mesh,
            texture,
            lips,
            teeth,
            ambient: AmbientOcclusion::default(),
            eyes,
            specular,
            bust,
            framing,
        })
    }

    /// Whether the ambient occlusion is baked (a head from [`Head::load_unbaked`] or
    /// [`Head::generic_unbaked`] has none until [`Head::bake_occlusion`]; a video of it is
    /// shaded without).
    pub fn is_baked(&self) -> bool {
        !self.ambient.closed.is_empty()
    }

    /// Bakes the ambient occlusion like [`Head::bake_occlusion`], keeping the result in
    /// the folder `dir` (a cache): a head baked there before (the same mesh, mouth shape,
    /// bust and bake settings, told by a SHA-256 of them) is read back instead, in well
    /// under a millisecond against about 0.1-0.2 s of baking. A cache that cannot be read
    /// or written is baked past, never an error. Returns whether the bake was read back.
    pub fn bake_occlusion_in(&mut self, dir: &Path) -> Result<bool, TalkError> {
        if self.is_baked() {
            return Ok(false);
        }
        let path = dir.join(format!("{}.occlusion", self.occlusion_key()));
        let n = self.mesh.positions.len();
        if let Some(ambient) = std::fs::read(&path)
            .ok()
            .and_then(|bytes| AmbientOcclusion::from_bytes(&bytes, n))
        {
            self.ambient = ambient;
            return Ok(true);
        }
        self.bake_occlusion()?;
        let bytes = self.ambient.to_bytes();
        if std::fs::create_dir_all(dir).is_ok() {
            // a cache: a failed write only means baking again next time
            let _ = crate::output::write_atomic(&path, |w| {
                std::io::Write::write_all(w, &bytes)?;
                Ok(())
            });
        }
        Ok(false)
    }

    /// What the bake depends on, hashed: the cache file's name in [`Head::bake_occlusion_in`].
    fn occlusion_key(&self) -> String {
        use sha2::{Digest, Sha256};
        let mut h = Sha256::new();
        h.update(OCCLUSION_FILE_MAGIC);
        h.update(format!("{:?}", Occlusion::default()).as_bytes());
        let floats = |h: &mut Sha256, v: &[f32]| {
            for x in v {
                h.update(x.to_le_bytes());
            }
        };
        let ints = |h: &mut Sha256, v: &[u32]| {
            for x in v {
                h.update(x.to_le_bytes());
            }
        };
        let m = &self.mesh;
        floats(&mut h, m.positions.as_flattened());
        ints(&mut h, m.triangles.as_flattened());
        if let Some(shape) = m.shape(OPEN_MOUTH_SHAPE) {
            for (i, d) in &shape.deltas {
                ints(&mut h, &[*i]);
                floats(&mut h, d);
            }
        }
        let l = self.lips;
        ints(&mut h, &[l.upper, l.lower, l.left, l.right]);
        ints(&mut h, &self.teeth);
        floats(&mut h, &self.bust.pose_weights);
        for &(b, hv) in &self.bust.seam {
            ints(&mut h, &[b, hv]);
        }
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }

    /// Bakes the ambient occlusion, mouth closed and open, unless it is baked already.
    pub fn bake_occlusion(&mut self) -> Result<(), TalkError> {
        if !self.is_baked() {
            let mut ambient = AmbientOcclusion::bake(&self.mesh, self.lips, &self.teeth)?;
            // The bust keeps still: it gets one occlusion (the closed mouth's), so that it is
            // drawn once per video ([`still_triangles`]). The open jaw changed it by under 0.08.
            let seam: std::collections::HashSet<u32> =
                self.bust.seam.iter().map(|&(b, _)| b).collect();
            for (v, &w) in self.bust.pose_weights.iter().enumerate() {
                if w == 0.0
                    && !seam.contains(&(v as u32))
                    && let (Some(o), Some(&c)) = (ambient.open.get_mut(v), ambient.closed.get(v))
                {
                    *o = c;
                }
            }
            self.ambient = ambient;
        }
        Ok(())
    }
}

/// How much of the person a video shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Framing {
    /// The head filling the frame, the neck running into the shoulders at its bottom edge.
    #[default]
    Head,
    /// Head, neck and shoulders in plain clothing (a presenter's shot).
    Bust,
}

impl std::str::FromStr for Framing {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "head" => Ok(Framing::Head),
            "bust" => Ok(Framing::Bust),
            _ => Err(format!("unknown framing {s:?}: use head or bust")),
        }
    }
}

/// The display plan of a speech plan (its phoneme times, the default [`PlanConfig`] unless
/// given).
pub fn display_plan(plan: &SpeechPlan, config: &PlanConfig) -> Result<DisplayPlan, TalkError> {
    let timings: Vec<PhonemeTiming> = plan
        .phonemes
        .iter()
        .map(|p| PhonemeTiming::new(p.symbol.clone(), p.start_s, p.end_s))
        .collect();
    Ok(DisplayPlan::new(&timings, config)?)
}

/// Number of frames for `duration_s` of audio at `fps`: `ceil(duration * fps)`, at least 1.
pub fn frame_count(duration_s: f64, fps: u32) -> usize {
    ((duration_s * fps as f64) - 1e-9).ceil().max(1.0) as usize
}

/// Renders frames of one head at one size.
///
/// The head fills the frame's height as it fills a square one; in a frame taller than wide
/// it fills the width instead, and sits in the upper part ([`PORTRAIT_HEAD_CENTRE`]).
pub struct FaceRenderer<'a> {
    head: &'a Head,
    renderer: Renderer,
    camera: Camera,
    /// The camera's turn round the head, radians ([`FaceRenderer::set_view_yaw`]).
    view_yaw: f32,
    light: Light,
    background: Background,
    shapes: [Option<&'a Shape>; SHAPE_COUNT],
    blink: Option<&'a Shape>,
    positions: Vec<[f32; 3]>,
    pivot: [f32; 3],
    /// The model point at the frame's centre, model units.
    centre: [f32; 3],
    /// The frame's height in model units.
    extent: f32,
    size: FrameSize,
    smooth_outline: bool,
    smooth_interior: bool,
    /// Whether `positions` hold the last render's posed vertices (the head turns on its
    /// neck vertex by vertex) rather than the morph alone.
    posed: bool,
    /// This frame's ambient occlusion per vertex (`None`: off).
    occlusion: Option<Vec<f32>>,
    /// This frame's shading normals ([`shading_normals`]).
    normals: Vec<[f32; 3]>,
    /// Per triangle, the texture it is drawn with: 0 the head's, then the eyes' and the
    /// bust's (when the head has them, in that order).
    materials: Vec<u16>,
    /// The triangles no frame moves or reshades ([`still_triangles`]), and the rest, each
    /// with its materials.
    still: Part,
    moving: Part,
    /// The still triangles drawn over the background, kept from the first frame after the
    /// camera, the light or the occlusion last changed (`None`: draw them next frame).
    still_layer: Option<omokage_render::Layer>,
}

/// Some of a head's triangles and their materials (indices into [`FaceRenderer`]'s textures).
#[derive(Debug, Clone, Default)]
struct Part {
    triangles: Vec<[u32; 3]>,
    materials: Vec<u16>,
}

/// With [`Framing::Bust`], how far the frame reaches below the neck cut, metres (over
/// the shoulders and the top of the chest).
pub const BUST_BELOW_NECK_M: f32 = 0.13;

/// How far above the bust's hem ([`Bust::hem_y`]) a frame's bottom stays, metres.
pub const HEM_MARGIN_M: f32 = 0.005;

/// In a frame taller than wide, the head's centre is this far down, a fraction of the
/// frame's height (above the middle, where a person's head is in a portrait).
pub const PORTRAIT_HEAD_CENTRE: f32 = 0.4;

impl<'a> FaceRenderer<'a> {
    /// A renderer of `size` with a front orthographic camera framing the head as its
    /// [`Head::framing`] says: the head alone, or head and shoulders (the shoulders running
    /// out at the bottom). The frame's bottom stays above the bust's hem ([`Bust::hem_y`]), so
    /// no edge of the mesh shows; a tall frame comes closer in for that.
    pub fn new(head: &'a Head, size: FrameSize, background: Background) -> Result<Self, TalkError> {
        validate(size, MIN_FPS)?;
        // The head's own vertices (not the bust's) set the pivot and the head framing.
        let head_vertices = head.bust.first_vertex as usize;
        let own = &head.mesh.positions[..head_vertices];
        let mut f = omokage_person::preview::framing(own);
        let lo = own.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min);
        let top = own.iter().map(|p| p[1]).fold(f32::NEG_INFINITY, f32::max);
        let head_centre = f.centre;
        // The frame stops short of the bust's lower edge.
        let floor = head.bust.hem_y + HEM_MARGIN_M;
        match head.framing {
            Framing::Bust => {
                // From just above the head down over the shoulders.
                let cut = head
                    .bust
                    .seam
                    .iter()
                    .map(|&(_, h)| head.mesh.positions[h as usize][1])
                    .fold(f32::NEG_INFINITY, f32::max);
                let bottom = (cut - BUST_BELOW_NECK_M).max(floor);
                let top = top + 0.03 * (top - bottom);
                f.extent = top - bottom;
                f.centre[1] = 0.5 * (top + bottom);
            }
            Framing::Head => {
                // A frame taller than wide: the head across the width, its centre above
                // the middle. Closer in where the frame would reach below the bust.
                let (tall, down) = if size.height > size.width {
                    (size.height as f32 / size.width as f32, PORTRAIT_HEAD_CENTRE)
                } else {
                    (1.0, 0.5)
                };
                f.extent = (f.extent * tall).min((f.centre[1] - floor) / (1.0 - down));
                f.centre[1] -= (0.5 - down) * f.extent;
            }
        }
        let camera = omokage_person::preview::view_camera(omokage_generic_model::View::Front, &f);
        let shapes = MouthShape::ALL.map(|s| head.mesh.shape(s.name()));
        let materials: Vec<u16> = head
            .mesh
            .materials
            .iter()
            .map(|&m| {
                if head.eyes.is_some() && m == omokage_generic_model::Material::Eyes.index() {
                    1
                } else if m == BUST_MATERIAL {
                    1 + u16::from(head.eyes.is_some())
                } else {
                    0
                }
            })
            .collect();
        let (mut still, mut moving) = (Part::default(), Part::default());
        for ((t, &m), keep) in head
            .mesh
            .triangles
            .iter()
            .zip(&materials)
            .zip(still_triangles(head))
        {
            let part = if keep { &mut still } else { &mut moving };
            part.triangles.push(*t);
            part.materials.push(m);
        }
        Ok(FaceRenderer {
            head,
            renderer: Renderer::new(size.width, size.height)?,
            camera,
            view_yaw: 0.0,
            light: Light::studio(),
            background: background.fitted(size.width, size.height)?,
            shapes,
            blink: head.mesh.shape("blink"),
            positions: head.mesh.positions.clone(),
            // Turn about the neck, below the head's centre.
            pivot: [
                head_centre[0],
                lo + 0.2 * (head_centre[1] - lo),
                head_centre[2],
            ],
            centre: f.centre,
            extent: f.extent,
            size,
            smooth_outline: true,
            smooth_interior: true,
            posed: false,
            occlusion: (!head.ambient.closed.is_empty()).then(Vec::new),
            normals: Vec::new(),
            materials,
            still,
            moving,
            still_layer: None,
        })
    }

    /// Morphs the mesh: neutral + sum of weight x deltas over the mouth shapes and blink.
    pub fn morph(&mut self, w: &Weights) -> &[[f32; 3]] {
        self.positions.copy_from_slice(&self.head.mesh.positions);
        self.posed = false;
        let mouth = w.mouth();
        let pairs = self
            .shapes
            .iter()
            .zip(mouth)
            .chain(std::iter::once((&self.blink, w.blink)));
        for (shape, weight) in pairs {
            let (Some(shape), weight) = (shape, weight as f32) else {
                continue;
            };
            if weight <= 0.0 {
                continue;
            }
            for &(i, d) in &shape.deltas {
                if let Some(p) = self.positions.get_mut(i as usize) {
                    p[0] += weight * d[0];
                    p[1] += weight * d[1];
                    p[2] += weight * d[2];
                }
            }
        }
        &self.positions
    }

    /// The model matrix of a head pose (rotation about the neck).
    pub fn transform(&self, pose: &HeadPose) -> Mat4 {
        let p = self.pivot;
        let r = mul(
            rotate_y(pose.yaw_rad as f32),
            mul(
                rotate_x(pose.pitch_rad as f32),
                rotate_z(pose.roll_rad as f32),
            ),
        );
        mul(translate(p), mul(r, translate([-p[0], -p[1], -p[2]])))
    }

    /// Pixel position (x right, y down) of a model-space point under `pose`.
    pub fn project(&self, point: [f32; 3], pose: &HeadPose) -> [f32; 2] {
        let m = self.transform(pose);
        let q: [f32; 3] = std::array::from_fn(|r| {
            m[r][0] * point[0] + m[r][1] * point[1] + m[r][2] * point[2] + m[r][3]
        });
        let (w, h) = (self.size.width as f32, self.size.height as f32);
        let s = h / self.extent;
        // the camera's right: x turned by the view's yaw about the framing centre
        let (sy, cy) = self.view_yaw.sin_cos();
        let x = (q[0] - self.centre[0]) * cy - (q[2] - self.centre[2]) * sy;
        [x * s + w / 2.0, (self.centre[1] - q[1]) * s + h / 2.0]
    }

    /// Looks at the head from `yaw` radians round to the subject's left (0: straight in
    /// front; 0.6 or so: a three-quarter view), the same framing; the eyes keep holding
    /// the viewer.
    pub fn set_view_yaw(&mut self, yaw: f32) {
        self.view_yaw = yaw;
        let c = self.centre;
        let f = omokage_person::preview::Framing {
            centre: c,
            extent: self.extent,
        };
        let mut camera =
            omokage_person::preview::view_camera(omokage_generic_model::View::Front, &f);
        camera.eye = [c[0] + 10.0 * yaw.sin(), c[1], c[2] + 10.0 * yaw.cos()];
        self.camera = camera;
        self.still_layer = None;
    }

    /// Pixel positions of the lip vertices `[upper, lower, left, right]` of the last morph
    /// under `pose` (the pose of the last render: after a render the vertices are posed
    /// already, and `pose` is not applied twice).
    pub fn lip_pixels(&self, pose: &HeadPose) -> [[f32; 2]; 4] {
        let l = self.head.lips;
        let pose = if self.posed {
            HeadPose::default()
        } else {
            *pose
        };
        [l.upper, l.lower, l.left, l.right].map(|v| self.project(self.positions[v as usize], &pose))
    }

    /// Renders one frame, the eyes on the camera; returns the RGBA image.
    pub fn render(&mut self, w: &Weights, pose: &HeadPose) -> Result<&[u8], TalkError> {
        self.render_with_gaze(w, pose, &Gaze::default())
    }

    /// Renders one frame with the eyes looking `gaze` away from the camera (a display
    /// plan's [`Frame::gaze`](omokage_display_plan::Frame)); returns the RGBA image.
    pub fn render_with_gaze(
        &mut self,
        w: &Weights,
        pose: &HeadPose,
        gaze: &Gaze,
    ) -> Result<&[u8], TalkError> {
        self.morph(w);
        // The eyes hold the camera (turned against the head's turn), plus the saccade.
        let gaze = gaze_rotation(
            (gaze.yaw_rad - pose.yaw_rad) as f32 + self.view_yaw,
            (gaze.pitch_rad - pose.pitch_rad) as f32,
        );
        if let Some(eyes) = &self.head.eyes {
            eyes.pose(&gaze, &mut self.positions);
        }
        let transform = self.transform(pose);
        // The head turns on the neck (each vertex by its weight), the bust stays still.
        let bust = &self.head.bust;
        for (p, &w) in self.positions.iter_mut().zip(&bust.pose_weights) {
            if w > 0.0 {
                let q: [f32; 3] = std::array::from_fn(|r| {
                    transform[r][0] * p[0]
                        + transform[r][1] * p[1]
                        + transform[r][2] * p[2]
                        + transform[r][3]
                });
                *p = std::array::from_fn(|k| p[k] + w * (q[k] - p[k]));
            }
        }
        for &(b, h) in &bust.seam {
            self.positions[b as usize] = self.positions[h as usize];
        }
        self.posed = true;
        if let Some(occ) = &mut self.occlusion {
            let l = self.head.lips;
            let (a, b) = (
                self.positions[l.upper as usize],
                self.positions[l.lower as usize],
            );
            let gap =
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
            self.head.ambient.blend(gap, occ);
        }
        shading_normals(
            &self.positions,
            &self.head.mesh.triangles,
            &self.head.teeth,
            &mut self.normals,
        );
        let mut textures = vec![&self.head.texture];
        if let Some(eyes) = &self.head.eyes {
            eyes.normals(&gaze, &mut self.normals);
            textures.push(&eyes.texture);
        }
        // One smooth surface across the seam: both copies get the sum of their normals.
        for &(b, h) in &bust.seam {
            let (nb, nh) = (self.normals[b as usize], self.normals[h as usize]);
            let s = [nb[0] + nh[0], nb[1] + nh[1], nb[2] + nh[2]];
            let l = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt().max(1e-9);
            let n = [s[0] / l, s[1] / l, s[2] / l];
            self.normals[b as usize] = n;
            self.normals[h as usize] = n;
        }
        textures.push(&bust.texture);
        let mesh = Mesh {
            positions: &self.positions,
            normals: Some(&self.normals),
            uvs: &self.head.mesh.uvs,
            triangles: &self.head.mesh.triangles,
            material: Some(&self.materials),
            occlusion: self.occlusion.as_deref(),
            specular: Some(&self.head.specular),
        };
        // The still triangles once into a kept layer, then per frame the moving ones over it.
        let draw = |renderer: &mut Renderer, part: &Part| {
            let mesh = Mesh {
                triangles: &part.triangles,
                material: Some(&part.materials),
                ..mesh
            };
            renderer.draw_with(
                &mesh,
                &textures,
                &self.camera,
                &self.light,
                // the vertices are posed above
                omokage_render::transform::identity(),
                &omokage_render::DrawOptions::default(),
            )
        };
        match &self.still_layer {
            Some(layer) => self.renderer.restore(layer)?,
            None => {
                self.renderer.clear(&self.background);
                draw(&mut self.renderer, &self.still)?;
                self.still_layer = Some(self.renderer.layer());
            }
        }
        draw(&mut self.renderer, &self.moving)?;
        if self.smooth_interior {
            self.renderer.smooth_interior_edges(&mesh);
        }
        if self.smooth_outline {
            self.renderer.smooth_outline(&mesh, &self.background);
        }
        Ok(self.renderer.image())
    }

    /// The lights (default [`Light::studio`]).
    pub fn set_light(&mut self, light: Light) {
        self.light = light;
        self.still_layer = None;
    }

    /// Whether the head is shaded with its ambient occlusion (the default).
    pub fn set_occlusion(&mut self, on: bool) {
        self.occlusion = (on && !self.head.ambient.closed.is_empty()).then(Vec::new);
        self.still_layer = None;
    }

    /// Whether the head's outline is anti-aliased (the default; see
    /// [`omokage_render::Renderer::smooth_outline`]).
    pub fn set_smooth_outline(&mut self, on: bool) {
        self.smooth_outline = on;
    }

    /// Whether the edges inside the head (eyelids, lips, a turned nose) are anti-aliased
    /// (the default; see [`omokage_render::Renderer::smooth_interior_edges`]).
    pub fn set_smooth_interior(&mut self, on: bool) {
        self.smooth_interior = on;
    }

    /// The last frame's depth buffer, one value per pixel (`+inf` where the background
    /// shows; see [`omokage_render::Renderer::depth`]).
    pub fn depth(&self) -> &[f32] {
        self.renderer.depth()
    }
}

/// Per triangle of `head`'s mesh, whether every frame draws it the same: none of its
/// vertices moves (no pose weight, no mouth shape or blink, not an eye, not on the bust's
/// seam) or changes its occlusion with the mouth's opening, and no vertex of a triangle
/// next to it moves either (its normals stay the same). A [`FaceRenderer`] draws these once.
pub fn still_triangles(head: &Head) -> Vec<bool> {
    let mesh = &head.mesh;
    let n = mesh.positions.len();
    let mut moves = vec![false; n];
    let mut mark = |v: u32| {
        if let Some(m) = moves.get_mut(v as usize) {
            *m = true;
        }
    };
    for (v, &w) in head.bust.pose_weights.iter().enumerate() {
        if w != 0.0 {
            mark(v as u32);
        }
    }
    for shape in &mesh.shapes {
        for &(v, _) in &shape.deltas {
            mark(v);
        }
    }
    for &(b, h) in &head.bust.seam {
        mark(b);
        mark(h);
    }
    if let Some(eyes) = &head.eyes {
        for ball in &eyes.balls {
            for k in 0..ball.rest.len() as u32 {
                mark(ball.first_vertex + k);
            }
        }
    }
    let ambient = &head.ambient;
    for (v, (c, o)) in ambient.closed.iter().zip(&ambient.open).enumerate() {
        if c != o {
            mark(v as u32);
        }
    }
    // A vertex's normal is the sum over its triangles: it stays when none of them moves.
    let mut reshaded = moves.clone();
    for t in &mesh.triangles {
        if t.iter()
            .any(|&v| moves.get(v as usize).copied().unwrap_or(true))
        {
            for &v in t {
                if let Some(r) = reshaded.get_mut(v as usize) {
                    *r = true;
                }
            }
        }
    }
    mesh.triangles
        .iter()
        .zip(&mesh.materials)
        .map(|(t, &m)| {
            m != omokage_generic_model::Material::Eyes.index()
                && t.iter()
                    .all(|&v| !reshaded.get(v as usize).copied().unwrap_or(true))
        })
        .collect()
}

/// Which audio codec an MP4 gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AudioChoice {
    #[default]
    Aac,
    Opus,
}

/// Where the frames go.
#[derive(Debug, Clone, PartialEq)]
pub enum VideoOutput {
    /// H.264 + audio.
    Mp4 { path: PathBuf, audio: AudioChoice },
    /// An animated GIF (no sound).
    Gif(PathBuf),
    /// An animated PNG (no sound), alpha kept: with a transparent background the head can
    /// be laid over other footage.
    Apng(PathBuf),
    /// A folder of `frame_NNNNNN.png`.
    Frames(PathBuf),
}

/// Settings of a talking-head video.
#[derive(Debug, Clone)]
pub struct VideoOptions {
    /// Width and height, pixels.
    pub size: FrameSize,
    /// Frames per second.
    pub fps: u32,
    /// A colour, or an image stretched to the frame.
    pub background: Background,
    /// The display plan's settings (lead, blinks, head motion).
    pub plan: PlanConfig,
    /// The camera's turn round the head, radians (0: from the front; positive: from the
    /// subject's left; [`FaceRenderer::set_view_yaw`]).
    pub view_yaw: f32,
}

impl Default for VideoOptions {
    fn default() -> Self {
        VideoOptions {
            size: FrameSize::square(640),
            fps: 25,
            background: Background::Color(DEFAULT_BACKGROUND),
            plan: PlanConfig {
                anticipation_s: DEFAULT_LEAD_MS / 1000.0,
                ..PlanConfig::default()
            },
            view_yaw: 0.0,
        }
    }
}

/// Most threads [`render_video`] renders frames on (besides the one that encodes them).
pub const RENDER_THREADS: usize = 4;

/// What [`render_video`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VideoStats {
    pub frames: usize,
    /// Seconds spent rendering, summed over the render threads.
    pub render_s: f64,
    /// Seconds spent encoding and writing (calling thread), including finishing the file.
    pub encode_s: f64,
    pub duration_s: f64,
}

enum Writer {
    Mp4(Box<Mp4Writer>),
    Gif(Box<GifWriter>),
    Apng(Box<ApngWriter>),
    Frames(PngSequenceWriter),
}

impl Writer {
    /// The whole soundtrack (an MP4 encodes it on its own thread from here on; the other
    /// formats have no sound).
    fn sound(&mut self, samples: &[f32]) -> Result<(), VideoError> {
        if let Writer::Mp4(w) = self {
            w.push_audio(samples)?;
            w.encode_audio_ahead();
        }
        Ok(())
    }

    /// Whether frames reach it as I420 planes (converted on the threads that render them)
    /// rather than RGBA.
    fn takes_i420(&self) -> bool {
        matches!(self, Writer::Mp4(_))
    }

    /// The next frame: I420 planes when [`Writer::takes_i420`], else RGBA.
    fn push(&mut self, frame: &[u8]) -> Result<(), VideoError> {
        match self {
            Writer::Mp4(w) => w.push_i420(frame),
            Writer::Gif(w) => w.push_frame(frame),
            Writer::Apng(w) => w.push_frame(frame),
            Writer::Frames(w) => w.push_frame(frame),
        }
    }

    fn finish(self) -> Result<(), VideoError> {
        match self {
            Writer::Mp4(w) => w.finish().map(|_| ()),
            Writer::Gif(w) => w.finish().map(|_| ()),
            Writer::Apng(w) => w.finish().map(|_| ()),
            Writer::Frames(w) => w.finish().map(|_| ()),
        }
    }
}

/// The sound a video is rendered with.
#[derive(Debug)]
pub enum Soundtrack<'a> {
    /// Samples at hand: mono, in [-1, 1], at the speech plan's sample rate.
    Ready(&'a [f32]),
    /// Samples still being synthesized (from the speech plan's phoneme times, so the frames
    /// need not wait for them): the whole soundtrack arrives on this channel while the
    /// frames are rendered. A sender dropped without sending ends the render with
    /// [`TalkError::NoSound`]. The video lasts the plan's [`SpeechPlan::duration_s`].
    Coming(mpsc::Receiver<Vec<f32>>),
}

/// Renders `speech` as a talking head into `output`. `progress(done, total)` is called after
/// every frame.
pub fn render_video(
    speech: &Speech,
    head: &Head,
    options: &VideoOptions,
    output: &VideoOutput,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<VideoStats, TalkError> {
    let sound = Soundtrack::Ready(&speech.samples);
    render_plan(&speech.plan, sound, head, options, output, progress)
}

/// Renders a speech plan's talking head into `output`, with `sound` as its audio (an MP4
/// encodes that on a thread of its own, alongside the frames). `progress(done, total)` is
/// called after every frame.
pub fn render_plan(
    speech: &SpeechPlan,
    sound: Soundtrack,
    head: &Head,
    options: &VideoOptions,
    output: &VideoOutput,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<VideoStats, TalkError> {
    let (size, fps) = (options.size, options.fps);
    validate(size, fps)?;
    let plan = display_plan(speech, &options.plan)?;
    let duration_s = match &sound {
        Soundtrack::Ready(samples) => samples.len() as f64 / speech.sample_rate_hz.max(1) as f64,
        Soundtrack::Coming(_) => speech.duration_s(),
    };
    let n = frame_count(duration_s.max(plan.duration_s()), fps);
    let mut writer = match output {
        VideoOutput::Mp4 { path, audio } => {
            if speech.sample_rate_hz != 48_000 {
                return Err(TalkError::SampleRate(speech.sample_rate_hz));
            }
            let a = match audio {
                AudioChoice::Aac => AudioConfig::aac_48k(),
                AudioChoice::Opus => AudioConfig::opus_48k(),
            };
            let config = VideoConfig::new(size.width, size.height, fps);
            Writer::Mp4(Box::new(Mp4Writer::create(path, config, Some(a))?))
        }
        VideoOutput::Gif(path) => Writer::Gif(Box::new(GifWriter::create(
            path,
            size.width,
            size.height,
            fps,
        )?)),
        VideoOutput::Apng(path) => Writer::Apng(Box::new(ApngWriter::create(
            path,
            size.width,
            size.height,
            fps,
            u32::try_from(n).map_err(|_| VideoError::TooManyFrames(u32::MAX))?,
        )?)),
        VideoOutput::Frames(dir) => {
            Writer::Frames(PngSequenceWriter::create(dir, size.width, size.height)?)
        }
    };
    // Frames are rendered on up to RENDER_THREADS threads (frame k on thread k mod R), each
    // with its own renderer, and encoded in order on this one.
    let threads = std::thread::available_parallelism()
        .map_or(1, |p| p.get())
        .clamp(1, RENDER_THREADS)
        .min(n.max(1));
    let mut faces = Vec::with_capacity(threads);
    for _ in 0..threads {
        let mut face = FaceRenderer::new(head, size, options.background.clone())?;
        face.set_view_yaw(options.view_yaw);
        faces.push(face);
    }
    let mut coming = match sound {
        Soundtrack::Ready(samples) => {
            writer.sound(samples)?;
            None
        }
        Soundtrack::Coming(rx) => Some(rx),
    };
    let i420 = writer.takes_i420();
    let mut encode_s = 0.0;
    let render_s = std::thread::scope(|scope| -> Result<f64, TalkError> {
        let plan = &plan;
        let mut frames_in = Vec::with_capacity(threads);
        let mut recycle = Vec::with_capacity(threads);
        let mut workers = Vec::with_capacity(threads);
        for (r, mut face) in faces.into_iter().enumerate() {
            let (frame_tx, frame_rx) = mpsc::sync_channel::<Vec<u8>>(2);
            let (back_tx, back_rx) = mpsc::channel::<Vec<u8>>();
            frames_in.push(frame_rx);
            recycle.push(back_tx);
            workers.push(scope.spawn(move || -> Result<f64, TalkError> {
                let mut spent = 0.0;
                for k in (r..n).step_by(threads) {
                    let started = Instant::now();
                    let frame = plan.frame(k as f64 / fps as f64);
                    let img = face.render_with_gaze(&frame.weights, &frame.head, &frame.gaze)?;
                    let mut buf = back_rx.try_recv().unwrap_or_default();
                    if i420 {
                        // (the sizes are even: `validate` above)
                        let (w, h) = (size.width as usize, size.height as usize);
                        buf.resize(w * h * 3 / 2, 0);
                        let (y, chroma) = buf.split_at_mut(w * h);
                        let (u, v) = chroma.split_at_mut(w * h / 4);
                        omokage_video::rgba_to_i420(img, w, h, y, u, v);
                    } else {
                        buf.clear();
                        buf.extend_from_slice(img);
                    }
                    spent += started.elapsed().as_secs_f64();
                    if frame_tx.send(buf).is_err() {
                        break;
                    }
                }
                Ok(spent)
            }));
        }
        let mut done = 0;
        let mut failed: Option<TalkError> = None;
        while done < n {
            let Ok(buf) = frames_in[done % threads].recv() else {
                break; // that thread stopped: its error is below
            };
            let started = Instant::now();
            if let Err(e) = writer.push(&buf) {
                failed = Some(e.into());
                break;
            }
            // the soundtrack, once it is synthesized
            match coming.as_ref().map(|rx| rx.try_recv()) {
                Some(Ok(samples)) => {
                    coming = None;
                    if let Err(e) = writer.sound(&samples) {
                        failed = Some(e.into());
                        break;
                    }
                }
                Some(Err(mpsc::TryRecvError::Disconnected)) => {
                    failed = Some(TalkError::NoSound);
                    break;
                }
                Some(Err(mpsc::TryRecvError::Empty)) | None => {}
            }
            encode_s += started.elapsed().as_secs_f64();
            let _ = recycle[done % threads].send(buf);
            done += 1;
            progress(done, n);
        }
        drop(frames_in);
        let mut spent = 0.0;
        for w in workers {
            spent += w.join().map_err(|_| TalkError::Thread)??;
        }
        if let Some(e) = failed {
            return Err(e);
        }
        if done != n {
            return Err(TalkError::Thread);
        }
        Ok(spent)
    })?;
    let started = Instant::now();
    if let Some(rx) = coming {
        let samples = rx.recv().map_err(|_| TalkError::NoSound)?;
        writer.sound(&samples)?;
    }
    writer.finish()?;
    encode_s += started.elapsed().as_secs_f64();
    Ok(VideoStats {
        frames: n,
        render_s,
        encode_s,
        duration_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Mean sRGB luminance of the pixels strictly between the lips' midpoints, on the
    /// columns of the middle third of the mouth's width, and the brightest of them.
    fn mouth_inside(face: &FaceRenderer, img: &[u8], pose: &HeadPose) -> (f64, f64) {
        let [up, lo, l, r] = face.lip_pixels(pose);
        let w = face.size.width as usize;
        let (x0, x1) = (l[0].min(r[0]), l[0].max(r[0]));
        let third = (x1 - x0) / 3.0;
        let (mut sum, mut n, mut max) = (0.0, 0usize, 0.0f64);
        for y in (up[1].ceil() as usize + 1)..(lo[1].floor() as usize).saturating_sub(1) {
            for x in ((x0 + third) as usize)..((x1 - third) as usize) {
                let p = &img[(y * w + x) * 4..];
                let lum = 0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64;
                sum += lum;
                max = max.max(lum);
                n += 1;
            }
        }
        assert!(n > 50, "only {n} pixels between the lips");
        (sum / n as f64, max)
    }

    #[test]
    fn the_open_mouth_is_dark_inside_with_bright_teeth_and_the_skin_barely_changes() {
        let head = Head::generic().unwrap();
        let started = Instant::now();
        let baked = AmbientOcclusion::bake(&head.mesh, head.lips, &head.teeth).unwrap();
        eprintln!(
            "occlusion bake (both states): {:.0} ms",
            started.elapsed().as_secs_f64() * 1e3
        );
        assert_eq!(baked.closed.len(), head.mesh.positions.len());
        assert!(baked.gap[1] > baked.gap[0] + 0.005, "gaps {:?}", baked.gap);
        let size = FrameSize::square(320);
        let mut face = FaceRenderer::new(&head, size, Background::Color([0, 0, 0, 255])).unwrap();
        let pose = HeadPose::default();
        let open = Weights {
            a: 1.0,
            ..Weights::default()
        };
        let with = face.render(&open, &pose).unwrap().to_vec();
        let (dark, teeth) = mouth_inside(&face, &with, &pose);
        face.set_occlusion(false);
        let without = face.render(&open, &pose).unwrap().to_vec();
        let (flat, _) = mouth_inside(&face, &without, &pose);
        eprintln!(
            "inside the open mouth: mean luminance {dark:.0} with occlusion, {flat:.0} without; brightest {teeth:.0}"
        );
        // The cavity at least a third darker, and the teeth still near white.
        assert!(
            dark < 0.67 * flat,
            "cavity {dark:.0} vs {flat:.0} without occlusion"
        );
        assert!(teeth > 170.0, "teeth at most {teeth:.0}");
        // The face outside the mouth: the forehead and the cheeks lose little.
        let forehead = |img: &[u8]| {
            let p = face.project(head.mesh.positions[head.lips.upper as usize], &pose);
            let (x, y) = (p[0] as usize, (p[1] - 0.45 * size.height as f32) as usize);
            let q = &img[(y * size.width as usize + x) * 4..];
            q[1] as f64
        };
        let (a, b) = (forehead(&with), forehead(&without));
        assert!(a > 0.9 * b, "forehead {a} with occlusion vs {b}");
    }

    /// Pixels of the eyes' texture within 1.5 iris radii of each eyeball's front pole:
    /// (sclera-white, iris or pupil) counts; and for the left eye the pupil's bounding box
    /// (width, height) and the iris's width on the pupil's row, pixels, with the iris
    /// diameter expected there.
    fn eye_pixels(face: &FaceRenderer, img: &[u8], pose: &HeadPose) -> (usize, usize, [f32; 5]) {
        let eyes = face.head.eyes.as_ref().unwrap();
        let w = face.size.width as usize;
        let (mut white, mut dark) = (0, 0);
        let mut out = [0.0; 5];
        for b in &eyes.balls {
            let front = [b.centre[0], b.centre[1], b.centre[2] + b.radius];
            let c = face.project(front, pose);
            let iris_r = b.radius * (crate::eyes::IRIS_DEG as f32).to_radians().sin();
            let edge = face.project([front[0] + iris_r, front[1], front[2]], pose);
            let r_px = (edge[0] - c[0]).abs();
            let r = 1.5 * r_px;
            let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
            let px = |x: usize, y: usize| {
                let p = &img[(y * w + x) * 4..];
                (p[0] as i32, p[1] as i32, p[2] as i32)
            };
            let is_iris = |(pr, pg, pb): (i32, i32, i32)| pr < 140 && pr > pb && pr + pg + pb < 300;
            for y in (c[1] - r) as usize..(c[1] + r) as usize {
                for x in (c[0] - r) as usize..(c[0] + r) as usize {
                    let (pr, pg, pb) = px(x, y);
                    if pr > 200 && pg > 195 && pr - pb < 30 {
                        white += 1;
                    } else if is_iris((pr, pg, pb)) || pr + pg + pb < 80 {
                        dark += 1;
                    }
                    if pr + pg + pb < 45 {
                        lo = [lo[0].min(x as f32), lo[1].min(y as f32)];
                        hi = [hi[0].max(x as f32), hi[1].max(y as f32)];
                    }
                }
            }
            if b.centre[0] > 0.0 && lo[0].is_finite() {
                // the iris's run along the pupil's middle row
                let y = ((lo[1] + hi[1]) / 2.0) as usize;
                let x0 = ((lo[0] + hi[0]) / 2.0) as usize;
                let dark_at = |x: usize| {
                    let p = px(x, y);
                    is_iris(p) || p.0 + p.1 + p.2 < 80
                };
                let (mut a, mut z) = (x0, x0);
                while a > 0 && dark_at(a - 1) {
                    a -= 1;
                }
                while z + 1 < w && dark_at(z + 1) {
                    z += 1;
                }
                out = [
                    hi[0] - lo[0] + 1.0,
                    hi[1] - lo[1] + 1.0,
                    (z - a + 1) as f32,
                    2.0 * r_px,
                    (lo[0] + hi[0]) / 2.0,
                ];
            }
        }
        (white, dark, out)
    }

    #[test]
    fn the_irises_are_round_and_a_blink_hides_the_eyeballs() {
        let head = Head::generic().unwrap();
        let size = FrameSize::square(640);
        let mut face = FaceRenderer::new(&head, size, Background::Color([0, 0, 0, 255])).unwrap();
        let pose = HeadPose::default();
        let open = face.render(&Weights::default(), &pose).unwrap().to_vec();
        let (white, dark, [pw, ph, iw, expected, centre]) = eye_pixels(&face, &open, &pose);
        eprintln!(
            "eyes open: {white} sclera and {dark} iris pixels; left pupil {pw} x {ph} px, \
             iris {iw} px wide (a circle of the eyeball's iris: {expected:.1} px)"
        );
        assert!(
            white > 100 && dark > 200,
            "open eyes: {white} white, {dark} dark pixels"
        );
        assert!(
            (0.8..1.25).contains(&(pw / ph)),
            "pupil {pw} x {ph} px is not round"
        );
        assert!(
            (iw - expected).abs() <= 3.0,
            "iris {iw} px wide, {expected:.1} expected"
        );
        let shut = Weights {
            blink: 1.0,
            ..Weights::default()
        };
        let closed = face.render(&shut, &pose).unwrap().to_vec();
        let (white, dark, _) = eye_pixels(&face, &closed, &pose);
        eprintln!("eyes shut: {white} sclera and {dark} iris pixels");
        assert!(
            white + dark < 10,
            "the eyeballs show through the closed lids: {white} + {dark}"
        );
        // A saccade of 6 degrees to the subject's left moves the pupil by r sin 6 (image
        // right); with the head turned 4 degrees the pupil stays in front of the eyeball's
        // centre (the eye turned back to hold the camera).
        let side = Gaze {
            yaw_rad: 6f64.to_radians(),
            pitch_rad: 0.0,
        };
        let img = face
            .render_with_gaze(&Weights::default(), &pose, &side)
            .unwrap()
            .to_vec();
        let moved = eye_pixels(&face, &img, &pose).2[4] - centre;
        let b = &head.eyes.as_ref().unwrap().balls[0];
        let px_per_unit = size.height as f32 / face.extent;
        let want = b.radius * 6f32.to_radians().sin() * px_per_unit;
        eprintln!("pupil moved {moved:.1} px for a 6 degree saccade ({want:.1} expected)");
        assert!(
            (moved - want).abs() < 1.5,
            "pupil moved {moved} px, {want} expected"
        );
        let turned = HeadPose {
            yaw_rad: 4f64.to_radians(),
            ..HeadPose::default()
        };
        let img = face.render(&Weights::default(), &turned).unwrap().to_vec();
        let pupil = eye_pixels(&face, &img, &turned).2[4];
        let ahead = face.project(b.centre, &turned)[0];
        eprintln!(
            "head turned 4 degrees: pupil at {pupil:.1} px, the eyeball's centre at {ahead:.1} px"
        );
        assert!(
            (pupil - ahead).abs() < 1.5,
            "the eyes do not hold the camera: pupil {pupil}, eyeball centre {ahead}"
        );
    }

    #[test]
    fn two_renderers_draw_the_same_frame_to_the_byte() {
        // Each renderer builds its own edge list (from a hash map with its own seed); the
        // anti-aliasing must not depend on that order.
        let head = Head::generic_framed(Framing::Bust).unwrap();
        let pose = HeadPose {
            yaw_rad: 0.3,
            pitch_rad: 0.05,
            roll_rad: 0.02,
        };
        let w = Weights {
            rest: 0.4,
            a: 0.6,
            ..Default::default()
        };
        let frames: Vec<Vec<u8>> = (0..3)
            .map(|_| {
                let mut face =
                    FaceRenderer::new(&head, FrameSize::square(320), Background::Color([0; 4]))
                        .unwrap();
                face.render(&w, &pose).unwrap().to_vec()
            })
            .collect();
        assert!(frames[1] == frames[0] && frames[2] == frames[0]);
    }

    #[test]
    fn a_soundtrack_that_comes_later_gives_the_same_mp4_and_one_that_never_comes_none() {
        let dir = std::env::temp_dir().join(format!("omokage-soundtrack-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let phone = |symbol: &str, start_s: f64, end_s: f64| crate::engine::TimedPhoneme {
            symbol: symbol.into(),
            start_s,
            end_s,
            mora: None,
        };
        let phonemes = vec![
            phone("sil", 0.0, 0.1),
            phone("m", 0.1, 0.18),
            phone("a", 0.18, 0.4),
            phone("sil", 0.4, 0.5),
        ];
        let plan = SpeechPlan::from_phonemes(phonemes, 48_000);
        // half a second of a tone, the phonemes' length
        let samples: Vec<f32> = (0..24_000).map(|i| 0.3 * (i as f32 * 0.05).sin()).collect();
        let head = Head::generic_framed(Framing::Head).unwrap();
        let options = VideoOptions {
            size: FrameSize::square(96),
            ..VideoOptions::default()
        };
        let render = |name: &str, sound: Soundtrack| {
            let path = dir.join(name);
            let output = VideoOutput::Mp4 {
                path: path.clone(),
                audio: AudioChoice::Aac,
            };
            render_plan(&plan, sound, &head, &options, &output, &mut |_, _| {}).map(|stats| {
                assert_eq!(stats.frames, 13);
                std::fs::read(&path).unwrap()
            })
        };
        let ready = render("ready.mp4", Soundtrack::Ready(&samples)).unwrap();
        let (tx, rx) = mpsc::channel();
        let later = std::thread::scope(|scope| {
            scope.spawn(|| {
                std::thread::sleep(std::time::Duration::from_millis(50));
                tx.send(samples.clone()).unwrap();
            });
            render("later.mp4", Soundtrack::Coming(rx)).unwrap()
        });
        assert!(later == ready, "the files differ");
        let (tx, rx) = mpsc::channel::<Vec<f32>>();
        drop(tx);
        let none = render("none.mp4", Soundtrack::Coming(rx));
        assert!(matches!(none, Err(TalkError::NoSound)), "{none:?}");
        let mut left: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(left, ["later.mp4", "ready.mp4"], "nothing half-written");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_kept_still_layer_gives_the_frames_one_draw_of_everything_gives() {
        // A renderer keeps the bust's still triangles from its first frame; frames after it
        // (mouth, blink, gaze, head turn all changing, a camera turn in between) must be
        // the ones a renderer drawing every triangle in one call makes.
        let head = Head::generic_framed(Framing::Bust).unwrap();
        let still = still_triangles(&head);
        let bust_triangles = head
            .mesh
            .materials
            .iter()
            .filter(|&&m| m == BUST_MATERIAL)
            .count();
        let kept = still.iter().filter(|&&k| k).count();
        assert!(
            kept * 10 > bust_triangles * 7,
            "only {kept} of the bust's {bust_triangles} triangles are kept still"
        );
        let size = FrameSize::square(320);
        let background = Background::Color([30, 40, 50, 255]);
        let mut kept_face = FaceRenderer::new(&head, size, background.clone()).unwrap();
        let mut whole = FaceRenderer::new(&head, size, background).unwrap();
        whole.still = Part::default();
        whole.moving = Part {
            triangles: head.mesh.triangles.clone(),
            materials: whole.materials.clone(),
        };
        let frames = [
            (Weights::default(), 0.0, 0.0, 0.0),
            (
                Weights {
                    a: 1.0,
                    ..Default::default()
                },
                0.25,
                0.05,
                0.1,
            ),
            (
                Weights {
                    i: 0.7,
                    blink: 1.0,
                    ..Default::default()
                },
                -0.2,
                -0.04,
                -0.1,
            ),
            (
                Weights {
                    m: 1.0,
                    ..Default::default()
                },
                0.1,
                0.08,
                0.0,
            ),
        ];
        for (k, (w, yaw, pitch, gaze)) in frames.iter().enumerate() {
            if k == 3 {
                kept_face.set_view_yaw(0.5);
                whole.set_view_yaw(0.5);
            }
            let pose = HeadPose {
                yaw_rad: *yaw,
                pitch_rad: *pitch,
                roll_rad: 0.3 * yaw,
            };
            let gaze = Gaze {
                yaw_rad: *gaze,
                pitch_rad: 0.5 * gaze,
            };
            let a = kept_face
                .render_with_gaze(w, &pose, &gaze)
                .unwrap()
                .to_vec();
            let b = whole.render_with_gaze(w, &pose, &gaze).unwrap();
            let differ = a
                .chunks_exact(4)
                .zip(b.chunks_exact(4))
                .filter(|(p, q)| p != q)
                .count();
            // pixels where two surfaces have the same depth may take the other one
            assert!(differ <= 3, "frame {k}: {differ} pixels differ");
        }
    }

    #[test]
    fn a_kept_bake_is_read_back_whole_and_a_damaged_one_is_baked_again() {
        let dir = std::env::temp_dir().join(format!("omokage-occlusion-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut first = Head::generic_unbaked(Framing::Bust).unwrap();
        assert!(
            !first.bake_occlusion_in(&dir).unwrap(),
            "nothing was kept yet"
        );
        let files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        assert_eq!(files.len(), 1, "{files:?}");
        let mut second = Head::generic_unbaked(Framing::Bust).unwrap();
        assert!(
            second.bake_occlusion_in(&dir).unwrap(),
            "the kept bake was not read"
        );
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&second.ambient.closed), bits(&first.ambient.closed));
        assert_eq!(bits(&second.ambient.open), bits(&first.ambient.open));
        assert_eq!(second.ambient.gap, first.ambient.gap);
        // a head with its lips elsewhere gets a file of its own
        let mut other = Head::generic_unbaked(Framing::Bust).unwrap();
        if let Some(p) = other.mesh.positions.get_mut(first.lips.lower as usize) {
            p[1] -= 0.001;
        }
        assert!(!other.bake_occlusion_in(&dir).unwrap());
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 2);
        // a cut short file, or one with a value out of range, is baked past and rewritten
        let bytes = std::fs::read(&files[0]).unwrap();
        std::fs::write(&files[0], &bytes[..bytes.len() - 4]).unwrap();
        let mut cut = Head::generic_unbaked(Framing::Bust).unwrap();
        assert!(!cut.bake_occlusion_in(&dir).unwrap());
        assert_eq!(bits(&cut.ambient.closed), bits(&first.ambient.closed));
        assert_eq!(std::fs::read(&files[0]).unwrap(), bytes, "not rewritten");
        let mut wrong = bytes.clone();
        let at = wrong.len() - 4;
        wrong[at..].copy_from_slice(&1.5f32.to_le_bytes());
        std::fs::write(&files[0], &wrong).unwrap();
        let mut bad = Head::generic_unbaked(Framing::Bust).unwrap();
        assert!(!bad.bake_occlusion_in(&dir).unwrap());
        // a folder that cannot be made is no error either
        let blocked = dir.join("file");
        std::fs::write(&blocked, b"x").unwrap();
        let mut no_cache = Head::generic_unbaked(Framing::Bust).unwrap();
        assert!(!no_cache.bake_occlusion_in(&blocked.join("sub")).unwrap());
        assert!(no_cache.is_baked());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn lip_pixels_follow_the_turned_head_with_a_bust_too() {
        // With a bust the render poses the head's vertices itself; the lips' pixels must
        // still be the neutral lips under the pose once (not twice).
        for framing in [Framing::Head, Framing::Bust] {
            let head = Head::generic_framed(framing).unwrap();
            let mut face =
                FaceRenderer::new(&head, FrameSize::square(320), Background::Color([0; 4]))
                    .unwrap();
            let pose = HeadPose {
                yaw_rad: 0.2,
                pitch_rad: 0.1,
                roll_rad: 0.05,
            };
            face.render(&Weights::default(), &pose).unwrap();
            let got = face.lip_pixels(&pose);
            let l = head.lips;
            for (g, v) in got.iter().zip([l.upper, l.lower, l.left, l.right]) {
                let want = face.project(head.mesh.positions[v as usize], &pose);
                let off = ((g[0] - want[0]).powi(2) + (g[1] - want[1]).powi(2)).sqrt();
                assert!(off < 0.05, "{framing:?}: lip vertex {v} {off:.2} px off");
            }
        }
    }

    #[test]
    fn the_bust_is_welded_to_the_neck_and_stays_closed_as_the_head_turns() {
        let head = Head::generic_framed(Framing::Bust).unwrap();
        let bust = &head.bust;
        let size = FrameSize::square(480);
        let green = [0u8, 255, 0, 255];
        let mut face = FaceRenderer::new(&head, size, Background::Color(green)).unwrap();
        let w = size.width as usize;
        for (yaw, pitch) in [(0.0f64, 0.0f64), (3.0, 2.0), (-3.0, -2.0)] {
            let pose = HeadPose {
                yaw_rad: yaw.to_radians(),
                pitch_rad: pitch.to_radians(),
                roll_rad: 0.01,
            };
            let img = face.render(&Weights::default(), &pose).unwrap().to_vec();
            // The neck's seam as drawn: the bust's copies of the seam vertices, projected
            // (the bust does not turn: identity).
            let seam_px: Vec<[f32; 2]> = bust
                .seam
                .iter()
                .map(|&(b, _)| face.project(face.positions[b as usize], &HeadPose::default()))
                .collect();
            // the middle 80 % of the neck's width (its sides are its outline), from the
            // seam's lowest point (front and back; at the sides the cut runs up the neck)
            let fold = |k: usize, max: bool| {
                seam_px.iter().map(|p| p[k]).fold(
                    if max {
                        f32::NEG_INFINITY
                    } else {
                        f32::INFINITY
                    },
                    |a, b| if max { a.max(b) } else { a.min(b) },
                )
            };
            let (lo, hi) = (fold(0, false), fold(0, true));
            let (x0, x1) = (
                (lo + 0.1 * (hi - lo)) as usize,
                (hi - 0.1 * (hi - lo)) as usize,
            );
            let y0 = fold(1, true) as usize - 4;
            let y1 = y0 + 14;
            let mut holes = 0;
            for y in y0..y1.min(size.height as usize) {
                for x in x0..x1 {
                    if img[(y * w + x) * 4..(y * w + x) * 4 + 3] == green[..3] {
                        holes += 1;
                    }
                }
            }
            assert_eq!(
                holes, 0,
                "background shows through at the neck (yaw {yaw}, pitch {pitch})"
            );
            // The head is all in the frame and the shoulders reach both sides.
            let row = |y: usize| (0..w).filter(|&x| img[(y * w + x) * 4 + 1] != 255).count();
            assert_eq!(row(2), 0, "the head touches the top");
            assert!(
                row(size.height as usize - 2) > w * 9 / 10,
                "the shoulders do not fill the bottom"
            );
        }
    }

    #[test]
    fn a_turned_camera_sees_the_nose_move_across_and_keeps_it_drawn() {
        let head = Head::generic().unwrap();
        let model = GenericModel::load().unwrap();
        let nose = model.positions[model.feature_point("nose_tip").unwrap().vertex as usize];
        let size = FrameSize::square(320);
        let mut face = FaceRenderer::new(&head, size, Background::Color([0, 255, 0, 255])).unwrap();
        let pose = HeadPose::default();
        let front = face.project(nose, &pose);
        face.set_view_yaw(35f32.to_radians());
        let img = face.render(&Weights::default(), &pose).unwrap().to_vec();
        let turned = face.project(nose, &pose);
        // seen from the subject's left the nose, in front of the centre, moves to the
        // image's left by its depth times sin 35 (and its x times 1 - cos 35)
        let s = size.height as f32 / face.extent;
        let c = face.centre;
        let want = ((nose[0] - c[0]) * 35f32.to_radians().cos()
            - (nose[2] - c[2]) * 35f32.to_radians().sin())
            * s
            + size.width as f32 / 2.0;
        assert!((turned[0] - want).abs() < 0.01, "{turned:?} vs {want}");
        assert!(turned[0] < front[0] - 10.0, "nose {front:?} -> {turned:?}");
        let (x, y) = (turned[0] as usize, turned[1] as usize);
        let p = &img[(y * 320 + x) * 4..];
        assert!(
            !(p[0] == 0 && p[1] == 255),
            "no head at the nose tip {turned:?}"
        );
    }
}
