//! A minimal Wavefront OBJ reader that keeps the file's vertex numbering.
//!
//! Template meshes are in correspondence by vertex number, and landmark
//! index files refer to the `v` lines of the OBJ. General OBJ loaders (tobj
//! among them) renumber vertices by first use in the faces, per group, which
//! would silently break both; this reader keeps `v` order exactly. It reads
//! `v` (x y z, extra components ignored), `vt` and `f` (polygons of
//! `v`, `v/vt`, `v//vn` or `v/vt/vn` corners, 1-based or negative relative
//! indices; fan-triangulated, so quads become two triangles), and ignores
//! everything else (normals, groups, materials, smoothing, lines).

use crate::TemplateError;
use std::path::Path;

/// One parsed OBJ mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjMesh {
    /// Vertex positions in `v` order.
    pub positions: Vec<[f32; 3]>,
    /// Triangles (polygons fan-triangulated), 0-based into `positions`.
    pub triangles: Vec<[u32; 3]>,
    /// Per-vertex texture coordinates when every face corner has one: each
    /// vertex takes the `vt` of its first corner (seams resolved by first use;
    /// vertices in no face get `[0, 0]`).
    pub uvs: Option<Vec<[f32; 2]>>,
}

/// Largest OBJ file read, in bytes (1 GiB; a FaceWarehouse mesh is ~1 MB).
pub const MAX_OBJ_BYTES: u64 = 1 << 30;

/// Reads an OBJ file.
///
/// # Errors
/// [`TemplateError::File`] when it cannot be read, is not a regular file or is
/// over [`MAX_OBJ_BYTES`]; [`TemplateError::Obj`] with the path and line for
/// text that is not UTF-8, a malformed line, an index out of range, or a file
/// without vertices or faces.
pub fn read_obj(path: &Path) -> Result<ObjMesh, TemplateError> {
    let bytes = kfm_io::read_bounded(path, MAX_OBJ_BYTES, "an OBJ mesh")?;
    let text = match String::from_utf8(bytes) {
        Ok(text) => text,
        Err(e) => {
            let at = e.utf8_error().valid_up_to();
            let line = 1 + e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count();
            return Err(TemplateError::Obj {
                path: path.to_path_buf(),
                line,
                reason: format!("not UTF-8 text (invalid byte at offset {at})"),
            });
        }
    };
    parse_obj(&text, path)
}

/// Parses OBJ text; `path` only names the source in errors.
///
/// # Errors
/// As [`read_obj`].
pub fn parse_obj(text: &str, path: &Path) -> Result<ObjMesh, TemplateError> {
    let err = |line: usize, reason: String| TemplateError::Obj {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let mut positions = Vec::new();
    let mut texcoords: Vec<[f32; 2]> = Vec::new();
    // Faces as (vertex, optional texcoord) corners, resolved after all lines
    // so forward references fail with a clear message.
    let mut triangles = Vec::new();
    let mut corner_uv: Vec<Option<u32>> = Vec::new();
    let mut all_uv = true;
    let mut face: Vec<(u32, Option<u32>)> = Vec::with_capacity(8);
    for (n, line) in text.lines().enumerate() {
        let line_no = n + 1;
        let mut tokens = line.split_ascii_whitespace();
        match tokens.next() {
            Some("v") => {
                let mut p = [0f32; 3];
                for c in &mut p {
                    *c = tokens
                        .next()
                        .and_then(|t| t.parse().ok())
                        .filter(|x: &f32| x.is_finite())
                        .ok_or_else(|| err(line_no, format!("bad vertex `{line}`")))?;
                }
                positions.push(p);
            }
            Some("vt") => {
                let mut uv = [0f32; 2];
                for c in &mut uv {
                    *c = tokens
                        .next()
                        .and_then(|t| t.parse().ok())
                        .filter(|x: &f32| x.is_finite())
                        .ok_or_else(|| err(line_no, format!("bad texture coordinate `{line}`")))?;
                }
                texcoords.push(uv);
            }
            Some("f") => {
                face.clear();
                for t in tokens {
                    let mut parts = t.split('/');
                    let resolve =
                        |s: &str, count: usize, what: &str| -> Result<u32, TemplateError> {
                            let i: i64 = s.parse().map_err(|_| {
                                err(line_no, format!("bad {what} index `{s}` in `{t}`"))
                            })?;
                            let k = if i > 0 { i - 1 } else { count as i64 + i };
                            if i == 0 || k < 0 || k >= count as i64 {
                                return Err(err(
                                    line_no,
                                    format!("{what} index {i} out of range (1..={count} so far)"),
                                ));
                            }
                            Ok(k as u32)
                        };
                    let v = resolve(parts.next().unwrap_or(""), positions.len(), "vertex")?;
                    let vt = match parts.next() {
                        Some(s) if !s.is_empty() => Some(resolve(s, texcoords.len(), "texture")?),
                        _ => None,
                    };
                    face.push((v, vt));
                }
                if face.len() < 3 {
                    return Err(err(line_no, format!("a face needs 3 corners: `{line}`")));
                }
                for k in 1..face.len() - 1 {
                    triangles.push([face[0].0, face[k].0, face[k + 1].0]);
                }
                for &(v, vt) in &face {
                    all_uv &= vt.is_some();
                    if corner_uv.len() <= v as usize {
                        corner_uv.resize(v as usize + 1, None);
                    }
                    if corner_uv[v as usize].is_none() {
                        corner_uv[v as usize] = vt;
                    }
                }
            }
            _ => {}
        }
    }
    if positions.is_empty() || triangles.is_empty() {
        return Err(err(
            0,
            format!(
                "{} vertices and {} faces: not a mesh",
                positions.len(),
                triangles.len()
            ),
        ));
    }
    let uvs = (all_uv && !texcoords.is_empty()).then(|| {
        corner_uv.resize(positions.len(), None);
        corner_uv
            .iter()
            .map(|t| t.map_or([0.0, 0.0], |t| texcoords[t as usize]))
            .collect()
    });
    Ok(ObjMesh {
        positions,
        triangles,
        uvs,
    })
}
