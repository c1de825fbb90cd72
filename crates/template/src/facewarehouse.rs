//! FaceWarehouse as distributed: `Tester_{1..N}/TrainingPose/pose_{0..19}.obj`
//! (quad meshes of 11 510 vertices, one topology), and the per-tester
//! blendshape files `Tester_i/Blendshape/shape.bs`.
//!
//! FaceWarehouse ships no 68-point landmark list; the user passes one (see
//! [`crate::landmark_file`]). Its 20 training poses are the expressions of
//! [`FACEWAREHOUSE_EXPRESSIONS`], pose 0 neutral.

use crate::TemplateError;
use crate::folder::{MeshFiles, list};
use crate::synthetic::FACEWAREHOUSE_EXPRESSIONS;
use std::path::{Path, PathBuf};

/// Whether `root` looks like a FaceWarehouse root (has a `Tester_<n>` folder).
#[must_use]
pub fn is_facewarehouse_root(root: &Path) -> bool {
    std::fs::read_dir(root).is_ok_and(|d| {
        d.flatten()
            .any(|e| e.path().is_dir() && tester_number(&e.file_name().to_string_lossy()).is_some())
    })
}

fn tester_number(name: &str) -> Option<u32> {
    name.strip_prefix("Tester_")?.parse().ok()
}

/// The 20 pose files of every tester under `root`, testers in numeric order.
///
/// # Errors
/// [`TemplateError::Missing`] naming the root (no testers) or the first
/// missing pose file.
pub(crate) fn facewarehouse_files(root: &Path) -> Result<MeshFiles, TemplateError> {
    let mut testers: Vec<(u32, String, PathBuf)> = list(root, |p| p.is_dir())?
        .into_iter()
        .filter_map(|(name, path)| tester_number(&name).map(|n| (n, name, path)))
        .collect();
    testers.sort_by_key(|t| t.0);
    if testers.is_empty() {
        return Err(TemplateError::Missing {
            path: root.to_path_buf(),
            reason: "no Tester_<n> folders: not a FaceWarehouse root".into(),
        });
    }
    let mut files = Vec::with_capacity(testers.len() * FACEWAREHOUSE_EXPRESSIONS.len());
    for (_, _, dir) in &testers {
        for e in 0..FACEWAREHOUSE_EXPRESSIONS.len() {
            let path = dir.join("TrainingPose").join(format!("pose_{e}.obj"));
            if !path.is_file() {
                return Err(TemplateError::Missing {
                    path,
                    reason: "missing FaceWarehouse pose file".into(),
                });
            }
            files.push(path);
        }
    }
    Ok(MeshFiles {
        identity_names: testers.into_iter().map(|t| t.1).collect(),
        expression_names: FACEWAREHOUSE_EXPRESSIONS.map(str::to_owned).to_vec(),
        files,
    })
}

/// A FaceWarehouse blendshape file (`shape.bs`): the neutral face and the
/// expression blendshapes of one tester, all with the same vertices.
#[derive(Debug, Clone, PartialEq)]
pub struct Blendshapes {
    /// Number of vertices per shape.
    pub vertices: usize,
    /// Number of faces the file declares (the topology is in the OBJ files).
    pub faces: usize,
    /// `shapes + 1` shapes of `vertices` positions, neutral first.
    pub shapes: Vec<Vec<[f32; 3]>>,
}

/// Largest `shape.bs` read, in bytes (2 GiB; FaceWarehouse's are ~6.5 MB).
pub const MAX_BLENDSHAPE_BYTES: u64 = 2 << 30;

/// Reads a FaceWarehouse `shape.bs`: three little-endian int32 (shapes,
/// vertices, faces), then `(shapes + 1) × vertices × 3` float32.
///
/// # Errors
/// [`TemplateError::File`] when it cannot be read, is not a regular file or is
/// over [`MAX_BLENDSHAPE_BYTES`]; [`TemplateError::Obj`]
/// (line 0) naming the file when its length disagrees with its header.
pub fn read_blendshapes(path: &Path) -> Result<Blendshapes, TemplateError> {
    let bytes = kfm_io::read_bounded(path, MAX_BLENDSHAPE_BYTES, "a FaceWarehouse shape.bs")?;
    let bad = |reason: String| TemplateError::Obj {
        path: path.to_path_buf(),
        line: 0,
        reason,
    };
    if bytes.len() < 12 {
        return Err(bad(format!(
            "{} bytes: too short for a shape.bs header",
            bytes.len()
        )));
    }
    let int = |k: usize| {
        i32::from_le_bytes([
            bytes[4 * k],
            bytes[4 * k + 1],
            bytes[4 * k + 2],
            bytes[4 * k + 3],
        ])
    };
    let (shapes, vertices, faces) = (int(0), int(1), int(2));
    if shapes < 0 || vertices <= 0 || faces < 0 {
        return Err(bad(format!(
            "header ({shapes}, {vertices}, {faces}) is not a blendshape header"
        )));
    }
    let (ns, nv) = (shapes as usize + 1, vertices as usize);
    let expected = ns
        .checked_mul(nv)
        .and_then(|n| n.checked_mul(12))
        .and_then(|n| n.checked_add(12));
    if expected != Some(bytes.len()) {
        let need = expected.map_or_else(|| "more than fit in memory".to_owned(), |n| n.to_string());
        return Err(bad(format!(
            "{} bytes, but {ns} shapes × {nv} vertices need {need} bytes",
            bytes.len()
        )));
    }
    let floats: Vec<f32> = bytes[12..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    let shapes = floats
        .chunks_exact(3 * nv)
        .map(|s| s.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect())
        .collect();
    Ok(Blendshapes {
        vertices: nv,
        faces: faces as usize,
        shapes,
    })
}
