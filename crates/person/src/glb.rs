//! glTF 2.0 binary (`.glb`) export: one mesh with one primitive (positions, normals, UVs,
//! u32 indices), one material whose base colour is the texture (embedded as PNG), and the
//! mouth shapes as morph targets (POSITION displacements; names in `mesh.extras.targetNames`,
//! all default weights 0). Metres, y up, the face looks along +z: glTF's own conventions.
//!
//! Layout: 12-byte header (`glTF`, version 2, total length), a JSON chunk padded with spaces
//! to 4 bytes, a BIN chunk padded with zeros to 4 bytes.

use std::path::Path;

use serde_json::{Value, json};

use crate::{HeadMesh, Person, PersonError, Texture, vertex_normals};

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;

struct Builder {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Builder {
    fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        self.bin.resize(self.bin.len().next_multiple_of(4), 0);
        let mut v = json!({"buffer": 0, "byteOffset": offset, "byteLength": bytes.len()});
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        self.views.push(v);
        self.views.len() - 1
    }

    fn floats<const N: usize>(&mut self, data: &[[f32; N]], minmax: bool) -> usize {
        let mut bytes = Vec::with_capacity(data.len() * N * 4);
        for d in data {
            for x in d {
                bytes.extend_from_slice(&x.to_le_bytes());
            }
        }
        let view = self.view(&bytes, Some(ARRAY_BUFFER));
        let ty = match N {
            2 => "VEC2",
            3 => "VEC3",
            _ => "VEC4",
        };
        let mut a =
            json!({"bufferView": view, "componentType": FLOAT, "count": data.len(), "type": ty});
        if minmax {
            let mut lo = [f32::INFINITY; N];
            let mut hi = [f32::NEG_INFINITY; N];
            for d in data {
                for k in 0..N {
                    lo[k] = lo[k].min(d[k]);
                    hi[k] = hi[k].max(d[k]);
                }
            }
            a["min"] = json!(lo.iter().map(|&x| x as f64).collect::<Vec<_>>());
            a["max"] = json!(hi.iter().map(|&x| x as f64).collect::<Vec<_>>());
        }
        self.accessors.push(a);
        self.accessors.len() - 1
    }
}

/// The `.glb` bytes of a person.
pub fn glb_bytes(person: &Person) -> Result<Vec<u8>, PersonError> {
    head_glb_bytes(&person.info.name, &person.mesh, &person.texture)
}

/// The `.glb` bytes of any head of the generic topology (the generic head itself, or a
/// person's) named `name`, with its texture.
pub fn head_glb_bytes(
    name: &str,
    mesh: &HeadMesh,
    texture: &Texture,
) -> Result<Vec<u8>, PersonError> {
    head_glb_bytes_parts(
        name,
        mesh,
        &[GlbPart {
            name: "head",
            texture,
            triangles: &mesh.triangles,
        }],
    )
}

/// One primitive of a `.glb`: some of the mesh's triangles with their own texture.
#[derive(Debug, Clone, Copy)]
pub struct GlbPart<'a> {
    /// The material's name.
    pub name: &'a str,
    /// Its base-colour texture (the mesh's uvs index it for these triangles).
    pub texture: &'a Texture,
    /// Its triangles (indices into the mesh's vertices).
    pub triangles: &'a [[u32; 3]],
}

