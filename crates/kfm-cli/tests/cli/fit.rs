//! `kfm fit`: single faces, batches, bad input, outputs.

use crate::util::{Dir, face_points, json_points, read_glb, repo_root, validate_glb};
use kfm::psks::eval::{SyntheticEvalOptions, ground_truth_faces};
use kfm::template::synthetic::{SyntheticSpec, generate};
use serde_json::Value;
use std::path::Path;

/// The synthetic template the tests fit against: small, so the tests stay fast.
pub(crate) const TEMPLATE: &str = "synthetic:12x20:5";

/// Landmarks of `faces` synthetic faces of held-out identities of `TEMPLATE`'s
/// generator (seed 5, identities 12 and up are not in the template).
pub(crate) fn synthetic_faces(faces: usize) -> Vec<[[f64; 2]; 68]> {
    let spec: SyntheticSpec = "16x20:5".parse().expect("spec");
    let db = generate(&spec);
    let options = SyntheticEvalOptions {
        faces,
        noise_iod: 0.005,
        seed: 9,
        ..Default::default()
    };
    ground_truth_faces(&db, 12..16, &options)
        .into_iter()
        .map(|f| f.landmarks)
        .collect()
}

pub(crate) fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// The report's 68 `landmark_vertices`, read from the glb's POSITION and
/// projected through its `image_from_model`, land on its `fitted_landmarks`
/// within 0.5 px.
#[track_caller]
pub(crate) fn assert_mesh_matches_report(glb: &Path, report: &Value) {
    let positions: Vec<[f64; 3]> = read_glb(glb)
        .positions()
        .iter()
        .map(|p| p.map(f64::from))
        .collect();
    assert_positions_match_report(&positions, report, &glb.display().to_string());
}

/// `positions` (a mesh's vertices, as written or as an importer made them)
/// at the report's 68 landmark vertices, projected through its
/// `image_from_model` (and its camera's perspective part, when it has one),
/// land on its `fitted_landmarks` within 0.5 px.
#[track_caller]
pub(crate) fn assert_positions_match_report(positions: &[[f64; 3]], report: &Value, what: &str) {
    let m: Vec<Vec<f64>> = report["image_from_model"]
        .as_array()
        .expect("2x4")
        .iter()
        .map(f64s)
        .collect();
    let fitted: Vec<Vec<f64>> = report["fitted_landmarks"]
        .as_array()
        .expect("68")
        .iter()
        .map(f64s)
        .collect();
    let mut vertices: Vec<usize> = report["landmark_vertices"]
        .as_array()
        .expect("68")
        .iter()
        .map(|v| v.as_u64().expect("index") as usize)
        .collect();
    // psks-prior fits the jaw points 0–16 at the outline vertices it records.
    if let Some(jaw) = report["details"]["jaw_vertices"].as_array() {
        for (j, v) in jaw.iter().enumerate() {
            vertices[j] = v.as_u64().expect("index") as usize;
        }
    }
    assert_eq!((fitted.len(), vertices.len()), (68, 68));
    // A perspective camera: the head origin, seen at `image_from_model`'s
    // translation t, lies at C = ((t − c)·depth/f with y up, −depth) in the
    // camera frame, and a posed point P at c + f·(C + P)/(depth − P_z), y down.
    let perspective = &report["camera"]["perspective"];
    let project = |p: [f64; 3]| -> Vec<f64> {
        if perspective.is_null() {
            return (0..2)
                .map(|r| m[r][0] * p[0] + m[r][1] * p[1] + m[r][2] * p[2] + m[r][3])
                .collect();
        }
        let f = perspective["focal_px"].as_f64().expect("focal_px");
        let depth = perspective["depth"].as_f64().expect("depth");
        let c = f64s(&perspective["principal_point"]);
        let k = depth / f;
        let (x0, y0) = ((m[0][3] - c[0]) * k, -(m[1][3] - c[1]) * k);
        let z = depth - p[2];
        vec![c[0] + f * (x0 + p[0]) / z, c[1] - f * (y0 + p[1]) / z]
    };
    for (j, (&v, f)) in vertices.iter().zip(&fitted).enumerate() {
        let px = project(positions[v]);
        let err = (px[0] - f[0]).hypot(px[1] - f[1]);
        assert!(
            err < 0.5,
            "{what}: landmark {j}: vertex {v} projects to {px:?}, the report says {f:?} ({err} px)"
        );
    }
}

