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

/// The parts of `base.obj` kfm uses: the file as written (positions in
/// decimetres), by the one OBJ reader, [`crate::obj::parse_obj_file`].
pub type Obj = crate::obj::ObjFile;

/// Parses `base.obj`.
///
/// # Errors
/// [`AnnyError::Parse`] naming the line.
pub fn parse_obj(wheel: &Wheel<'_>, text: &str) -> Result<Obj, AnnyError> {
    crate::obj::parse_obj_file(text).map_err(|e| wheel.parse(BASE_OBJ, e.line, e.reason))
}

fn numbers<const N: usize>(fields: &mut std::str::SplitAsciiWhitespace<'_>) -> Option<[f64; N]> {
    let mut out = [0.0; N];
    for o in &mut out {
        *o = fields.next()?.parse().ok()?;
    }
    Some(out)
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

#[cfg(test)]
#[allow(clippy::unwrap_used)]
pub(crate) mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::io::Write;

    /// A zip archive (stored, uncompressed) holding `files`.
    pub(crate) fn zip_of(files: &[(&str, &[u8])]) -> Vec<u8> {
        let mut w = zip::ZipWriter::new(Cursor::new(Vec::new()));
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored);
        for (name, bytes) in files {
            w.start_file(*name, opts).unwrap();
            w.write_all(bytes).unwrap();
        }
        w.finish().unwrap().into_inner()
    }

    fn gzip(text: &str) -> Vec<u8> {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        e.write_all(text.as_bytes()).unwrap();
        e.finish().unwrap()
    }

    const QUAD_OBJ: &str = "# comment\ng body\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n\
                            f 1/1 2/2 3/3 4/4\ng helper-tongue\nf 1 2 3\n";

    #[test]
    fn reads_plain_and_gzipped_entries_and_names_missing_ones() {
        let bytes = zip_of(&[
            ("a/x.target", b"1 0.5 0 0\n"),
            ("a/y.target.gz", &gzip("# c\n2 0 1 0\n")),
        ]);
        let mut w = Wheel::open(&bytes, "w.whl".into()).unwrap();
        assert_eq!(
            w.names_under("a/"),
            vec!["a/x.target".to_string(), "a/y.target.gz".to_string()]
        );
        let t = w.text("a/y.target.gz").unwrap();
        assert_eq!(
            parse_target(&w, "a/y.target.gz", &t).unwrap(),
            vec![(2, [0.0, 1.0, 0.0])]
        );
        let err = w.text("a/missing.target").unwrap_err();
        assert!(
            err.to_string().contains("a/missing.target") && err.to_string().contains("w.whl"),
            "{err}"
        );
        let err = Wheel::open(b"not a zip", "bad.whl".into()).unwrap_err();
        assert!(err.to_string().contains("bad.whl"), "{err}");
    }

    #[test]
    fn parses_obj_groups_faces_and_uvs() {
        let bytes = zip_of(&[]);
        let w = Wheel::open(&bytes, "w".into()).unwrap();
        let obj = parse_obj(&w, QUAD_OBJ).unwrap();
        assert_eq!(obj.positions.len(), 4);
        assert_eq!(obj.texcoords.len(), 4);
        assert_eq!(
            obj.groups,
            vec!["body".to_string(), "helper-tongue".to_string()]
        );
        assert_eq!(obj.faces[0].vertices, vec![0, 1, 2, 3]);
        assert_eq!(obj.faces[0].uvs, vec![0, 1, 2, 3]);
        assert_eq!((obj.faces[0].group, obj.faces[1].group), (0, 1));
        let err = parse_obj(&w, "v 0 0 0\nf 1 2 3\n").unwrap_err();
        assert!(matches!(err, AnnyError::Parse { .. }), "{err}");
        let err = parse_obj(&w, "v 0 0\n").unwrap_err();
        assert!(matches!(err, AnnyError::Parse { line: 1, .. }), "{err}");
    }

    #[test]
    fn mirror_lines_parse_and_bad_ones_are_reported() {
        let bytes = zip_of(&[]);
        let w = Wheel::open(&bytes, "w".into()).unwrap();
        let m = parse_mirror(&w, "0 1 r\n1 0 l\n2 2 m\n").unwrap();
        assert_eq!(m[&0], (1, Side::Right));
        assert_eq!(m[&2], (2, Side::Middle));
        assert!(matches!(
            parse_mirror(&w, "0 1 r\n0 x\n"),
            Err(AnnyError::Parse { line: 2, .. })
        ));
    }

    #[test]
    fn bone_weights_sum_over_matching_prefixes() {
        let bytes = zip_of(&[]);
        let w = Wheel::open(&bytes, "w".into()).unwrap();
        let json = r#"{"weights": {"head": [[0, 0.5], [1, 1.0]], "jaw": [[0, 0.25]], "neck01": [[0, 0.25], [2, 1.0]]}}"#;
        let v = bone_weight(&w, json, &["head", "jaw"], 3).unwrap();
        assert_eq!(v, vec![0.75, 1.0, 0.0]);
        assert!(bone_weight(&w, "{", &["head"], 3).is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]
        #[test]
        fn targets_round_trip(entries in proptest::collection::vec((0u32..20_000, [-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0]), 0..40)) {
            let bytes = zip_of(&[]);
            let w = Wheel::open(&bytes, "w".into()).unwrap();
            let mut text = String::from("# a target\n\n");
            for (v, d) in &entries {
                text += &format!("{v} {} {} {}\n", d[0], d[1], d[2]);
            }
            prop_assert_eq!(parse_target(&w, "t", &text).unwrap(), entries);
        }

        #[test]
        fn a_bad_target_line_is_reported_with_its_number(good in 0usize..10) {
            let bytes = zip_of(&[]);
            let w = Wheel::open(&bytes, "w".into()).unwrap();
            let text = "1 0 0 0\n".repeat(good) + "1 0 zero 0\n";
            let err = parse_target(&w, "t.target", &text).unwrap_err();
            let ok = matches!(err, AnnyError::Parse { line, .. } if line == good + 1);
            prop_assert!(ok, "{}", err);
        }
    }
}
