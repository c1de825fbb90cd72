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
        let mut options = std::fs::OpenOptions::new();
        options.create(true).truncate(false).write(true);
        #[cfg(unix)]
        {
            use std::os::unix::fs::OpenOptionsExt;
            // Never through a symlink (one planted in a shared cache would
            // make a root process create or lock a file elsewhere), and never
            // blocking on a FIFO planted in its place.
            let flags = rustix::fs::OFlags::NOFOLLOW | rustix::fs::OFlags::NONBLOCK;
            options.custom_flags(i32::try_from(flags.bits()).unwrap_or(0));
        }
        let file = options.open(path).map_err(|e| {
            let link = std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink());
            if link {
                fail(std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    "it is a symbolic link; a lock file must be a regular file",
                ))
            } else {
                fail(e)
            }
        })?;
        if !file.metadata().map_err(fail)?.is_file() {
            return Err(fail(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "not a regular file; a lock file must be one",
            )));
        }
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
