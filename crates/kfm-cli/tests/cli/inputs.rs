//! Hostile and unlucky inputs (issue 30): unbounded reads and thread
//! counts, duplicate JSON keys, out-of-range OBJ numbers, mirrored points,
//! control characters in file names, and `template prepare` reusing a cache.
//! docs/reliability.md names these tests.
#![allow(clippy::unwrap_used)]

use crate::fit::{TEMPLATE, synthetic_faces};
use crate::reliability::obj_folder;
use crate::util::{Dir, Run, json_points, shared_cache};
use serde_json::Value;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// `kfm ARGS` in `dir` with the test run's shared template cache, so that
/// the synthetic template is built once, not once per test.
fn kfm(dir: &Dir, args: &[&str]) -> Run {
    dir.kfm_with_cache(args, &shared_cache())
}

fn mkfifo(path: &Path) {
    assert!(
        Command::new("mkfifo")
            .arg(path)
            .status()
            .expect("mkfifo")
            .success()
    );
}

/// `kfm ARGS` in `dir` with `env` set, killed (and the test failed) after
/// two minutes: a read that blocks must not hang the suite.
fn kfm_unblocked(dir: &Dir, args: &[&str], env: &[(&str, &Path)]) -> std::process::Output {
    let mut cmd = dir.command(args);
    cmd.env("KFM_CACHE_DIR", shared_cache());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run kfm");
    let start = Instant::now();
    while child.try_wait().expect("wait").is_none() {
        if start.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            panic!("kfm {args:?} still running after 120 s (blocked?)");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

#[test]
fn a_font_or_take_that_is_a_fifo_or_a_device_is_refused_without_reading() {
    let dir = Dir::new();
    mkfifo(&dir.join("font.fifo"));
    let distortion = [
        "eval",
        "distortion",
        "-t",
        TEMPLATE,
        "--faces",
        "1",
        "--calibration",
        "1",
        "--out-dir",
        "fig",
    ];
    for font in [dir.join("font.fifo"), "/dev/zero".into()] {
        let out = kfm_unblocked(&dir, &distortion, &[("KFM_PLOT_FONT", &font)]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(
            err.contains(s(&font)) && err.contains("not a regular file"),
            "{err}"
        );
    }
    mkfifo(&dir.join("take.jsonl"));
    let out = kfm_unblocked(
        &dir,
        &[
            "track",
            "-t",
            TEMPLATE,
            "-l",
            "take.jsonl",
            "-o",
            "take.glb",
        ],
        &[],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("take.jsonl") && err.contains("not a regular file"),
        "{err}"
    );
}

#[test]
fn more_jobs_than_the_cap_are_clamped_with_a_warning() {
    let dir = Dir::new();
    for (k, face) in synthetic_faces(3).iter().enumerate() {
        dir.write(&format!("in/{k}.json"), json_points(face));
    }
    let cap = kfm::fit::max_threads();
    let asked = (cap + 1).max(10_000).to_string();
    for command in ["fit", "classify"] {
        let mut args = vec![command, "-t", TEMPLATE, "-l", "in", "--jobs", &asked];
        if command == "fit" {
            args.extend(["--out-dir", "out"]);
        }
        let run = kfm(&dir, &args);
        run.ok();
        let err = run.stderr();
        assert!(
            err.contains(&format!("warning: --jobs {asked}"))
                && err.contains(&format!("at most {cap}")),
            "{command}: {err}"
        );
    }
}

#[test]
fn a_fit_report_with_a_key_twice_is_refused_naming_the_file() {
    let dir = Dir::new();
    dir.write("in.json", json_points(&synthetic_faces(1)[0]));
    kfm(
        &dir,
        &[
            "fit",
            "-t",
            TEMPLATE,
            "-l",
            "in.json",
            "--report",
            "face.json",
        ],
    )
    .ok();
    let text = std::fs::read_to_string(dir.join("face.json")).unwrap();
    // The same key again at the end: serde_json would keep this method.
    let dup = format!(
        "{}, \"method\": \"psks\"}}",
        text.trim_end().strip_suffix('}').unwrap()
    );
    dir.write("dup.json", dup);
    for flag in ["--fit", "--expression-of"] {
        let mut args = vec!["edit", "-t", TEMPLATE];
        if flag == "--fit" {
            args.extend(["--fit", "dup.json", "--neutral"]);
        } else {
            args.extend(["--fit", "face.json", "--expression-of", "dup.json"]);
        }
        args.extend(["-o", "e.glb"]);
        kfm(&dir, &args).bad_input(&["dup.json", "duplicate key `method`"]);
    }
    assert!(!dir.join("e.glb").exists());
}

#[test]
fn an_obj_number_beyond_f32_names_the_file_and_line() {
    let dir = Dir::new();
    let root = obj_folder(&dir);
    let smile = root.join("b/smile.obj");
    let good = std::fs::read_to_string(&smile).unwrap();
    let mut lines: Vec<String> = good.lines().map(str::to_owned).collect();
    let at = lines.iter().position(|l| l.starts_with("v ")).unwrap();
    for bad in ["1e39", "-3.5e38", "inf"] {
        lines[at] = format!("v 0 {bad} 0");
        std::fs::write(&smile, lines.join("\n")).unwrap();
        dir.kfm(&["template", "info", "-t", s(&root)])
            .bad_input(&[&format!("smile.obj:{}:", at + 1), bad]);
    }
}

/// `points` with x mirrored (x → −x), as a selfie camera shows a face.
fn mirrored(points: &[[f64; 2]; 68]) -> Vec<[f64; 2]> {
    points.iter().map(|p| [-p[0], p[1]]).collect()
}

#[test]
fn mirrored_points_fit_with_a_warning_in_the_message_and_the_report() {
    let dir = Dir::new();
    let face = synthetic_faces(1)[0];
    dir.write("plain.json", json_points(&face));
    dir.write("mirror.json", json_points(&mirrored(&face)));
    let run = kfm(
        &dir,
        &[
            "fit",
            "-t",
            TEMPLATE,
            "-l",
            "plain.json",
            "--report",
            "plain_r.json",
        ],
    );
    run.ok();
    assert!(!run.stderr().contains("mirrored"), "{}", run.stderr());
    let plain: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("plain_r.json")).unwrap()).unwrap();
    assert!(plain["details"].get("warnings").is_none(), "{plain}");

    let run = kfm(
        &dir,
        &[
            "fit",
            "-t",
            TEMPLATE,
            "-l",
            "mirror.json",
            "--report",
            "mirror_r.json",
        ],
    );
    run.ok();
    let err = run.stderr();
    assert!(
        err.contains("warning: mirror.json: face 0: ") && err.contains("look mirrored"),
        "{err}"
    );
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("mirror_r.json")).unwrap()).unwrap();
    let warnings = report["details"]["warnings"]
        .as_array()
        .unwrap_or_else(|| panic!("no details.warnings: {report}"));
    assert!(
        warnings
            .iter()
            .any(|w| w.as_str().is_some_and(|w| w.contains("mirrored"))),
        "{report}"
    );
}

