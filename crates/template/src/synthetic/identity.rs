//! The synthetic identities: a linear model of smooth, low-frequency shape
//! deformations, `I_g(q) = q + Σ_k g_k B_k(q)`, with seeded coefficients
//! `g_k ~ N(0, 1)` clamped to ±2.5 (identity 0 has `g = 0`: the mean face).
//!
//! The basis fields, each a few per cent of the face size at `g_k = 1`:
//! overall scale (3 %), face width (4 %), head height (3 %), depth (3 %), jaw
//! width (6 % of x on the lower face), nose protrusion (6 mm) and length
//! (4 mm), eye spacing (3 mm per eye), mouth width (12 % of x on the mouth),
//! chin (4 mm down, 5 mm forward), brow height (3 mm), cheek fullness (4 mm)
//! and lip thickness (1.5–2 mm).

use super::shape::{Regions, smoothstep};
use nalgebra::Vector3;

/// Number of basis fields.
pub(crate) const BASIS: usize = 13;

/// The basis fields `B_k(q)` at point `q`.
pub(crate) fn basis(q: &Vector3<f64>) -> [Vector3<f64>; BASIS] {
    let r = Regions::at(q);
    let v = Vector3::new;
    let lower = smoothstep(-0.02, -0.08, q.y);
    [
        q * 0.03,
        v(0.04 * q.x, 0.0, 0.0),
        v(0.0, 0.03 * q.y, 0.0),
        v(0.0, 0.0, 0.03 * q.z),
        v(0.06 * q.x * lower, 0.0, 0.0),
        v(0.0, 0.0, 0.006) * r.nose,
        v(0.0, -0.004, 0.0) * r.nose,
        v(0.003 * r.side, 0.0, 0.0) * r.eyes,
        v(0.12 * q.x, 0.0, 0.0) * r.mouth,
        v(0.0, -0.004, 0.005) * r.chin,
        v(0.0, 0.003, 0.001) * r.brows,
        v(0.004 * r.side, 0.0, 0.003) * r.cheeks,
        v(0.0, 0.0015, 0.001) * r.upper_lip + v(0.0, -0.002, 0.001) * r.lower_lip,
    ]
}
