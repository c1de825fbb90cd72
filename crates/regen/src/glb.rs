//! Binary glTF 2.0 (`.glb`) output.
//!
//! One scene, one node `face`, one mesh. Vertex data: POSITION (f32, with the
//! min/max glTF requires), NORMAL, TEXCOORD_0 (the photo projection, or the
//! template's own coordinates when there is no photo), u32 triangle indices.
//!
//! - Without a photo: one primitive with a plain skin material.
//! - With a photo: the photo is embedded unchanged (PNG or JPEG bytes in a
//!   buffer view). Primitive 0 holds the triangles the photo saw, with a
//!   material showing the photo; primitive 1 holds the rest, with the neutral
//!   skin colour (see [`crate::photo`]). Both share every vertex accessor, so
//!   "POSITION of the first primitive" indexes all vertices.
//! - Morph targets: one POSITION-delta target per template expression, shared
//!   by all primitives; their names are in the mesh's `extras.targetNames`
//!   (the convention Blender and three.js read), the default weights in
//!   `mesh.weights` are the fitted β. A target that leaves most vertices in
//!   place is stored as a sparse accessor (indices + values of the moving
//!   vertices only); a target that moves none is a one-entry sparse zero
//!   (readers reject the spec's bare all-zero accessor). Targets carry no normal
//!   deltas: viewers recompute nothing, so shading of a re-animated face uses
//!   the base normals.
//!
//! The mesh's `extras.landmarkVertices` lists the 68 landmark vertex indices.

use crate::photo::{Photo, PhotoProjection, project_photo};
use crate::{FaceMesh, RegenError};
use gltf_json as json;
use json::validation::Checked::Valid;
use json::validation::USize64;
use kfm_io::{Durability, write_atomically};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;
use template::TemplateDb;

/// Below this (metres) a morph delta counts as zero: f32 rounding of
/// `B_e − M` for a vertex no expression moves is ~1e-8.
const ZERO_DELTA: f32 = 1e-7;

/// The glb bytes of a mesh, textured with `photo` when given (see the module docs).
///
/// # Errors
/// [`RegenError::NoCamera`] when a photo is given for a mesh without a camera;
/// [`RegenError::Gltf`] when the mesh has no triangles or the asset would not
/// fit glb's 32-bit sizes.
pub fn glb_bytes(mesh: &FaceMesh, photo: Option<&Photo>) -> Result<Vec<u8>, RegenError> {
    let glb = assemble(mesh, photo)?;
    glb.to_vec().map_err(|e| RegenError::Gltf(e.to_string()))
}

fn assemble(
    mesh: &FaceMesh,
    photo: Option<&Photo>,
) -> Result<gltf::binary::Glb<'static>, RegenError> {
    let projection = photo.map(|p| project_photo(mesh, p)).transpose()?;
    let texture = photo.zip(projection.as_ref());
    build(mesh, texture)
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
    let glb = assemble(mesh, photo)?;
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

