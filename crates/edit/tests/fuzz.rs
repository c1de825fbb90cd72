//! Fuzz target of the fit-report parser (`edit::read_fit`, the reader of
//! `kfm edit --fit` and `--expression-of`): random bytes, byte mutations and
//! truncations of a valid report, and JSON-level mutations (a key given
//! twice, values of the wrong type or out of range) must give `Ok` or a typed
//! error naming the file — never a panic.
//!
//! `KFM_FUZZ_CASES` sets the cases per target (default 64, so that
//! `cargo test` stays quick); `.ci/run` runs them with many more.
#![allow(clippy::unwrap_used)]

use edit::EditError;
use proptest::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

fn cases() -> u32 {
    std::env::var("KFM_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(64)
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: cases(),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// A valid report: the example face fitted on a small synthetic template,
/// serialised as `kfm fit --report` writes its `model::Fit`.
fn report() -> &'static str {
    static REPORT: OnceLock<String> = OnceLock::new();
    REPORT.get_or_init(|| {
        let spec: template::synthetic::SyntheticSpec = "4x6:5".parse().unwrap();
        let db = Arc::new(template::synthetic::generate(&spec));
        let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/astronaut.json");
        let landmarks = dlm::read_landmarks(&example).unwrap();
        let fit = fit::fit(&db, &landmarks, &fit::FitOptions::default()).unwrap();
        serde_json::to_string_pretty(&fit).unwrap()
    })
}

fn write_temp(bytes: &[u8]) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("report.json");
    std::fs::write(&path, bytes).unwrap();
    (dir, path)
}

/// `read_fit` of `bytes`: `Ok`, or an error of the report's kind that names
/// the file. Returns the error's text.
fn check(bytes: &[u8]) -> Option<String> {
    let (_dir, path) = write_temp(bytes);
    match edit::read_fit(&path) {
        Ok(_) => None,
        Err(e) => {
            assert!(
                matches!(e, EditError::Report { .. } | EditError::Read(_)),
                "not a report error: {e:?}"
            );
            assert!(e.is_bad_input(), "{e}");
            let text = e.to_string();
            assert!(
                text.contains(&path.display().to_string()),
                "does not name the file: {text}"
            );
            Some(text)
        }
    }
}

/// Applies byte edits (position, byte) and an optional truncation.
fn mutate(seed: &[u8], edits: &[(usize, u8)], cut: Option<usize>) -> Vec<u8> {
    let mut out = seed.to_vec();
    if !out.is_empty() {
        for &(at, b) in edits {
            let at = at % out.len();
            out[at] = b;
        }
    }
    if let Some(cut) = cut {
        out.truncate(cut % (out.len() + 1));
    }
    out
}

/// Every path to a value in `v` (object keys and array indices).
fn paths(v: &serde_json::Value, at: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    out.push(at.clone());
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                at.push(k.clone());
                paths(x, at, out);
                at.pop();
            }
        }
        serde_json::Value::Array(a) => {
            for (i, x) in a.iter().enumerate().take(4) {
                at.push(i.to_string());
                paths(x, at, out);
                at.pop();
            }
        }
        _ => {}
    }
}

fn get_mut<'a>(v: &'a mut serde_json::Value, path: &[String]) -> &'a mut serde_json::Value {
    path.iter().fold(v, |v, k| match v {
        serde_json::Value::Object(m) => m.get_mut(k).unwrap(),
        serde_json::Value::Array(a) => &mut a[k.parse::<usize>().unwrap()],
        _ => unreachable!("paths lead through objects and arrays"),
    })
}

/// Replacement values: wrong types, extremes, an empty container.
fn replacement(which: u8) -> String {
    match which % 10 {
        0 => "null".into(),
        1 => "\"x\"".into(),
        2 => "-1".into(),
        3 => "1e308".into(),
        4 => "18446744073709551616".into(),
        5 => "[]".into(),
        6 => "{}".into(),
        7 => "true".into(),
        8 => "[1e308, -1e308]".into(),
        _ => "0".into(),
    }
}

#[test]
fn the_valid_report_reads_and_a_key_twice_is_refused() {
    assert_eq!(check(report().as_bytes()), None);
    let dup = format!(
        "{}, \"version\": 2}}",
        report().trim_end().strip_suffix('}').unwrap()
    );
    let e = check(dup.as_bytes()).expect("a key twice is refused");
    assert!(e.contains("duplicate key `version`"), "{e}");
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn fit_report_reader(
        random in prop::collection::vec(any::<u8>(), 0..400),
        edits in prop::collection::vec((any::<usize>(), any::<u8>()), 0..12),
        cut in prop::option::of(any::<usize>()),
    ) {
        check(&random);
        check(&mutate(report().as_bytes(), &edits, cut));
    }

    #[test]
    fn fit_report_reader_on_json_mutations(
        pick in any::<prop::sample::Index>(),
        which in any::<u8>(),
        twice in any::<bool>(),
    ) {
        let mut value: serde_json::Value = serde_json::from_str(report()).unwrap();
        let mut all = Vec::new();
        paths(&value, &mut Vec::new(), &mut all);
        let path = pick.get(&all).clone();
        let text = if twice {
            // The key at `path` written a second time in its object.
            let Some((key, parent)) = path.split_last() else {
                return Ok(());
            };
            let parent = get_mut(&mut value, parent);
            if !parent.is_object() {
                return Ok(());
            }
            let old = parent.to_string();
            let inner = old.strip_suffix('}').unwrap();
            let sep = if inner.ends_with('{') { "" } else { "," };
            let doubled = format!("{inner}{sep}\"{key}\":{}}}", replacement(which));
            *parent = serde_json::Value::String("\u{1}PLACEHOLDER\u{1}".into());
            value
                .to_string()
                .replace("\"\\u0001PLACEHOLDER\\u0001\"", &doubled)
        } else {
            *get_mut(&mut value, &path) = serde_json::from_str(&replacement(which)).unwrap();
            value.to_string()
        };
        let e = check(text.as_bytes());
        if twice {
            let e = e.expect("a key twice is refused");
            prop_assert!(e.contains("duplicate key"), "{}", e);
        }
    }
}
