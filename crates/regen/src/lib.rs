//! Mesh regeneration from a kfm fit (Section 5.2 and Algorithm 2 of the paper),
//! posing into the photo's camera frame, texture projection from the photo, and
//! the writers: binary glTF, OBJ and preview pictures, all written atomically.
//!
//! ```text
//! model::Fit (α, β, camera) + model::FaceModel ──► regenerate ──► FaceMesh (posed, normals, morph targets)
//!                                               ├─► write_glb / write_obj (+ photo)
//!                                               └─► write_preview (the same texture and parts, two views)
//! ```
//!
//! The math of regeneration and the camera are in [`mod@mesh`]; how a photo
//! becomes a texture in [`photo`]; the glTF layout in [`glb`].
#![deny(missing_docs)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod bake;
mod error;
mod font;
mod format;
pub mod glb;
pub mod mask;
pub mod mesh;
pub mod obj;
pub mod photo;
pub mod preview;
mod raster;
pub mod render;

pub use error::RegenError;
pub use format::{MeshFormat, ParseMeshFormatError};
pub use glb::{
    Animation, Glb, GlbLayout, GlbOptions, ParseGlbLayoutError, animated_glb_bytes,
    animated_glb_with, glb_bytes, glb_bytes_with, glb_with, glb_with_texture, write_animated_glb,
    write_glb, write_glb_with, write_mesh_glb,
};
/// How durable a write is (every writer goes through [`kfm_io`]).
pub use kfm_io::Durability;
pub use mesh::{
    FaceMesh, ImageFromModel, MAX_BLEND_GAIN, MorphTargets, PartMesh, RegenOptions, TargetDelta,
    ZERO_DELTA, image_from_model, project, project_with, regenerate, regenerate_with,
    vertex_normals,
};
pub use obj::{obj_files, obj_files_with_texture, obj_side_files, write_obj, write_obj_with};
pub use photo::{Photo, PhotoFormat, PhotoProjection, project_photo};
pub use preview::{PreviewInput, preview, write_preview};