#[test]
fn synthetic_face_glb_agrees_with_its_report() {
    let dir = Dir::new();
    let face = &synthetic_faces(1)[0];
    dir.write("face.json", json_points(face));
    // The default report, face.json, would overwrite the input: refused.
    dir.kfm(&[
        "fit",
        "--template",
        TEMPLATE,
        "--landmarks",
        "face.json",
        "--out",
        "face.glb",
    ])
    .bad_input(&["face.json", "--report"]);
    assert_eq!(dir.files(), ["face.json"]);

    let dir = Dir::new();
    dir.write("in.json", json_points(face));
    dir.kfm(&["fit", "-t", TEMPLATE, "-l", "in.json", "-o", "face.glb"])
        .ok();
    assert_eq!(dir.files(), ["face.glb", "face.json", "in.json"]);
    let report = read_json(&dir.join("face.json"));
    let m: Vec<Vec<f64>> = report["image_from_model"]
        .as_array()
        .expect("2x4")
        .iter()
        .map(f64s)
        .collect();
    assert_eq!((m.len(), m[0].len()), (2, 4));
    // A scaled orthographic camera: orthogonal rows of equal norm.
    let dot: f64 = (0..3).map(|c| m[0][c] * m[1][c]).sum();
    let n0: f64 = (0..3).map(|c| m[0][c] * m[0][c]).sum::<f64>().sqrt();
    let n1: f64 = (0..3).map(|c| m[1][c] * m[1][c]).sum::<f64>().sqrt();
    assert!(
        dot.abs() < 1e-9 * n0 * n1 && (n0 - n1).abs() < 1e-9 * n0,
        "{m:?}"
    );

    assert_mesh_matches_report(&dir.join("face.glb"), &report);
    // The fit is good: the input is a face of the same family.
    assert!(
        report["nme"].as_f64().expect("nme") < 0.05,
        "{}",
        report["nme"]
    );
    for key in [
        "identity_weights",
        "expression_weights",
        "camera",
        "pose",
        "kendall_error",
        "timings_ms",
        "details",
    ] {
        assert!(!report[key].is_null(), "report lacks {key}");
    }
    assert_eq!(report["method"], "psks-prior");
    assert_eq!(report["version"], 2);
    // psks-prior's own record: the initial template face, the jaw
    // correspondences and the residual history.
    for key in [
        "initial_template",
        "jaw_vertices",
        "residual_history",
        "jaw",
    ] {
        assert!(!report["details"][key].is_null(), "details lack {key}");
    }
    assert_eq!(
        report["details"]["jaw_vertices"].as_array().map(Vec::len),
        Some(17)
    );
    validate_glb(&dir.join("face.glb"));
}

#[test]
fn obj_output_preview_and_explicit_report() {
    let dir = Dir::new();
    dir.write("in.json", json_points(&synthetic_faces(1)[0]));
    dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "in.json",
        "-o",
        "face.obj",
        "--report",
        "r.json",
        "--preview",
        "p.png",
    ])
    .ok();
    let files = dir.files();
    for f in ["face.obj", "r.json", "p.png"] {
        assert!(files.contains(&f.to_owned()), "{files:?} lacks {f}");
    }
    let obj = std::fs::read_to_string(dir.join("face.obj")).expect("obj");
    assert!(obj.lines().filter(|l| l.starts_with("v ")).count() > 100);
    assert!(obj.lines().any(|l| l.starts_with("f ")));
    let png = std::fs::read(dir.join("p.png")).expect("png");
    assert_eq!(&png[1..4], b"PNG");
}

#[test]
fn textured_fit_of_the_example_photo_validates() {
    let dir = Dir::new();
    let examples = repo_root().join("examples");
    let landmarks = examples.join("astronaut.json");
    let image = examples.join("astronaut.png");
    dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        landmarks.to_str().expect("utf-8"),
        "--image",
        image.to_str().expect("utf-8"),
        "-o",
        "astronaut.glb",
        "--preview",
        "astronaut.png",
    ])
    .ok();
    validate_glb(&dir.join("astronaut.glb"));
    let doc = read_glb(&dir.join("astronaut.glb")).doc;
    assert_eq!(doc.images().count(), 1, "the photo is embedded");
    assert!(
        doc.materials()
            .any(|m| m.pbr_metallic_roughness().base_color_texture().is_some())
    );
}

