//! Head-pose algebra: `R_head = Rz(roll) · Rx(pitch) · Ry(yaw)`, the camera
//! rotation `Q = F · R_head` and the view direction `v = q₃` (third row of Q).
//!
//! Under the camera of [`crate::Fit`] a head-frame point X lands at pixel
//! `scale · (q₁·X, q₂·X) + translation`, with `q₁ = r₁`, `q₂ = −r₂`, `q₃ = q₁ × q₂ = −r₃`
//! (rows of R_head: r₁, r₂, r₃). The 2D Kendall distance of the projection
//! depends on `v = q₃` alone (see [`crate::energy`]).

/// A 3-vector.
pub(crate) type Vec3 = [f64; 3];
/// A 3×3 matrix, row-major.
pub(crate) type Mat3 = [[f64; 3]; 3];

#[inline]
pub(crate) fn dot3(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
pub(crate) fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
pub(crate) fn scale3(a: Vec3, s: f64) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

#[inline]
pub(crate) fn add3(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline]
pub(crate) fn norm3(a: Vec3) -> f64 {
    dot3(a, a).sqrt()
}

/// `a / |a|`; `None` for a (numerically) zero vector.
#[inline]
pub(crate) fn normalize3(a: Vec3) -> Option<Vec3> {
    let n = norm3(a);
    (n > 1e-300 && n.is_finite()).then(|| scale3(a, 1.0 / n))
}

/// `A · B`.
pub(crate) fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

/// Rotation about +x by `a` radians.
pub(crate) fn rot_x(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}

/// Rotation about +y by `a` radians.
pub(crate) fn rot_y(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

/// Rotation about +z by `a` radians.
pub(crate) fn rot_z(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

/// `R_head = Rz(roll) · Rx(pitch) · Ry(yaw)`, angles in radians.
#[must_use]
pub fn head_rotation(yaw: f64, pitch: f64, roll: f64) -> [[f64; 3]; 3] {
    mat_mul(&rot_z(roll), &mat_mul(&rot_x(pitch), &rot_y(yaw)))
}

/// The (yaw, pitch, roll) in radians of a rotation `R = Rz(roll) · Rx(pitch) · Ry(yaw)`.
///
/// Row 3 of R is `(−cos p sin y, sin p, cos p cos y)` and `R₀₁ = −sin r cos p`,
/// `R₁₁ = cos r cos p`; pitch is taken in [−90°, 90°].
#[must_use]
pub fn yaw_pitch_roll(r: &[[f64; 3]; 3]) -> (f64, f64, f64) {
    let pitch = r[2][1].clamp(-1.0, 1.0).asin();
    let yaw = (-r[2][0]).atan2(r[2][2]);
    let roll = (-r[0][1]).atan2(r[1][1]);
    (yaw, pitch, roll)
}

/// The geodesic angle between two rotations, radians: `arccos((tr(A Bᵀ) − 1)/2)`,
/// computed as `2·asin(‖A − B‖_F / √8)` for precision near 0.
#[must_use]
pub fn rotation_angle_between(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> f64 {
    let mut d2 = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            d2 += (a[i][j] - b[i][j]).powi(2);
        }
    }
    // ‖A − B‖_F² = 4 (1 − cos θ) = 8 sin²(θ/2).
    2.0 * (d2.sqrt() / 8f64.sqrt()).min(1.0).asin()
}

/// `F · R` with `F = diag(1, −1, −1)`: flips rows 2 and 3.
pub(crate) fn camera_from_head(r: &Mat3) -> Mat3 {
    [r[0], scale3(r[1], -1.0), scale3(r[2], -1.0)]
}

/// `R_head = F · Q` (F is its own inverse).
pub(crate) fn head_from_camera(q: &Mat3) -> Mat3 {
    camera_from_head(q)
}

/// The view direction `v = q₃ = −r₃` of a head pose.
pub(crate) fn view_of_head(r: &Mat3) -> Vec3 {
    scale3(r[2], -1.0)
}

/// A camera rotation Q with third row `v` and no roll: `Q = F · Rx(pitch) · Ry(yaw)`
/// with `v = (cos p sin y, −sin p, −cos p cos y)`.
pub(crate) fn camera_of_view(v: Vec3) -> Mat3 {
    let pitch = (-v[1]).clamp(-1.0, 1.0).asin();
    let yaw = v[0].atan2(-v[2]);
    camera_from_head(&head_rotation(yaw, pitch, 0.0))
}

/// Two unit vectors `t₁, t₂` with `(t₁, t₂, v)` orthonormal and right-handed.
pub(crate) fn tangent_basis(v: Vec3) -> (Vec3, Vec3) {
    // The axis least aligned with v keeps the cross product well conditioned.
    let a = v.map(f64::abs);
    let e = if a[0] <= a[1] && a[0] <= a[2] {
        [1.0, 0.0, 0.0]
    } else if a[1] <= a[2] {
        [0.0, 1.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    };
    let t1 = normalize3(cross(e, v)).unwrap_or([1.0, 0.0, 0.0]);
    let t2 = cross(v, t1);
    (t1, t2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]
        #[test]
        fn euler_round_trip(y in -3.0f64..3.0, p in -1.5f64..1.5, r in -3.0f64..3.0) {
            let m = head_rotation(y, p, r);
            let (y2, p2, r2) = yaw_pitch_roll(&m);
            prop_assert!((y - y2).abs() < 1e-9 && (p - p2).abs() < 1e-9 && (r - r2).abs() < 1e-9);
            // Orthonormal with det +1.
            let mt = [[m[0][0], m[1][0], m[2][0]], [m[0][1], m[1][1], m[2][1]], [m[0][2], m[1][2], m[2][2]]];
            let i = mat_mul(&m, &mt);
            for a in 0..3 { for b in 0..3 {
                prop_assert!((i[a][b] - f64::from(u8::from(a == b))).abs() < 1e-12);
            }}
            prop_assert!((dot3(cross(m[0], m[1]), m[2]) - 1.0).abs() < 1e-12);
        }

        #[test]
        fn camera_of_view_has_that_view(y in -3.0f64..3.0, p in -1.5f64..1.5) {
            let v = view_of_head(&head_rotation(y, p, 0.3));
            let q = camera_of_view(v);
            for k in 0..3 { prop_assert!((q[2][k] - v[k]).abs() < 1e-12); }
            prop_assert!((dot3(cross(q[0], q[1]), q[2]) - 1.0).abs() < 1e-12);
        }

        #[test]
        fn angle_between_matches_trace_form(y in -1.0f64..1.0, p in -1.0f64..1.0, r in -1.0f64..1.0) {
            let a = head_rotation(y, p, r);
            let b = head_rotation(0.2, -0.1, 0.05);
            let bt = [[b[0][0], b[1][0], b[2][0]], [b[0][1], b[1][1], b[2][1]], [b[0][2], b[1][2], b[2][2]]];
            let m = mat_mul(&a, &bt);
            let c = ((m[0][0] + m[1][1] + m[2][2] - 1.0) / 2.0).clamp(-1.0, 1.0);
            prop_assert!((rotation_angle_between(&a, &b) - c.acos()).abs() < 1e-7);
        }
    }

    #[test]
    fn positive_yaw_turns_the_nose_to_the_image_right() {
        let r = head_rotation(0.3, 0.0, 0.0);
        let q = camera_from_head(&r);
        // The nose (+z) projects to positive image x.
        assert!(dot3(q[0], [0.0, 0.0, 1.0]) > 0.0);
    }
}
