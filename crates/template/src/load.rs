//! Loading a template database by spec, through kfm's prepared cache.
//!
//! [`load`] looks for the spec's prepared cache in the cache directory
//! (`templates/<kind>-<hash>.kfmt`, the hash over the spec's identity: its
//! kind and canonical paths). The cache records a *key*: the format and
//! crate versions and what the database was built from — for files and
//! folders every input file's path, size and modification time; for the
//! default model the wheel's pinned version and sha256 and a checksum of the
//! landmark data; for synthetic specs the generator version. A cache whose
//! key matches is memory-mapped and returned; a missing, stale, damaged or
//! foreign one is rebuilt (reported as a progress stage) and written
//! atomically, so concurrent kfm processes never see a partial file.
//!
//! Building holds a lock file (`locks/<cache file>.lock` in the cache
//! directory): a second
//! process that needs the same cache waits for the first and then opens what
//! it wrote instead of building it again. Stale temporary files that killed
//! builds left in `templates/` (and `wheels/`) are removed on the way in.
//! A cache file named by the user is read into memory rather than mapped, so
//! that truncating it in place while kfm runs cannot crash kfm (SIGBUS).

use crate::cache::{
    FORMAT_VERSION, open_cache_copied, open_cache_with_key, verify_cache, verify_cache_copied,
    write_cache,
};
use crate::checksum::Checksum;
use crate::facewarehouse::facewarehouse_files;
use crate::folder::{MeshFiles, assemble, obj_folder_files};
use crate::synthetic::{GENERATOR_VERSION, try_generate};
use crate::{Progress, TemplateDb, TemplateError, TemplateSpec, anny};
use std::path::{Path, PathBuf};
use std::time::UNIX_EPOCH;

/// Where caches live and what the user passed besides the spec.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LoadOptions {
    /// kfm's cache directory (prepared caches go to `cache_dir/templates/`).
    pub cache_dir: PathBuf,
    /// The landmark index file for FaceWarehouse and OBJ folders, unless the
    /// spec names one.
    pub landmarks: Option<PathBuf>,
    /// A hand-fetched anny wheel for the default model.
    pub anny_wheel: Option<PathBuf>,
}

impl LoadOptions {
    /// The cache directory `$KFM_CACHE_DIR` when set, else the platform cache
    /// directory's `kfm` (e.g. `~/.cache/kfm`), else `.kfm-cache`; no
    /// landmark file, no wheel.
    #[must_use]
    pub fn from_env() -> Self {
        let cache_dir = std::env::var_os("KFM_CACHE_DIR")
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
            .or_else(|| dirs::cache_dir().map(|d| d.join("kfm")))
            .unwrap_or_else(|| PathBuf::from(".kfm-cache"));
        Self {
            cache_dir,
            landmarks: None,
            anny_wheel: None,
        }
    }

    /// The directories of the cache whose files kfm alone writes (prepared
    /// templates and reduced bases, wheels, lock files): no output may be
    /// written into them ([`kfm_io::OutputGuard::protect_dir`]).
    #[must_use]
    pub fn kept_dirs(&self) -> [PathBuf; 3] {
        ["templates", "wheels", "locks"].map(|sub| self.cache_dir.join(sub))
    }

    /// These options with another cache directory.
    #[must_use]
    pub fn with_cache_dir(self, cache_dir: impl Into<PathBuf>) -> Self {
        Self {
            cache_dir: cache_dir.into(),
            ..self
        }
    }
}

