//! Binary glTF 2.0 (`.glb`) output.
//!
//! One scene, one node `face`, one mesh with ONE primitive (so importers do
//! not split vertices between primitives: Blender imports exactly the
//! vertices written, and `extras.landmarkVertices` index them). Vertex data:
//! POSITION (f32, with the min/max glTF requires), NORMAL, TEXCOORD_0, u32
//! triangle indices.
//!
//! - Without a photo: a plain skin material; TEXCOORD_0 is the template's own
//!   coordinates, when it has them.
//! - With a photo: the photo baked into the head's cylindrical layout
//!   ([`crate::bake`]: visibility, a feathered face mask, the mirror fill and
//!   a smooth fill — no hard seams, no background outside the face outline),
//!   embedded as PNG and sampled with `REPEAT` in u. The layout appends seam
//!   copies of vertices after the original ones, so landmark indices and
//!   morph targets keep their meaning; a copy repeats its original's
//!   position, normal and deltas.
//! - The pose: by default the vertices are the head-frame mesh and the node's
//!   `rotation` is `R_head` (as a quaternion), so the scene shows the posed
//!   face and a rig can turn the head back; the node's translation is zero,
//!   so scene coordinates are those of the report's `image_from_model` (the
//!   posed mesh, centred on the head). With [`GlbOptions::bake_pose`] the
//!   vertices are posed and the node has no transform.
//! - Morph targets: POSITION deltas (the fitted identity's expressions, or
//!   another [`crate::MorphTargets`] set such as ARKit's 52 units), names in
//!   the mesh's `extras.targetNames` (the convention Blender and three.js
//!   read), default weights in `mesh.weights`. A target whose delta is zero
//!   everywhere (e.g. the fitted expression itself when β is one-hot, a unit
//!   that does not move the head) is not written: its name is listed in
//!   `extras.droppedTargets` instead of `targetNames`. A target that leaves
//!   most vertices in place is stored as a sparse accessor. Targets carry no
//!   normal deltas. With rest positions of their own
//!   ([`crate::MorphTargets::rest`]), POSITION holds those and NORMAL their normals.
//!
//! The mesh's `extras.landmarkVertices` lists the 68 landmark vertex indices
//! (into this primitive's POSITION).
//!
//! Extra parts of the model ([`crate::PartMesh`]: eyeballs, teeth, tongue,
//! mouth interior, neck cap) are a second mesh `parts` on a child node
//! `parts` of `face` (no transform of its own, so it turns with the head):
//! one primitive per part, with its own POSITION/NORMAL, indices and a flat
//! material per [`model::PartMaterial`] (skin parts take the photo's skin
//! colour), and — when the face's targets are the template's expressions —
//! the same written targets as the face (all-zero ones stored dense, as
//! glTF needs every primitive of a mesh to have them) and the same weights.

mod animation;

pub use animation::{Animation, animated_glb_bytes, write_animated_glb};

use crate::bake::bake_mesh;
use crate::photo::Photo;
use crate::{FaceMesh, MorphTargets, RegenError, vertex_normals};
use gltf_json as json;
use json::validation::Checked::Valid;
use json::validation::USize64;
use kfm_io::{Durability, write_atomically};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;
use template::TemplateDb;

/// Below this (metres) a morph delta counts as zero: f32 rounding of
/// `B_e − M` for a vertex no expression moves is ~1e-8.
const ZERO_DELTA: f32 = 1e-7;

/// Options of the glb writer.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GlbOptions {
    /// Write the posed vertices (`R_head · X`) with no node transform, instead
    /// of the head-frame vertices with the pose on the node (module docs).
    pub bake_pose: bool,
}

/// The glb bytes of a mesh, textured with `photo` when given (see the module docs).
///
/// # Errors
/// As [`glb_bytes_with`].
pub fn glb_bytes(mesh: &FaceMesh, photo: Option<&Photo>) -> Result<Vec<u8>, RegenError> {
    glb_bytes_with(mesh, photo, &GlbOptions::default())
}

