//! Template specs and loading through kfm's prepared cache.
#![allow(clippy::unwrap_used)] // tests may unwrap

use std::path::Path;
use std::sync::Mutex;
use template::synthetic::SyntheticSpec;
use template::{
    LoadOptions, NoProgress, Progress, TemplateError, TemplateSpec, cache_path, load, prepare,
};

#[derive(Default)]
struct Stages(Mutex<Vec<String>>);

impl Progress for Stages {
    fn stage(&self, name: &str, _total: u64) {
        self.0.lock().unwrap().push(name.to_owned());
    }
    fn advance(&self, _n: u64) {}
}

impl Stages {
    fn any(&self, needle: &str) -> bool {
        self.0.lock().unwrap().iter().any(|s| s.contains(needle))
    }
}

fn opts(dir: &Path) -> LoadOptions {
    LoadOptions {
        cache_dir: dir.to_path_buf(),
        landmarks: None,
        anny_wheel: None,
    }
}

fn small() -> TemplateSpec {
    TemplateSpec::Synthetic(SyntheticSpec::new(2, 3, 5).with_vertices(500))
}

#[test]
fn specs_parse_and_display() {
    assert_eq!(
        TemplateSpec::parse("default").unwrap(),
        TemplateSpec::Default
    );
    assert_eq!(
        TemplateSpec::parse("synthetic:150x20:7").unwrap(),
        TemplateSpec::Synthetic(SyntheticSpec::new(150, 20, 7))
    );
    assert_eq!(
        "synthetic:150x20:7"
            .parse::<TemplateSpec>()
            .unwrap()
            .to_string(),
        "synthetic:150x20:7"
    );
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("db.kfmt");
    std::fs::write(&file, b"x").unwrap();
    let fw = dir.path().join("fw");
    std::fs::create_dir_all(fw.join("Tester_1")).unwrap();
    let objs = dir.path().join("objs");
    std::fs::create_dir_all(objs.join("alice")).unwrap();
    for (text, expect) in [
        (
            file.to_str().unwrap().to_owned(),
            TemplateSpec::Cache(file.clone()),
        ),
        (
            fw.to_str().unwrap().to_owned(),
            TemplateSpec::FaceWarehouse {
                root: fw.clone(),
                landmarks: None,
            },
        ),
        (
            objs.to_str().unwrap().to_owned(),
            TemplateSpec::ObjFolder {
                root: objs.clone(),
                landmarks: None,
            },
        ),
        (
            format!("obj:{}", fw.display()),
            TemplateSpec::ObjFolder {
                root: fw.clone(),
                landmarks: None,
            },
        ),
    ] {
        let spec = TemplateSpec::parse(&text).unwrap();
        assert_eq!(spec, expect, "{text}");
        assert_eq!(TemplateSpec::parse(&spec.to_string()).unwrap(), spec);
    }
    for bad in [
        "",
        "synthetic:0",
        "synthetic:1x",
        "/nonexistent/kfm/template",
    ] {
        let e = TemplateSpec::parse(bad).unwrap_err();
        assert!(matches!(e, TemplateError::Spec { .. }), "{bad}: {e}");
    }
    assert!(
        TemplateSpec::parse("/nonexistent/kfm/template")
            .unwrap_err()
            .to_string()
            .contains("/nonexistent/kfm/template")
    );
}

#[test]
fn synthetic_specs_are_cached_and_mapped_on_the_second_load() {
    let dir = tempfile::tempdir().unwrap();
    let o = opts(dir.path());
    let first = load(&small(), &o, &NoProgress).unwrap();
    assert!(!first.is_memory_mapped());
    let path = cache_path(&small(), &o).unwrap().unwrap();
    assert!(path.starts_with(dir.path()) && path.is_file());
    let stages = Stages::default();
    let second = load(&small(), &o, &stages).unwrap();
    assert!(second.is_memory_mapped());
    assert!(!stages.any("generating"), "{:?}", stages.0.lock().unwrap());
    assert_eq!(first.positions(), second.positions());
    assert_eq!(first.name(), second.name());
    // Another spec gets another file.
    let other = TemplateSpec::Synthetic(SyntheticSpec::new(2, 3, 6).with_vertices(500));
    assert_ne!(cache_path(&other, &o).unwrap().unwrap(), path);
    assert_eq!(
        cache_path(&TemplateSpec::Cache(path.clone()), &o).unwrap(),
        None
    );
    // The prepared cache also loads as an explicit cache spec.
    let explicit = load(&TemplateSpec::Cache(path), &o, &NoProgress).unwrap();
    assert_eq!(explicit.positions(), first.positions());
}

