//! The temporary files this process has open, so that a signal handler can
//! remove them, and the gate that keeps a signal from cutting a commit short.

use std::collections::BTreeSet;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, PoisonError, RwLock, RwLockReadGuard};

/// The temporary files that exist now, and whether [`remove_live_temps`] has
/// run (after which no new one may be created).
struct Live {
    paths: BTreeSet<PathBuf>,
    closed: bool,
}

static LIVE: Mutex<Live> = Mutex::new(Live {
    paths: BTreeSet::new(),
    closed: false,
});
/// Held shared by every commit (its renames) and exclusively by
/// [`remove_live_temps`], which therefore waits for commits in flight.
static GATE: RwLock<()> = RwLock::new(());

fn live() -> MutexGuard<'static, Live> {
    LIVE.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Creates a temporary file or directory at `path` with `create` and records
/// it, both under the lock [`remove_live_temps`] takes: a temporary file
/// either exists before the cleanup (and is removed by it) or is never
/// created (`io::ErrorKind::Interrupted`). Creating first and recording after
/// would leave a window in which a signal's cleanup misses a new file.
pub(crate) fn create_registered<T>(
    path: &Path,
    create: impl FnOnce(&Path) -> io::Result<T>,
) -> io::Result<T> {
    let mut live = live();
    if live.closed {
        return Err(io::Error::new(
            io::ErrorKind::Interrupted,
            "kfm is stopping (interrupted)",
        ));
    }
    let made = create(path)?;
    live.paths.insert(path.to_path_buf());
    Ok(made)
}

pub(crate) fn unregister(path: &Path) {
    live().paths.remove(path);
}

/// Shared hold on the commit gate for the duration of a commit's renames.
pub(crate) fn commit_gate() -> RwLockReadGuard<'static, ()> {
    GATE.read().unwrap_or_else(PoisonError::into_inner)
}

/// How many temporary files this process has open right now.
#[must_use]
pub fn live_temp_count() -> usize {
    live().paths.len()
}

/// Removes every temporary file this process has open, after waiting for the
/// commits in flight (so a [`crate::Transaction`] is never left half renamed
/// by a signal), and returns how many were removed. Meant for a SIGINT or
/// SIGTERM handler that exits right after: commits started later block on
/// the gate forever, temporary files can no longer be created (other
/// threads' writers fail with `io::ErrorKind::Interrupted`), and the
/// writers' own cleanup finds nothing to remove.
pub fn remove_live_temps() -> usize {
    // Keep the gate closed until the process exits.
    std::mem::forget(GATE.write().unwrap_or_else(PoisonError::into_inner));
    let paths = {
        let mut live = live();
        live.closed = true;
        std::mem::take(&mut live.paths)
    };
    paths
        .iter()
        .filter(|p| std::fs::remove_file(p).is_ok() || std::fs::remove_dir_all(p).is_ok())
        .count()
}
