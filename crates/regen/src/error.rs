//! The error type of regeneration and of every writer.

use std::io;
use std::path::PathBuf;

/// Why a mesh could not be regenerated or an output could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RegenError {
    /// The fit's weight vectors do not match the template database.
    #[error(
        "the fit has {alpha} identity and {beta} expression weights, the template `{template}` has {identities} identities and {expressions} expressions"
    )]
    WeightCount {
        /// Template database name.
        template: String,
        /// Length of α.
        alpha: usize,
        /// Length of β.
        beta: usize,
        /// Identities of the template.
        identities: usize,
        /// Expressions of the template.
        expressions: usize,
    },
    /// The fit names identities or expressions differently from the template.
    #[error("the fit's {kind} {index} is `{fit}`, the template `{template}` calls it `{expected}`")]
    NameMismatch {
        /// `identity` or `expression`.
        kind: &'static str,
        /// Index of the first differing name.
        index: usize,
        /// The fit's name.
        fit: String,
        /// The template's name.
        expected: String,
        /// Template database name.
        template: String,
    },
    /// A template mesh (identity, expression) was asked for that the template does not have.
    #[error(
        "the template `{template}` has no mesh (identity {identity}, expression {expression}): it has identities 0..{identities} and expressions 0..{expressions}"
    )]
    MeshOutOfRange {
        /// The identity asked for.
        identity: usize,
        /// The expression asked for.
        expression: usize,
        /// Template database name.
        template: String,
        /// Identities of the template.
        identities: usize,
        /// Expressions of the template.
        expressions: usize,
    },
    /// A number of the fit is unusable (not finite, a non-positive scale, a rotation that is not one).
    #[error("invalid fit: {0}")]
    InvalidFit(String),
    /// A mesh has no camera (it was not regenerated from a fit), but the output needs one.
    #[error("the mesh has no camera (image_from_model): {0} needs a mesh regenerated from a fit")]
    NoCamera(&'static str),
    /// The photo could not be read or decoded.
    #[error("cannot read the photo {path}: {reason}")]
    Photo {
        /// The photo's path (or a description of the bytes' origin).
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// A baked texture was given for another mesh than it was baked onto.
    #[error("the baked texture is of another mesh ({0})")]
    TextureMismatch(String),
    /// A glTF asset could not be assembled (e.g. a buffer over 4 GiB).
    #[error("cannot build the glTF asset: {0}")]
    Gltf(String),
    /// An output file could not be written; nothing was left at `path`.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The output that was not written.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
}

impl From<kfm_io::IoError> for RegenError {
    /// Every failed write becomes [`RegenError::Write`] naming the output.
    fn from(e: kfm_io::IoError) -> Self {
        Self::Write {
            path: e.path().to_path_buf(),
            source: e.into_io(),
        }
    }
}
