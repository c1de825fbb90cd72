//! The DLM constructions: invariances, distances and the nose-frame conventions.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

mod common;

use common::{face, face3d};
use dlm::scheme::{MIRROR, NOSE_BRIDGE_TOP, NOSE_TIP, NOSE_WING_LEFT, NOSE_WING_RIGHT};
use dlm::{Dlm, DlmError, DlmVariant, Landmarks};
use kendall_core::{Point, PreShape};
use nalgebra::{Rotation2, Rotation3, Unit, UnitQuaternion, Vector3, Vector4};
use proptest::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};

const VARIANTS: [DlmVariant; 2] = [DlmVariant::Paper, DlmVariant::Kendall];

fn points2(raw: &[[f64; 2]]) -> Vec<Point<2>> {
    raw.iter().map(|&p| Point::<2>::from(p)).collect()
}

fn points3(raw: &[[f64; 3]]) -> Vec<Point<3>> {
    raw.iter().map(|&p| Point::<3>::from(p)).collect()
}

fn max_diff<const M: usize>(a: &[Point<M>], b: &[Point<M>]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q).amax())
        .fold(0.0, f64::max)
}

/// 68 planar points in general position: the synthetic face with noise.
fn config2() -> impl Strategy<Value = Vec<Point<2>>> {
    prop::collection::vec((-15.0..15.0f64, -15.0..15.0f64), 68).prop_map(|noise| {
        face()
            .iter()
            .zip(noise)
            .map(|(p, (dx, dy))| Point::<2>::new(p[0] + dx, p[1] + dy))
            .collect()
    })
}

/// 68 spatial points in general position.
fn config3() -> impl Strategy<Value = Vec<Point<3>>> {
    prop::collection::vec((-10.0..10.0f64, -10.0..10.0f64, -10.0..10.0f64), 68).prop_map(|noise| {
        face3d()
            .iter()
            .zip(noise)
            .map(|(p, (dx, dy, dz))| Point::<3>::new(p[0] + dx, p[1] + dy, p[2] + dz))
            .collect()
    })
}

fn scale() -> impl Strategy<Value = f64> {
    (-6.0..6.0f64).prop_map(|e| 10f64.powf(e))
}

fn rotation3() -> impl Strategy<Value = Rotation3<f64>> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
        .prop_filter("a quaternion needs a direction", |(a, b, c, d)| {
            a * a + b * b + c * c + d * d > 0.01
        })
        .prop_map(|(a, b, c, d)| {
            UnitQuaternion::from_quaternion(Vector4::new(a, b, c, d).into()).to_rotation_matrix()
        })
}

/// What rounding allows after moving a face of size ~100·s by up to `t`:
/// the shift costs |t| / (100·s) relative digits.
fn tolerance(s: f64, t: f64) -> f64 {
    1e-12 * (1.0 + t / (100.0 * s))
}

fn similar2(p: &[Point<2>], theta: f64, s: f64, t: [f64; 2]) -> Vec<Point<2>> {
    let r = Rotation2::new(theta);
    p.iter().map(|q| r * q * s + Point::<2>::from(t)).collect()
}

