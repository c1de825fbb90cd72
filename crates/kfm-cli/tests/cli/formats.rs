//! `kfm fit` on the files detectors write (fixtures in `crates/dlm/tests/data/`,
//! written as the tools write them): one test per format, through the binary.

use crate::fit::TEMPLATE;
use crate::util::{Dir, face_points, repo_root};
use serde_json::Value;
use std::path::Path;

fn fixture(name: &str) -> String {
    repo_root()
        .join("crates/dlm/tests/data")
        .join(name)
        .to_string_lossy()
        .into_owned()
}

fn report(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Fits `file` to `out` with extra `args`; returns the reports written, by name.
fn fit_to(dir: &Dir, file: &str, out: &str, args: &[&str]) -> String {
    let mut all = vec!["fit", "-t", TEMPLATE, "-l", file, "--out", out];
    all.extend_from_slice(args);
    dir.kfm(&all).ok()
}

fn assert_fitted(report: &Value, format: &str, index: u64) {
    assert_eq!(report["source"]["format"], format, "{report}");
    assert_eq!(report["source"]["index"], index, "{report}");
    assert!(
        report["kendall_error"]
            .as_f64()
            .is_some_and(|e| e.is_finite() && e < 0.5),
        "{report}"
    );
    assert!(
        report["mesh_blake3"]
            .as_str()
            .is_some_and(|s| s.len() == 64)
    );
}

#[test]
fn face_alignment_one_face_list_gives_one_output() {
    let dir = Dir::new();
    fit_to(&dir, &fixture("face_alignment_one.json"), "face.glb", &[]);
    assert_eq!(dir.files(), ["face.glb", "face.json"]);
    let r = report(&dir.join("face.json"));
    assert_fitted(&r, "json", 0);
    assert_eq!(r["source"]["normalised"], false);
}

#[test]
fn several_faces_fit_all_as_stem_n_and_face_n_picks_one() {
    let dir = Dir::new();
    let out = fit_to(
        &dir,
        &fixture("face_alignment_two_3d.json"),
        "face.glb",
        &[],
    );
    assert_eq!(out.lines().count(), 2, "{out}");
    assert_eq!(
        dir.files(),
        ["face_0.glb", "face_0.json", "face_1.glb", "face_1.json"]
    );
    for n in 0..2 {
        let r = report(&dir.join(&format!("face_{n}.json")));
        assert_fitted(&r, "json", n);
        assert_eq!(r["mesh"], format!("face_{n}.glb"));
    }
    let one = Dir::new();
    fit_to(
        &one,
        &fixture("face_alignment_two_3d.json"),
        "second.glb",
        &["--face", "1"],
    );
    assert_eq!(one.files(), ["second.glb", "second.json"]);
    assert_fitted(&report(&one.join("second.json")), "json", 1);
    // A face the file does not hold is bad input naming the file and the faces.
    one.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        &fixture("face_alignment_two_3d.json"),
        "--out",
        "x.glb",
        "--face",
        "2",
    ])
    .bad_input(&["face_alignment_two_3d.json", "no face 2", "0 to 1"]);
    assert!(!one.join("x.glb").exists());
}

#[test]
fn openface_csv_gives_one_output_per_row_and_keeps_its_metadata() {
    let dir = Dir::new();
    let run = dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        &fixture("openface.csv"),
        "--out-dir",
        "out",
    ]);
    run.ok();
    // Row 2 has success 0: skipped and said so, not a failure.
    assert!(
        run.stderr().contains("skipped") && run.stderr().contains("face 2"),
        "{}",
        run.stderr()
    );
    assert!(
        run.stderr().contains("fitted 3 of 3 faces"),
        "{}",
        run.stderr()
    );
    let names: Vec<String> = std::fs::read_dir(dir.join("out"))
        .expect("out")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".json"))
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    assert_eq!(
        names,
        ["openface_0.json", "openface_1.json", "openface_3.json"]
    );
    let rows = [(0, 1, 0, 0.98), (1, 1, 1, 0.93), (3, 2, 1, 0.95)];
    for (index, frame, face_id, confidence) in rows {
        let r = report(&dir.join(&format!("out/openface_{index}.json")));
        assert_fitted(&r, "openface_csv", index);
        assert_eq!(r["source"]["frame"], frame, "{r}");
        assert_eq!(r["source"]["face_id"], face_id, "{r}");
        assert!(r["source"]["timestamp"].is_number(), "{r}");
        let c = r["source"]["confidence"].as_f64().expect("confidence");
        assert!((c - confidence).abs() < 0.015, "{r}");
    }
}

#[test]
fn savetxt_text_in_2d_3d_and_comma_forms() {
    for file in ["savetxt.txt", "savetxt_3d.txt", "savetxt_comma.csv"] {
        let dir = Dir::new();
        fit_to(&dir, &fixture(file), "face.glb", &[]);
        assert_fitted(&report(&dir.join("face.json")), "text", 0);
    }
}

