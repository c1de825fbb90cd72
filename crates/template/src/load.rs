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

use crate::cache::{FORMAT_VERSION, open_cache, open_cache_with_key, verify_cache, write_cache};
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
        return open_cache(path);
    }
    let source = Source::resolve(spec, opts)?;
    let path = source.cache_path(opts);
    progress.stage("opening the prepared cache", 0);
    match open_cache_with_key(&path) {
        Ok((db, key)) if key == source.key => return Ok(db),
        Ok(_) => progress.stage("the prepared cache is out of date; rebuilding it", 0),
        Err(TemplateError::Io { source: e, .. }) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => progress.stage(
            &format!("the prepared cache is unusable ({e}); rebuilding it"),
            0,
        ),
    }
    let db = source.build(opts, progress)?;
    if let Err(e) = write_and_verify(&db, &path, &source.key, progress) {
        progress.stage(&format!("could not write the prepared cache: {e}"), 0);
    }
    Ok(db)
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
        verify_cache(path)?;
        return open_cache(path);
    }
    let source = Source::resolve(spec, opts)?;
    let db = source.build(opts, progress)?;
    write_and_verify(&db, &source.cache_path(opts), &source.key, progress)?;
    Ok(db)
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
        let base = format!("kfm-template {crate_version} format {FORMAT_VERSION}");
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
                    "{base} {identity} files {} fingerprint {}",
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

    fn build(
        &self,
        opts: &LoadOptions,
        progress: &dyn Progress,
    ) -> Result<TemplateDb, TemplateError> {
        match &self.kind {
            Kind::Default => {
                let options = anny::AnnyOptions {
                    cache_dir: opts.cache_dir.clone(),
                    wheel: opts.anny_wheel.clone(),
                };
                Ok(anny::build(&options, progress)?)
            }
            Kind::Synthetic(s) => {
                progress.stage("generating the synthetic database", 0);
                try_generate(s)
            }
            Kind::Files {
                name,
                source,
                grid,
                landmarks,
            } => assemble(name.clone(), source.clone(), grid, landmarks, progress),
        }
    }
}
