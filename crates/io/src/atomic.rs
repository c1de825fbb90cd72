//! The atomic writer: a file appears complete under its name, or not at all.

use crate::IoError;
use crate::live;
use std::fs::{self, File, Permissions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Start of the name of every temporary file kfm creates (`.kfm-XXXXXX.tmp`).
pub const TEMP_PREFIX: &str = ".kfm-";
/// End of the name of every temporary file kfm creates.
pub const TEMP_SUFFIX: &str = ".tmp";

/// How durable a write is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Durability {
    /// fsync the file before the rename and the directory after it: the
    /// output survives a crash or power loss once the call returns. Costs
    /// about 10 ms per file on a typical disk.
    #[default]
    Sync,
    /// Rename without fsync: readers still never see a partial file, but a
    /// power loss shortly after may leave the old file (or none). For batch
    /// runs that write many files and can be repeated.
    NoSync,
}

/// What an output path is now, and so how it is written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// Nothing there, a regular file, or a symlink (to a regular file, or
    /// dangling): a temporary file is renamed over the path (a symlink is
    /// replaced, its target left alone). `permissions` are those of the
    /// regular file being replaced, kept on the new one.
    Replace {
        /// Permissions of the file replaced; `None`: the usual 0666 less the umask.
        permissions: Option<Permissions>,
    },
    /// A FIFO or a character device (`/dev/null`, a terminal), or a symlink to
    /// one (`/dev/stdout`): written in place, never replaced. Not atomic, no fsync.
    Direct,
}

/// How `path` would be written; refuses directories, block devices and sockets.
///
/// # Errors
/// [`IoError::Unwritable`] for those, [`IoError::Write`] when the path cannot
/// be examined.
pub fn classify(path: &Path) -> Result<Target, IoError> {
    let meta = match fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            return Ok(Target::Replace { permissions: None });
        }
        Err(source) => {
            return Err(IoError::Write {
                path: path.to_path_buf(),
                source,
            });
        }
    };
    let unwritable = |kind| IoError::Unwritable {
        path: path.to_path_buf(),
        kind,
    };
    if meta.file_type().is_symlink() {
        // Replaced (never followed) unless it leads to a stream or a device.
        return match fs::metadata(path) {
            Ok(target) => match special_kind(&target.file_type()) {
                Some(Special::Stream) => Ok(Target::Direct),
                Some(Special::Refused(kind)) if kind != "a directory" => Err(unwritable(kind)),
                _ => Ok(Target::Replace { permissions: None }),
            },
            Err(_) => Ok(Target::Replace { permissions: None }),
        };
    }
    match special_kind(&meta.file_type()) {
        None => Ok(Target::Replace {
            permissions: Some(meta.permissions()),
        }),
        Some(Special::Stream) => Ok(Target::Direct),
        Some(Special::Refused(kind)) => Err(unwritable(kind)),
    }
}

