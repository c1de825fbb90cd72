//! Which construction of the discrete landmark model to use.

use std::fmt;
use std::str::FromStr;

/// The two DLM constructions (see [`Dlm`](crate::Dlm)).
///
/// Serialised in snake case (`"paper"`, `"kendall"`), parsed and displayed the same way.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum DlmVariant {
    /// Eqs. 11–14 of the paper: benchmark at the nose tip, sum-of-norms scale,
    /// rotation removed by the nose frame, distance arccos of the normalised dot product.
    Paper,
    /// Kendall's shape space: centroid, Frobenius scale (the pre-shape), rotation
    /// removed by Procrustes alignment; distance the Kendall distance.
    ///
    /// The default: measured on the ground-truth benchmark (`kfm eval synthetic`),
    /// it has about 40 % less pose error than [`DlmVariant::Paper`] (see docs/measurements.md).
    #[default]
    Kendall,
}

impl DlmVariant {
    /// Both variants.
    pub const ALL: [DlmVariant; 2] = [DlmVariant::Paper, DlmVariant::Kendall];

    /// The name used in files and on the command line.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            DlmVariant::Paper => "paper",
            DlmVariant::Kendall => "kendall",
        }
    }
}

impl fmt::Display for DlmVariant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The error of parsing a [`DlmVariant`] from a string.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown DLM variant {0:?}: expected \"paper\" or \"kendall\"")]
pub struct ParseVariantError(pub String);

impl FromStr for DlmVariant {
    type Err = ParseVariantError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        DlmVariant::ALL
            .into_iter()
            .find(|v| v.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| ParseVariantError(s.to_owned()))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_through_str_and_serde() {
        for v in DlmVariant::ALL {
            assert_eq!(v.to_string().parse::<DlmVariant>(), Ok(v));
            let json = serde_json::to_string(&v).unwrap();
            assert_eq!(json, format!("\"{v}\""));
            assert_eq!(serde_json::from_str::<DlmVariant>(&json).unwrap(), v);
        }
        assert_eq!("Paper".parse::<DlmVariant>(), Ok(DlmVariant::Paper));
        let e = "procrustes".parse::<DlmVariant>().unwrap_err();
        assert!(e.to_string().contains("procrustes"), "{e}");
        assert_eq!(DlmVariant::default(), DlmVariant::Kendall);
    }
}
