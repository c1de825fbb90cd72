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
//! - Morph targets: POSITION deltas (the fitted identity's expressions as
//!   offsets from its first expression, see [`crate::MorphTargets`], or
//!   another set such as ARKit's 52 units), names in the mesh's
//!   `extras.targetNames` (the convention Blender and three.js read), default
//!   weights in `mesh.weights`. POSITION holds the rest positions
//!   ([`crate::MorphTargets::rest_positions`]: `positions − Σ_t w_t · delta_t`
//!   unless the targets bring their own), so the default weights show the
//!   mesh's positions. A target whose delta is zero everywhere (below
//!   [`crate::ZERO_DELTA`]: the first expression's own, a unit that does not
//!   move the head) is not written: its name is listed in
//!   `extras.droppedTargets` instead of `targetNames`. A target that leaves
//!   most vertices in place is stored as a sparse accessor (u16 indices when
//!   the vertices fit). Targets carry no normal deltas: NORMAL is the mesh's
//!   normals, or with rest positions of their own the rest's.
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
//! the same written targets as the face and the same weights (glTF needs
//! every primitive of a mesh to have them): a part a target does not move
//! gets the one shared all-zero accessor of its vertex count, sparse with a
//! single explicit zero (readers such as the `gltf` crate reject an accessor
//! with neither buffer view nor sparse data, though the spec allows it).

mod animation;
mod layout;

pub use animation::{Animation, animated_glb_bytes, animated_glb_with, write_animated_glb};
pub use layout::{GlbLayout, ParseGlbLayoutError};

use crate::bake::{BakedTexture, bake_mesh};
use crate::mesh::TargetDelta;
use crate::photo::Photo;
use crate::{FaceMesh, RegenError, vertex_normals};
use gltf_json as json;
use json::validation::Checked::Valid;
use json::validation::USize64;
use kfm_io::{Durability, write_atomically};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;
use template::TemplateDb;

/// Options of the glb writer.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GlbOptions {
    /// Write the posed vertices (`R_head · X`) with no node transform, instead
    /// of the head-frame vertices with the pose on the node (module docs).
    pub bake_pose: bool,
    /// How the vertex data are stored ([`GlbLayout`]: quantised unless told plain).
    pub layout: GlbLayout,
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
    Ok(glb_with(mesh, photo, options)?.into_vec())
}

/// [`glb_bytes_with`] as its two pieces ([`Glb`]), for a caller that writes
/// or hashes them in turn instead of joining them in one buffer.
///
/// # Errors
/// As [`glb_bytes_with`].
pub fn glb_with(
    mesh: &FaceMesh,
    photo: Option<&Photo>,
    options: &GlbOptions,
) -> Result<Glb, RegenError> {
    let baked = photo.map(|p| bake_mesh(mesh, p)).transpose()?;
    glb_with_texture(mesh, baked.as_ref(), options)
}

/// [`glb_with`] with the photo already baked onto `mesh` ([`bake_mesh`]),
/// for a caller that shows the same texture elsewhere (the preview) and
/// bakes it once.
///
/// # Errors
/// As [`glb_bytes_with`]; [`RegenError::TextureMismatch`] when `texture`
/// was baked onto another mesh ([`BakedTexture::check`]).
pub fn glb_with_texture(
    mesh: &FaceMesh,
    texture: Option<&BakedTexture>,
    options: &GlbOptions,
) -> Result<Glb, RegenError> {
    if let Some(t) = texture {
        t.check(mesh)?;
    }
    build(&prepare(mesh, texture, options)?, mesh)
}

/// Writes [`glb_bytes`] to `path` atomically and durably ([`kfm_io::write_atomically`]).
///
/// # Errors
/// As [`glb_bytes`], and [`RegenError::Write`] naming `path`.
pub fn write_glb(path: &Path, mesh: &FaceMesh, photo: Option<&Photo>) -> Result<(), RegenError> {
    write_glb_with(path, mesh, photo, &GlbOptions::default(), Durability::Sync)
}

/// [`write_glb`] with [`GlbOptions`] and a choice of [`Durability`] (batch
/// runs skip the fsync).
///
/// # Errors
/// As [`write_glb`].
pub fn write_glb_with(
    path: &Path,
    mesh: &FaceMesh,
    photo: Option<&Photo>,
    options: &GlbOptions,
    durability: Durability,
) -> Result<(), RegenError> {
    let glb = glb_with(mesh, photo, options)?;
    // Straight into the file: no copy of the whole asset in memory.
    Ok(write_atomically(path, durability, |w| glb.write_to(w))?)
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
    // The template's own vertices, exactly: an export is for inspecting the
    // model, not for shipping fits, so it keeps float32.
    let options = GlbOptions {
        layout: GlbLayout::Plain,
        ..GlbOptions::default()
    };
    write_glb_with(path, &mesh, None, &options, Durability::Sync)
}