/// Loads the database of `spec`: from its prepared cache when that is valid
/// and current, else by building it and preparing the cache (a write failure
/// is reported as a progress stage and the built database returned anyway).
/// An explicit [`TemplateSpec::Cache`] file is opened as it is, never rebuilt.
///
/// # Errors
/// The source's errors (missing files, OBJ parse errors naming the file,
/// mismatched topologies, landmark files, the default model's download), or
/// for a `Cache` spec the typed cache errors ([`TemplateError::CacheCorrupt`],
/// [`TemplateError::CacheStale`], [`TemplateError::NotACache`]).
pub fn load(
    spec: &TemplateSpec,
    opts: &LoadOptions,
    progress: &dyn Progress,
) -> Result<TemplateDb, TemplateError> {
    if let TemplateSpec::Cache(path) = spec {
        progress.stage("opening the prepared cache", 0);
        return open_cache_copied(path);
    }
    let source = Source::resolve(spec, opts)?;
    let path = source.cache_path(opts);
    clean_cache_dir(opts);
    progress.stage("opening the prepared cache", 0);
    if let Some(db) = current(&path, &source, progress, true) {
        return Ok(db);
    }
    // One builder at a time; the others wait here and then reuse its cache.
    let lock = lock_for(&path, opts, progress);
    if lock.is_some() {
        if let Some(db) = current(&path, &source, progress, false) {
            return Ok(db);
        }
    }
    let db = source.build(opts, progress)?;
    if let Err(e) = write_and_verify(&db, &path, &source.key, progress) {
        progress.warn(&format!(
            "could not write the prepared cache, so every run rebuilds the template: {e}"
        ));
    }
    drop(lock);
    Ok(db)
}

/// The cache at `path` when it is valid and matches `source`'s key.
fn current(path: &Path, source: &Source, progress: &dyn Progress, say: bool) -> Option<TemplateDb> {
    match open_cache_with_key(path) {
        Ok((db, key)) if key == source.key => return Some(db),
        Ok(_) if say => progress.stage("the prepared cache is out of date; rebuilding it", 0),
        Err(TemplateError::Io { source: e, .. }) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) if say => progress.stage(
            &format!("the prepared cache is unusable ({e}); rebuilding it"),
            0,
        ),
        _ => {}
    }
    None
}

/// Takes `cache_dir/locks/<cache file>.lock`, waiting (and saying so) while
/// another process builds the same cache; `None` when no lock can be had (a
/// read-only cache directory: then this process builds without one).
fn lock_for(path: &Path, opts: &LoadOptions, progress: &dyn Progress) -> Option<kfm_io::LockFile> {
    let dir = opts.cache_dir.join("locks");
    let _ = std::fs::create_dir_all(&dir);
    let mut name = path.file_name()?.to_owned();
    name.push(".lock");
    let lock_path = dir.join(name);
    match kfm_io::LockFile::try_acquire(&lock_path) {
        Ok(Some(lock)) => Some(lock),
        Ok(None) => {
            progress.stage(
                "waiting for another kfm process that is building this template",
                0,
            );
            kfm_io::LockFile::acquire(&lock_path).ok()
        }
        Err(_) => None,
    }
}

/// Removes temporary files of killed builds and downloads (best effort).
fn clean_cache_dir(opts: &LoadOptions) {
    for sub in ["templates", "wheels"] {
        kfm_io::clean_stale_temps(&opts.cache_dir.join(sub), kfm_io::STALE_AGE);
    }
}

/// Called when a mesh regenerated from `spec`'s database is not finite (a
/// bit flip in the positions, which opening does not hash): fully verifies the
/// cache and, for an automatic one that fails, rebuilds it and returns the new
/// database. An explicit cache file ([`TemplateSpec::Cache`]) is never
/// rebuilt: its verification error is returned.
///
/// # Errors
/// [`TemplateError::CacheCorrupt`] for a damaged explicit cache;
/// [`TemplateError::Inconsistent`] when the cache verifies (the non-finite
/// mesh has another cause); otherwise as [`prepare`].
pub fn repair(
    spec: &TemplateSpec,
    opts: &LoadOptions,
    progress: &dyn Progress,
) -> Result<TemplateDb, TemplateError> {
    let path = match spec {
        TemplateSpec::Cache(path) => {
            verify_cache_copied(path)?;
            return Err(TemplateError::Inconsistent(format!(
                "{}: the cache verifies, yet a mesh regenerated from it is not finite",
                path.display()
            )));
        }
        _ => Source::resolve(spec, opts)?.cache_path(opts),
    };
    progress.stage("verifying the prepared cache", 0);
    match verify_cache(&path) {
        Ok(()) => Err(TemplateError::Inconsistent(format!(
            "{}: the cache verifies, yet a mesh regenerated from it is not finite",
            path.display()
        ))),
        Err(e) => {
            progress.warn(&format!("{e}; rebuilding it"));
            prepare(spec, opts, progress)
        }
    }
}

