//! Bounded reads of regular files.

use crate::IoError;
use std::fs::File;
use std::io::Read;
use std::path::Path;

fn kind_of(t: &std::fs::FileType) -> &'static str {
    if t.is_dir() {
        return "a directory";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    "not a regular file"
}

/// Opens `path` (symlinks followed) and checks it is a regular file; returns
/// the file and its size.
fn open_regular(path: &Path) -> Result<(File, u64), IoError> {
    let read = |source| IoError::Read {
        path: path.to_path_buf(),
        source,
    };
    // The type is checked before opening: opening a FIFO for reading blocks.
    let meta = std::fs::metadata(path).map_err(read)?;
    if !meta.is_file() {
        return Err(IoError::NotAFile {
            path: path.to_path_buf(),
            kind: kind_of(&meta.file_type()),
        });
    }
    let file = File::open(path).map_err(read)?;
    // And again on the open file, in case the path was swapped in between.
    let meta = file.metadata().map_err(read)?;
    if !meta.is_file() {
        return Err(IoError::NotAFile {
            path: path.to_path_buf(),
            kind: kind_of(&meta.file_type()),
        });
    }
    Ok((file, meta.len()))
}

/// The bytes of the regular file `path`, at most `limit` of them. `what`
/// names the kind of file in errors ("a landmark file").
///
/// The size is checked on the metadata before reading and the read itself is
/// bounded, so a file that grows while it is read is refused too.
///
/// # Errors
/// [`IoError::NotAFile`] for a FIFO, device or directory (before any read),
/// [`IoError::TooLarge`], [`IoError::Read`].
pub fn read_bounded(path: &Path, limit: u64, what: &'static str) -> Result<Vec<u8>, IoError> {
    let (file, len) = open_regular(path)?;
    let too_large = |size| IoError::TooLarge {
        path: path.to_path_buf(),
        size,
        limit,
        what,
    };
    if len > limit {
        return Err(too_large(len));
    }
    let mut bytes = Vec::with_capacity(usize::try_from(len).unwrap_or(0));
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|source| IoError::Read {
            path: path.to_path_buf(),
            source,
        })?;
    if bytes.len() as u64 > limit {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

/// [`read_bounded`] of a UTF-8 text file.
///
/// # Errors
/// As [`read_bounded`], and [`IoError::Read`] with
/// [`std::io::ErrorKind::InvalidData`] naming the byte offset when the file is
/// not UTF-8.
pub fn read_to_string_bounded(
    path: &Path,
    limit: u64,
    what: &'static str,
) -> Result<String, IoError> {
    let bytes = read_bounded(path, limit, what)?;
    String::from_utf8(bytes).map_err(|e| IoError::Read {
        path: path.to_path_buf(),
        source: std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ),
        ),
    })
}

/// The bytes of the regular file `path`, which must be exactly `expected`
/// bytes long (checked before reading; the read stops one byte past it).
///
/// # Errors
/// [`IoError::NotAFile`], [`IoError::WrongSize`], [`IoError::Read`].
pub fn read_exact_size(path: &Path, expected: u64, what: &'static str) -> Result<Vec<u8>, IoError> {
    let (file, len) = open_regular(path)?;
    let wrong = |size| IoError::WrongSize {
        path: path.to_path_buf(),
        size,
        expected,
        what,
    };
    if len != expected {
        return Err(wrong(len));
    }
    let mut bytes = Vec::with_capacity(usize::try_from(expected).unwrap_or(0));
    file.take(expected.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|source| IoError::Read {
            path: path.to_path_buf(),
            source,
        })?;
    if bytes.len() as u64 != expected {
        return Err(wrong(bytes.len() as u64));
    }
    Ok(bytes)
}
