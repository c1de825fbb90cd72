//! `kfm edit`: round trips, the glb, the re-rendered photo, bad input.

use crate::fit::{TEMPLATE, read_json};
use crate::util::{Dir, read_glb, repo_root, validate_glb};
use serde_json::Value;
use std::path::{Path, PathBuf};

fn example(name: &str) -> PathBuf {
    repo_root().join("examples").join(name)
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Fits the example face with `method` on the synthetic template: `face.glb`, `face.json`.
fn fitted(dir: &Dir, method: &str, photo: bool) {
    let landmarks = example("astronaut.json");
    let image = example("astronaut.png");
    let mut args = vec![
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        s(&landmarks),
        "--method",
        method,
        "-o",
        "face.glb",
        "--report",
        "face.json",
    ];
    if photo {
        args.extend(["--image", s(&image)]);
    }
    dir.kfm(&args).ok();
}

fn edit(dir: &Dir, extra: &[&str]) -> crate::util::Run {
    let mut args = vec!["edit", "-t", TEMPLATE, "--fit", "face.json"];
    args.extend_from_slice(extra);
    dir.kfm(&args)
}

/// Largest coordinate difference between the posed vertices of two glbs.
fn max_difference(a: &Path, b: &Path) -> f64 {
    let (a, b) = (read_glb(a).positions(), read_glb(b).positions());
    assert_eq!(a.len(), b.len(), "vertex counts differ");
    a.iter()
        .zip(&b)
        .flat_map(|(p, q)| (0..3).map(move |k| f64::from((p[k] - q[k]).abs())))
        .fold(0.0, f64::max)
}

fn weights(report: &Value, key: &str) -> Vec<f64> {
    report[key]
        .as_array()
        .expect("weights")
        .iter()
        .map(|w| w.as_f64().expect("number"))
        .collect()
}

#[test]
fn the_fitted_expression_set_back_gives_the_fitted_mesh_for_every_method() {
    for method in ["psks-prior", "psks", "psks-refine", "3dmm", "bilinear"] {
        let dir = Dir::new();
        fitted(&dir, method, false);
        // The face's own expression, from its own report.
        edit(&dir, &["--expression-of", "face.json", "-o", "same.glb"]).ok();
        let d = max_difference(&dir.join("face.glb"), &dir.join("same.glb"));
        assert!(
            d <= 1e-6,
            "{method}: the round trip moved a vertex by {d:e}"
        );
        // A real edit moves the face (the check above can fail): the
        // expression the fit uses least, at full weight.
        let beta = weights(&read_json(&dir.join("face.json")), "expression_weights");
        let least = (1..beta.len())
            .min_by(|&a, &b| beta[a].total_cmp(&beta[b]))
            .expect("expressions");
        let set = format!("{least}=1");
        edit(&dir, &["--set", &set, "-o", "smile.glb"]).ok();
        let moved = max_difference(&dir.join("face.glb"), &dir.join("smile.glb"));
        assert!(
            moved > 1e-4,
            "{method}: smile=1 moved no vertex ({moved:e})"
        );
        let report = read_json(&dir.join("smile.json"));
        assert_eq!(report["method"], method);
        assert_eq!(report["edit"]["from"], "face.json");
        validate_glb(&dir.join("smile.glb"));
    }
}

#[test]
fn setting_every_weight_back_by_name_and_index_gives_the_fitted_mesh() {
    let dir = Dir::new();
    fitted(&dir, "psks-prior", false);
    let fit = read_json(&dir.join("face.json"));
    let beta = weights(&fit, "expression_weights");
    let names: Vec<String> = fit["expression_names"]
        .as_array()
        .expect("names")
        .iter()
        .map(|n| n.as_str().expect("name").to_owned())
        .collect();
    // Every weight but the neutral one (0), which makes up the sum; half by
    // name (upper case, spaces for underscores), half by index.
    let sets: Vec<String> = (1..beta.len())
        .map(|e| {
            if e % 2 == 0 {
                format!(
                    "{}={:e}",
                    names[e].to_uppercase().replace('_', " "),
                    beta[e]
                )
            } else {
                format!("{e}={:e}", beta[e])
            }
        })
        .collect();
    assert!(
        beta[1..].iter().all(|&b| b >= 0.0),
        "psks-prior's expression weights are non-negative"
    );
    let mut args: Vec<&str> = vec!["-o", "back.glb", "--report", "back.json"];
    for set in &sets {
        args.extend(["--set", set]);
    }
    edit(&dir, &args).ok();
    let d = max_difference(&dir.join("face.glb"), &dir.join("back.glb"));
    assert!(d <= 1e-6, "the round trip moved a vertex by {d:e}");
    let back = read_json(&dir.join("back.json"));
    for (a, b) in beta.iter().zip(weights(&back, "expression_weights")) {
        assert!((a - b).abs() < 1e-12, "{a} → {b}");
    }
    // Chained: the edit's report is a fit report again.
    dir.kfm(&[
        "edit",
        "-t",
        TEMPLATE,
        "--fit",
        "back.json",
        "--keep",
        "-o",
        "again.glb",
    ])
    .ok();
    assert!(max_difference(&dir.join("face.glb"), &dir.join("again.glb")) <= 1e-6);
}

#[test]
fn the_report_says_what_changed() {
    let dir = Dir::new();
    fitted(&dir, "psks-prior", false);
    let run = edit(
        &dir,
        &[
            "--set",
            "smile=0.8",
            "--set",
            "neutral=0.2",
            "-o",
            "smiling.glb",
        ],
    );
    run.ok();
    assert!(run.stderr().contains("smile"), "{}", run.stderr());
    let fit = read_json(&dir.join("face.json"));
    let report = read_json(&dir.join("smiling.json"));
    let beta = weights(&report, "expression_weights");
    assert!((beta[0] - 0.2).abs() < 1e-12 && beta[2] == 0.8);
    assert!(beta[3..].iter().chain(&beta[1..2]).all(|&b| b == 0.0));
    assert_eq!(report["identity_weights"], fit["identity_weights"]);
    for key in ["rotation", "scale", "translation", "perspective"] {
        assert_eq!(report["camera"][key], fit["camera"][key], "{key}");
    }
    let changes = report["edit"]["changes"].as_array().expect("changes");
    let smile = changes
        .iter()
        .find(|c| c["index"] == 2)
        .expect("smile changed");
    assert_eq!(smile["name"], "smile");
    assert_eq!(smile["old"], fit["expression_weights"][2]);
    assert_eq!(smile["new"], 0.8);
    assert_eq!(report["edit"]["base"], "neutral");
    // The fitted landmarks are the edited face's: they moved.
    assert_ne!(report["fitted_landmarks"], fit["fitted_landmarks"]);
    assert!(
        report["edit"]["landmark_shift_px"][0]
            .as_f64()
            .expect("shift")
            > 0.0
    );
    let glb = read_glb(&dir.join("smiling.glb"));
    let digest = report["mesh_blake3"].as_str().expect("digest");
    let bytes = std::fs::read(dir.join("smiling.glb")).expect("glb");
    assert_eq!(digest, blake3::hash(&bytes).to_hex().as_str());
    assert!(glb.doc.meshes().count() >= 1);
}

#[test]
fn the_textured_edit_validates_and_the_photo_changes_only_inside_the_mask() {
    let dir = Dir::new();
    fitted(&dir, "psks-prior", true);
    let photo = example("astronaut.png");
    edit(
        &dir,
        &[
            "--set",
            "mouth_stretch=1",
            "--set",
            "brow_raiser=1",
            "--image",
            s(&photo),
            "-o",
            "surprised.glb",
            "--out-image",
            "surprised.png",
            "--out-mask",
            "mask.png",
        ],
    )
    .ok();
    validate_glb(&dir.join("surprised.glb"));
    let doc = read_glb(&dir.join("surprised.glb")).doc;
    assert_eq!(doc.images().count(), 1, "the photo is embedded");

    let original = image::open(&photo).expect("photo").to_rgb8();
    let edited = image::open(dir.join("surprised.png"))
        .expect("edited")
        .to_rgb8();
    let mask = image::open(dir.join("mask.png")).expect("mask").to_luma8();
    assert_eq!(original.dimensions(), edited.dimensions());
    assert_eq!(original.dimensions(), mask.dimensions());
    // The face's box: the fitted and the edited landmarks, plus half an
    // inter-ocular distance (the forehead and the feather).
    let fit = read_json(&dir.join("face.json"));
    let report = read_json(&dir.join("surprised.json"));
    let points: Vec<[f64; 2]> = [&fit, &report]
        .iter()
        .flat_map(|r| r["fitted_landmarks"].as_array().expect("landmarks").clone())
        .map(|p| [p[0].as_f64().expect("x"), p[1].as_f64().expect("y")])
        .collect();
    let iod = (points[45][0] - points[36][0]).hypot(points[45][1] - points[36][1]);
    let lo = [0, 1].map(|k| points.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min) - iod / 2.0);
    let hi = [0, 1].map(|k| {
        points
            .iter()
            .map(|p| p[k])
            .fold(f64::NEG_INFINITY, f64::max)
            + iod / 2.0
    });
    let (mut changed, mut masked) = (0, 0);
    for (x, y, m) in mask.enumerate_pixels() {
        let same = original.get_pixel(x, y) == edited.get_pixel(x, y);
        if m.0[0] == 0 {
            assert!(same, "pixel ({x}, {y}) changed outside the mask");
        } else {
            masked += 1;
            let (fx, fy) = (f64::from(x), f64::from(y));
            assert!(
                fx >= lo[0] && fx <= hi[0] && fy >= lo[1] && fy <= hi[1],
                "the mask reaches ({x}, {y}), outside the face's box {lo:?}–{hi:?}"
            );
        }
        changed += usize::from(!same);
    }
    assert!(
        changed > 500 && masked >= changed,
        "{changed} pixels changed, {masked} masked"
    );
    let stats = &report["edit"]["photo"];
    assert!(
        stats["mouth_pixels"].as_u64().expect("count") > 0,
        "an opened mouth is filled: {stats}"
    );
}

