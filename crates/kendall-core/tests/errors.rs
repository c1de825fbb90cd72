//! Every operation refuses bad input with a typed error and never returns NaN.
#![allow(clippy::unwrap_used)] // tests may unwrap

use kendall_core::*;
use proptest::prelude::*;

fn pts2(v: &[[f64; 2]]) -> Vec<Point<2>> {
    v.iter().map(|&p| Point::<2>::from(p)).collect()
}

fn tri() -> PreShape2 {
    PreShape::new(&pts2(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]))
}

fn quad() -> PreShape2 {
    PreShape::new(&pts2(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 2.0]]))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn coincident_points_have_zero_size(k in 2usize..80, p in prop::array::uniform3(-1e6..1e6f64)) {
        let x = vec![Point::<3>::from(p); k];
        prop_assert_eq!(PreShape::try_new(&x), Err(KendallError::ZeroSize));
    }

    #[test]
    fn non_finite_coordinates_are_reported_with_their_index(
        k in 2usize..40, index in 0usize..40, axis in 0usize..3, bad in prop::sample::select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY])
    ) {
        let index = index % k;
        let mut x: Vec<Point<3>> = (0..k).map(|j| Point::<3>::new(j as f64, (j * j) as f64, 1.0)).collect();
        x[index][axis] = bad;
        prop_assert_eq!(PreShape::try_new(&x), Err(KendallError::NonFinite { index }));
    }

    #[test]
    fn extreme_magnitudes_still_give_a_preshape(e in -300i32..300, k in 2usize..20) {
        let scale = 10f64.powi(e);
        let x: Vec<Point<2>> = (0..k).map(|j| Point::<2>::new(scale * j as f64, -scale * (j % 3) as f64)).collect();
        let z = PreShape::try_new(&x).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let n2: f64 = z.points().iter().map(|p| p.norm_squared()).sum();
        prop_assert!((n2 - 1.0).abs() < 1e-12);
    }
}

#[test]
fn too_few_points() {
    assert_eq!(
        PreShape::<2>::try_new(&[]),
        Err(KendallError::TooFewPoints { needed: 2, got: 0 })
    );
    assert_eq!(
        PreShape::try_new(&pts2(&[[1.0, 2.0]])),
        Err(KendallError::TooFewPoints { needed: 2, got: 1 })
    );
}

#[test]
fn below_relative_resolution_is_zero_size() {
    let x = pts2(&[[1e6, 1e6], [1e6 + 1e-7, 1e6], [1e6, 1e6]]);
    assert_eq!(PreShape::try_new(&x), Err(KendallError::ZeroSize));
    let all_zero = pts2(&[[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]);
    assert_eq!(PreShape::try_new(&all_zero), Err(KendallError::ZeroSize));
}

#[test]
#[should_panic(expected = "zero size")]
fn new_panics_on_zero_size() {
    let _ = PreShape::new(&pts2(&[[3.0, 3.0], [3.0, 3.0]]));
}

#[test]
fn mismatched_point_counts() {
    let (a, b) = (tri(), quad());
    let e = KendallError::PointCountMismatch { left: 3, right: 4 };
    assert_eq!(try_distance(&a, &b), Err(e.clone()));
    assert_eq!(try_optimal_rotation(&a, &b), Err(e.clone()));
    assert_eq!(try_align(&a, &b).map(|al| al.distance), Err(e.clone()));
    assert_eq!(try_geodesic(&a, &b, 0.5), Err(e.clone()));
    assert_eq!(try_log(&a, &b), Err(e.clone()));
    assert_eq!(planar::try_distance(&a, &b), Err(e.clone()));
    assert_eq!(planar::try_rotation_angle(&a, &b), Err(e.clone()));
    assert_eq!(try_exp(&a, &Tangent::zero(4)), Err(e.clone()));
    assert_eq!(try_horizontal_part(&a, &Tangent::zero(4)), Err(e.clone()));
    assert_eq!(
        a.try_aligned_to(&b),
        Err(KendallError::PointCountMismatch { left: 4, right: 3 })
    );
    assert_eq!(try_frechet_mean(&[a, b], FrechetOptions::default()), Err(e));
}

#[test]
#[should_panic(expected = "distance: the configurations have 3 and 4 points")]
fn distance_panics_on_mismatch() {
    let _ = distance(&tri(), &quad());
}

#[test]
fn non_finite_geodesic_parameter() {
    for t in [f64::NAN, f64::INFINITY] {
        assert!(matches!(
            try_geodesic(&tri(), &tri(), t),
            Err(KendallError::InvalidParameter { name: "t", .. })
        ));
    }
}

#[test]
fn non_finite_tangent() {
    let v = vec![Point::<2>::zeros(), Point::<2>::new(0.0, f64::NAN)];
    assert_eq!(
        Tangent::try_new(v),
        Err(KendallError::NonFinite { index: 1 })
    );
}

#[test]
fn frechet_mean_errors() {
    assert_eq!(
        try_frechet_mean::<2>(&[], FrechetOptions::default()),
        Err(KendallError::EmptySet)
    );
    let bad_tol = FrechetOptions {
        tolerance: f64::NAN,
        ..FrechetOptions::default()
    };
    assert!(matches!(
        try_frechet_mean(&[tri()], bad_tol),
        Err(KendallError::InvalidParameter {
            name: "tolerance",
            ..
        })
    ));
    let other = PreShape::new(&pts2(&[[0.0, 0.0], [3.0, 0.0], [0.0, 1.0]]));
    let no_steps = FrechetOptions {
        max_iterations: 0,
        ..FrechetOptions::default()
    };
    match try_frechet_mean(&[tri(), other], no_steps) {
        Err(KendallError::NotConverged {
            iterations: 0,
            residual,
            ..
        }) => assert!(residual > 0.0),
        r => panic!("expected NotConverged, got {r:?}"),
    }
    // A single shape is its own mean at once.
    let m = frechet_mean(&[tri()], FrechetOptions::default());
    assert_eq!((m.iterations, m.mean), (0, tri()));
}

#[test]
fn degenerate_configurations_give_finite_results() {
    // Collinear points in 3D (the rotation about their line is free) and
    // identical shapes: every output is finite.
    let line: Vec<Point<3>> = (0..5)
        .map(|j| Point::<3>::new(j as f64, 2.0 * j as f64, -(j as f64)))
        .collect();
    let other: Vec<Point<3>> = (0..5)
        .map(|j| Point::<3>::new((j * j) as f64, 1.0, j as f64))
        .collect();
    let (a, b) = (PreShape::new(&line), PreShape::new(&other));
    for (p, q) in [(&a, &a), (&a, &b), (&b, &a)] {
        let al = align(p, q);
        assert!(al.distance.is_finite() && al.rotation.iter().all(|c| c.is_finite()));
        assert!((al.rotation.determinant() - 1.0).abs() < 1e-12);
        assert!(
            log(p, q)
                .vectors()
                .iter()
                .all(|v| v.iter().all(|c| c.is_finite()))
        );
        assert!(
            geodesic(p, q, 0.3)
                .points()
                .iter()
                .all(|v| v.iter().all(|c| c.is_finite()))
        );
        let h = horizontal_part(p, &log(p, q));
        assert!(h.vectors().iter().all(|v| v.iter().all(|c| c.is_finite())));
    }
    assert!(distance(&a, &a) < 1e-12);
}
