//! The hold-out benchmark of kfm: faces made from the default model's own
//! parametric sources (anny's identity targets and face units,
//! [`template::anny::Sources`]) but outside its 150 × 20 template, with
//! known pose, camera and 3D landmarks, and method-neutral metrics.
//!
//! - [`Generator`] makes seeded faces ([`Face`]): new random identities and
//!   sparse mixes of the 52 ARKit face units, poses yaw ±60°, pitch ±30°,
//!   roll ±30°, half in weak and half in true perspective, 1.5 % IOD noise,
//!   and jaw points in two variants ([`Jaw`]): fixed vertices, and the outline
//!   a detector reports ([`silhouette`]);
//! - [`metrics`] scores any method's output given as plain arrays: pose
//!   error (convention-free, after a frame offset calibrated on frontal
//!   faces), 3D landmark error after similarity alignment, 2D NME; and
//!   [`Table`] summarises them per method, jaw variant and yaw range as
//!   markdown or JSON;
//! - [`crossmodel`] reads faces of another face model from files (the
//!   shared Surrey Face Model set's layout) and scores the rotation a method
//!   *reports*, beside where its fitted face points;
//! - [`distortion`] is the paper's Fig. 7 (landmarks displaced by up to 5 mm
//!   on the face) and [`plot`] draws its figures as PNG and SVG.
//!
//! ```no_run
//! # fn demo() -> Result<(), holdout::HoldoutError> {
//! use holdout::{Generator, HoldoutConfig, Jaw};
//! let options = template::anny::AnnyOptions::default();
//! let generator = Generator::load(&options, HoldoutConfig::default(), &template::NoProgress)?;
//! let face = generator.face(0)?;
//! let input: &dlm::Landmarks = face.landmarks(Jaw::Outline);
//! # let _ = input; Ok(()) }
//! ```
#![deny(missing_docs)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

mod config;
pub mod crossmodel;
pub mod distortion;
mod error;
pub mod generator;
pub mod metrics;
pub mod plot;
pub mod run;
pub mod silhouette;
mod table;
pub mod take;

pub use config::HoldoutConfig;
pub use error::HoldoutError;
pub use generator::{Camera, Face, Generator, Jaw, Pose, Projection, Recipe, Scene};
pub use metrics::{Estimate, FrameOffset, Score};
pub use table::{Row, Summary, Table, markdown_cell};
pub use take::{Motion, TakeConfig};
