//! The jaw outline: landmarks 0–16 on the silhouette at the fitted pose.
//!
//! Real detectors put the jaw points on the visible outline of the face, not on
//! fixed skin points. At yaw, on the side turned away from the camera, the
//! outline is no longer the jaw line but the cheek's silhouette, which lies
//! further towards the front of the face. Following eos's contour fitting (our
//! own formulation):
//!
//! * **Strips** (built once, on the mean neutral face): for each jaw point j
//!   off the midline (not the chin), the template vertices on its side within
//!   `band·IOD` of the *section plane* through the jaw vertex that holds the
//!   head's z axis and is normal to the jaw curve seen from the front
//!   (horizontal at the upper jaw, tilted towards the chin), up to
//!   `reach·|x_j|` inwards (towards the nose tip) and not behind the jaw by
//!   more than 0.1 IOD, off the nose (its landmarks' frontal bounding box
//!   widened by 0.08 IOD) and the eyes (0.1 IOD); binned by the inward
//!   distance, per bin the front-most vertex (largest z: the outer surface,
//!   not the inside of the mouth). Each strip is a cross-section of the cheek
//!   from the jaw point inwards.
//! * **Selection** (each iteration, at the current pose and shape): on the side
//!   turned away (`σ·v_x < 0` with `σ = sign x_j` and `v = Rᵀ e_z` the direction
//!   to the camera in the head frame), the candidate whose projection lies
//!   furthest along the image direction of the head's outward axis `σ·e_x` —
//!   the silhouette of that cross-section — replaces the fixed vertex when it
//!   is further out by more than a margin ([`crate::JawPick::Outermost`]);
//!   or ([`crate::JawPick::Nearest`], the fit's default) the candidate
//!   projecting nearest to the observed landmark, which follows an outline
//!   input and keeps fixed-vertex input on its vertex. On the side turned
//!   towards the camera and at yaw 0, the fixed jaw vertex is kept.
//! * **Weight**: a jaw point whose correspondence left its fixed vertex
//!   enters the fit's energy with weight `w_o²` ([`crate::FitOptions::outline_weight`],
//!   0.6: noise σ/w_o), `E = Σ_j w_j² |b_j − π(X_{c(j)})|² + priors`: where on
//!   the silhouette a detector puts the point, and how well a strip's discrete
//!   candidates follow it, is less certain than a skin point.

use crate::BasisOptions;
use dlm::LANDMARK_COUNT;

/// Jaw points 0–16 of the iBUG scheme.
pub const JAW_POINTS: usize = 17;

