//! Safe file I/O for kfm: the one place that creates, renames and removes files.
//!
//! - [`write_atomically`]: an output appears complete under its name or not at
//!   all (temporary file `.kfm-XXXXXX.tmp` in the same directory, flushed,
//!   optionally fsynced, renamed). The temporary name is short (15 bytes), so
//!   any name the file system accepts works; an existing file keeps its
//!   permissions; an existing FIFO or character device (or a symlink to one,
//!   such as `/dev/stdout`) is written in place, never replaced; other
//!   non-regular paths are refused.
//! - [`Transaction`]: several outputs that belong together are all staged as
//!   temporary files first and renamed at the end; when a rename fails, the
//!   files already replaced are restored.
//! - [`read_bounded`] / [`read_exact_size`]: reads of regular files with a size
//!   limit (FIFOs, devices and directories are refused before any read).
//! - [`OutputGuard`]: refuses an output that resolves (canonical parent plus
//!   file name) to an input or to another output.
//! - [`content_hash`]: the BLAKE3 hash that pairs a report with its mesh.
//! - [`LockFile`]: an advisory exclusive lock (other processes wait).
//! - [`clean_stale_temps`]: removes temporary files of kfm's own naming left
//!   by killed runs (only unlocked ones older than a minute).
//! - [`json::check_unique_keys`]: JSON with a key twice is refused (serde_json
//!   would keep the last one silently).
//! - [`remove_live_temps`]: for a signal handler — removes this process's
//!   temporary files, after any commit in flight has finished.
//!
//! Everything here is Unix-first; on other systems the special-file and lock
//! logic degrades to plain files.
#![deny(missing_docs)]

mod atomic;
mod commit;
mod digest;
mod error;
mod guard;
pub mod json;
mod live;
mod lock;
mod read;
mod stale;

pub use atomic::{
    Durability, PrivateDir, TEMP_PREFIX, TEMP_SUFFIX, Target, classify, write_atomically,
    write_bytes_atomically,
};
pub use commit::Transaction;
pub use digest::{content_hash, content_hash_of_parts};
pub use error::IoError;
pub use guard::{OutputGuard, file_key};
pub use live::{live_temp_count, remove_live_temps};
pub use lock::LockFile;
pub use read::{read_bounded, read_exact_size, read_to_string_bounded};
pub use stale::{STALE_AGE, clean_stale_temps};
