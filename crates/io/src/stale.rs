//! Removing temporary files that killed kfm runs left behind.

use crate::atomic::{TEMP_PREFIX, TEMP_SUFFIX};
use std::fs::{self, File};
use std::path::Path;
use std::time::{Duration, SystemTime};

/// A temporary file younger than this is never removed, whatever its lock
/// says (it may be between its creation and its writer's lock).
pub const STALE_AGE: Duration = Duration::from_secs(60);

/// Whether a name is one of kfm's temporary names: `.kfm-*.tmp` (today's),
/// `.kfm-template-*.tmp` (older prepared caches) and `.download-*` (older
/// wheel downloads).
fn is_kfm_temp(name: &str) -> bool {
    (name.starts_with(TEMP_PREFIX) && name.ends_with(TEMP_SUFFIX)) || name.starts_with(".download-")
}

/// Last change of the entry: the later of mtime and ctime (a hard link, a
/// write and a chmod all move ctime).
fn last_change(meta: &fs::Metadata) -> SystemTime {
    let mtime = meta.modified().unwrap_or(SystemTime::UNIX_EPOCH);
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        let ctime = u64::try_from(meta.ctime()).map_or(SystemTime::UNIX_EPOCH, |s| {
            SystemTime::UNIX_EPOCH + Duration::from_secs(s)
        });
        mtime.max(ctime)
    }
    #[cfg(not(unix))]
    mtime
}

/// Whether some live process holds the entry's lock (a writer still at work).
fn locked(path: &Path) -> bool {
    #[cfg(unix)]
    {
        use rustix::fs::{FlockOperation, flock};
        let Ok(file) = File::open(path) else {
            // Cannot look: assume it is in use.
            return true;
        };
        flock(&file, FlockOperation::NonBlockingLockExclusive).is_err()
    }
    #[cfg(not(unix))]
    {
        let _ = path;
        false
    }
}

/// Removes kfm's stale temporary files and folders directly in `dir`: those
/// named like kfm's ([`crate::TEMP_PREFIX`]…[`crate::TEMP_SUFFIX`], and the
/// older `.download-*` folders), unchanged for at least `min_age` (kfm passes
/// [`STALE_AGE`]) and not locked by a live writer. Returns how many were
/// removed. Best effort: a missing or unreadable directory removes nothing.
pub fn clean_stale_temps(dir: &Path, min_age: Duration) -> usize {
    let Ok(entries) = fs::read_dir(dir) else {
        return 0;
    };
    let now = SystemTime::now();
    let mut removed = 0;
    for entry in entries.filter_map(Result::ok) {
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        if !is_kfm_temp(name) {
            continue;
        }
        let path = entry.path();
        let Ok(meta) = fs::symlink_metadata(&path) else {
            continue;
        };
        let young = now
            .duration_since(last_change(&meta))
            .map_or(true, |age| age < min_age);
        if young || meta.file_type().is_symlink() || locked(&path) {
            continue;
        }
        let gone = if meta.is_dir() {
            fs::remove_dir_all(&path)
        } else {
            fs::remove_file(&path)
        };
        removed += usize::from(gone.is_ok());
    }
    removed
}
