//! The distance of a configuration to itself is 0, also when it is extremely
//! ill-conditioned (one point far from the rest).

use kendall_core::{PreShape, distance};
use nalgebra::Vector3;

#[test]
fn a_far_outlier_does_not_make_the_self_distance_positive() {
    // 67 points near 200 and one at 1e7: the pre-shape is nearly one point,
    // its cross-covariance nearly rank one. The 3D distance to itself was
    // 3.8e-6 (2D gave 0).
    let mut points: Vec<Vector3<f64>> = (0..68)
        .map(|i| {
            let t = f64::from(i);
            Vector3::new(
                200.0 + (t * 0.7).sin() * 30.0,
                210.0 + (t * 1.3).cos() * 25.0,
                190.0 + t * 0.5,
            )
        })
        .collect();
    points[30] = Vector3::new(1e7, 200.0, 200.0);
    let z = PreShape::<3>::new(&points);
    let d = distance(&z, &z);
    assert!(d < 1e-12, "self distance {d:e}");
    // And a copy with a rounding-level change stays tiny.
    let mut moved = points.clone();
    moved[0].x += 1e-9;
    let d = distance(&z, &PreShape::<3>::new(&moved));
    assert!(d < 1e-9, "near-self distance {d:e}");
}