/// Every file the database of `spec` is read from: the explicit cache file,
/// or the automatic cache (whether or not it exists yet) plus the source's
/// files (OBJ meshes, `shape.bs`, the landmark index file) and the given
/// anny wheel. Outputs must not be written to any of them.
///
/// # Errors
/// As [`load`] when the spec's files cannot be listed.
pub fn input_files(spec: &TemplateSpec, opts: &LoadOptions) -> Result<Vec<PathBuf>, TemplateError> {
    if let TemplateSpec::Cache(path) = spec {
        return Ok(vec![path.clone()]);
    }
    let source = Source::resolve(spec, opts)?;
    let mut files = vec![source.cache_path(opts)];
    if let Kind::Files {
        grid, landmarks, ..
    } = &source.kind
    {
        files.extend(grid.files.iter().cloned());
        files.push(landmarks.clone());
    }
    if matches!(source.kind, Kind::Default) {
        files.extend(opts.anny_wheel.iter().cloned());
    }
    Ok(files)
}

/// Records in `guard` what no output of a command that uses `spec` may
/// replace: the files the template is read from and its prepared cache
/// ([`input_files`]) as inputs, and the directories of kfm's cache
/// ([`LoadOptions::kept_dirs`]) as protected.
///
/// # Errors
/// As [`input_files`].
pub fn protect(
    spec: &TemplateSpec,
    opts: &LoadOptions,
    guard: &mut kfm_io::OutputGuard,
) -> Result<(), TemplateError> {
    let files = input_files(spec, opts)?;
    guard.inputs(files.iter().map(PathBuf::as_path));
    for dir in opts.kept_dirs() {
        guard.protect_dir(&dir);
    }
    Ok(())
}

/// Builds the database of `spec` afresh and (re)writes its prepared cache;
/// for a [`TemplateSpec::Cache`] file, fully verifies it (positions checksum
/// included) and opens it.
///
/// # Errors
/// As [`load`], and [`TemplateError::Io`] when the cache cannot be written.
pub fn prepare(
    spec: &TemplateSpec,
    opts: &LoadOptions,
    progress: &dyn Progress,
) -> Result<TemplateDb, TemplateError> {
    if let TemplateSpec::Cache(path) = spec {
        progress.stage("verifying the prepared cache", 0);
        return verify_cache_copied(path);
    }
    let source = Source::resolve(spec, opts)?;
    let path = source.cache_path(opts);
    clean_cache_dir(opts);
    let lock = lock_for(&path, opts, progress);
    let db = source.build(opts, progress)?;
    write_and_verify(&db, &path, &source.key, progress)?;
    drop(lock);
    Ok(db)
}

/// What [`prepare_or_reuse`] did with the prepared cache.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Prepared {
    /// The cache was valid, current and fully verified, and was kept (an
    /// explicit [`TemplateSpec::Cache`] file: it verified).
    Reused,
    /// The database was built and its cache (re)written.
    Built,
}

/// Makes sure `spec`'s prepared cache exists and is valid: a cache that is
/// current and passes full verification (positions checksum included) is
/// reused; otherwise the database is built and the cache written, as by
/// [`prepare`]. Processes that prepare the same spec at once take turns on
/// the cache's lock, and each re-checks the cache once it holds the lock, so
/// the first builds and the others reuse what it wrote. For a
/// [`TemplateSpec::Cache`] file, fully verifies it.
///
/// # Errors
/// As [`prepare`].
pub fn prepare_or_reuse(
    spec: &TemplateSpec,
    opts: &LoadOptions,
    progress: &dyn Progress,
) -> Result<(TemplateDb, Prepared), TemplateError> {
    if let TemplateSpec::Cache(path) = spec {
        progress.stage("verifying the prepared cache", 0);
        return verify_cache_copied(path).map(|db| (db, Prepared::Reused));
    }
    let source = Source::resolve(spec, opts)?;
    let path = source.cache_path(opts);
    clean_cache_dir(opts);
    let lock = lock_for(&path, opts, progress);
    progress.stage("verifying the prepared cache", 0);
    if let Some(db) = current(&path, &source, progress, true) {
        match verify_cache(&path) {
            Ok(()) => return Ok((db, Prepared::Reused)),
            Err(e) => progress.stage(&format!("{e}; rebuilding it"), 0),
        }
    }
    let db = source.build(opts, progress)?;
    write_and_verify(&db, &path, &source.key, progress)?;
    drop(lock);
    Ok((db, Prepared::Built))
}

