//! The energy of Eq. 15 in closed form, for both DLM variants.
//!
//! A 3D landmark set X (68×3, head frame) seen under a camera rotation Q (rows
//! q₁, q₂, q₃ = q₁ × q₂) projects to the planar set `p_j = (q₁·X_j, q₂·X_j)`.
//! The energy is the distance between the source DLM (columns a, b) and the
//! DLM of p; translation, scale and the in-plane rotation (roll) drop out, so it
//! depends on the view direction `v = q₃` only. With `X'_j = X_j − o(X)` (o the
//! variant's origin: centroid or nose tip) define
//!
//! ```text
//! u = Σ_j a_j X'_j,   w = Σ_j b_j X'_j,   C = Σ_j X'_j X'_jᵀ,   D(v) = tr C − vᵀ C v = Σ_j |p'_j|².
//! ```
//!
//! * **Kendall** (pre-shape, optimal rotation): with `z_j = a_j + i b_j`,
//!   `⟨z, p⟩ = q₁·u + q₂·w + i (q₂·u − q₁·w)`, whose squared modulus expands in the
//!   right-handed basis (q₁, q₂, v) to
//!   `cos²ρ(v) = (|u|² + |w|² − (u·v)² − (w·v)² + 2 (u × w)·v) / D(v)`.
//! * **Paper** (Eqs. 11–14: nose-tip origin, in-plane rotation fixed by the nose
//!   axis n = X₃₀ − X₂₇ pointing along +y, distance `arccos` of the normalised dot
//!   product): the aligned image axes are `e₂ = (n − (n·v) v)/|·|`, `e₁ = e₂ × v`, so
//!   `cos ρ(v) = (e₁·u + e₂·w) / √D(v)` (the source DLM has unit norm).
//!
//! Both are a few dozen flops per view once u, w, C are known, and u, w (and n)
//! are linear in X: the moments of a blend of templates are the blend of their
//! moments, except C, which is quadratic and blends through the cross term
//! `C_AB = Σ_j A'_j B'_jᵀ`.

use crate::pose::{Mat3, Vec3, unit};
use dlm::DlmVariant;
use model::FitError;

/// Landmarks per face.
pub(crate) const K: usize = dlm::LANDMARK_COUNT;
/// Nose tip (the paper's benchmark B).
pub(crate) const NOSE_TIP: usize = dlm::scheme::NOSE_TIP;
/// Top of the nose bridge (P1 of the paper's nose frame).
pub(crate) const NOSE_TOP: usize = dlm::scheme::NOSE_BRIDGE_TOP;

/// A 3D landmark set, coordinates in blocks: `[x₀..x₆₇, y₀..y₆₇, z₀..z₆₇]`.
pub(crate) type Shape = [f64; 3 * K];

