//! `kfm distance A B`.

use crate::util::{Dir, face_points, json_points};

fn transformed(points: &[[f64; 2]], degrees: f64, scale: f64, shift: [f64; 2]) -> Vec<[f64; 2]> {
    let (s, c) = degrees.to_radians().sin_cos();
    points
        .iter()
        .map(|p| {
            [
                scale * (c * p[0] - s * p[1]) + shift[0],
                scale * (s * p[0] + c * p[1]) + shift[1],
            ]
        })
        .collect()
}

fn distance_json(out: &str) -> serde_json::Value {
    serde_json::from_str(out).unwrap_or_else(|e| panic!("not JSON ({e}): {out}"))
}

#[test]
fn rotated_scaled_shifted_copy_is_at_distance_zero_and_30_degrees() {
    let dir = Dir::new();
    let a = face_points(1);
    let b = transformed(&a, 30.0, 2.5, [-40.0, 17.0]);
    dir.write("a.json", json_points(&a));
    dir.write("b.json", json_points(&b));
    let v = distance_json(&dir.kfm(&["distance", "a.json", "b.json"]).ok());
    assert!(v["kendall_distance"].as_f64().unwrap().abs() < 1e-12, "{v}");
    assert!(
        (v["rotation_deg"].as_f64().unwrap() - 30.0).abs() < 1e-9,
        "{v}"
    );
    assert_eq!(v["points"], 68);
}

#[test]
fn different_faces_are_at_a_positive_distance_below_half_pi() {
    let dir = Dir::new();
    dir.write("a.json", json_points(&face_points(1)));
    let mut b = face_points(2);
    b[48][0] -= 15.0; // a wider mouth
    b[54][0] += 15.0;
    dir.write("b.pts", pts(&b));
    let v = distance_json(&dir.kfm(&["distance", "a.json", "b.pts"]).ok());
    let rho = v["kendall_distance"].as_f64().unwrap();
    assert!(rho > 1e-3 && rho <= std::f64::consts::FRAC_PI_2, "{v}");
}

#[test]
fn any_number_of_points_in_3d() {
    let dir = Dir::new();
    dir.write("a.json", "[[0,0,0],[1,0,0],[0,1,0],[0,0,1],[1,1,1]]");
    // The same tetrahedron-plus-one, rotated 90° about z, doubled and moved.
    dir.write("b.json", "[[5,5,5],[5,7,5],[3,5,5],[5,5,7],[3,7,7]]");
    let v = distance_json(&dir.kfm(&["distance", "a.json", "b.json"]).ok());
    assert!(v["kendall_distance"].as_f64().unwrap() < 1e-7, "{v}");
    assert_eq!(v["points"], 5);
    assert!(v["rotation_deg"].is_null());
}

fn pts(points: &[[f64; 2]]) -> String {
    let mut s = format!("version: 1\nn_points: {}\n{{\n", points.len());
    for p in points {
        s.push_str(&format!("{} {}\n", p[0] + 1.0, p[1] + 1.0));
    }
    s.push_str("}\n");
    s
}

/// Every bad input: exit 2, one stderr line naming the file, nothing on stdout.
#[test]
fn bad_inputs_exit_2_naming_the_file() {
    let dir = Dir::new();
    let good = dir.write("good.json", json_points(&face_points(3)));
    let _ = good;
    let many_points = json_points(&[[1.0, 2.0]; 2]);
    let nested = format!("{}1{}", "[".repeat(200), "]".repeat(200));
    let big = format!("[{}[1,2]]", "[1,2],".repeat(4_000_000));
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("two-points.json", many_points.into_bytes()),
        ("nan.json", b"[[1,2],[3,4],[NaN,5]]".to_vec()),
        ("huge.json", b"[[1,2],[3,4],[1e9,5]]".to_vec()),
        ("coincident.json", b"[[1,2],[1,2],[1,2]]".to_vec()),
        ("utf8.json", b"[[1,2],[3,4],[5,\xff]]".to_vec()),
        ("nested.json", nested.into_bytes()),
        ("strings.json", br#"[["a","b"],[3,4],[5,6]]"#.to_vec()),
        ("mixed.json", b"[[1,2],[3,4,5],[5,6]]".to_vec()),
        ("empty.json", Vec::new()),
        ("big.json", big.into_bytes()),
    ];
    for (name, bytes) in cases {
        dir.write(name, bytes);
        dir.kfm(&["distance", name, "good.json"]).bad_input(&[name]);
        dir.kfm(&["distance", "good.json", name]).bad_input(&[name]);
    }
    dir.kfm(&["distance", "missing.json", "good.json"])
        .bad_input(&["missing.json"]);
    dir.kfm(&["distance", ".", "good.json"]).bad_input(&["."]);
}

#[test]
fn mismatched_configurations_exit_2_naming_both() {
    let dir = Dir::new();
    dir.write("a.json", json_points(&face_points(1)));
    dir.write("five.json", "[[0,0],[1,0],[0,1],[1,1],[2,3]]");
    dir.write("three-d.json", "[[0,0,0],[1,0,0],[0,1,0],[0,0,1],[1,1,1]]");
    dir.kfm(&["distance", "a.json", "five.json"])
        .bad_input(&["a.json", "five.json", "68", "5"]);
    dir.kfm(&["distance", "five.json", "three-d.json"])
        .bad_input(&["five.json", "three-d.json", "2D", "3D"]);
}

/// `kfm distance` agrees with geomstats 2.8.0 to 1e-9 on every committed
/// reference pair (random, rotated, perturbed, mirrored and real faces; see
/// tools/geomstats_reference.py). Near 0, geomstats' arccos form loses digits,
/// so the chord form of its alignment is the reference there.
#[test]
fn agrees_with_geomstats_on_the_reference_pairs() {
    let path =
        crate::util::repo_root().join("crates/kendall-core/tests/data/geomstats_reference.json");
    let reference: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("reference file"))
            .expect("JSON");
    let cases = reference["cases"].as_array().expect("cases");
    assert!(cases.len() >= 20);
    let dir = Dir::new();
    for case in cases {
        let name = case["name"].as_str().expect("name");
        dir.write("a.json", case["a"].to_string());
        dir.write("b.json", case["b"].to_string());
        let v = distance_json(&dir.kfm(&["distance", "a.json", "b.json"]).ok());
        let rho = v["kendall_distance"].as_f64().expect("distance");
        let want = case["distance_chord"].as_f64().expect("chord distance");
        assert!(
            (rho - want).abs() <= 1e-9,
            "{name}: kfm {rho}, geomstats {want}"
        );
        if let Some(deg) = case["rotation_deg"].as_f64() {
            let got = v["rotation_deg"].as_f64().expect("2D rotation");
            let diff = (got - deg + 180.0).rem_euclid(360.0) - 180.0;
            assert!(
                diff.abs() <= 1e-7 || rho > 1.5,
                "{name}: kfm {got}°, geomstats {deg}°"
            );
        }
    }
}
