//! How a classifier's labels compare with the truth: the confusion matrix
//! and the mean per-class accuracy (each class counts alike, whatever its
//! size).

use serde::{Deserialize, Serialize};
use std::fmt;

/// Counts of (true label, predicted label) over a set of faces.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Confusion {
    /// The labels, in row and column order.
    pub labels: Vec<String>,
    /// `counts[t][p]`: faces of true label `t` given label `p`.
    pub counts: Vec<Vec<usize>>,
}

impl Confusion {
    /// An empty matrix over `labels`.
    #[must_use]
    pub fn new<S: AsRef<str>>(labels: impl IntoIterator<Item = S>) -> Self {
        let labels: Vec<String> = labels.into_iter().map(|l| l.as_ref().to_owned()).collect();
        let n = labels.len();
        Self {
            labels,
            counts: vec![vec![0; n]; n],
        }
    }

    fn index(&self, label: &str) -> Option<usize> {
        self.labels.iter().position(|l| l == label)
    }

    /// Counts one face; `false` (and nothing counted) when a label is not
    /// one of the matrix's.
    pub fn add(&mut self, truth: &str, predicted: &str) -> bool {
        match (self.index(truth), self.index(predicted)) {
            (Some(t), Some(p)) => {
                self.counts[t][p] += 1;
                true
            }
            _ => false,
        }
    }

    /// Faces counted.
    #[must_use]
    pub fn total(&self) -> usize {
        self.counts.iter().flatten().sum()
    }

    /// Per true label, the fraction given that label; `None` for a label with no faces.
    #[must_use]
    #[allow(clippy::cast_precision_loss)]
    pub fn per_class_accuracy(&self) -> Vec<Option<f64>> {
        self.counts
            .iter()
            .enumerate()
            .map(|(t, row)| {
                let n: usize = row.iter().sum();
                (n > 0).then(|| row[t] as f64 / n as f64)
            })
            .collect()
    }

    /// The mean of [`Confusion::per_class_accuracy`] over the labels that have
    /// faces; `None` when none has.
    #[must_use]
    #[allow(clippy::cast_precision_loss)]
    pub fn mean_per_class_accuracy(&self) -> Option<f64> {
        let a: Vec<f64> = self.per_class_accuracy().into_iter().flatten().collect();
        (!a.is_empty()).then(|| a.iter().sum::<f64>() / a.len() as f64)
    }
}

impl fmt::Display for Confusion {
    /// A markdown table: one row per true label, one column per predicted
    /// label, then the row's accuracy.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "| true \\ given |")?;
        for l in &self.labels {
            write!(f, " {l} |")?;
        }
        writeln!(f, " accuracy |")?;
        writeln!(f, "|---|{}---|", "---|".repeat(self.labels.len()))?;
        for ((l, row), acc) in self
            .labels
            .iter()
            .zip(&self.counts)
            .zip(self.per_class_accuracy())
        {
            write!(f, "| {l} |")?;
            for c in row {
                write!(f, " {c} |")?;
            }
            match acc {
                Some(a) => writeln!(f, " {:.0} % |", 100.0 * a)?,
                None => writeln!(f, " – |")?,
            }
        }
        match self.mean_per_class_accuracy() {
            Some(a) => writeln!(
                f,
                "\nmean per-class accuracy {:.1} % ({} faces)",
                100.0 * a,
                self.total()
            ),
            None => writeln!(f, "\nno faces"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_class_counts_alike_whatever_its_size() {
        let mut c = Confusion::new(["a", "b"]);
        for _ in 0..9 {
            assert!(c.add("a", "a"));
        }
        assert!(c.add("a", "b"));
        assert!(c.add("b", "a"));
        assert!(c.add("b", "b"));
        assert!(!c.add("a", "z"));
        assert_eq!(c.total(), 12);
        assert_eq!(c.per_class_accuracy(), vec![Some(0.9), Some(0.5)]);
        assert!((c.mean_per_class_accuracy().unwrap() - 0.7).abs() < 1e-12);
        let table = c.to_string();
        assert!(table.contains("| a | 9 | 1 | 90 % |"), "{table}");
        assert!(table.contains("70.0 %"), "{table}");
    }

    #[test]
    fn a_label_without_faces_is_left_out_of_the_mean() {
        let mut c = Confusion::new(["a", "b", "c"]);
        c.add("a", "a");
        c.add("b", "a");
        assert_eq!(c.per_class_accuracy(), vec![Some(1.0), Some(0.0), None]);
        assert!((c.mean_per_class_accuracy().unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(Confusion::new(["x"]).mean_per_class_accuracy(), None);
    }
}