enum Special {
    Stream,
    Refused(&'static str),
}

fn special_kind(t: &fs::FileType) -> Option<Special> {
    if t.is_file() {
        return None;
    }
    if t.is_dir() {
        return Some(Special::Refused("a directory"));
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() || t.is_char_device() {
            return Some(Special::Stream);
        }
        if t.is_block_device() {
            return Some(Special::Refused("a block device"));
        }
        if t.is_socket() {
            return Some(Special::Refused("a socket"));
        }
    }
    Some(Special::Refused("not a regular file"))
}

/// The builder of every temporary name: `.kfm-XXXXXX.tmp`.
fn temp_builder() -> tempfile::Builder<'static, 'static> {
    let mut builder = tempfile::Builder::new();
    builder
        .prefix(TEMP_PREFIX)
        .suffix(TEMP_SUFFIX)
        .rand_bytes(6);
    builder
}

/// An error of the `tempfile` crate without the temporary path it appends
/// ("… at path \"/d/.kfm-XXXXXX.tmp\""): messages name the user's file, not
/// kfm's temporary one.
fn without_temp_path(e: io::Error) -> io::Error {
    let kind = e.kind();
    if e.get_ref().is_none() {
        return e;
    }
    let Some(inner) = e.into_inner() else {
        return io::Error::from(kind);
    };
    match std::error::Error::source(&*inner).and_then(|s| s.downcast_ref::<io::Error>()) {
        Some(source) => match source.raw_os_error() {
            Some(code) => io::Error::from_raw_os_error(code),
            None => io::Error::new(kind, source.to_string()),
        },
        None => io::Error::new(kind, inner),
    }
}

/// A temporary file next to its target, removed on drop unless persisted.
/// Locked (advisory, exclusive) while open, so [`crate::clean_stale_temps`]
/// of another process never removes it.
#[derive(Debug)]
pub(crate) struct Temp {
    file: Option<tempfile::NamedTempFile>,
    path: PathBuf,
}

impl Temp {
    /// Creates `.kfm-XXXXXX.tmp` in `dir` with `permissions` (else 0666 less umask).
    pub(crate) fn new_in(dir: &Path, permissions: Option<&Permissions>) -> io::Result<Self> {
        let file = temp_builder()
            .make_in(dir, |path| {
                live::create_registered(path, |path| {
                    let mut options = fs::OpenOptions::new();
                    options.read(true).write(true).create_new(true);
                    #[cfg(unix)]
                    {
                        use std::os::unix::fs::OpenOptionsExt;
                        // An output gets the usual 0666 less the umask, like a
                        // file written with `File::create` (not tempfile's 0600).
                        options.mode(0o666);
                    }
                    options.open(path)
                })
            })
            .map_err(without_temp_path)?;
        let path = file.path().to_path_buf();
        let temp = Self {
            file: Some(file),
            path,
        };
        if let Some(p) = permissions {
            // Exactly the old file's mode (the umask does not apply to fchmod).
            temp.file().set_permissions(p.clone())?;
        }
        #[cfg(unix)]
        {
            // Best effort: a file system without locks still gets the age check.
            let _ = rustix::fs::flock(
                temp.file(),
                rustix::fs::FlockOperation::NonBlockingLockExclusive,
            );
        }
        Ok(temp)
    }

    #[allow(clippy::expect_used)]
    pub(crate) fn file(&self) -> &File {
        // Some until persisted, and persisting consumes self.
        self.file
            .as_ref()
            .expect("a temp file not yet persisted")
            .as_file()
    }

    pub(crate) fn path(&self) -> &Path {
        &self.path
    }

    /// Renames the temporary file onto `target`.
    pub(crate) fn persist(mut self, target: &Path) -> io::Result<()> {
        let Some(file) = self.file.take() else {
            return Err(io::Error::other("temporary file already persisted"));
        };
        match file.persist(target) {
            Ok(_) => {
                live::unregister(&self.path);
                Ok(())
            }
            Err(e) => {
                self.file = Some(e.file);
                Err(e.error)
            }
        }
    }
}

impl Drop for Temp {
    fn drop(&mut self) {
        // NamedTempFile removes the file itself.
        drop(self.file.take());
        live::unregister(&self.path);
    }
}

pub(crate) fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Makes a rename durable. Best effort: some file systems refuse to open or
/// sync a directory, and the file itself is already complete and synced.
pub(crate) fn sync_dir(dir: &Path) {
    #[cfg(unix)]
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    #[cfg(not(unix))]
    let _ = dir;
}

/// Fills a new temporary file for `path` with `write` (buffered), flushed and,
/// for [`Durability::Sync`], fsynced.
pub(crate) fn fill_temp(
    path: &Path,
    permissions: Option<&Permissions>,
    durability: Durability,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> io::Result<Temp> {
    if path.file_name().is_none() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "the path names no file",
        ));
    }
    let temp = Temp::new_in(&parent_dir(path), permissions)?;
    {
        let mut out = BufWriter::with_capacity(1 << 16, temp.file());
        write(&mut out)?;
        out.flush()?;
    }
    if durability == Durability::Sync {
        temp.file().sync_all()?;
    }
    Ok(temp)
}

