//! The default template: built from the CC0 MakeHuman assets in the PyPI wheel `anny==0.6.2`.
//!
//! (skeleton: the default-model work replaces the body of [`build`].)

use crate::{Progress, TemplateDb};
use std::path::PathBuf;

/// Where the default model's inputs come from.
#[derive(Debug, Clone, Default)]
pub struct AnnyOptions {
    /// kfm's cache directory (the wheel is downloaded here).
    pub cache_dir: PathBuf,
    /// A wheel the user fetched by hand; `None` downloads it with pip.
    pub wheel: Option<PathBuf>,
}

/// Why the default model could not be built.
#[derive(Debug, thiserror::Error)]
pub enum AnnyError {
    /// Not built yet.
    #[error("the default model is not available in this build")]
    Unavailable,
}

/// Builds the default template database (150 identities × 20 expressions).
///
/// # Errors
/// See [`AnnyError`].
pub fn build(options: &AnnyOptions, progress: &dyn Progress) -> Result<TemplateDb, AnnyError> {
    let _ = (options, progress);
    Err(AnnyError::Unavailable)
}
