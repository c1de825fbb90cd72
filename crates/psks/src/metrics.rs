//! Metrics of a fit.

/// The Kendall distance between two planar configurations (pixels):
/// `ρ = 2·asin(|ẑ_a − e^{iφ} ẑ_b| / 2)` with the optimal φ, i.e. the chord form of
/// `arccos |⟨ẑ_a, ẑ_b⟩|` on pre-shapes ẑ (exact at both ends).
///
/// Returns `π/2` when either set has zero size.
#[must_use]
pub fn kendall_distance_2d(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    let n = a.len().min(b.len()) as f64;
    let mean = |v: &[[f64; 2]]| {
        let (sx, sy) = v.iter().fold((0.0, 0.0), |(x, y), p| (x + p[0], y + p[1]));
        [sx / n, sy / n]
    };
    let (ma, mb) = (mean(a), mean(b));
    let (mut re, mut im, mut aa, mut bb) = (0.0, 0.0, 0.0, 0.0);
    for (p, q) in a.iter().zip(b) {
        let (a0, a1, b0, b1) = (p[0] - ma[0], p[1] - ma[1], q[0] - mb[0], q[1] - mb[1]);
        re += a0 * b0 + a1 * b1;
        im += a0 * b1 - a1 * b0;
        aa += a0 * a0 + a1 * a1;
        bb += b0 * b0 + b1 * b1;
    }
    if !(aa > 0.0 && bb > 0.0) {
        return std::f64::consts::FRAC_PI_2;
    }
    // |ẑ_a − e^{iφ} ẑ_b|² = 2 − 2 cos ρ = 4 sin²(ρ/2), computed without cancellation
    // from the residual of the optimal alignment.
    let (sa, sb) = (aa.sqrt(), bb.sqrt());
    let phase = (
        re / re.hypot(im).max(f64::MIN_POSITIVE),
        im / re.hypot(im).max(f64::MIN_POSITIVE),
    );
    let mut chord2 = 0.0;
    for (p, q) in a.iter().zip(b) {
        let (a0, a1) = ((p[0] - ma[0]) / sa, (p[1] - ma[1]) / sa);
        let (b0, b1) = ((q[0] - mb[0]) / sb, (q[1] - mb[1]) / sb);
        // e^{-iφ}·b aligns b to a (φ = arg⟨a, b⟩).
        let (r0, r1) = (phase.0 * b0 + phase.1 * b1, phase.0 * b1 - phase.1 * b0);
        chord2 += (a0 - r0).powi(2) + (a1 - r1).powi(2);
    }
    2.0 * (chord2.sqrt() / 2.0).min(1.0).asin()
}

/// Landmark-wise mean Euclidean distance divided by `norm`.
#[must_use]
pub fn normalised_mean_error(a: &[[f64; 2]], b: &[[f64; 2]], norm: f64) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
        .sum::<f64>()
        / (a.len() as f64 * norm)
}
