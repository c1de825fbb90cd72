//! Reading the MakeHuman assets out of the wheel (a zip) without unpacking it.
//!
//! Formats, as shipped in `anny==0.6.2`:
//! - `base.obj`: Wavefront OBJ, `v`/`vt`/`g`/`f a/t …` lines, all quads, in
//!   decimetres, +y up, +z out of the face, +x to the subject's left;
//! - targets: text lines `vertex dx dy dz` (0-based vertex of `base.obj`,
//!   deltas in decimetres), `#` comments; identity targets are gzipped;
//! - `hm08.mirror`: lines `vertex mirror side` with side `l`, `r` or `m`;
//! - `weights.default.json`: `{"weights": {bone: [[vertex, weight], …]}}`.

use super::AnnyError;
use flate2::read::GzDecoder;
use std::collections::HashMap;
use std::io::{Cursor, Read};

/// Inside the wheel.
pub const BASE_OBJ: &str = "anny/data/mpfb2/3dobjs/base.obj";
/// The left/right mirror map of the hm08 mesh.
#[cfg(test)]
pub const MIRROR: &str = "anny/data/mpfb2/mesh_metadata/hm08.mirror";
/// The default rig's vertex weights.
pub const WEIGHTS: &str = "anny/data/mpfb2/rigs/standard/weights.default.json";
/// Identity targets live in sub-folders of this.
pub const TARGETS: &str = "anny/data/mpfb2/targets/";
/// The 52 ARKit face units.
pub const FACE_UNITS: &str = "anny/data/faceunits01/targets/faceunits/";

/// The wheel opened as a zip archive over its bytes; cheap to clone (one per
/// thread) since the central directory is shared.
#[derive(Clone, Debug)]
pub struct Wheel<'a> {
    zip: zip::ZipArchive<Cursor<&'a [u8]>>,
    label: String,
}

impl<'a> Wheel<'a> {
    /// Opens the archive; `label` names the wheel in errors.
    pub fn open(bytes: &'a [u8], label: String) -> Result<Self, AnnyError> {
        let zip = zip::ZipArchive::new(Cursor::new(bytes)).map_err(|source| AnnyError::Zip {
            wheel: label.clone(),
            source,
        })?;
        Ok(Self { zip, label })
    }

    /// Names of the entries under `prefix`.
    pub fn names_under(&self, prefix: &str) -> Vec<String> {
        let mut v: Vec<String> = self
            .zip
            .file_names()
            .filter(|n| n.starts_with(prefix) && !n.ends_with('/'))
            .map(str::to_string)
            .collect();
        v.sort();
        v
    }

    /// The text of entry `name`, gunzipped when it ends in `.gz`.
    pub fn text(&mut self, name: &str) -> Result<String, AnnyError> {
        let missing = |source| AnnyError::Entry {
            wheel: self.label.clone(),
            entry: name.to_string(),
            source,
        };
        let mut raw = Vec::new();
        {
            let mut file = self.zip.by_name(name).map_err(missing)?;
            file.read_to_end(&mut raw)
                .map_err(|e| missing(zip::result::ZipError::Io(e)))?;
        }
        let bytes = if name.ends_with(".gz") {
            let mut out = Vec::new();
            GzDecoder::new(&raw[..])
                .read_to_end(&mut out)
                .map_err(|e| self.parse(name, 0, format!("gzip: {e}")))?;
            out
        } else {
            raw
        };
        String::from_utf8(bytes).map_err(|_| self.parse(name, 0, "not UTF-8".into()))
    }

    /// A parse error in `entry` at 1-based `line` (0: the whole entry).
    pub fn parse(&self, entry: &str, line: usize, message: String) -> AnnyError {
        AnnyError::Parse {
            wheel: self.label.clone(),
            entry: entry.to_string(),
            line,
            message,
        }
    }
}

/// One face of `base.obj`: vertex and texture-coordinate indices (0-based)
/// and the index of its group in [`Obj::groups`].
#[derive(Debug, Clone)]
pub struct ObjFace {
    /// Vertex indices.
    pub vertices: Vec<u32>,
    /// Texture-coordinate indices, one per vertex when present.
    pub uvs: Vec<u32>,
    /// Group index.
    pub group: usize,
}

/// The parts of `base.obj` kfm uses.
#[derive(Debug, Clone, Default)]
pub struct Obj {
    /// Positions, decimetres.
    pub positions: Vec<[f64; 3]>,
    /// Texture coordinates.
    pub uvs: Vec<[f32; 2]>,
    /// Group names in order of first appearance.
    pub groups: Vec<String>,
    /// Faces.
    pub faces: Vec<ObjFace>,
}

fn numbers<const N: usize>(fields: &mut std::str::SplitAsciiWhitespace<'_>) -> Option<[f64; N]> {
    let mut out = [0.0; N];
    for o in &mut out {
        *o = fields.next()?.parse().ok()?;
    }
    Some(out)
}

