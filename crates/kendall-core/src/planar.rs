//! Planar (2D) shapes in closed form: the hot path, no SVD and no allocation.
//!
//! Identify a planar point (x, y) with the complex number z = x + i·y. For two
//! pre-shapes the Hermitian inner product is
//!
//! ```text
//! ⟨z_a, z_b⟩ = Σⱼ conj(z_a,j)·z_b,j = Σⱼ (a·b)ⱼ + i·Σⱼ (a×b)ⱼ ,
//! ```
//!
//! with a·b = aₓbₓ + a_y b_y and a×b = aₓb_y − a_y bₓ. Writing ⟨z_a, z_b⟩ = r·e^{iθ}:
//!
//! - cos ρ = r, where ρ is the Kendall distance (computed here in the chord form
//!   for accuracy near 0, see [`distance`]);
//! - θ is the optimal rotation angle.
//!
//! **Angle convention.** [`rotation_angle`]`(a, b)` returns θ ∈ (−π, π] such that
//! b ≈ R(θ)·a, where R(θ) = [[cos θ, −sin θ], [sin θ, cos θ]] rotates counter-clockwise
//! in the configuration's own axes (from +x towards +y). A set and a copy of it
//! rotated by +30° therefore give θ = +30°, and rotating b by −θ aligns it to a.
//! (In image coordinates with y pointing down, "counter-clockwise in the file's
//! axes" looks clockwise on screen.) The matrix [`crate::optimal_rotation`]`(a, b)`
//! for 2D is R(θ) itself, because it acts on rows: a ≈ b·R(θ) ⟺ aⱼ ≈ R(−θ)·bⱼ.

use crate::error::check_counts;
use crate::{KendallError, Point, PreShape2};

/// A planar point as the closed forms read it: (x, y) in f64.
///
/// Implemented for [`Point<M>`] (M ≥ 2: the first two coordinates, i.e. the
/// orthographic view along z for 3D points), `[f64; 2]`, and `[f32; 2]` (widened
/// to f64, for compact f32 storage in hot loops; the results are then only as
/// accurate as the f32 inputs). The slice functions of this module are generic
/// over it, so each side of a comparison can be stored in its own form.
pub trait Xy: Copy {
    /// The coordinates (x, y).
    fn xy(self) -> [f64; 2];
}

impl<const M: usize> Xy for &Point<M> {
    #[inline]
    fn xy(self) -> [f64; 2] {
        const {
            assert!(
                M >= 2,
                "planar closed forms need points with at least two coordinates"
            )
        };
        [self[0], self[1]]
    }
}

impl<const M: usize> Xy for Point<M> {
    #[inline]
    fn xy(self) -> [f64; 2] {
        (&self).xy()
    }
}

impl Xy for [f64; 2] {
    #[inline]
    fn xy(self) -> [f64; 2] {
        self
    }
}

impl Xy for [f32; 2] {
    #[inline]
    fn xy(self) -> [f64; 2] {
        [f64::from(self[0]), f64::from(self[1])]
    }
}

/// The Hermitian inner product ⟨z_a, z_b⟩ = Σⱼ conj(z_a,j)·z_b,j as (re, im).
///
/// `re = Σ aₓbₓ + a_y b_y`, `im = Σ aₓb_y − a_y bₓ`. Works on any point slices
/// (not only pre-shapes: `&[Point<2>]`, `&[[f64; 2]]`, `&[[f32; 2]]`, see [`Xy`])
/// and allocates nothing.
///
/// # Panics
/// When the slices have different lengths.
#[must_use]
#[inline]
pub fn inner<P: Xy, Q: Xy>(a: &[P], b: &[Q]) -> (f64, f64) {
    assert_eq!(a.len(), b.len(), "planar::inner: point counts differ");
    inner_of(a, b)
}