/// `Σ a_i b_i` over 68 values with four fixed accumulators (vectorises, and the
/// summation order never changes: results are bit-reproducible).
#[inline]
pub(crate) fn dot68(a: &[f64], b: &[f64]) -> f64 {
    let (a, b) = (&a[..K], &b[..K]);
    let mut acc = [0.0; 4];
    // Fixed-size chunks let the compiler drop the bounds checks and vectorise.
    for (ca, cb) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
        let (Ok(ca), Ok(cb)) = (<&[f64; 4]>::try_from(ca), <&[f64; 4]>::try_from(cb)) else {
            continue;
        };
        for l in 0..4 {
            acc[l] += ca[l] * cb[l];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// The source DLM: two columns of 68 values, unit Frobenius norm.
#[derive(Debug, Clone)]
pub(crate) struct Source {
    pub variant: DlmVariant,
    pub a: [f64; K],
    pub b: [f64; K],
}

impl Source {
    /// The DLM of a planar set (pixels, y down) in the chosen variant.
    ///
    /// Kendall: the pre-shape. Paper: `x_j − x₃₀`, rotated so that the nose axis
    /// 27 → 30 points along +y, scaled to unit Frobenius norm (the paper's
    /// sum-of-norms scale cancels in the normalised dot product of Eq. 14).
    pub(crate) fn try_new(points: &[[f64; 2]; K], variant: DlmVariant) -> Result<Self, FitError> {
        let mut a = [0.0; K];
        let mut b = [0.0; K];
        match variant {
            DlmVariant::Kendall => {
                let (mut cx, mut cy) = (0.0, 0.0);
                for p in points {
                    cx += p[0];
                    cy += p[1];
                }
                cx /= K as f64;
                cy /= K as f64;
                for (j, p) in points.iter().enumerate() {
                    a[j] = p[0] - cx;
                    b[j] = p[1] - cy;
                }
            }
            DlmVariant::Paper => {
                let tip = points[NOSE_TIP];
                let d = [tip[0] - points[NOSE_TOP][0], tip[1] - points[NOSE_TOP][1]];
                let dn = d[0].hypot(d[1]);
                let size = points
                    .iter()
                    .map(|p| (p[0] - tip[0]).hypot(p[1] - tip[1]))
                    .sum::<f64>();
                if !(dn > 1e-9 * size.max(1e-300)) {
                    return Err(FitError::DegenerateLandmarks(
                        "the nose axis (landmarks 27 → 30) has zero length".into(),
                    ));
                }
                let f2 = [d[0] / dn, d[1] / dn];
                let f1 = [f2[1], -f2[0]];
                for (j, p) in points.iter().enumerate() {
                    let q = [p[0] - tip[0], p[1] - tip[1]];
                    a[j] = q[0] * f1[0] + q[1] * f1[1];
                    b[j] = q[0] * f2[0] + q[1] * f2[1];
                }
            }
        }
        let norm = (dot68(&a, &a) + dot68(&b, &b)).sqrt();
        let scale = points
            .iter()
            .flat_map(|p| p.iter())
            .fold(1.0f64, |m, c| m.max(c.abs()));
        if !(norm > 1e-12 * scale) || !norm.is_finite() {
            return Err(FitError::DegenerateLandmarks(
                "all landmarks coincide".into(),
            ));
        }
        a.iter_mut().chain(b.iter_mut()).for_each(|x| *x /= norm);
        Ok(Self { variant, a, b })
    }
}

/// The variant's origin of a 3D set: the centroid (Kendall) or the nose tip (paper).
pub(crate) fn origin(variant: DlmVariant, x: &[[f64; 3]; K]) -> Vec3 {
    match variant {
        DlmVariant::Kendall => {
            let mut c = Vec3::zeros();
            for p in x {
                c += Vec3::from(*p);
            }
            c * (1.0 / K as f64)
        }
        DlmVariant::Paper => Vec3::from(x[NOSE_TIP]),
    }
}

/// `X' = X − o(X)` in block layout.
pub(crate) fn relative_shape(variant: DlmVariant, x: &[[f64; 3]; K]) -> Shape {
    let o = origin(variant, x);
    let mut s = [0.0; 3 * K];
    for (j, p) in x.iter().enumerate() {
        for c in 0..3 {
            s[c * K + j] = p[c] - o[c];
        }
    }
    s
}

/// `C_AB = Σ_j A_j B_jᵀ` of two shapes in block layout.
pub(crate) fn gram(a: &Shape, b: &Shape) -> Mat3 {
    Mat3::from_fn(|r, c| dot68(&a[r * K..], &b[c * K..]))
}

/// `C_AA`, computing only the upper triangle.
pub(crate) fn gram_self(a: &Shape) -> Mat3 {
    let mut m = Mat3::zeros();
    for r in 0..3 {
        for c in r..3 {
            let x = dot68(&a[r * K..], &a[c * K..]);
            m[(r, c)] = x;
            m[(c, r)] = x;
        }
    }
    m
}

/// The moments of one 3D set against the source: everything the energy needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Moments {
    /// `Σ a_j X'_j`.
    pub u: Vec3,
    /// `Σ b_j X'_j`.
    pub w: Vec3,
    /// Nose axis `X₃₀ − X₂₇` (used by the paper variant only).
    pub n: Vec3,
    /// `Σ X'_j X'_jᵀ`.
    pub c: Mat3,
}

/// The linear moments `(u, w, n)` of a relative shape.
pub(crate) fn linear_moments(source: &Source, x: &Shape) -> (Vec3, Vec3, Vec3) {
    let mut u = Vec3::zeros();
    let mut w = Vec3::zeros();
    let mut n = Vec3::zeros();
    for c in 0..3 {
        let col = &x[c * K..(c + 1) * K];
        u[c] = dot68(&source.a, col);
        w[c] = dot68(&source.b, col);
        n[c] = col[NOSE_TIP] - col[NOSE_TOP];
    }
    (u, w, n)
}

/// All moments of a relative shape.
pub(crate) fn moments(source: &Source, x: &Shape) -> Moments {
    let (u, w, n) = linear_moments(source, x);
    Moments {
        u,
        w,
        n,
        c: gram_self(x),
    }
}

#[inline]
fn quad(c: &Mat3, v: Vec3) -> f64 {
    let cv = Vec3::new(
        c.row(0).transpose().dot(&v),
        c.row(1).transpose().dot(&v),
        c.row(2).transpose().dot(&v),
    );
    cv.dot(&v)
}

/// The view score: `cos²ρ` (Kendall) or `cos ρ` (paper); larger is better,
/// monotone in the energy, and smooth in v (unlike ρ at an exact fit).
#[inline]
pub(crate) fn score(variant: DlmVariant, m: &Moments, v: Vec3) -> f64 {
    let tr = m.c[(0, 0)] + m.c[(1, 1)] + m.c[(2, 2)];
    let d = tr - quad(&m.c, v);
    if !(d > 1e-24 * tr.max(1e-300)) {
        return match variant {
            DlmVariant::Kendall => 0.0,
            DlmVariant::Paper => -1.0,
        };
    }
    match variant {
        DlmVariant::Kendall => {
            let (uv, wv) = (m.u.dot(&v), m.w.dot(&v));
            let num =
                m.u.dot(&m.u) + m.w.dot(&m.w) - uv * uv - wv * wv + 2.0 * m.u.cross(&m.w).dot(&v);
            (num / d).clamp(0.0, 1.0)
        }
        DlmVariant::Paper => {
            let nv = m.n.dot(&v);
            let Some(e2) = unit(m.n + v * -nv) else {
                return -1.0;
            };
            let e1 = e2.cross(&v);
            ((e1.dot(&m.u) + e2.dot(&m.w)) / d.sqrt()).clamp(-1.0, 1.0)
        }
    }
}

/// The Kendall [`score`] of many templates at one view v, in the plane ⊥ v.
///
/// With `e₁, e₂` an orthonormal basis of that plane, `e₁ × e₂ = v`, and
/// `ũ = (u·e₁, u·e₂)`, `w̃` likewise: `|u|² − (u·v)² = |ũ|²` and
/// `(u × w)·v = ũ₁w̃₂ − ũ₂w̃₁`, so the numerator of `cos²ρ(v)` is the squared
/// norm of the *plane pair*
///
/// ```text
/// (p, q) = (ũ₁ + w̃₂, ũ₂ − w̃₁) = (u·e₁ + w·e₂, u·e₂ − w·e₁),
/// ```
///
/// linear in (u, w); and `D(v) = tr C − vᵀCv` is C's six entries dotted with
/// weights of v. A template then costs a dozen flops at a view fixed for all
/// of them (the factored search's bulk scoring), against the general form's
/// three dot products, a cross product and a quadratic form.
#[derive(Debug, Clone, Copy)]
pub(crate) struct KendallView {
    e1: Vec3,
    e2: Vec3,
    /// `D(v) = Σ_k weights_k · [c₀₀, c₁₁, c₂₂, c₀₁, c₀₂, c₁₂]_k`.
    weights: [f64; 6],
}

impl KendallView {
    /// The plane of the unit view `v`.
    pub(crate) fn new(v: Vec3) -> Self {
        // e₁ ⊥ v from the axis v is least aligned with; e₂ = v × e₁ (so e₁ × e₂ = v).
        let axis = if v[0].abs() <= v[1].abs() && v[0].abs() <= v[2].abs() {
            Vec3::x()
        } else if v[1].abs() <= v[2].abs() {
            Vec3::y()
        } else {
            Vec3::z()
        };
        let e1 = (axis - v * v.dot(&axis)).normalize();
        let e2 = v.cross(&e1);
        Self {
            e1,
            e2,
            weights: [
                1.0 - v[0] * v[0],
                1.0 - v[1] * v[1],
                1.0 - v[2] * v[2],
                -2.0 * v[0] * v[1],
                -2.0 * v[0] * v[2],
                -2.0 * v[1] * v[2],
            ],
        }
    }

    /// The plane pair `(p, q)` of the moments `u, w`.
    #[inline]
    pub(crate) fn plane(&self, u: Vec3, w: Vec3) -> [f64; 2] {
        [
            u.dot(&self.e1) + w.dot(&self.e2),
            u.dot(&self.e2) - w.dot(&self.e1),
        ]
    }

    /// [`score`] (Kendall) of a template with plane pair `pq` and Gram matrix
    /// `c`, unless it cannot exceed `floor`: `None` when
    /// `p² + q² ≤ floor · D(v)` with a margin (10⁻¹² relative) far above the
    /// rounding of either side, so every score above `floor` is returned, and a
    /// search keeping the best above its worst skips the division for most
    /// templates.
    #[inline]
    pub(crate) fn score_above(&self, pq: [f64; 2], c: &Mat3, floor: f64) -> Option<f64> {
        let entries = [
            c[(0, 0)],
            c[(1, 1)],
            c[(2, 2)],
            c[(0, 1)],
            c[(0, 2)],
            c[(1, 2)],
        ];
        let tr = entries[0] + entries[1] + entries[2];
        let d: f64 = entries.iter().zip(&self.weights).map(|(c, w)| c * w).sum();
        if !(d > 1e-24 * tr.max(1e-300)) {
            return Some(0.0);
        }
        let num = pq[0] * pq[0] + pq[1] * pq[1];
        if num <= floor * d * (1.0 - 1e-12) {
            return None;
        }
        Some((num / d).clamp(0.0, 1.0))
    }
}

/// The energy (a distance in radians) of a score.
#[inline]
pub(crate) fn energy_of_score(variant: DlmVariant, s: f64) -> f64 {
    match variant {
        DlmVariant::Kendall => s.clamp(0.0, 1.0).sqrt().acos(),
        DlmVariant::Paper => s.clamp(-1.0, 1.0).acos(),
    }
}

/// The geodesic step of Eq. 10 from A towards B, as a blend `(1 − λ) A + λ B`.
///
/// On the pre-shape sphere (no rotation alignment: the templates share one head
/// frame) `γ(k) = [sin((1−k)θ) Â + sin(kθ) B̂] / sin θ` with `Â = A'/|A'|`,
/// `cos θ = ⟨Â, B̂⟩`. So `γ(k) = c₁ A' + c₂ B'` with `c₁ = sin((1−k)θ)/(|A'| sin θ)`,
/// `c₂ = sin(kθ)/(|B'| sin θ)`, and `(c₁ A + c₂ B)/(c₁ + c₂)` is the same shape up to
/// translation and scale, which the energy ignores. Returns `(λ, θ)`, `λ = c₂/(c₁ + c₂)`,
/// or `None` when A and B have the same pre-shape (θ = 0: no step).
pub(crate) fn geodesic_blend(tr_aa: f64, tr_bb: f64, tr_ab: f64, k: f64) -> Option<(f64, f64)> {
    let (na, nb) = (tr_aa.sqrt(), tr_bb.sqrt());
    if !(na > 0.0 && nb > 0.0) {
        return None;
    }
    let theta = (tr_ab / (na * nb)).clamp(-1.0, 1.0).acos();
    if !(theta > 1e-9) || theta > std::f64::consts::PI - 1e-9 {
        return None;
    }
    let s = theta.sin();
    let c1 = ((1.0 - k) * theta).sin() / (na * s);
    let c2 = (k * theta).sin() / (nb * s);
    Some((c2 / (c1 + c2), theta))
}

/// The moments of `(1 − λ) A + λ B` from those of A, B and `C_AB`.
pub(crate) fn blend_moments(ma: &Moments, mb: &Moments, c_ab: &Mat3, lambda: f64) -> Moments {
    let l0 = 1.0 - lambda;
    let lin = |x: Vec3, y: Vec3| x * l0 + y * lambda;
    let c = Mat3::from_fn(|i, j| {
        l0 * l0 * ma.c[(i, j)]
            + l0 * lambda * (c_ab[(i, j)] + c_ab[(j, i)])
            + lambda * lambda * mb.c[(i, j)]
    });
    Moments {
        u: lin(ma.u, mb.u),
        w: lin(ma.w, mb.w),
        n: lin(ma.n, mb.n),
        c,
    }
}

/// `(1 − λ) A + λ B` for shapes in place on A.
pub(crate) fn blend_into(a: &mut [f64], b: &[f64], lambda: f64) {
    let l0 = 1.0 - lambda;
    for (x, y) in a.iter_mut().zip(b) {
        *x = l0 * *x + lambda * y;
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::pose::{camera_from_head, head_matrix as head_rotation, row};
    use kendall_core::{PreShape2, distance};
    use proptest::prelude::*;

    /// A random face-like 3D set: a jittered ellipsoid cap, nose forward.
    pub(crate) fn random_face(seed: u64) -> [[f64; 3]; K] {
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut x = [[0.0; 3]; K];
        for (j, p) in x.iter_mut().enumerate() {
            let t = j as f64 * 0.37;
            *p = [
                0.07 * t.cos() + 0.02 * next(),
                0.09 * (t * 1.3).sin() + 0.02 * next(),
                0.05 + 0.03 * next(),
            ];
        }
        x[NOSE_TOP] = [0.0, 0.014, 0.097];
        x[NOSE_TIP] = [0.0 + 0.003 * next(), -0.028, 0.119];
        x
    }

    fn project(x: &[[f64; 3]; K], q: &Mat3) -> [[f64; 2]; K] {
        x.map(|p| {
            let p = Vec3::from(p);
            [row(q, 0).dot(&p), row(q, 1).dot(&p)]
        })
    }

    fn pre(points: &[[f64; 2]; K]) -> PreShape2 {
        let pts: Vec<_> = points
            .iter()
            .map(|p| kendall_core::Point::<2>::new(p[0], p[1]))
            .collect();
        PreShape2::try_new(&pts).unwrap()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]
        /// The closed form equals direct projection + distance, for both variants.
        #[test]
        fn closed_form_matches_direct_projection(
            seed in 0u64..1000, y in -1.2f64..1.2, p in -0.8f64..0.8, r in -0.6f64..0.6,
            y2 in -0.8f64..0.8, p2 in -0.5f64..0.5, r2 in -3.0f64..3.0,
        ) {
            let x = random_face(seed);
            let src3 = random_face(seed + 7);
            // Source: another face seen from another pose, with an in-plane scale/shift.
            let qs = camera_from_head(&head_rotation(y2, p2, r2));
            let src = project(&src3, &qs).map(|q| [300.0 * q[0] + 120.0, 300.0 * q[1] - 40.0]);
            let q = camera_from_head(&head_rotation(y, p, r));
            let proj = project(&x, &q);
            for variant in [DlmVariant::Kendall, DlmVariant::Paper] {
                let s = Source::try_new(&src, variant).unwrap();
                let m = moments(&s, &relative_shape(variant, &x));
                let closed = energy_of_score(variant, score(variant, &m, row(&q, 2)));
                let direct = match variant {
                    DlmVariant::Kendall => distance(&pre(&src), &pre(&proj)),
                    DlmVariant::Paper => {
                        let t = Source::try_new(&proj, variant).unwrap();
                        (dot68(&s.a, &t.a) + dot68(&s.b, &t.b)).clamp(-1.0, 1.0).acos()
                    }
                };
                prop_assert!((closed - direct).abs() < 1e-12, "{variant}: {closed} vs {direct}");
            }
        }

        /// The closed form is the distance of `dlm::Dlm` (the dlm crate's own
        /// construction of both variants) between the source and the projection.
        #[test]
        fn closed_form_is_the_dlm_crate_distance(
            seed in 0u64..1000, y in -1.2f64..1.2, p in -0.8f64..0.8, r in -0.6f64..0.6, r2 in -3.0f64..3.0,
        ) {
            let qs = camera_from_head(&head_rotation(0.3, -0.2, r2));
            let src = project(&random_face(seed + 11), &qs).map(|q| [500.0 * q[0] + 20.0, 500.0 * q[1] + 90.0]);
            let q = camera_from_head(&head_rotation(y, p, r));
            let x = random_face(seed);
            let proj = project(&x, &q);
            let pts = |v: &[[f64; 2]; K]| v.iter().map(|p| kendall_core::Point::<2>::new(p[0], p[1])).collect::<Vec<_>>();
            for variant in [DlmVariant::Kendall, DlmVariant::Paper] {
                let s = Source::try_new(&src, variant).unwrap();
                let m = moments(&s, &relative_shape(variant, &x));
                let closed = energy_of_score(variant, score(variant, &m, row(&q, 2)));
                let theirs = dlm::Dlm2::new(&pts(&src), variant).distance(&dlm::Dlm2::new(&pts(&proj), variant));
                prop_assert!((closed - theirs).abs() < 1e-12, "{variant}: {closed} vs {theirs}");
            }
        }

        /// The plane-pair form of the Kendall score is the general one, at
        /// every view (including the axes, where the plane's basis switches).
        #[test]
        fn kendall_view_scores_as_the_general_form(
            seed in 0u64..1000, y in -3.2f64..3.2, p in -1.6f64..1.6, r2 in -3.0f64..3.0, axis in 0usize..4,
        ) {
            let src = project(&random_face(seed + 5), &camera_from_head(&head_rotation(0.2, -0.1, r2)));
            let s = Source::try_new(&src, DlmVariant::Kendall).unwrap();
            let m = moments(&s, &relative_shape(DlmVariant::Kendall, &random_face(seed)));
            let v = match axis {
                0 => Vec3::new(p.cos() * y.sin(), p.sin(), p.cos() * y.cos()),
                k => -Vec3::ith(k - 1, 1.0),
            };
            let kv = KendallView::new(v);
            let pq = kv.plane(m.u, m.w);
            let fast = kv.score_above(pq, &m.c, f64::NEG_INFINITY).unwrap();
            let general = score(DlmVariant::Kendall, &m, v);
            prop_assert!((fast - general).abs() <= 1e-13, "{fast} vs {general} at {v:?}");
            // A floor turns away only scores that cannot exceed it.
            for floor in [fast - 1e-9, fast - 1e-15, fast, fast + 1e-15, fast + 1e-9] {
                match kv.score_above(pq, &m.c, floor) {
                    Some(s) => prop_assert_eq!(s, fast),
                    None => prop_assert!(fast <= floor, "{fast} turned away below {floor}"),
                }
            }
            prop_assert_eq!(kv.score_above(pq, &m.c, fast - 1e-9), Some(fast));
        }

        /// Blended moments equal the moments of the blended shape.
        #[test]
        fn blend_moments_are_exact(sa in 0u64..500, sb in 500u64..1000, lambda in 0.0f64..1.0) {
            let src = project(&random_face(sa + 3), &camera_from_head(&head_rotation(0.2, 0.1, 0.3)));
            for variant in [DlmVariant::Kendall, DlmVariant::Paper] {
                let s = Source::try_new(&src, variant).unwrap();
                let (a, b) = (relative_shape(variant, &random_face(sa)), relative_shape(variant, &random_face(sb)));
                let (ma, mb) = (moments(&s, &a), moments(&s, &b));
                let blended = blend_moments(&ma, &mb, &gram(&a, &b), lambda);
                let mut ab = a;
                blend_into(&mut ab, &b, lambda);
                let direct = moments(&s, &ab);
                for i in 0..3 {
                    prop_assert!((blended.u[i] - direct.u[i]).abs() < 1e-14);
                    prop_assert!((blended.w[i] - direct.w[i]).abs() < 1e-14);
                    prop_assert!((blended.n[i] - direct.n[i]).abs() < 1e-14);
                    for j in 0..3 { prop_assert!((blended.c[(i, j)] - direct.c[(i, j)]).abs() < 1e-14); }
                }
            }
        }

        /// The blend of `geodesic_blend` is γ(k) of Eq. 10 up to scale.
        #[test]
        fn geodesic_blend_is_eq_10(sa in 0u64..500, sb in 500u64..1000, k in 0.01f64..0.99) {
            let (a, b) = (relative_shape(DlmVariant::Kendall, &random_face(sa)),
                          relative_shape(DlmVariant::Kendall, &random_face(sb)));
            let (ca, cb, cab) = (gram_self(&a), gram(&b, &b), gram(&a, &b));
            let tr = |m: &Mat3| m.trace();
            let (lambda, theta) = geodesic_blend(tr(&ca), tr(&cb), tr(&cab), k).unwrap();
            let (na, nb) = (tr(&ca).sqrt(), tr(&cb).sqrt());
            let mut g = [0.0; 3 * K];
            for i in 0..3 * K {
                g[i] = (((1.0 - k) * theta).sin() * a[i] / na + (k * theta).sin() * b[i] / nb) / theta.sin();
            }
            let mut ab = a;
            blend_into(&mut ab, &b, lambda);
            let nab = ab.iter().map(|x| x * x).sum::<f64>().sqrt();
            // γ(k) is on the unit sphere, at angle kθ from Â.
            let ng = g.iter().map(|x| x * x).sum::<f64>().sqrt();
            prop_assert!((ng - 1.0).abs() < 1e-12);
            for i in 0..3 * K { prop_assert!((ab[i] / nab - g[i]).abs() < 1e-12); }
        }
    }
}
