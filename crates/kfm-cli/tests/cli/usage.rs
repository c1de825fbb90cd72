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
fn fit_without_output_is_a_usage_error() {
    let run = Dir::new().kfm(&["fit", "--landmarks", "a.json"]);
    assert_eq!(run.code(), 2);
    assert!(run.stderr().contains("--out"), "{}", run.stderr());
}
