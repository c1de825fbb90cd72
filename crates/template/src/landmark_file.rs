//! Landmark index files: the vertex of each of the 68 iBUG landmarks.
//!
//! Accepted forms: a JSON array of 68 non-negative integers; a JSON object
//! with such an array under `landmark_vertices` (what `kfm template export`
//! reports); or text with one index per line (blank lines and `#` comments
//! ignored; commas and spaces also separate). Indices are 0-based vertex
//! numbers in the OBJ's `v` order.

use crate::TemplateError;
use dlm::LANDMARK_COUNT;
use std::path::Path;

/// Reads a landmark index file and checks every index is below `vertices`.
///
/// # Errors
/// [`TemplateError::File`] when it cannot be read, is not a regular file or is
/// over [`dlm::MAX_INPUT_BYTES`]; [`TemplateError::LandmarkFile`]
/// naming the file when it is not one of the accepted forms, has other than
/// 68 indices or an index ≥ `vertices`.
pub fn read_landmark_indices(
    path: &Path,
    vertices: usize,
) -> Result<[u32; LANDMARK_COUNT], TemplateError> {
    let bad = |reason: String| TemplateError::LandmarkFile {
        path: path.to_path_buf(),
        reason,
    };
    // A regular file of at most 16 MiB (a FIFO or `/dev/zero` is refused
    // before any read), as for landmark files.
    let bytes = kfm_io::read_bounded(path, dlm::MAX_INPUT_BYTES, "a landmark index file")?;
    let text = String::from_utf8(bytes).map_err(|e| {
        bad(format!(
            "not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        ))
    })?;
    let trimmed = text.trim_start();
    let indices: Vec<u64> = if trimmed.starts_with('[') || trimmed.starts_with('{') {
        kfm_io::json::check_unique_keys(&text).map_err(|e| bad(format!("invalid JSON: {e}")))?;
        let value: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| bad(format!("invalid JSON: {e}")))?;
        let array = match &value {
            serde_json::Value::Object(o) => o.get("landmark_vertices"),
            v => Some(v),
        }
        .and_then(serde_json::Value::as_array)
        .ok_or_else(|| {
            bad(
                "expected a JSON array of vertex indices (or an object with `landmark_vertices`)"
                    .into(),
            )
        })?;
        array
            .iter()
            .enumerate()
            .map(|(k, v)| {
                v.as_u64()
                    .ok_or_else(|| bad(format!("entry {k} ({v}) is not a non-negative integer")))
            })
            .collect::<Result<_, _>>()?
    } else {
        let mut out = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("");
            for token in line
                .split([',', ' ', '\t'])
                .filter(|t| !t.trim().is_empty())
            {
                out.push(token.trim().parse::<u64>().map_err(|_| {
                    bad(format!(
                        "line {}: `{}` is not a vertex index",
                        n + 1,
                        token.trim()
                    ))
                })?);
            }
        }
        out
    };
    if indices.len() != LANDMARK_COUNT {
        return Err(bad(format!(
            "{} indices, expected {LANDMARK_COUNT}",
            indices.len()
        )));
    }
    let mut out = [0u32; LANDMARK_COUNT];
    for (k, (o, &i)) in out.iter_mut().zip(&indices).enumerate() {
        if i >= vertices as u64 {
            return Err(bad(format!(
                "landmark {k} is vertex {i}, but the meshes have {vertices} vertices"
            )));
        }
        *o = i as u32;
    }
    Ok(out)
}
