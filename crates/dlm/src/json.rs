//! The JSON landmark formats.
//!
//! Accepted documents (k points; for [`Landmarks`](crate::Landmarks) k = 68,
//! or a MediaPipe mesh of 468/478, see [`crate::mediapipe`]):
//! - an array of k `[x, y]` pairs, or of k `[x, y, z]` triples;
//! - an array of k point objects `{"x": …, "y": …}` or `{"x": …, "y": …, "z": …}`
//!   (other keys, such as MediaPipe's `visibility` and `presence`, are ignored);
//! - a flat array of 2k numbers `x0, y0, x1, y1, …` (always planar);
//! - a list of faces, each one of the point arrays above (or an object with
//!   a landmark key, below): face_alignment's `get_landmarks` output (one
//!   68×2 or 68×3 array per face) as `json.dump([p.tolist() for p in preds])`,
//!   or MediaPipe's per-face landmark lists;
//! - face_recognition's `face_landmarks()` output: an object of named parts
//!   (`"chin"`, `"left_eyebrow"`, …, `"top_lip"`, `"bottom_lip"`), or a list
//!   of them, one per face ([`crate::face_recognition`]);
//! - an object holding any of the above under `"landmarks"` (or MediaPipe's
//!   `"faceLandmarks"` — the JavaScript Tasks result —, `"face_landmarks"` —
//!   the Python one — or `"landmark"` — protobuf's `MessageToDict` of a
//!   landmark list), optionally with `"image": {"width": W, "height": H}`;
//!   other keys are ignored.
//!
//! An array is a list of faces when its first item is itself a list of
//! points (an array of arrays or objects) and no item is a point; otherwise
//! it is a list of points. The point arrays are checked to exactly the depth
//! they need (a point that holds an array is an error naming the point). The
//! whole document, ignored keys included, may nest at most [`MAX_JSON_DEPTH`]
//! arrays/objects: this is checked on the raw text before parsing, so the
//! parser's own recursion limit is never what the user sees.

use crate::faces::{FaceInfo, Format};
use crate::input::{PointsBuilder, RawDocument, RawFace, RawPoints, in_face};
use crate::{ImageSize, InputError};
use serde_json::{Map, Value};
use std::path::Path;

/// Deepest nesting of arrays and objects accepted in a JSON landmark file.
/// The landmark structure needs at most 4 (object → faces → face → point);
/// the rest is slack for metadata under ignored keys.
pub const MAX_JSON_DEPTH: usize = 16;

/// The keys under which an object holds its landmarks, in order of preference.
pub const LANDMARK_KEYS: [&str; 4] = ["landmarks", "faceLandmarks", "face_landmarks", "landmark"];

pub(crate) fn parse(text: &str, origin: &Path) -> Result<RawDocument, InputError> {
    let depth = max_depth(text);
    if depth > MAX_JSON_DEPTH {
        return Err(InputError::TooDeep {
            path: origin.to_path_buf(),
            what: format!("the document (depth {depth}, at most {MAX_JSON_DEPTH} accepted)"),
        });
    }
    kfm_io::json::check_unique_keys(text).map_err(|e| json_error(&e, origin))?;
    let value: Value = serde_json::from_str(text).map_err(|e| json_error(&e, origin))?;
    let (items, image) = match &value {
        Value::Array(items) => (items, None),
        Value::Object(map) if crate::face_recognition::is_parts(map) => {
            let points = crate::face_recognition::points(map, origin)?;
            return Ok(RawDocument {
                format: Format::Json,
                faces: vec![raw_face(RawPoints::Planar(points), 0)],
                skipped: Vec::new(),
                image: None,
                one_based: false,
            });
        }
        Value::Object(map) => {
            let image = match map.get("image") {
                None | Some(Value::Null) => None,
                Some(v) => Some(image(v, origin)?),
            };
            (landmark_array(map, origin)?, image)
        }
        other => {
            return Err(unexpected(
                origin,
                format!(
                    "the document is {}, expected an array of points or an object with \"landmarks\"",
                    kind(other)
                ),
            ));
        }
    };
    let faces = if is_face_list(items) {
        let several = items.len() > 1;
        let mut faces = Vec::with_capacity(items.len());
        for (index, item) in items.iter().enumerate() {
            let points = face(item, origin).map_err(|e| {
                if several {
                    in_face(origin, index, None, e)
                } else {
                    e
                }
            })?;
            faces.push(raw_face(points, index));
        }
        faces
    } else {
        vec![raw_face(points(items, origin)?, 0)]
    };
    Ok(RawDocument {
        format: Format::Json,
        faces,
        skipped: Vec::new(),
        image,
        one_based: false,
    })
}