/// The BIN chunk under construction and the buffer views into it.
struct Bin {
    bytes: Vec<u8>,
    root: json::Root,
    /// The all-zero VEC3 accessor of each vertex count ([`zero_accessor`]).
    zeros: BTreeMap<usize, json::Index<json::Accessor>>,
    /// The index and value views of the zero accessors.
    zero_views: Option<(
        json::Index<json::buffer::View>,
        json::Index<json::buffer::View>,
    )>,
    /// The quantisation grid of positions and deltas ([`GlbLayout::Quantized`]), or
    /// `None` for plain `f32`.
    grid: Option<layout::Grid>,
}

impl Bin {
    fn new(capacity: usize) -> Self {
        Self {
            bytes: Vec::with_capacity(capacity),
            root: json::Root::default(),
            zeros: BTreeMap::new(),
            zero_views: None,
            grid: None,
        }
    }

    /// The component type of positions and deltas: `f32`, or the grid's `i16`.
    fn vec3_component(&self) -> json::accessor::ComponentType {
        use json::accessor::ComponentType as C;
        if self.grid.is_some() { C::I16 } else { C::F32 }
    }

    /// Bytes of one position or delta in a tightly packed view (sparse values).
    fn vec3_size(&self) -> usize {
        if self.grid.is_some() { 6 } else { 12 }
    }

    /// Bytes of one vertex's position or delta in a vertex buffer: a
    /// quantised one is padded to 8, as glTF aligns vertex attributes to 4.
    fn vec3_stride(&self) -> usize {
        if self.grid.is_some() { 8 } else { 12 }
    }

    /// POSITION of `data` (as written: no unposing here) with its bounds.
    fn positions(&mut self, data: &[[f32; 3]]) -> json::Index<json::Accessor> {
        use json::accessor::Type as T;
        let offset = self.aligned_len();
        let bounds = self.put_vec3(data, None, true);
        let stride = self.vec3_stride();
        let v = self.push_view(
            offset,
            stride * data.len(),
            Some(json::buffer::Target::ArrayBuffer),
        );
        self.strided(v, stride);
        let c = self.vec3_component();
        self.accessor(Some(v), data.len(), c, T::Vec3, Some(bounds), None)
    }

    /// NORMAL of `normals`: `f32`, or with a grid normalised `i8` (padded to 4).
    fn normals(&mut self, normals: &[[f32; 3]]) -> json::Index<json::Accessor> {
        use json::accessor::{ComponentType as C, Type as T};
        let target = Some(json::buffer::Target::ArrayBuffer);
        if self.grid.is_none() {
            let v = self.view(&f32_bytes(normals), target);
            return self.accessor(Some(v), normals.len(), C::F32, T::Vec3, None, None);
        }
        let offset = self.aligned_len();
        append_encoded(&mut self.bytes, normals, |n| {
            let [x, y, z] = layout::normal(n).map(|c| c.to_le_bytes()[0]);
            [x, y, z, 0]
        });
        let v = self.push_view(offset, 4 * normals.len(), target);
        self.strided(v, 4);
        self.accessor(Some(v), normals.len(), C::I8, T::Vec3, None, None)
    }

    /// TEXCOORD_0 of `uvs`: `f32`, or with a grid normalised `u16` when
    /// every coordinate is in `[0, 1]` ([`layout::fits_u16`]).
    fn uvs(&mut self, uvs: &[[f32; 2]]) -> json::Index<json::Accessor> {
        use json::accessor::{ComponentType as C, Type as T};
        let target = Some(json::buffer::Target::ArrayBuffer);
        if self.grid.is_none() || !layout::fits_u16(uvs) {
            let v = self.view(&f32_bytes(uvs), target);
            return self.accessor(Some(v), uvs.len(), C::F32, T::Vec2, None, None);
        }
        let offset = self.aligned_len();
        append_encoded(&mut self.bytes, uvs, |t| {
            let [u, v] = layout::uv(t).map(u16::to_le_bytes);
            [u[0], u[1], v[0], v[1]]
        });
        let v = self.push_view(offset, 4 * uvs.len(), target);
        self.accessor(Some(v), uvs.len(), C::U16, T::Vec2, None, None)
    }

