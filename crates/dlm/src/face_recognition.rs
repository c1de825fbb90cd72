//! face_recognition's `face_landmarks()` output: a dict of named parts.
//!
//! The Python package `face_recognition` (dlib's 68-point predictor) returns,
//! per face, `{"chin": [(x, y) × 17], "left_eyebrow": [× 5], "right_eyebrow":
//! [× 5], "nose_bridge": [× 4], "nose_tip": [× 5], "left_eye": [× 6],
//! "right_eye": [× 6], "top_lip": [× 12], "bottom_lip": [× 12]}` —
//! `json.dump(face_recognition.face_landmarks(image), f)` writes a list of
//! them. The parts are slices of the iBUG 68 points, the lips with their
//! inner points repeated:
//!
//! ```text
//! top_lip    = 48 49 50 51 52 53 54 64 63 62 61 60
//! bottom_lip = 54 55 56 57 58 59 48 60 67 66 65 64
//! ```
//!
//! so the 68 points are read back exactly; the points the two lips share
//! must agree (they do in face_recognition's output). The 5-point model
//! (`model="small"`: nose tip and eye corners only) has no 68 points and is
//! refused with that reason.

use crate::InputError;
use serde_json::{Map, Value};
use std::path::Path;

/// The parts of a face, with the iBUG index of each of their points, in
/// face_recognition's order.
const PARTS: [(&str, &[usize]); 9] = [
    (
        "chin",
        &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16],
    ),
    ("left_eyebrow", &[17, 18, 19, 20, 21]),
    ("right_eyebrow", &[22, 23, 24, 25, 26]),
    ("nose_bridge", &[27, 28, 29, 30]),
    ("nose_tip", &[31, 32, 33, 34, 35]),
    ("left_eye", &[36, 37, 38, 39, 40, 41]),
    ("right_eye", &[42, 43, 44, 45, 46, 47]),
    ("top_lip", &[48, 49, 50, 51, 52, 53, 54, 64, 63, 62, 61, 60]),
    (
        "bottom_lip",
        &[54, 55, 56, 57, 58, 59, 48, 60, 67, 66, 65, 64],
    ),
];

/// How far (px) two copies of one lip point may differ.
const SHARED_TOLERANCE: f64 = 1e-6;

/// Whether `map` is a face of named parts (it has face_recognition's
/// `chin`, or the 5-point model's `nose_tip` and eyes, and no `x`).
pub(crate) fn is_parts(map: &Map<String, Value>) -> bool {
    !map.contains_key("x")
        && (map.contains_key("chin")
            || (map.contains_key("nose_tip") && map.contains_key("left_eye")))
}

/// The 68 points of a face of named parts.
///
/// # Errors
/// [`InputError::UnexpectedJson`] naming the part: a missing part, a part with
/// the wrong number of points, a point that is not two or three numbers,
/// lips whose shared points disagree, or the 5-point model.
pub(crate) fn points(map: &Map<String, Value>, origin: &Path) -> Result<Vec<[f64; 2]>, InputError> {
    let bad = |problem: String| InputError::UnexpectedJson {
        path: origin.to_path_buf(),
        problem,
    };
    if !map.contains_key("chin") {
        return Err(bad(
            "face_recognition's 5-point model (model=\"small\") gives no 68 landmarks: \
             call face_landmarks(image, model=\"large\")"
                .to_owned(),
        ));
    }
    let mut out: [Option<[f64; 2]>; 68] = [None; 68];
    for (part, indices) in PARTS {
        let Some(Value::Array(items)) = map.get(part) else {
            return Err(bad(format!(
                "face_recognition part \"{part}\" is missing or not a list of points"
            )));
        };
        if items.len() != indices.len() {
            return Err(bad(format!(
                "face_recognition part \"{part}\" has {} points, expected {}",
                items.len(),
                indices.len()
            )));
        }
        for (k, (item, &i)) in items.iter().zip(indices).enumerate() {
            let xy = pair(item).ok_or_else(|| {
                bad(format!(
                    "face_recognition part \"{part}\" point {k} is not an [x, y] pair of finite numbers"
                ))
            })?;
            match out[i] {
                Some(seen)
                    if (seen[0] - xy[0]).abs() > SHARED_TOLERANCE
                        || (seen[1] - xy[1]).abs() > SHARED_TOLERANCE =>
                {
                    return Err(bad(format!(
                        "face_recognition part \"{part}\" point {k} is landmark {i}, which another part puts elsewhere"
                    )));
                }
                _ => out[i] = Some(xy),
            }
        }
    }
    // Every index is in PARTS, so every point is set.
    Ok(out.iter().map(|p| p.unwrap_or([f64::NAN; 2])).collect())
}

/// `[x, y]` (or `[x, y, z]`, z dropped) of finite numbers.
fn pair(item: &Value) -> Option<[f64; 2]> {
    let Value::Array(c) = item else { return None };
    if !(2..=3).contains(&c.len()) {
        return None;
    }
    let (x, y) = (c[0].as_f64()?, c[1].as_f64()?);
    (x.is_finite() && y.is_finite()).then_some([x, y])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_parts_cover_every_landmark_once_apart_from_the_shared_lip_points() {
        let mut count = [0usize; 68];
        for (_, indices) in PARTS {
            for &i in indices {
                count[i] += 1;
            }
        }
        for (i, c) in count.iter().enumerate() {
            let shared = [48, 54, 60, 64].contains(&i);
            assert_eq!(*c, if shared { 2 } else { 1 }, "landmark {i}");
        }
    }
}