/// Where `spec`'s prepared cache lives under `opts.cache_dir` (whether or not
/// it exists yet); `None` for a [`TemplateSpec::Cache`] file.
///
/// # Errors
/// As [`load`] when the spec's files cannot be listed.
pub fn cache_path(
    spec: &TemplateSpec,
    opts: &LoadOptions,
) -> Result<Option<PathBuf>, TemplateError> {
    if matches!(spec, TemplateSpec::Cache(_)) {
        return Ok(None);
    }
    Source::resolve(spec, opts).map(|s| Some(s.cache_path(opts)))
}

fn write_and_verify(
    db: &TemplateDb,
    path: &Path,
    key: &str,
    progress: &dyn Progress,
) -> Result<(), TemplateError> {
    write_cache(db, path, key, progress)?;
    progress.stage("verifying the prepared cache", 0);
    verify_cache(path)
}

/// A resolved spec: what to build, how its cache file is named, its key.
struct Source {
    kind: Kind,
    /// Spec identity (kind, canonical paths): names the cache file.
    identity: String,
    /// Everything the database depends on: must match the cache's key.
    key: String,
}

enum Kind {
    Default,
    Synthetic(crate::synthetic::SyntheticSpec),
    Files {
        name: String,
        source: String,
        grid: MeshFiles,
        landmarks: PathBuf,
    },
}

fn canonical(p: &Path) -> Result<PathBuf, TemplateError> {
    p.canonicalize().map_err(|source| TemplateError::Io {
        path: p.to_path_buf(),
        source,
    })
}

/// Path, size and modification time of every file, hashed.
fn fingerprint(files: &[PathBuf]) -> Result<String, TemplateError> {
    let mut c = Checksum::new(0x6b66_6d2d_6669_6c65);
    for f in files {
        let m = std::fs::metadata(f).map_err(|source| TemplateError::Io {
            path: f.clone(),
            source,
        })?;
        let t = m
            .modified()
            .ok()
            .and_then(|t| t.duration_since(UNIX_EPOCH).ok())
            .map_or(0, |d| d.as_nanos());
        c.update(f.to_string_lossy().as_bytes());
        c.update(&m.len().to_le_bytes());
        c.update(&t.to_le_bytes());
    }
    Ok(format!("{:016x}", c.finish()))
}

fn landmark_file(
    root: &Path,
    given: Option<&Path>,
    opts: &LoadOptions,
) -> Result<PathBuf, TemplateError> {
    if let Some(p) = given.or(opts.landmarks.as_deref()) {
        return canonical(p);
    }
    let candidates = ["landmarks.json", "landmarks.txt"].map(|n| root.join(n));
    candidates.iter().find(|p| p.is_file()).map_or_else(
        || {
            Err(TemplateError::MissingLandmarks {
                path: root.to_path_buf(),
                hint: format!(
                    " (looked for {} and {})",
                    candidates[0].display(),
                    candidates[1].display()
                ),
            })
        },
        |p| canonical(p),
    )
}