#[test]
fn control_characters_in_file_names_are_escaped_in_messages() {
    let dir = Dir::new();
    let name = "a\u{1b}[31mred\u{7}.json";
    dir.write(name, "not json");
    let run = kfm(&dir, &["fit", "-t", TEMPLATE, "-l", name, "-o", "o.glb"]);
    assert_eq!(run.code(), 2, "{}", run.stderr());
    let err = run.stderr();
    assert!(!err.contains('\u{1b}') && !err.contains('\u{7}'), "{err:?}");
    assert!(err.contains(r"a\u{1b}[31mred\u{7}.json"), "{err:?}");
}

/// How many `kfm template prepare` runs of the output said they built the cache.
fn built(stderr: &str) -> usize {
    stderr.matches("built the prepared cache").count()
}

#[test]
fn template_prepare_reuses_a_valid_cache_unless_forced() {
    let dir = Dir::new();
    let spec = "synthetic:3x20x300:8";
    let first = dir.kfm(&["template", "prepare", "-t", spec]);
    let path = first.ok();
    assert_eq!(built(&first.stderr()), 1, "{}", first.stderr());
    let again = dir.kfm(&["template", "prepare", "-t", spec]);
    assert_eq!(again.ok(), path, "the same cache file is printed");
    assert_eq!(built(&again.stderr()), 0, "{}", again.stderr());
    assert!(
        again.stderr().contains("reused the prepared cache"),
        "{}",
        again.stderr()
    );
    let forced = dir.kfm(&["template", "prepare", "--force", "-t", spec]);
    assert_eq!(forced.ok(), path);
    assert_eq!(built(&forced.stderr()), 1, "{}", forced.stderr());

    // Concurrent first preparations: one builds, the others wait and reuse.
    let spec = "synthetic:10x20x500:9";
    let children: Vec<_> = (0..3)
        .map(|_| {
            dir.command(&["template", "prepare", "-t", spec])
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .expect("run kfm")
        })
        .collect();
    let mut builds = 0;
    for child in children {
        let out = child.wait_with_output().expect("wait");
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(out.status.success(), "{err}");
        builds += built(&err);
    }
    assert_eq!(builds, 1, "three concurrent prepares built {builds} times");
}
