//! Refusing outputs that would overwrite an input or each other.

use crate::IoError;
use std::path::{Component, Path, PathBuf};

/// The file a path names, as a comparable key: the canonical form of its
/// parent directory (symlinks, `..` and `.` resolved) joined with its file
/// name. Two paths with equal keys are the same directory entry.
///
/// When the parent does not exist (the write would fail anyway) the key is the
/// absolute path with `.` and `..` removed lexically.
#[must_use]
pub fn file_key(path: &Path) -> PathBuf {
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let normal = normalize(&absolute);
    match (normal.parent(), normal.file_name()) {
        (Some(parent), Some(name)) => parent
            .canonicalize()
            .map_or_else(|_| normal.clone(), |p| p.join(name)),
        _ => normal,
    }
}

/// `.` and `..` removed without touching the file system.
fn normalize(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            other => out.push(other),
        }
    }
    out
}

/// A file as the file system knows it: device and inode. Two names of one
/// file (a bind mount, a hard link, a path the canonical form cannot see
/// through) have one id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct FileId {
    dev: u64,
    ino: u64,
}

impl FileId {
    #[cfg(unix)]
    fn of(meta: &std::fs::Metadata) -> Self {
        use std::os::unix::fs::MetadataExt;
        Self {
            dev: meta.dev(),
            ino: meta.ino(),
        }
    }
}

/// How a file is recognised: the [`file_key`]s it is known by and, when it
/// exists, its [`FileId`].
#[derive(Debug, Clone, Default)]
struct Keys {
    paths: Vec<PathBuf>,
    id: Option<FileId>,
}

impl Keys {
    fn push(&mut self, key: PathBuf) {
        if !self.paths.contains(&key) {
            self.paths.push(key);
        }
    }

    fn meets(&self, other: &Keys) -> bool {
        self.paths.iter().any(|k| other.paths.contains(k))
            || self.id.is_some_and(|id| other.id == Some(id))
    }
}

/// The keys an input file is known by: its entry ([`file_key`]), and, when it
/// exists, the file it finally resolves to (a symlink's target) and that
/// file's id.
fn input_keys(path: &Path) -> Keys {
    let mut keys = Keys {
        paths: vec![file_key(path)],
        id: None,
    };
    if let Ok(real) = path.canonicalize() {
        keys.push(real);
    }
    #[cfg(unix)]
    {
        keys.id = std::fs::metadata(path).ok().map(|m| FileId::of(&m));
    }
    keys
}

/// The keys an output is written under: its entry and, when it exists, the
/// id of what a write replaces — the entry itself, or, for a symlink that is
/// written through (to a FIFO or device), its target.
fn output_keys(path: &Path) -> Keys {
    let mut keys = Keys {
        paths: vec![file_key(path)],
        id: None,
    };
    let through = matches!(crate::classify(path), Ok(crate::Target::Direct));
    if through {
        if let Ok(real) = path.canonicalize() {
            keys.push(real);
        }
    }
    #[cfg(unix)]
    {
        let meta = if through {
            std::fs::metadata(path)
        } else {
            std::fs::symlink_metadata(path)
        };
        // A symlink that is replaced is not the file it points to.
        keys.id = meta
            .ok()
            .filter(|m| through || !m.file_type().is_symlink())
            .map(|m| FileId::of(&m));
    }
    keys
}

/// Whether `key` (a [`file_key`]) lies inside the directory `dir` (a
/// canonical path) or one of its subdirectories.
fn is_inside(key: &Path, dir: &Path) -> bool {
    key.parent().is_some_and(|p| p.starts_with(dir))
}

