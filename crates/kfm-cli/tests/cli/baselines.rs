//! `kfm fit --method 3dmm|bilinear`: the paper's competitors write the same
//! glb and report as the other methods; their options are refused clearly
//! where they do not apply.

use crate::fit::{TEMPLATE, assert_mesh_matches_report, read_json, synthetic_faces};
use crate::util::{Dir, json_points, validate_glb};

#[test]
fn baseline_fits_write_a_valid_glb_that_agrees_with_the_report() {
    let dir = Dir::new();
    dir.write("in.json", json_points(&synthetic_faces(2)[1]));
    for method in ["3dmm", "bilinear"] {
        let out = format!("{method}.glb");
        dir.kfm(&[
            "fit", "-t", TEMPLATE, "-l", "in.json", "-o", &out, "--method", method,
        ])
        .ok();
        let report = read_json(&dir.join(&format!("{method}.json")));
        assert_eq!(report["method"], method);
        assert_eq!(report["version"], 2);
        let nme = report["nme"].as_f64().expect("nme");
        assert!(nme < 0.05, "{method}: NME {nme}");
        assert_eq!(
            report["details"]["jaw_vertices"].as_array().map(Vec::len),
            Some(17),
            "{method}"
        );
        assert!(report["details"]["residual_history"].is_array(), "{method}");
        assert_mesh_matches_report(&dir.join(&out), &report);
        validate_glb(&dir.join(&out));
    }
    // --jaw applies to both.
    dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "in.json",
        "-o",
        "fixed.glb",
        "--method",
        "bilinear",
        "--jaw",
        "fixed",
    ])
    .ok();
    assert_eq!(
        read_json(&dir.join("fixed.json"))["details"]["jaw"],
        "fixed"
    );
}

#[test]
fn options_of_other_methods_are_refused_for_the_baselines() {
    let dir = Dir::new();
    dir.write("in.json", json_points(&synthetic_faces(1)[0]));
    for (method, extra, says) in [
        ("3dmm", &["--focal-length", "800"][..], "--focal-length"),
        ("bilinear", &["--search", "paper"][..], "--search"),
        ("3dmm", &["--dlm", "paper"][..], "--dlm"),
        ("bilinear", &["--refine"][..], "--refine"),
        ("3dmm", &["--jaw", "sideways"][..], "sideways"),
    ] {
        let mut args = vec![
            "fit", "-t", TEMPLATE, "-l", "in.json", "-o", "out.glb", "--method", method,
        ];
        args.extend_from_slice(extra);
        dir.kfm(&args).bad_input(&[says]);
        assert_eq!(
            dir.files(),
            ["in.json"],
            "{method} {extra:?} wrote something"
        );
    }
    dir.kfm(&[
        "fit", "-t", TEMPLATE, "-l", "in.json", "-o", "out.glb", "--method", "eos",
    ])
    .bad_input(&["eos", "3dmm", "bilinear"]);
}

#[test]
fn help_lists_the_baselines() {
    let dir = Dir::new();
    let out = dir.kfm(&["fit", "--help"]).stdout();
    for method in ["3dmm", "bilinear", "FaceWarehouse", "morphable"] {
        assert!(out.contains(method), "--help lacks {method}: {out}");
    }
}

#[test]
fn eval_compare_scores_every_method_and_refuses_bad_options() {
    let dir = Dir::new();
    dir.write("real/a.json", json_points(&synthetic_faces(1)[0]));
    let out = dir
        .kfm(&[
            "eval",
            "compare",
            "-t",
            TEMPLATE,
            "--faces",
            "6",
            "--held-out",
            "3",
            "--methods",
            "psks,3dmm,bilinear",
            "--real",
            "real",
            "--json",
        ])
        .ok();
    let report: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    let methods = report["methods"].as_array().expect("methods");
    assert_eq!(methods.len(), 3);
    for m in methods {
        let all = &m["groups"]["synthetic"]["all"];
        assert_eq!(all["faces"], 6, "{m}");
        assert!(all["kendall_error"].as_f64().expect("kendall") > 0.0);
        assert_eq!(m["groups"]["real"]["all"]["faces"], 1, "{m}");
        assert!(m["paper_seconds"].is_array(), "{m}");
    }
    // Seeded: the accuracy is the same on a rerun.
    let again: serde_json::Value = serde_json::from_str(
        &dir.kfm(&[
            "eval",
            "compare",
            "-t",
            TEMPLATE,
            "--faces",
            "6",
            "--held-out",
            "3",
            "--methods",
            "psks,3dmm,bilinear",
            "--real",
            "real",
            "--json",
        ])
        .ok(),
    )
    .expect("JSON");
    for (a, b) in methods
        .iter()
        .zip(again["methods"].as_array().expect("methods"))
    {
        assert_eq!(a["groups"], b["groups"]);
    }
    dir.kfm(&["eval", "compare", "-t", TEMPLATE, "--held-out", "0"])
        .bad_input(&["--held-out"]);
    dir.kfm(&["eval", "compare", "-t", TEMPLATE, "--methods", "eos"])
        .bad_input(&["eos"]);
    dir.kfm(&["eval", "compare", "-t", TEMPLATE, "--real", "nowhere"])
        .bad_input(&["nowhere"]);
}
