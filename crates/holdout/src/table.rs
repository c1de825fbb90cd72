//! Summaries of scores per method, jaw variant and yaw range.

use crate::generator::Jaw;
use crate::metrics::{FrameOffset, Score};
use serde::{Deserialize, Serialize};
use std::fmt;

/// A row's yaw range: its name and membership test.
type YawBin = (&'static str, fn(f64) -> bool);

/// The yaw split of the table, degrees: `|yaw| ≤ 30°` against `> 30°`.
pub const YAW_SPLIT_DEG: f64 = 30.0;

/// Median and 90th percentile (linear interpolation between order statistics).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The median.
    pub median: f64,
    /// The 90th percentile.
    pub p90: f64,
}

impl Summary {
    /// The summary of `values`; `None` when empty.
    #[must_use]
    pub fn of(values: &[f64]) -> Option<Self> {
        let mut v = values.to_vec();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        Some(Self {
            median: quantile(&v, 0.5),
            p90: quantile(&v, 0.9),
        })
    }
}

#[allow(
    clippy::cast_precision_loss,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss
)]
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// One line of the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// The method's name.
    pub method: String,
    /// The jaw variant.
    pub jaw: Jaw,
    /// `"all"`, `"|yaw| ≤ 30°"` or `"|yaw| > 30°"`.
    pub yaw: String,
    /// Faces in the row.
    pub faces: usize,
    /// Pose error, degrees.
    pub pose_deg: Summary,
    /// 3D landmark error / 3D IOD.
    pub landmark_3d: Summary,
    /// 2D NME.
    pub nme: Summary,
    /// Fit time, milliseconds, when measured.
    pub millis: Option<Summary>,
}

/// The hold-out results of one or more methods.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Table {
    /// The rows, in the order added.
    pub rows: Vec<Row>,
    /// Each method's frame offset (see [`FrameOffset`]).
    pub offsets: Vec<(String, FrameOffset)>,
}

impl Table {
    /// An empty table.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a method's rows: for each jaw variant present, `|yaw| ≤ 30°`,
    /// `|yaw| > 30°` and all faces (empty groups are left out).
    pub fn add(&mut self, method: &str, offset: FrameOffset, scores: &[Score]) {
        self.offsets.push((method.to_string(), offset));
        let bins: [YawBin; 3] = [
            ("|yaw| ≤ 30°", |y| y.abs() <= YAW_SPLIT_DEG),
            ("|yaw| > 30°", |y| y.abs() > YAW_SPLIT_DEG),
            ("all", |_| true),
        ];
        for jaw in Jaw::ALL {
            for (name, keep) in bins {
                let s: Vec<&Score> = scores
                    .iter()
                    .filter(|s| s.jaw == jaw && keep(s.yaw_deg))
                    .collect();
                let of =
                    |f: fn(&Score) -> f64| Summary::of(&s.iter().map(|x| f(x)).collect::<Vec<_>>());
                let (Some(pose_deg), Some(landmark_3d), Some(nme)) =
                    (of(|x| x.pose_deg), of(|x| x.landmark_3d), of(|x| x.nme))
                else {
                    continue;
                };
                let times: Vec<f64> = s.iter().filter_map(|x| x.millis).collect();
                self.rows.push(Row {
                    method: method.to_string(),
                    jaw,
                    yaw: name.to_string(),
                    faces: s.len(),
                    pose_deg,
                    landmark_3d,
                    nme,
                    millis: if times.len() == s.len() {
                        Summary::of(&times)
                    } else {
                        None
                    },
                });
            }
        }
    }

    /// The table as markdown (also what `Display` prints).
    #[must_use]
    pub fn to_markdown(&self) -> String {
        self.to_string()
    }

    /// The table as pretty JSON.
    ///
    /// # Errors
    /// Never in practice (non-finite numbers become `null`).
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string_pretty(self)
    }
}

