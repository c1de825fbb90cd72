//! Template face databases for kfm.
//!
//! (skeleton; the template work fills this in. [`TemplateDb`] is the contract
//! the path search and the regeneration code against.)
#![deny(missing_docs)]

pub mod anny;
mod db;
mod error;
mod progress;
pub mod synthetic;

pub use db::TemplateDb;
pub use error::TemplateError;
pub use progress::{NoProgress, Progress};
