//! The temporary files this process has open, so that a signal handler can
//! remove them, and the gate that keeps a signal from cutting a commit short.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, PoisonError, RwLock, RwLockReadGuard};

static LIVE: Mutex<Option<HashSet<PathBuf>>> = Mutex::new(None);
/// Held shared by every commit (its renames) and exclusively by
/// [`remove_live_temps`], which therefore waits for commits in flight.
static GATE: RwLock<()> = RwLock::new(());

fn live() -> MutexGuard<'static, Option<HashSet<PathBuf>>> {
    LIVE.lock().unwrap_or_else(PoisonError::into_inner)
}

pub(crate) fn register(path: &Path) {
    live()
        .get_or_insert_with(HashSet::new)
        .insert(path.to_path_buf());
}

pub(crate) fn unregister(path: &Path) {
    if let Some(set) = live().as_mut() {
        set.remove(path);
    }
}

/// Shared hold on the commit gate for the duration of a commit's renames.
pub(crate) fn commit_gate() -> RwLockReadGuard<'static, ()> {
    GATE.read().unwrap_or_else(PoisonError::into_inner)
}

/// How many temporary files this process has open right now.
#[must_use]
pub fn live_temp_count() -> usize {
    live().as_ref().map_or(0, HashSet::len)
}

/// Removes every temporary file this process has open, after waiting for the
/// commits in flight (so a [`crate::Transaction`] is never left half renamed
/// by a signal), and returns how many were removed. Meant for a SIGINT or
/// SIGTERM handler that exits right after: commits started later block on
/// the gate forever, and the writers' own cleanup finds nothing to remove.
pub fn remove_live_temps() -> usize {
    // Keep the gate closed until the process exits.
    std::mem::forget(GATE.write().unwrap_or_else(PoisonError::into_inner));
    let paths: Vec<PathBuf> = live()
        .as_mut()
        .map(|s| s.drain().collect())
        .unwrap_or_default();
    paths
        .iter()
        .filter(|p| std::fs::remove_file(p).is_ok() || std::fs::remove_dir_all(p).is_ok())
        .count()
}
