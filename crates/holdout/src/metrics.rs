//! Scores of a fitting method on hold-out faces, from plain arrays.
//!
//! A method hands over, per face and jaw variant, an [`Estimate`]: its 68
//! fitted landmarks in 3D, in camera coordinates (glTF axes: +x right, +y
//! up, +z towards the viewer; any scale and translation, only their shape and
//! orientation count), and projected into the image (pixels). Then:
//!
//! - **pose error** (convention-free): the rotation `E` that best maps the
//!   centred fitted 3D landmarks onto the centred true ones (Kabsch, through
//!   `kendall_core::optimal_rotation`; scale plays no part), expressed in the
//!   true head frame, `E_h = Rᵀ·E·R` (R the true head rotation), less the
//!   method's constant model-frame offset `O` ([`FrameOffset`]): the error is
//!   the angle of `E_h·Oᵀ`, degrees. `O` is the chordal mean rotation of
//!   `E_h` over a separate set of *frontal* calibration faces
//!   ([`crate::Generator::calibration_face`]: other identities, expressions,
//!   cameras and noise than the test faces), estimated once per method
//!   ([`FrameOffset::calibrate`]) and never on the test faces. It removes a
//!   systematic tilt of a method's 3D landmarks (e.g. a model whose face
//!   profile leans differently from the truth's), not the pose errors;
//! - **3D landmark error**: the mean distance between the true 3D landmarks
//!   and the fitted ones after the best similarity transform (rotation,
//!   uniform scale, translation: Umeyama), over the true 3D outer
//!   inter-ocular distance ‖X₃₆ − X₄₅‖;
//! - **2D NME**: the mean pixel distance between the fitted 2D landmarks
//!   and the *noise-free* landmarks of the jaw variant the method was given,
//!   over their outer inter-ocular distance (36–45), all 68 points.

use crate::HoldoutError;
use crate::generator::{Face, Jaw};
use dlm::LANDMARK_COUNT;
use dlm::scheme::{OUTER_EYE_LEFT, OUTER_EYE_RIGHT};
use kendall_core::{Point, PreShape};
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// What a method reports for one face.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// The fitted 68 landmarks in 3D, camera coordinates (any scale and translation).
    pub landmarks_3d: [[f64; 3]; LANDMARK_COUNT],
    /// The fitted 68 landmarks projected into the image, pixels.
    pub landmarks_2d: [[f64; 2]; LANDMARK_COUNT],
    /// Time of the fit, milliseconds, when measured.
    pub millis: Option<f64>,
}

fn preshape(p: &[[f64; 3]], what: &'static str) -> Result<PreShape<3>, HoldoutError> {
    if !p.iter().flatten().all(|x| x.is_finite()) {
        return Err(HoldoutError::NonFinite { what });
    }
    let pts: Vec<Point<3>> = p.iter().map(|q| Point::<3>::from(*q)).collect();
    PreShape::try_new(&pts).map_err(|_| HoldoutError::Degenerate { what })
}

/// The rotation `E` with `to − t̄ ≈ s·E·(from − f̄)` (Kabsch), camera coordinates.
///
/// # Errors
/// [`HoldoutError::NonFinite`], [`HoldoutError::Degenerate`].
pub fn kabsch(
    from: &[[f64; 3]; LANDMARK_COUNT],
    to: &[[f64; 3]; LANDMARK_COUNT],
) -> Result<Rotation3<f64>, HoldoutError> {
    kabsch_points(from, to)
}

/// [`kabsch`] for any number of points (the same in both sets).
///
/// # Errors
/// [`HoldoutError::NonFinite`], [`HoldoutError::Degenerate`].
pub fn kabsch_points(from: &[[f64; 3]], to: &[[f64; 3]]) -> Result<Rotation3<f64>, HoldoutError> {
    let (a, b) = (
        preshape(to, "true 3D landmarks")?,
        preshape(from, "fitted 3D landmarks")?,
    );
    // a ≈ b·R for rows-as-points, i.e. a_j ≈ Rᵀ·b_j
    let r = kendall_core::optimal_rotation(&a, &b);
    Ok(Rotation3::from_matrix_unchecked(r.transpose()))
}