/// [`glb_bytes`] with [`GlbOptions`].
///
/// # Errors
/// [`RegenError::NoCamera`] when a photo is given for a mesh without a camera;
/// [`RegenError::Gltf`] when the mesh has no triangles or the asset would not
/// fit glb's 32-bit sizes.
pub fn glb_bytes_with(
    mesh: &FaceMesh,
    photo: Option<&Photo>,
    options: &GlbOptions,
) -> Result<Vec<u8>, RegenError> {
    let glb = build(&prepare(mesh, photo, options)?, mesh)?;
    glb.to_vec().map_err(|e| RegenError::Gltf(e.to_string()))
}

/// Writes [`glb_bytes`] to `path` atomically and durably ([`kfm_io::write_atomically`]).
///
/// # Errors
/// As [`glb_bytes`], and [`RegenError::Write`] naming `path`.
pub fn write_glb(path: &Path, mesh: &FaceMesh, photo: Option<&Photo>) -> Result<(), RegenError> {
    write_glb_with(path, mesh, photo, Durability::Sync)
}

/// [`write_glb`] with a choice of [`Durability`] (batch runs skip the fsync).
///
/// # Errors
/// As [`write_glb`].
pub fn write_glb_with(
    path: &Path,
    mesh: &FaceMesh,
    photo: Option<&Photo>,
    durability: Durability,
) -> Result<(), RegenError> {
    let glb = build(&prepare(mesh, photo, &GlbOptions::default())?, mesh)?;
    // Straight into the file: no copy of the whole asset in memory.
    Ok(write_atomically(path, durability, |w| {
        glb.to_writer(w).map_err(std::io::Error::other)
    })?)
}

/// Writes template mesh (identity, expression), unposed in the head frame and
/// without a camera, as a glb (`kfm template export`).
///
/// # Errors
/// [`RegenError::MeshOutOfRange`] when an index is out of range; otherwise as [`write_glb`].
pub fn write_mesh_glb(
    path: &Path,
    template: &TemplateDb,
    identity: usize,
    expression: usize,
) -> Result<(), RegenError> {
    let mesh = FaceMesh::try_from_template(template, identity, expression)?;
    write_glb(path, &mesh, None)
}

/// The BIN chunk under construction and the buffer views into it.
struct Bin {
    bytes: Vec<u8>,
    root: json::Root,
}

impl Bin {
    fn view(
        &mut self,
        data: &[u8],
        target: Option<json::buffer::Target>,
    ) -> json::Index<json::buffer::View> {
        while self.bytes.len() % 4 != 0 {
            self.bytes.push(0);
        }
        let offset = self.bytes.len();
        self.bytes.extend_from_slice(data);
        self.root.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(data.len()),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            name: None,
            target: target.map(Valid),
            extensions: None,
            extras: Default::default(),
        })
    }

    fn accessor(
        &mut self,
        view: Option<json::Index<json::buffer::View>>,
        count: usize,
        component: json::accessor::ComponentType,
        type_: json::accessor::Type,
        bounds: Option<([f32; 3], [f32; 3])>,
        sparse: Option<json::accessor::sparse::Sparse>,
    ) -> json::Index<json::Accessor> {
        let (min, max) = match bounds {
            Some((lo, hi)) => (Some(serde_json::json!(lo)), Some(serde_json::json!(hi))),
            None => (None, None),
        };
        self.root.push(json::Accessor {
            buffer_view: view,
            byte_offset: None,
            count: USize64::from(count),
            component_type: Valid(json::accessor::GenericComponentType(component)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(type_),
            min,
            max,
            name: None,
            normalized: false,
            sparse,
        })
    }
}

/// glTF buffers are little-endian: on such targets the bytes are the memory itself.
fn le_bytes<T: bytemuck::Pod>(data: &[T]) -> Cow<'_, [u8]> {
    #[cfg(target_endian = "little")]
    {
        Cow::Borrowed(bytemuck::cast_slice(data))
    }
    #[cfg(not(target_endian = "little"))]
    {
        // Every element type here is built of 4-byte words: swap each.
        let bytes: &[u8] = bytemuck::cast_slice(data);
        Cow::Owned(
            bytes
                .chunks_exact(4)
                .flat_map(|w| [w[3], w[2], w[1], w[0]])
                .collect(),
        )
    }
}

fn f32_bytes<const N: usize>(data: &[[f32; N]]) -> Cow<'_, [u8]>
where
    [f32; N]: bytemuck::Pod,
{
    le_bytes(data)
}

