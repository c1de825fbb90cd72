//! `kfm template info | prepare | export`, and the default template end to end.

use crate::util::{
    Dir, default_template_available, read_glb, repo_root, shared_cache, validate_glb,
};
use serde_json::Value;

#[test]
fn info_json_describes_a_synthetic_template() {
    let dir = Dir::new();
    let out = dir
        .kfm(&[
            "template",
            "info",
            "--template",
            "synthetic:3x20:1",
            "--json",
        ])
        .ok();
    let v: Value = serde_json::from_str(&out).expect("JSON");
    assert_eq!(v["identities"], 3);
    assert_eq!(v["expressions"], 20);
    assert_eq!(v["expression_names"].as_array().expect("names").len(), 20);
    assert_eq!(v["expression_names"][0], "neutral");
    assert_eq!(v["landmarks"], 68);
    assert!(v["vertices"].as_u64().expect("vertices") > 1000);
    assert!(v["triangles"].as_u64().expect("triangles") > 1000);
    for key in ["name", "source"] {
        assert!(v[key].is_string(), "{key}: {v}");
    }
    // A second call loads the prepared cache and answers the same.
    let again = dir
        .kfm(&[
            "template",
            "info",
            "--template",
            "synthetic:3x20:1",
            "--json",
        ])
        .ok();
    assert_eq!(out, again);
    let text = dir
        .kfm(&["template", "info", "--template", "synthetic:3x20:1"])
        .ok();
    assert!(
        text.contains("identities") && text.contains("neutral"),
        "{text}"
    );
}

#[test]
fn prepare_prints_the_cache_file_which_is_itself_a_template() {
    let dir = Dir::new();
    let path = dir
        .kfm(&["template", "prepare", "--template", "synthetic:2x20:4"])
        .ok();
    let path = path.trim();
    assert!(std::path::Path::new(path).is_file(), "{path}");
    let out = dir
        .kfm(&["template", "info", "--template", path, "--json"])
        .ok();
    let v: Value = serde_json::from_str(&out).expect("JSON");
    assert_eq!(v["identities"], 2);
}

#[test]
fn export_writes_a_valid_glb_and_its_landmark_vertices() {
    let dir = Dir::new();
    let t = ["--template", "synthetic:2x20:1"];
    let mut args = vec![
        "template",
        "export",
        "--identity",
        "1",
        "--expression",
        "2",
        "--out",
        "t.glb",
        "--report",
        "t.json",
    ];
    args.extend(t);
    dir.kfm(&args).ok();
    validate_glb(&dir.join("t.glb"));
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("t.json")).expect("report"))
            .expect("JSON");
    let vertices = report["landmark_vertices"].as_array().expect("indices");
    assert_eq!(vertices.len(), 68);
    let count = read_glb(&dir.join("t.glb"))
        .doc
        .meshes()
        .next()
        .expect("mesh")
        .primitives()
        .next()
        .expect("primitive")
        .get(&gltf::Semantic::Positions)
        .expect("POSITION")
        .count();
    assert!(
        vertices
            .iter()
            .all(|v| (v.as_u64().expect("index") as usize) < count)
    );
}

#[test]
fn export_out_of_range_and_bad_specs_are_bad_input() {
    let dir = Dir::new();
    let base = [
        "template",
        "export",
        "--template",
        "synthetic:2x20:1",
        "--out",
        "t.glb",
    ];
    let mut args = base.to_vec();
    args.extend(["--identity", "2"]);
    dir.kfm(&args).bad_input(&["--identity 2"]);
    let mut args = base.to_vec();
    args.extend(["--expression", "20"]);
    dir.kfm(&args).bad_input(&["--expression 20"]);
    dir.kfm(&["template", "info", "--template", "synthetic:2y3"])
        .bad_input(&["synthetic:2y3"]);
    dir.kfm(&["template", "info", "--template", "missing-dir"])
        .bad_input(&["missing-dir"]);
    dir.write("corrupt.kfmt", b"not a prepared template");
    dir.kfm(&["template", "info", "--template", "corrupt.kfmt"])
        .bad_input(&["corrupt.kfmt"]);
    assert_eq!(dir.files(), ["corrupt.kfmt"]);
}

/// The README's first command on a fresh checkout: the default template, the
/// shipped example landmarks, a glb that validates.
#[test]
fn readme_first_command_on_the_default_template() {
    if !default_template_available() {
        return;
    }
    let dir = Dir::new();
    let cache = shared_cache();
    let info = dir
        .kfm_with_cache(&["template", "info", "--json"], &cache)
        .ok();
    let v: Value = serde_json::from_str(&info).expect("JSON");
    assert_eq!(
        (v["identities"].as_u64(), v["expressions"].as_u64()),
        (Some(150), Some(20))
    );
    let examples = repo_root().join("examples");
    let landmarks = examples.join("astronaut.json");
    let image = examples.join("astronaut.png");
    let out = dir
        .kfm_with_cache(
            &[
                "fit",
                "--landmarks",
                landmarks.to_str().expect("utf-8"),
                "--image",
                image.to_str().expect("utf-8"),
                "--out",
                "face.glb",
                "--preview",
                "preview.png",
            ],
            &cache,
        )
        .ok();
    assert!(out.contains("face.glb"), "{out}");
    assert_eq!(dir.files(), ["face.glb", "face.json", "preview.png"]);
    validate_glb(&dir.join("face.glb"));
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("face.json")).expect("report"))
            .expect("JSON");
    // A real face on the real template: a good fit, not merely a finished one.
    let nme = report["nme"].as_f64().expect("nme");
    assert!(nme < 0.1, "NME {nme}");
}

#[test]
fn template_clean_removes_kfms_cache_files_only_and_dry_run_removes_nothing() {
    let dir = crate::util::Dir::new();
    let cache = dir.join("cache");
    dir.kfm_with_cache(&["template", "prepare", "-t", "synthetic:4x3"], &cache)
        .ok();
    dir.write("cache/wheels/anny-0.6.2-py3-none-any.whl", "wheel");
    dir.write("cache/templates/notes.txt", "not kfm's");
    let listed = dir
        .kfm_with_cache(&["template", "clean", "--dry-run"], &cache)
        .ok();
    assert!(listed.contains("would remove 3 files"), "{listed}");
    assert!(
        listed.contains(".kfmt") && listed.contains("anny-0.6.2") && listed.contains(".lock"),
        "{listed}"
    );
    let count = |sub: &str| std::fs::read_dir(cache.join(sub)).map_or(0, |d| d.count());
    assert_eq!(
        (count("templates"), count("wheels"), count("locks")),
        (2, 1, 1)
    );
    let removed = dir.kfm_with_cache(&["template", "clean"], &cache).ok();
    assert!(removed.contains("removed 3 files"), "{removed}");
    assert_eq!(
        (count("templates"), count("wheels"), count("locks")),
        (1, 0, 0)
    );
    assert!(
        cache.join("templates/notes.txt").exists(),
        "other files are left alone"
    );
}
