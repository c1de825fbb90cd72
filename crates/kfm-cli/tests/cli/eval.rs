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
