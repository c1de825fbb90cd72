//! `kfm eval synthetic`.

use crate::util::Dir;
use serde_json::Value;

#[test]
fn eval_reports_every_search_and_dlm_with_accurate_poses() {
    let dir = Dir::new();
    let args = [
        "eval",
        "synthetic",
        "--identities",
        "30",
        "--held-out",
        "4",
        "--vertices",
        "600",
        "--faces",
        "24",
    ];
    let mut json_args = args.to_vec();
    json_args.push("--json");
    let v: Value = serde_json::from_str(&dir.kfm(&json_args).ok()).expect("JSON");
    let rows = v["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 4, "2 searches × 2 DLM variants");
    for row in rows {
        assert_eq!(row["faces"], 24);
        assert_eq!(row["failures"], 0, "{row}");
        let pose = row["pose_error_median_deg"].as_f64().expect("pose error");
        assert!(pose < 5.0, "median pose error {pose}° in {row}");
        assert!(row["nme_median"].as_f64().expect("nme") < 0.05, "{row}");
    }
    let table = dir.kfm(&args).ok();
    for word in ["factored", "paper", "kendall", "pose med", "expr@1"] {
        assert!(table.contains(word), "table lacks {word}: {table}");
    }
}

#[test]
fn eval_rejects_empty_and_absurd_settings() {
    let dir = Dir::new();
    dir.kfm(&["eval", "synthetic", "--faces", "0"])
        .bad_input(&["--faces"]);
    dir.kfm(&["eval", "synthetic", "--held-out", "0"])
        .bad_input(&["--held-out"]);
    dir.kfm(&["eval", "synthetic", "--noise", "3"])
        .bad_input(&["--noise"]);
}

#[test]
fn eval_holdout_scores_each_method_on_both_jaw_variants() {
    if !crate::util::default_template_available() {
        return;
    }
    let dir = Dir::new();
    let cache = crate::util::shared_cache();
    let args = [
        "eval",
        "holdout",
        "--faces",
        "6",
        "--calibration",
        "3",
        "--methods",
        "psks,psks-prior",
        "--json",
    ];
    let v: Value = serde_json::from_str(&dir.kfm_with_cache(&args, &cache).ok()).expect("JSON");
    let rows = v["rows"].as_array().expect("rows");
    for method in ["psks", "psks-prior"] {
        for jaw in ["Fixed", "Outline"] {
            let all = rows
                .iter()
                .find(|r| r["method"] == method && r["jaw"] == jaw && r["yaw"] == "all")
                .unwrap_or_else(|| panic!("no {method}/{jaw} row in {v}"));
            assert_eq!(all["faces"], 6, "{all}");
            let pose = all["pose_deg"]["median"].as_f64().expect("pose");
            assert!(pose.is_finite() && pose < 20.0, "{all}");
            let nme = all["nme"]["median"].as_f64().expect("nme");
            assert!(nme > 0.0 && nme < 0.1, "{all}");
        }
    }
    assert_eq!(v["offsets"].as_array().map(Vec::len), Some(2), "{v}");
    let table = dir.kfm_with_cache(&args[..args.len() - 1], &cache).ok();
    assert!(table.contains("| psks-prior | outline |"), "{table}");
    dir.kfm(&["eval", "holdout", "--faces", "0"])
        .bad_input(&["--faces"]);
    dir.kfm(&["eval", "holdout", "--methods", "nope"])
        .bad_input(&["--methods", "nope"]);
}
