//! The 2D closed forms against the SVD route of Eqs. 8–9, and the angle convention.
#![allow(clippy::unwrap_used)] // tests may unwrap

mod common;

use common::*;
use kendall_core::{
    Point, PreShape2, Rotation, align, distance, geodesic, optimal_rotation, planar,
};
use nalgebra::Matrix2;
use proptest::prelude::*;
use std::f64::consts::PI;

/// Eqs. 8–9 literally: SVD of H = Z_bᵀZ_a, reflection removed, R = U D Vᵀ.
fn svd_rotation(a: &PreShape2, b: &PreShape2) -> (Rotation<2>, f64) {
    let mut h = Matrix2::zeros();
    for (pa, pb) in a.points().iter().zip(b.points()) {
        h += pb * pa.transpose();
    }
    let svd = h.svd(true, true);
    let (mut u, v_t) = (svd.u.unwrap(), svd.v_t.unwrap());
    let mut sigma = svd.singular_values;
    if u.determinant() * v_t.determinant() < 0.0 {
        u.column_mut(1).neg_mut(); // singular values are sorted: index 1 is the smallest
        sigma[1] = -sigma[1];
    }
    (u * v_t, sigma.sum())
}

fn rotate(points: &[Point<2>], theta: f64) -> Vec<Point<2>> {
    let mut out = points.to_vec();
    planar::rotate_points(&mut out, theta);
    out
}

/// θ wrapped to (−π, π].
fn wrap(theta: f64) -> f64 {
    let t = theta.rem_euclid(2.0 * PI);
    if t > PI { t - 2.0 * PI } else { t }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn closed_form_equals_svd_route(xy in configs::<2>(2, 68)) {
        let (a, b) = (pre(&xy[0]), pre(&xy[1]));
        let (r_svd, trace) = svd_rotation(&a, &b);
        let rho = distance(&a, &b);
        // Eq. 9's arccos form is accurate away from 0 and π/2.
        if trace < 0.999 && trace > 1e-6 {
            prop_assert!((rho - trace.acos()).abs() < 1e-9, "{rho} vs acos {}", trace.acos());
        }
        // The rotation is unique unless ⟨z_a, z_b⟩ ≈ 0.
        let (re, im) = planar::inner(a.points(), b.points());
        if re.hypot(im) > 1e-6 {
            prop_assert!((optimal_rotation(&a, &b) - r_svd).amax() < 1e-9);
        }
        // The chord of the SVD route: the fast arccos path agrees to rounding.
        let chord: f64 = a.points().iter().zip(b.points()).map(|(p, q)| (p - r_svd.tr_mul(q)).norm_squared()).sum();
        prop_assert!((rho - 2.0 * (chord.sqrt() / 2.0).asin()).abs() < 1e-12);
        prop_assert_eq!(planar::distance(&a, &b), rho);
        prop_assert_eq!(planar::distance_points(a.points(), b.points()), rho);
        prop_assert!((re.hypot(im).min(1.0).acos() - rho).abs() < 1e-6);
    }

    #[test]
    fn closed_form_is_accurate_around_its_arccos_threshold(x in (3usize..68).prop_flat_map(config::<2>), noise in (3usize..68).prop_flat_map(config::<2>), e in -2.5..-0.3f64) {
        // Pairs at ρ ≈ 0.003 … 0.5 cross the closed form's switch from chord to arccos at 0.1.
        let k = x.len().min(noise.len());
        let y: Vec<Point<2>> = x[..k].iter().zip(&noise[..k]).map(|(p, q)| p + q * 10f64.powf(e)).collect();
        let (a, b) = (pre(&x[..k]), pre(&y));
        let (r_svd, _) = svd_rotation(&a, &b);
        let chord: f64 = a.points().iter().zip(b.points()).map(|(p, q)| (p - r_svd.tr_mul(q)).norm_squared()).sum();
        let rho = distance(&a, &b);
        prop_assert!((rho - 2.0 * (chord.sqrt() / 2.0).asin()).abs() < 1e-13, "{rho}");
    }

    #[test]
    fn rotation_angle_convention(x in (3usize..68).prop_flat_map(config::<2>), theta in -3.1..3.1f64, s in 0.01..100.0f64, t in prop::array::uniform2(-500.0..500.0f64)) {
        // b = s·R(θ)·a + t, counter-clockwise positive: rotation_angle(a, b) = θ.
        let moved: Vec<Point<2>> = rotate(&x, theta).iter().map(|p| p * s + Point::<2>::from(t)).collect();
        let (a, b) = (pre(&x), pre(&moved));
        prop_assert!((wrap(planar::rotation_angle(&a, &b) - theta)).abs() < 1e-9);
        prop_assert!((wrap(planar::rotation_angle(&b, &a) + theta)).abs() < 1e-9);
        // Rotating b by −θ aligns it to a; the 2D matrix is R(θ) and acts on rows.
        let back = rotate(b.points(), -planar::rotation_angle(&a, &b));
        prop_assert!(max_diff(&back, a.points()) < 1e-10);
        let r = optimal_rotation(&a, &b);
        let (st, ct) = theta.sin_cos();
        prop_assert!((r - Rotation::<2>::new(ct, -st, st, ct)).amax() < 1e-9);
    }

    #[test]
    fn geodesic_into_is_eq_10(xy in configs::<2>(2, 68), t in -0.5..1.5f64) {
        let (a, b) = (pre(&xy[0]), pre(&xy[1]));
        let mut out = vec![Point::<2>::zeros(); a.len()];
        planar::geodesic_into(a.points(), b.points(), t, &mut out);
        let g = geodesic(&a, &b, t);
        prop_assert_eq!(&out[..], g.points());
        // Eq. 10 literally, with b aligned to a by the SVD route.
        let rho = distance(&a, &b);
        prop_assume!(rho > 1e-3);
        let (r_svd, _) = svd_rotation(&a, &b);
        let eq10: Vec<Point<2>> = a
            .points()
            .iter()
            .zip(b.points())
            .map(|(p, q)| (p * ((1.0 - t) * rho).sin() + r_svd.tr_mul(q) * (t * rho).sin()) / rho.sin())
            .collect();
        prop_assert!(max_diff(&out, &eq10) < 1e-10);
    }

    #[test]
    fn slice_functions_accept_array_and_f32_storage(xy in configs::<2>(2, 68), t in 0.0..1.0f64) {
        let (a, b) = (pre(&xy[0]), pre(&xy[1]));
        let a64: Vec<[f64; 2]> = a.points().iter().map(|p| [p.x, p.y]).collect();
        let b32: Vec<[f32; 2]> = b.points().iter().map(|p| [p.x as f32, p.y as f32]).collect();
        let rho = distance(&a, &b);
        prop_assert_eq!(planar::distance_points(&a64, b.points()), rho);
        prop_assert_eq!(planar::inner(&a64, b.points()), planar::inner(a.points(), b.points()));
        prop_assert!((planar::distance_points(&a64, &b32) - rho).abs() < 1e-5);
        let (mut g64, mut g32) = (vec![Point::<2>::zeros(); a.len()], vec![Point::<2>::zeros(); a.len()]);
        planar::geodesic_into(&a64, b.points(), t, &mut g64);
        planar::geodesic_into(a.points(), &b32, t, &mut g32);
        let g = geodesic(&a, &b, t);
        prop_assert_eq!(&g64[..], g.points());
        prop_assert!(max_diff(&g32, &g64) < 1e-5);
    }

    #[test]
    fn inner_is_the_hermitian_product(xy in configs::<2>(1, 20)) {
        let (a, b) = (&xy[0], &xy[0].iter().rev().copied().collect::<Vec<_>>());
        let (re, im) = planar::inner(a, b);
        let (re_swapped, im_swapped) = planar::inner(b, a);
        prop_assert!((re - re_swapped).abs() < 1e-9 && (im + im_swapped).abs() < 1e-9);
        let direct: (f64, f64) = a.iter().zip(b).fold((0.0, 0.0), |(r, i), (p, q)| {
            // conj(p)·q with p = pₓ + i p_y.
            (r + p.x * q.x + p.y * q.y, i + p.x * q.y - p.y * q.x)
        });
        prop_assert!((re - direct.0).abs() < 1e-9 && (im - direct.1).abs() < 1e-9);
    }
}

