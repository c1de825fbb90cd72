//! The 68 iBUG landmark vertices of the default head: the project's own data.
//!
//! `crates/template/data/anny_landmarks.json` holds them as vertex indices of
//! the original `base.obj` numbering; `tools/anny/landmarks.py` made them
//! (renders of the average head, dlib's 68-point predictor, back-projection
//! to the nearest visible vertex, consensus over views, symmetrisation with
//! the mesh's mirror map, listed hand corrections). Rerun that script to
//! regenerate the file; bump its `version` when the vertices change.

use super::AnnyError;
use dlm::LANDMARK_COUNT;

/// The committed landmark file.
pub const LANDMARKS_JSON: &str = include_str!("../../data/anny_landmarks.json");
/// Its path in the repository, for messages.
pub const LANDMARKS_PATH: &str = "crates/template/data/anny_landmarks.json";

/// iBUG left/right landmark pairs `(subject's right, subject's left)`.
pub const PAIRS: [(usize, usize); 29] = [
    (0, 16),
    (1, 15),
    (2, 14),
    (3, 13),
    (4, 12),
    (5, 11),
    (6, 10),
    (7, 9),
    (17, 26),
    (18, 25),
    (19, 24),
    (20, 23),
    (21, 22),
    (31, 35),
    (32, 34),
    (36, 45),
    (37, 44),
    (38, 43),
    (39, 42),
    (40, 47),
    (41, 46),
    (48, 54),
    (49, 53),
    (50, 52),
    (59, 55),
    (58, 56),
    (60, 64),
    (61, 63),
    (67, 65),
];
/// iBUG landmarks on the facial midline.
pub const MIDLINE: [usize; 10] = [8, 27, 28, 29, 30, 33, 51, 57, 62, 66];

#[derive(serde::Deserialize)]
struct LandmarkFile {
    version: u32,
    vertices: Vec<u32>,
}

/// `(version, the 68 vertices in base.obj numbering)`.
///
/// # Errors
/// [`AnnyError::Landmarks`] when the embedded landmark file does not parse or
/// does not list exactly 68 vertices.
pub fn original() -> Result<(u32, [u32; LANDMARK_COUNT]), AnnyError> {
    let bad = |message: String| AnnyError::Landmarks {
        path: LANDMARKS_PATH,
        message,
    };
    let file: LandmarkFile =
        serde_json::from_str(LANDMARKS_JSON).map_err(|e| bad(e.to_string()))?;
    let vertices: [u32; LANDMARK_COUNT] = file
        .vertices
        .try_into()
        .map_err(|v: Vec<u32>| bad(format!("{} vertices, expected {LANDMARK_COUNT}", v.len())))?;
    Ok((file.version, vertices))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn committed_file_parses_with_distinct_vertices() {
        let (version, v) = original().unwrap();
        assert!(version >= 1);
        let mut s = v.to_vec();
        s.sort_unstable();
        s.dedup();
        assert_eq!(s.len(), LANDMARK_COUNT, "two landmarks on one vertex");
    }

    #[test]
    fn pairs_and_midline_partition_the_scheme() {
        let mut all: Vec<usize> = PAIRS
            .iter()
            .flat_map(|&(a, b)| [a, b])
            .chain(MIDLINE)
            .collect();
        all.sort_unstable();
        assert_eq!(all, (0..LANDMARK_COUNT).collect::<Vec<_>>());
    }
}