#[test]
fn damaged_own_caches_are_rebuilt_but_explicit_ones_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let o = opts(dir.path());
    let good = load(&small(), &o, &NoProgress).unwrap();
    let path = cache_path(&small(), &o).unwrap().unwrap();
    for damage in [0usize, 1, 2] {
        let mut bytes = std::fs::read(&path).unwrap();
        match damage {
            0 => bytes.truncate(bytes.len() - 10),
            1 => bytes[200] ^= 1,
            _ => bytes[8] ^= 1, // format version
        }
        std::fs::write(&path, &bytes).unwrap();
        let e = load(&TemplateSpec::Cache(path.clone()), &o, &NoProgress).unwrap_err();
        assert!(
            matches!(
                e,
                TemplateError::CacheCorrupt { .. } | TemplateError::CacheStale { .. }
            ),
            "{e}"
        );
        assert!(e.to_string().contains(path.to_str().unwrap()));
        let stages = Stages::default();
        let db = load(&small(), &o, &stages).unwrap();
        assert!(
            stages.any("rebuilding"),
            "damage {damage}: {:?}",
            stages.0.lock().unwrap()
        );
        assert_eq!(db.positions(), good.positions());
        // And the rebuilt cache is good again.
        assert!(
            load(&TemplateSpec::Cache(path.clone()), &o, &NoProgress)
                .unwrap()
                .is_memory_mapped()
        );
    }
}

#[test]
fn a_changed_source_makes_the_cache_stale() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("objs");
    let grid = |k: f32| {
        let mut s = String::new();
        for r in 0..9 {
            for c in 0..9 {
                s += &format!("v {} {} {}\n", c as f32 * 0.02, r as f32 * 0.02, k);
            }
        }
        for r in 0..8 {
            for c in 0..8 {
                let v = |r: usize, c: usize| r * 9 + c + 1;
                s += &format!(
                    "f {} {} {} {}\n",
                    v(r, c),
                    v(r, c + 1),
                    v(r + 1, c + 1),
                    v(r + 1, c)
                );
            }
        }
        s
    };
    std::fs::create_dir_all(root.join("a")).unwrap();
    std::fs::write(root.join("a/neutral.obj"), grid(0.0)).unwrap();
    std::fs::write(
        root.join("landmarks.txt"),
        (0..68).map(|k| format!("{k}\n")).collect::<String>(),
    )
    .unwrap();
    let spec = TemplateSpec::parse(root.to_str().unwrap()).unwrap();
    let o = opts(&dir.path().join("cache"));
    load(&spec, &o, &NoProgress).unwrap();
    assert!(load(&spec, &o, &NoProgress).unwrap().is_memory_mapped());
    // Rewrite one mesh (new size, so the change shows even with coarse mtimes).
    std::fs::write(root.join("a/neutral.obj"), grid(0.25) + "# edited\n").unwrap();
    let stages = Stages::default();
    let db = load(&spec, &o, &stages).unwrap();
    assert!(stages.any("out of date"), "{:?}", stages.0.lock().unwrap());
    assert!(!db.is_memory_mapped());
    assert!(
        db.vertices(0, 0).iter().all(|p| p[2] == 0.0),
        "centred on its box"
    );
}

