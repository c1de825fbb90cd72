//! Camera algebra of the search: the camera rotation `Q = F · R_head` and the
//! view direction `v = q₃` (third row of Q), on nalgebra types.
//!
//! `R_head = Rz(roll) · Rx(pitch) · Ry(yaw)` is [`model::head_rotation`] (the
//! convention is documented in `model`'s camera module). A head-frame point X
//! lands at pixel `scale · (q₁·X, q₂·X) + translation`, with `q₁ = r₁`,
//! `q₂ = −r₂`, `q₃ = q₁ × q₂ = −r₃` (rows of R_head: r₁, r₂, r₃). The 2D Kendall
//! distance of the projection depends on `v = q₃` alone (see the `energy` module).

use nalgebra::{Matrix3, Vector3};

/// A 3-vector.
pub(crate) type Vec3 = Vector3<f64>;
/// A 3×3 matrix.
pub(crate) type Mat3 = Matrix3<f64>;

/// Row `i` of a matrix as a column vector.
#[inline]
pub(crate) fn row(m: &Mat3, i: usize) -> Vec3 {
    m.row(i).transpose()
}

/// `a / |a|`, computed as `a · (1/|a|)` (the form the searches were measured
/// with, kept so fits stay bit-reproducible); `None` for a (numerically) zero
/// or non-finite vector.
#[inline]
pub(crate) fn unit(a: Vec3) -> Option<Vec3> {
    let n = a.norm();
    (n > 1e-300 && n.is_finite()).then(|| a * (1.0 / n))
}

/// `F · R` with `F = diag(1, −1, −1)`: negates rows 2 and 3.
pub(crate) fn camera_from_head(r: &Mat3) -> Mat3 {
    let mut q = *r;
    q.row_mut(1).neg_mut();
    q.row_mut(2).neg_mut();
    q
}

/// `R_head = F · Q` (F is its own inverse).
pub(crate) fn head_from_camera(q: &Mat3) -> Mat3 {
    camera_from_head(q)
}

/// The view direction `v = q₃ = −r₃` of a head pose.
pub(crate) fn view_of_head(r: &Mat3) -> Vec3 {
    -row(r, 2)
}

/// `R_head` of (yaw, pitch, roll) in radians as a matrix.
pub(crate) fn head_matrix(yaw: f64, pitch: f64, roll: f64) -> Mat3 {
    model::head_rotation(yaw, pitch, roll).into_inner()
}

/// A camera rotation Q with third row `v` and no roll: `Q = F · Rx(pitch) · Ry(yaw)`
/// with `v = (cos p sin y, −sin p, −cos p cos y)`.
pub(crate) fn camera_of_view(v: Vec3) -> Mat3 {
    let pitch = (-v[1]).clamp(-1.0, 1.0).asin();
    let yaw = v[0].atan2(-v[2]);
    camera_from_head(&head_matrix(yaw, pitch, 0.0))
}

/// Two unit vectors `t₁, t₂` with `(t₁, t₂, v)` orthonormal and right-handed.
pub(crate) fn tangent_basis(v: Vec3) -> (Vec3, Vec3) {
    // The axis least aligned with v keeps the cross product well conditioned.
    let a = v.abs();
    let e = if a[0] <= a[1] && a[0] <= a[2] {
        Vec3::x()
    } else if a[1] <= a[2] {
        Vec3::y()
    } else {
        Vec3::z()
    };
    let t1 = unit(e.cross(&v)).unwrap_or_else(Vec3::x);
    let t2 = v.cross(&t1);
    (t1, t2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]
        #[test]
        fn camera_of_view_has_that_view(y in -3.0f64..3.0, p in -1.5f64..1.5) {
            let v = view_of_head(&head_matrix(y, p, 0.3));
            let q = camera_of_view(v);
            for k in 0..3 { prop_assert!((q[(2, k)] - v[k]).abs() < 1e-12); }
            prop_assert!((row(&q, 0).cross(&row(&q, 1)).dot(&row(&q, 2)) - 1.0).abs() < 1e-12);
        }

        #[test]
        fn tangent_basis_is_orthonormal(y in -3.0f64..3.0, p in -1.5f64..1.5) {
            let v = view_of_head(&head_matrix(y, p, 0.0));
            let (t1, t2) = tangent_basis(v);
            prop_assert!((t1.norm() - 1.0).abs() < 1e-12 && (t2.norm() - 1.0).abs() < 1e-12);
            prop_assert!(t1.dot(&t2).abs() < 1e-12 && t1.dot(&v).abs() < 1e-12);
            prop_assert!((t1.cross(&t2).dot(&v) - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn positive_yaw_turns_the_nose_to_the_image_right() {
        let q = camera_from_head(&head_matrix(0.3, 0.0, 0.0));
        // The nose (+z) projects to positive image x.
        assert!(row(&q, 0).dot(&Vec3::z()) > 0.0);
    }
}
