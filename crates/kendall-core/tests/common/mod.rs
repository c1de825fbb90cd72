//! Strategies and helpers shared by the property tests (dimension-generic).
#![allow(dead_code)]

use kendall_core::{Point, PreShape, Rotation};
use proptest::prelude::*;

/// Coordinates of generated configurations lie in this range.
pub const COORD: f64 = 10.0;

/// A configuration of `k` points with coordinates in ±[`COORD`].
///
/// Configurations of (nearly) no size are left out: they have no pre-shape,
/// and a failing case must not shrink towards one (its panic would hide the
/// real failure).
pub fn config<const M: usize>(k: usize) -> impl Strategy<Value = Vec<Point<M>>> {
    prop::collection::vec(prop::array::uniform::<_, M>(-COORD..COORD), k)
        .prop_map(|v| v.into_iter().map(Point::<M>::from).collect::<Vec<_>>())
        .prop_filter("a configuration of no size", |x: &Vec<Point<M>>| {
            let c = x.iter().sum::<Point<M>>() / x.len() as f64;
            x.iter().map(|p| (p - c).norm_squared()).sum::<f64>() > 1e-6 * COORD * COORD
        })
}

/// `n` configurations sharing one random point count in `3..=max_k`.
pub fn configs<const M: usize>(
    n: usize,
    max_k: usize,
) -> impl Strategy<Value = Vec<Vec<Point<M>>>> {
    (3..=max_k).prop_flat_map(move |k| prop::collection::vec(config::<M>(k), n))
}

/// A rotation Q ∈ SO(M) (acting on column points, p ↦ Q·p), from Gram–Schmidt of a random matrix.
pub fn rotation<const M: usize>() -> impl Strategy<Value = Rotation<M>> {
    prop::array::uniform::<_, M>(prop::array::uniform::<_, M>(-1.0..1.0f64))
        .prop_filter_map("degenerate basis", |rows| orthonormalise::<M>(&rows))
}

fn orthonormalise<const M: usize>(rows: &[[f64; M]; M]) -> Option<Rotation<M>> {
    let mut q = Rotation::<M>::zeros();
    for (j, row) in rows.iter().enumerate() {
        let mut v = Point::<M>::from(*row);
        for i in 0..j {
            let u: Point<M> = q.column(i).into_owned();
            v -= u * u.dot(&v);
        }
        let n = v.norm();
        if n < 1e-3 {
            return None;
        }
        q.set_column(j, &(v / n));
    }
    if det(&q) < 0.0 {
        q.column_mut(M - 1).neg_mut();
    }
    Some(q)
}

/// A similarity transform: p ↦ s·Q·p + t.
#[derive(Debug, Clone)]
pub struct Similarity<const M: usize> {
    pub q: Rotation<M>,
    pub s: f64,
    pub t: Point<M>,
}

impl<const M: usize> Similarity<M> {
    pub fn apply(&self, x: &[Point<M>]) -> Vec<Point<M>> {
        x.iter().map(|p| self.q * p * self.s + self.t).collect()
    }
}

/// Scales 1e-3..1e3 (log-uniform), shifts up to ±1e3, any rotation.
pub fn similarity<const M: usize>() -> impl Strategy<Value = Similarity<M>> {
    (
        rotation::<M>(),
        -3.0..3.0f64,
        prop::array::uniform::<_, M>(-1e3..1e3f64),
    )
        .prop_map(|(q, e, t)| Similarity {
            q,
            s: 10f64.powf(e),
            t: Point::<M>::from(t),
        })
}

/// Pointwise max |a_j − b_j|.
pub fn max_diff<const M: usize>(a: &[Point<M>], b: &[Point<M>]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q).amax())
        .fold(0.0, f64::max)
}

/// Σ_j a_j × v_j as a 3-vector (2D: only the z component is non-zero).
pub fn angular_momentum<const M: usize>(a: &[Point<M>], v: &[Point<M>]) -> [f64; 3] {
    let mut m = [0.0; 3];
    for (p, q) in a.iter().zip(v) {
        let (p3, q3) = (lift(p), lift(q));
        let c = p3.cross(&q3);
        for i in 0..3 {
            m[i] += c[i];
        }
    }
    m
}

fn lift<const M: usize>(p: &Point<M>) -> nalgebra::Vector3<f64> {
    nalgebra::Vector3::from_fn(|i, _| if i < M { p[i] } else { 0.0 })
}

pub fn pre<const M: usize>(x: &[Point<M>]) -> PreShape<M> {
    PreShape::try_new(x).expect("generated configurations have a size")
}

/// det of a 2×2 or 3×3 matrix (nalgebra's needs bounds a const-generic M lacks).
pub fn det<const M: usize>(r: &Rotation<M>) -> f64 {
    match M {
        2 => r[(0, 0)] * r[(1, 1)] - r[(0, 1)] * r[(1, 0)],
        3 => {
            r[(0, 0)] * (r[(1, 1)] * r[(2, 2)] - r[(1, 2)] * r[(2, 1)])
                - r[(0, 1)] * (r[(1, 0)] * r[(2, 2)] - r[(1, 2)] * r[(2, 0)])
                + r[(0, 2)] * (r[(1, 0)] * r[(2, 1)] - r[(1, 1)] * r[(2, 0)])
        }
        _ => unreachable!("only M = 2, 3"),
    }
}