/// Writes into an existing FIFO or character device.
pub(crate) fn write_direct(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> io::Result<()> {
    let file = fs::OpenOptions::new().write(true).open(path)?;
    let mut out = BufWriter::with_capacity(1 << 16, file);
    write(&mut out)?;
    out.flush()
}

/// Writes a file atomically: `write` fills a temporary file `.kfm-XXXXXX.tmp`
/// in the same directory as `path`, which is flushed, synced to disk (for
/// [`Durability::Sync`]) and renamed onto `path`. See [`Target`] for what an
/// existing path becomes: a regular file is replaced and its permissions kept;
/// a FIFO or character device is written in place.
///
/// The output is buffered, so `write` may issue many small writes. Readers
/// never see a partial file: on any error the temporary file is removed and
/// `path` is left as it was.
///
/// # Errors
/// [`IoError::Write`] naming `path` (never the temporary file) when the
/// directory does not exist or is not writable, or any step fails;
/// [`IoError::Unwritable`] when `path` is a directory, block device or socket.
pub fn write_atomically(
    path: &Path,
    durability: Durability,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<(), IoError> {
    let fail = |source| IoError::Write {
        path: path.to_path_buf(),
        source,
    };
    match classify(path)? {
        Target::Direct => write_direct(path, write).map_err(fail),
        Target::Replace { permissions } => {
            let temp = fill_temp(path, permissions.as_ref(), durability, write).map_err(fail)?;
            {
                let _gate = live::commit_gate();
                temp.persist(path).map_err(fail)?;
            }
            if durability == Durability::Sync {
                sync_dir(&parent_dir(path));
            }
            Ok(())
        }
    }
}

/// Writes `bytes` to `path` atomically; see [`write_atomically`].
///
/// # Errors
/// As [`write_atomically`].
pub fn write_bytes_atomically(
    path: &Path,
    durability: Durability,
    bytes: &[u8],
) -> Result<(), IoError> {
    write_atomically(path, durability, |w| w.write_all(bytes))
}

/// A private temporary directory `.kfm-XXXXXX.tmp` inside another, locked
/// while it exists (so [`crate::clean_stale_temps`] leaves it alone) and
/// removed with its contents on drop — or by [`crate::remove_live_temps`].
#[derive(Debug)]
pub struct PrivateDir {
    path: PathBuf,
    _lock: Option<File>,
}

impl PrivateDir {
    /// Creates the directory (mode 0700) in `parent`.
    ///
    /// # Errors
    /// [`IoError::Write`] naming `parent`.
    pub fn new_in(parent: &Path) -> Result<Self, IoError> {
        let made = temp_builder().make_in(parent, |path| {
            live::create_registered(path, |path| {
                let mut builder = fs::DirBuilder::new();
                #[cfg(unix)]
                {
                    use std::os::unix::fs::DirBuilderExt;
                    builder.mode(0o700);
                }
                builder.create(path)
            })
        });
        // The directory is removed by this type's drop, not as a file.
        let path = made
            .and_then(|named| named.keep().map_err(|e| e.error))
            .map(|((), path)| path)
            .map_err(|source| IoError::Write {
                path: parent.to_path_buf(),
                source: without_temp_path(source),
            })?;
        let lock = File::open(&path).ok();
        #[cfg(unix)]
        if let Some(f) = &lock {
            let _ = rustix::fs::flock(f, rustix::fs::FlockOperation::NonBlockingLockExclusive);
        }
        Ok(Self { path, _lock: lock })
    }

    /// The directory.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for PrivateDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.path);
        live::unregister(&self.path);
    }
}