#[test]
fn batch_fits_the_good_files_and_reports_the_bad_one() {
    let dir = Dir::new();
    for (i, face) in synthetic_faces(3).iter().enumerate() {
        dir.write(&format!("in/face{i}.json"), json_points(face));
    }
    dir.write("in/broken.json", "[[1, 2], [3, 4]]");
    let run = dir.kfm(&["fit", "-t", TEMPLATE, "-l", "in", "--out-dir", "out"]);
    assert_eq!(run.code(), 1, "{}", run.stderr());
    let err = run.stderr();
    assert!(err.contains("broken.json"), "{err}");
    assert!(err.contains("fitted 3 of 4"), "{err}");
    let mut out: Vec<String> = std::fs::read_dir(dir.join("out"))
        .expect("out dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    out.sort();
    assert_eq!(
        out,
        [
            "face0.glb",
            "face0.json",
            "face1.glb",
            "face1.json",
            "face2.glb",
            "face2.json"
        ]
    );
    validate_glb(&dir.join("out/face1.glb"));
}

#[test]
fn batch_of_good_files_exits_0() {
    let dir = Dir::new();
    let mut args = vec![
        "fit",
        "-t",
        TEMPLATE,
        "--out-dir",
        "out",
        "--format",
        "obj",
        "-l",
    ];
    let names: Vec<String> = (0..2).map(|i| format!("f{i}.pts")).collect();
    for (name, face) in names.iter().zip(synthetic_faces(2)) {
        let mut s = String::from("version: 1\nn_points: 68\n{\n");
        for p in face {
            s.push_str(&format!("{} {}\n", p[0] + 1.0, p[1] + 1.0));
        }
        s.push_str("}\n");
        dir.write(name, s);
    }
    args.extend(names.iter().map(String::as_str));
    let run = dir.kfm(&args);
    assert_eq!(run.code(), 0, "{}", run.stderr());
    assert!(run.stderr().contains("fitted 2 of 2"));
    for stem in ["f0", "f1"] {
        let obj = std::fs::read_to_string(dir.join(&format!("out/{stem}.obj"))).expect("obj");
        assert!(
            obj.lines().any(|l| l.starts_with("f ")),
            "{stem}.obj has no faces"
        );
        assert!(dir.join(&format!("out/{stem}.json")).is_file());
    }
}

/// Every bad landmark input of the foundation issue, through `kfm fit`: exit 2,
/// one line naming the file, and no output at all.
#[test]
fn bad_landmark_files_exit_2_and_write_nothing() {
    let dir = Dir::new();
    let mut face = face_points(4);
    let good = json_points(&face);
    let mut absurd = face.clone();
    absurd[7][1] = 1e12;
    face.pop();
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("count.json", json_points(&face).into_bytes()),
        ("flat.json", b"[1, 2, 3]".to_vec()),
        ("absurd.json", json_points(&absurd).into_bytes()),
        (
            "coincident.json",
            json_points(&vec![[5.0, 5.0]; 68]).into_bytes(),
        ),
        (
            "collinear.json",
            json_points(
                &(0..68)
                    .map(|i| [i as f64, 2.0 * i as f64])
                    .collect::<Vec<_>>(),
            )
            .into_bytes(),
        ),
        (
            "utf8.pts",
            b"version: 1\nn_points: 68\n{\n\xfe\xff\n}\n".to_vec(),
        ),
        (
            // One face as a list of faces is fine (face_alignment's output);
            // a list of lists of faces is one level too deep.
            "nested.json",
            format!("{{\"landmarks\": [[{good}]]}}").into_bytes(),
        ),
        ("garbage.json", b"{not json".to_vec()),
        ("empty.pts", Vec::new()),
    ];
    for (name, bytes) in &cases {
        dir.write(name, bytes);
        dir.kfm(&["fit", "-t", TEMPLATE, "-l", name, "-o", "face.glb"])
            .bad_input(&[name]);
        assert!(
            !dir.join("face.glb").exists() && !dir.join("face.json").exists(),
            "{name} left output"
        );
    }
    dir.kfm(&["fit", "-t", TEMPLATE, "-l", "nope.json", "-o", "face.glb"])
        .bad_input(&["nope.json"]);
    let big = vec![b' '; 17 << 20];
    dir.write("big.json", big);
    dir.kfm(&["fit", "-t", TEMPLATE, "-l", "big.json", "-o", "face.glb"])
        .bad_input(&["big.json"]);
    let leftovers: Vec<String> = dir
        .files()
        .into_iter()
        .filter(|f| f.starts_with("face"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn unwritable_output_fails_and_leaves_nothing() {
    let dir = Dir::new();
    dir.write("in.json", json_points(&synthetic_faces(1)[0]));
    dir.write("file", "a file, not a directory");
    let run = dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "in.json",
        "-o",
        "file/face.glb",
    ]);
    assert_eq!(run.code(), 1, "{}", run.stderr());
    assert!(run.stderr().contains("file/face.glb"), "{}", run.stderr());
    // The report's location is fine, but it must not be left alone either.
    let run = dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "in.json",
        "-o",
        "face.glb",
        "--report",
        "file/r.json",
    ]);
    assert_eq!(run.code(), 1, "{}", run.stderr());
    assert!(run.stderr().contains("file/r.json"), "{}", run.stderr());
    assert_eq!(
        dir.files(),
        ["file", "in.json"],
        "no output may be left behind"
    );
}

