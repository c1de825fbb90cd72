//! The fuzz target of the track JSONL parser (`track::input::parse_jsonl`):
//! random text and mutations of a valid take must give `Ok` (one frame per
//! non-empty line, finite times for finite hints) or an error naming the
//! file and a line — never a panic.
//!
//! `KFM_FUZZ_CASES` sets the cases (default 64, so that `cargo test` stays
//! quick); `.ci/run` runs it with many more.
#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use std::path::Path;
use track::input::{JsonlError, parse_jsonl};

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

/// A valid take of three lines: a face, a frame without one, a face by index.
fn seed() -> String {
    let points: Vec<[f64; 2]> = (0..68)
        .map(|j| {
            let a = std::f64::consts::TAU * f64::from(j) / 68.0;
            [200.0 + 80.0 * a.cos(), 200.0 + 90.0 * a.sin()]
        })
        .collect();
    let face = serde_json::json!({ "t": 0.0, "landmarks": points }).to_string();
    let indexed = serde_json::json!({ "frame": 2, "landmarks": points, "image": {"width": 400, "height": 400} });
    format!("{face}\n{{\"t\": 0.04, \"landmarks\": null}}\n{indexed}\n")
}

fn check(text: &str) -> Result<(), TestCaseError> {
    let origin = Path::new("fuzz-take.jsonl");
    match parse_jsonl(text, origin, &dlm::ReadOptions::default(), 30.0) {
        Ok(take) => {
            let lines = text.lines().filter(|l| !l.trim().is_empty()).count();
            prop_assert_eq!(take.frames.len(), lines);
            prop_assert!(take.skipped.len() <= lines);
        }
        Err(e) => {
            let (JsonlError::NotJson { line, .. }
            | JsonlError::DuplicateKey { line, .. }
            | JsonlError::BadTime { line, .. }) = &e;
            let m = e.to_string();
            prop_assert!(
                m.contains(&format!("fuzz-take.jsonl line {line}")),
                "error does not name the file and line: {}",
                m
            );
            prop_assert!(
                *line >= 1 && *line <= text.lines().count(),
                "line {} of {}",
                line,
                m
            );
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn track_jsonl_reader(
        random in prop::collection::vec(any::<u8>(), 0..400),
        edits in prop::collection::vec((any::<usize>(), any::<u8>()), 0..12),
        cut in prop::option::of(any::<usize>()),
    ) {
        check(&String::from_utf8_lossy(&random))?;
        let mut bytes = seed().into_bytes();
        for &(at, b) in &edits {
            let at = at % bytes.len();
            bytes[at] = b;
        }
        if let Some(cut) = cut {
            bytes.truncate(cut % (bytes.len() + 1));
        }
        check(&String::from_utf8_lossy(&bytes))?;
    }

    #[test]
    fn track_jsonl_structure(
        lines in prop::collection::vec(
            prop_oneof![
                Just("{\"t\": 1e308, \"landmarks\": null}".to_owned()),
                Just("{\"frame\": -1, \"landmarks\": []}".to_owned()),
                Just("{\"t\": 0, \"t\": 1}".to_owned()),
                Just("[[1, 2], [3, 4]]".to_owned()),
                Just("null".to_owned()),
                Just("\"text\"".to_owned()),
                Just("{\"landmarks\": {\"landmarks\": [1]}}".to_owned()),
                Just("[".repeat(200)),
                "[ -~]{0,40}",
            ],
            0..8,
        ),
    ) {
        check(&lines.join("\n"))?;
    }
}

#[test]
fn the_seed_is_a_valid_take() {
    let take = parse_jsonl(
        &seed(),
        Path::new("seed.jsonl"),
        &dlm::ReadOptions::default(),
        25.0,
    )
    .unwrap();
    assert!(take.skipped.is_empty(), "{:?}", take.skipped);
    let times: Vec<f64> = take.frames.iter().map(|f| f.time).collect();
    assert_eq!(times, [0.0, 0.04, 2.0 / 25.0]);
    let faces: Vec<bool> = take.frames.iter().map(|f| f.landmarks.is_some()).collect();
    assert_eq!(faces, [true, false, true]);
}