    /// Gives vertex buffer `v` its `byteStride` when elements are padded.
    fn strided(&mut self, v: json::Index<json::buffer::View>, stride: usize) {
        if self.grid.is_some() {
            self.root.buffer_views[v.value()].byte_stride = Some(json::buffer::Stride(stride));
        }
    }

    fn pad(&mut self) {
        while self.bytes.len() % 4 != 0 {
            self.bytes.push(0);
        }
    }

    /// Pads to 4 bytes and returns the length: where the next view starts.
    fn aligned_len(&mut self) -> usize {
        self.pad();
        self.bytes.len()
    }

    /// The index accessor of `triangles` on `vertices` vertices: u16 when
    /// every index fits below u16's maximum (which glTF reserves), else u32.
    fn indices(&mut self, triangles: &[[u32; 3]], vertices: usize) -> json::Index<json::Accessor> {
        use json::accessor::{ComponentType as C, Type as T};
        let indices = triangles.as_flattened();
        let target = Some(json::buffer::Target::ElementArrayBuffer);
        // Indices below `vertices`: at most 65 534 when vertices ≤ 65 535.
        let (v, component) = if vertices <= usize::from(u16::MAX) {
            (self.u16_view(indices, target), C::U16)
        } else {
            (self.view(&u32_bytes(indices), target), C::U32)
        };
        self.accessor(Some(v), indices.len(), component, T::Scalar, None, None)
    }

    /// Appends `Rᵀ·v` of each point (v without `rt`) as little-endian f32,
    /// or on the grid as i16 (padded to 8 bytes when `padded`: a vertex
    /// buffer), and returns their per-component bounds in the stored units,
    /// in one pass over the points.
    fn put_vec3(
        &mut self,
        data: &[[f32; 3]],
        rt: Option<&Matrix3<f32>>,
        padded: bool,
    ) -> ([f32; 3], [f32; 3]) {
        let (mut lo, mut hi) = EMPTY_BOUNDS;
        match self.grid {
            None => append_encoded(&mut self.bytes, data, |p| {
                let v = unpose_one(p, rt);
                widen(&mut lo, &mut hi, &v);
                let mut out = [0u8; 12];
                for (o, x) in out.chunks_exact_mut(4).zip(v) {
                    o.copy_from_slice(&x.to_le_bytes());
                }
                out
            }),
            Some(g) => {
                let mut encode = |p: &[f32; 3]| {
                    let q = g.position(&unpose_one(p, rt));
                    widen(&mut lo, &mut hi, &q.map(f32::from));
                    let mut out = [0u8; 8];
                    for (o, x) in out.chunks_exact_mut(2).zip(q) {
                        o.copy_from_slice(&x.to_le_bytes());
                    }
                    out
                };
                if padded {
                    append_encoded(&mut self.bytes, data, encode);
                } else {
                    append_encoded(&mut self.bytes, data, |p| {
                        let b = encode(p);
                        [b[0], b[1], b[2], b[3], b[4], b[5]]
                    });
                }
            }
        }
        (lo, hi)
    }

    /// A view of `values` as little-endian u16 (each < 2¹⁶, checked by the caller).
    fn u16_view(
        &mut self,
        values: &[u32],
        target: Option<json::buffer::Target>,
    ) -> json::Index<json::buffer::View> {
        let offset = self.aligned_len();
        append_encoded(&mut self.bytes, values, |&i| (i as u16).to_le_bytes());
        self.push_view(offset, 2 * values.len(), target)
    }

    fn view(
        &mut self,
        data: &[u8],
        target: Option<json::buffer::Target>,
    ) -> json::Index<json::buffer::View> {
        self.pad();
        let offset = self.bytes.len();
        self.bytes.extend_from_slice(data);
        self.push_view(offset, data.len(), target)
    }