/// [`inner`] with the lengths unchecked.
///
/// Four independent partial sums break the floating-point add chain (the loop
/// is latency-bound otherwise) and let the compiler use SIMD lanes.
#[inline]
pub(crate) fn inner_of<P: Xy, Q: Xy>(a: &[P], b: &[Q]) -> (f64, f64) {
    let mut re = [0.0; LANES];
    let mut im = [0.0; LANES];
    let (ca, cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (pa, pb) in ca.zip(cb) {
        for l in 0..LANES {
            let ([px, py], [qx, qy]) = (pa[l].xy(), pb[l].xy());
            re[l] += px * qx + py * qy;
            im[l] += px * qy - py * qx;
        }
    }
    for (l, (p, q)) in ra.iter().zip(rb).enumerate() {
        let ([px, py], [qx, qy]) = (p.xy(), q.xy());
        re[l] += px * qx + py * qy;
        im[l] += px * qy - py * qx;
    }
    (
        (re[0] + re[1]) + (re[2] + re[3]),
        (im[0] + im[1]) + (im[2] + im[3]),
    )
}

/// Partial sums in the reductions above.
const LANES: usize = 4;

/// ‖Z_a − Z_b·R(θ)‖²_F for (c, s) = (cos θ, sin θ), with [`LANES`] partial sums.
#[inline]
fn chord_squared<P: Xy, Q: Xy>(a: &[P], b: &[Q], c: f64, s: f64) -> f64 {
    // Point of b·R(θ): (bₓc + b_y s, −bₓs + b_y c).
    let term = |p: P, q: Q| {
        let ([px, py], [qx, qy]) = (p.xy(), q.xy());
        let dx = px - (qx * c + qy * s);
        let dy = py - (qy * c - qx * s);
        dx * dx + dy * dy
    };
    let mut acc = [0.0; LANES];
    let (ca, cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (pa, pb) in ca.zip(cb) {
        for l in 0..LANES {
            acc[l] += term(pa[l], pb[l]);
        }
    }
    for (l, (p, q)) in ra.iter().zip(rb).enumerate() {
        acc[l] += term(*p, *q);
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// (cos θ, sin θ) of θ = arg(re + i·im); (1, 0) for 0, where every angle is optimal.
#[inline]
pub(crate) fn unit_phase(re: f64, im: f64) -> (f64, f64) {
    // |⟨z_a, z_b⟩| ≤ ‖a‖‖b‖, so for pre-shapes no overflow is possible.
    let r = (re * re + im * im).sqrt();
    if r > 0.0 {
        (re / r, im / r)
    } else {
        (1.0, 0.0)
    }
}

/// The optimal rotation angle θ = arg⟨z_a, z_b⟩ ∈ (−π, π], with b ≈ R(θ)·a.
///
/// See the module docs for the convention. 0 when every angle is optimal
/// (⟨z_a, z_b⟩ = 0).
///
/// # Panics
/// When the point counts differ; see [`try_rotation_angle`].
#[must_use]
pub fn rotation_angle(a: &PreShape2, b: &PreShape2) -> f64 {
    match try_rotation_angle(a, b) {
        Ok(t) => t,
        Err(e) => panic!("planar::rotation_angle: {e}"),
    }
}

/// [`rotation_angle`] that reports mismatched point counts as an error.
///
/// # Errors
/// [`KendallError::PointCountMismatch`].
pub fn try_rotation_angle(a: &PreShape2, b: &PreShape2) -> Result<f64, KendallError> {
    check_counts(a.len(), b.len())?;
    let (re, im) = inner_of(a.points(), b.points());
    Ok(im.atan2(re))
}

/// The Kendall distance of two planar pre-shapes in closed form.
///
/// With (c, s) = ⟨z_a, z_b⟩ / |⟨z_a, z_b⟩|, the aligned b has points R(−θ)·bⱼ and
///
/// ```text
/// ρ = 2·asin(½ ‖Z_a − Z_b·R(θ)‖_F) ∈ [0, π/2] ,
/// ```
///
/// which equals arccos |⟨z_a, z_b⟩| but keeps full precision near ρ = 0, where
/// arccos loses half the digits. For ρ ≥ 0.1 (|⟨z_a, z_b⟩| ≤ 0.995) arccos is well
/// conditioned and is used directly (one pass over the points, error ≲ 2e-14);
/// closer shapes take a second pass for the chord. No allocation.
///
/// # Panics
/// When the point counts differ; see [`try_distance`].
#[must_use]
pub fn distance(a: &PreShape2, b: &PreShape2) -> f64 {
    match try_distance(a, b) {
        Ok(d) => d,
        Err(e) => panic!("planar::distance: {e}"),
    }
}

/// [`distance`] that reports mismatched point counts as an error.
///
/// # Errors
/// [`KendallError::PointCountMismatch`].
pub fn try_distance(a: &PreShape2, b: &PreShape2) -> Result<f64, KendallError> {
    check_counts(a.len(), b.len())?;
    Ok(distance_of(a.points(), b.points()))
}

/// [`distance`] on raw point slices that already are pre-shapes (centred, unit
/// Frobenius norm), for hot loops over buffers; the pre-shape property is not
/// checked (the ρ ≥ 0.1 path relies on the unit norms). Either side may be
/// `&[Point<2>]`, `&[[f64; 2]]` or `&[[f32; 2]]` ([`Xy`]); with f32 the result is
/// good to about 1e-7.
///
/// # Panics
/// When the slices have different lengths.
#[must_use]
#[inline]
pub fn distance_points<P: Xy, Q: Xy>(a: &[P], b: &[Q]) -> f64 {
    assert_eq!(
        a.len(),
        b.len(),
        "planar::distance_points: point counts differ"
    );
    distance_of(a, b)
}

/// The closed-form distance; lengths unchecked.
#[inline]
pub(crate) fn distance_of<P: Xy, Q: Xy>(a: &[P], b: &[Q]) -> f64 {
    align_of(a, b).2
}

/// Above this |⟨z_a, z_b⟩| (ρ < 0.1) the distance takes the second, chord pass.
///
/// Below it arccos is well conditioned (|dρ/dr| = 1/sin ρ ≤ 10), so
/// ρ = arccos |⟨z_a, z_b⟩| is as accurate as the chord (≲ 2e-14 absolute for 68
/// points) and the second pass over the points is skipped.
const ARCCOS_MAX: f64 = 0.995;

/// (cos θ, sin θ, ρ) of the optimal rotation and the distance; lengths unchecked.
///
/// Relies on the pre-shape norms being 1 on the fast path (ρ ≥ 0.1).
#[inline]
pub(crate) fn align_of<P: Xy, Q: Xy>(a: &[P], b: &[Q]) -> (f64, f64, f64) {
    let (re, im) = inner_of(a, b);
    let r = (re * re + im * im).sqrt();
    if r == 0.0 {
        // Every rotation is optimal; the identity keeps the result deterministic.
        return (
            1.0,
            0.0,
            crate::numeric::chord_to_angle(chord_squared(a, b, 1.0, 0.0).sqrt()),
        );
    }
    let (c, s) = (re / r, im / r);
    let rho = if r <= ARCCOS_MAX {
        r.acos()
    } else {
        crate::numeric::chord_to_angle(chord_squared(a, b, c, s).sqrt())
    };
    (c, s, rho)
}

/// Rotates every point counter-clockwise by θ in place: p ↦ R(θ)·p.
///
/// Rotating b by −[`rotation_angle`]`(a, b)` aligns it to a.
pub fn rotate_points(points: &mut [Point<2>], theta: f64) {
    let (s, c) = theta.sin_cos();
    for p in points {
        *p = Point::<2>::new(c * p[0] - s * p[1], s * p[0] + c * p[1]);
    }
}

/// The point γ(t) of the shape-space geodesic from a to b (Eq. 10), written into `out`.
///
/// a and b must be pre-shapes (not checked; any [`Xy`] storage); b is aligned to a in closed form
/// first, then γ(t) = [sin((1−t)ρ)·Z_a + sin(tρ)·Z_b·R] / sin ρ, with the linear
/// limit (1−t)·Z_a + t·Z_b·R as ρ → 0 (see [`crate::geodesic()`]). No allocation;
/// the result is renormalised to unit Frobenius norm.
///
/// # Panics
/// When `a`, `b` and `out` do not all have the same length.
pub fn geodesic_into<P: Xy, Q: Xy>(a: &[P], b: &[Q], t: f64, out: &mut [Point<2>]) {
    assert_eq!(
        a.len(),
        b.len(),
        "planar::geodesic_into: point counts differ"
    );
    assert_eq!(
        a.len(),
        out.len(),
        "planar::geodesic_into: output length differs"
    );
    geodesic_of(a, b, t, out);
}

/// [`geodesic_into`] writing the first two coordinates of any M ≥ 2; lengths unchecked.
pub(crate) fn geodesic_of<P: Xy, Q: Xy, const M: usize>(
    a: &[P],
    b: &[Q],
    t: f64,
    out: &mut [Point<M>],
) {
    let (c, s, rho) = align_of(a, b);
    let (wa, wb) = crate::numeric::slerp_weights(rho, t);
    // γ = w_a·a + w_b·(b rotated by −θ), and its norm, in one pass.
    let mut norm2 = 0.0;
    for ((p, q), o) in a.iter().zip(b).zip(out.iter_mut()) {
        let ([px, py], [qx, qy]) = (p.xy(), q.xy());
        let x = wa * px + wb * (qx * c + qy * s);
        let y = wa * py + wb * (qy * c - qx * s);
        norm2 += x * x + y * y;
        o[0] = x;
        o[1] = y;
    }
    // |γ| = 1 analytically; dividing by the computed norm removes rounding drift.
    if norm2 > 0.0 {
        let inv = 1.0 / norm2.sqrt();
        out.iter_mut().for_each(|o| *o *= inv);
    }
}