fn similar3(p: &[Point<3>], r: &Rotation3<f64>, s: f64, t: [f64; 3]) -> Vec<Point<3>> {
    p.iter().map(|q| r * q * s + Point::<3>::from(t)).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn paper_2d_is_invariant_to_any_similarity(
        p in config2(), theta in -PI..PI, s in scale(), tx in -1e4..1e4f64, ty in -1e4..1e4f64,
    ) {
        let a = Dlm::new(&p, DlmVariant::Paper);
        let b = Dlm::new(&similar2(&p, theta, s, [tx, ty]), DlmVariant::Paper);
        let tol = tolerance(s, tx.abs().max(ty.abs()));
        prop_assert!(max_diff(a.points(), b.points()) < tol, "{}", max_diff(a.points(), b.points()));
        prop_assert!(a.distance(&b) < 100.0 * tol);
    }

    #[test]
    fn paper_3d_is_invariant_to_any_similarity(
        p in config3(), r in rotation3(), s in scale(),
        t in (-1e4..1e4f64, -1e4..1e4f64, -1e4..1e4f64),
    ) {
        let a = Dlm::new(&p, DlmVariant::Paper);
        let b = Dlm::new(&similar3(&p, &r, s, [t.0, t.1, t.2]), DlmVariant::Paper);
        let tol = tolerance(s, t.0.abs().max(t.1.abs()).max(t.2.abs()));
        prop_assert!(max_diff(a.points(), b.points()) < tol, "{}", max_diff(a.points(), b.points()));
        prop_assert!(a.distance(&b) < 100.0 * tol);
    }

    #[test]
    fn kendall_is_invariant_to_translation_and_scale_and_its_distance_to_rotation(
        p in config2(), q in config3(), theta in -PI..PI, r in rotation3(), s in scale(),
        t in (-1e4..1e4f64, -1e4..1e4f64, -1e4..1e4f64),
    ) {
        let tol = tolerance(s, t.0.abs().max(t.1.abs()).max(t.2.abs()));
        let a = Dlm::new(&p, DlmVariant::Kendall);
        let b = Dlm::new(&similar2(&p, 0.0, s, [t.0, t.1]), DlmVariant::Kendall);
        prop_assert!(max_diff(a.points(), b.points()) < tol);
        let c = Dlm::new(&similar2(&p, theta, s, [t.0, t.1]), DlmVariant::Kendall);
        prop_assert!(a.distance(&c) < 100.0 * tol);
        prop_assert!(max_diff(c.aligned_to(&a).unwrap().points(), a.points()) < 100.0 * tol);

        let a = Dlm::new(&q, DlmVariant::Kendall);
        let b = Dlm::new(&similar3(&q, &Rotation3::identity(), s, [t.0, t.1, t.2]), DlmVariant::Kendall);
        prop_assert!(max_diff(a.points(), b.points()) < tol);
        let c = Dlm::new(&similar3(&q, &r, s, [t.0, t.1, t.2]), DlmVariant::Kendall);
        prop_assert!(a.distance(&c) < 1e-7 + 100.0 * tol, "{}", a.distance(&c));
        prop_assert!(max_diff(c.aligned_to(&a).unwrap().points(), a.points()) < 1e-7 + 100.0 * tol);
    }

    #[test]
    fn distances_are_symmetric_zero_on_identity_bounded_and_metric_2d(
        a in config2(), b in config2(), c in config2(),
    ) {
        for v in VARIANTS {
            let (a, b, c) = (Dlm::new(&a, v), Dlm::new(&b, v), Dlm::new(&c, v));
            let (ab, ba, bc, ac) = (a.distance(&b), b.distance(&a), b.distance(&c), a.distance(&c));
            prop_assert!((ab - ba).abs() < 1e-12, "{v}: {ab} vs {ba}");
            prop_assert!(a.distance(&a) < 1e-12);
            let bound = if v == DlmVariant::Paper { PI } else { FRAC_PI_2 };
            prop_assert!((0.0..=bound).contains(&ab), "{v}: {ab}");
            prop_assert!(ac <= ab + bc + 1e-12, "{v}: {ac} > {ab} + {bc}");
        }
    }

    #[test]
    fn distances_are_symmetric_zero_on_identity_bounded_and_metric_3d(
        a in config3(), b in config3(), c in config3(),
    ) {
        for v in VARIANTS {
            let (a, b, c) = (Dlm::new(&a, v), Dlm::new(&b, v), Dlm::new(&c, v));
            let (ab, ba, bc, ac) = (a.distance(&b), b.distance(&a), b.distance(&c), a.distance(&c));
            prop_assert!((ab - ba).abs() < 1e-9, "{v}: {ab} vs {ba}");
            prop_assert!(a.distance(&a) < 1e-7);
            let bound = if v == DlmVariant::Paper { PI } else { FRAC_PI_2 };
            prop_assert!((0.0..=bound).contains(&ab), "{v}: {ab}");
            prop_assert!(ac <= ab + bc + 1e-9, "{v}: {ac} > {ab} + {bc}");
        }
    }

    #[test]
    fn paper_dlm_is_normalised_and_in_the_nose_frame(p in config2(), q in config3()) {
        let d2 = Dlm::new(&p, DlmVariant::Paper);
        let d3 = Dlm::new(&q, DlmVariant::Paper);
        prop_assert!((d2.points().iter().map(|v| v.norm()).sum::<f64>() - 1.0).abs() < 1e-12);
        prop_assert!((d3.points().iter().map(|v| v.norm()).sum::<f64>() - 1.0).abs() < 1e-12);
        prop_assert_eq!(d2.points()[NOSE_TIP], Point::<2>::zeros());
        prop_assert_eq!(d3.points()[NOSE_TIP], Point::<3>::zeros());
        // The bridge top is straight up the nose: −y.
        let b2 = d2.points()[NOSE_BRIDGE_TOP];
        prop_assert!(b2.x.abs() < 1e-14 && b2.y < 0.0, "{b2:?}");
        let b3 = d3.points()[NOSE_BRIDGE_TOP];
        prop_assert!(b3.x.abs() < 1e-14 && b3.z.abs() < 1e-14 && b3.y < 0.0, "{b3:?}");
        // The wing axis 31 → 35 lies in the x–y plane with +x.
        let w = d3.points()[NOSE_WING_LEFT] - d3.points()[NOSE_WING_RIGHT];
        prop_assert!(w.z.abs() < 1e-14 && w.x > 0.0, "{w:?}");
    }

    #[test]
    fn kendall_dlm_is_the_preshape(p in config2(), q in config3()) {
        let d2 = Dlm::new(&p, DlmVariant::Kendall);
        prop_assert_eq!(d2.preshape().unwrap(), &PreShape::new(&p));
        let c = d2.points().iter().sum::<Point<2>>();
        prop_assert!(c.norm() < 1e-14);
        let d3 = Dlm::new(&q, DlmVariant::Kendall);
        prop_assert!((d3.points().iter().map(|v| v.norm_squared()).sum::<f64>() - 1.0).abs() < 1e-12);
        prop_assert!(Dlm::new(&p, DlmVariant::Paper).preshape().is_none());
    }

    #[test]
    fn paper_dlm_of_the_mirror_image_is_the_mirrored_dlm(p in config2(), q in config3()) {
        let flipped2: Vec<Point<2>> = (0..68).map(|i| { let m = p[MIRROR[i]]; Point::<2>::new(-m.x, m.y) }).collect();
        let (a, b) = (Dlm::new(&p, DlmVariant::Paper), Dlm::new(&flipped2, DlmVariant::Paper));
        for i in 0..68 {
            let (u, v) = (b.points()[i], a.points()[MIRROR[i]]);
            prop_assert!((u.x + v.x).abs() < 1e-14 && (u.y - v.y).abs() < 1e-14, "{i}");
        }
        let flipped3: Vec<Point<3>> = (0..68).map(|i| { let m = q[MIRROR[i]]; Point::<3>::new(-m.x, m.y, m.z) }).collect();
        let (a, b) = (Dlm::new(&q, DlmVariant::Paper), Dlm::new(&flipped3, DlmVariant::Paper));
        for i in 0..68 {
            let (u, v) = (b.points()[i], a.points()[MIRROR[i]]);
            prop_assert!((u.x + v.x).abs() < 1e-14 && (u.yz() - v.yz()).amax() < 1e-14, "{i}");
        }
    }
}

