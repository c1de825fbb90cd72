//! Properties of Kendall shape space, written once and run for 2D and 3D.
#![allow(clippy::unwrap_used)] // tests may unwrap

mod common;

use common::*;
use kendall_core::*;
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

type R = Result<(), TestCaseError>;

/// Distances of generated pairs are accurate to this.
const EPS: f64 = 1e-9;

fn check_preshape<const M: usize>(x: &[Point<M>]) -> R {
    let z = pre(x);
    prop_assert_eq!(z.len(), x.len());
    let centroid = z.points().iter().sum::<Point<M>>();
    prop_assert!(centroid.amax() < 1e-14, "centroid {centroid:?}");
    let norm2: f64 = z.points().iter().map(|p| p.norm_squared()).sum();
    prop_assert!((norm2 - 1.0).abs() < 1e-14);
    // Point order is preserved: z_j = (x_j − x̄)/s for the same j.
    let mean = x.iter().sum::<Point<M>>() / x.len() as f64;
    let s = x
        .iter()
        .map(|p| (p - mean).norm_squared())
        .sum::<f64>()
        .sqrt();
    let expect: Vec<Point<M>> = x.iter().map(|p| (p - mean) / s).collect();
    prop_assert!(max_diff(z.points(), &expect) < 1e-12);
    Ok(())
}

fn check_invariance<const M: usize>(
    x: &[Point<M>],
    y: &[Point<M>],
    gx: &Similarity<M>,
    gy: &Similarity<M>,
) -> R {
    let (zx, zy) = (pre(x), pre(y));
    let (zgx, zgy) = (pre(&gx.apply(x)), pre(&gy.apply(y)));
    let d = distance(&zx, &zy);
    prop_assert!(
        (distance(&zgx, &zgy) - d).abs() < EPS,
        "{} vs {}",
        distance(&zgx, &zgy),
        d
    );
    prop_assert!(distance(&zx, &zgx) < EPS, "copy at {}", distance(&zx, &zgx));
    // The alignment recovers the transform's rotation: Z_x ≈ Z_gx·R with R = Q (rows act by Qᵀ).
    let r = optimal_rotation(&zx, &zgx);
    prop_assert!((r - gx.q).amax() < 1e-8, "R = {r} Q = {}", gx.q);
    // Point order kept: aligning the copy back gives Z_x point by point.
    prop_assert!(max_diff(zgx.aligned_to(&zx).points(), zx.points()) < 1e-10);
    Ok(())
}

fn check_metric<const M: usize>(x: &[Point<M>], y: &[Point<M>], w: &[Point<M>]) -> R {
    let (a, b, c) = (pre(x), pre(y), pre(w));
    let (ab, ba, bc, ac) = (
        distance(&a, &b),
        distance(&b, &a),
        distance(&b, &c),
        distance(&a, &c),
    );
    prop_assert!((ab - ba).abs() < 1e-12, "asymmetric {ab} {ba}");
    prop_assert!((0.0..=std::f64::consts::FRAC_PI_2).contains(&ab));
    prop_assert!(ac <= ab + bc + 1e-12, "triangle {ac} > {ab} + {bc}");
    prop_assert!(distance(&a, &a) < 1e-12);
    Ok(())
}

fn check_rotation<const M: usize>(x: &[Point<M>], y: &[Point<M>], q: &Rotation<M>) -> R {
    let (a, b) = (pre(x), pre(y));
    // Also a mirror image of a: the best proper rotation, never the reflection.
    let mirrored: Vec<Point<M>> = x
        .iter()
        .map(|p| {
            let mut m = *p;
            m[0] = -m[0];
            m
        })
        .collect();
    for other in [&b, &pre(&mirrored)] {
        let r = optimal_rotation(&a, other);
        prop_assert!((r.transpose() * r - Rotation::<M>::identity()).amax() < 1e-12);
        prop_assert!((det(&r) - 1.0).abs() < 1e-12, "det {}", det(&r));
        // Optimality: no other rotation brings `other` closer (rows times Q).
        let chord = |rot: &Rotation<M>| {
            a.points()
                .iter()
                .zip(other.points())
                .map(|(p, o)| (p - rot.tr_mul(o)).norm_squared())
                .sum::<f64>()
        };
        prop_assert!(chord(&r) <= chord(q) + 1e-12);
        // align agrees with the separate calls.
        let al = align(&a, other);
        prop_assert_eq!(al.rotation, r);
        prop_assert_eq!(al.distance, distance(&a, other));
        // ρ = 2 asin(chord/2) with the returned rotation.
        prop_assert!((2.0 * (chord(&r).sqrt() / 2.0).asin() - al.distance).abs() < 1e-12);
    }
    Ok(())
}