/// Collects the inputs and outputs of one command and refuses, before
/// anything is written, an output that would replace an input, another
/// output, or anything in a protected directory (kfm's cache).
///
/// Files are compared by path (the canonical parent plus the file name, so
/// `sub/../x` and directory symlinks are seen through) and, for files that
/// exist, by device and inode (so a bind mount or a hard link is too).
///
/// ```
/// use kfm_io::OutputGuard;
/// use std::path::Path;
/// let mut guard = OutputGuard::new("give the outputs other names");
/// guard.input(Path::new("face.json"));
/// assert!(guard.output(Path::new("out.glb")).is_ok());
/// assert!(guard.output(Path::new("./sub/../face.json")).is_err());
/// assert!(guard.output(Path::new("out.glb")).is_err());
/// ```
#[derive(Debug, Clone)]
pub struct OutputGuard {
    hint: String,
    inputs: Vec<(PathBuf, Keys)>,
    outputs: Vec<(PathBuf, Keys)>,
    protected: Vec<(PathBuf, Vec<PathBuf>)>,
}

impl OutputGuard {
    /// An empty guard; `hint` ends every refusal ("give --out and --report other names").
    #[must_use]
    pub fn new(hint: impl Into<String>) -> Self {
        Self {
            hint: hint.into(),
            inputs: Vec::new(),
            outputs: Vec::new(),
            protected: Vec::new(),
        }
    }

    /// This guard with another hint (for a guard of shared inputs, cloned by
    /// each command that uses them).
    #[must_use]
    pub fn with_hint(mut self, hint: impl Into<String>) -> Self {
        self.hint = hint.into();
        self
    }

    /// Protects a directory: no output may be written into it or any of its
    /// subdirectories (for the directories of kfm's cache, whose files kfm
    /// alone writes). A directory that does not exist yet is protected under
    /// its lexical absolute path.
    pub fn protect_dir(&mut self, dir: &Path) -> &mut Self {
        let absolute = normalize(&std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf()));
        let mut keys = vec![absolute.clone()];
        if let Ok(real) = absolute.canonicalize() {
            if !keys.contains(&real) {
                keys.push(real);
            }
        }
        self.protected.push((dir.to_path_buf(), keys));
        self
    }

    /// Records an input (a file that is read and must not be replaced).
    pub fn input(&mut self, path: &Path) -> &mut Self {
        self.inputs.push((path.to_path_buf(), input_keys(path)));
        self
    }

    /// Records several inputs.
    pub fn inputs<'a>(&mut self, paths: impl IntoIterator<Item = &'a Path>) -> &mut Self {
        for p in paths {
            self.input(p);
        }
        self
    }

    /// Records an output, refusing it when it resolves to an input, to an
    /// output recorded before, or into a protected directory.
    ///
    /// # Errors
    /// [`IoError::OverwritesInput`], [`IoError::SameOutput`],
    /// [`IoError::InProtectedDir`].
    pub fn output(&mut self, path: &Path) -> Result<&mut Self, IoError> {
        let keys = output_keys(path);
        if let Some((input, _)) = self.inputs.iter().find(|(_, k)| k.meets(&keys)) {
            return Err(IoError::OverwritesInput {
                output: path.to_path_buf(),
                input: input.clone(),
                hint: self.hint.clone(),
            });
        }
        if let Some((dir, _)) = self.protected.iter().find(|(_, dirs)| {
            dirs.iter()
                .any(|d| keys.paths.iter().any(|k| is_inside(k, d)))
        }) {
            return Err(IoError::InProtectedDir {
                output: path.to_path_buf(),
                dir: dir.clone(),
                hint: self.hint.clone(),
            });
        }
        if let Some((first, _)) = self.outputs.iter().find(|(_, k)| k.meets(&keys)) {
            return Err(IoError::SameOutput {
                first: first.clone(),
                second: path.to_path_buf(),
                hint: self.hint.clone(),
            });
        }
        self.outputs.push((path.to_path_buf(), keys));
        Ok(self)
    }

    /// Records several outputs.
    ///
    /// # Errors
    /// As [`OutputGuard::output`].
    pub fn outputs<'a>(
        &mut self,
        paths: impl IntoIterator<Item = &'a Path>,
    ) -> Result<&mut Self, IoError> {
        for p in paths {
            self.output(p)?;
        }
        Ok(self)
    }
}