fn raw_face(points: RawPoints, index: usize) -> RawFace {
    RawFace {
        info: FaceInfo {
            index,
            points_in_file: points.len(),
            ..FaceInfo::default()
        },
        points,
    }
}

/// The array under the first landmark key of an object.
fn landmark_array<'a>(
    map: &'a Map<String, Value>,
    origin: &Path,
) -> Result<&'a Vec<Value>, InputError> {
    let Some((key, value)) = LANDMARK_KEYS
        .iter()
        .find_map(|&k| map.get(k).map(|v| (k, v)))
    else {
        return Err(unexpected(
            origin,
            "the object has no \"landmarks\" key (expected {\"landmarks\": [[x, y], …]})"
                .to_owned(),
        ));
    };
    match value {
        Value::Array(items) => Ok(items),
        other => Err(unexpected(
            origin,
            format!("\"{key}\" is {}, expected an array of points", kind(other)),
        )),
    }
}

/// A list of faces: the first item is a list of points (or an object with
/// landmarks) and no item is itself a point.
fn is_face_list(items: &[Value]) -> bool {
    let point_list = |v: &Value| match v {
        Value::Array(points) => matches!(points.first(), Some(Value::Array(_) | Value::Object(_))),
        Value::Object(map) => {
            LANDMARK_KEYS.iter().any(|k| map.contains_key(*k))
                || crate::face_recognition::is_parts(map)
        }
        _ => false,
    };
    let point = |v: &Value| match v {
        Value::Number(_) => true,
        Value::Array(coords) => matches!(coords.first(), Some(Value::Number(_))),
        Value::Object(map) => map.contains_key("x"),
        _ => false,
    };
    items.first().is_some_and(point_list) && !items.iter().any(point)
}

/// One face of a list of faces.
fn face(item: &Value, origin: &Path) -> Result<RawPoints, InputError> {
    match item {
        Value::Array(items) => points(items, origin),
        Value::Object(map) if crate::face_recognition::is_parts(map) => Ok(RawPoints::Planar(
            crate::face_recognition::points(map, origin)?,
        )),
        Value::Object(map) => points(landmark_array(map, origin)?, origin),
        other => Err(unexpected(
            origin,
            format!("it is {}, expected a list of points", kind(other)),
        )),
    }
}

fn unexpected(origin: &Path, problem: String) -> InputError {
    InputError::UnexpectedJson {
        path: origin.to_path_buf(),
        problem,
    }
}

fn json_error(e: &serde_json::Error, origin: &Path) -> InputError {
    // serde_json appends " at line L column C" to its message; we report those separately.
    let full = e.to_string();
    let message = match full.rfind(" at line ") {
        Some(at) => full[..at].to_owned(),
        None => full,
    };
    InputError::Json {
        path: origin.to_path_buf(),
        line: e.line(),
        column: e.column(),
        message,
    }
}

