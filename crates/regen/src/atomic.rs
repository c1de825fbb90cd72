//! Atomic file output: a file appears complete under its name, or not at all.

use crate::RegenError;
use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// How durable [`write_atomically_with`] makes an output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Durability {
    /// fsync the file before the rename and the directory after it: the
    /// output survives a crash or power loss once the call returns. Costs
    /// about 10 ms per file on a typical disk.
    #[default]
    Sync,
    /// Rename without fsync: readers still never see a partial file, but a
    /// power loss shortly after may leave the old file (or none). For batch
    /// runs that write many files and can be repeated; the operating system
    /// writes them back on its own.
    NoSync,
}

/// Writes a file atomically and durably: `write` fills a temporary file in the
/// same directory as `path`, which is then flushed, synced to disk and renamed
/// onto `path` (replacing an existing file). [`Durability::Sync`] of
/// [`write_atomically_with`].
///
/// The output is buffered, so `write` may issue many small writes. Readers
/// never see a partial file: on any error (from `write`, the flush, the sync or
/// the rename) the temporary file is removed and `path` is left as it was.
///
/// # Errors
/// [`RegenError::Write`] naming `path`, when the directory does not exist or is
/// not writable, or any step above fails.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<(), RegenError> {
    write_atomically_with(path, Durability::Sync, write)
}

/// [`write_atomically`] with a choice of [`Durability`].
///
/// # Errors
/// As [`write_atomically`].
pub fn write_atomically_with(
    path: &Path,
    durability: Durability,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<(), RegenError> {
    let fail = |source: io::Error| RegenError::Write {
        path: path.to_path_buf(),
        source,
    };
    let dir = parent_dir(path);
    let name = path.file_name().ok_or_else(|| {
        fail(io::Error::new(
            io::ErrorKind::InvalidInput,
            "the path names no file",
        ))
    })?;
    // The prefix makes a stray temporary file (after a crash) recognisable.
    let mut prefix = std::ffi::OsString::from(".");
    prefix.push(name);
    prefix.push(".");
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    // Temporary files are private (0600) by default; an output gets the usual
    // 0666 less the umask, like a file written with `File::create`.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(fs::Permissions::from_mode(0o666));
    }
    let temp = builder.tempfile_in(&dir).map_err(fail)?;
    // `temp` deletes the file when dropped, so every early return below cleans up.
    {
        let mut out = BufWriter::with_capacity(1 << 16, temp.as_file());
        write(&mut out).map_err(fail)?;
        out.flush().map_err(fail)?;
    }
    if durability == Durability::Sync {
        temp.as_file().sync_all().map_err(fail)?;
    }
    temp.persist(path).map_err(|e| fail(e.error))?;
    if durability == Durability::Sync {
        sync_dir(&dir);
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically; see [`write_atomically`].
///
/// # Errors
/// As [`write_atomically`].
pub fn write_bytes_atomically(path: &Path, bytes: &[u8]) -> Result<(), RegenError> {
    write_atomically(path, |w| w.write_all(bytes))
}

fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Makes the rename durable. Best effort: some file systems refuse to open or
/// sync a directory, and the file itself is already complete and synced.
fn sync_dir(dir: &Path) {
    #[cfg(unix)]
    if let Ok(d) = fs::File::open(dir) {
        let _ = d.sync_all();
    }
    #[cfg(not(unix))]
    let _ = dir;
}

/// Removes files written earlier in a multi-file output after a later one failed.
pub(crate) fn remove_quietly(paths: &[PathBuf]) {
    for p in paths {
        let _ = fs::remove_file(p);
    }
}