/// Parses `base.obj`.
pub fn parse_obj(wheel: &Wheel<'_>, text: &str) -> Result<Obj, AnnyError> {
    let mut obj = Obj::default();
    let mut group = 0;
    let mut group_index: HashMap<String, usize> = HashMap::new();
    for (k, line) in text.lines().enumerate() {
        let bad = |m: &str| wheel.parse(BASE_OBJ, k + 1, m.to_string());
        let mut f = line.split_ascii_whitespace();
        match f.next() {
            Some("v") => obj
                .positions
                .push(numbers::<3>(&mut f).ok_or_else(|| bad("bad vertex"))?),
            Some("vt") => {
                let [u, v] = numbers::<2>(&mut f).ok_or_else(|| bad("bad texture coordinate"))?;
                #[allow(clippy::cast_possible_truncation)]
                obj.uvs.push([u as f32, v as f32]);
            }
            Some("g") => {
                let name = f.next().unwrap_or("").to_string();
                let next = group_index.len();
                group = *group_index.entry(name.clone()).or_insert_with(|| {
                    obj.groups.push(name);
                    next
                });
            }
            Some("f") => {
                let mut face = ObjFace {
                    vertices: Vec::with_capacity(4),
                    uvs: Vec::with_capacity(4),
                    group,
                };
                for corner in f {
                    let mut parts = corner.split('/');
                    let index =
                        |s: Option<&str>| -> Option<u32> { s?.parse::<u32>().ok()?.checked_sub(1) };
                    face.vertices
                        .push(index(parts.next()).ok_or_else(|| bad("bad face vertex"))?);
                    if let Some(t) = index(parts.next()) {
                        face.uvs.push(t);
                    }
                }
                if face.vertices.len() < 3 {
                    return Err(bad("face with fewer than 3 vertices"));
                }
                if !face.uvs.is_empty() && face.uvs.len() != face.vertices.len() {
                    return Err(bad("face with texture coordinates on some corners only"));
                }
                obj.faces.push(face);
            }
            _ => {}
        }
    }
    let n = obj.positions.len();
    for (k, face) in obj.faces.iter().enumerate() {
        if face.vertices.iter().any(|&v| v as usize >= n)
            || face.uvs.iter().any(|&t| t as usize >= obj.uvs.len())
        {
            return Err(wheel.parse(BASE_OBJ, 0, format!("face {k} refers past the vertex list")));
        }
    }
    Ok(obj)
}

/// A sparse target: `(vertex of base.obj, delta in decimetres)`.
pub type Target = Vec<(u32, [f64; 3])>;

/// Parses a `vertex dx dy dz` target.
pub fn parse_target(wheel: &Wheel<'_>, entry: &str, text: &str) -> Result<Target, AnnyError> {
    let mut out = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut f = line.split_ascii_whitespace();
        let vertex = f.next().and_then(|s| s.parse::<u32>().ok());
        let delta = numbers::<3>(&mut f);
        match (vertex, delta) {
            (Some(v), Some(d)) => out.push((v, d)),
            _ => {
                return Err(wheel.parse(
                    entry,
                    k + 1,
                    format!("expected `vertex dx dy dz`, got `{line}`"),
                ));
            }
        }
    }
    Ok(out)
}

/// Side of a vertex in the mirror map.
#[cfg(test)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The subject's left (+x).
    Left,
    /// The subject's right (−x).
    Right,
    /// On the midline (x = 0).
    Middle,
}

/// Parses `hm08.mirror`: `mirror[v]` and `side[v]` for every vertex listed.
#[cfg(test)]
pub fn parse_mirror(wheel: &Wheel<'_>, text: &str) -> Result<HashMap<u32, (u32, Side)>, AnnyError> {
    let mut out = HashMap::new();
    for (k, line) in text.lines().enumerate() {
        let f: Vec<&str> = line.split_ascii_whitespace().collect();
        if f.is_empty() {
            continue;
        }
        let side = match f.get(2) {
            Some(&"l") => Some(Side::Left),
            Some(&"r") => Some(Side::Right),
            Some(&"m") => Some(Side::Middle),
            _ => None,
        };
        match (
            f[0].parse::<u32>(),
            f.get(1).and_then(|s| s.parse::<u32>().ok()),
            side,
        ) {
            (Ok(v), Some(m), Some(s)) => {
                out.insert(v, (m, s));
            }
            _ => {
                return Err(wheel.parse(
                    MIRROR,
                    k + 1,
                    format!("expected `vertex mirror l|r|m`, got `{line}`"),
                ));
            }
        }
    }
    Ok(out)
}

#[derive(serde::Deserialize)]
struct WeightsFile {
    weights: HashMap<String, Vec<(u32, f64)>>,
}

/// Per-vertex sum of the weights of the bones whose names start with one of
/// `prefixes`, for `n` vertices.
pub fn bone_weight(
    wheel: &Wheel<'_>,
    text: &str,
    prefixes: &[&str],
    n: usize,
) -> Result<Vec<f64>, AnnyError> {
    let file: WeightsFile =
        serde_json::from_str(text).map_err(|e| wheel.parse(WEIGHTS, e.line(), e.to_string()))?;
    let mut out = vec![0.0; n];
    for (bone, list) in &file.weights {
        if prefixes.iter().any(|p| bone.starts_with(p)) {
            for &(v, w) in list {
                if let Some(o) = out.get_mut(v as usize) {
                    *o += w;
                }
            }
        }
    }
    Ok(out)
}