#[test]
fn wrong_extension_and_missing_template_are_bad_input() {
    let dir = Dir::new();
    dir.write("in.json", json_points(&face_points(1)));
    dir.kfm(&[
        "fit", "-t", TEMPLATE, "-l", "in.json", "-o", "face.glb", "--format", "obj",
    ])
    .bad_input(&["--format"]);
    dir.kfm(&["fit", "-t", TEMPLATE, "-l", "in.json", "-o", "face.fbx"])
        .bad_input(&["face.fbx", ".glb"]);
    dir.kfm(&[
        "fit",
        "-t",
        "no/such/template",
        "-l",
        "in.json",
        "-o",
        "face.glb",
    ])
    .bad_input(&["no/such/template"]);
    dir.kfm(&[
        "fit",
        "-t",
        "synthetic:0x3",
        "-l",
        "in.json",
        "-o",
        "face.glb",
    ])
    .bad_input(&["synthetic:0x3"]);
    dir.kfm(&[
        "fit", "-t", TEMPLATE, "-l", "in.json", "-o", "f.glb", "--search", "fast",
    ])
    .bad_input(&["--search", "fast"]);
    dir.kfm(&[
        "fit", "-t", TEMPLATE, "-l", "in.json", "-o", "f.glb", "--dlm", "x",
    ])
    .bad_input(&["--dlm"]);
    dir.kfm(&[
        "fit", "-t", TEMPLATE, "-l", "in.json", "-o", "f.glb", "--method", "eos",
    ])
    .bad_input(&["--method", "eos", "psks-refine"]);
    dir.kfm(&[
        "fit", "-t", TEMPLATE, "-l", "in.json", "-o", "f.glb", "--image", "nope.png",
    ])
    .bad_input(&["nope.png"]);
    assert_eq!(dir.files(), ["in.json"]);
}

#[test]
fn outputs_never_overwrite_inputs_or_each_other() {
    let dir = Dir::new();
    let photo = std::fs::read(repo_root().join("examples/astronaut.png")).expect("photo");
    dir.write("photo.png", &photo);
    let landmarks = std::fs::read(repo_root().join("examples/astronaut.json")).expect("landmarks");
    dir.write("in.json", &landmarks);
    let base = [
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "in.json",
        "--image",
        "photo.png",
    ];
    let with = |extra: &[&'static str]| {
        let mut args = base.to_vec();
        args.extend_from_slice(extra);
        args
    };
    dir.kfm(&with(&["-o", "f.glb", "--preview", "photo.png"]))
        .bad_input(&["photo.png", "overwrite"]);
    dir.kfm(&with(&["-o", "f.glb", "--report", "in.json"]))
        .bad_input(&["in.json", "overwrite"]);
    dir.kfm(&with(&["-o", "f.glb", "--report", "f.glb"]))
        .bad_input(&["f.glb", "two outputs"]);
    dir.kfm(&with(&["-o", "f.glb", "--preview", "./f.json"]))
        .bad_input(&["f.json", "two outputs"]);
    assert_eq!(dir.files(), ["in.json", "photo.png"]);
    assert_eq!(
        std::fs::read(dir.join("photo.png")).expect("photo"),
        photo,
        "the photo is untouched"
    );
}

#[test]
fn a_photo_of_another_size_than_the_landmarks_is_bad_input() {
    let dir = Dir::new();
    let camera = repo_root().join("examples/camera.png");
    let astronaut = repo_root().join("examples/astronaut.json");
    let run = dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        astronaut.to_str().expect("utf-8"),
        "--image",
        camera.to_str().expect("utf-8"),
        "-o",
        "f.glb",
    ]);
    run.bad_input(&["camera.png", "astronaut.json", "512×512", "415×415"]);
    assert!(dir.files().is_empty());
}

