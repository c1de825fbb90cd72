//! The JSON landmark formats.
//!
//! Accepted documents (k points; for [`Landmarks`](crate::Landmarks) k = 68):
//! - an array of k `[x, y]` pairs, or of k `[x, y, z]` triples;
//! - a flat array of 2k numbers `x0, y0, x1, y1, …` (always planar);
//! - an object whose `"landmarks"` is one of the arrays above, optionally
//!   with `"image": {"width": W, "height": H}`; other keys are ignored.
//!
//! The point arrays are checked to exactly the depth they need (a point that
//! holds an array is an error naming the point). The whole document, ignored
//! keys included, may nest at most [`MAX_JSON_DEPTH`] arrays/objects: this is
//! checked on the raw text before parsing, so the parser's own recursion limit
//! is never what the user sees.

use crate::input::{RawDocument, RawPoints};
use crate::{ImageSize, InputError};
use serde_json::Value;
use std::path::Path;

/// Deepest nesting of arrays and objects accepted in a JSON landmark file.
/// The landmark structure needs 3 (object → array → point); the rest is slack
/// for metadata under ignored keys.
pub const MAX_JSON_DEPTH: usize = 16;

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
    match value {
        Value::Array(items) => Ok(RawDocument {
            points: points(&items, origin)?,
            image: None,
        }),
        Value::Object(map) => {
            let image = match map.get("image") {
                None | Some(Value::Null) => None,
                Some(v) => Some(image(v, origin)?),
            };
            let points = match map.get("landmarks") {
                Some(Value::Array(items)) => points(items, origin)?,
                Some(other) => {
                    return Err(unexpected(
                        origin,
                        format!(
                            "\"landmarks\" is {}, expected an array of points",
                            kind(other)
                        ),
                    ));
                }
                None => {
                    return Err(unexpected(
                        origin,
                        "the object has no \"landmarks\" key (expected {\"landmarks\": [[x, y], …]})"
                            .to_owned(),
                    ));
                }
            };
            Ok(RawDocument { points, image })
        }
        other => Err(unexpected(
            origin,
            format!(
                "the document is {}, expected an array of points or an object with \"landmarks\"",
                kind(&other)
            ),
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
    let mut planar = Vec::new();
    let mut spatial = Vec::new();
    let mut dimension = 0;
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
                    "it is an object; write points as [x, y] arrays".to_owned(),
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
        if index == 0 {
            dimension = n;
        } else if n != dimension {
            return Err(InputError::MixedDimensions {
                path: origin.to_path_buf(),
                index,
                expected: dimension,
                found: n,
            });
        }
        if n == 2 {
            planar.push([xyz[0], xyz[1]]);
        } else {
            spatial.push(xyz);
        }
    }
    Ok(if dimension == 3 {
        RawPoints::Spatial(spatial)
    } else {
        RawPoints::Planar(planar)
    })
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