fn u32_bytes(data: &[u32]) -> Cow<'_, [u8]> {
    le_bytes(data)
}

/// Per-component min and max. The data are finite (checked upstream), so plain
/// comparisons do; they compile to min/max instructions, where `f32::min`'s NaN
/// handling costs several times more on this hot path.
fn bounds(data: &[[f32; 3]]) -> ([f32; 3], [f32; 3]) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in data {
        for k in 0..3 {
            lo[k] = if p[k] < lo[k] { p[k] } else { lo[k] };
            hi[k] = if p[k] > hi[k] { p[k] } else { hi[k] };
        }
    }
    (lo, hi)
}

/// sRGB 8-bit → linear (glTF colour factors are linear).
fn linear(c: u8) -> f32 {
    let c = f32::from(c) / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn material(
    name: &str,
    colour: [f32; 4],
    texture: Option<json::Index<json::Texture>>,
) -> json::Material {
    json::Material {
        name: Some(name.to_owned()),
        pbr_metallic_roughness: json::material::PbrMetallicRoughness {
            base_color_factor: json::material::PbrBaseColorFactor(colour),
            base_color_texture: texture.map(|index| json::texture::Info {
                index,
                tex_coord: 0,
                extensions: None,
                extras: Default::default(),
            }),
            metallic_factor: json::material::StrengthFactor(0.0),
            roughness_factor: json::material::StrengthFactor(0.8),
            ..Default::default()
        },
        ..Default::default()
    }
}

/// The vertex data as written: one primitive (module docs).
struct Prepared {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    uvs: Option<Vec<[f32; 2]>>,
    triangles: Vec<[u32; 3]>,
    /// `(name, default weight, deltas)` of the targets written.
    targets: Vec<(String, f32, Vec<[f32; 3]>)>,
    /// Names of the all-zero targets left out.
    dropped: Vec<String>,
    /// The baked texture, PNG.
    texture: Option<Vec<u8>>,
    /// The node's rotation `[x, y, z, w]`.
    rotation: Option<[f32; 4]>,
    /// The extra parts, unposed like the face.
    parts: Vec<PreparedPart>,
    /// The colour of skin parts (the photo's skin when baked), sRGB.
    skin: [u8; 3],
}

/// One extra part as written: a primitive of the `parts` mesh.
struct PreparedPart {
    name: String,
    material: model::PartMaterial,
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
    /// Deltas of the face's written targets, in their order (all parts or none).
    targets: Vec<Vec<[f32; 3]>>,
}

/// Unposes (unless `bake_pose`), bakes the photo and lays the mesh out.
fn prepare(
    mesh: &FaceMesh,
    photo: Option<&Photo>,
    options: &GlbOptions,
) -> Result<Prepared, RegenError> {
    let baked = photo.map(|p| bake_mesh(mesh, p)).transpose()?;
    let targets = mesh.morph_targets();
    let rest = targets.and_then(MorphTargets::rest);
    let mut positions = rest.unwrap_or(mesh.positions()).to_vec();
    let mut normals = match rest {
        Some(r) => vertex_normals(r, mesh.triangles()),
        None => mesh.normals().to_vec(),
    };
    let mut deltas: Vec<(String, f32, Vec<[f32; 3]>)> = Vec::new();
    let mut dropped = Vec::new();
    let mut kept = Vec::new();
    if let Some(t) = targets {
        for (k, ((name, &w), d)) in t
            .names()
            .iter()
            .zip(t.weights())
            .zip(t.deltas())
            .enumerate()
        {
            if d.iter().flatten().any(|c| c.abs() > ZERO_DELTA) {
                deltas.push((name.clone(), w, d.clone()));
                kept.push(k);
            } else {
                dropped.push(name.clone());
            }
        }
    }
    // Parts carry the face's written targets when every part has deltas for them.
    let part_targets = !kept.is_empty()
        && mesh.parts().iter().all(|p| {
            p.deltas()
                .is_some_and(|d| kept.iter().all(|&k| k < d.len()))
        });
    let mut parts: Vec<PreparedPart> = mesh
        .parts()
        .iter()
        .map(|p| PreparedPart {
            name: p.name().to_owned(),
            material: p.material(),
            positions: p.positions().to_vec(),
            normals: p.normals().to_vec(),
            triangles: p.triangles().to_vec(),
            targets: match (part_targets, p.deltas()) {
                (true, Some(d)) => kept.iter().map(|&k| d[k].clone()).collect(),
                _ => Vec::new(),
            },
        })
        .collect();
    let pose = mesh.pose().filter(|_| !options.bake_pose);
    let rotation = match pose {
        Some(r) => {
            let rt: Matrix3<f32> = r.matrix().transpose().cast();
            let unpose = |v: &mut [[f32; 3]]| {
                for p in v {
                    *p = (rt * Vector3::from(*p)).into();
                }
            };
            unpose(&mut positions);
            unpose(&mut normals);
            for (_, _, d) in &mut deltas {
                unpose(d);
            }
            for p in &mut parts {
                unpose(&mut p.positions);
                unpose(&mut p.normals);
                for d in &mut p.targets {
                    unpose(d);
                }
            }
            let q = UnitQuaternion::from_rotation_matrix(r);
            let q = [q.i, q.j, q.k, q.w].map(|c| c as f32);
            let n = q.iter().map(|c| c * c).sum::<f32>().sqrt();
            Some(q.map(|c| c / n))
        }
        None => None,
    };
    let skin = baked
        .as_ref()
        .map_or(crate::photo::DEFAULT_SKIN, |b| b.skin);
    let (uvs, triangles, texture) = match baked {
        Some(b) => {
            positions = b.layout.extend(&positions);
            normals = b.layout.extend(&normals);
            for (_, _, d) in &mut deltas {
                *d = b.layout.extend(d);
            }
            (
                Some(b.layout.uvs().to_vec()),
                b.layout.triangles().to_vec(),
                Some(b.png),
            )
        }
        None => (
            mesh.uvs().map(<[_]>::to_vec),
            mesh.triangles().to_vec(),
            None,
        ),
    };
    Ok(Prepared {
        positions,
        normals,
        uvs,
        triangles,
        targets: deltas,
        dropped,
        texture,
        rotation,
        parts,
        skin,
    })
}

fn build(prep: &Prepared, mesh: &FaceMesh) -> Result<gltf::binary::Glb<'static>, RegenError> {
    finish(build_root(prep, mesh)?.0)
}