/// The chordal mean of rotations from their sum: the rotation nearest
/// (Frobenius) to it, its polar factor with the sign of the smallest
/// singular value flipped when that would be a reflection.
///
/// # Errors
/// [`HoldoutError::Degenerate`] when the SVD fails.
pub fn chordal_mean(sum: &Matrix3<f64>) -> Result<Rotation3<f64>, HoldoutError> {
    let svd = sum.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return Err(HoldoutError::Degenerate {
            what: "calibration rotations",
        });
    };
    let mut d = Matrix3::identity();
    if (u * vt).determinant() < 0.0 {
        d[(2, 2)] = -1.0; // nalgebra sorts singular values: the last is the smallest
    }
    Ok(Rotation3::from_matrix_unchecked(u * d * vt))
}

/// `E` in the true head frame: `Rᵀ·E·R`.
///
/// # Errors
/// As [`kabsch`].
pub fn head_frame_rotation(
    fitted: &[[f64; 3]; LANDMARK_COUNT],
    truth: &[[f64; 3]; LANDMARK_COUNT],
    true_rotation: &Rotation3<f64>,
) -> Result<Rotation3<f64>, HoldoutError> {
    let e = kabsch(fitted, truth)?;
    Ok(true_rotation.inverse() * e * true_rotation)
}

/// The pose error in degrees (see the module docs).
///
/// # Errors
/// As [`kabsch`].
pub fn pose_error_deg(
    fitted: &[[f64; 3]; LANDMARK_COUNT],
    truth: &[[f64; 3]; LANDMARK_COUNT],
    true_rotation: &Rotation3<f64>,
    offset: &FrameOffset,
) -> Result<f64, HoldoutError> {
    let eh = head_frame_rotation(fitted, truth, true_rotation)?;
    // Exact near 0, where `Rotation3::angle` can be NaN.
    Ok(model::rotation_angle_between(&eh, &offset.rotation()).to_degrees())
}

/// Mean 3D landmark distance after the best similarity transform, over the
/// true outer inter-ocular distance (see the module docs).
///
/// # Errors
/// As [`kabsch`].
pub fn landmark_error_3d(
    fitted: &[[f64; 3]; LANDMARK_COUNT],
    truth: &[[f64; 3]; LANDMARK_COUNT],
) -> Result<f64, HoldoutError> {
    let residuals = similarity_residuals(fitted, truth)?;
    let iod = (Vector3::from(truth[OUTER_EYE_RIGHT]) - Vector3::from(truth[OUTER_EYE_LEFT])).norm();
    if iod.is_nan() || iod <= 0.0 {
        return Err(HoldoutError::Degenerate {
            what: "true 3D landmarks (outer eye corners)",
        });
    }
    #[allow(clippy::cast_precision_loss)]
    let mean = residuals.iter().map(Vector3::norm).sum::<f64>() / LANDMARK_COUNT as f64;
    Ok(mean / iod)
}

/// The residuals `t_j − s·K·f_j` of the centred true points `t` and fitted
/// points `f` after the best similarity (Kabsch rotation `K`, then the
/// least-squares scale `s`; Umeyama), in the truth's units.
///
/// # Errors
/// As [`kabsch_points`].
pub fn similarity_residuals(
    fitted: &[[f64; 3]],
    truth: &[[f64; 3]],
) -> Result<Vec<Vector3<f64>>, HoldoutError> {
    let k = kabsch_points(fitted, truth)?;
    let centred = |p: &[[f64; 3]]| {
        let v: Vec<Vector3<f64>> = p.iter().map(|q| Vector3::from(*q)).collect();
        #[allow(clippy::cast_precision_loss)]
        let mean = v.iter().sum::<Vector3<f64>>() / v.len().max(1) as f64;
        v.into_iter().map(|q| q - mean).collect::<Vec<_>>()
    };
    let (f, t) = (centred(fitted), centred(truth));
    let rf: Vec<Vector3<f64>> = f.iter().map(|q| k * q).collect();
    let s = t.iter().zip(&rf).map(|(a, b)| a.dot(b)).sum::<f64>()
        / rf.iter().map(Vector3::norm_squared).sum::<f64>();
    Ok(t.iter().zip(&rf).map(|(a, b)| a - s * b).collect())
}

