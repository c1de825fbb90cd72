//! The verdict (docs/verdict.md): random points are flagged, real faces are
//! not, `--reject-non-faces` skips a non-face in a batch and says so, and a
//! photo of the wrong size is flagged.
#![allow(clippy::unwrap_used)]

use crate::fit::{TEMPLATE, synthetic_faces};
use crate::util::{Dir, default_template_available, json_points, repo_root, shared_cache};
use serde_json::Value;

/// 68 points spread over a 400×400 image by a fixed linear congruence: no face.
fn random_points() -> Vec<[f64; 2]> {
    let mut s: u64 = 12345;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 * 400.0
    };
    (0..68).map(|_| [next(), next()]).collect()
}

fn verdict_of(report: &Value) -> &str {
    report["details"]["face_likeness"]["verdict"]
        .as_str()
        .unwrap_or_else(|| panic!("no details.face_likeness.verdict: {report}"))
}

fn lines(stdout: &str) -> Vec<Value> {
    stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn random_points_are_flagged_and_a_face_is_not() {
    let dir = Dir::new();
    dir.write("face.json", json_points(&synthetic_faces(1)[0]));
    dir.write("random.json", json_points(&random_points()));
    let run = dir.kfm_with_cache(
        &[
            "fit",
            "-t",
            TEMPLATE,
            "-q",
            "-l",
            "face.json",
            "random.json",
        ],
        &shared_cache(),
    );
    let out = run.ok();
    let reports = lines(&out);
    assert_eq!(verdict_of(&reports[0]), "face", "{}", reports[0]);
    assert_eq!(verdict_of(&reports[1]), "not a face", "{}", reports[1]);
    let err = run.stderr();
    assert!(
        err.contains("warning: random.json: face 0: the points do not look like a face"),
        "{err}"
    );
    assert!(!err.contains("face.json: face 0"), "{err}");
}

#[test]
fn reject_non_faces_skips_them_in_a_batch_and_names_them() {
    let dir = Dir::new();
    dir.write("lm/face.json", json_points(&synthetic_faces(1)[0]));
    dir.write("lm/random.json", json_points(&random_points()));
    let run = dir.kfm_with_cache(
        &[
            "fit",
            "-t",
            TEMPLATE,
            "-l",
            "lm",
            "--out-dir",
            "out",
            "--reject-non-faces",
        ],
        &shared_cache(),
    );
    assert_eq!(run.code(), 1, "{}", run.stderr());
    let err = run.stderr();
    assert!(
        err.contains("random.json: face 0: not a face, rejected (--reject-non-faces)"),
        "{err}"
    );
    assert!(
        err.contains("1 rejected by --reject-non-faces") && err.contains("random.json face 0"),
        "{err}"
    );
    assert!(dir.join("out/face.glb").is_file());
    assert!(!dir.join("out/random.glb").exists());
    assert!(!dir.join("out/random.json").exists());
}

#[test]
fn a_photo_of_the_wrong_size_is_flagged_and_rejected() {
    let dir = Dir::new();
    // The astronaut's .pts has no image size: any photo can be given with it.
    let pts = std::fs::read(repo_root().join("examples/astronaut.pts")).unwrap();
    dir.write("face.pts", pts);
    image::RgbImage::from_pixel(120, 90, image::Rgb([200, 150, 120]))
        .save(dir.join("small.png"))
        .unwrap();
    let args = [
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "face.pts",
        "--image",
        "small.png",
        "--report",
        "r.json",
    ];
    let run = dir.kfm_with_cache(&args, &shared_cache());
    run.ok();
    let err = run.stderr();
    assert!(
        err.contains("the photo does not agree with the points")
            && err.contains("outside the 120×90 photo"),
        "{err}"
    );
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("r.json")).unwrap()).unwrap();
    assert_eq!(verdict_of(&report), "not this photo's face", "{report}");

    let mut rejected = args.to_vec();
    rejected.push("--reject-non-faces");
    let run = dir.kfm_with_cache(&rejected, &shared_cache());
    assert_eq!(run.code(), 1, "{}", run.stderr());
    assert!(
        run.stderr().contains("not this photo's face"),
        "{}",
        run.stderr()
    );
}

#[test]
fn the_real_examples_are_faces_on_the_default_template() {
    if !default_template_available() {
        return;
    }
    let dir = Dir::new();
    let root = repo_root();
    let files: Vec<String> = [
        "examples/astronaut.json",
        "examples/camera.json",
        "examples/astronaut.pts",
        "crates/dlm/tests/data/openface.csv",
    ]
    .iter()
    .map(|f| root.join(f).to_str().unwrap().to_owned())
    .collect();
    let mut args = vec!["fit", "-q", "--reject-non-faces", "--jsonl", "-", "-l"];
    args.extend(files.iter().map(String::as_str));
    let run = dir.kfm(&args);
    let out = run.ok();
    // OpenFace's lost frame is a skipped line, not a fit.
    let reports: Vec<Value> = lines(&out)
        .into_iter()
        .filter(|r| r.get("skipped").is_none())
        .collect();
    assert!(reports.len() >= 5, "{out}");
    for r in &reports {
        assert_eq!(verdict_of(r), "face", "{r}");
    }
    assert!(!run.stderr().contains("warning"), "{}", run.stderr());
}

#[test]
fn a_photo_of_the_right_size_but_another_picture_is_flagged_and_rejected() {
    let dir = Dir::new();
    let root = repo_root();
    dir.write(
        "face.pts",
        std::fs::read(root.join("examples/astronaut.pts")).unwrap(),
    );
    // The astronaut's own photo, upside down: the same size and colours, the
    // same edges, but none where the points are.
    let photo = image::open(root.join("examples/astronaut.png"))
        .unwrap()
        .to_rgb8();
    image::imageops::flip_vertical(&photo)
        .save(dir.join("wrong.png"))
        .unwrap();
    photo.save(dir.join("right.png")).unwrap();
    let args = |photo: &'static str| {
        vec![
            "fit", "-t", TEMPLATE, "-l", "face.pts", "--image", photo, "--report", "r.json",
        ]
    };
    let report = || -> Value {
        serde_json::from_str(&std::fs::read_to_string(dir.join("r.json")).unwrap()).unwrap()
    };
    let run = dir.kfm_with_cache(&args("right.png"), &shared_cache());
    run.ok();
    assert!(!run.stderr().contains("does not agree"), "{}", run.stderr());
    let right = report();
    assert_eq!(right["details"]["face_likeness"]["photo"], "", "{right}");
    assert!(
        right["details"]["face_likeness"]["photo_edge_score"]
            .as_f64()
            .unwrap()
            >= 0.25,
        "{right}"
    );

    let run = dir.kfm_with_cache(&args("wrong.png"), &shared_cache());
    run.ok();
    let err = run.stderr();
    assert!(
        err.contains("the photo does not agree with the points")
            && err.contains("do not sit on the photo's edges"),
        "{err}"
    );
    let wrong = report();
    assert_eq!(verdict_of(&wrong), "not this photo's face", "{wrong}");

    let mut rejected = args("wrong.png");
    rejected.push("--reject-non-faces");
    let run = dir.kfm_with_cache(&rejected, &shared_cache());
    assert_eq!(run.code(), 1, "{}", run.stderr());
    assert!(
        run.stderr().contains("not this photo's face"),
        "{}",
        run.stderr()
    );
}