/// The document and BIN chunk of [`build`] before [`finish`], the face node
/// and the parts node (when there are parts).
type Built = (
    Bin,
    json::Index<json::Node>,
    Option<json::Index<json::Node>>,
);

/// Builds [`Built`].
fn build_root(prep: &Prepared, mesh: &FaceMesh) -> Result<Built, RegenError> {
    use json::accessor::{ComponentType as C, Type as T};
    use json::buffer::Target;
    if prep.triangles.is_empty() {
        return Err(RegenError::Gltf("the mesh has no triangles".to_owned()));
    }
    let n = prep.positions.len();
    // An upper bound of the BIN chunk, so it is never reallocated (and copied):
    // positions, normals, uvs, indices, dense targets, the texture, alignment.
    let targets = prep.targets.len();
    let capacity = n * (12 + 12 + 8 + 12 * targets)
        + prep.triangles.len() * 12
        + prep.texture.as_ref().map_or(0, Vec::len)
        + 4 * (8 + 2 * targets);
    let mut bin = Bin {
        bytes: Vec::with_capacity(capacity),
        root: json::Root::default(),
    };
    bin.root.asset.generator = Some(concat!("kfm-regen ", env!("CARGO_PKG_VERSION")).to_owned());

    let v = bin.view(&f32_bytes(&prep.positions), Some(Target::ArrayBuffer));
    let positions = bin.accessor(
        Some(v),
        n,
        C::F32,
        T::Vec3,
        Some(bounds(&prep.positions)),
        None,
    );
    let v = bin.view(&f32_bytes(&prep.normals), Some(Target::ArrayBuffer));
    let normals = bin.accessor(Some(v), n, C::F32, T::Vec3, None, None);
    let texcoords = prep.uvs.as_ref().map(|uv| {
        let v = bin.view(&f32_bytes(uv), Some(Target::ArrayBuffer));
        bin.accessor(Some(v), n, C::F32, T::Vec2, None, None)
    });
    let targets: Vec<json::mesh::MorphTarget> = prep
        .targets
        .iter()
        .map(|(_, _, d)| morph_target(&mut bin, d))
        .collect();

    let material = match &prep.texture {
        Some(png) => {
            let view = bin.view(png, None);
            let image = bin.root.push(json::Image {
                buffer_view: Some(view),
                mime_type: Some(json::image::MimeType("image/png".to_owned())),
                name: Some("baked photo".to_owned()),
                uri: None,
                extensions: None,
                extras: Default::default(),
            });
            let sampler = bin.root.push(json::texture::Sampler {
                mag_filter: Some(Valid(json::texture::MagFilter::Linear)),
                min_filter: Some(Valid(json::texture::MinFilter::LinearMipmapLinear)),
                // u wraps around the head (seam copies have u > 1).
                wrap_s: Valid(json::texture::WrappingMode::Repeat),
                wrap_t: Valid(json::texture::WrappingMode::ClampToEdge),
                ..Default::default()
            });
            let tex = bin.root.push(json::Texture {
                name: None,
                sampler: Some(sampler),
                source: image,
                extensions: None,
                extras: Default::default(),
            });
            material("face", [1.0, 1.0, 1.0, 1.0], Some(tex))
        }
        None => {
            let skin = crate::photo::DEFAULT_SKIN.map(linear);
            material("skin", [skin[0], skin[1], skin[2], 1.0], None)
        }
    };

    let indices = prep.triangles.as_flattened();
    let v = bin.view(&u32_bytes(indices), Some(Target::ElementArrayBuffer));
    let idx = bin.accessor(Some(v), indices.len(), C::U32, T::Scalar, None, None);
    let material = bin.root.push(material);
    let mut attributes = BTreeMap::new();
    attributes.insert(Valid(json::mesh::Semantic::Positions), positions);
    attributes.insert(Valid(json::mesh::Semantic::Normals), normals);
    if let Some(t) = texcoords {
        attributes.insert(Valid(json::mesh::Semantic::TexCoords(0)), t);
    }
    let primitive = json::mesh::Primitive {
        attributes,
        extensions: None,
        extras: Default::default(),
        indices: Some(idx),
        material: Some(material),
        mode: Valid(json::mesh::Mode::Triangles),
        targets: (!targets.is_empty()).then_some(targets),
    };

    let mut extras = serde_json::json!({ "landmarkVertices": mesh.landmark_vertices().to_vec() });
    if mesh.morph_targets().is_some() {
        let names: Vec<&str> = prep.targets.iter().map(|t| t.0.as_str()).collect();
        extras["targetNames"] = serde_json::json!(names);
        if !prep.dropped.is_empty() {
            extras["droppedTargets"] = serde_json::json!(prep.dropped);
        }
    }
    let extras =
        serde_json::value::to_raw_value(&extras).map_err(|e| RegenError::Gltf(e.to_string()))?;
    let weights: Vec<f32> = prep.targets.iter().map(|t| t.1).collect();
    let mesh_index = bin.root.push(json::Mesh {
        extensions: None,
        extras: Some(extras),
        name: Some("face".to_owned()),
        primitives: vec![primitive],
        weights: (!weights.is_empty()).then_some(weights),
    });
    let node = bin.root.push(json::Node {
        mesh: Some(mesh_index),
        name: Some("face".to_owned()),
        rotation: prep.rotation.map(json::scene::UnitQuaternion),
        ..Default::default()
    });
    let parts_node = parts_mesh(&mut bin, prep).map(|m| {
        bin.root.push(json::Node {
            mesh: Some(m),
            name: Some("parts".to_owned()),
            ..Default::default()
        })
    });
    if let Some(child) = parts_node {
        bin.root.nodes[node.value()].children = Some(vec![child]);
    }
    let mut nodes = vec![node];
    nodes.extend(perspective_camera(&mut bin.root, mesh));
    let scene = bin.root.push(json::Scene {
        extensions: None,
        extras: Default::default(),
        name: None,
        nodes,
    });
    bin.root.scene = Some(scene);
    Ok((bin, node, parts_node))
}

