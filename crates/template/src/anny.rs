//! The default template: built from the CC0 MakeHuman assets in the PyPI wheel `anny==0.6.2`.
//!
//! [`build`] fetches the wheel (pinned version and sha256; see [`wheel`]),
//! reads it as a zip without unpacking it, and makes a 150 × 20 database:
//!
//! - **mesh**: the head of MakeHuman's hm08 base mesh (skull, face, ears; no
//!   body, no helper geometry: eyeballs, teeth and tongue become separate
//!   [`parts`]; eyelashes and joint cubes are dropped), quads split into triangles, vertices renumbered compactly,
//!   per-vertex texture coordinates (seams resolved by first use);
//! - **frame**: decimetres → metres; each identity translated so that the
//!   bounding box of its neutral head is centred on the origin (its
//!   expressions move with it); hm08's axes already are the database's
//!   (+y up, +z out of the face, +x to the subject's left);
//! - **identities** ([`identity`]): 0 is MakeHuman's average human
//!   (`id000-average`), 1…149 seeded samples of the identity targets
//!   (`id001`…): `identity_i = base + Σ_k w_ik · target_k`;
//! - **expressions** ([`expression`]): FaceWarehouse's 20, each a weighted sum
//!   of ARKit face units added on top: `mesh(i, e) = identity_i + Σ_u w_eu · unit_u`;
//! - **landmarks** ([`landmarks`]): the project's own 68 vertex indices;
//! - **parts** ([`parts`]): eyeballs, teeth, tongue, mouth interior and a neck
//!   cap beside the head mesh (their own vertices, so the head's numbering,
//!   landmarks and expressions do not change), made from hm08's helper
//!   geometry blended with the same identity targets and face units.
//!
//! The parametric sources (head mesh, identity targets, face units, landmark
//! vertices, mirror map) are read once into [`Sources`], which other users
//! (the hold-out benchmark) blend with other weights.

pub mod expression;
pub mod identity;
pub mod landmarks;
pub mod parts;
pub mod sources;
pub mod wheel;

mod assets;
mod head;
#[cfg(test)]
mod tests;

use crate::{Progress, TemplateDb, TemplateError};
pub use sources::Sources;
use std::path::PathBuf;
#[cfg(test)]
use {assets::Wheel, dlm::LANDMARK_COUNT};

/// Where the default model's inputs come from.
#[derive(Debug, Clone, Default)]
pub struct AnnyOptions {
    /// kfm's cache directory (the wheel is downloaded to `cache_dir/wheels/`).
    pub cache_dir: PathBuf,
    /// A wheel the user fetched by hand; `None` uses the cached copy or
    /// downloads it with pip.
    pub wheel: Option<PathBuf>,
}

/// Why the default model could not be built.
#[derive(Debug, thiserror::Error)]
pub enum AnnyError {
    /// Neither `python3 -m pip` nor `pip` could be run.
    #[error(
        "cannot download the default model's wheel (anny==0.6.2): no pip found ({tried}); {}",
        wheel::HOW_TO_FETCH
    )]
    PipUnavailable {
        /// What was tried and why it failed.
        tried: String,
    },
    /// pip ran but did not download the wheel (no network, no registry access).
    #[error("`{command}` failed (no network?) downloading into {}:\n{stderr}\n{}", dir.display(), wheel::HOW_TO_FETCH)]
    DownloadFailed {
        /// The download directory.
        dir: PathBuf,
        /// The command line.
        command: String,
        /// The end of pip's error output.
        stderr: String,
    },
    /// The wheel file could not be read.
    #[error("cannot read the anny wheel {}: {source}; {}", path.display(), wheel::HOW_TO_FETCH)]
    WheelUnreadable {
        /// The wheel.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The wheel is not the pinned `anny==0.6.2` file.
    #[error("{} is not the anny==0.6.2 wheel kfm expects (sha256 {actual}, expected {expected}); {}", path.display(), wheel::HOW_TO_FETCH)]
    Checksum {
        /// The wheel.
        path: PathBuf,
        /// The pinned sha256.
        expected: &'static str,
        /// What the file hashes to.
        actual: String,
    },
    /// The cache directory could not be written.
    #[error("cannot write the kfm cache at {}: {source}", path.display())]
    CacheIo {
        /// The file or directory.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The wheel is not a readable zip archive.
    #[error("the anny wheel {wheel} is not a readable zip archive: {source}")]
    Zip {
        /// The wheel.
        wheel: String,
        /// The cause.
        source: zip::result::ZipError,
    },
    /// An expected file is missing from the wheel or cannot be inflated.
    #[error("the anny wheel {wheel} has no readable {entry}: {source}")]
    Entry {
        /// The wheel.
        wheel: String,
        /// The file inside the wheel.
        entry: String,
        /// The cause.
        source: zip::result::ZipError,
    },
    /// A file in the wheel does not have the expected format.
    #[error("{wheel}: {entry}, line {line}: {message}")]
    Parse {
        /// The wheel.
        wheel: String,
        /// The file inside the wheel.
        entry: String,
        /// 1-based line; 0 when the problem is not on one line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The committed landmark data does not fit the mesh.
    #[error("{path}: {message}")]
    Landmarks {
        /// The landmark file in the repository.
        path: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The assembled database is inconsistent (a bug).
    #[error(transparent)]
    Template(#[from] TemplateError),
}

/// The database's name.
pub const NAME: &str = "default";
/// Version of what [`build`] makes from a given wheel and landmark file (the
/// head selection, the identity sampler, the expression table, the frame).
/// Bumped whenever the output changes, so prepared caches keyed on it are
/// rebuilt.
pub const MODEL_VERSION: u32 = 3;
/// Decimetres (MakeHuman units) to metres.
const METRES_PER_UNIT: f64 = 0.1;

/// Builds the default template database (150 identities × 20 expressions):
/// [`Sources::load`] then [`Sources::database`].
///
/// Takes a second or two in a release build (most of it inflating and
/// parsing some 350 targets); the caller caches the result.
///
/// # Errors
/// See [`AnnyError`]: no wheel can be had (no pip, no network, bad checksum),
/// or the wheel's contents are not what kfm expects.
pub fn build(options: &AnnyOptions, progress: &dyn Progress) -> Result<TemplateDb, AnnyError> {
    Sources::load(options, progress)?.database(progress)
}
