//! Models built from a template, kept between processes.
//!
//! A method whose model takes longer to build than to read (a PCA of every
//! template mesh, a Tucker core) builds it once per template and stores it
//! beside the prepared template cache, in `cache_dir/templates/`, written
//! atomically (`kfm_io::write_bytes_atomically`) while holding
//! `cache_dir/locks/<file>.lock`, so that processes started together build it
//! once and the others read it. A missing, unwritable or damaged cache only
//! costs the build: the model is then built in memory, as without a cache.
//!
//! # The stored file
//!
//! [`store`] writes any `serde` model as
//!
//! | bytes | holds |
//! |---|---|
//! | 8 | the magic `KFMMODEL` |
//! | 8 | [`FORMAT_VERSION`], little-endian |
//! | 32 | the key: BLAKE3 of the model's kind and version, the template and the options ([`ModelKey`]) |
//! | 8 | the payload's length, little-endian |
//! | 32 | BLAKE3 of the payload |
//! | … | the payload: the model in `bincode` (little-endian, fixed-width integers) |
//!
//! and [`load`] accepts it only when the magic, the version, the key, the
//! length (so truncation is always caught) and the payload's hash all match,
//! the payload decodes to exactly its length, and the model passes the
//! caller's own check (for example that every value is finite). This is what
//! the prepared template cache checks of its own file, and more: the whole
//! payload is hashed, since a baseline's model is a few megabytes.
//!
//! The key hashes every landmark coordinate of every template mesh (not only
//! a fingerprint of them), so a template that changed in any landmark, count
//! or name gets another file, and a builder whose output changes for the same
//! options must bump its own model version ([`ModelKey::new`]).

use model::FitError;
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};
use template::TemplateDb;

/// The version of the stored file's layout (not of the models in it).
pub const FORMAT_VERSION: u64 = 1;

/// The magic that starts a stored model.
const MAGIC: &[u8; 8] = b"KFMMODEL";

/// The largest model file read back (the baselines' are a few megabytes).
const MAX_MODEL_BYTES: u64 = 1 << 30;

/// The bytes before the payload: magic, version, key, length, hash.
const HEADER_BYTES: usize = 8 + 8 + 32 + 8 + 32;

/// Where a model built from a template is kept between processes.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelCache {
    /// For a template opened from a prepared cache (memory-mapped): the
    /// template cache's directory, `template::LoadOptions::from_env().cache_dir`
    /// (`KFM_CACHE_DIR`, else the platform cache). In-memory templates
    /// (synthetic, hand-built) are not cached.
    #[default]
    Auto,
    /// This cache directory (the model goes to `DIR/templates/`, locks to `DIR/locks/`).
    Dir(PathBuf),
    /// Always build.
    Off,
}

impl ModelCache {
    /// The cache directory for models of `db`, or `None` when they are not
    /// cached (`Off`, or `Auto` with an in-memory template).
    #[must_use]
    pub fn dir_for(&self, db: &TemplateDb) -> Option<PathBuf> {
        match self {
            Self::Off => None,
            Self::Dir(d) => Some(d.clone()),
            Self::Auto if db.is_memory_mapped() => {
                Some(template::LoadOptions::from_env().cache_dir)
            }
            Self::Auto => None,
        }
    }
}

/// What a stored model was built from: its kind, the builder's version, the
/// template and the options, hashed (BLAKE3).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModelKey([u8; 32]);

impl ModelKey {
    /// The key of the `kind` model (`version`: bump it when the builder's
    /// output changes for the same inputs) of `db` built with `options`
    /// (hashed as their JSON).
    #[must_use]
    pub fn new(kind: &str, version: u32, db: &TemplateDb, options: &impl Serialize) -> Self {
        let mut h = blake3::Hasher::new();
        let mut field = |bytes: &[u8]| {
            h.update(&(bytes.len() as u64).to_le_bytes());
            h.update(bytes);
        };
        field(kind.as_bytes());
        field(&version.to_le_bytes());
        field(db.name().as_bytes());
        for n in [
            db.identity_count(),
            db.expression_count(),
            db.vertex_count(),
            db.triangles().len(),
        ] {
            field(&(n as u64).to_le_bytes());
        }
        let landmark_vertices: Vec<u8> = db
            .landmark_vertices()
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        field(&landmark_vertices);
        // A derived Serialize of plain option fields into JSON cannot fail.
        field(
            serde_json::to_string(options)
                .unwrap_or_default()
                .as_bytes(),
        );
        let mut coordinates = Vec::with_capacity(68 * 3 * 8);
        for i in 0..db.identity_count() {
            for e in 0..db.expression_count() {
                coordinates.clear();
                for p in db.landmarks(i, e) {
                    for c in p {
                        coordinates.extend_from_slice(&c.to_le_bytes());
                    }
                }
                h.update(&coordinates);
            }
        }
        Self(*h.finalize().as_bytes())
    }