/// The `parts` mesh: one primitive per part with its own vertices and a
/// material per [`model::PartMaterial`], the face's written targets when
/// the parts have them (`None` without parts).
fn parts_mesh(bin: &mut Bin, prep: &Prepared) -> Option<json::Index<json::Mesh>> {
    use json::accessor::{ComponentType as C, Type as T};
    use json::buffer::Target;
    if prep.parts.is_empty() {
        return None;
    }
    let mut materials: BTreeMap<&'static str, json::Index<json::Material>> = BTreeMap::new();
    let mut primitives = Vec::new();
    for part in prep.parts.iter().filter(|p| !p.triangles.is_empty()) {
        let n = part.positions.len();
        let v = bin.view(&f32_bytes(&part.positions), Some(Target::ArrayBuffer));
        let positions = bin.accessor(
            Some(v),
            n,
            C::F32,
            T::Vec3,
            Some(bounds(&part.positions)),
            None,
        );
        let v = bin.view(&f32_bytes(&part.normals), Some(Target::ArrayBuffer));
        let normals = bin.accessor(Some(v), n, C::F32, T::Vec3, None, None);
        let indices = part.triangles.as_flattened();
        let v = bin.view(&u32_bytes(indices), Some(Target::ElementArrayBuffer));
        let idx = bin.accessor(Some(v), indices.len(), C::U32, T::Scalar, None, None);
        let targets: Vec<json::mesh::MorphTarget> =
            part.targets.iter().map(|d| morph_target(bin, d)).collect();
        let kind = part.material;
        let material = *materials.entry(kind.name()).or_insert_with(|| {
            let c = if kind == model::PartMaterial::Skin {
                prep.skin
            } else {
                kind.colour()
            }
            .map(linear);
            let mut m = material(kind.name(), [c[0], c[1], c[2], 1.0], None);
            if kind == model::PartMaterial::Sclera || kind == model::PartMaterial::Iris {
                // A little gloss on the eye.
                m.pbr_metallic_roughness.roughness_factor = json::material::StrengthFactor(0.35);
            }
            bin.root.push(m)
        });
        let mut attributes = BTreeMap::new();
        attributes.insert(Valid(json::mesh::Semantic::Positions), positions);
        attributes.insert(Valid(json::mesh::Semantic::Normals), normals);
        let extras =
            serde_json::value::to_raw_value(&serde_json::json!({ "part": part.name })).ok();
        primitives.push(json::mesh::Primitive {
            attributes,
            extensions: None,
            extras,
            indices: Some(idx),
            material: Some(material),
            mode: Valid(json::mesh::Mode::Triangles),
            targets: (!targets.is_empty()).then_some(targets),
        });
    }
    if primitives.is_empty() {
        return None;
    }
    let with_targets = prep.parts.first().is_some_and(|p| !p.targets.is_empty());
    let weights: Vec<f32> = prep.targets.iter().map(|t| t.1).collect();
    let extras = with_targets
        .then(|| {
            let names: Vec<&str> = prep.targets.iter().map(|t| t.0.as_str()).collect();
            serde_json::value::to_raw_value(&serde_json::json!({ "targetNames": names })).ok()
        })
        .flatten();
    Some(bin.root.push(json::Mesh {
        extensions: None,
        extras,
        name: Some("parts".to_owned()),
        primitives,
        weights: with_targets.then_some(weights),
    }))
}

