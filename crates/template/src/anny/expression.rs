//! The 20 expressions, after FaceWarehouse's list, as combinations of the 52
//! ARKit face units of `anny/data/faceunits01/targets/faceunits/`.
//!
//! A face unit is a `vertex dx dy dz` delta on the base mesh; expression `e`
//! adds `Σ weight · unit` on top of the identity (no correctives). ARKit's
//! `Left`/`Right` are the subject's sides (checked on the data: `jawLeft`
//! moves the chin towards +x, the subject's left), and so are
//! FaceWarehouse's "jaw left", "mouth left".

/// One expression: its name and its face units with weights in `[0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Expression {
    /// FaceWarehouse's name.
    pub name: &'static str,
    /// `(ARKit face unit, weight)`.
    pub units: &'static [(&'static str, f64)],
}

/// The 52 ARKit face units (file stems of the `.target` files), spelt as
/// ARKit's `ARFaceAnchor.BlendShapeLocation` raw values (`jawOpen`,
/// `mouthSmileLeft`, …), in alphabetical order.
pub const FACE_UNITS: [&str; 52] = [
    "browDownLeft",
    "browDownRight",
    "browInnerUp",
    "browOuterUpLeft",
    "browOuterUpRight",
    "cheekPuff",
    "cheekSquintLeft",
    "cheekSquintRight",
    "eyeBlinkLeft",
    "eyeBlinkRight",
    "eyeLookDownLeft",
    "eyeLookDownRight",
    "eyeLookInLeft",
    "eyeLookInRight",
    "eyeLookOutLeft",
    "eyeLookOutRight",
    "eyeLookUpLeft",
    "eyeLookUpRight",
    "eyeSquintLeft",
    "eyeSquintRight",
    "eyeWideLeft",
    "eyeWideRight",
    "jawForward",
    "jawLeft",
    "jawOpen",
    "jawRight",
    "mouthClose",
    "mouthDimpleLeft",
    "mouthDimpleRight",
    "mouthFrownLeft",
    "mouthFrownRight",
    "mouthFunnel",
    "mouthLeft",
    "mouthLowerDownLeft",
    "mouthLowerDownRight",
    "mouthPressLeft",
    "mouthPressRight",
    "mouthPucker",
    "mouthRight",
    "mouthRollLower",
    "mouthRollUpper",
    "mouthShrugLower",
    "mouthShrugUpper",
    "mouthSmileLeft",
    "mouthSmileRight",
    "mouthStretchLeft",
    "mouthStretchRight",
    "mouthUpperUpLeft",
    "mouthUpperUpRight",
    "noseSneerLeft",
    "noseSneerRight",
    "tongueOut",
];

macro_rules! both {
    ($unit:literal, $w:expr) => {
        [(concat!($unit, "Left"), $w), (concat!($unit, "Right"), $w)]
    };
}

const SMILE: [(&str, f64); 6] = {
    let [a, b] = both!("mouthSmile", 0.8);
    let [c, d] = both!("cheekSquint", 0.4);
    let [e, f] = both!("eyeSquint", 0.2);
    [a, b, c, d, e, f]
};
const ANGER: [(&str, f64); 10] = {
    let [a, b] = both!("browDown", 0.8);
    let [c, d] = both!("noseSneer", 0.5);
    let [e, f] = both!("mouthFrown", 0.5);
    let [g, h] = both!("mouthPress", 0.4);
    let [i, j] = both!("eyeSquint", 0.4);
    [a, b, c, d, e, f, g, h, i, j]
};
const SADNESS: [(&str, f64); 6] = {
    let [a, b] = both!("mouthFrown", 0.7);
    let [c, d] = both!("eyeSquint", 0.1);
    [("browInnerUp", 0.8), ("mouthShrugLower", 0.3), a, b, c, d]
};
const GRIN: [(&str, f64); 11] = {
    let [a, b] = both!("mouthSmile", 1.0);
    let [c, d] = both!("mouthUpperUp", 0.5);
    let [e, f] = both!("mouthLowerDown", 0.5);
    let [g, h] = both!("cheekSquint", 0.6);
    let [i, j] = both!("mouthStretch", 0.3);
    [("jawOpen", 0.25), a, b, c, d, e, f, g, h, i, j]
};
const BROW_RAISER: [(&str, f64); 5] = {
    let [a, b] = both!("browOuterUp", 0.9);
    let [c, d] = both!("eyeWide", 0.3);
    [("browInnerUp", 0.9), a, b, c, d]
};