    /// The file a model with this key is stored in under `dir`:
    /// `dir/templates/<kind>-<template name>-<key>.kfmm`.
    #[must_use]
    pub fn file(&self, dir: &Path, kind: &str, db: &TemplateDb) -> PathBuf {
        let key: String = self.0[..8].iter().map(|b| format!("{b:02x}")).collect();
        dir.join("templates")
            .join(format!("{kind}-{}-{key}.{EXTENSION}", file_name_part(db)))
    }
}

/// The template's name as part of a file name: ASCII letters and digits,
/// anything else `_`, at most 40 characters.
pub(crate) fn file_name_part(db: &TemplateDb) -> String {
    db.name()
        .chars()
        .map(|ch| if ch.is_ascii_alphanumeric() { ch } else { '_' })
        .take(40)
        .collect()
}

/// The extension of stored models.
pub const EXTENSION: &str = "kfmm";

/// `model` as a stored file with `key` (see the module docs).
///
/// # Errors
/// When `bincode` cannot encode the model (a map with non-string keys, for
/// one; the models stored here have none).
pub fn store<T: Serialize>(key: &ModelKey, model: &T) -> Result<Vec<u8>, bincode::Error> {
    let payload = bincode::serialize(model)?;
    let mut bytes = Vec::with_capacity(HEADER_BYTES + payload.len());
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    bytes.extend_from_slice(&key.0);
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(blake3::hash(&payload).as_bytes());
    bytes.extend_from_slice(&payload);
    Ok(bytes)
}

/// The model stored in `bytes` with `key`, or `None` when the bytes are not
/// such a file (another format, another key, truncated, damaged; see the
/// module docs).
#[must_use]
pub fn load<T: DeserializeOwned>(key: &ModelKey, bytes: &[u8]) -> Option<T> {
    let (header, payload) = bytes.split_at_checked(HEADER_BYTES)?;
    let (magic, rest) = header.split_at(8);
    let (version, rest) = rest.split_at(8);
    let (stored_key, rest) = rest.split_at(32);
    let (length, hash) = rest.split_at(8);
    let word = |b: &[u8]| b.try_into().ok().map(u64::from_le_bytes);
    let intact = magic == MAGIC
        && word(version)? == FORMAT_VERSION
        && stored_key == key.0
        && word(length)? == payload.len() as u64
        && hash == blake3::hash(payload).as_bytes();
    if !intact {
        return None;
    }
    let mut reader = payload;
    let model = bincode::deserialize_from(&mut reader).ok()?;
    reader.is_empty().then_some(model)
}

/// The model of `db` in `cache`'s directory when it holds a current one that
/// passes `usable`; otherwise built by `build` and stored there (best effort,
/// under the file's lock), then returned.
///
/// # Errors
/// Only `build`'s: a cache that cannot be read or written costs the build.
pub fn cached<T, B>(
    cache: &ModelCache,
    kind: &str,
    key: &ModelKey,
    db: &TemplateDb,
    usable: impl Fn(&T) -> bool,
    build: B,
) -> Result<T, FitError>
where
    T: Serialize + DeserializeOwned,
    B: FnOnce() -> Result<T, FitError>,
{
    let Some(dir) = cache.dir_for(db) else {
        return build();
    };
    let path = key.file(&dir, kind, db);
    let read = || {
        let bytes = kfm_io::read_bounded(&path, MAX_MODEL_BYTES, "stored model").ok()?;
        load::<T>(key, &bytes).filter(|m| usable(m))
    };
    load_or_build(&dir, &path, read, build, |m| {
        if usable(m) { store(key, m).ok() } else { None }
    })
}