#[test]
fn an_upright_face_keeps_the_image_orientation() {
    let f = points2(&face());
    let d = Dlm::new(&f, DlmVariant::Paper);
    let s: f64 = f.iter().map(|p| (p - f[NOSE_TIP]).norm()).sum();
    // The bridge of the synthetic face is exactly vertical: T is the identity.
    assert!(
        max_diff(
            d.points(),
            &f.iter().map(|p| (p - f[NOSE_TIP]) / s).collect::<Vec<_>>()
        ) < 1e-15
    );
}

#[test]
fn a_frontal_3d_dlm_projects_onto_the_2d_dlm_of_its_image() {
    // Its nose frame lies in the image plane, so dropping z of the 3D DLM gives
    // the 2D DLM of the orthographic image (x right, y down), up to scale —
    // for any pose of the head, since the 3D DLM does not depend on it.
    let head = points3(&face3d());
    let image: Vec<Point<2>> = head
        .iter()
        .map(|p| Point::<2>::new(3.0 * p.x + 320.0, -3.0 * p.y + 240.0))
        .collect();
    let d2 = Dlm::new(&image, DlmVariant::Paper);
    let r = Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::new(0.3, -1.0, 0.2)), 0.7);
    let d3 = Dlm::new(
        &similar3(&head, &r, 0.01, [1.0, 2.0, 3.0]),
        DlmVariant::Paper,
    );
    let projected: Vec<Point<2>> = d3.points().iter().map(|p| p.xy()).collect();
    let projected = Dlm::new(
        &projected.iter().map(|p| p * 1e3).collect::<Vec<_>>(),
        DlmVariant::Paper,
    );
    assert!(max_diff(projected.points(), d2.points()) < 1e-12);
}

#[test]
fn from_landmarks_matches_new() {
    let l = Landmarks::try_from_points(&face()).unwrap();
    for v in VARIANTS {
        let d = Dlm::try_from_landmarks(&l, v).unwrap();
        assert_eq!(d, Dlm::new(&points2(&face()), v));
        assert_eq!(d.variant(), v);
        assert_eq!((d.len(), d.is_empty()), (68, false));
    }
}

