//! `kfm eval crossmodel` on a set in the shared layout, made here from the
//! synthetic template's own faces (so the method fits the exact model and
//! the scores are known to be small).

use crate::util::Dir;
use kfm::template::synthetic::{SyntheticSpec, generate};
use serde_json::{Value, json};

const T: &str = "synthetic:12x20x400:3";

/// Face (identity `i`, expression `e`) of the template `T` under
/// `R = diag(1, −1, −1) · Ry(yaw) · Rx(pitch)`, orthographic, in the set's
/// JSON form.
fn face(
    db: &kfm::template::TemplateDb,
    id: &str,
    i: usize,
    e: usize,
    yaw: f64,
    pitch: f64,
    label: Option<&str>,
) -> Value {
    let (sy, cy) = yaw.to_radians().sin_cos();
    let (sp, cp) = pitch.to_radians().sin_cos();
    let ry = [[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]];
    let rx = [[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]];
    let mul = |a: [[f64; 3]; 3], b: [[f64; 3]; 3]| {
        std::array::from_fn::<[f64; 3], 3, _>(|r| {
            std::array::from_fn(|c| (0..3).map(|k| a[r][k] * b[k][c]).sum())
        })
    };
    let f = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]];
    let r = mul(f, mul(ry, rx));
    let x3d: Vec<[f64; 3]> = db
        .landmarks(i, e)
        .iter()
        .map(|p| {
            let m = p.map(|v| 1000.0 * v);
            std::array::from_fn(|k| {
                (0..3).map(|c| r[k][c] * m[c]).sum::<f64>() + [0.0, 0.0, 800.0][k]
            })
        })
        .collect();
    let s = 2.0;
    let clean: Vec<[f64; 2]> = x3d
        .iter()
        .map(|p| [640.0 + s * p[0], 480.0 + s * p[1]])
        .collect();
    let mut v = json!({
        "id": id, "landmarks": clean, "clean_landmarks": clean, "X3d_mm": x3d, "R": r,
        "ypr_deg": [yaw, pitch, 0.0], "proj": {"kind": "ortho", "s_px_per_mm": s, "c": [640.0, 480.0]},
    });
    if let Some(l) = label {
        v["label"] = json!(l);
    }
    v
}

fn write_set(dir: &Dir) {
    // The template as `-t` loads it: in the canonical head frame.
    let (db, _) = generate(&SyntheticSpec::new(12, 20, 3).with_vertices(400))
        .into_canonical_frame()
        .expect("canonical frame");
    let fixed50: Vec<usize> = std::iter::once(8)
        .chain((17..68).filter(|j| *j != 60 && *j != 64))
        .collect();
    let meta = json!({"image": {"width": 1280, "height": 960}, "fixed50": fixed50});
    let file = |faces: Vec<Value>| json!({"meta": meta, "faces": faces}).to_string();
    dir.write(
        "set/calib.json",
        file(
            (0..6)
                .map(|i| face(&db, &format!("c{i}"), i, 0, 0.0, 0.0, None))
                .collect(),
        ),
    );
    let tests: Vec<Value> = (0..8)
        .map(|k| {
            face(
                &db,
                &format!("t{k}"),
                k % 12,
                (k * 3) % 20,
                [-50.0, -40.0, -20.0, -10.0, 10.0, 20.0, 40.0, 50.0][k],
                5.0,
                None,
            )
        })
        .collect();
    dir.write("set/test_fixed.json", file(tests.clone()));
    dir.write("set/test_silhouette.json", file(tests));
    // Labelled: template expressions of the built-in groups (neutral 0,
    // smile 2, brow lower 3, mouth stretch 1), 6 each, frontal-ish.
    let labelled: Vec<Value> = (0..24)
        .map(|k| {
            let (label, e) = [
                ("neutral", 0),
                ("happy", 2),
                ("negative", 3),
                ("exaggerated", 1),
            ][k % 4];
            face(
                &db,
                &format!("e{k}"),
                k % 12,
                e,
                10.0 - k as f64,
                0.0,
                Some(label),
            )
        })
        .collect();
    dir.write("set/expr_labelled.json", file(labelled));
}