/// Pads the BIN chunk, adds the buffer and serialises the JSON.
fn finish(mut bin: Bin) -> Result<gltf::binary::Glb<'static>, RegenError> {
    while bin.bytes.len() % 4 != 0 {
        bin.bytes.push(0);
    }
    if bin.bytes.len() > u32::MAX as usize / 2 {
        return Err(RegenError::Gltf(format!(
            "{} bytes of vertex data exceed glb's limit",
            bin.bytes.len()
        )));
    }
    bin.root.push(json::Buffer {
        byte_length: USize64::from(bin.bytes.len()),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    });
    let json = json::serialize::to_vec(&bin.root).map_err(|e| RegenError::Gltf(e.to_string()))?;
    // `to_writer` computes the header's lengths itself.
    Ok(gltf::binary::Glb {
        header: gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            length: 0,
        },
        json: Cow::Owned(json),
        bin: Some(Cow::Owned(bin.bytes)),
    })
}

fn morph_target(bin: &mut Bin, deltas: &[[f32; 3]]) -> json::mesh::MorphTarget {
    use json::accessor::{ComponentType as C, Type as T};
    let n = deltas.len();
    // Empty only for a part's target (the face's all-zero targets are left
    // out in `prepare`): then dense, as sparse accessors need an entry.
    let moving: Vec<u32> = deltas
        .iter()
        .enumerate()
        .filter(|(_, d)| d.iter().any(|c| c.abs() > ZERO_DELTA))
        .map(|(i, _)| i as u32)
        .collect();
    let accessor = if !moving.is_empty() && moving.len() * 16 < n * 12 {
        // Sparse: 4 index + 12 value bytes per moving vertex against 12 per vertex.
        let values: Vec<[f32; 3]> = moving.iter().map(|&i| deltas[i as usize]).collect();
        // min/max cover every value the accessor yields, the implicit zeros too.
        let (mut lo, mut hi) = bounds(&values);
        for k in 0..3 {
            lo[k] = lo[k].min(0.0);
            hi[k] = hi[k].max(0.0);
        }
        let iv = bin.view(&u32_bytes(&moving), None);
        let vv = bin.view(&f32_bytes(&values), None);
        let sparse = json::accessor::sparse::Sparse {
            count: USize64::from(moving.len()),
            indices: json::accessor::sparse::Indices {
                buffer_view: iv,
                byte_offset: USize64(0),
                component_type: Valid(json::accessor::IndexComponentType(C::U32)),
                extensions: None,
                extras: Default::default(),
            },
            values: json::accessor::sparse::Values {
                buffer_view: vv,
                byte_offset: USize64(0),
                extensions: None,
                extras: Default::default(),
            },
            extensions: None,
            extras: Default::default(),
        };
        bin.accessor(None, n, C::F32, T::Vec3, Some((lo, hi)), Some(sparse))
    } else {
        let (lo, hi) = bounds(deltas);
        let v = bin.view(&f32_bytes(deltas), Some(json::buffer::Target::ArrayBuffer));
        bin.accessor(Some(v), n, C::F32, T::Vec3, Some((lo, hi)), None)
    };
    json::mesh::MorphTarget {
        positions: Some(accessor),
        normals: None,
        tangents: None,
    }
}