/// The one way a cached model is read or built: `read` the file; failing
/// that, take its lock (others wait), `read` again (another process may have
/// written it meanwhile), and failing that `build`, write what `encode` gives
/// (nothing for a model that must not be stored) atomically, and release the
/// lock.
///
/// # Errors
/// Only `build`'s.
pub(crate) fn load_or_build<T>(
    dir: &Path,
    path: &Path,
    read: impl Fn() -> Option<T>,
    build: impl FnOnce() -> Result<T, FitError>,
    encode: impl FnOnce(&T) -> Option<Vec<u8>>,
) -> Result<T, FitError> {
    if let Some(m) = read() {
        return Ok(m);
    }
    // One builder at a time: the others wait and then read its file.
    let lock = path.file_name().and_then(|name| {
        let locks = dir.join("locks");
        std::fs::create_dir_all(&locks).ok()?;
        let mut name = name.to_owned();
        name.push(".lock");
        kfm_io::LockFile::acquire(&locks.join(name)).ok()
    });
    if lock.is_some() {
        if let Some(m) = read() {
            return Ok(m);
        }
    }
    let model = build()?;
    if let Some(bytes) = encode(&model) {
        if let Some(parent) = path.parent() {
            let _ = std::fs::create_dir_all(parent);
        }
        // Best effort: an unwritable cache only costs the next process the build.
        let _ = kfm_io::write_bytes_atomically(path, kfm_io::Durability::NoSync, &bytes);
    }
    drop(lock);
    Ok(model)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    struct Toy {
        values: Vec<f64>,
        name: String,
    }

    fn db() -> TemplateDb {
        template::synthetic::generate(&template::synthetic::SyntheticSpec::new(3, 2, 1))
    }

    fn toy() -> Toy {
        Toy {
            values: vec![1.0, -0.5, f64::MIN_POSITIVE, 1e300],
            name: "toy".into(),
        }
    }

    #[test]
    fn a_stored_model_loads_back_exactly() {
        let key = ModelKey::new("toy", 1, &db(), &1u32);
        let bytes = store(&key, &toy()).expect("store");
        assert_eq!(load::<Toy>(&key, &bytes), Some(toy()));
    }

    #[test]
    fn every_damage_is_refused() {
        let db = db();
        let key = ModelKey::new("toy", 1, &db, &1u32);
        let bytes = store(&key, &toy()).expect("store");
        // Truncated anywhere, or any byte flipped: never a model.
        for cut in 0..bytes.len() {
            assert_eq!(load::<Toy>(&key, &bytes[..cut]), None, "cut at {cut}");
        }
        for at in 0..bytes.len() {
            let mut b = bytes.clone();
            b[at] ^= 0x10;
            assert_eq!(load::<Toy>(&key, &b), None, "byte {at} flipped");
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert_eq!(load::<Toy>(&key, &longer), None, "a byte appended");
    }

    #[test]
    fn the_key_sees_the_kind_version_options_and_template() {
        let a = db();
        let b = template::synthetic::generate(&template::synthetic::SyntheticSpec::new(3, 2, 99));
        let key = ModelKey::new("toy", 1, &a, &1u32);
        assert_eq!(key, ModelKey::new("toy", 1, &a, &1u32));
        for other in [
            ModelKey::new("other", 1, &a, &1u32),
            ModelKey::new("toy", 2, &a, &1u32),
            ModelKey::new("toy", 1, &a, &2u32),
            ModelKey::new("toy", 1, &b, &1u32),
        ] {
            assert_ne!(key, other);
            let bytes = store(&other, &toy()).expect("store");
            assert_eq!(load::<Toy>(&key, &bytes), None);
        }
    }

    #[test]
    fn the_cache_builds_once_then_reads_and_rebuilds_a_damaged_file() {
        let dir = tempfile::tempdir().expect("tempdir");
        let db = db();
        let cache = ModelCache::Dir(dir.path().to_owned());
        let key = ModelKey::new("toy", 1, &db, &1u32);
        let builds = std::cell::Cell::new(0);
        let get = || {
            cached(
                &cache,
                "toy",
                &key,
                &db,
                |_: &Toy| true,
                || {
                    builds.set(builds.get() + 1);
                    Ok(toy())
                },
            )
            .expect("model")
        };
        assert_eq!(get(), toy());
        assert_eq!(get(), toy());
        assert_eq!(builds.get(), 1, "the second process reads the file");
        let path = key.file(dir.path(), "toy", &db);
        let mut bytes = std::fs::read(&path).expect("stored");
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        std::fs::write(&path, &bytes).expect("damage");
        assert_eq!(get(), toy());
        assert_eq!(builds.get(), 2, "a damaged file is rebuilt");
        assert_eq!(get(), toy());
        assert_eq!(builds.get(), 2, "and the rebuilt one is read");
    }

    #[test]
    fn an_unusable_model_is_built_but_never_stored() {
        let dir = tempfile::tempdir().expect("tempdir");
        let db = db();
        let cache = ModelCache::Dir(dir.path().to_owned());
        let key = ModelKey::new("toy", 1, &db, &1u32);
        let m = cached(&cache, "toy", &key, &db, |_: &Toy| false, || Ok(toy())).expect("model");
        assert_eq!(m, toy());
        assert!(!key.file(dir.path(), "toy", &db).exists());
    }

    #[test]
    fn off_and_in_memory_templates_always_build() {
        let db = db();
        assert_eq!(ModelCache::Off.dir_for(&db), None);
        assert_eq!(
            ModelCache::Auto.dir_for(&db),
            None,
            "synthetic is in memory"
        );
    }
}