/// A markdown table cell: `|` escaped as `\|`, so that a label such as
/// `|yaw| ≤ 30°` stays one cell (renderers show it unescaped) and the
/// table's columns stay countable by tools that split on `|`.
#[must_use]
pub fn markdown_cell(text: &str) -> std::borrow::Cow<'_, str> {
    if text.contains('|') {
        std::borrow::Cow::Owned(text.replace('|', "\\|"))
    } else {
        std::borrow::Cow::Borrowed(text)
    }
}

impl fmt::Display for Table {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "| method | jaw | yaw | faces | pose ° median | pose ° p90 | 3D err median | 3D err p90 | 2D NME median | 2D NME p90 | ms median |"
        )?;
        writeln!(f, "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")?;
        for r in &self.rows {
            let ms = r
                .millis
                .map_or_else(|| "–".to_string(), |m| format!("{:.2}", m.median));
            writeln!(
                f,
                "| {} | {} | {} | {} | {:.2} | {:.2} | {:.2} % | {:.2} % | {:.2} % | {:.2} % | {ms} |",
                markdown_cell(&r.method),
                r.jaw.name(),
                markdown_cell(&r.yaw),
                r.faces,
                r.pose_deg.median,
                r.pose_deg.p90,
                100.0 * r.landmark_3d.median,
                100.0 * r.landmark_3d.p90,
                100.0 * r.nme.median,
                100.0 * r.nme.p90,
            )?;
        }
        if !self.offsets.is_empty() {
            let o: Vec<String> = self
                .offsets
                .iter()
                .map(|(m, o)| format!("{m} {:.2}° ({} frontal faces)", o.angle_deg, o.faces))
                .collect();
            writeln!(f, "\nFrame offsets removed: {}.", o.join(", "))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn score(face: usize, jaw: Jaw, yaw: f64, pose: f64) -> Score {
        Score {
            face,
            jaw,
            yaw_deg: yaw,
            perspective: face % 2 == 1,
            pose_deg: pose,
            landmark_3d: 0.01 * pose,
            nme: 0.02,
            millis: Some(1.5),
        }
    }

    #[test]
    fn quantiles_interpolate() {
        let s = Summary::of(&[4.0, 1.0, 3.0, 2.0, 5.0]).unwrap();
        assert_eq!(s.median, 3.0);
        assert!((s.p90 - 4.6).abs() < 1e-12);
        assert!(Summary::of(&[]).is_none());
    }

    #[test]
    fn rows_split_by_jaw_and_yaw_and_print_and_serialise() {
        let scores: Vec<Score> = (0..10)
            .flat_map(|k| {
                let yaw = -60.0 + 12.0 * k as f64;
                [
                    score(k, Jaw::Fixed, yaw, 1.0 + k as f64),
                    score(k, Jaw::Outline, yaw, 2.0),
                ]
            })
            .collect();
        let mut t = Table::new();
        t.add("m", FrameOffset::NONE, &scores);
        assert_eq!(t.rows.len(), 6);
        let small = &t.rows[0];
        assert_eq!((small.jaw, small.yaw.as_str()), (Jaw::Fixed, "|yaw| ≤ 30°"));
        // yaws −24, −12, 0, 12, 24 → faces 3…7, pose 4…8
        assert_eq!(small.faces, 5);
        assert_eq!(small.pose_deg.median, 6.0);
        assert_eq!(t.rows[2].faces, 10);
        let md = t.to_markdown();
        assert!(
            md.contains("| m | outline | \\|yaw\\| > 30° | 5 | 2.00 |"),
            "{md}"
        );
        // Every row has the header's columns: the `|` of `|yaw|` is escaped.
        let columns = |line: &str| line.replace("\\|", "").matches('|').count();
        let lines: Vec<&str> = md.lines().take_while(|l| l.starts_with('|')).collect();
        assert!(
            lines.iter().all(|l| columns(l) == columns(lines[0])),
            "{md}"
        );
        let back: Table = serde_json::from_str(&t.to_json().unwrap()).unwrap();
        assert_eq!(back, t);
    }
}
