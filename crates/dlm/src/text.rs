//! Plain text: one point per line, as `np.savetxt` writes an (n, 2) or (n, 3) array.
//!
//! ```text
//! # 68 landmarks (x y)
//! 1.451748657226562500e+02 8.424772644042968750e+01
//! 146.028,93.991
//! …
//! ```
//!
//! Each line holds 2 numbers (`x y`) or 3 (`x y z`), separated by white space
//! or by commas (`np.savetxt(…, delimiter=",")`); every line of a file has
//! the same count. `#` starts a comment (numpy's header and footer lines),
//! blank lines are skipped. A table of fewer than
//! [`MIN_CONFIGURATION_POINTS`](crate::MIN_CONFIGURATION_POINTS) rows is not
//! taken for landmarks (the format is then unknown). Coordinates are read as
//! written (0-based pixels, or normalised — see [`crate::ReadOptions`]).

use crate::faces::Format;
use crate::input::{PointsBuilder, RawDocument};
use crate::{InputError, MIN_CONFIGURATION_POINTS};
use std::path::Path;

/// The data part of a line (before any `#`), trimmed.
fn data(line: &str) -> &str {
    line.split('#').next().unwrap_or_default().trim()
}

/// The fields of a data line: comma-separated when it has a comma, else
/// white-space-separated.
fn fields(line: &str) -> Vec<&str> {
    if line.contains(',') {
        line.split(',').map(str::trim).collect()
    } else {
        line.split_whitespace().collect()
    }
}

/// Whether the first data line is 2 or 3 numbers.
pub(crate) fn looks_like(text: &str) -> bool {
    let Some(first) = text.lines().map(data).find(|l| !l.is_empty()) else {
        return false;
    };
    let f = fields(first);
    (2..=3).contains(&f.len()) && f.iter().all(|t| t.parse::<f64>().is_ok())
}

pub(crate) fn parse(text: &str, origin: &Path) -> Result<RawDocument, InputError> {
    let syntax = |line: usize, problem: String| InputError::Text {
        path: origin.to_path_buf(),
        line,
        problem,
    };
    let mut points = PointsBuilder::default();
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = data(raw);
        if line.is_empty() {
            continue;
        }
        let f = fields(line);
        if !(2..=3).contains(&f.len()) {
            return Err(syntax(
                line_no,
                format!(
                    "a point line holds 2 or 3 numbers, found {} fields",
                    f.len()
                ),
            ));
        }
        let mut xyz = [0.0; 3];
        for (slot, token) in xyz.iter_mut().zip(&f) {
            if token.is_empty() {
                return Err(syntax(line_no, "an empty field".to_owned()));
            }
            *slot = token
                .parse()
                .map_err(|_| syntax(line_no, format!("{:?} is not a number", clip(token))))?;
        }
        points.push(xyz, f.len(), origin)?;
    }
    if points.len() < MIN_CONFIGURATION_POINTS {
        return Err(InputError::UnknownFormat {
            path: origin.to_path_buf(),
        });
    }
    Ok(RawDocument::single(Format::Text, points.finish(), false))
}

/// At most 40 characters of a field, for messages (on a char boundary).
pub(crate) fn clip(s: &str) -> &str {
    match s.char_indices().nth(40) {
        Some((at, _)) => &s[..at],
        None => s,
    }
}
