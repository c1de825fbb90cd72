//! The README's first command, run as a user runs it, and the numbers the
//! README quotes for it read from the README itself: if the software or the
//! text changes, this test says which no longer agrees.

use crate::util::{Dir, default_template_available, read_glb, repo_root, shared_cache};

/// The number just before `after` in the README, e.g. `19` in
/// "identity's 19 expressions besides neutral".
fn quoted_number(readme: &str, before: &str, after: &str) -> f64 {
    let flat = readme.split_whitespace().collect::<Vec<_>>().join(" ");
    let start = flat
        .find(before)
        .unwrap_or_else(|| panic!("the README no longer says {before:?}"))
        + before.len();
    let rest = &flat[start..];
    let end = rest
        .find(after)
        .unwrap_or_else(|| panic!("the README no longer says {before:?} … {after:?}"));
    rest[..end].trim().parse().unwrap_or_else(|_| {
        panic!(
            "not a number between {before:?} and {after:?}: {:?}",
            &rest[..end]
        )
    })
}

#[test]
fn the_first_command_gives_what_the_readme_says() {
    if !default_template_available() {
        return;
    }
    let readme = std::fs::read_to_string(repo_root().join("README.md")).expect("README.md");
    let dir = Dir::new();
    let examples = repo_root().join("examples");
    for name in ["astronaut.json", "astronaut.png"] {
        dir.write(
            &format!("examples/{name}"),
            std::fs::read(examples.join(name)).expect("example"),
        );
    }
    // Exactly the README's command, as `kfm` instead of `cargo run --release --`.
    let command = "cargo run --release -- fit --landmarks examples/astronaut.json --image examples/astronaut.png --out face.glb --preview preview.png";
    assert!(
        readme.contains(command),
        "the README's first command changed: update this test"
    );
    let args: Vec<&str> = command.split_whitespace().skip(4).collect();
    let cache = shared_cache();
    dir.kfm_with_cache(&args, &cache).ok();
    assert!(dir.join("preview.png").exists());
    // "the fitted identity's 19 expressions besides neutral are morph targets"
    let targets = quoted_number(
        &readme,
        "the fitted identity's",
        "expressions besides neutral",
    );
    let glb = read_glb(&dir.join("face.glb"));
    let face = glb.doc.meshes().next().expect("the face mesh");
    let primitive = face.primitives().next().expect("a primitive");
    assert_eq!(
        primitive.morph_targets().count() as f64,
        targets,
        "morph targets"
    );
    // The report states its weights' convention, as the README says.
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("face.json")).unwrap()).unwrap();
    let offsets = report["morph_target_weights"]
        .as_object()
        .expect("morph_target_weights");
    assert_eq!(offsets.len() as f64, targets);
    assert!(
        offsets.values().all(|w| w.as_f64().unwrap() >= 0.0),
        "{offsets:?}"
    );
    let sum: f64 = report["expression_weights"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_f64().unwrap())
        .sum();
    assert!((sum - 1.0).abs() < 1e-9, "weights sum to {sum}");
    assert!(
        report["expression_convention"]
            .as_str()
            .unwrap()
            .contains("sum to 1")
    );
    // "(fitted as grin)": the strongest offset of the example photo's fit.
    let flat = readme.split_whitespace().collect::<Vec<_>>().join(" ");
    let fitted_as = flat
        .split("(fitted as ")
        .nth(1)
        .and_then(|r| r.split(')').next())
        .expect("the README names the example's fitted expression");
    let strongest = offsets
        .iter()
        .max_by(|a, b| a.1.as_f64().unwrap().total_cmp(&b.1.as_f64().unwrap()))
        .map(|(name, _)| name.as_str())
        .unwrap();
    assert_eq!(strongest, fitted_as, "the example's strongest expression");
    // "the default one is about 155 MB"
    let megabytes = quoted_number(&readme, "the default one is about", "MB");
    let prepared = std::fs::read_dir(cache.join("templates"))
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| {
            let n = e.file_name();
            let n = n.to_string_lossy();
            n.starts_with("default-") && n.ends_with(".kfmt")
        })
        .map(|e| e.metadata().unwrap().len() as f64 / 1e6)
        .fold(0.0, f64::max);
    assert!(
        (prepared - megabytes).abs() <= 0.1 * megabytes,
        "the default prepared template is {prepared:.0} MB, the README says about {megabytes} MB"
    );
}