#[test]
fn mediapipe_meshes_need_the_image_size_and_are_never_taken_as_pixels() {
    for file in ["mediapipe_478.json", "mediapipe_tasks.json"] {
        let dir = Dir::new();
        // Without a size: refused, naming the flags that give it.
        dir.kfm(&[
            "fit",
            "-t",
            TEMPLATE,
            "-l",
            &fixture(file),
            "--out",
            "face.glb",
        ])
        .bad_input(&[
            file,
            "normalised",
            "--image-size WxH",
            "--image PHOTO",
            "--pixels",
        ]);
        assert!(dir.files().is_empty(), "{:?}", dir.files());
        // The size from --image-size, or from the photo (the astronaut is 415×415).
        fit_to(
            &dir,
            &fixture(file),
            "sized.glb",
            &["--image-size", "415x415"],
        );
        let sized = report(&dir.join("sized.json"));
        assert_fitted(&sized, "json", 0);
        assert_eq!(sized["source"]["normalised"], true);
        assert_eq!(sized["source"]["points_in_file"], 478);
        let photo = repo_root().join("examples/astronaut.png");
        fit_to(
            &dir,
            &fixture(file),
            "photo.glb",
            &["--image", &photo.to_string_lossy()],
        );
        let textured = report(&dir.join("photo.json"));
        assert_eq!(
            textured["pose"], sized["pose"],
            "the photo's size scales as --image-size does"
        );
        // Scaled to pixels: the fitted landmarks lie inside the 415×415 image.
        let fitted: Vec<f64> = textured["fitted_landmarks"]
            .as_array()
            .expect("fitted_landmarks")
            .iter()
            .flat_map(|p| {
                p.as_array()
                    .expect("point")
                    .iter()
                    .map(|v| v.as_f64().expect("number"))
            })
            .collect();
        assert!(
            fitted.iter().all(|v| (20.0..400.0).contains(v)),
            "{fitted:?}"
        );
    }
    let dir = Dir::new();
    dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        &fixture("mediapipe_478.json"),
        "--image-size",
        "415",
        "--out",
        "f.glb",
    ]);
    let run = dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        &fixture("mediapipe_478.json"),
        "--image-size",
        "0x415",
        "--out",
        "f.glb",
    ]);
    assert_eq!(run.code(), 2, "{}", run.stderr());
    assert!(run.stderr().contains("--image-size"), "{}", run.stderr());
}

#[test]
fn point_objects_and_a_declared_image_size_are_read() {
    let dir = Dir::new();
    let points = face_points(3);
    let objects: Vec<Value> = points
        .iter()
        .map(|[x, y]| serde_json::json!({"x": x, "y": y, "visibility": 0.9}))
        .collect();
    dir.write("in_xy.json", serde_json::to_string(&objects).expect("json"));
    fit_to(&dir, "in_xy.json", "xy.glb", &[]);
    assert_fitted(&report(&dir.join("xy.json")), "json", 0);
    // Normalised, with the size in the file: scaled, no flag needed.
    let normalised: Vec<[f64; 2]> = points.iter().map(|[x, y]| [x / 400.0, y / 300.0]).collect();
    dir.write(
        "in_n.json",
        serde_json::json!({"landmarks": normalised, "image": {"width": 400, "height": 300}})
            .to_string(),
    );
    fit_to(&dir, "in_n.json", "n.glb", &[]);
    let n = report(&dir.join("n.json"));
    assert_eq!(n["source"]["normalised"], true);
}

#[test]
fn pixels_says_that_tiny_coordinates_are_pixels() {
    let dir = Dir::new();
    let tiny: Vec<[f64; 2]> = face_points(4)
        .iter()
        .map(|[x, y]| [x / 500.0, y / 500.0])
        .collect();
    dir.write("tiny.json", serde_json::to_string(&tiny).expect("json"));
    dir.kfm(&["fit", "-t", TEMPLATE, "-l", "tiny.json", "--out", "t.glb"])
        .bad_input(&["tiny.json", "--pixels"]);
    fit_to(&dir, "tiny.json", "t.glb", &["--pixels"]);
    let r = report(&dir.join("t.json"));
    assert_eq!(r["source"]["normalised"], false);
}

#[test]
fn ibug_pts_is_read_one_based() {
    let dir = Dir::new();
    // On a 1/64 px grid, so that `x + 1 − 1` is `x` exactly: the fit may
    // turn a rounding difference in its input into a visible one (a jaw pick
    // or a bound taken or not).
    let points: Vec<[f64; 2]> = face_points(5)
        .iter()
        .map(|p| p.map(|v| (v * 64.0).round() / 64.0))
        .collect();
    let mut pts = String::from("version: 1\nn_points: 68\n{\n");
    for [x, y] in &points {
        pts.push_str(&format!("{} {}\n", x + 1.0, y + 1.0));
    }
    pts.push_str("}\n");
    dir.write("face.pts", pts);
    dir.write(
        "face_px.json",
        serde_json::to_string(&points).expect("json"),
    );
    fit_to(&dir, "face.pts", "a.glb", &[]);
    fit_to(&dir, "face_px.json", "b.glb", &[]);
    let (a, b) = (report(&dir.join("a.json")), report(&dir.join("b.json")));
    assert_eq!(a["source"]["format"], "pts");
    for angle in ["yaw_deg", "pitch_deg", "roll_deg"] {
        let (x, y) = (
            a["pose"][angle].as_f64().expect("angle"),
            b["pose"][angle].as_f64().expect("angle"),
        );
        assert!((x - y).abs() < 1e-6, "{angle}: {x} vs {y}");
    }
}
