//! The prepared cache: round trips, corruption, staleness, concurrent writers.
#![allow(clippy::unwrap_used)] // tests may unwrap

use std::path::Path;
use template::cache::{FORMAT_VERSION, open_cache, verify_cache, write_cache};
use template::synthetic::{SyntheticSpec, generate};
use template::{NoProgress, TemplateDb, TemplateError};

fn small() -> TemplateDb {
    generate(&SyntheticSpec::new(3, 4, 11).with_vertices(600))
}

fn assert_same(a: &TemplateDb, b: &TemplateDb) {
    assert_eq!(a.name(), b.name());
    assert_eq!(a.source(), b.source());
    assert_eq!(a.identity_names(), b.identity_names());
    assert_eq!(a.expression_names(), b.expression_names());
    assert_eq!(a.vertex_count(), b.vertex_count());
    assert_eq!(a.triangles(), b.triangles());
    assert_eq!(a.uvs(), b.uvs());
    assert_eq!(a.landmark_vertices(), b.landmark_vertices());
    assert_eq!(a.positions(), b.positions());
    assert_eq!(a.parts(), b.parts());
    for i in 0..a.identity_count() {
        for e in 0..a.expression_count() {
            assert_eq!(a.vertices(i, e), b.vertices(i, e));
            assert_eq!(a.landmarks(i, e), b.landmarks(i, e));
        }
    }
}

fn write(db: &TemplateDb, path: &Path) {
    write_cache(db, path, "test", &NoProgress).unwrap();
}

#[test]
fn round_trip_is_identical_and_mapped() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sub/db.kfmt");
    let db = small();
    write(&db, &path);
    let back = open_cache(&path).unwrap();
    assert!(back.is_memory_mapped() && !db.is_memory_mapped());
    assert_same(&db, &back);
    verify_cache(&path).unwrap();
    // A mapped database writes back to an identical file.
    let again = dir.path().join("again.kfmt");
    write(&back, &again);
    assert_eq!(
        std::fs::read(&path).unwrap(),
        std::fs::read(&again).unwrap()
    );
    // No temporary files are left behind.
    assert_eq!(
        std::fs::read_dir(dir.path().join("sub")).unwrap().count(),
        1
    );
}

/// Extra parts (format version 2) survive the round trip; a flipped byte in
/// their section is caught by the checksum.
#[test]
fn round_trip_with_parts() {
    use model::{FacePart, PartMaterial};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("parts.kfmt");
    let db = small();
    let (ni, ne) = (db.identity_count(), db.expression_count());
    let part = |name: &str, m: usize, welded| {
        FacePart::try_new(
            name.into(),
            PartMaterial::Teeth,
            m,
            vec![[0, 1, 2]],
            (0..ni * m).map(|k| [k as f32, 0.5, -1.0]).collect(),
            (0..ne * m).map(|k| [0.0, k as f32 * 0.01, 0.0]).collect(),
            welded,
        )
        .unwrap()
    };
    let db = db
        .with_parts(vec![part("a", 3, vec![]), part("b", 5, vec![(4, 7)])])
        .unwrap();
    write(&db, &path);
    let back = open_cache(&path).unwrap();
    assert_eq!(back.parts().len(), 2);
    assert_same(&db, &back);
    verify_cache(&path).unwrap();
    let mut bytes = std::fs::read(&path).unwrap();
    let n = bytes.len();
    bytes[n - 5] ^= 0x40;
    std::fs::write(&path, &bytes).unwrap();
    assert!(matches!(
        open_cache(&path),
        Err(TemplateError::CacheCorrupt { .. })
    ));
    assert_eq!(FORMAT_VERSION, 2);
}

