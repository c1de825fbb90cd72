//! A minimal Wavefront OBJ reader that keeps the file's vertex numbering.
//!
//! Template meshes are in correspondence by vertex number, and landmark
//! index files refer to the `v` lines of the OBJ. General OBJ loaders (tobj
//! among them) renumber vertices by first use in the faces, per group, which
//! would silently break both; this reader keeps `v` order exactly. It reads
//! `v` (x y z, extra components ignored), `vt`, `g` and `f` (polygons of
//! `v`, `v/vt`, `v//vn` or `v/vt/vn` corners, 1-based or negative relative
//! indices; fan-triangulated, so quads become two triangles), and ignores
//! everything else (normals, materials, smoothing, lines). [`parse_obj_file`]
//! is the file as written; [`parse_obj`] the triangulated mesh of it.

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
    let file = parse_obj_file(text).map_err(|e| err(e.line, e.reason))?;
    let mut triangles = Vec::new();
    let mut corner_uv: Vec<Option<u32>> = vec![None; file.positions.len()];
    let mut all_uv = true;
    for face in &file.faces {
        let v = &face.vertices;
        for k in 1..v.len() - 1 {
            triangles.push([v[0], v[k], v[k + 1]]);
        }
        all_uv &= !face.uvs.is_empty();
        for (&v, &t) in face.vertices.iter().zip(&face.uvs) {
            corner_uv[v as usize].get_or_insert(t);
        }
    }
    if file.positions.is_empty() || triangles.is_empty() {
        return Err(err(
            0,
            format!(
                "{} vertices and {} faces: not a mesh",
                file.positions.len(),
                triangles.len()
            ),
        ));
    }
    let uvs = (all_uv && !file.texcoords.is_empty()).then(|| {
        corner_uv
            .iter()
            .map(|t| t.map_or([0.0, 0.0], |t| file.texcoords[t as usize]))
            .collect()
    });
    Ok(ObjMesh {
        positions: file.positions.iter().map(|p| p.map(|c| c as f32)).collect(),
        triangles,
        uvs,
    })
}

/// A polygon of an OBJ file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ObjFace {
    /// Vertex indices (0-based into [`ObjFile::positions`]), ≥ 3.
    pub vertices: Vec<u32>,
    /// Texture-coordinate indices (0-based into [`ObjFile::texcoords`]), one
    /// per vertex, or empty when the face has none.
    pub uvs: Vec<u32>,
    /// Index into [`ObjFile::groups`] (0 before any `g` line).
    pub group: usize,
}

/// An OBJ file as written, in `v` order: the one OBJ reader of kfm, under
/// [`parse_obj`] (template folders, FaceWarehouse) and the default model's
/// `base.obj` (`crate::anny`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ObjFile {
    /// `v` lines (x y z; extra components ignored).
    pub positions: Vec<[f64; 3]>,
    /// `vt` lines (u v), as f32.
    pub texcoords: Vec<[f32; 2]>,
    /// `g` names in order of first appearance (empty when there are none).
    pub groups: Vec<String>,
    /// `f` lines.
    pub faces: Vec<ObjFace>,
}

/// Why OBJ text could not be parsed: the 1-based line and the reason.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ObjSyntaxError {
    /// The line, 1-based.
    pub line: usize,
    /// What is wrong.
    pub reason: String,
}