    /// A buffer view of `len` bytes at `offset` of the BIN chunk.
    fn push_view(
        &mut self,
        offset: usize,
        len: usize,
        target: Option<json::buffer::Target>,
    ) -> json::Index<json::buffer::View> {
        self.root.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(len),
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
        // Bounds are in the stored units: integers for an integer accessor.
        let integer = component != json::accessor::ComponentType::F32;
        let (min, max) = match bounds {
            Some((lo, hi)) if integer => (
                Some(serde_json::json!(lo.map(|x| x as i32))),
                Some(serde_json::json!(hi.map(|x| x as i32))),
            ),
            Some((lo, hi)) => (Some(serde_json::json!(lo)), Some(serde_json::json!(hi))),
            None => (None, None),
        };
        // Integer vertex data are normalised (KHR_mesh_quantization); indices are not.
        let normalized = integer && type_ != json::accessor::Type::Scalar;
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
            normalized,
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

/// The bounds of no point: every point widens them ([`widen`]).
const EMPTY_BOUNDS: ([f32; 3], [f32; 3]) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);

/// Widens per-component bounds to hold the finite point `p`. Plain
/// comparisons: the data are finite (checked upstream), and they compile to
/// min/max instructions, where `f32::min`'s NaN handling costs several times
/// more on this hot path.
#[inline]
fn widen(lo: &mut [f32; 3], hi: &mut [f32; 3], p: &[f32; 3]) {
    for k in 0..3 {
        lo[k] = if p[k] < lo[k] { p[k] } else { lo[k] };
        hi[k] = if p[k] > hi[k] { p[k] } else { hi[k] };
    }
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
struct Prepared<'a> {
    /// The rest positions (unposed unless baked, laid out).
    positions: Vec<[f32; 3]>,
    normals: Cow<'a, [[f32; 3]]>,
    uvs: Option<Cow<'a, [[f32; 2]]>>,
    triangles: Cow<'a, [[u32; 3]]>,
    /// `(name, default weight, deltas)` of the targets written (posed like
    /// the mesh: [`Prepared::unpose`] is applied as they are written).
    targets: Vec<(&'a str, f32, Cow<'a, TargetDelta>)>,
    /// `R_headᵀ`, undoing the pose of the targets, when the pose goes on the node.
    unpose: Option<Matrix3<f32>>,
    /// Names of the all-zero targets left out.
    dropped: Vec<String>,
    /// The baked texture, PNG.
    texture: Option<&'a [u8]>,
    /// The node's rotation `[x, y, z, w]`.
    rotation: Option<[f32; 4]>,
    /// The extra parts, unposed like the face.
    parts: Vec<PreparedPart<'a>>,
    /// The colour of skin parts (the photo's skin when baked), sRGB.
    skin: [u8; 3],
    /// How the vertex data are stored.
    layout: GlbLayout,
}

/// One extra part as written: a primitive of the `parts` mesh.
struct PreparedPart<'a> {
    name: &'a str,
    material: model::PartMaterial,
    /// The rest positions.
    positions: Vec<[f32; 3]>,
    normals: Cow<'a, [[f32; 3]]>,
    triangles: &'a [[u32; 3]],
    /// Deltas of the face's written targets, in their order (all parts or
    /// none), posed like the face's.
    targets: Vec<&'a TargetDelta>,
}

/// Applies `rt` to every point (no copy when there is no rotation to undo).
fn unposed<'a>(data: &'a [[f32; 3]], rt: Option<&Matrix3<f32>>) -> Cow<'a, [[f32; 3]]> {
    match rt {
        Some(rt) => Cow::Owned(
            data.iter()
                .map(|p| (rt * Vector3::from(*p)).into())
                .collect(),
        ),
        None => Cow::Borrowed(data),
    }
}

fn unpose_in_place(data: &mut [[f32; 3]], rt: Option<&Matrix3<f32>>) {
    if let Some(rt) = rt {
        for p in data {
            *p = (rt * Vector3::from(*p)).into();
        }
    }
}

