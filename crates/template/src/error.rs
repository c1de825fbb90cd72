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
    /// A file could not be read or written safely: not a regular file, over
    /// its size limit, or an I/O failure of kfm's atomic writer (see
    /// [`kfm_io::IoError`]; [`kfm_io::IoError::is_bad_input`] tells the user's
    /// fault from the system's).
    #[error(transparent)]
    File(#[from] kfm_io::IoError),
    /// The file is not a kfm prepared cache (wrong magic bytes).
    #[error("{}: not a kfm prepared template cache", path.display())]
    NotACache {
        /// The file.
        path: PathBuf,
    },
    /// The cache was written by another version of kfm's cache format; it
    /// must be prepared again.
    #[error("{}: prepared template cache of format {found}, this kfm reads format {expected}; prepare it again", path.display())]
    CacheStale {
        /// The file.
        path: PathBuf,
        /// The format version found.
        found: u64,
        /// The format version this build reads and writes.
        expected: u64,
    },
    /// The cache was written on a machine of the other byte order.
    #[error("{}: prepared template cache written on a machine of the other byte order; prepare it again", path.display())]
    CacheByteOrder {
        /// The file.
        path: PathBuf,
    },
    /// The cache is damaged: truncated, a checksum mismatch, or contents
    /// that contradict its header.
    #[error("{}: corrupt prepared template cache: {reason}; prepare it again", path.display())]
    CacheCorrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A landmark index file cannot be used.
    #[error("{}: landmark index file: {reason}", path.display())]
    LandmarkFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A template source needs a landmark index file and none was given.
    #[error("{}: no landmark index file: pass one (a JSON array of 68 vertex indices, or one index per line){hint}", path.display())]
    MissingLandmarks {
        /// The database root.
        path: PathBuf,
        /// Where kfm looked.
        hint: String,
    },
    /// An OBJ file cannot be parsed (or a FaceWarehouse `shape.bs`, with line 0).
    #[error("{}{}: {reason}", path.display(), line_suffix(*line))]
    Obj {
        /// The file.
        path: PathBuf,
        /// The line (1-based; 0 for the whole file).
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A mesh's topology differs from the database's first mesh.
    #[error("{}: topology differs from {}: {reason}", path.display(), reference.display())]
    Topology {
        /// The mismatching file.
        path: PathBuf,
        /// The first mesh, which defines the topology.
        reference: PathBuf,
        /// How it differs.
        reason: String,
    },
    /// An expected file or folder is missing, or a folder holds no meshes.
    #[error("{}: {reason}", path.display())]
    Missing {
        /// The missing (or empty) path.
        path: PathBuf,
        /// What was expected.
        reason: String,
    },
    /// A template spec cannot be parsed.
    #[error("template `{spec}`: {reason}")]
    Spec {
        /// The text given.
        spec: String,
        /// What is wrong.
        reason: String,
    },
    /// The default model cannot be built.
    #[error("default template: {0}")]
    DefaultModel(#[source] Box<crate::anny::AnnyError>),
    /// A synthetic database cannot be generated.
    #[error(transparent)]
    Synthetic(#[from] crate::synthetic::SyntheticSpecError),
}

impl From<crate::anny::AnnyError> for TemplateError {
    fn from(e: crate::anny::AnnyError) -> Self {
        Self::DefaultModel(Box::new(e))
    }
}

/// `:LINE` for a line number, nothing for 0 (the whole file).
fn line_suffix(line: usize) -> String {
    if line == 0 {
        String::new()
    } else {
        format!(":{line}")
    }
}