/// The `.glb` bytes of a head mesh drawn as several primitives (for example the head and
/// its bust), each with its own material and texture. The primitives share the vertices,
/// their normals, uvs and morph targets.
pub fn head_glb_bytes_parts(
    name: &str,
    mesh: &HeadMesh,
    parts: &[GlbPart],
) -> Result<Vec<u8>, PersonError> {
    mesh.validate()
        .map_err(|m| PersonError::Invalid(format!("mesh: {m}")))?;
    let n_vertices = mesh.positions.len() as u32;
    if parts.is_empty()
        || parts
            .iter()
            .any(|p| p.triangles.iter().flatten().any(|&i| i >= n_vertices))
    {
        return Err(PersonError::Invalid(
            "glTF parts: none, or a triangle outside the mesh".into(),
        ));
    }
    let n = mesh.positions.len();
    let mut b = Builder {
        bin: Vec::new(),
        views: Vec::new(),
        accessors: Vec::new(),
    };
    let pos = b.floats(&mesh.positions, true);
    let normals = vertex_normals(&mesh.positions, &mesh.triangles);
    let nrm = b.floats(&normals, false);
    let uv = b.floats(&mesh.uvs, false);
    let mut indices = Vec::with_capacity(parts.len());
    for part in parts {
        let mut idx = Vec::with_capacity(part.triangles.len() * 12);
        for t in part.triangles {
            for &i in t {
                idx.extend_from_slice(&i.to_le_bytes());
            }
        }
        let iv = b.view(&idx, Some(ELEMENT_ARRAY_BUFFER));
        b.accessors
            .push(json!({"bufferView": iv, "componentType": UNSIGNED_INT,
            "count": part.triangles.len() * 3, "type": "SCALAR",
            "min": [part.triangles.iter().flatten().min().copied().unwrap_or(0)],
            "max": [part.triangles.iter().flatten().max().copied().unwrap_or(0)]}));
        indices.push(b.accessors.len() - 1);
    }
    let mut targets = Vec::new();
    for s in &mesh.shapes {
        let mut dense = vec![[0.0f32; 3]; n];
        for &(v, d) in &s.deltas {
            dense[v as usize] = d;
        }
        let a = b.floats(&dense, true);
        targets.push(json!({"POSITION": a}));
    }
    let mut images = Vec::new();
    let mut materials = Vec::new();
    let mut textures = Vec::new();
    for (k, part) in parts.iter().enumerate() {
        let t = part.texture;
        let png = omokage_render::encode_png(t.width(), t.height(), t.rgba())?;
        let img = b.view(&png, None);
        images.push(json!({"bufferView": img, "mimeType": "image/png"}));
        textures.push(json!({"sampler": 0, "source": k}));
        materials.push(json!({"name": part.name,
            "pbrMetallicRoughness": {"baseColorTexture": {"index": k},
                "metallicFactor": 0.0, "roughnessFactor": 0.75}}));
    }
    let names: Vec<&str> = mesh.shapes.iter().map(|s| s.name.as_str()).collect();
    let primitives: Vec<Value> = indices
        .iter()
        .enumerate()
        .map(|(k, &ind)| {
            let mut primitive = json!({
                "attributes": {"POSITION": pos, "NORMAL": nrm, "TEXCOORD_0": uv},
                "indices": ind, "material": k, "mode": 4
            });
            if !targets.is_empty() {
                primitive["targets"] = Value::Array(targets.clone());
            }
            primitive
        })
        .collect();
    let mut gmesh = json!({"name": name, "primitives": primitives});
    if !targets.is_empty() {
        gmesh["weights"] = json!(vec![0.0; names.len()]);
        gmesh["extras"] = json!({"targetNames": names});
    }
    let doc = json!({
        "asset": {"version": "2.0", "generator": "omokage-person"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": name}],
        "meshes": [gmesh],
        "materials": materials,
        "textures": textures,
        "samplers": [{"magFilter": 9729, "minFilter": 9987, "wrapS": 33071, "wrapT": 33071}],
        "images": images,
        "accessors": b.accessors,
        "bufferViews": b.views,
        "buffers": [{"byteLength": b.bin.len()}],
    });
    let mut js = serde_json::to_vec(&doc).map_err(|e| PersonError::Invalid(e.to_string()))?;
    js.resize(js.len().next_multiple_of(4), b' ');
    let total = 12 + 8 + js.len() + 8 + b.bin.len();
    let total32 = u32::try_from(total)
        .map_err(|_| PersonError::Invalid("glTF file would exceed 4 GiB".into()))?;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&total32.to_le_bytes());
    out.extend_from_slice(&(js.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&js);
    out.extend_from_slice(&(b.bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&b.bin);
    Ok(out)
}

/// Writes the `.glb` through [`omokage_files::write_bytes`] (atomic, never destroying the
/// old file on failure). A mesh without triangles is refused (it would be an invalid glTF).
///
/// # Errors
/// [`PersonError::Invalid`] for an unusable mesh, [`PersonError::File`] when the file cannot
/// be written.
pub fn export_glb(person: &Person, path: &Path) -> Result<(), PersonError> {
    let bytes = glb_bytes(person)?;
    omokage_files::write_bytes(path, &bytes)?;
    Ok(())
}
