//! Scalar helpers shared by the distance, geodesic and exponential maps.

/// The great-circle angle of a chord c on the unit sphere: 2·asin(c/2).
///
/// Exact at both ends, unlike acos of the inner product: for ρ ~ 1e-8, acos(1 − ρ²/2)
/// has lost all digits, the chord has not. c is clamped to 2 (rounding can push
/// it past).
#[inline]
pub(crate) fn chord_to_angle(chord: f64) -> f64 {
    2.0 * (0.5 * chord).min(1.0).asin()
}

/// sinc x = sin(x)/x, with its Taylor series near 0 (exact to rounding there).
#[inline]
pub(crate) fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-4 {
        let x2 = x * x;
        1.0 - x2 / 6.0 * (1.0 - x2 / 20.0)
    } else {
        x.sin() / x
    }
}

/// The weights (w_a, w_b) of Eq. 10, γ(t) = w_a·Z_a + w_b·Z_b, for arc θ.
///
/// w_a = sin((1−t)θ)/sin θ and w_b = sin(tθ)/sin θ, written as
/// w = t·sinc(tθ)/sinc θ so that θ → 0 continuously gives the linear limit
/// (1 − t, t) instead of 0/0. θ ∈ [0, π/2] here, where sinc θ ≥ 2/π.
#[inline]
pub(crate) fn slerp_weights(theta: f64, t: f64) -> (f64, f64) {
    let s = sinc(theta);
    let u = 1.0 - t;
    (u * sinc(u * theta) / s, t * sinc(t * theta) / s)
}