/// The photo's camera as a glTF perspective camera node, when the fit has a
/// perspective part: the mesh is posed in camera axes about the head origin,
/// which sits at `(x₀, y₀, −depth)` from the camera
/// (`(x₀, −y₀) = (translation − principal_point)·depth/f`, see
/// [`model::Camera`]), so the camera node is at `(−x₀, −y₀, depth)`, looking
/// down −z. The field of view assumes the principal point is the image
/// centre: `yfov = 2·atan(c_y / f)`, `aspectRatio = c_x / c_y`.
fn perspective_camera(root: &mut json::Root, mesh: &FaceMesh) -> Option<json::Index<json::Node>> {
    let p = mesh.perspective()?;
    let m = mesh.image_from_model()?;
    let (f, [cx, cy], d) = (p.focal_px, p.principal_point, p.depth);
    let finite = [f, cx, cy, d, m[0][3], m[1][3]]
        .iter()
        .all(|v| v.is_finite());
    if !(finite && f > 0.0 && d > 0.0 && cx > 0.0 && cy > 0.0) {
        return None;
    }
    let x0 = (m[0][3] - cx) * d / f;
    let y0 = -(m[1][3] - cy) * d / f;
    let camera = root.push(json::Camera {
        name: Some("photo".to_owned()),
        orthographic: None,
        perspective: Some(json::camera::Perspective {
            aspect_ratio: Some((cx / cy) as f32),
            yfov: (2.0 * (cy / f).atan()) as f32,
            zfar: None,
            znear: (0.01 * d).max(1e-4) as f32,
            extensions: None,
            extras: Default::default(),
        }),
        type_: json::validation::Checked::Valid(json::camera::Type::Perspective),
        extensions: None,
        extras: Default::default(),
    });
    Some(root.push(json::Node {
        camera: Some(camera),
        name: Some("photo camera".to_owned()),
        translation: Some([-x0 as f32, -y0 as f32, d as f32]),
        ..Default::default()
    }))
}
