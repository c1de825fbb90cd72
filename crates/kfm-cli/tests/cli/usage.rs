//! `--help`, `--version` and usage errors.

use crate::util::Dir;

#[test]
fn help_names_every_subcommand() {
    let out = Dir::new().kfm(&["--help"]).ok();
    for word in ["fit", "distance", "template", "eval", "Exit status"] {
        assert!(out.contains(word), "--help lacks {word:?}: {out}");
    }
}

#[test]
fn version_is_the_crate_version() {
    let out = Dir::new().kfm(&["--version"]).ok();
    assert_eq!(out.trim(), format!("kfm {}", env!("CARGO_PKG_VERSION")));
}

#[test]
fn unknown_subcommand_is_a_usage_error() {
    let run = Dir::new().kfm(&["frobnicate"]);
    assert_eq!(run.code(), 2);
    assert!(run.stderr().contains("frobnicate"));
}

#[test]
fn fit_without_landmarks_is_a_usage_error() {
    let run = Dir::new().kfm(&["fit", "--out", "a.glb"]);
    assert_eq!(run.code(), 2);
    assert!(run.stderr().contains("--landmarks"), "{}", run.stderr());
}

#[test]
fn fit_help_says_that_without_out_only_pose_and_weights_are_written_fastest() {
    let out = Dir::new().kfm(&["fit", "--help"]).ok();
    for needle in [
        "pose and weights only, the fastest",
        "--jsonl",
        "--image-size",
        "--pixels",
        "--face",
        "--jobs",
        "--quiet",
        "--images",
        "--preview-dir",
        "standard input",
    ] {
        // Lines are wrapped to the terminal: compare with whitespace folded.
        let flat = out.split_whitespace().collect::<Vec<_>>().join(" ");
        assert!(flat.contains(needle), "fit --help lacks {needle:?}: {out}");
    }
}