/// Mean 2D landmark distance over the truth's outer inter-ocular distance.
///
/// # Errors
/// [`HoldoutError::NonFinite`]; [`HoldoutError::Degenerate`] when the true
/// outer eye corners coincide.
pub fn nme_2d(
    fitted: &[[f64; 2]; LANDMARK_COUNT],
    truth: &[[f64; 2]; LANDMARK_COUNT],
) -> Result<f64, HoldoutError> {
    if !fitted.iter().flatten().all(|x| x.is_finite()) {
        return Err(HoldoutError::NonFinite {
            what: "fitted 2D landmarks",
        });
    }
    let d = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    let iod = d(truth[OUTER_EYE_RIGHT], truth[OUTER_EYE_LEFT]);
    if iod.is_nan() || iod <= 0.0 {
        return Err(HoldoutError::Degenerate {
            what: "true 2D landmarks (outer eye corners)",
        });
    }
    #[allow(clippy::cast_precision_loss)]
    let mean = fitted
        .iter()
        .zip(truth)
        .map(|(a, b)| d(*a, *b))
        .sum::<f64>()
        / LANDMARK_COUNT as f64;
    Ok(mean / iod)
}

/// A method's constant model-frame offset `O` (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrameOffset {
    /// `O` as a row-major matrix.
    pub rotation: [[f64; 3]; 3],
    /// Its angle, degrees.
    pub angle_deg: f64,
    /// Number of calibration faces.
    pub faces: usize,
}

impl FrameOffset {
    /// No offset.
    pub const NONE: Self = Self {
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        angle_deg: 0.0,
        faces: 0,
    };

    /// The offset of rotation `o`.
    #[must_use]
    pub fn from_rotation(o: &Rotation3<f64>, faces: usize) -> Self {
        let m = o.matrix();
        Self {
            rotation: [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[(i, j)])),
            angle_deg: o.angle().to_degrees(),
            faces,
        }
    }

    /// `O` as a rotation.
    #[must_use]
    pub fn rotation(&self) -> Rotation3<f64> {
        Rotation3::from_matrix_unchecked(Matrix3::from_fn(|i, j| self.rotation[i][j]))
    }

    /// The chordal mean of `E_h` over frontal calibration faces: the
    /// rotation nearest (Frobenius) to `Σ E_h` (its polar factor).
    ///
    /// # Errors
    /// [`HoldoutError::EmptyCalibration`]; the errors of [`kabsch`].
    pub fn calibrate<'a>(
        pairs: impl IntoIterator<Item = (&'a Face, &'a Estimate)>,
    ) -> Result<Self, HoldoutError> {
        let mut sum = Matrix3::zeros();
        let mut n = 0;
        for (face, est) in pairs {
            sum += head_frame_rotation(&est.landmarks_3d, &face.landmarks_3d, &face.rotation)?
                .matrix();
            n += 1;
        }
        if n == 0 {
            return Err(HoldoutError::EmptyCalibration);
        }
        Ok(Self::from_rotation(&chordal_mean(&sum)?, n))
    }
}

/// The scores of one fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Score {
    /// The face's index.
    pub face: usize,
    /// The jaw variant the method was given.
    pub jaw: Jaw,
    /// The true yaw, degrees.
    pub yaw_deg: f64,
    /// The face was seen in true perspective.
    pub perspective: bool,
    /// Pose error, degrees.
    pub pose_deg: f64,
    /// 3D landmark error / 3D IOD.
    pub landmark_3d: f64,
    /// 2D NME.
    pub nme: f64,
    /// Time of the fit, milliseconds.
    pub millis: Option<f64>,
}