fn check_geodesic<const M: usize>(x: &[Point<M>], y: &[Point<M>], s: f64, t: f64) -> R {
    let (a, b) = (pre(x), pre(y));
    let rho = distance(&a, &b);
    let g0 = geodesic(&a, &b, 0.0);
    prop_assert!(max_diff(g0.points(), a.points()) < 1e-12);
    let g1 = geodesic(&a, &b, 1.0);
    prop_assert!(max_diff(g1.points(), b.aligned_to(&a).points()) < 1e-10);
    prop_assert!(distance(&g1, &b) < EPS);
    let (gs, gt) = (geodesic(&a, &b, s), geodesic(&a, &b, t));
    let d = distance(&gs, &gt);
    prop_assert!(
        (d - (s - t).abs() * rho).abs() < EPS,
        "speed: {d} vs {}",
        (s - t).abs() * rho
    );
    prop_assert!((distance(&a, &gt) - t * rho).abs() < EPS);
    Ok(())
}

fn check_log_exp<const M: usize>(x: &[Point<M>], y: &[Point<M>]) -> R {
    let (a, b) = (pre(x), pre(y));
    let v = log(&a, &b);
    prop_assert!((v.norm() - distance(&a, &b)).abs() < 1e-12);
    // v is tangent to the pre-shape sphere (centred, orthogonal to Z_a) ...
    let sum = v.vectors().iter().sum::<Point<M>>();
    prop_assert!(sum.amax() < 1e-13);
    let along: f64 = a
        .points()
        .iter()
        .zip(v.vectors())
        .map(|(p, q)| p.dot(q))
        .sum();
    prop_assert!(along.abs() < 1e-13);
    // ... and horizontal: orthogonal to every rotation of a, Σ a_j × v_j = 0.
    let m = angular_momentum(a.points(), v.vectors());
    prop_assert!(m.iter().all(|c| c.abs() < 1e-12), "momentum {m:?}");
    // exp(log) lands on b, in a's frame.
    let e = exp(&a, &v);
    prop_assert!(max_diff(e.points(), b.aligned_to(&a).points()) < 1e-10);
    prop_assert!(distance(&e, &b) < EPS);
    // exp(t·log) is the geodesic.
    let half = exp(&a, &v.scaled(0.5));
    prop_assert!(max_diff(half.points(), geodesic(&a, &b, 0.5).points()) < 1e-10);
    // log(a, a) = 0.
    let self_log = log(&a, &a).norm();
    prop_assert!(self_log < 1e-12, "log(a, a) = {self_log}");
    Ok(())
}

fn check_horizontal<const M: usize>(x: &[Point<M>], v: &[Point<M>]) -> R {
    let a = pre(x);
    let h = horizontal_part(&a, &Tangent::new(v.to_vec()));
    let m = angular_momentum(a.points(), h.vectors());
    prop_assert!(m.iter().all(|c| c.abs() < 1e-9), "momentum {m:?}");
    // Projecting twice changes nothing (it is a projection).
    let hh = horizontal_part(&a, &h);
    prop_assert!(max_diff(hh.vectors(), h.vectors()) < 1e-9);
    // A pure rotation velocity has no horizontal part.
    let spin: Vec<Point<M>> = a
        .points()
        .iter()
        .map(|p| {
            let mut q = Point::<M>::zeros();
            q[0] = -p[1];
            q[1] = p[0];
            q
        })
        .collect();
    prop_assert!(horizontal_part(&a, &Tangent::new(spin)).norm() < 1e-12);
    Ok(())
}

fn check_frechet_of_copies<const M: usize>(x: &[Point<M>], gs: &[Similarity<M>]) -> R {
    let z = pre(x);
    let copies: Vec<PreShape<M>> = gs.iter().map(|g| pre(&g.apply(x))).collect();
    let m = try_frechet_mean(&copies, FrechetOptions::default())
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert!(distance(&m.mean, &z) < EPS);
    Ok(())
}

