//! The new expression weights: settings, the base they start from, the
//! neutral weight that keeps the sum.
//!
//! # The rule
//! A fit's expression weights β weigh whole template meshes (`model::Fit`):
//! `M(α, β) = Σ_i Σ_e α_i β_e V_{i,e}`, so their sum S₀ = Σ_e β_e fixes the
//! face's scale (S₀ = 1 for every method but the `bilinear` baseline). An edit
//! keeps S₀: with n the neutral expression,
//!
//! ```text
//! β'_e = b_e      for every e ≠ n not set,    β'_e = w_e   for every e set,
//! β'_n = S₀ − Σ_{e ≠ n} β'_e                  (unless n is set: then Σ β' must be S₀)
//! ```
//!
//! where the base b is the neutral expression (b = S₀ δ_n, the default: the
//! settings *are* the new expression), the fit's own weights
//! ([`Base::Fitted`]: the settings change only the weights they name) or
//! another face's ([`Base::Other`]). `smile=0.8` on any face is then "80 %
//! smile, 20 % neutral", the paper's change of the expression record
//! (Section 6.5) in the weights the record ends at.

use crate::EditError;
use serde::Serialize;
use std::fmt;
use std::str::FromStr;

/// The largest weight a setting may give (an expression 10 times over is no face).
pub const MAX_WEIGHT: f64 = 10.0;

/// An expression, by name or by index.
#[derive(Debug, Clone, PartialEq)]
pub enum ExpressionRef {
    /// By name: compared ignoring case, with `_`, `-` and spaces alike
    /// (`mouth_stretch` is `mouth stretch`).
    Name(String),
    /// By 0-based index into the template's expressions.
    Index(usize),
}

/// One `--set NAME=WEIGHT` (or `INDEX=WEIGHT`).
#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    /// The setting as given (for messages).
    pub text: String,
    /// The expression.
    pub expression: ExpressionRef,
    /// Its new weight (checked against `[0, MAX_WEIGHT]` when applied).
    pub weight: f64,
}

impl FromStr for Setting {
    type Err = EditError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = |reason: &str| EditError::Setting {
            setting: s.to_owned(),
            reason: reason.to_owned(),
        };
        let (name, weight) = s
            .rsplit_once('=')
            .ok_or_else(|| bad("expected NAME=WEIGHT or INDEX=WEIGHT, e.g. smile=0.8"))?;
        let name = name.trim();
        if name.is_empty() {
            return Err(bad("no expression name or index before `=`"));
        }
        let weight: f64 = weight
            .trim()
            .parse()
            .map_err(|_| bad(&format!("`{}` is not a number", weight.trim())))?;
        let expression = if name.bytes().all(|b| b.is_ascii_digit()) {
            ExpressionRef::Index(
                name.parse()
                    .map_err(|_| bad(&format!("index `{name}` is too large")))?,
            )
        } else {
            ExpressionRef::Name(name.to_owned())
        };
        Ok(Self {
            text: s.to_owned(),
            expression,
            weight,
        })
    }
}

/// What the new expression starts from (module docs).
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Base {
    /// The neutral expression: the settings are the whole new expression.
    #[default]
    Neutral,
    /// The fit's own expression weights: the settings change only what they name.
    Fitted,
    /// Another face's expression weights (`--expression-of`), with the
    /// report they come from (for the edit's record).
    Other {
        /// The report they were read from.
        source: std::path::PathBuf,
        /// Its expression weights.
        weights: Vec<f64>,
    },
}

impl fmt::Display for Base {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Neutral => f.write_str("neutral"),
            Self::Fitted => f.write_str("fitted"),
            Self::Other { source, .. } => write!(f, "expression of {}", source.display()),
        }
    }
}

/// An expression edit: a base and settings on top of it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ExpressionEdit {
    /// Where the weights start.
    pub base: Base,
    /// The weights set, in order.
    pub settings: Vec<Setting>,
}

/// One weight the edit changed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WeightChange {
    /// Expression index.
    pub index: usize,
    /// Expression name.
    pub name: String,
    /// The fit's weight.
    pub old: f64,
    /// The edited weight.
    pub new: f64,
}

/// `name` with case folded and `_`, `-`, spaces made alike.
fn normalised(name: &str) -> String {
    name.trim()
        .chars()
        .map(|c| match c {
            '_' | '-' => ' ',
            c => c.to_ascii_lowercase(),
        })
        .collect::<String>()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

/// The index of the neutral expression: the one named `neutral`, else 0
/// (FaceWarehouse's `pose_0`, the synthetic templates' first).
#[must_use]
pub fn neutral_index(names: &[String]) -> usize {
    names
        .iter()
        .position(|n| normalised(n) == "neutral")
        .unwrap_or(0)
}

/// Whether two lists of expression names are the same (as settings compare them).
#[must_use]
pub fn same_expressions(a: &[String], b: &[String]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| normalised(x) == normalised(y))
}