fn build(
    mesh: &FaceMesh,
    texture: Option<(&Photo, &PhotoProjection)>,
) -> Result<gltf::binary::Glb<'static>, RegenError> {
    use json::accessor::{ComponentType as C, Type as T};
    use json::buffer::Target;
    if mesh.triangles().is_empty() {
        return Err(RegenError::Gltf("the mesh has no triangles".to_owned()));
    }
    let n = mesh.positions().len();
    // An upper bound of the BIN chunk, so it is never reallocated (and copied):
    // positions, normals, uvs, indices, dense targets, the photo, alignment.
    let targets = mesh.morph_targets().map_or(0, |m| m.len());
    let capacity = n * (12 + 12 + 8 + 12 * targets)
        + mesh.triangles().len() * 12
        + texture.map_or(0, |(p, _)| p.encoded().len())
        + 4 * (8 + 2 * targets);
    let mut bin = Bin {
        bytes: Vec::with_capacity(capacity),
        root: json::Root::default(),
    };
    bin.root.asset.generator = Some(concat!("kfm-regen ", env!("CARGO_PKG_VERSION")).to_owned());

    let v = bin.view(&f32_bytes(mesh.positions()), Some(Target::ArrayBuffer));
    let positions = bin.accessor(
        Some(v),
        n,
        C::F32,
        T::Vec3,
        Some(bounds(mesh.positions())),
        None,
    );
    let v = bin.view(&f32_bytes(mesh.normals()), Some(Target::ArrayBuffer));
    let normals = bin.accessor(Some(v), n, C::F32, T::Vec3, None, None);
    let uvs: Option<Cow<'_, [[f32; 2]]>> = match texture {
        Some((_, p)) => Some(Cow::Borrowed(p.uvs())),
        None => mesh.uvs().map(Cow::Borrowed),
    };
    let texcoords = uvs.map(|uv| {
        let v = bin.view(&f32_bytes(&uv), Some(Target::ArrayBuffer));
        bin.accessor(Some(v), n, C::F32, T::Vec2, None, None)
    });

    let targets = mesh.morph_targets().map(|m| {
        m.deltas()
            .iter()
            .map(|d| morph_target(&mut bin, d))
            .collect::<Vec<_>>()
    });

    // Triangle groups: (indices, material, whether it reads TEXCOORD_0).
    let mut groups: Vec<(Vec<u32>, json::Material, bool)> = Vec::new();
    match texture {
        Some((photo, projection)) => {
            let (mut seen, mut unseen) = (Vec::new(), Vec::new());
            for (t, &lit) in mesh.triangles().iter().zip(projection.textured()) {
                if lit { &mut seen } else { &mut unseen }.extend_from_slice(t);
            }
            let view = bin.view(photo.encoded(), None);
            let image = bin.root.push(json::Image {
                buffer_view: Some(view),
                mime_type: Some(json::image::MimeType(photo.format().mime_type().to_owned())),
                name: Some("photo".to_owned()),
                uri: None,
                extensions: None,
                extras: Default::default(),
            });
            let sampler = bin.root.push(json::texture::Sampler {
                mag_filter: Some(Valid(json::texture::MagFilter::Linear)),
                min_filter: Some(Valid(json::texture::MinFilter::Linear)),
                wrap_s: Valid(json::texture::WrappingMode::ClampToEdge),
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
            let skin = projection.skin().map(linear);
            if !seen.is_empty() {
                groups.push((
                    seen,
                    material("photo", [1.0, 1.0, 1.0, 1.0], Some(tex)),
                    true,
                ));
            }
            if !unseen.is_empty() {
                // Plain colour: no texture coordinates (the photo's would be meaningless here).
                groups.push((
                    unseen,
                    material("skin", [skin[0], skin[1], skin[2], 1.0], None),
                    false,
                ));
            }
        }
        None => {
            let skin = crate::photo::DEFAULT_SKIN.map(linear);
            groups.push((
                mesh.triangles().as_flattened().to_vec(),
                material("skin", [skin[0], skin[1], skin[2], 1.0], None),
                // The template's own coordinates, for a texture a user may add.
                true,
            ));
        }
    }

    let mut primitives = Vec::new();
    for (indices, mat, uses_uvs) in groups {
        let v = bin.view(&u32_bytes(&indices), Some(Target::ElementArrayBuffer));
        let idx = bin.accessor(Some(v), indices.len(), C::U32, T::Scalar, None, None);
        let material = bin.root.push(mat);
        let mut attributes = BTreeMap::new();
        attributes.insert(Valid(json::mesh::Semantic::Positions), positions);
        attributes.insert(Valid(json::mesh::Semantic::Normals), normals);
        if let (Some(t), true) = (texcoords, uses_uvs) {
            attributes.insert(Valid(json::mesh::Semantic::TexCoords(0)), t);
        }
        primitives.push(json::mesh::Primitive {
            attributes,
            extensions: None,
            extras: Default::default(),
            indices: Some(idx),
            material: Some(material),
            mode: Valid(json::mesh::Mode::Triangles),
            targets: targets.clone(),
        });
    }

    let mut extras = serde_json::json!({ "landmarkVertices": mesh.landmark_vertices().to_vec() });
    if let Some(m) = mesh.morph_targets() {
        extras["targetNames"] = serde_json::json!(m.names());
    }
    let extras =
        serde_json::value::to_raw_value(&extras).map_err(|e| RegenError::Gltf(e.to_string()))?;
    let mesh_index = bin.root.push(json::Mesh {
        extensions: None,
        extras: Some(extras),
        name: Some("face".to_owned()),
        primitives,
        weights: mesh.morph_targets().map(|m| m.weights().to_vec()),
    });
    let node = bin.root.push(json::Node {
        mesh: Some(mesh_index),
        name: Some("face".to_owned()),
        ..Default::default()
    });
    let mut nodes = vec![node];
    nodes.extend(perspective_camera(&mut bin.root, mesh));
    let scene = bin.root.push(json::Scene {
        extensions: None,
        extras: Default::default(),
        name: None,
        nodes,
    });
    bin.root.scene = Some(scene);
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
    let mut moving: Vec<u32> = deltas
        .iter()
        .enumerate()
        .filter(|(_, d)| d.iter().any(|c| c.abs() > ZERO_DELTA))
        .map(|(i, _)| i as u32)
        .collect();
    if moving.is_empty() {
        // A target that moves nothing (the fitted expression itself, at β = 1).
        // glTF allows an accessor with neither buffer view nor sparse part, but
        // common readers (the Rust `gltf` crate among them) reject it; a
        // one-entry sparse zero means the same and is read everywhere.
        moving.push(0);
    }
    let accessor = if moving.len() * 16 < n * 12 {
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