#[test]
fn round_trip_without_uvs() {
    let db = small();
    let no_uvs = TemplateDb::from_parts(
        "x".into(),
        "y".into(),
        db.identity_names().to_vec(),
        db.expression_names().to_vec(),
        db.triangles().to_vec(),
        None,
        db.vertex_count(),
        db.positions().to_vec(),
        *db.landmark_vertices(),
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("db.kfmt");
    write(&no_uvs, &path);
    assert_same(&no_uvs, &open_cache(&path).unwrap());
}

fn corrupt_reason(path: &Path) -> String {
    match open_cache(path)
        .map(|_| ())
        .and_then(|()| verify_cache(path))
    {
        Err(TemplateError::CacheCorrupt { path: p, reason }) => {
            assert_eq!(p, path);
            reason
        }
        other => panic!("expected a corrupt cache, got {other:?}"),
    }
}

#[test]
fn every_flipped_byte_is_detected() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("db.kfmt");
    write(&small(), &path);
    let good = std::fs::read(&path).unwrap();
    // Flip one byte at many places across every section (header words that
    // only hold the checksums themselves included).
    let step = (good.len() / 211).max(1);
    let mut checked = 0;
    for at in (0..good.len())
        .step_by(step)
        .chain([8, 16, 80, 120, good.len() - 1])
    {
        let mut bad = good.clone();
        bad[at] ^= 0x20;
        std::fs::write(&path, &bad).unwrap();
        let result = open_cache(&path)
            .map(|_| ())
            .and_then(|()| verify_cache(&path));
        match result {
            Err(
                TemplateError::CacheCorrupt { .. }
                | TemplateError::CacheStale { .. }
                | TemplateError::CacheByteOrder { .. }
                | TemplateError::NotACache { .. },
            ) => {
                checked += 1;
            }
            // Padding between sections is not covered by any checksum.
            Ok(()) => assert!(
                is_padding(&good, at),
                "flip at byte {at} of {} undetected",
                good.len()
            ),
            Err(e) => panic!("flip at {at}: unexpected {e}"),
        }
    }
    assert!(checked > 150);
}

fn is_padding(file: &[u8], at: usize) -> bool {
    file[at] == 0 && at >= 128
}

#[test]
fn truncation_is_detected_without_reading_positions() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("db.kfmt");
    write(&small(), &path);
    let good = std::fs::read(&path).unwrap();
    for len in [good.len() - 1, good.len() / 2, 200, 127, 9] {
        std::fs::write(&path, &good[..len]).unwrap();
        assert!(
            matches!(open_cache(&path), Err(TemplateError::CacheCorrupt { .. })),
            "truncated to {len}"
        );
        assert!(corrupt_reason(&path).contains("bytes"));
    }
    let mut longer = good.clone();
    longer.extend_from_slice(&[0; 64]);
    std::fs::write(&path, &longer).unwrap();
    assert!(matches!(
        open_cache(&path),
        Err(TemplateError::CacheCorrupt { .. })
    ));
}

#[test]
fn stale_and_foreign_files_are_typed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("db.kfmt");
    write(&small(), &path);
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[8..16].copy_from_slice(&(FORMAT_VERSION + 1).to_ne_bytes());
    std::fs::write(&path, &bytes).unwrap();
    match open_cache(&path) {
        Err(TemplateError::CacheStale {
            found, expected, ..
        }) => assert_eq!((found, expected), (FORMAT_VERSION + 1, FORMAT_VERSION)),
        other => panic!("{other:?}"),
    }
    // Version 2^64 − 1 is a version, not a byte-order sentinel.
    bytes[8..16].copy_from_slice(&u64::MAX.to_ne_bytes());
    std::fs::write(&path, &bytes).unwrap();
    let err = open_cache(&path).unwrap_err();
    assert!(
        matches!(
            err,
            TemplateError::CacheStale {
                found: u64::MAX,
                ..
            }
        ),
        "{err:?}"
    );
    let message = err.to_string();
    assert!(
        message.contains("format 18446744073709551615") && !message.contains("byte order"),
        "{message}"
    );
    // The other byte order: the byte-order mark reads reversed.
    bytes[8..16].copy_from_slice(&FORMAT_VERSION.to_ne_bytes());
    bytes[16..24].copy_from_slice(&0x0807_0605_0403_0201u64.to_ne_bytes());
    std::fs::write(&path, &bytes).unwrap();
    let err = open_cache(&path).unwrap_err();
    assert!(
        matches!(err, TemplateError::CacheByteOrder { .. }),
        "{err:?}"
    );
    let message = err.to_string();
    assert!(
        message.contains("byte order") && message.contains("db.kfmt"),
        "{message}"
    );
    std::fs::write(&path, b"v 0 0 0\nv 1 0 0\nf 1 2 3\n this is an OBJ, not a cache, and long enough for a header.......................................................").unwrap();
    assert!(matches!(
        open_cache(&path),
        Err(TemplateError::NotACache { .. })
    ));
    std::fs::write(&path, b"# short text").unwrap();
    assert!(matches!(
        open_cache(&path),
        Err(TemplateError::NotACache { .. })
    ));
    let missing = dir.path().join("none.kfmt");
    match open_cache(&missing) {
        Err(TemplateError::Io { path, .. }) => assert_eq!(path, missing),
        other => panic!("{other:?}"),
    }
    let message = open_cache(&missing).unwrap_err().to_string();
    assert!(message.contains("none.kfmt"), "{message}");
}