#[test]
fn a_batch_never_overwrites_its_inputs() {
    let dir = Dir::new();
    let face = json_points(&synthetic_faces(1)[0]);
    dir.write("out/face.json", &face);
    dir.write("out/other.json", &face);
    // Refused once, before any file: not once per input.
    let run = dir.kfm(&["fit", "-t", TEMPLATE, "-l", "out", "--out-dir", "out"]);
    run.bad_input(&["--out-dir out", "folder of the landmark files"]);
    assert_eq!(
        std::fs::read_to_string(dir.join("out/face.json")).expect("input"),
        face
    );
    assert!(!dir.join("out/face.glb").exists());
}

/// `--refine` never fits worse, and its affine weights still regenerate a mesh
/// whose landmark vertices land on the fitted landmarks.
#[test]
fn refine_fits_at_least_as_well_and_the_mesh_agrees() {
    let dir = Dir::new();
    dir.write("in.json", json_points(&synthetic_faces(2)[1]));
    // `--refine` is kept as the alias of `--method psks-refine`: the same fit.
    for (out, extra) in [
        ("plain.glb", &["--method", "psks"][..]),
        ("refined.glb", &["--refine"][..]),
        ("method.glb", &["--method", "psks-refine"][..]),
    ] {
        let mut args = vec!["fit", "-t", TEMPLATE, "-l", "in.json", "-o", out];
        args.extend_from_slice(extra);
        dir.kfm(&args).ok();
    }
    let same = read_json(&dir.join("method.json"));
    let plain = read_json(&dir.join("plain.json"));
    let refined = read_json(&dir.join("refined.json"));
    assert_eq!(same["identity_weights"], refined["identity_weights"]);
    assert_eq!(same["fitted_landmarks"], refined["fitted_landmarks"]);
    let nme = |r: &Value| r["nme"].as_f64().expect("nme");
    assert!(
        nme(&refined) <= nme(&plain),
        "refined {} > plain {}",
        nme(&refined),
        nme(&plain)
    );
    assert_eq!(refined["method"], "psks-refine");
    let alpha_sum: f64 = f64s(&refined["identity_weights"]).iter().sum();
    assert!((alpha_sum - 1.0).abs() < 1e-9, "Σα = {alpha_sum}");
    assert_mesh_matches_report(&dir.join("refined.glb"), &refined);
    validate_glb(&dir.join("refined.glb"));
}

/// `kfm fit --help` lists every fitting method.
#[test]
fn help_lists_the_methods() {
    let dir = Dir::new();
    let help = dir.kfm(&["fit", "--help"]);
    let out = help.stdout();
    for method in ["psks ", "psks-refine"] {
        assert!(out.contains(method), "--help lacks {method}: {out}");
    }
    assert!(out.contains("--method"), "{out}");
}

/// The principal point is the image centre when the size is known, the
/// landmarks' centroid or a given pixel on request, and the report says
/// which; it moves the pose of an off-centre face.
#[test]
fn the_principal_point_is_chosen_and_reported() {
    let dir = Dir::new();
    let astronaut = std::fs::read(repo_root().join("examples/astronaut.json")).unwrap();
    dir.write("face.json", &astronaut);
    let fit = |extra: &[&str]| -> serde_json::Value {
        let mut args = vec!["fit", "-t", TEMPLATE, "-l", "face.json", "--jsonl", "-"];
        args.extend_from_slice(extra);
        serde_json::from_str(dir.kfm(&args).ok().trim()).expect("one report line")
    };
    let source = |r: &serde_json::Value| r["details"]["principal_point_source"].clone();
    let point = |r: &serde_json::Value| r["camera"]["perspective"]["principal_point"].clone();
    // astronaut.json gives its image size (415×415).
    let auto = fit(&[]);
    assert_eq!(source(&auto), "image_centre");
    assert_eq!(point(&auto), serde_json::json!([207.5, 207.5]));
    assert_eq!(fit(&["--principal-point", "center"])["pose"], auto["pose"]);
    let centroid = fit(&["--principal-point", "landmarks"]);
    assert_eq!(source(&centroid), "landmark_centroid");
    assert_ne!(centroid["pose"], auto["pose"], "the face is off-centre");
    let given = fit(&["--principal-point", "100,120"]);
    assert_eq!(source(&given), "given");
    assert_eq!(point(&given), serde_json::json!([100.0, 120.0]));
    dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "face.json",
        "--principal-point",
        "middle",
    ])
    .bad_input(&["--principal-point middle"]);
    dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "face.json",
        "--method",
        "psks",
        "--principal-point",
        "center",
    ])
    .bad_input(&["--principal-point is an option of --method psks-prior"]);
}
