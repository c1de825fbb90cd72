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

/// The keys an input file is known by: its entry ([`file_key`]) and, when it
/// exists, the file it finally resolves to (a symlink's target).
fn input_keys(path: &Path) -> Vec<PathBuf> {
    let mut keys = vec![file_key(path)];
    if let Ok(real) = path.canonicalize() {
        if !keys.contains(&real) {
            keys.push(real);
        }
    }
    keys
}

/// The keys an output is written under: its entry, and, when it is a
/// symlink that is written through (to a FIFO or device), its target.
fn output_keys(path: &Path) -> Vec<PathBuf> {
    let mut keys = vec![file_key(path)];
    if matches!(crate::classify(path), Ok(crate::Target::Direct)) {
        if let Ok(real) = path.canonicalize() {
            if !keys.contains(&real) {
                keys.push(real);
            }
        }
    }
    keys
}

/// Collects the inputs and outputs of one command and refuses, before
/// anything is written, an output that would replace an input or another
/// output.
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
    inputs: Vec<(PathBuf, Vec<PathBuf>)>,
    outputs: Vec<(PathBuf, Vec<PathBuf>)>,
}

impl OutputGuard {
    /// An empty guard; `hint` ends every refusal ("give --out and --report other names").
    #[must_use]
    pub fn new(hint: impl Into<String>) -> Self {
        Self {
            hint: hint.into(),
            inputs: Vec::new(),
            outputs: Vec::new(),
        }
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

    /// Records an output, refusing it when it resolves to an input or to an
    /// output recorded before.
    ///
    /// # Errors
    /// [`IoError::OverwritesInput`], [`IoError::SameOutput`].
    pub fn output(&mut self, path: &Path) -> Result<&mut Self, IoError> {
        let keys = output_keys(path);
        if let Some((input, _)) = self
            .inputs
            .iter()
            .find(|(_, k)| k.iter().any(|k| keys.contains(k)))
        {
            return Err(IoError::OverwritesInput {
                output: path.to_path_buf(),
                input: input.clone(),
                hint: self.hint.clone(),
            });
        }
        if let Some((first, _)) = self
            .outputs
            .iter()
            .find(|(_, k)| k.iter().any(|k| keys.contains(k)))
        {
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