/// Unposes (unless `bake_pose`), bakes the photo and lays the mesh out: the
/// rest positions `positions − Σ_t w_t · delta_t` (or the targets' own rest
/// positions) as POSITION, so that the default weights show the mesh.
fn prepare<'a>(
    mesh: &'a FaceMesh,
    baked: Option<&'a BakedTexture>,
    options: &GlbOptions,
) -> Result<Prepared<'a>, RegenError> {
    let targets = mesh.morph_targets();
    let pose = mesh.pose().filter(|_| !options.bake_pose);
    let rt: Option<Matrix3<f32>> = pose.map(|r| r.matrix().transpose().cast());
    let rt = rt.as_ref();
    let mut positions = match targets {
        Some(t) => t.rest_positions(mesh.positions()),
        None => mesh.positions().to_vec(),
    };
    unpose_in_place(&mut positions, rt);
    // NORMAL: of the targets' own rest positions, else of the mesh (the
    // shape the default weights show).
    let mut normals = match targets.and_then(crate::MorphTargets::rest) {
        Some(r) => {
            let mut n = vertex_normals(r, mesh.triangles());
            unpose_in_place(&mut n, rt);
            Cow::Owned(n)
        }
        None => unposed(mesh.normals(), rt),
    };
    let mut deltas: Vec<(&str, f32, Cow<'a, TargetDelta>)> = Vec::new();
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
            if d.is_zero() {
                dropped.push(name.clone());
            } else {
                deltas.push((name.as_str(), w, Cow::Borrowed(d)));
                kept.push(k);
            }
        }
    }
    // Parts carry the face's written targets when every part has deltas for them.
    let part_targets = !kept.is_empty()
        && mesh.parts().iter().all(|p| {
            p.deltas()
                .is_some_and(|d| kept.iter().all(|&k| k < d.len()))
        });
    let weights = targets.map_or(&[][..], crate::MorphTargets::weights);
    let parts: Vec<PreparedPart<'_>> = mesh
        .parts()
        .iter()
        .map(|p| {
            let all = p.deltas().filter(|_| part_targets);
            let mut positions = match all {
                Some(d) => crate::mesh::rest_of(p.positions(), weights, d),
                None => p.positions().to_vec(),
            };
            unpose_in_place(&mut positions, rt);
            PreparedPart {
                name: p.name(),
                material: p.material(),
                positions,
                normals: unposed(p.normals(), rt),
                triangles: p.triangles(),
                targets: all.map_or_else(Vec::new, |d| kept.iter().map(|&k| &d[k]).collect()),
            }
        })
        .collect();
    let rotation = pose.map(|r| {
        let q = UnitQuaternion::from_rotation_matrix(r);
        let q = [q.i, q.j, q.k, q.w].map(|c| c as f32);
        let n = q.iter().map(|c| c * c).sum::<f32>().sqrt();
        q.map(|c| c / n)
    });
    let skin = baked.map_or(crate::photo::DEFAULT_SKIN, |b| b.skin);
    let (uvs, triangles, texture) = match baked {
        Some(b) => {
            let n = positions.len();
            positions = b.layout.extend(&positions);
            normals = Cow::Owned(b.layout.extend(&normals));
            for (_, _, d) in &mut deltas {
                d.to_mut().extend_with_copies(n, b.layout.duplicates());
            }
            (
                Some(Cow::Borrowed(b.layout.uvs())),
                Cow::Borrowed(b.layout.triangles()),
                Some(b.png.as_slice()),
            )
        }
        None => (
            mesh.uvs().map(Cow::Borrowed),
            Cow::Borrowed(mesh.triangles()),
            None,
        ),
    };
    Ok(Prepared {
        positions,
        normals,
        uvs,
        triangles,
        targets: deltas,
        unpose: rt.copied(),
        dropped,
        texture,
        rotation,
        parts,
        skin,
        layout: options.layout,
    })
}

