//! `kfm classify`.

use crate::util::{Dir, face_points, json_points};

const T: &str = "synthetic:12x20x400:3";

fn lines(out: &str) -> Vec<serde_json::Value> {
    out.lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}")))
        .collect()
}

#[test]
fn builtin_group_gives_one_json_line_per_face_with_every_label() {
    let dir = Dir::new();
    dir.write("faces/a.json", json_points(&face_points(1)));
    dir.write("faces/b.json", json_points(&face_points(2)));
    let v = lines(
        &dir.kfm(&["classify", "-l", "faces", "--json", "-t", T])
            .ok(),
    );
    assert_eq!(v.len(), 2);
    for line in &v {
        let d = line["distances"].as_object().unwrap();
        let labels: Vec<_> = d.keys().cloned().collect();
        assert_eq!(labels.len(), 4, "{line}");
        for l in ["neutral", "happy", "negative", "exaggerated"] {
            assert!(d.contains_key(l), "{line}");
        }
        // One default method, `kfm fit`'s (docs/classify.md measures it).
        assert_eq!(line["method"], "psks-prior", "{line}");
        let label = line["label"].as_str().unwrap();
        let best = d
            .iter()
            .min_by(|a, b| a.1.as_f64().unwrap().total_cmp(&b.1.as_f64().unwrap()))
            .unwrap();
        assert_eq!(best.0, label, "{line}");
    }
}

#[test]
fn a_reference_face_is_at_distance_zero_of_its_own_label() {
    let dir = Dir::new();
    // Two different expressions: face 5 with its mouth open (the lower
    // lip and the inner lower lip 12 px down).
    let mut open = face_points(5);
    for j in [56, 57, 58, 65, 66, 67] {
        open[j][1] += 12.0;
    }
    dir.write("refs/one/a.json", json_points(&face_points(1)));
    dir.write("refs/two/b.json", json_points(&open));
    dir.write("x.json", json_points(&open));
    let v = lines(
        &dir.kfm(&[
            "classify",
            "-l",
            "x.json",
            "--reference",
            "refs",
            "--json",
            "-t",
            T,
        ])
        .ok(),
    );
    assert_eq!(v[0]["label"], "two", "{}", v[0]);
    assert!(
        v[0]["distances"]["two"].as_f64().unwrap() < 1e-9,
        "{}",
        v[0]
    );
    let text = dir
        .kfm(&["classify", "-l", "x.json", "--reference", "refs", "-t", T])
        .ok();
    assert!(text.starts_with("x.json#0: two (one "), "{text}");
}

#[test]
fn a_reference_folder_without_labels_is_bad_input() {
    let dir = Dir::new();
    dir.write("refs/readme.txt", "no labels here");
    dir.write("x.json", json_points(&face_points(1)));
    dir.kfm(&["classify", "-l", "x.json", "--reference", "refs", "-t", T])
        .bad_input(&["refs", "no label folders"]);
}

#[test]
fn the_papers_kendall_metric_gives_radians_and_an_unknown_metric_is_bad_input() {
    let dir = Dir::new();
    dir.write("x.json", json_points(&face_points(3)));
    let pooled = lines(
        &dir.kfm(&["classify", "-l", "x.json", "--json", "-t", T])
            .ok(),
    );
    let kendall = lines(
        &dir.kfm(&[
            "classify", "-l", "x.json", "--json", "--metric", "kendall", "-t", T,
        ])
        .ok(),
    );
    // ρ to a Fréchet mean lies in [0, π/2]; the pooled distances are other
    // numbers for the same fit.
    let d = kendall[0]["distances"].as_object().unwrap();
    assert_eq!(d.len(), 4, "{}", kendall[0]);
    for v in d.values() {
        let v = v.as_f64().unwrap();
        assert!(
            (0.0..=std::f64::consts::FRAC_PI_2).contains(&v),
            "{}",
            kendall[0]
        );
    }
    assert_ne!(pooled[0]["distances"], kendall[0]["distances"]);
    dir.kfm(&["classify", "-l", "x.json", "--metric", "nearest", "-t", T])
        .bad_input(&["--metric nearest", "pooled", "kendall"]);
}