/// Scores a method's estimate for `face` given the `jaw` variant.
///
/// # Errors
/// [`HoldoutError::NonFinite`], [`HoldoutError::Degenerate`] for unusable estimates.
pub fn score(
    face: &Face,
    jaw: Jaw,
    estimate: &Estimate,
    offset: &FrameOffset,
) -> Result<Score, HoldoutError> {
    Ok(Score {
        face: face.index,
        jaw,
        yaw_deg: face.yaw_deg(),
        perspective: face.scene.camera.is_perspective(),
        pose_deg: pose_error_deg(
            &estimate.landmarks_3d,
            &face.landmarks_3d,
            &face.rotation,
            offset,
        )?,
        landmark_3d: landmark_error_3d(&estimate.landmarks_3d, &face.landmarks_3d)?,
        nme: nme_2d(&estimate.landmarks_2d, face.clean(jaw))?,
        millis: estimate.millis,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A face-like 3D configuration (not a real face: enough for the metrics).
    fn shape() -> [[f64; 3]; LANDMARK_COUNT] {
        std::array::from_fn(|k| {
            let t = k as f64 * 0.37;
            [
                0.05 * t.sin(),
                0.06 * (1.3 * t).cos(),
                0.02 * (0.7 * t).sin() + 0.001 * k as f64,
            ]
        })
    }

    fn transform(
        p: &[[f64; 3]; LANDMARK_COUNT],
        r: &Rotation3<f64>,
        s: f64,
        t: [f64; 3],
    ) -> [[f64; 3]; LANDMARK_COUNT] {
        p.map(|q| {
            let x = s * (r * Vector3::from(q)) + Vector3::from(t);
            [x.x, x.y, x.z]
        })
    }

    #[test]
    fn a_perfect_fit_scores_zero() {
        let x = shape();
        let r = Rotation3::from_euler_angles(0.3, -0.5, 0.2);
        assert!(pose_error_deg(&x, &x, &r, &FrameOffset::NONE).unwrap() < 1e-6);
        assert!(landmark_error_3d(&x, &x).unwrap() < 1e-12);
        let p: [[f64; 2]; LANDMARK_COUNT] = x.map(|q| [1000.0 * q[0], 1000.0 * q[1]]);
        assert_eq!(nme_2d(&p, &p).unwrap(), 0.0);
    }

    #[test]
    fn a_known_rotation_scores_its_angle_whatever_the_pose() {
        let x = shape();
        for (axis, deg) in [
            (Vector3::x_axis(), 7.0),
            (Vector3::y_axis(), 3.5),
            (Vector3::z_axis(), 12.0),
        ] {
            let err = Rotation3::from_axis_angle(&axis, f64::to_radians(deg));
            for truth_r in [
                Rotation3::identity(),
                Rotation3::from_euler_angles(0.4, 0.9, -0.3),
            ] {
                let truth = transform(&x, &truth_r, 1.0, [0.0, 0.0, -0.6]);
                // the fit: the truth turned by `err` about its own centre, scaled, shifted
                let fitted = transform(&truth, &err, 800.0, [3.0, -2.0, 1.0]);
                let e = pose_error_deg(&fitted, &truth, &truth_r, &FrameOffset::NONE).unwrap();
                assert!((e - deg).abs() < 1e-6, "{deg}° scored {e}°");
            }
        }
    }

    #[test]
    fn similarity_transformed_truth_has_no_3d_error_but_a_deformed_one_has() {
        let x = shape();
        let r = Rotation3::from_euler_angles(-0.2, 1.1, 0.5);
        let y = transform(&x, &r, 3.7, [1.0, 2.0, 3.0]);
        assert!(landmark_error_3d(&y, &x).unwrap() < 1e-12);
        let mut z = y;
        z[30][2] += 0.2; // the nose tip pushed out
        assert!(landmark_error_3d(&z, &x).unwrap() > 1e-3);
    }

    #[test]
    fn nme_is_the_mean_error_over_the_outer_iod() {
        let truth: [[f64; 2]; LANDMARK_COUNT] =
            std::array::from_fn(|k| [k as f64, (k * k % 7) as f64]);
        let iod =
            ((truth[36][0] - truth[45][0]).powi(2) + (truth[36][1] - truth[45][1]).powi(2)).sqrt();
        let fitted = truth.map(|p| [p[0] + 3.0, p[1] - 4.0]);
        assert!((nme_2d(&fitted, &truth).unwrap() - 5.0 / iod).abs() < 1e-12);
        let mut bad = fitted;
        bad[3][0] = f64::NAN;
        assert!(matches!(
            nme_2d(&bad, &truth),
            Err(HoldoutError::NonFinite { .. })
        ));
    }

    #[test]
    fn degenerate_and_non_finite_estimates_are_errors() {
        let x = shape();
        let flat = [[1.0, 2.0, 3.0]; LANDMARK_COUNT];
        assert!(matches!(
            landmark_error_3d(&flat, &x),
            Err(HoldoutError::Degenerate { .. })
        ));
        let mut nan = x;
        nan[0][0] = f64::NAN;
        assert!(matches!(
            kabsch(&nan, &x),
            Err(HoldoutError::NonFinite { .. })
        ));
    }
}