fn build(prep: &Prepared<'_>, mesh: &FaceMesh) -> Result<Glb, RegenError> {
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
fn build_root(prep: &Prepared<'_>, mesh: &FaceMesh) -> Result<Built, RegenError> {
    if prep.triangles.is_empty() {
        return Err(RegenError::Gltf("the mesh has no triangles".to_owned()));
    }
    let n = prep.positions.len();
    // An upper bound of the BIN chunk, so it is never reallocated (and copied):
    // positions, normals, uvs, indices, targets (at most dense), the
    // texture, the parts, alignment; and room for the header and JSON ([`finish`]).
    let target_bytes = |t: &TargetDelta, n: usize| (16 * t.indices().len()).min(12 * n) + 8;
    let parts: usize = prep
        .parts
        .iter()
        .map(|p| {
            let m = p.positions.len();
            m * 24
                + p.triangles.len() * 12
                + p.targets.iter().map(|t| target_bytes(t, m)).sum::<usize>()
                + 8
        })
        .sum();
    let capacity = n * (12 + 12 + 8)
        + prep.triangles.len() * 12
        + prep
            .targets
            .iter()
            .map(|t| target_bytes(&t.2, n))
            .sum::<usize>()
        + prep.texture.map_or(0, <[u8]>::len)
        + parts
        + 64
        + JSON_RESERVE;
    let mut bin = Bin::new(capacity);
    bin.root.asset.generator = Some(concat!("kfm-regen ", env!("CARGO_PKG_VERSION")).to_owned());
    if prep.layout == GlbLayout::Quantized {
        bin.grid = Some(grid_of(prep));
        let name = "KHR_mesh_quantization".to_owned();
        bin.root.extensions_used.push(name.clone());
        bin.root.extensions_required.push(name);
    }

    let positions = bin.positions(&prep.positions);
    let normals = bin.normals(&prep.normals);
    let texcoords = prep.uvs.as_ref().map(|uv| bin.uvs(uv));
    let targets: Vec<json::mesh::MorphTarget> = prep
        .targets
        .iter()
        .map(|(_, _, d)| morph_target(&mut bin, d, n, prep.unpose.as_ref()))
        .collect();

    let material = match prep.texture {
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

    let idx = bin.indices(&prep.triangles, n);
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
        let names: Vec<&str> = prep.targets.iter().map(|t| t.0).collect();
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
        // The grid's dequantisation (the parts node, a child, takes it too).
        scale: bin.grid.map(|g| [g.scale; 3]),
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
fn parts_mesh(bin: &mut Bin, prep: &Prepared<'_>) -> Option<json::Index<json::Mesh>> {
    if prep.parts.is_empty() {
        return None;
    }
    let mut materials: BTreeMap<&'static str, json::Index<json::Material>> = BTreeMap::new();
    let mut primitives = Vec::new();
    for part in prep.parts.iter().filter(|p| !p.triangles.is_empty()) {
        let n = part.positions.len();
        let positions = bin.positions(&part.positions);
        let normals = bin.normals(&part.normals);
        let idx = bin.indices(part.triangles, n);
        let targets: Vec<json::mesh::MorphTarget> = part
            .targets
            .iter()
            .map(|d| morph_target(bin, d, n, prep.unpose.as_ref()))
            .collect();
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
            let names: Vec<&str> = prep.targets.iter().map(|t| t.0).collect();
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

/// Room kept free in front of the BIN chunk's bytes for the GLB header and
/// the JSON chunk, so [`Glb::into_vec`] moves the bytes within one buffer
/// (a fit with 19 targets on the face and 11 parts has 33 KB of JSON).
const JSON_RESERVE: usize = 64 * 1024;

/// A finished glb in two pieces: [`Glb::head`] (the 12-byte header, the
/// JSON chunk and the BIN chunk's 8-byte header) and [`Glb::bin`] (the BIN
/// chunk's bytes, padded to 4), so that writing or hashing it needs no copy
/// of the BIN bytes; the file is `head ‖ bin`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Glb {
    head: Vec<u8>,
    bin: Vec<u8>,
}

impl Glb {
    /// The glb of a padded JSON chunk and a padded BIN chunk.
    fn new(json: &[u8], bin: Vec<u8>) -> Self {
        let total = 12 + 8 + json.len() + 8 + bin.len();
        let mut head = Vec::with_capacity(28 + json.len());
        head.extend_from_slice(b"glTF");
        for word in [2, total as u32, json.len() as u32, 0x4E4F_534A] {
            head.extend_from_slice(&u32::to_le_bytes(word));
        }
        head.extend_from_slice(json);
        // The BIN chunk's header.
        for word in [bin.len() as u32, 0x004E_4942] {
            head.extend_from_slice(&u32::to_le_bytes(word));
        }
        Self { head, bin }
    }

    /// The file's first bytes: the header, the JSON chunk and the BIN chunk's header.
    #[must_use]
    pub fn head(&self) -> &[u8] {
        &self.head
    }

    /// The BIN chunk's bytes, which follow [`Glb::head`].
    #[must_use]
    pub fn bin(&self) -> &[u8] {
        &self.bin
    }

    /// The file's length in bytes.
    #[must_use]
    pub fn len(&self) -> usize {
        self.head.len() + self.bin.len()
    }

    /// Always false: a glb has at least its header.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The glb in one buffer: the BIN bytes stay in theirs (which has room
    /// for the head, see [`JSON_RESERVE`]) and the head goes in front of them.
    #[must_use]
    pub fn into_vec(self) -> Vec<u8> {
        let mut out = self.bin;
        out.splice(0..0, self.head);
        out
    }

    /// The two pieces, `[head, bin]`.
    #[must_use]
    pub fn into_parts(self) -> [Vec<u8>; 2] {
        [self.head, self.bin]
    }

    /// Writes the glb to `w`: the head, then the BIN bytes.
    ///
    /// # Errors
    /// The writer's.
    pub fn write_to(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        w.write_all(&self.head)?;
        w.write_all(&self.bin)
    }
}

/// Pads the BIN chunk, adds the buffer and serialises the JSON.
fn finish(mut bin: Bin) -> Result<Glb, RegenError> {
    bin.pad();
    // The header's total length is a u32: the BIN chunk must leave room for the JSON.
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
    let mut json =
        json::serialize::to_vec(&bin.root).map_err(|e| RegenError::Gltf(e.to_string()))?;
    if json.len() > u32::MAX as usize / 2 {
        return Err(RegenError::Gltf(
            "the glTF JSON exceeds glb's limit".to_owned(),
        ));
    }
    // The JSON chunk is padded with spaces (glb spec).
    while json.len() % 4 != 0 {
        json.push(b' ');
    }
    Ok(Glb::new(&json, bin.bytes))
}

/// The grid holding every position and delta `prep` writes (rotation keeps
/// lengths, so the posed deltas' lengths are the written ones').
fn grid_of(prep: &Prepared<'_>) -> layout::Grid {
    let face =
        std::iter::once(&prep.positions[..]).chain(prep.targets.iter().map(|t| t.2.values()));
    let parts = prep.parts.iter().flat_map(|p| {
        std::iter::once(&p.positions[..]).chain(p.targets.iter().map(|t| t.values()))
    });
    layout::Grid::holding(face.chain(parts))
}

/// The all-zero VEC3 accessor of `n` vertices, shared by every zero target of
/// that vertex count: sparse with no buffer view and one explicit zero at
/// vertex 0 (glTF allows an accessor with neither, read as zeros, but
/// common readers such as the `gltf` crate reject it). The one index and
/// value views are shared by all vertex counts.
fn zero_accessor(bin: &mut Bin, n: usize) -> json::Index<json::Accessor> {
    use json::accessor::{ComponentType as C, Type as T};
    if let Some(&a) = bin.zeros.get(&n) {
        return a;
    }
    let (iv, vv) = match bin.zero_views {
        Some(v) => v,
        None => {
            let iv = bin.view(&[0, 0], None);
            let vv = bin.view(&[0; 12], None);
            bin.zero_views = Some((iv, vv));
            (iv, vv)
        }
    };
    let c = bin.vec3_component();
    let a = bin.accessor(
        None,
        n,
        c,
        T::Vec3,
        Some(([0.0; 3], [0.0; 3])),
        Some(sparse(1, iv, C::U16, vv)),
    );
    bin.zeros.insert(n, a);
    a
}

/// A sparse accessor's `sparse` part: `count` entries, indices of `component` in `iv`, values in `vv`.
fn sparse(
    count: usize,
    iv: json::Index<json::buffer::View>,
    component: json::accessor::ComponentType,
    vv: json::Index<json::buffer::View>,
) -> json::accessor::sparse::Sparse {
    json::accessor::sparse::Sparse {
        count: USize64::from(count),
        indices: json::accessor::sparse::Indices {
            buffer_view: iv,
            byte_offset: USize64(0),
            component_type: Valid(json::accessor::IndexComponentType(component)),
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
    }
}

/// The POSITION morph target of `delta` on `n` vertices: the shared zero
/// accessor for a zero target ([`zero_accessor`]), a sparse accessor (u16 or u32 indices and the moved vertices'
/// values) when that is smaller than dense, else dense. min/max cover every
/// value the accessor yields, the implicit zeros too.
fn morph_target(
    bin: &mut Bin,
    delta: &TargetDelta,
    n: usize,
    unpose: Option<&Matrix3<f32>>,
) -> json::mesh::MorphTarget {
    use json::accessor::{ComponentType as C, Type as T};
    let k = delta.indices().len();
    let short = n <= usize::from(u16::MAX);
    let index_bytes = if short { 2 } else { 4 };
    let (size, stride, component) = (bin.vec3_size(), bin.vec3_stride(), bin.vec3_component());
    let accessor = if k == 0 {
        zero_accessor(bin, n)
    } else if k * (index_bytes + size) + 4 < n * stride {
        let iv = if short {
            bin.u16_view(delta.indices(), None)
        } else {
            bin.view(&u32_bytes(delta.indices()), None)
        };
        let offset = bin.aligned_len();
        let (lo, hi) = bin.put_vec3(delta.values(), unpose, false);
        let vv = bin.push_view(offset, size * k, None);
        let index = if short { C::U16 } else { C::U32 };
        bin.accessor(
            None,
            n,
            component,
            T::Vec3,
            Some(with_zero(lo, hi, k < n)),
            Some(sparse(k, iv, index, vv)),
        )
    } else {
        // Dense: the moved vertices' values scattered into zeros.
        let offset = bin.aligned_len();
        bin.bytes.resize(offset + stride * n, 0);
        let (mut lo, mut hi) = EMPTY_BOUNDS;
        for (&i, v) in delta.indices().iter().zip(delta.values()) {
            let v = unpose_one(v, unpose);
            let at = offset + stride * i as usize;
            match bin.grid {
                None => {
                    widen(&mut lo, &mut hi, &v);
                    for (c, x) in v.iter().enumerate() {
                        bin.bytes[at + 4 * c..at + 4 * c + 4].copy_from_slice(&x.to_le_bytes());
                    }
                }
                Some(g) => {
                    let q = g.position(&v);
                    widen(&mut lo, &mut hi, &q.map(f32::from));
                    for (c, x) in q.iter().enumerate() {
                        bin.bytes[at + 2 * c..at + 2 * c + 2].copy_from_slice(&x.to_le_bytes());
                    }
                }
            }
        }
        let v = bin.push_view(offset, stride * n, Some(json::buffer::Target::ArrayBuffer));
        bin.strided(v, stride);
        bin.accessor(
            Some(v),
            n,
            component,
            T::Vec3,
            Some(with_zero(lo, hi, k < n)),
            None,
        )
    };
    json::mesh::MorphTarget {
        positions: Some(accessor),
        normals: None,
        tangents: None,
    }
}

/// Appends `encode(item)` of every item: staged through a small buffer on
/// the stack, so the bytes are written once (no zero fill first) and the
/// vector grows by whole slices.
fn append_encoded<T, const N: usize>(
    bytes: &mut Vec<u8>,
    items: &[T],
    mut encode: impl FnMut(&T) -> [u8; N],
) {
    const STAGE: usize = 1536;
    const { assert!(N > 0 && N <= STAGE) };
    let mut stage = [0u8; STAGE];
    bytes.reserve(N * items.len());
    for chunk in items.chunks(STAGE / N) {
        for (out, item) in stage.chunks_exact_mut(N).zip(chunk) {
            out.copy_from_slice(&encode(item));
        }
        bytes.extend_from_slice(&stage[..N * chunk.len()]);
    }
}

/// `Rᵀ·v` (or v without a rotation to undo).
#[inline]
fn unpose_one(v: &[f32; 3], rt: Option<&Matrix3<f32>>) -> [f32; 3] {
    match rt {
        Some(rt) => (rt * Vector3::from(*v)).into(),
        None => *v,
    }
}

/// Bounds widened to hold 0 when some vertices keep the implicit zero delta.
fn with_zero(mut lo: [f32; 3], mut hi: [f32; 3], implicit_zeros: bool) -> ([f32; 3], [f32; 3]) {
    if implicit_zeros {
        for c in 0..3 {
            lo[c] = lo[c].min(0.0);
            hi[c] = hi[c].max(0.0);
        }
    }
    (lo, hi)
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

#[cfg(test)]
mod tests {
    use super::*;
    use json::accessor::ComponentType as C;

    /// The index accessor's component type and the indices read back.
    fn written(vertices: usize, triangles: &[[u32; 3]]) -> (C, Vec<u32>) {
        let mut bin = Bin::new(0);
        let a = bin.indices(triangles, vertices);
        let acc = &bin.root.accessors[a.value()];
        let Valid(json::accessor::GenericComponentType(component)) = acc.component_type else {
            panic!("an invalid component type");
        };
        let view = &bin.root.buffer_views[acc.buffer_view.expect("a view").value()];
        let (offset, len) = (
            view.byte_offset.map_or(0, |o| o.0 as usize),
            view.byte_length.0 as usize,
        );
        let bytes = &bin.bytes[offset..offset + len];
        let values = match component {
            C::U16 => bytes
                .chunks_exact(2)
                .map(|b| u32::from(u16::from_le_bytes([b[0], b[1]])))
                .collect(),
            C::U32 => bytes
                .chunks_exact(4)
                .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect(),
            other => panic!("unexpected index type {other:?}"),
        };
        (component, values)
    }

    #[test]
    fn indices_are_u16_up_to_65535_vertices_and_u32_beyond() {
        // The largest u16 index glTF allows is 65 534 (65 535 is reserved).
        let small = [[0, 1, 65_534], [65_533, 2, 3]];
        assert_eq!(
            written(65_535, &small),
            (C::U16, small.as_flattened().to_vec())
        );
        let large = [[0, 65_535, 70_000], [1, 2, 3]];
        assert_eq!(
            written(70_001, &large),
            (C::U32, large.as_flattened().to_vec())
        );
    }
}