#[test]
fn thirty_degrees_scaled_and_shifted_is_distance_zero() {
    // The reference pair (also in `tests/geomstats.rs`): a set vs a copy rotated 30°, scaled and shifted.
    let a: Vec<Point<2>> = (0..68)
        .map(|j| {
            let t = j as f64 * 0.37;
            Point::<2>::new(
                100.0 * t.cos() + 13.0 * (3.1 * t).sin(),
                80.0 * t.sin() + 7.0 * (1.7 * t).cos(),
            )
        })
        .collect();
    let b: Vec<Point<2>> = rotate(&a, 30f64.to_radians())
        .iter()
        .map(|p| p * 2.5 + Point::<2>::new(400.0, -120.0))
        .collect();
    let (za, zb) = (pre(&a), pre(&b));
    let al = align(&za, &zb);
    assert!(al.distance < 1e-14, "chord form gives {}", al.distance);
    assert!((planar::rotation_angle(&za, &zb).to_degrees() - 30.0).abs() < 1e-10);
    let same = planar::rotation_angle(&za, &za);
    assert!(same.abs() < 1e-15 && distance(&za, &za) == 0.0);
}

#[test]
fn orthogonal_shapes_are_at_a_right_angle() {
    // ⟨z_a, z_b⟩ = 0 for every rotation: distance π/2, any rotation optimal (identity).
    let a = pre(&[
        Point::<2>::new(1.0, 0.0),
        Point::<2>::new(-1.0, 0.0),
        Point::<2>::new(0.0, 0.0),
        Point::<2>::new(0.0, 0.0),
    ]);
    let b = pre(&[
        Point::<2>::new(0.0, 0.0),
        Point::<2>::new(0.0, 0.0),
        Point::<2>::new(1.0, 0.0),
        Point::<2>::new(-1.0, 0.0),
    ]);
    assert!((distance(&a, &b) - PI / 2.0).abs() < 1e-15);
    assert_eq!(optimal_rotation(&a, &b), Rotation::<2>::identity());
    assert_eq!(planar::rotation_angle(&a, &b), 0.0);
}
