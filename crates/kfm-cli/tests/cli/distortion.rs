//! `kfm eval distortion` (the paper's Fig. 7).

use crate::util::{Dir, Run};
use serde_json::Value;

/// The PNG signature and the IHDR size of a PNG file.
fn png_size(bytes: &[u8]) -> Option<(u32, u32)> {
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (bytes.len() > 24 && bytes.starts_with(b"\x89PNG\r\n\x1a\n") && &bytes[12..16] == b"IHDR")
        .then(|| (be(&bytes[16..20]), be(&bytes[20..24])))
}

fn mean(cell: &Value, what: &str) -> f64 {
    cell[what]["mean"]
        .as_f64()
        .unwrap_or_else(|| panic!("no {what} mean in {cell}"))
}

#[test]
fn eval_distortion_writes_every_figure_and_errors_grow_with_displacement() {
    if !crate::util::default_template_available() {
        return;
    }
    let dir = Dir::new();
    let cache = crate::util::shared_cache();
    let args = [
        "eval",
        "distortion",
        "--faces",
        "5",
        "--calibration",
        "3",
        "--methods",
        "psks,3dmm",
        "--counts",
        "8,16",
        "--sizes",
        "2,5",
        "--json",
    ];
    let mut with_dir = args.to_vec();
    with_dir.extend(["--out-dir", "fig7"]);
    let run: Run = dir.kfm_with_cache(&with_dir, &cache);
    let v: Value = serde_json::from_str(&run.ok()).expect("JSON");
    // The figures: one per panel, PNG and SVG.
    let stems = [
        "fig7a_energy",
        "fig7b_pose_vs_count",
        "fig7b_pose_vs_size",
        "fig7b_3d_vs_count",
        "fig7b_3d_vs_size",
        "fig7b_nme_vs_count",
        "fig7b_nme_vs_size",
    ];
    for stem in stems {
        let png = std::fs::read(dir.join(&format!("fig7/{stem}.png"))).expect("the PNG");
        assert_eq!(
            png_size(&png),
            Some((900, 600)),
            "{stem}.png is not a 900×600 PNG"
        );
        let svg = std::fs::read_to_string(dir.join(&format!("fig7/{stem}.svg"))).expect("the SVG");
        assert!(
            svg.trim_start().starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{stem}.svg is not an SVG document"
        );
        for label in ["psks", "3dmm"] {
            assert!(
                svg.contains(label),
                "{stem}.svg has no legend entry {label}"
            );
        }
    }
    let saved: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("fig7/distortion.json")).expect("distortion.json"),
    )
    .expect("JSON");
    assert_eq!(saved, v, "the saved summary is the printed one");
    assert!(
        std::fs::read_to_string(dir.join("fig7/distortion.md"))
            .expect("distortion.md")
            .contains("| 3dmm | 16 | 5 |")
    );
    // The summary: 1 + 2 counts × 2 sizes settings per method, the energy
    // curves normalised to their start, the errors growing with displacement.
    assert_eq!(v["config"]["counts"], serde_json::json!([8, 16]), "{v}");
    let methods = v["methods"].as_array().expect("methods");
    assert_eq!(methods.len(), 2);
    for m in methods {
        let cells = m["cells"].as_array().expect("cells");
        assert_eq!(cells.len(), 5, "{m}");
        let at = |count: u64, size: f64| {
            cells
                .iter()
                .find(|c| c["count"] == count && c["size_mm"].as_f64() == Some(size))
                .unwrap_or_else(|| panic!("no cell {count} × {size} mm in {m}"))
        };
        let (clean, worst) = (at(0, 0.0), at(16, 5.0));
        assert_eq!(clean["faces"], 5);
        for what in ["nme", "landmark_3d"] {
            assert!(
                mean(worst, what) > mean(clean, what),
                "{}: {what} does not grow with 16 landmarks displaced by 5 mm: {} → {}",
                m["method"],
                mean(clean, what),
                mean(worst, what)
            );
        }
        assert!(mean(at(16, 5.0), "nme") > mean(at(16, 2.0), "nme"), "{m}");
        for curve in m["energy"].as_array().expect("energy") {
            let e = curve["normalised"].as_array().expect("normalised");
            assert!(
                e.len() >= 2,
                "{} traced no iterations: {curve}",
                m["method"]
            );
            assert_eq!(e[0].as_f64(), Some(1.0), "{curve}");
            let last = e.last().and_then(Value::as_f64).expect("last");
            assert!(last > 0.0 && last < 1.0, "the energy falls: {curve}");
        }
    }
    // Seeded: a rerun gives the same numbers, bit for bit.
    let again: Value = serde_json::from_str(&dir.kfm_with_cache(&args, &cache).ok()).expect("JSON");
    assert_eq!(again, v);
    // Bad settings are refused before any fit.
    dir.kfm(&["eval", "distortion", "--counts", "0"])
        .bad_input(&["--counts"]);
    dir.kfm(&["eval", "distortion", "--sizes", "2,x"])
        .bad_input(&["--sizes", "x"]);
    dir.write("taken", "a file");
    dir.kfm(&["eval", "distortion", "--out-dir", "taken"])
        .bad_input(&["taken"]);
}