#[test]
fn a_set_of_the_templates_own_faces_scores_near_zero_with_every_table() {
    let dir = Dir::new();
    write_set(&dir);
    let args = [
        "eval",
        "crossmodel",
        "--data",
        "set",
        "-t",
        T,
        "--reference-faces",
        "2",
    ];
    let v: Value =
        serde_json::from_str(&dir.kfm(&[&args[..], &["--json"]].concat()).ok()).expect("JSON");
    let g = &v["geometry"];
    assert_eq!(g["calibration_faces"], 6, "{g}");
    let cells = g["cells"].as_array().expect("cells");
    assert_eq!(cells.len(), 4);
    for c in cells {
        assert_eq!(c["faces"], 4, "{c}");
        for key in ["pose_deg", "kabsch_deg", "gap_deg"] {
            let x = c[key].as_f64().expect(key);
            assert!(x < 2.0, "{key} {x} in {c}");
        }
        assert!(c["error_3d"].as_f64().expect("3D") < 0.05, "{c}");
        assert!(c["nme"].as_f64().expect("NME") < 0.02, "{c}");
    }
    assert_eq!(g["scores"].as_array().expect("scores").len(), 16);
    let cls = v["classification"].as_array().expect("classification");
    assert_eq!(cls.len(), 2);
    assert_eq!(cls[0]["references"], "built-in");
    // Every labelled face is at |yaw| ≤ 30°: all 24 classified with the
    // built-in group, 24 − 4 × 2 with the set's own.
    assert_eq!(cls[0]["faces"], 24, "{}", cls[0]);
    assert_eq!(cls[1]["faces"], 16, "{}", cls[1]);
    let own = cls[1]["mean_per_class_accuracy"]
        .as_f64()
        .expect("accuracy");
    assert!(own > 0.7, "own references: {}", cls[1]);

    let table = dir.kfm(&args).ok();
    for word in [
        "calibration spread",
        "| fixed |",
        "| silhouette |",
        "Kabsch",
        "mean per-class accuracy",
        "\\|yaw\\|",
    ] {
        assert!(table.contains(word), "table lacks {word}: {table}");
    }
}

#[test]
fn a_missing_or_malformed_set_names_the_file() {
    let dir = Dir::new();
    dir.kfm(&["eval", "crossmodel", "--data", "nowhere", "-t", T])
        .bad_input(&["nowhere", "calib.json"]);
    write_set(&dir);
    dir.write("set/test_fixed.json", "{\"meta\": {}, \"faces\": []}");
    dir.kfm(&["eval", "crossmodel", "--data", "set", "-t", T])
        .bad_input(&["test_fixed.json"]);
}

#[test]
fn a_set_file_with_a_key_twice_or_that_is_a_fifo_is_refused_naming_it() {
    let dir = Dir::new();
    write_set(&dir);
    let calib = std::fs::read_to_string(dir.join("set/calib.json")).expect("calib.json");
    // A second `meta` at the end: serde_json would silently keep it.
    let dup = format!(
        "{}, \"meta\": {{\"image\": {{\"width\": 1, \"height\": 1}}}}}}",
        calib.trim_end().strip_suffix('}').expect("an object")
    );
    dir.write("set/calib.json", dup);
    dir.kfm(&["eval", "crossmodel", "--data", "set", "-t", T])
        .bad_input(&["calib.json", "duplicate key `meta`"]);
    std::fs::remove_file(dir.join("set/calib.json")).expect("remove");
    assert!(
        std::process::Command::new("mkfifo")
            .arg(dir.join("set/calib.json"))
            .status()
            .expect("mkfifo")
            .success()
    );
    // Opening a FIFO for reading blocks until a writer comes: the type is
    // checked first, so this returns at once.
    dir.kfm(&["eval", "crossmodel", "--data", "set", "-t", T])
        .bad_input(&["calib.json", "not a regular file"]);
}
