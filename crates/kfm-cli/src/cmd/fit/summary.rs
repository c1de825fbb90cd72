//! The summary at the end of a batch: counts, pose and expression distribution.

use std::collections::HashMap;

/// What the summary is built from.
#[derive(Debug, Default)]
pub struct Summary {
    /// Faces fitted and written.
    pub fitted: usize,
    /// Faces (or files) that failed.
    pub failed: usize,
    /// Faces the files list but give no landmarks for (OpenFace `success` 0).
    pub skipped: usize,
    /// Files whose outputs are named after their whole file name (another
    /// file of the batch has the same stem).
    pub renamed: Vec<String>,
    /// Faces `--reject-non-faces` refused (counted in `failed` too).
    pub rejected: Vec<String>,
    yaw: Vec<f64>,
    pitch: Vec<f64>,
    roll: Vec<f64>,
    dominant: HashMap<String, usize>,
}

impl Summary {
    /// Records a fitted face.
    pub fn add(&mut self, fit: &kfm::Fit) {
        self.fitted += 1;
        self.yaw.push(fit.pose.yaw_deg);
        self.pitch.push(fit.pose.pitch_deg);
        self.roll.push(fit.pose.roll_deg);
        let dominant = fit
            .expression_weights
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(&a.0)))
            .and_then(|(e, _)| fit.expression_names.get(e))
            .map_or("?", String::as_str);
        *self.dominant.entry(dominant.to_owned()).or_default() += 1;
    }

    /// The summary lines: what was done, then (with fitted faces) the pose
    /// distribution and the most frequent dominant expressions.
    pub fn lines(&self, into: &str) -> Vec<String> {
        let total = self.fitted + self.failed;
        let mut head = format!("kfm: fitted {} of {total} faces{into}", self.fitted);
        if self.failed > 0 {
            head.push_str(&format!(", {} failed", self.failed));
        }
        if self.skipped > 0 {
            head.push_str(&format!(
                ", {} skipped (no landmarks in the file)",
                self.skipped
            ));
        }
        let mut lines = vec![head];
        if !self.rejected.is_empty() {
            const SHOWN: usize = 10;
            let mut names: Vec<&str> = self
                .rejected
                .iter()
                .take(SHOWN)
                .map(String::as_str)
                .collect();
            if self.rejected.len() > SHOWN {
                names.push("…");
            }
            lines.push(format!(
                "kfm: {} rejected by --reject-non-faces (not a face, or not the photo's): {}",
                self.rejected.len(),
                names.join(", "),
            ));
        }
        if !self.renamed.is_empty() {
            const SHOWN: usize = 3;
            let mut names: Vec<&str> = self
                .renamed
                .iter()
                .take(SHOWN)
                .map(String::as_str)
                .collect();
            if self.renamed.len() > SHOWN {
                names.push("…");
            }
            lines.push(format!(
                "kfm: {} files share a stem with another, so their outputs are named after the whole file name: {}",
                self.renamed.len(),
                names.join(", ")
            ));
        }
        if self.fitted == 0 {
            return lines;
        }
        let mut pose = String::from("kfm: pose (median, p10 to p90):");
        for (i, (name, values)) in [
            ("yaw", &self.yaw),
            ("pitch", &self.pitch),
            ("roll", &self.roll),
        ]
        .into_iter()
        .enumerate()
        {
            let mut v = values.clone();
            v.sort_by(f64::total_cmp);
            pose.push_str(&format!(
                "{} {name} {:.1}° ({:.1}° to {:.1}°)",
                if i == 0 { "" } else { "," },
                quantile(&v, 0.5),
                quantile(&v, 0.1),
                quantile(&v, 0.9)
            ));
        }
        lines.push(pose);
        let mut dominant: Vec<(&String, &usize)> = self.dominant.iter().collect();
        dominant.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
        let top: Vec<String> = dominant
            .iter()
            .take(5)
            .map(|(name, n)| format!("{name} {n}"))
            .collect();
        lines.push(format!(
            "kfm: dominant expressions (faces): {}{}",
            top.join(", "),
            if dominant.len() > 5 {
                format!(", {} others", dominant.len() - 5)
            } else {
                String::new()
            }
        ));
        lines
    }
}

/// The `q` quantile of sorted `v` (linear between order statistics).
fn quantile(v: &[f64], q: f64) -> f64 {
    match v.len() {
        0 => f64::NAN,
        n => {
            let x = q * (n - 1) as f64;
            let (lo, hi) = (x.floor() as usize, x.ceil() as usize);
            v[lo] + (v[hi] - v[lo]) * (x - lo as f64)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::quantile;

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let v = [0.0, 10.0, 20.0, 30.0, 40.0];
        assert_eq!(quantile(&v, 0.5), 20.0);
        assert_eq!(quantile(&v, 0.1), 4.0);
        assert_eq!(quantile(&v, 0.9), 36.0);
        assert_eq!(quantile(&[7.0], 0.9), 7.0);
        assert!(quantile(&[], 0.5).is_nan());
    }
}