/// The candidate vertices (without the fixed vertex) of each jaw point, on the
/// mean neutral face `mesh` (see the module docs); `iod` is that face's 3D
/// outer inter-ocular distance, `options` gives the strip sizes
/// (`strip_candidates`, `strip_band_iod`, `strip_reach`). Used by the
/// bilinear model and by the classical baselines (crate `kfm-baselines`).
#[must_use]
pub fn build_strips(
    mesh: &[[f64; 3]],
    landmarks: &[u32; LANDMARK_COUNT],
    iod: f64,
    options: &BasisOptions,
) -> Vec<Vec<u32>> {
    let bins = options.strip_candidates;
    let at = |i: usize| mesh[landmarks[i] as usize];
    // The nose (27–35, frontal bounding box widened) and the eyes (36–47):
    // detectors never put the jaw there.
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for i in 27..36 {
        let p = at(i);
        for c in 0..2 {
            lo[c] = lo[c].min(p[c]);
            hi[c] = hi[c].max(p[c]);
        }
    }
    let widen = 0.08 * iod;
    let off_limits = |q: &[f64; 3]| {
        let nose = (0..2).all(|c| q[c] >= lo[c] - widen && q[c] <= hi[c] + widen);
        let eye = (36..48).any(|i| {
            let e = at(i);
            (e[0] - q[0]).hypot(e[1] - q[1]) < 0.1 * iod
        });
        nose || eye
    };
    let nose_tip = at(30);
    (0..JAW_POINTS)
        .map(|j| {
            let p = at(j);
            let ax = p[0].abs();
            if j == 8 || ax < 0.15 * iod {
                return Vec::new();
            }
            let side = p[0].signum();
            // The section plane: through p, holding the z axis, normal to the
            // jaw curve seen from the front; inward: towards the nose.
            let (a, b) = (at(j.saturating_sub(1)), at((j + 1).min(JAW_POINTS - 1)));
            let (tx, ty) = (b[0] - a[0], b[1] - a[1]);
            let tl = tx.hypot(ty);
            if !(tl > 0.0) {
                return Vec::new();
            }
            let n = [tx / tl, ty / tl];
            let mut o = [-n[1], n[0]];
            if o[0] * (nose_tip[0] - p[0]) + o[1] * (nose_tip[1] - p[1]) < 0.0 {
                o = [-o[0], -o[1]];
            }
            let reach = options.strip_reach * ax;
            let width = reach / bins as f64;
            let mut best: Vec<Option<(f64, u32)>> = vec![None; bins];
            for (v, q) in mesh.iter().enumerate() {
                let d = [q[0] - p[0], q[1] - p[1]];
                let u = o[0] * d[0] + o[1] * d[1];
                if v == landmarks[j] as usize
                    || (n[0] * d[0] + n[1] * d[1]).abs() > options.strip_band_iod * iod
                    || q[0] * side <= 0.0
                    || q[2] < p[2] - 0.1 * iod
                    || !(u > 0.0 && u < reach)
                    || off_limits(q)
                {
                    continue;
                }
                let k = ((u / width) as usize).min(bins - 1);
                if best[k].is_none_or(|(z, _)| q[2] > z) {
                    best[k] = Some((q[2], v as u32));
                }
            }
            // Next to the jaw vertex first.
            best.into_iter().flatten().map(|(_, v)| v).collect()
        })
        .collect()
}

/// Whether a jaw point's side of the face is turned away from the camera:
/// the head-frame x of its fixed vertex, `x_j`, and the x component `view_x`
/// of the direction to the camera have opposite signs (`σ·v_x < 0`, the
/// module docs' selection). Only these points leave their fixed vertex.
pub(crate) fn turned_away(x_j: f64, view_x: f64) -> bool {
    x_j.signum() * view_x < 0.0
}

/// The jaw correspondences (model rows) at a pose: see the module docs.
///
/// `x` holds the model at all rows (`3S`), `project` maps a head-frame point to
/// pixels, `view_x` is the x component of the direction to the camera in the
/// head frame, and `margin` (pixels) is how much further out a candidate must
/// project to replace the fixed vertex. `strips[j]` lists jaw point j's
/// candidate rows, its fixed landmark row `j` first; `observed` (the input
/// landmarks) selects [`crate::JawPick::Nearest`], `None` the outermost pick.
pub fn select(
    strips: &[Vec<usize>],
    x: &[f64],
    project: &dyn Fn([f64; 3]) -> [f64; 2],
    view_x: f64,
    margin: f64,
    observed: Option<&[[f64; 2]]>,
    out: &mut [usize; LANDMARK_COUNT],
) {
    let at = |r: usize| [x[3 * r], x[3 * r + 1], x[3 * r + 2]];
    for (j, strip) in strips.iter().enumerate() {
        out[j] = j;
        let Some(&fixed) = strip.first() else {
            continue;
        };
        let p = at(fixed);
        if !turned_away(p[0], view_x) {
            continue;
        }
        let side = p[0].signum();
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
        if let Some(b) = observed.and_then(|o| o.get(j)) {
            // Nearest: the candidate projecting closest to the observed point
            // (the fixed vertex unless another is closer by the margin).
            let dist = |r: usize| {
                let q = project(at(r));
                (q[0] - b[0]).hypot(q[1] - b[1])
            };
            let (mut best, mut best_d) = (fixed, dist(fixed) - margin);
            for &r in &strip[1..] {
                let d = dist(r);
                if d < best_d {
                    (best, best_d) = (r, d);
                }
            }
            out[j] = best;
            continue;
        }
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