#[test]
fn extreme_scales_give_the_same_dlm() {
    let f = points2(&face());
    for v in VARIANTS {
        let a = Dlm::new(&f, v);
        for s in [1e-150, 1e150] {
            let b = Dlm::new(&f.iter().map(|p| p * s).collect::<Vec<_>>(), v);
            assert!(max_diff(a.points(), b.points()) < 1e-13, "{v} {s}");
        }
    }
}

#[test]
fn undefined_constructions_are_errors_not_nans() {
    let f = points2(&face());
    let g = points3(&face3d());
    for v in VARIANTS {
        let same = vec![Point::<2>::new(3.0, 4.0); 68];
        assert_eq!(Dlm::try_new(&same, v), Err(DlmError::ZeroSize), "{v}");
        let same = vec![Point::<3>::new(3.0, 4.0, 5.0); 68];
        assert_eq!(Dlm::try_new(&same, v), Err(DlmError::ZeroSize), "{v}");
        let mut bad = f.clone();
        bad[7].y = f64::NAN;
        assert_eq!(
            Dlm::try_new(&bad, v),
            Err(DlmError::NonFinite { index: 7 }),
            "{v}"
        );
    }
    let e = Dlm::try_new(&f[..67], DlmVariant::Paper).unwrap_err();
    assert_eq!(
        e,
        DlmError::WrongPointCount {
            variant: DlmVariant::Paper,
            expected: 68,
            got: 67
        }
    );
    assert!(
        e.to_string().contains("paper DLM needs 68 points, got 67"),
        "{e}"
    );
    let e = Dlm::try_new(&f[..2], DlmVariant::Kendall).unwrap_err();
    assert_eq!(
        e,
        DlmError::WrongPointCount {
            variant: DlmVariant::Kendall,
            expected: 3,
            got: 2
        }
    );
    assert_eq!(Dlm::try_new(&f[..3], DlmVariant::Kendall).unwrap().len(), 3);

    // Bridge top on the nose tip, in 2D and 3D.
    let mut bad = f.clone();
    bad[NOSE_BRIDGE_TOP] = bad[NOSE_TIP];
    let e = Dlm::try_new(&bad, DlmVariant::Paper).unwrap_err();
    assert!(
        matches!(e, DlmError::DegenerateNoseFrame(m) if m.contains("(27)")),
        "{e}"
    );
    assert!(Dlm::try_new(&bad, DlmVariant::Kendall).is_ok());
    let mut bad = g.clone();
    bad[NOSE_BRIDGE_TOP] = bad[NOSE_TIP];
    assert!(matches!(
        Dlm::try_new(&bad, DlmVariant::Paper),
        Err(DlmError::DegenerateNoseFrame(_))
    ));
    // Wings on one point, and wings parallel to the bridge.
    let mut bad = g.clone();
    bad[NOSE_WING_LEFT] = bad[NOSE_WING_RIGHT];
    let e = Dlm::try_new(&bad, DlmVariant::Paper).unwrap_err();
    assert!(e.to_string().contains("coincide"), "{e}");
    let mut bad = g.clone();
    let bridge = bad[NOSE_TIP] - bad[NOSE_BRIDGE_TOP];
    bad[NOSE_WING_LEFT] = bad[NOSE_WING_RIGHT] + 0.5 * bridge;
    let e = Dlm::try_new(&bad, DlmVariant::Paper).unwrap_err();
    assert!(e.to_string().contains("parallel"), "{e}");
    // Every other point on the nose tip still has a size: only 30 = all is zero.
    let mut tip = vec![f[NOSE_TIP]; 68];
    tip[NOSE_BRIDGE_TOP] = f[NOSE_BRIDGE_TOP];
    assert!(Dlm::try_new(&tip, DlmVariant::Paper).is_ok());
}

#[test]
fn comparisons_need_the_same_variant_and_size() {
    let f = points2(&face());
    let (p, k) = (
        Dlm::new(&f, DlmVariant::Paper),
        Dlm::new(&f, DlmVariant::Kendall),
    );
    let e = p.try_distance(&k).unwrap_err();
    assert_eq!(
        e,
        DlmError::VariantMismatch {
            left: DlmVariant::Paper,
            right: DlmVariant::Kendall
        }
    );
    assert!(e.to_string().contains("paper") && e.to_string().contains("kendall"));
    assert!(k.aligned_to(&p).is_err());
    let short = Dlm::new(&f[..10], DlmVariant::Kendall);
    assert_eq!(
        k.try_distance(&short),
        Err(DlmError::PointCountMismatch {
            left: 68,
            right: 10
        })
    );
    assert!(short.aligned_to(&k).is_err());
    assert_eq!(p.aligned_to(&p).unwrap(), p);
}
