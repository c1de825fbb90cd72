//! The error type of every function of this crate.

use std::io;
use std::path::{Path, PathBuf};

/// Why a file could not be written, read, locked or guarded. Every variant
/// names the file the user gave (never a temporary file).
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// An output could not be written; the path holds what it held before.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The output.
        path: PathBuf,
        /// The cause.
        #[source]
        source: io::Error,
    },
    /// An output path exists and is something kfm neither replaces nor
    /// writes into (a directory, a block device, a socket).
    #[error("cannot write {}: it is {kind}, not a file", path.display())]
    Unwritable {
        /// The output.
        path: PathBuf,
        /// What it is ("a directory", "a block device", "a socket").
        kind: &'static str,
    },
    /// A file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: io::Error,
    },
    /// An input is not a regular file (a FIFO, a device, a directory), so
    /// reading it could block or never end.
    #[error("{}: not a regular file (it is {kind})", path.display())]
    NotAFile {
        /// The file.
        path: PathBuf,
        /// What it is.
        kind: &'static str,
    },
    /// An input is larger than the limit for its kind.
    #[error("{}: {size} bytes, over the limit of {limit} bytes for {what}", path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size (or the bytes read before giving up).
        size: u64,
        /// The limit.
        limit: u64,
        /// What kind of file it was read as.
        what: &'static str,
    },
    /// An input whose exact size is known has another size.
    #[error("{}: {size} bytes, expected exactly {expected} for {what}", path.display())]
    WrongSize {
        /// The file.
        path: PathBuf,
        /// Its size.
        size: u64,
        /// The size it must have.
        expected: u64,
        /// What kind of file it was read as.
        what: &'static str,
    },
    /// An output would overwrite an input.
    #[error("{}: an output would overwrite the input {}; {hint}", output.display(), input.display())]
    OverwritesInput {
        /// The output as given.
        output: PathBuf,
        /// The input as given.
        input: PathBuf,
        /// What to do instead.
        hint: String,
    },
    /// Two outputs resolve to the same file.
    #[error("{} and {}: two outputs would be written to one file; {hint}", first.display(), second.display())]
    SameOutput {
        /// The first output as given.
        first: PathBuf,
        /// The second output as given.
        second: PathBuf,
        /// What to do instead.
        hint: String,
    },
    /// An output would be written into a directory whose files kfm alone
    /// writes (its cache of prepared templates, wheels and locks).
    #[error("{}: an output would be written into kfm's cache directory {}; {hint}", output.display(), dir.display())]
    InProtectedDir {
        /// The output as given.
        output: PathBuf,
        /// The protected directory.
        dir: PathBuf,
        /// What to do instead.
        hint: String,
    },
    /// A lock file could not be created or locked.
    #[error("cannot lock {}: {source}", path.display())]
    Lock {
        /// The lock file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: io::Error,
    },
}

impl IoError {
    /// The file the error is about (for [`IoError::OverwritesInput`] the
    /// output, for [`IoError::SameOutput`] the second output).
    #[must_use]
    pub fn path(&self) -> &Path {
        match self {
            Self::Write { path, .. }
            | Self::Unwritable { path, .. }
            | Self::Read { path, .. }
            | Self::NotAFile { path, .. }
            | Self::TooLarge { path, .. }
            | Self::WrongSize { path, .. }
            | Self::Lock { path, .. } => path,
            Self::OverwritesInput { output, .. } | Self::InProtectedDir { output, .. } => output,
            Self::SameOutput { second, .. } => second,
        }
    }

    /// Whether the user's input is at fault (a wrong kind of file, too large,
    /// an output naming an input) rather than the system (permissions, a full
    /// disk, a missing directory).
    #[must_use]
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            Self::Unwritable { .. }
                | Self::NotAFile { .. }
                | Self::TooLarge { .. }
                | Self::WrongSize { .. }
                | Self::OverwritesInput { .. }
                | Self::InProtectedDir { .. }
                | Self::SameOutput { .. }
        )
    }

    /// The error as a plain [`io::Error`] (kind kept where there is one; the
    /// message without the path), for callers whose error type holds a path
    /// and an `io::Error`.
    #[must_use]
    pub fn into_io(self) -> io::Error {
        match self {
            Self::Write { source, .. } | Self::Read { source, .. } | Self::Lock { source, .. } => {
                source
            }
            Self::Unwritable { kind, .. } => io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("it is {kind}, not a file"),
            ),
            other => {
                let text = other.to_string();
                let path = other.path().display().to_string();
                let text = text
                    .strip_prefix(&format!("{path}: "))
                    .map_or(text.clone(), str::to_owned);
                io::Error::new(io::ErrorKind::InvalidInput, text)
            }
        }
    }
}