/// The index a reference names in `names`.
///
/// # Errors
/// [`EditError::UnknownExpression`], [`EditError::IndexOutOfRange`].
pub fn resolve(setting: &Setting, names: &[String], template: &str) -> Result<usize, EditError> {
    match &setting.expression {
        ExpressionRef::Index(i) if *i < names.len() => Ok(*i),
        ExpressionRef::Index(i) => Err(EditError::IndexOutOfRange {
            setting: setting.text.clone(),
            index: *i,
            template: template.to_owned(),
            count: names.len(),
        }),
        ExpressionRef::Name(name) => {
            let key = normalised(name);
            names
                .iter()
                .position(|n| normalised(n) == key)
                .ok_or_else(|| EditError::UnknownExpression {
                    setting: setting.text.clone(),
                    name: name.clone(),
                    template: template.to_owned(),
                    known: names.join(", "),
                })
        }
    }
}

/// The edited weights of a fit with expression weights `fitted` named
/// `names` (module docs), and what changed (every weight whose value differs).
///
/// # Errors
/// The settings' errors ([`resolve`], [`EditError::BadWeight`],
/// [`EditError::DuplicateSetting`]); [`EditError::WeightSum`] when the
/// neutral weight is set and the weights do not sum to the fit's sum (to 1e-6).
pub fn edited_weights(
    fitted: &[f64],
    names: &[String],
    template: &str,
    edit: &ExpressionEdit,
) -> Result<(Vec<f64>, Vec<WeightChange>), EditError> {
    let ne = fitted.len();
    let n = neutral_index(names);
    let total: f64 = fitted.iter().sum();
    let mut beta = match &edit.base {
        Base::Fitted => fitted.to_vec(),
        Base::Other { weights, .. } => weights.clone(),
        Base::Neutral => {
            let mut b = vec![0.0; ne];
            if let Some(x) = b.get_mut(n) {
                *x = total;
            }
            b
        }
    };
    let mut set_by: Vec<Option<&Setting>> = vec![None; ne];
    for s in &edit.settings {
        let e = resolve(s, names, template)?;
        if !(s.weight.is_finite() && (0.0..=MAX_WEIGHT).contains(&s.weight)) {
            return Err(EditError::BadWeight {
                setting: s.text.clone(),
                weight: s.weight,
            });
        }
        if let Some(first) = set_by[e] {
            return Err(EditError::DuplicateSetting {
                first: first.text.clone(),
                second: s.text.clone(),
                index: e,
                name: names.get(e).cloned().unwrap_or_default(),
            });
        }
        set_by[e] = Some(s);
        beta[e] = s.weight;
    }
    if ne > 0 {
        if set_by[n].is_some() {
            let sum: f64 = beta.iter().sum();
            if (sum - total).abs() > 1e-6 * total.abs().max(1.0) {
                return Err(EditError::WeightSum {
                    sum,
                    expected: total,
                    neutral: names.get(n).cloned().unwrap_or_else(|| format!("{n}")),
                });
            }
        } else if !(matches!(edit.base, Base::Fitted) && edit.settings.is_empty()) {
            let rest: f64 = beta
                .iter()
                .enumerate()
                .filter(|&(e, _)| e != n)
                .map(|(_, b)| b)
                .sum();
            beta[n] = total - rest;
        }
    }
    let changes = fitted
        .iter()
        .zip(&beta)
        .enumerate()
        .filter(|&(_, (a, b))| a != b)
        .map(|(index, (&old, &new))| WeightChange {
            index,
            name: names.get(index).cloned().unwrap_or_default(),
            old,
            new,
        })
        .collect();
    Ok((beta, changes))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names() -> Vec<String> {
        ["neutral", "mouth stretch", "smile", "brow_raiser"]
            .map(String::from)
            .to_vec()
    }

    fn edit(base: Base, settings: &[&str]) -> ExpressionEdit {
        ExpressionEdit {
            base,
            settings: settings.iter().map(|s| s.parse().unwrap()).collect(),
        }
    }

    #[test]
    fn settings_parse_names_and_indices() {
        let s: Setting = "mouth_stretch = 0.25".parse().unwrap();
        assert_eq!(s.expression, ExpressionRef::Name("mouth_stretch".into()));
        assert_eq!(s.weight, 0.25);
        let s: Setting = "2=1".parse().unwrap();
        assert_eq!(s.expression, ExpressionRef::Index(2));
        for bad in ["smile", "=0.3", "smile=x", "smile="] {
            assert!(matches!(
                bad.parse::<Setting>(),
                Err(EditError::Setting { .. })
            ));
        }
        // NaN parses as a number; the range check refuses it later.
        assert!("smile=NaN".parse::<Setting>().unwrap().weight.is_nan());
    }

    #[test]
    fn the_settings_are_the_new_expression_and_neutral_makes_up_the_sum() {
        let fitted = [-0.3, 0.2, 0.1, 1.0];
        let (b, changes) =
            edited_weights(&fitted, &names(), "t", &edit(Base::Neutral, &["smile=0.8"])).unwrap();
        assert_eq!(b[1..], [0.0, 0.8, 0.0]);
        assert!((b[0] - 0.2).abs() < 1e-15);
        assert_eq!(changes.len(), 4);
        assert_eq!(changes[2].name, "smile");
        assert_eq!((changes[2].old, changes[2].new), (0.1, 0.8));
        // Names match ignoring case, `_`, `-` and spaces.
        let (b2, _) = edited_weights(
            &fitted,
            &names(),
            "t",
            &edit(Base::Neutral, &["Smile=0.8", "NEUTRAL=0.2"]),
        )
        .unwrap();
        assert!((b2[0] - 0.2).abs() < 1e-15 && b2[2] == 0.8);
        let (b3, _) = edited_weights(
            &fitted,
            &names(),
            "t",
            &edit(Base::Neutral, &["brow raiser=0.5"]),
        )
        .unwrap();
        assert_eq!(b3, vec![0.5, 0.0, 0.0, 0.5]);
    }

    #[test]
    fn the_fitted_base_changes_only_what_is_named() {
        let fitted = [-0.3, 0.2, 0.1, 1.0];
        let (b, changes) =
            edited_weights(&fitted, &names(), "t", &edit(Base::Fitted, &["1=0.5"])).unwrap();
        assert_eq!(b[1], 0.5);
        assert_eq!(b[2..], fitted[2..]);
        assert!((b.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        assert_eq!(changes.len(), 2);
        // Nothing set: the fitted weights exactly, no change.
        let (b, changes) =
            edited_weights(&fitted, &names(), "t", &edit(Base::Fitted, &[])).unwrap();
        assert_eq!(b, fitted.to_vec());
        assert!(changes.is_empty());
    }

    #[test]
    fn setting_the_fitted_weights_back_gives_the_fit() {
        let fitted = [-0.3, 0.2, 0.1, 1.0];
        let (b, changes) = edited_weights(
            &fitted,
            &names(),
            "t",
            &edit(Base::Neutral, &["1=0.2", "2=0.1", "3=1"]),
        )
        .unwrap();
        assert!(b.iter().zip(&fitted).all(|(x, y)| (x - y).abs() < 1e-15));
        assert!(changes.iter().all(|c| (c.old - c.new).abs() < 1e-15));
    }

    #[test]
    fn bad_settings_are_refused() {
        let f = [1.0, 0.0, 0.0, 0.0];
        let run = |s: &[&str]| edited_weights(&f, &names(), "t", &edit(Base::Neutral, s));
        assert!(
            matches!(run(&["frown=1"]), Err(EditError::UnknownExpression { known, .. }) if known.contains("smile"))
        );
        assert!(matches!(
            run(&["4=1"]),
            Err(EditError::IndexOutOfRange {
                index: 4,
                count: 4,
                ..
            })
        ));
        assert!(matches!(
            run(&["smile=-0.1"]),
            Err(EditError::BadWeight { .. })
        ));
        assert!(matches!(
            run(&["smile=nan"]),
            Err(EditError::BadWeight { .. })
        ));
        assert!(matches!(
            run(&["smile=inf"]),
            Err(EditError::BadWeight { .. })
        ));
        assert!(matches!(
            run(&["smile=11"]),
            Err(EditError::BadWeight { .. })
        ));
        assert!(matches!(
            run(&["smile=0.5", "2=0.4"]),
            Err(EditError::DuplicateSetting { index: 2, .. })
        ));
        assert!(matches!(
            run(&["smile=0.5", "neutral=0.2"]),
            Err(EditError::WeightSum { .. })
        ));
    }

    #[test]
    fn the_neutral_is_found_by_name_else_first() {
        assert_eq!(neutral_index(&names()), 0);
        let other = ["a", "Neutral", "b"].map(String::from);
        assert_eq!(neutral_index(&other), 1);
        let none = ["pose_0", "pose_1"].map(String::from);
        assert_eq!(neutral_index(&none), 0);
    }

    proptest::proptest! {
        /// Whatever is set, the edited weights keep the fit's sum, and the
        /// weights set are as given.
        #[test]
        fn edits_keep_the_sum(
            fitted in proptest::collection::vec(-1.0f64..1.0, 4),
            w in proptest::collection::vec(0.0f64..2.0, 3),
            keep in proptest::bool::ANY,
        ) {
            let settings: Vec<String> = w.iter().enumerate().map(|(k, x)| format!("{}={x}", k + 1)).collect();
            let refs: Vec<&str> = settings.iter().map(String::as_str).collect();
            let base = if keep { Base::Fitted } else { Base::Neutral };
            let (b, _) = edited_weights(&fitted, &names(), "t", &edit(base, &refs)).unwrap();
            let (s0, s1) = (fitted.iter().sum::<f64>(), b.iter().sum::<f64>());
            proptest::prop_assert!((s0 - s1).abs() < 1e-12);
            for (k, x) in w.iter().enumerate() {
                proptest::prop_assert_eq!(b[k + 1], *x);
            }
        }
    }
}
