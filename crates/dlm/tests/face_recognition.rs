//! face_recognition's `face_landmarks()` output: named parts, read back as
//! the 68 iBUG points they are slices of.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use dlm::{ReadOptions, parse_faces};
use serde_json::{Value, json};
use std::path::Path;

/// The astronaut's 68 dlib points (examples/astronaut.json).
fn astronaut() -> Vec<[f64; 2]> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/astronaut.json");
    let v: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    v["landmarks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
        .collect()
}

/// The dict face_recognition makes of dlib's 68 points (its `api.py`).
fn parts(p: &[[f64; 2]]) -> Value {
    let pick = |ix: &[usize]| -> Value { ix.iter().map(|&i| json!(p[i])).collect() };
    let range = |a: usize, b: usize| (a..b).collect::<Vec<_>>();
    json!({
        "chin": pick(&range(0, 17)),
        "left_eyebrow": pick(&range(17, 22)),
        "right_eyebrow": pick(&range(22, 27)),
        "nose_bridge": pick(&range(27, 31)),
        "nose_tip": pick(&range(31, 36)),
        "left_eye": pick(&range(36, 42)),
        "right_eye": pick(&range(42, 48)),
        "top_lip": pick(&[48, 49, 50, 51, 52, 53, 54, 64, 63, 62, 61, 60]),
        "bottom_lip": pick(&[54, 55, 56, 57, 58, 59, 48, 60, 67, 66, 65, 64]),
    })
}

fn read(doc: &Value) -> Result<dlm::Faces, dlm::InputError> {
    parse_faces(
        doc.to_string().as_bytes(),
        Path::new("fr.json"),
        &ReadOptions::default(),
    )
}

#[test]
fn one_face_and_a_list_of_faces_read_back_the_68_points() {
    let p = astronaut();
    let faces = read(&parts(&p)).unwrap();
    assert_eq!(faces.faces.len(), 1);
    assert_eq!(faces.faces[0].landmarks.to_arrays().to_vec(), p);
    // `json.dump(face_recognition.face_landmarks(image))`: one dict per face.
    let shifted: Vec<[f64; 2]> = p.iter().map(|[x, y]| [x + 100.0, *y]).collect();
    let faces = read(&json!([parts(&p), parts(&shifted)])).unwrap();
    assert_eq!(faces.faces.len(), 2);
    assert_eq!(faces.faces[1].landmarks.to_arrays().to_vec(), shifted);
}

#[test]
fn the_small_model_missing_parts_and_disagreeing_lips_are_refused_by_name() {
    let p = astronaut();
    // model="small": nose tip and the eye corners only.
    let small = json!({
        "nose_tip": [p[33]],
        "left_eye": [p[36], p[39]],
        "right_eye": [p[42], p[45]],
    });
    let e = read(&small).unwrap_err().to_string();
    assert!(
        e.contains("fr.json") && e.contains("model=\"large\""),
        "{e}"
    );
    let mut missing = parts(&p);
    missing.as_object_mut().unwrap().remove("bottom_lip");
    let e = read(&missing).unwrap_err().to_string();
    assert!(e.contains("\"bottom_lip\""), "{e}");
    let mut short = parts(&p);
    short["chin"].as_array_mut().unwrap().pop();
    let e = read(&short).unwrap_err().to_string();
    assert!(e.contains("\"chin\" has 16 points, expected 17"), "{e}");
    // The lips share 48, 54, 60 and 64: two places for one point are refused.
    let mut torn = parts(&p);
    torn["bottom_lip"][0] = json!([0.0, 0.0]);
    let e = read(&torn).unwrap_err().to_string();
    assert!(e.contains("landmark 54"), "{e}");
    let mut word = parts(&p);
    word["nose_tip"][2] = json!("x");
    let e = read(&word).unwrap_err().to_string();
    assert!(e.contains("\"nose_tip\" point 2"), "{e}");
}