#[test]
fn concurrent_writers_leave_a_valid_cache() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("db.kfmt");
    let dbs = [
        small(),
        generate(&SyntheticSpec::new(2, 5, 3).with_vertices(900)),
    ];
    std::thread::scope(|s| {
        for db in &dbs {
            let path = &path;
            s.spawn(move || {
                for _ in 0..4 {
                    write_cache(db, path, "race", &NoProgress).unwrap();
                }
            });
        }
        // Readers racing the writers see either no file or a complete one.
        s.spawn(|| {
            for _ in 0..40 {
                match open_cache(&path) {
                    Ok(db) => assert!(dbs.iter().any(|d| d.positions() == db.positions())),
                    Err(TemplateError::Io { .. }) => {}
                    Err(e) => panic!("a reader saw a broken cache: {e}"),
                }
            }
        });
    });
    verify_cache(&path).unwrap();
    let back = open_cache(&path).unwrap();
    assert!(dbs.iter().any(|d| d.positions() == back.positions()));
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        1,
        "temporary files left behind"
    );
}

#[test]
fn a_length_word_that_disagrees_is_named_as_such() {
    // The length word, not the counts, is wrong: the message used to read
    // "7369456 bytes, its header expects 7369456".
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("db.kfmt");
    write(&small(), &path);
    let mut bytes = std::fs::read(&path).unwrap();
    let len = bytes.len() as u64;
    bytes[72..80].copy_from_slice(&(len + 8).to_ne_bytes());
    std::fs::write(&path, &bytes).unwrap();
    let reason = corrupt_reason(&path);
    assert!(
        reason.contains(&format!("length word says {}", len + 8)),
        "{reason}"
    );
}

#[test]
fn r4_an_explicit_cache_truncated_in_place_during_a_run_does_not_crash() {
    // A mapped file truncated under its reader raises SIGBUS on the next page
    // touched; `load` of an explicit cache reads a private copy instead.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("db.kfmt");
    write(&small(), &path);
    let opts = template::LoadOptions::from_env().with_cache_dir(dir.path().join("cache"));
    let db = template::load(
        &template::TemplateSpec::Cache(path.clone()),
        &opts,
        &NoProgress,
    )
    .unwrap();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&path)
        .unwrap()
        .set_len(200)
        .unwrap();
    let sum: f64 = db.positions().iter().flatten().map(|&c| f64::from(c)).sum();
    assert!(sum.is_finite());
    // Opening it now is a typed error.
    assert!(matches!(
        template::load(&template::TemplateSpec::Cache(path), &opts, &NoProgress),
        Err(TemplateError::CacheCorrupt { .. })
    ));
}

#[test]
fn r5_concurrent_first_uses_build_the_cache_once() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    /// Counts the builds ("generating …" stages).
    struct Count<'a>(&'a AtomicUsize);
    impl template::Progress for Count<'_> {
        fn stage(&self, name: &str, _: u64) {
            if name.starts_with("generating") {
                self.0.fetch_add(1, Ordering::SeqCst);
            }
        }
        fn advance(&self, _: u64) {}
    }
    let dir = tempfile::tempdir().unwrap();
    let opts = template::LoadOptions::from_env().with_cache_dir(dir.path());
    let spec: template::TemplateSpec = "synthetic:30x20:4".parse().unwrap();
    let builds = AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..4 {
            s.spawn(|| {
                let db = template::load(&spec, &opts, &Count(&builds)).unwrap();
                assert_eq!(db.identity_count(), 30);
            });
        }
    });
    // flock locks are per open file, so threads exclude each other as
    // processes do: one builds, the others wait and reuse its cache.
    assert_eq!(builds.load(Ordering::SeqCst), 1);
}
