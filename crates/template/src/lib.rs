//! Template face databases for kfm.
//!
//! (skeleton; the template work fills this in. [`TemplateDb`] is the contract
//! the path search and the regeneration code against.)
#![deny(missing_docs)]

mod db;
mod error;

pub use db::TemplateDb;
pub use error::TemplateError;
