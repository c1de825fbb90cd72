//! OpenFace 2.0 CSV output (`FeatureExtraction`, `FaceLandmarkVidMulti`, `FaceLandmarkImg`).
//!
//! ```text
//! frame, face_id, timestamp, confidence, success, gaze_0_x, …, x_0, …, x_67, y_0, …, y_67, X_0, …, AU45_c
//! 1, 0, 0, 0.98, 1, 0.961, …
//! ```
//!
//! One face per row. The header names the columns; OpenFace 2.0 writes them
//! `", "`-separated, so names are trimmed (as are fields, and one pair of
//! surrounding double quotes). The landmarks are the columns `x_0 … x_{n−1}`
//! and `y_0 … y_{n−1}` (n = 68 for OpenFace's model; names are case-sensitive:
//! `X_i`, `Y_i`, `Z_i` are OpenFace's 3D landmarks in millimetres, and
//! `eye_lmk_x_i` its eye landmarks, none of which are read). The columns
//! `frame`, `face_id` (or `face`, as `FaceLandmarkImg` names it), `timestamp`,
//! `confidence` and `success` are kept as the face's metadata when present.
//! A row whose `success` is 0 — OpenFace lost the face in that frame and
//! wrote zeros — is not an error: it is listed among the skipped faces.
//! Coordinates are 0-based pixels of the video frame or image.

use crate::InputError;
use crate::faces::{FaceInfo, Format, SkippedFace};
use crate::input::{RawDocument, RawFace, RawPoints};
use crate::text::clip;
use std::collections::HashMap;
use std::path::Path;

/// The fields of a CSV line, trimmed and unquoted.
fn fields(line: &str) -> impl Iterator<Item = &str> {
    line.split(',').map(|f| {
        let f = f.trim();
        f.strip_prefix('"')
            .and_then(|g| g.strip_suffix('"'))
            .unwrap_or(f)
            .trim()
    })
}

/// Whether the first line is a header with `x_0` and `y_0` columns.
pub(crate) fn looks_like(text: &str) -> bool {
    let Some(header) = text.lines().find(|l| !l.trim().is_empty()) else {
        return false;
    };
    let mut names = fields(header);
    let (mut x, mut y) = (false, false);
    for name in &mut names {
        x |= name == "x_0";
        y |= name == "y_0";
    }
    x && y
}

pub(crate) fn parse(text: &str, origin: &Path) -> Result<RawDocument, InputError> {
    let syntax = |line: usize, problem: String| InputError::Csv {
        path: origin.to_path_buf(),
        line,
        problem,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l))
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((header_line, header)) = lines.next() else {
        return Err(InputError::Empty {
            path: origin.to_path_buf(),
        });
    };
    let names: Vec<&str> = fields(header).collect();
    let mut column: HashMap<&str, usize> = HashMap::with_capacity(names.len());
    for (i, &name) in names.iter().enumerate() {
        column.entry(name).or_insert(i);
    }
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    while let Some(&x) = column.get(format!("x_{}", xs.len()).as_str()) {
        let Some(&y) = column.get(format!("y_{}", ys.len()).as_str()) else {
            return Err(syntax(
                header_line,
                format!("the header has a column x_{0} but no y_{0}", ys.len()),
            ));
        };
        xs.push(x);
        ys.push(y);
    }
    if xs.is_empty() {
        return Err(syntax(
            header_line,
            "no landmark columns x_0 and y_0 in the header (an OpenFace CSV has \
             frame, face_id, …, x_0 … x_67, y_0 … y_67, …)"
                .to_owned(),
        ));
    }
    let optional = |name: &str| column.get(name).copied();
    let frame = optional("frame");
    let face_id = optional("face_id").or_else(|| optional("face"));
    let timestamp = optional("timestamp");
    let confidence = optional("confidence");
    let success = optional("success");

    let mut faces = Vec::new();
    let mut skipped = Vec::new();
    for (index, (line_no, line)) in lines.enumerate() {
        let row: Vec<&str> = fields(line).collect();
        if row.len() != names.len() {
            return Err(syntax(
                line_no,
                format!(
                    "{} fields, but the header (line {header_line}) names {}",
                    row.len(),
                    names.len()
                ),
            ));
        }
        let number = |col: usize| -> Result<f64, InputError> {
            row[col].parse().map_err(|_| {
                syntax(
                    line_no,
                    format!("{}: {:?} is not a number", names[col], clip(row[col])),
                )
            })
        };
        let whole = |col: usize| -> Result<u64, InputError> {
            let v = number(col)?;
            if v.fract() == 0.0 && (0.0..=9.007_199_254_740_992e15).contains(&v) {
                // Exact: a whole number below 2^53.
                #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                Ok(v as u64)
            } else {
                Err(syntax(
                    line_no,
                    format!("{}: {:?} is not a whole number", names[col], clip(row[col])),
                ))
            }
        };
        let info = FaceInfo {
            index,
            line: Some(line_no),
            frame: frame.map(whole).transpose()?,
            face_id: face_id.map(whole).transpose()?,
            timestamp: timestamp.map(number).transpose()?,
            confidence: confidence.map(number).transpose()?,
            success: success.map(|c| number(c).map(|v| v != 0.0)).transpose()?,
            points_in_file: xs.len(),
        };
        if info.success == Some(false) {
            skipped.push(SkippedFace {
                info,
                reason: "OpenFace's success is 0 (it did not track a face in this frame)"
                    .to_owned(),
            });
            continue;
        }
        let mut points = Vec::with_capacity(xs.len());
        for (&x, &y) in xs.iter().zip(&ys) {
            points.push([number(x)?, number(y)?]);
        }
        faces.push(RawFace {
            info,
            points: RawPoints::Planar(points),
        });
    }
    Ok(RawDocument {
        format: Format::OpenFaceCsv,
        faces,
        skipped,
        image: None,
        one_based: false,
    })
}