#[test]
fn concurrent_prepares_leave_a_valid_cache() {
    let dir = tempfile::tempdir().unwrap();
    let o = opts(dir.path());
    let spec = TemplateSpec::Synthetic(SyntheticSpec::new(3, 6, 1).with_vertices(2000));
    let dbs: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..3)
            .map(|_| s.spawn(|| prepare(&spec, &o, &NoProgress).unwrap()))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let path = cache_path(&spec, &o).unwrap().unwrap();
    let mapped = prepare(&TemplateSpec::Cache(path.clone()), &o, &NoProgress).unwrap();
    assert!(dbs.iter().all(|d| d.positions() == mapped.positions()));
    let files: Vec<_> = std::fs::read_dir(path.parent().unwrap()).unwrap().collect();
    assert_eq!(files.len(), 1, "temporary files left behind: {files:?}");
}

#[test]
fn prepare_or_reuse_builds_once_and_then_reuses_even_when_concurrent() {
    use template::{Prepared, prepare_or_reuse};
    let dir = tempfile::tempdir().unwrap();
    let o = opts(dir.path());
    let spec = TemplateSpec::Synthetic(SyntheticSpec::new(3, 6, 2).with_vertices(2000));
    let outcomes: Vec<Prepared> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..3)
            .map(|_| s.spawn(|| prepare_or_reuse(&spec, &o, &NoProgress).unwrap().1))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let built = outcomes.iter().filter(|p| **p == Prepared::Built).count();
    assert_eq!(built, 1, "{outcomes:?}");
    let (_, again) = prepare_or_reuse(&spec, &o, &NoProgress).unwrap();
    assert_eq!(again, Prepared::Reused);
    // A damaged cache is rebuilt, not reused.
    let path = cache_path(&spec, &o).unwrap().unwrap();
    let mut bytes = std::fs::read(&path).unwrap();
    // Inside the positions, which only full verification hashes.
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x55;
    std::fs::write(&path, &bytes).unwrap();
    let (_, after) = prepare_or_reuse(&spec, &o, &NoProgress).unwrap();
    assert_eq!(after, Prepared::Built);
}

#[test]
fn the_default_model_error_is_wrapped() {
    let dir = tempfile::tempdir().unwrap();
    let wheel = dir.path().join("not-a-wheel.whl");
    std::fs::write(&wheel, b"not a wheel").unwrap();
    let o = LoadOptions {
        anny_wheel: Some(wheel),
        ..opts(dir.path())
    };
    let e = load(&TemplateSpec::Default, &o, &NoProgress).unwrap_err();
    assert!(matches!(e, TemplateError::DefaultModel(_)), "{e}");
}

/// Two kfm processes preparing the same cache at once: this test re-runs its
/// own binary twice as children (marked by an environment variable), each
/// preparing the spec into a shared cache directory, then checks the result.
#[test]
fn concurrent_prepares_from_two_processes() {
    let spec = TemplateSpec::Synthetic(SyntheticSpec::new(4, 8, 2).with_vertices(3000));
    if let Some(dir) = std::env::var_os("KFM_TEMPLATE_TEST_CHILD") {
        let db = prepare(&spec, &opts(Path::new(&dir)), &NoProgress).unwrap();
        assert_eq!(db.identity_count(), 4);
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let exe = std::env::current_exe().unwrap();
    let children: Vec<_> = (0..2)
        .map(|_| {
            std::process::Command::new(&exe)
                .args([
                    "--exact",
                    "concurrent_prepares_from_two_processes",
                    "--test-threads",
                    "1",
                ])
                .env("KFM_TEMPLATE_TEST_CHILD", dir.path())
                .stdout(std::process::Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    for mut c in children {
        assert!(c.wait().unwrap().success());
    }
    let o = opts(dir.path());
    let path = cache_path(&spec, &o).unwrap().unwrap();
    let db = prepare(&TemplateSpec::Cache(path.clone()), &o, &NoProgress).unwrap();
    assert_eq!(
        db.positions(),
        template::synthetic::generate(&SyntheticSpec::new(4, 8, 2).with_vertices(3000))
            .into_canonical_frame()
            .unwrap()
            .0
            .positions()
    );
    assert_eq!(
        std::fs::read_dir(path.parent().unwrap()).unwrap().count(),
        1
    );
}
