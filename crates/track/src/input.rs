//! Reading a take from JSONL: one frame per line, in any JSON form
//! [`dlm`] reads (an array of points, an object with `"landmarks"`, …), with
//! an optional `"t"` (seconds) or `"frame"` (index) for its time; a line
//! with no landmarks (`null`, `[]`, `{"t": 1.2, "landmarks": null}`) is a
//! frame without a face. Empty lines are ignored.
//!
//! A line that is not JSON, or that has an object with a key twice (serde
//! would keep the last value silently, as for landmark files), is an error
//! naming the file and the line; a line whose landmarks cannot be read is a
//! frame without a face, reported in [`JsonlTake::skipped`] (bridged, as a
//! detector's miss is).

use crate::Frame;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Largest JSONL take read, in bytes (1 GiB: about 300,000 frames of 68
/// points, hours of video at 30 fps).
pub const MAX_TAKE_BYTES: u64 = 1 << 30;

/// What can make a JSONL take unreadable.
#[derive(Debug, thiserror::Error)]
pub enum JsonlError {
    /// A line is not JSON.
    #[error("{} line {line}: not JSON: {message}", path.display())]
    NotJson {
        /// The file.
        path: PathBuf,
        /// The line, from 1.
        line: usize,
        /// The parser's message (with its column).
        message: String,
    },
    /// A line's `t` or `frame` is there but not a number.
    #[error("{} line {line}: `{key}` must be a number (seconds for `t`, an index for `frame`), not {value}", path.display())]
    BadTime {
        /// The file.
        path: PathBuf,
        /// The line, from 1.
        line: usize,
        /// `t` or `frame`.
        key: &'static str,
        /// The value found, as JSON.
        value: String,
    },
    /// An object of a line has a key twice.
    #[error("{} line {line}: {message}", path.display())]
    DuplicateKey {
        /// The file.
        path: PathBuf,
        /// The line, from 1.
        line: usize,
        /// Which key, where.
        message: String,
    },
}

/// The frames of a JSONL take.
#[derive(Debug, Clone, PartialEq)]
pub struct JsonlTake {
    /// One frame per non-empty line, in order.
    pub frames: Vec<Frame>,
    /// The lines whose landmarks could not be read (`line N: why`): frames
    /// without a face.
    pub skipped: Vec<String>,
}

/// A frame's time from its hints: a time `t` (seconds) as given, else a
/// frame index as `frame / fps`, else its position in the take `/ fps`.
#[must_use]
pub fn frame_time(t: Option<f64>, frame: Option<f64>, position: usize, fps: f64) -> f64 {
    t.or_else(|| frame.map(|f| f / fps))
        .unwrap_or(position as f64 / fps)
}

/// Parses the JSONL take `text` read from `origin` (named by errors), the
/// landmarks read with `options`, frames without a time hint `1/fps`
/// seconds apart (see the module docs). The times are not checked here.
///
/// # Errors
/// [`JsonlError::NotJson`], [`JsonlError::DuplicateKey`] and
/// [`JsonlError::BadTime`] naming the line.
pub fn parse_jsonl(
    text: &str,
    origin: &Path,
    options: &dlm::ReadOptions,
    fps: f64,
) -> Result<JsonlTake, JsonlError> {
    let mut frames = Vec::new();
    let mut skipped = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let value: Value = serde_json::from_str(line).map_err(|e| JsonlError::NotJson {
            path: origin.to_path_buf(),
            line: n + 1,
            message: e.to_string(),
        })?;
        kfm_io::json::check_unique_keys(line).map_err(|e| JsonlError::DuplicateKey {
            path: origin.to_path_buf(),
            line: n + 1,
            message: e.to_string(),
        })?;
        let number = |key: &'static str| -> Result<Option<f64>, JsonlError> {
            match value.get(key) {
                None | Some(Value::Null) => Ok(None),
                Some(v) => v.as_f64().map(Some).ok_or_else(|| JsonlError::BadTime {
                    path: origin.to_path_buf(),
                    line: n + 1,
                    key,
                    value: v.to_string().chars().take(40).collect(),
                }),
            }
        };
        let time = frame_time(number("t")?, number("frame")?, frames.len(), fps);
        let empty = match &value {
            Value::Null => true,
            Value::Array(a) => a.is_empty(),
            Value::Object(m) => dlm::json::LANDMARK_KEYS.iter().all(|k| {
                m.get(*k)
                    .is_none_or(|v| v.is_null() || v.as_array().is_some_and(Vec::is_empty))
            }),
            _ => false,
        };
        let landmarks = if empty {
            None
        } else {
            match dlm::parse_faces(line.as_bytes(), origin, options) {
                Ok(faces) => faces.faces.into_iter().next().map(|f| f.landmarks),
                Err(e) => {
                    skipped.push(format!("line {}: {e}", n + 1));
                    None
                }
            }
        };
        frames.push(Frame { time, landmarks });
    }
    Ok(JsonlTake { frames, skipped })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_time_that_is_not_a_number_is_refused() {
        let origin = Path::new("take.jsonl");
        let options = dlm::ReadOptions::default();
        for (bad, key) in [
            ("{\"t\": \"abc\", \"landmarks\": null}", "t"),
            ("{\"frame\": [1], \"landmarks\": null}", "frame"),
        ] {
            let text = format!("{{\"t\": 0, \"landmarks\": null}}\n{bad}\n");
            let e = parse_jsonl(&text, origin, &options, 30.0).unwrap_err();
            assert!(
                matches!(e, JsonlError::BadTime { line: 2, key: k, .. } if k == key),
                "{e}"
            );
            assert!(e.to_string().contains("take.jsonl line 2"), "{e}");
        }
        // `null` is no time: the frame's position gives it.
        let take = parse_jsonl(
            "{\"t\": null, \"landmarks\": null}\n",
            origin,
            &options,
            10.0,
        )
        .unwrap();
        assert_eq!(take.frames[0].time, 0.0);
    }

    #[test]
    fn a_key_twice_is_refused_naming_the_file_and_line() {
        let origin = Path::new("take.jsonl");
        let options = dlm::ReadOptions::default();
        let ok = "{\"t\": 0, \"landmarks\": null}\n\n{\"t\": 0.5, \"landmarks\": []}\n";
        let take = parse_jsonl(ok, origin, &options, 30.0).unwrap();
        assert_eq!(take.frames.len(), 2);
        assert_eq!(take.frames[1].time, 0.5);
        for (bad, key) in [
            ("{\"t\": 0, \"landmarks\": null, \"t\": 5}", "t"),
            (
                "{\"landmarks\": null, \"image\": {\"width\": 1, \"width\": 2}}",
                "width",
            ),
        ] {
            let text = format!("{ok}{bad}\n");
            let e = parse_jsonl(&text, origin, &options, 30.0).unwrap_err();
            assert!(matches!(e, JsonlError::DuplicateKey { line: 4, .. }), "{e}");
            let m = e.to_string();
            assert!(
                m.contains("take.jsonl line 4") && m.contains(&format!("`{key}`")),
                "{m}"
            );
        }
        let e = parse_jsonl("{\"t\": 0,", origin, &options, 30.0).unwrap_err();
        assert!(matches!(e, JsonlError::NotJson { line: 1, .. }), "{e}");
    }
}
