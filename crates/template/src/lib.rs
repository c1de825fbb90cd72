//! Template face databases for kfm: meshes in correspondence (one topology),
//! organised as identity × expression, with the vertex of each of the 68 iBUG
//! landmarks ([`TemplateDb`]).
//!
//! Sources ([`TemplateSpec`]): the default CC0 model ([`anny`]), FaceWarehouse
//! as distributed ([`facewarehouse`]), any folder of OBJ files
//! `identity/expression.obj` ([`obj`], [`landmark_file`]) and a seeded
//! synthetic database of any size ([`synthetic`]). [`load()`] builds a source
//! once and keeps it as a prepared cache ([`cache`]) that later loads map in
//! milliseconds.
#![deny(missing_docs)]

pub mod anny;
pub mod cache;
mod checksum;
mod db;
mod error;
pub mod facewarehouse;
mod folder;
pub mod frame;
pub mod landmark_file;
mod load;
pub mod obj;
mod progress;
pub mod rng;
mod spec;
pub mod synthetic;

pub use db::TemplateDb;
pub use error::TemplateError;
pub use load::{
    LoadOptions, Prepared, cache_path, input_files, load, prepare, prepare_or_reuse, protect,
    repair,
};
pub use progress::{NoProgress, Progress};
pub use spec::TemplateSpec;