/// Parses OBJ text into an [`ObjFile`]: `v`, `vt`, `g` and `f` lines (corners
/// `v`, `v/vt`, `v//vn`, `v/vt/vn`, 1-based or negative relative indices,
/// resolved against the lines so far); everything else is ignored.
///
/// # Errors
/// [`ObjSyntaxError`] for a missing coordinate, or one that is not finite
/// in f32 (infinite, NaN or beyond ±3.4e38), a bad or
/// out-of-range index, a face of fewer than 3 corners, or a face with texture
/// coordinates on some corners only.
pub fn parse_obj_file(text: &str) -> Result<ObjFile, ObjSyntaxError> {
    let mut file = ObjFile::default();
    let mut group = 0;
    for (n, line) in text.lines().enumerate() {
        let line_no = n + 1;
        let err = |reason: String| ObjSyntaxError {
            line: line_no,
            reason,
        };
        let numbers = |what: &str, out: &mut [f64]| -> Result<(), ObjSyntaxError> {
            let mut tokens = line.split_ascii_whitespace().skip(1);
            for c in out {
                let token = tokens
                    .next()
                    .ok_or_else(|| err(format!("bad {what} `{line}`: too few numbers")))?;
                let x: f64 = token
                    .parse()
                    .map_err(|_| err(format!("bad {what} `{line}`: `{token}` is not a number")))?;
                // Meshes are stored as f32: a larger value would become
                // infinite there, far from this line.
                if !(x as f32).is_finite() {
                    return Err(err(format!(
                        "bad {what} `{line}`: `{token}` is not a finite 32-bit float"
                    )));
                }
                *c = x;
            }
            Ok(())
        };
        match line.split_ascii_whitespace().next() {
            Some("v") => {
                let mut p = [0.0; 3];
                numbers("vertex", &mut p)?;
                file.positions.push(p);
            }
            Some("vt") => {
                let mut uv = [0.0; 2];
                numbers("texture coordinate", &mut uv)?;
                file.texcoords.push(uv.map(|c| c as f32));
            }
            Some("g") => {
                let name = line
                    .split_ascii_whitespace()
                    .nth(1)
                    .unwrap_or("")
                    .to_owned();
                group = match file.groups.iter().position(|g| *g == name) {
                    Some(g) => g,
                    None => {
                        file.groups.push(name);
                        file.groups.len() - 1
                    }
                };
            }
            Some("f") => {
                let mut face = ObjFace {
                    vertices: Vec::with_capacity(4),
                    uvs: Vec::with_capacity(4),
                    group,
                };
                for t in line.split_ascii_whitespace().skip(1) {
                    let mut parts = t.split('/');
                    let resolve =
                        |s: &str, count: usize, what: &str| -> Result<u32, ObjSyntaxError> {
                            let i: i64 = s
                                .parse()
                                .map_err(|_| err(format!("bad {what} index `{s}` in `{t}`")))?;
                            let k = if i > 0 { i - 1 } else { count as i64 + i };
                            if i == 0 || k < 0 || k >= count as i64 {
                                return Err(err(format!(
                                    "{what} index {i} out of range (1..={count} so far)"
                                )));
                            }
                            Ok(k as u32)
                        };
                    face.vertices.push(resolve(
                        parts.next().unwrap_or(""),
                        file.positions.len(),
                        "vertex",
                    )?);
                    if let Some(s) = parts.next().filter(|s| !s.is_empty()) {
                        face.uvs.push(resolve(s, file.texcoords.len(), "texture")?);
                    }
                }
                if face.vertices.len() < 3 {
                    return Err(err(format!("a face needs 3 corners: `{line}`")));
                }
                if !face.uvs.is_empty() && face.uvs.len() != face.vertices.len() {
                    return Err(err(format!(
                        "a face with texture coordinates on some corners only: `{line}`"
                    )));
                }
                file.faces.push(face);
            }
            _ => {}
        }
    }
    Ok(file)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_beyond_f32_name_the_line_and_the_number() {
        let faces = "f 1 2 3\n";
        for bad in ["1e39", "-3.5e38", "inf", "NaN", "1e400"] {
            let text = format!("v 0 0 0\nv 1 0 0\nv 0 {bad} 0\n{faces}");
            let e = parse_obj(&text, Path::new("m.obj")).expect_err(bad);
            let shown = e.to_string();
            assert!(
                shown.contains("m.obj:3:") && shown.contains(bad),
                "{bad}: {shown}"
            );
            let uv = format!("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 {bad}\n{faces}");
            let e = parse_obj(&uv, Path::new("m.obj")).expect_err(bad);
            assert!(e.to_string().contains("m.obj:4:"), "{bad}: {e}");
        }
        let max = format!("v 0 0 0\nv 1 0 0\nv 0 {} 0\n{faces}", f32::MAX);
        assert!(parse_obj(&max, Path::new("m.obj")).is_ok());
    }
}