#[test]
fn the_neutral_expression_and_another_faces_are_taken() {
    let dir = Dir::new();
    fitted(&dir, "psks-prior", false);
    edit(&dir, &["--neutral", "-o", "neutral.glb"]).ok();
    let r = read_json(&dir.join("neutral.json"));
    let beta = weights(&r, "expression_weights");
    assert!((beta[0] - 1.0).abs() < 1e-12 && beta[1..].iter().all(|&b| b == 0.0));
    edit(&dir, &["--expression-of", "neutral.json", "-o", "copy.glb"]).ok();
    assert!(max_difference(&dir.join("neutral.glb"), &dir.join("copy.glb")) <= 1e-6);
}

#[test]
fn bad_input_is_refused_and_nothing_is_written() {
    let dir = Dir::new();
    fitted(&dir, "psks-prior", false);
    let before = dir.files();
    let out = ["-o", "e.glb"];
    let run = |extra: &[&str]| {
        let mut a = extra.to_vec();
        a.extend(out);
        edit(&dir, &a)
    };
    run(&["--set", "frown=1"]).bad_input(&["--set frown=1", "no expression `frown`", "smile"]);
    run(&["--set", "20=1"]).bad_input(&["--set 20=1", "index 20", "0..20"]);
    run(&["--set", "smile=-0.5"]).bad_input(&["--set smile=-0.5", "-0.5"]);
    run(&["--set", "smile=NaN"]).bad_input(&["--set smile=NaN", "NaN"]);
    run(&["--set", "smile"]).bad_input(&["--set smile", "NAME=WEIGHT"]);
    run(&["--set", "smile=0.5", "--set", "neutral=0.1"]).bad_input(&["sum to 0.6", "neutral"]);
    run(&["--set", "smile=0.5", "--set", "2=0.1"]).bad_input(&["both set expression 2"]);
    run(&[]).bad_input(&["face.json", "nothing to edit"]);
    dir.kfm(&[
        "edit",
        "-t",
        TEMPLATE,
        "--fit",
        "missing.json",
        "--neutral",
        "-o",
        "e.glb",
    ])
    .bad_input(&["missing.json"]);
    dir.write("broken.json", "{\"version\": 2");
    dir.kfm(&[
        "edit",
        "-t",
        TEMPLATE,
        "--fit",
        "broken.json",
        "--neutral",
        "-o",
        "e.glb",
    ])
    .bad_input(&["broken.json", "not a kfm fit report"]);
    run(&["--neutral", "--out-image", "e.png"]).bad_input(&["--image"]);
    edit(&dir, &["--neutral", "-o", "face.json"]).bad_input(&["face.json"]);
    edit(&dir, &["--neutral", "-o", "e.obj"]).bad_input(&["e.obj", ".glb"]);
    dir.kfm(&[
        "edit",
        "-q",
        "-t",
        "synthetic:12x20:6",
        "--fit",
        "face.json",
        "--neutral",
        "-o",
        "e.glb",
    ])
    .bad_input(&["face.json", "synthetic:12x20:5"]);
    let broken = dir
        .files()
        .into_iter()
        .filter(|f| f != "broken.json")
        .collect::<Vec<_>>();
    assert_eq!(broken, before, "a refused edit wrote something");
}
