//! Several outputs that belong together, replaced as a unit.

use crate::atomic::{Durability, Target, Temp, classify, fill_temp, parent_dir, sync_dir};
use crate::{IoError, live};
use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// A multi-file commit: every output is written to its own temporary file
/// first ([`Transaction::stage`]); [`Transaction::commit`] then renames them
/// all. When a rename fails, the outputs already renamed are put back as they
/// were (the replaced files restored from hard-linked backups, new files
/// removed), so a failure leaves every path as it was before. Dropping an
/// uncommitted transaction removes its temporary files and touches nothing.
///
/// Outputs that are FIFOs or character devices ([`Target::Direct`]) are kept
/// in memory and written in place at the start of the commit (they cannot be
/// taken back).
///
/// A process killed *during* the renames can still leave some outputs new and
/// some old; writers that need to detect that record a content hash of one
/// file in the other (kfm's fit report records its mesh's sha256).
#[derive(Debug)]
pub struct Transaction {
    durability: Durability,
    staged: Vec<Staged>,
}

#[derive(Debug)]
enum Staged {
    Temp { target: PathBuf, temp: Temp },
    Direct { target: PathBuf, bytes: Vec<u8> },
}

impl Staged {
    fn target(&self) -> &Path {
        match self {
            Self::Temp { target, .. } | Self::Direct { target, .. } => target,
        }
    }
}

impl Transaction {
    /// An empty transaction whose files are made durable as `durability` says.
    #[must_use]
    pub fn new(durability: Durability) -> Self {
        Self {
            durability,
            staged: Vec::new(),
        }
    }

    /// The targets staged so far, in order.
    pub fn targets(&self) -> impl Iterator<Item = &Path> {
        self.staged.iter().map(Staged::target)
    }

    /// Writes the future content of `path` to a temporary file (nothing at
    /// `path` changes until [`Transaction::commit`]).
    ///
    /// # Errors
    /// As [`crate::write_atomically`]; also [`IoError::Write`] when `path` was
    /// staged already.
    pub fn stage(
        &mut self,
        path: &Path,
        write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
    ) -> Result<(), IoError> {
        let fail = |source| IoError::Write {
            path: path.to_path_buf(),
            source,
        };
        if self.targets().any(|t| t == path) {
            return Err(fail(io::Error::new(
                io::ErrorKind::AlreadyExists,
                "staged twice in one commit",
            )));
        }
        let staged = match classify(path)? {
            Target::Direct => {
                let mut bytes = Vec::new();
                write(&mut bytes).map_err(fail)?;
                Staged::Direct {
                    target: path.to_path_buf(),
                    bytes,
                }
            }
            Target::Replace { permissions } => Staged::Temp {
                target: path.to_path_buf(),
                temp: fill_temp(path, permissions.as_ref(), self.durability, write)
                    .map_err(fail)?,
            },
        };
        self.staged.push(staged);
        Ok(())
    }

    /// [`Transaction::stage`] of a byte slice.
    ///
    /// # Errors
    /// As [`Transaction::stage`].
    pub fn stage_bytes(&mut self, path: &Path, bytes: &[u8]) -> Result<(), IoError> {
        self.stage(path, |w| w.write_all(bytes))
    }

    /// Puts every staged file in place and returns the paths written, in the
    /// order staged.
    ///
    /// # Errors
    /// [`IoError::Write`] naming the output that failed; then every regular
    /// output is as it was before the transaction.
    pub fn commit(self) -> Result<Vec<PathBuf>, IoError> {
        let Self { durability, staged } = self;
        let written: Vec<PathBuf> = staged.iter().map(|s| s.target().to_path_buf()).collect();
        let mut temps = Vec::new();
        for s in staged {
            match s {
                Staged::Direct { target, bytes } => {
                    crate::atomic::write_direct(&target, |w| w.write_all(&bytes)).map_err(
                        |source| IoError::Write {
                            path: target.clone(),
                            source,
                        },
                    )?;
                }
                Staged::Temp { target, temp } => temps.push((target, temp)),
            }
        }
        let gate = live::commit_gate();
        let mut done: Vec<(PathBuf, Option<Temp>)> = Vec::new();
        for (target, temp) in temps {
            // A hard-linked backup of the file about to be replaced, so that a
            // later failure can restore it (the target never disappears).
            let backup = backup_of(&target);
            if let Err(source) = temp.persist(&target) {
                drop(backup);
                drop(gate);
                restore(done);
                return Err(IoError::Write {
                    path: target,
                    source,
                });
            }
            done.push((target, backup));
        }
        drop(gate);
        let dirs: Vec<PathBuf> = {
            let mut d: Vec<PathBuf> = done.iter().map(|(t, _)| parent_dir(t)).collect();
            d.dedup();
            d
        };
        // Backups are dropped (removed) here: the commit succeeded.
        drop(done);
        if durability == Durability::Sync {
            for d in dirs {
                sync_dir(&d);
            }
        }
        Ok(written)
    }
}

/// A hard link `.kfm-XXXXXX.tmp` to `target`'s current file, or `None` when
/// there is none (or the file system cannot link: then a failed commit
/// removes the new file but cannot bring the old one back).
fn backup_of(target: &Path) -> Option<Temp> {
    let meta = fs::symlink_metadata(target).ok()?;
    if !meta.file_type().is_file() {
        return None;
    }
    // A fresh temporary name, then the link in its place.
    let temp = Temp::new_in(&parent_dir(target), None).ok()?;
    fs::remove_file(temp.path()).ok()?;
    fs::hard_link(target, temp.path()).ok()?;
    Some(temp)
}

/// Undoes the renames in `done`: backups go back, new files are removed.
fn restore(done: Vec<(PathBuf, Option<Temp>)>) {
    for (target, backup) in done.into_iter().rev() {
        match backup {
            Some(b) => {
                if b.persist(&target).is_err() {
                    // The new file stays: better than none.
                }
            }
            None => {
                let _ = fs::remove_file(&target);
            }
        }
    }
}
