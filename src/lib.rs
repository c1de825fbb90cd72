//! kfm: a 3D face — identity, expression and head pose — from the 68 facial
//! landmarks of one photo.
//!
//! kfm implements the method of Lv, Wu, Wang and Zhou, "3D facial expression
//! modeling based on facial landmarks in single image" (Neurocomputing 2019):
//! the landmarks become a discrete landmark model (DLM) in Kendall shape space,
//! a template face database is searched along geodesics (PSKS) in the
//! expression, identity and rotation directions, and the mesh is regenerated
//! from the recorded path.
//!
//! This crate is a thin facade over the workspace's crates:
//!
//! | module | what |
//! |---|---|
//! | [`kendall_core`] | pre-shapes, Procrustes, Kendall distance, geodesics, exp/log, Fréchet mean |
//! | [`dlm`] | the iBUG 68-point scheme, landmark files, the DLM |
//! | [`model`] | the method-neutral contract: `Fit`, `Camera`, `FitError`, the `FaceModel` trait |
//! | [`template`] | template face databases, the default model, the prepared cache |
//! | [`psks`] | the DLM tensor, the initial search, the path search, the refinement |
//! | [`fit`](mod@fit) | fitting methods as values: `FitOptions`, `Method`, the owning `Fitter` |
//! | [`regen`] | mesh regeneration, glTF/OBJ writers, previews |
//! | [`edit`](mod@edit) | expression editing: new expression weights on a fit, the regenerated mesh, the photo re-rendered (`kfm edit`) |
//! | [`track`](mod@track) | video takes: one identity, per-frame pose and expression, smoothed curves (`Tracker`) |
//! | [`io`] | atomic writes, multi-file commits, bounded reads, output guards, locks |
//!
//! `docs/ARCHITECTURE.md` has the data flow and where each kind of change goes.
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use kfm::template::{LoadOptions, NoProgress, TemplateSpec};
//! use std::sync::Arc;
//! let template = Arc::new(kfm::template::load(&TemplateSpec::Default, &LoadOptions::from_env(), &NoProgress)?);
//! let landmarks = kfm::dlm::read_landmarks("pts.json".as_ref())?;
//! let fit = kfm::fit(&template, &landmarks, &kfm::FitOptions::default())?;
//! let mesh = kfm::regen::regenerate(&*template, &fit)?;
//! kfm::regen::write_glb("face.glb".as_ref(), &mesh, None)?;
//! # Ok(()) }
//! ```
#![deny(missing_docs)]

pub use ::edit;
pub use ::fit;
pub use ::track;
pub use dlm;
pub use kendall_core;
/// Safe file I/O: the atomic writer, commits, bounded reads, output guards.
pub use kfm_io as io;
pub use model;
pub use psks;
pub use regen;
pub use template;

pub mod arkit;
mod output;
pub mod verdict;

pub use ::fit::{FitMethod, FitOptions, Fitter, Method, fit};
pub use ::track::{Frame, Stream, Take, TrackOptions, Tracker};
pub use model::{Fit, FitError};
pub use output::{
    EXPRESSION_CONVENTION, FaceSource, FitOutputs, FitReport, MorphTargetSet, MorphTargetWeights,
    OutputError, WrittenFit, caption, write_fit,
};
pub use regen::MeshFormat;
