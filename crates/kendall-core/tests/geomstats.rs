//! Agreement with geomstats 2.8.0 (tests/data/geomstats_reference.json, made by
//! tools/geomstats_reference.py) on random and real-face pairs, to 1e-9.
#![allow(clippy::unwrap_used)] // tests may unwrap

use kendall_core::{
    Point, PreShape, Rotation, align, distance, geodesic, log, optimal_rotation, planar,
};
use serde_json::Value;

const TOLERANCE: f64 = 1e-9;
/// Below this geomstats' arccos form has lost too many digits to be a reference
/// (it is off by ~3e-10 at 1e-6 and by ~1.5e-8 at 0); its chord form is compared instead.
const ARCCOS_RELIABLE: f64 = 1e-4;

fn reference() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/geomstats_reference.json"
    );
    let text = std::fs::read_to_string(path).expect("reference file is committed");
    serde_json::from_str(&text).expect("reference file is JSON")
}

fn points<const M: usize>(v: &Value) -> Vec<Point<M>> {
    v.as_array()
        .expect("point list")
        .iter()
        .map(|p| Point::<M>::from_fn(|i, _| p[i].as_f64().expect("coordinate")))
        .collect()
}

fn matrix<const M: usize>(v: &Value) -> Rotation<M> {
    Rotation::<M>::from_fn(|i, j| v[i][j].as_f64().expect("matrix entry"))
}

fn check<const M: usize>(case: &Value) -> (usize, usize) {
    let mut checked_geodesics = 0;
    let name = case["name"].as_str().expect("name");
    let (a, b) = (
        PreShape::<M>::new(&points(&case["a"])),
        PreShape::<M>::new(&points(&case["b"])),
    );
    let rho = distance(&a, &b);
    let chord = case["distance_chord"].as_f64().expect("distance_chord");
    let arccos = case["distance"].as_f64().expect("distance");
    assert!(
        (rho - chord).abs() <= TOLERANCE,
        "{name}: {rho} vs geomstats chord {chord}"
    );
    if arccos >= ARCCOS_RELIABLE {
        assert!(
            (rho - arccos).abs() <= TOLERANCE,
            "{name}: {rho} vs geomstats {arccos}"
        );
    } else {
        // Near 0 the chord form is the more accurate one: never worse than arccos's error floor.
        assert!(
            (rho - arccos).abs() <= 5e-8,
            "{name}: {rho} vs geomstats {arccos}"
        );
    }
    assert_eq!(align(&a, &b).distance, rho);
    let r = optimal_rotation(&a, &b);
    let q = matrix::<M>(&case["rotation"]);
    assert!(
        (r - q).amax() <= TOLERANCE,
        "{name}: rotation\n{r}\nvs geomstats\n{q}"
    );
    if let Some(t) = case["geodesic_t"].as_f64() {
        // Geodesic point and log: both horizontal and in pre(a)'s frame, so they agree point by point.
        let g = geodesic(&a, &b, t);
        let expected = points::<M>(&case["geodesic_point"]);
        let diff = g
            .points()
            .iter()
            .zip(&expected)
            .map(|(p, q)| (p - q).amax())
            .fold(0.0, f64::max);
        assert!(
            diff <= TOLERANCE,
            "{name}: geodesic point differs by {diff}"
        );
        let v = log(&a, &b);
        let expected = points::<M>(&case["log"]);
        let diff = v
            .vectors()
            .iter()
            .zip(&expected)
            .map(|(p, q)| (p - q).amax())
            .fold(0.0, f64::max);
        assert!(diff <= TOLERANCE, "{name}: log differs by {diff}");
        checked_geodesics += 1;
    }
    if M == 2 {
        let a2 = PreShape::<2>::new(&points(&case["a"]));
        let b2 = PreShape::<2>::new(&points(&case["b"]));
        let theta = planar::rotation_angle(&a2, &b2).to_degrees();
        let expected = case["rotation_deg"].as_f64().expect("rotation_deg");
        assert!(
            (theta - expected).abs() <= TOLERANCE,
            "{name}: {theta}° vs geomstats {expected}°"
        );
    }
    (1, checked_geodesics)
}

#[test]
fn agrees_with_geomstats() {
    let doc = reference();
    assert_eq!(doc["geomstats_version"], "2.8.0");
    let cases = doc["cases"].as_array().expect("cases");
    let (mut checked, mut geodesics) = (0, 0);
    for case in cases {
        let (c, g) = match case["dim"].as_u64() {
            Some(2) => check::<2>(case),
            Some(3) => check::<3>(case),
            d => panic!("unexpected dim {d:?}"),
        };
        checked += c;
        geodesics += g;
    }
    assert_eq!(checked, cases.len());
    assert!(
        checked >= 20 && geodesics >= 10,
        "{checked} cases, {geodesics} geodesics"
    );
}

#[test]
fn reference_table_of_design_md() {
    // The reference pair: a 68×2 set vs a copy rotated 30°, scaled and shifted → 0 and 30°; identical → 0 and 0°.
    let doc = reference();
    let find = |name: &str| {
        doc["cases"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == name)
            .unwrap()
            .clone()
    };
    for (name, deg) in [("rotated-30deg-2d", 30.0), ("identical-2d", 0.0)] {
        let case = find(name);
        let (a, b) = (
            PreShape::<2>::new(&points(&case["a"])),
            PreShape::<2>::new(&points(&case["b"])),
        );
        assert!(distance(&a, &b) < 1e-14, "{name}: {}", distance(&a, &b));
        assert!((planar::rotation_angle(&a, &b).to_degrees() - deg).abs() < 1e-9);
        assert!((case["rotation_deg"].as_f64().unwrap() - deg).abs() < 1e-9);
    }
}
