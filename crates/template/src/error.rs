//! Errors of template databases.

use std::path::PathBuf;

/// Why a template database could not be built, loaded or used.
#[derive(Debug, thiserror::Error)]
pub enum TemplateError {
    /// The parts given to [`crate::TemplateDb::from_parts`] do not fit together.
    #[error("inconsistent template database: {0}")]
    Inconsistent(String),
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A synthetic database cannot be generated.
    #[error(transparent)]
    Synthetic(#[from] crate::synthetic::SyntheticSpecError),
}
