//! The iBUG `.pts` format (300-W, Multi-PIE, Helen, LFPW annotations).
//!
//! ```text
//! version: 1
//! n_points: 68
//! {
//! 446.000 91.000
//! …
//! }
//! ```
//!
//! Header lines are `key: value` (only `n_points` is required and read; the
//! others, `version` included, are ignored). Each point line holds 2 (or, for
//! 3D annotations, 3) numbers. Coordinates are 1-based pixels — the centre of
//! the top-left pixel is (1, 1) — so x and y are shifted by −1 to the crate's
//! 0-based convention (by the reader, after the units are settled); z, when
//! present, is kept as written.

use crate::InputError;
use crate::faces::Format;
use crate::input::{PointsBuilder, RawDocument};
use crate::text::clip;
use std::path::Path;

enum State {
    Header,
    Points,
    Done,
}

pub(crate) fn parse(text: &str, origin: &Path) -> Result<RawDocument, InputError> {
    let syntax = |line: usize, problem: String| InputError::Pts {
        path: origin.to_path_buf(),
        line,
        problem,
    };
    let mut state = State::Header;
    let mut n_points: Option<usize> = None;
    let mut points = PointsBuilder::default();
    let mut last_line = 0;
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        last_line = line_no;
        let line = raw.trim();
        if line.is_empty() {
            continue;
        }
        match state {
            State::Header => {
                if line == "{" {
                    state = State::Points;
                    continue;
                }
                let Some((key, value)) = line.split_once(':') else {
                    return Err(syntax(
                        line_no,
                        format!(
                            "expected a \"key: value\" header line or \"{{\", found {:?}",
                            clip(line)
                        ),
                    ));
                };
                if key.trim().eq_ignore_ascii_case("n_points") {
                    let value = value.trim();
                    n_points = Some(value.parse().map_err(|_| {
                        syntax(
                            line_no,
                            format!("n_points must be a whole number, found {:?}", clip(value)),
                        )
                    })?);
                }
            }
            State::Points => {
                if line == "}" {
                    state = State::Done;
                    continue;
                }
                let mut xyz = [0.0; 3];
                let mut n = 0;
                for token in line.split_whitespace() {
                    if n == 3 {
                        return Err(syntax(
                            line_no,
                            "a point line holds 2 or 3 numbers, found more".to_owned(),
                        ));
                    }
                    xyz[n] = token.parse().map_err(|_| {
                        syntax(line_no, format!("{:?} is not a number", clip(token)))
                    })?;
                    n += 1;
                }
                if n < 2 {
                    return Err(syntax(
                        line_no,
                        format!("a point line holds 2 or 3 numbers, found {n}"),
                    ));
                }
                // Kept 1-based here; the reader shifts pixels to 0-based.
                points.push(xyz, n, origin)?;
            }
            State::Done => {
                return Err(syntax(
                    line_no,
                    format!("text after the closing \"}}\": {:?}", clip(line)),
                ));
            }
        }
    }
    match state {
        State::Header => {
            return Err(syntax(
                last_line.max(1),
                "no \"{\" opens the point list".to_owned(),
            ));
        }
        State::Points => {
            return Err(syntax(
                last_line,
                "no \"}\" closes the point list".to_owned(),
            ));
        }
        State::Done => {}
    }
    let Some(header) = n_points else {
        return Err(syntax(1, "no \"n_points:\" header".to_owned()));
    };
    let listed = points.len();
    if listed != header {
        return Err(InputError::PtsCount {
            path: origin.to_path_buf(),
            header,
            listed,
        });
    }
    Ok(RawDocument::single(Format::Pts, points.finish(), true))
}
