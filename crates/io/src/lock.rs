//! Advisory lock files.

use crate::IoError;
use std::fs::File;
use std::path::{Path, PathBuf};

/// An exclusive advisory lock (`flock`) on a lock file, released on drop or
/// when the process dies (so a killed holder never blocks the others). The
/// lock file itself stays: removing it would let two processes lock two
/// different files of one name.
#[derive(Debug)]
pub struct LockFile {
    _file: File,
    path: PathBuf,
}

impl LockFile {
    /// Locks `path` (created if missing), waiting while another process holds it.
    ///
    /// # Errors
    /// [`IoError::Lock`] when the file cannot be created or locked.
    pub fn acquire(path: &Path) -> Result<Self, IoError> {
        match Self::lock(path, true)? {
            Some(lock) => Ok(lock),
            // A blocking lock returns only once held.
            None => Err(IoError::Lock {
                path: path.to_path_buf(),
                source: std::io::Error::from(std::io::ErrorKind::WouldBlock),
            }),
        }
    }

    /// Locks `path` if no other process holds it; `Ok(None)` when one does.
    ///
    /// # Errors
    /// As [`LockFile::acquire`].
    pub fn try_acquire(path: &Path) -> Result<Option<Self>, IoError> {
        Self::lock(path, false)
    }

    fn lock(path: &Path, wait: bool) -> Result<Option<Self>, IoError> {
        let fail = |source| IoError::Lock {
            path: path.to_path_buf(),
            source,
        };
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(path)
            .map_err(fail)?;
        #[cfg(unix)]
        {
            use rustix::fs::{FlockOperation, flock};
            let op = if wait {
                FlockOperation::LockExclusive
            } else {
                FlockOperation::NonBlockingLockExclusive
            };
            loop {
                match flock(&file, op) {
                    Ok(()) => break,
                    Err(rustix::io::Errno::INTR) => {}
                    Err(rustix::io::Errno::WOULDBLOCK) if !wait => return Ok(None),
                    Err(e) => return Err(fail(e.into())),
                }
            }
        }
        #[cfg(not(unix))]
        let _ = wait;
        Ok(Some(Self {
            _file: file,
            path: path.to_path_buf(),
        }))
    }

    /// The lock file.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }
}