/// The deepest nesting of `[`/`{` outside strings (a linear scan; on invalid
/// JSON the count is still finite and the parser reports the syntax error).
fn max_depth(text: &str) -> usize {
    let (mut depth, mut max, mut in_string, mut escaped) = (0usize, 0usize, false, false);
    for b in text.bytes() {
        if in_string {
            match (escaped, b) {
                (true, _) => escaped = false,
                (false, b'\\') => escaped = true,
                (false, b'"') => in_string = false,
                _ => {}
            }
            continue;
        }
        match b {
            b'"' => in_string = true,
            b'[' | b'{' => {
                depth += 1;
                max = max.max(depth);
            }
            b']' | b'}' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    max
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

fn points(items: &[Value], origin: &Path) -> Result<RawPoints, InputError> {
    match items.first() {
        None => Ok(RawPoints::Planar(Vec::new())),
        Some(Value::Number(_)) => flat(items, origin),
        Some(Value::Object(_)) => objects(items, origin),
        Some(_) => nested(items, origin),
    }
}

fn flat(items: &[Value], origin: &Path) -> Result<RawPoints, InputError> {
    let mut values = Vec::with_capacity(items.len());
    for (position, v) in items.iter().enumerate() {
        match v.as_f64() {
            Some(x) if v.is_number() => values.push(x),
            _ => {
                return Err(InputError::NotANumber {
                    path: origin.to_path_buf(),
                    position,
                    index: position / 2,
                    found: kind(v),
                });
            }
        }
    }
    if values.len() % 2 != 0 {
        return Err(InputError::OddFlatLength {
            path: origin.to_path_buf(),
            len: values.len(),
        });
    }
    Ok(RawPoints::Planar(
        values.chunks_exact(2).map(|c| [c[0], c[1]]).collect(),
    ))
}

fn nested(items: &[Value], origin: &Path) -> Result<RawPoints, InputError> {
    let not_a_point = |index: usize, problem: String| InputError::NotAPoint {
        path: origin.to_path_buf(),
        index,
        problem,
    };
    let mut points = PointsBuilder::default();
    for (index, item) in items.iter().enumerate() {
        let coords = match item {
            Value::Array(coords) => coords,
            Value::Number(_) => {
                return Err(not_a_point(
                    index,
                    "it is a bare number, but point 0 is an array (flat and nested points mixed)"
                        .to_owned(),
                ));
            }
            Value::Object(_) => {
                return Err(not_a_point(
                    index,
                    "it is an object, but point 0 is an array (write all points the same way)"
                        .to_owned(),
                ));
            }
            other => return Err(not_a_point(index, format!("it is {}", kind(other)))),
        };
        let mut xyz = [0.0; 3];
        for (j, c) in coords.iter().enumerate() {
            match c {
                Value::Number(n) => {
                    if let (Some(slot), Some(x)) = (xyz.get_mut(j), n.as_f64()) {
                        *slot = x;
                    }
                }
                Value::Array(_) => {
                    return Err(InputError::TooDeep {
                        path: origin.to_path_buf(),
                        what: format!("point {index} (its element {j} is an array)"),
                    });
                }
                other => {
                    return Err(not_a_point(
                        index,
                        format!("element {j} is {}", kind(other)),
                    ));
                }
            }
        }
        let n = coords.len();
        if n != 2 && n != 3 {
            return Err(not_a_point(index, format!("it has {n} numbers")));
        }
        points.push(xyz, n, origin)?;
    }
    Ok(points.finish())
}

/// Points written as objects `{"x": …, "y": …[, "z": …]}`.
fn objects(items: &[Value], origin: &Path) -> Result<RawPoints, InputError> {
    let not_a_point = |index: usize, problem: String| InputError::NotAPoint {
        path: origin.to_path_buf(),
        index,
        problem,
    };
    let mut points = PointsBuilder::default();
    for (index, item) in items.iter().enumerate() {
        let Value::Object(map) = item else {
            return Err(not_a_point(
                index,
                format!(
                    "it is {}, but point 0 is an object {{\"x\", \"y\"}} (write all points the same way)",
                    kind(item)
                ),
            ));
        };
        let coordinate = |key: &str| -> Result<Option<f64>, InputError> {
            match map.get(key) {
                None => Ok(None),
                Some(Value::Number(n)) => Ok(n.as_f64()),
                Some(other) => Err(not_a_point(
                    index,
                    format!("\"{key}\" is {}, not a number", kind(other)),
                )),
            }
        };
        let (Some(x), Some(y)) = (coordinate("x")?, coordinate("y")?) else {
            return Err(not_a_point(
                index,
                "it is an object without \"x\" and \"y\" numbers".to_owned(),
            ));
        };
        let z = coordinate("z")?;
        let n = if z.is_some() { 3 } else { 2 };
        points.push([x, y, z.unwrap_or(0.0)], n, origin)?;
    }
    Ok(points.finish())
}

fn image(v: &Value, origin: &Path) -> Result<ImageSize, InputError> {
    let invalid = |problem: String| InputError::InvalidImage {
        path: origin.to_path_buf(),
        problem,
    };
    let Value::Object(map) = v else {
        return Err(invalid(format!(
            "is {}, expected an object {{\"width\": W, \"height\": H}}",
            kind(v)
        )));
    };
    let side = |key: &str| -> Result<u32, InputError> {
        let Some(value) = map.get(key) else {
            return Err(invalid(format!("has no \"{key}\"")));
        };
        match value.as_f64() {
            Some(x) if x.fract() == 0.0 && (0.0..=f64::from(u32::MAX)).contains(&x) => {
                // Exact: x is a whole number within u32's range.
                #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                Ok(x as u32)
            }
            _ => Err(invalid(format!(
                "\"{key}\" is {}, expected a whole number of pixels",
                match value {
                    Value::Number(n) => n.to_string(),
                    other => kind(other).to_owned(),
                }
            ))),
        }
    };
    Ok(ImageSize {
        width: side("width")?,
        height: side("height")?,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::max_depth;

    #[test]
    fn depth_ignores_brackets_in_strings() {
        assert_eq!(max_depth(r#"[[1,2]]"#), 2);
        assert_eq!(max_depth(r#"{"a":"[[[[\"[[[["}"#), 1);
        assert_eq!(max_depth(r#"{"landmarks":[[1,2]],"image":{"width":1}}"#), 3);
        assert_eq!(max_depth("]]]["), 1);
    }
}