impl Source {
    fn resolve(spec: &TemplateSpec, opts: &LoadOptions) -> Result<Self, TemplateError> {
        let crate_version = env!("CARGO_PKG_VERSION");
        let base = format!(
            "kfm-template {crate_version} format {FORMAT_VERSION} frame {}",
            crate::frame::FRAME_VERSION
        );
        match spec {
            TemplateSpec::Default => {
                let mut c = Checksum::new(0);
                c.update(anny::landmarks::LANDMARKS_JSON.as_bytes());
                Ok(Self {
                    kind: Kind::Default,
                    identity: "default".into(),
                    key: format!(
                        "{base} default {} sha256 {} model {} landmarks {:016x}",
                        anny::wheel::REQUIREMENT,
                        anny::wheel::WHEEL_SHA256,
                        anny::MODEL_VERSION,
                        c.finish()
                    ),
                })
            }
            TemplateSpec::Synthetic(s) => Ok(Self {
                kind: Kind::Synthetic(*s),
                identity: format!(
                    "synthetic-{}x{}x{}-{}",
                    s.identities, s.expressions, s.vertices, s.seed
                ),
                key: format!(
                    "{base} synthetic {s} vertices {} generator {GENERATOR_VERSION}",
                    s.vertices
                ),
            }),
            TemplateSpec::FaceWarehouse { root, landmarks }
            | TemplateSpec::ObjFolder { root, landmarks } => {
                let fw = matches!(spec, TemplateSpec::FaceWarehouse { .. });
                let root = canonical(root)?;
                let grid = if fw {
                    facewarehouse_files(&root)?
                } else {
                    obj_folder_files(&root)?
                };
                let landmarks = landmark_file(&root, landmarks.as_deref(), opts)?;
                let mut inputs = grid.files.clone();
                inputs.push(landmarks.clone());
                let label = if fw { "facewarehouse" } else { "obj" };
                let identity = format!(
                    "{label} {} landmarks {}",
                    root.display(),
                    landmarks.display()
                );
                let key = format!(
                    "{base} {identity} assembly {} files {} fingerprint {}",
                    crate::folder::ASSEMBLY_VERSION,
                    inputs.len(),
                    fingerprint(&inputs)?
                );
                let name = root
                    .file_name()
                    .map_or_else(|| label.to_owned(), |n| n.to_string_lossy().into_owned());
                let source = format!(
                    "{label}:{} (landmarks {})",
                    root.display(),
                    landmarks.display()
                );
                Ok(Self {
                    kind: Kind::Files {
                        name,
                        source,
                        grid,
                        landmarks,
                    },
                    identity,
                    key,
                })
            }
            TemplateSpec::Cache(p) => Err(TemplateError::Spec {
                spec: spec.to_string(),
                reason: format!("{} is already a cache", p.display()),
            }),
        }
    }

    fn cache_path(&self, opts: &LoadOptions) -> PathBuf {
        let mut c = Checksum::new(0x6b66_6d2d_6e61_6d65);
        c.update(self.identity.as_bytes());
        let kind = match &self.kind {
            Kind::Default => "default".to_owned(),
            Kind::Synthetic(s) => format!("synthetic-{}x{}", s.identities, s.expressions),
            Kind::Files { name, .. } => name
                .chars()
                .map(|ch| if ch.is_ascii_alphanumeric() { ch } else { '_' })
                .collect(),
        };
        opts.cache_dir
            .join("templates")
            .join(format!("{kind}-{:016x}.kfmt", c.finish()))
    }

    /// Builds the database, in the canonical head frame ([`crate::frame`]).
    fn build(
        &self,
        opts: &LoadOptions,
        progress: &dyn Progress,
    ) -> Result<TemplateDb, TemplateError> {
        let db = match &self.kind {
            Kind::Default => {
                let options = anny::AnnyOptions {
                    cache_dir: opts.cache_dir.clone(),
                    wheel: opts.anny_wheel.clone(),
                };
                anny::build(&options, progress)?
            }
            Kind::Synthetic(s) => {
                progress.stage("generating the synthetic database", 0);
                try_generate(s)?
            }
            Kind::Files {
                name,
                source,
                grid,
                landmarks,
            } => assemble(name.clone(), source.clone(), grid, landmarks, progress)?,
        };
        progress.stage("aligning the identities (canonical head frame)", 0);
        Ok(db.into_canonical_frame()?.0)
    }
}
