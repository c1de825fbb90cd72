//! Continuous search of the view direction: local maximisation of a smooth
//! score on the unit sphere.
//!
//! Newton's method in the chart `v(x) = (v₀ + x₁ t₁ + x₂ t₂)/|·|` around the current
//! view (t₁, t₂ a tangent basis), with the gradient and Hessian from central
//! differences (h = 10⁻⁴ rad: truncation ~h², rounding ~ε/h², both ≈ 10⁻⁸), a
//! step only when the score rises, and halving back to gradient ascent when the
//! Hessian is not negative definite. The score is smooth (cos²ρ or cos ρ, not
//! ρ), so Newton converges quadratically near the optimum.

use crate::pose::{Vec3, tangent_basis, unit};

/// Newton iterations of one rotation refinement after a path step (or a
/// refinement round).
pub(crate) const ROTATION_ITERATIONS: usize = 20;

/// Finite-difference step, radians.
const H: f64 = 1e-4;
/// Largest step per iteration, radians.
const MAX_STEP: f64 = 0.35;
/// Converged when a step is shorter than this, radians.
const STEP_TOLERANCE: f64 = 1e-9;

fn chart(v: Vec3, t1: Vec3, t2: Vec3, x: [f64; 2]) -> Vec3 {
    let p = v + (t1 * x[0] + t2 * x[1]);
    unit(p).unwrap_or(v)
}

/// Maximises `score` locally from `v0` (unit); returns the best view and its score.
/// At most `max_iterations` Newton iterations (each costs 9 score evaluations).
pub(crate) fn refine<F: Fn(Vec3) -> f64>(score: F, v0: Vec3, max_iterations: usize) -> (Vec3, f64) {
    let mut v = v0;
    let mut f0 = score(v);
    for _ in 0..max_iterations {
        let (t1, t2) = tangent_basis(v);
        let at = |x: f64, y: f64| score(chart(v, t1, t2, [x, y]));
        let (fp0, fm0, f0p, f0m) = (at(H, 0.0), at(-H, 0.0), at(0.0, H), at(0.0, -H));
        let (fpp, fpm, fmp, fmm) = (at(H, H), at(H, -H), at(-H, H), at(-H, -H));
        let g = [(fp0 - fm0) / (2.0 * H), (f0p - f0m) / (2.0 * H)];
        let h11 = (fp0 - 2.0 * f0 + fm0) / (H * H);
        let h22 = (f0p - 2.0 * f0 + f0m) / (H * H);
        let h12 = (fpp - fpm - fmp + fmm) / (4.0 * H * H);
        let det = h11 * h22 - h12 * h12;
        let gn = g[0].hypot(g[1]);
        if !gn.is_finite() || gn == 0.0 {
            break;
        }
        // Newton for a maximum needs H negative definite; otherwise ascend the gradient
        // with a step scaled by the largest curvature.
        let mut step = if h11 < 0.0 && det > 0.0 {
            [
                -(h22 * g[0] - h12 * g[1]) / det,
                -(-h12 * g[0] + h11 * g[1]) / det,
            ]
        } else {
            let curv = h11.abs().max(h22.abs()).max(h12.abs()).max(1e-3);
            [g[0] / curv, g[1] / curv]
        };
        let len = step[0].hypot(step[1]);
        if len > MAX_STEP {
            step = [step[0] * MAX_STEP / len, step[1] * MAX_STEP / len];
        }
        let mut moved = false;
        for _ in 0..30 {
            let cand = chart(v, t1, t2, step);
            let fc = score(cand);
            if fc > f0 {
                v = cand;
                f0 = fc;
                moved = true;
                break;
            }
            step = [step[0] * 0.5, step[1] * 0.5];
            if step[0].hypot(step[1]) < STEP_TOLERANCE {
                break;
            }
        }
        if !moved || step[0].hypot(step[1]) < STEP_TOLERANCE {
            break;
        }
    }
    (v, f0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]
        /// A smooth score with a known maximum at `target` is found from 40° away.
        #[test]
        fn finds_the_maximum(tx in -0.5f64..0.5, ty in -0.5f64..0.5, dx in -0.5f64..0.5, dy in -0.5f64..0.5) {
            let target = unit(Vec3::new(tx, ty, -1.0)).unwrap();
            let start = unit(Vec3::new(tx + dx, ty + dy, -1.0)).unwrap();
            // An anisotropic smooth bump.
            let f = |v: Vec3| { let c = v.dot(&target); c * c * c - 0.1 * (v[0] - target[0]).powi(2) };
            let (v, s) = refine(f, start, 50);
            prop_assert!(s >= f(start));
            prop_assert!(v.dot(&target) > 1.0 - 1e-12, "{}", v.dot(&target));
        }
    }
}
