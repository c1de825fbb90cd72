//! Smooth weight functions of a point on the mean head, shared by the
//! identity and expression fields: all are `C¹`, take values in `[0, 1]` and
//! are localised on facial regions of the mean face.

use nalgebra::Vector3;

/// Hermite smoothstep from 0 at `e0` to 1 at `e1` (`e0 > e1` gives a falling step).
pub(crate) fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Axis-aligned Gaussian in the frontal (x, y) plane, restricted to the front
/// of the head (z > 0) so regions never leak to the back.
pub(crate) fn gauss2(p: &Vector3<f64>, c: [f64; 2], s: [f64; 2]) -> f64 {
    let q = ((p.x - c[0]) / s[0]).powi(2) + ((p.y - c[1]) / s[1]).powi(2);
    (-0.5 * q).exp() * smoothstep(0.0, 0.03, p.z)
}

/// The facial regions at one point.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Regions {
    /// Lower jaw (moves with the mandible): 1 below the mouth line, 0 above.
    pub jaw: f64,
    /// Whole mouth.
    pub mouth: f64,
    /// Upper lip.
    pub upper_lip: f64,
    /// Lower lip.
    pub lower_lip: f64,
    /// Mouth corners (both), with `side` = sign of x.
    pub corners: f64,
    /// Cheeks (both).
    pub cheeks: f64,
    /// Brows (both).
    pub brows: f64,
    /// Inner brows (both).
    pub inner_brows: f64,
    /// Upper eyelids (both).
    pub upper_lids: f64,
    /// Chin.
    pub chin: f64,
    /// Nostrils (both).
    pub nostrils: f64,
    /// Nose.
    pub nose: f64,
    /// Eyes (both, wider than the lids).
    pub eyes: f64,
    /// Forehead.
    pub forehead: f64,
    /// −1 on the subject's right (x < 0), +1 on the left, 0 on the midline.
    pub side: f64,
}

impl Regions {
    /// The region weights at point `p` of the mean head.
    pub(crate) fn at(p: &Vector3<f64>) -> Self {
        let ax = p.x.abs();
        // A smooth sign, 0 on the midline, so that left/right motions are
        // exactly mirror-symmetric and continuous across it.
        let side = (p.x / 0.004).tanh();
        let both = |c: [f64; 2], s: [f64; 2]| gauss2(p, [-c[0], c[1]], s) + gauss2(p, c, s);
        // The mouth line (between the inner lips) rises towards the jaw hinge
        // beyond the mouth corners; the jaw region is everything below it on
        // the front of the head, with a sharp step between the lips (a mouth
        // opening) and a broad one over the cheeks (stretching skin).
        let beyond = (ax - 0.022).max(0.0);
        let line = -0.0622 + 0.6 * beyond;
        let half = 0.0018 + 0.4 * beyond;
        let below = smoothstep(line + half, line - half, p.y);
        let jaw = below * smoothstep(-0.01, 0.03, p.z);
        let mouth = gauss2(p, [0.0, -0.063], [0.028, 0.016]);
        let lips = gauss2(p, [0.0, -0.063], [0.022, 0.014]);
        let lid_band = smoothstep(0.0105, 0.0135, p.y) * smoothstep(0.028, 0.017, p.y);
        Self {
            jaw,
            mouth,
            upper_lip: lips * (1.0 - below),
            lower_lip: lips * below,
            corners: both([0.026, -0.062], [0.011, 0.011]),
            cheeks: both([0.045, -0.040], [0.017, 0.018]),
            brows: both([0.035, 0.039], [0.019, 0.008]),
            inner_brows: both([0.015, 0.037], [0.009, 0.007]),
            upper_lids: both([0.032, 0.012], [0.011, 0.02]) * lid_band,
            chin: gauss2(p, [0.0, -0.097], [0.024, 0.014]),
            nostrils: both([0.016, -0.037], [0.007, 0.006]),
            nose: gauss2(p, [0.0, -0.015], [0.012, 0.022]),
            eyes: both([0.032, 0.010], [0.015, 0.012]),
            forehead: gauss2(p, [0.0, 0.065], [0.05, 0.02]),
            side,
        }
    }
}