/// FaceWarehouse's 20 expressions, in the order every kfm template uses; 0 is neutral.
pub const EXPRESSIONS: [Expression; 20] = [
    Expression {
        name: "neutral",
        units: &[],
    },
    Expression {
        name: "mouth stretch",
        units: &[
            ("jawOpen", 0.9),
            ("mouthStretchLeft", 0.3),
            ("mouthStretchRight", 0.3),
        ],
    },
    Expression {
        name: "smile",
        units: &SMILE,
    },
    Expression {
        name: "brow lower",
        units: &both!("browDown", 0.9),
    },
    Expression {
        name: "brow raiser",
        units: &BROW_RAISER,
    },
    Expression {
        name: "anger",
        units: &ANGER,
    },
    Expression {
        name: "jaw left",
        units: &[("jawLeft", 0.9)],
    },
    Expression {
        name: "jaw right",
        units: &[("jawRight", 0.9)],
    },
    Expression {
        name: "jaw forward",
        units: &[("jawForward", 0.9)],
    },
    Expression {
        name: "mouth left",
        units: &[("mouthLeft", 0.9)],
    },
    Expression {
        name: "mouth right",
        units: &[("mouthRight", 0.9)],
    },
    Expression {
        name: "dimpler",
        units: &both!("mouthDimple", 0.9),
    },
    Expression {
        name: "chin raiser",
        units: &[
            ("mouthShrugLower", 0.8),
            ("mouthShrugUpper", 0.3),
            ("mouthRollLower", 0.2),
        ],
    },
    Expression {
        name: "lip puckerer",
        units: &[("mouthPucker", 0.9)],
    },
    Expression {
        name: "lip funneler",
        units: &[("mouthFunnel", 0.9), ("jawOpen", 0.15)],
    },
    Expression {
        name: "sadness",
        units: &SADNESS,
    },
    Expression {
        name: "lip roll",
        units: &[("mouthRollLower", 0.9), ("mouthRollUpper", 0.9)],
    },
    Expression {
        name: "grin",
        units: &GRIN,
    },
    Expression {
        name: "cheek blowing",
        units: &[("cheekPuff", 1.0)],
    },
    Expression {
        name: "eyes closed",
        units: &both!("eyeBlink", 1.0),
    },
];

/// The ARKit blendshape coefficients of expression weights β of the default
/// template: every template expression `e` is `Σ_u w_eu · U_u` over the 52
/// face units ([`EXPRESSIONS`]), and a fitted face is `Σ_e β_e` of them, so
///
/// ```text
/// c_u = Σ_e β_e · w_eu          (u in FACE_UNITS order)
/// ```
///
/// reproduces the fitted expression exactly: `Σ_u c_u · U_u = Σ_e β_e · D_e`
/// with `D_e` the expression offsets the database was built from. Returns
/// `None` when `weights` does not have one weight per expression (20). The
/// coefficients are ARKit's only for meshes built from these units — the
/// default template; another template's expressions are meshes of their own
/// with no unit decomposition, so callers must not apply this to them.
#[must_use]
pub fn arkit_coefficients(weights: &[f64]) -> Option<[f64; 52]> {
    if weights.len() != EXPRESSIONS.len() {
        return None;
    }
    let mut c = [0.0; 52];
    for (e, &b) in EXPRESSIONS.iter().zip(weights) {
        for &(unit, w) in e.units {
            if let Some(k) = FACE_UNITS.iter().position(|u| *u == unit) {
                c[k] += b * w;
            }
        }
    }
    Some(c)
}

/// Entry of a face unit in the wheel.
#[must_use]
pub fn unit_entry(unit: &str) -> String {
    format!("{}{unit}.target", super::assets::FACE_UNITS)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn table_uses_only_known_units_with_sane_weights() {
        for e in &EXPRESSIONS {
            for (u, w) in e.units {
                assert!(FACE_UNITS.contains(u), "{}: unknown unit {u}", e.name);
                assert!(*w > 0.0 && *w <= 1.0, "{}: weight {w}", e.name);
            }
            let mut names: Vec<_> = e.units.iter().map(|u| u.0).collect();
            names.sort_unstable();
            names.dedup();
            assert_eq!(names.len(), e.units.len(), "{}: a unit twice", e.name);
        }
        assert!(EXPRESSIONS[0].units.is_empty());
        assert!(EXPRESSIONS[1..].iter().all(|e| !e.units.is_empty()));
    }

    #[test]
    fn arkit_coefficients_sum_the_unit_weights() {
        assert_eq!(arkit_coefficients(&[0.0; 19]), None);
        let mut beta = [0.0; 20];
        assert_eq!(arkit_coefficients(&beta), Some([0.0; 52]));
        // Half smile, half grin: mouthSmileLeft = 0.5 · 0.8 + 0.5 · 1.0.
        beta[2] = 0.5;
        beta[17] = 0.5;
        let c = arkit_coefficients(&beta).unwrap();
        let at = |name: &str| c[FACE_UNITS.iter().position(|u| *u == name).unwrap()];
        assert!((at("mouthSmileLeft") - 0.9).abs() < 1e-15);
        assert!((at("jawOpen") - 0.125).abs() < 1e-15);
        assert_eq!(at("browDownLeft"), 0.0);
        // Linear in β.
        let mut twice = beta;
        twice.iter_mut().for_each(|b| *b *= 2.0);
        let c2 = arkit_coefficients(&twice).unwrap();
        assert!(c.iter().zip(&c2).all(|(a, b)| (2.0 * a - b).abs() < 1e-15));
        let mut sorted = FACE_UNITS;
        sorted.sort_unstable();
        assert_eq!(sorted, FACE_UNITS);
    }

    #[test]
    fn names_are_facewarehouses_list() {
        let names: Vec<_> = EXPRESSIONS.iter().map(|e| e.name).collect();
        assert_eq!(names.len(), 20);
        assert_eq!(names[0], "neutral");
        assert_eq!(names[19], "eyes closed");
        let mut sorted = names.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), 20);
    }
}