fn check_frechet_of_two<const M: usize>(x: &[Point<M>], y: &[Point<M>]) -> R {
    let (a, b) = (pre(x), pre(y));
    let m = try_frechet_mean(&[a.clone(), b.clone()], FrechetOptions::default())
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    // The mean of two shapes is the geodesic midpoint.
    let rho = distance(&a, &b);
    prop_assert!((distance(&m.mean, &a) - rho / 2.0).abs() < EPS);
    prop_assert!((distance(&m.mean, &b) - rho / 2.0).abs() < EPS);
    prop_assert!(distance(&m.mean, &geodesic(&a, &b, 0.5)) < EPS);
    prop_assert!(m.residual <= FrechetOptions::default().tolerance);
    Ok(())
}

fn check_frechet_minimises<const M: usize>(sets: &[Vec<Point<M>>], gs: &[Similarity<M>]) -> R {
    // Noisy copies of one base configuration, each moved by its own similarity.
    let (base, noise) = sets.split_first().expect("at least two sets");
    let shapes: Vec<PreShape<M>> = noise
        .iter()
        .zip(gs)
        .map(|(n, g)| {
            let x: Vec<Point<M>> = base.iter().zip(n).map(|(p, q)| p + q * 0.05).collect();
            pre(&g.apply(&x))
        })
        .collect();
    let m = try_frechet_mean(&shapes, FrechetOptions::default())
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    let cost = |z: &PreShape<M>| shapes.iter().map(|s| distance(z, s).powi(2)).sum::<f64>();
    let best = cost(&m.mean);
    for s in &shapes {
        // No input shape, and no point a little towards one, does better than the mean.
        prop_assert!(best <= cost(s) + 1e-12);
        prop_assert!(best <= cost(&geodesic(&m.mean, s, 0.05)) + 1e-12);
        prop_assert!(best <= cost(&geodesic(&m.mean, s, -0.05)) + 1e-12);
    }
    Ok(())
}

macro_rules! shape_space_properties {
    ($name:ident, $m:literal) => {
        mod $name {
            use super::*;

            proptest! {
                #![proptest_config(ProptestConfig::with_cases(128))]

                #[test]
                fn preshape_is_centred_unit_and_ordered(x in (2usize..40).prop_flat_map(config::<$m>)) {
                    check_preshape::<$m>(&x)?;
                }

                #[test]
                fn invariant_to_translation_scale_rotation(
                    xy in configs::<$m>(2, 40), gx in similarity::<$m>(), gy in similarity::<$m>()
                ) {
                    check_invariance::<$m>(&xy[0], &xy[1], &gx, &gy)?;
                }

                #[test]
                fn symmetric_bounded_triangle(xyw in configs::<$m>(3, 30)) {
                    check_metric::<$m>(&xyw[0], &xyw[1], &xyw[2])?;
                }

                #[test]
                fn rotation_is_proper_orthogonal_and_optimal(xy in configs::<$m>(2, 30), q in rotation::<$m>()) {
                    check_rotation::<$m>(&xy[0], &xy[1], &q)?;
                }

                #[test]
                fn geodesic_end_points_and_constant_speed(xy in configs::<$m>(2, 30), s in 0.0..=1.0f64, t in 0.0..=1.0f64) {
                    check_geodesic::<$m>(&xy[0], &xy[1], s, t)?;
                }

                #[test]
                fn log_is_horizontal_and_exp_inverts_it(xy in configs::<$m>(2, 30)) {
                    check_log_exp::<$m>(&xy[0], &xy[1])?;
                }

                #[test]
                fn horizontal_part_is_a_horizontal_projection(xv in configs::<$m>(2, 30)) {
                    check_horizontal::<$m>(&xv[0], &xv[1])?;
                }
            }

            proptest! {
                #![proptest_config(ProptestConfig::with_cases(48))]

                #[test]
                fn frechet_mean_of_similar_copies_is_the_shape(
                    x in (3usize..30).prop_flat_map(config::<$m>),
                    gs in prop::collection::vec(similarity::<$m>(), 1..8)
                ) {
                    check_frechet_of_copies::<$m>(&x, &gs)?;
                }

                #[test]
                fn frechet_mean_minimises_the_sum_of_squares(
                    sets in configs::<$m>(6, 30), gs in prop::collection::vec(similarity::<$m>(), 5)
                ) {
                    check_frechet_minimises::<$m>(&sets, &gs)?;
                }

                #[test]
                fn frechet_mean_of_two_is_the_midpoint(xy in configs::<$m>(2, 30)) {
                    check_frechet_of_two::<$m>(&xy[0], &xy[1])?;
                }
            }
        }
    };
}

shape_space_properties!(planar_shapes, 2);
shape_space_properties!(spatial_shapes, 3);
