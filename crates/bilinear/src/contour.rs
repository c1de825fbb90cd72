//! The jaw outline: landmarks 0–16 on the silhouette at the fitted pose.
//!
//! Real detectors put the jaw points on the visible outline of the face, not on
//! fixed skin points. At yaw, on the side turned away from the camera, the
//! outline is no longer the jaw line but the cheek's silhouette, which lies
//! further towards the front of the face. Following eos's contour fitting (our
//! own formulation):
//!
//! * **Strips** (built once, on the mean neutral face): for each jaw point j
//!   off the midline, the template vertices in a horizontal band
//!   `|y − y_j| ≤ band·IOD` on its side, between `(1 − reach)·|x_j|` and `|x_j|`
//!   from the midline, binned by `|x|`; per bin the front-most vertex (largest
//!   z: the outer surface, not the inside of the mouth). Each strip is a
//!   horizontal cross-section of the cheek from the jaw point towards the nose.
//! * **Selection** (each iteration, at the current pose and shape): on the side
//!   turned away (`σ·v_x < 0` with `σ = sign x_j` and `v = Rᵀ e_z` the direction
//!   to the camera in the head frame), the candidate whose projection lies
//!   furthest along the image direction of the head's outward axis `σ·e_x` —
//!   the silhouette of that cross-section — replaces the fixed vertex when it
//!   is further out by more than a margin. On the side turned towards the
//!   camera and at yaw 0, the fixed jaw vertex is the outermost by
//!   construction and is kept.

use crate::BasisOptions;
use dlm::LANDMARK_COUNT;

/// Jaw points 0–16 of the iBUG scheme.
pub const JAW_POINTS: usize = 17;

/// The candidate vertices (without the fixed vertex) of each jaw point, on the
/// mean neutral face `mesh` (see the module docs).
pub(crate) fn build_strips(
    mesh: &[[f64; 3]],
    landmarks: &[u32; LANDMARK_COUNT],
    iod: f64,
    options: &BasisOptions,
) -> Vec<Vec<u32>> {
    let bins = options.strip_candidates;
    (0..JAW_POINTS)
        .map(|j| {
            let p = mesh[landmarks[j] as usize];
            let ax = p[0].abs();
            if ax < 0.15 * iod {
                return Vec::new();
            }
            let side = p[0].signum();
            let lo = (1.0 - options.strip_reach) * ax;
            let width = (ax - lo) / bins as f64;
            let mut best: Vec<Option<(f64, u32)>> = vec![None; bins];
            for (v, q) in mesh.iter().enumerate() {
                let qx = q[0] * side;
                if v == landmarks[j] as usize
                    || (q[1] - p[1]).abs() > options.strip_band_iod * iod
                    || qx < lo
                    || qx >= ax
                {
                    continue;
                }
                let b = (((qx - lo) / width) as usize).min(bins - 1);
                if best[b].is_none_or(|(z, _)| q[2] > z) {
                    best[b] = Some((q[2], v as u32));
                }
            }
            // Lateral (next to the jaw vertex) first.
            best.into_iter().rev().flatten().map(|(_, v)| v).collect()
        })
        .collect()
}

/// The jaw correspondences (model rows) at a pose: see the module docs.
///
/// `x` holds the model at all rows (`3S`), `project` maps a head-frame point to
/// pixels, `view_x` is the x component of the direction to the camera in the
/// head frame, and `margin` (pixels) is how much further out a candidate must
/// project to replace the fixed vertex.
pub(crate) fn select(
    strips: &[Vec<usize>],
    x: &[f64],
    project: &dyn Fn([f64; 3]) -> [f64; 2],
    view_x: f64,
    margin: f64,
    out: &mut [usize; LANDMARK_COUNT],
) {
    let at = |r: usize| [x[3 * r], x[3 * r + 1], x[3 * r + 2]];
    for (j, strip) in strips.iter().enumerate() {
        out[j] = j;
        let Some(&fixed) = strip.first() else {
            continue;
        };
        let p = at(fixed);
        let side = p[0].signum();
        if !(side * view_x < 0.0) {
            continue;
        }
        // The image direction of the outward head axis at this point.
        let step = 0.01;
        let p0 = project(p);
        let p1 = project([p[0] + side * step, p[1], p[2]]);
        let (dx, dy) = (p1[0] - p0[0], p1[1] - p0[1]);
        let len = dx.hypot(dy);
        if !(len > 0.0) {
            continue;
        }
        let (ux, uy) = (dx / len, dy / len);
        let out_of = |r: usize| {
            let q = project(at(r));
            ux * q[0] + uy * q[1]
        };
        let base = out_of(fixed);
        let (mut best, mut best_score) = (fixed, base + margin);
        for &r in &strip[1..] {
            let s = out_of(r);
            if s > best_score {
                (best, best_score) = (r, s);
            }
        }
        out[j] = best;
    }
}
