//! The camera fit: given the fitted 3D landmark set and the view direction,
//! the roll, scale and translation that place it on the image, in closed form.
//!
//! With `Q₀` the roll-free camera of the view ([`crate::pose`]), the projection
//! `y_j = P·Q₀·X_j` is matched to the image landmarks `z_j` by a 2D similarity:
//! identifying points with complex numbers, `z − z̄ ≈ λ (y − ȳ)` with
//! `λ = s·e^{iψ} = Σ conj(y'_j) z'_j / Σ |y'_j|²` (least squares). Then
//! `Q = Rz_img(ψ)·Q₀`, `R_head = F·Q`, and the translation puts the centroid
//! of the landmarks on the image centroid.

use crate::energy::K;
use crate::pose::{Mat3, Vec3, camera_of_view, head_from_camera, row};
use model::{Camera, FitError, Pose};
use nalgebra::Rotation3;

/// The camera placing `x` (head frame) seen from `view` on `points`, and the
/// projected landmarks.
#[derive(Debug, Clone)]
pub(crate) struct PlacedCamera {
    pub camera: Camera,
    pub pose: Pose,
    pub fitted: Vec<[f64; 2]>,
}

/// Fits roll, scale and translation (module docs).
///
/// # Errors
/// [`FitError::DegenerateLandmarks`] when the projection has zero size.
pub(crate) fn place(
    points: &[[f64; 2]; K],
    x: &[[f64; 3]; K],
    view: Vec3,
) -> Result<PlacedCamera, FitError> {
    let q0 = camera_of_view(view);
    let (r0, r1) = (row(&q0, 0), row(&q0, 1));
    let proj = x.map(|p| {
        let p = Vec3::from(p);
        [r0.dot(&p), r1.dot(&p)]
    });
    let mean = |v: &[[f64; 2]; K]| {
        let (sx, sy) = v.iter().fold((0.0, 0.0), |(a, b), p| (a + p[0], b + p[1]));
        [sx / K as f64, sy / K as f64]
    };
    let (pm, sm) = (mean(&proj), mean(points));
    let (mut re, mut im, mut yy) = (0.0, 0.0, 0.0);
    for (y, z) in proj.iter().zip(points) {
        let (y0, y1, z0, z1) = (y[0] - pm[0], y[1] - pm[1], z[0] - sm[0], z[1] - sm[1]);
        // conj(y)·z
        re += y0 * z0 + y1 * z1;
        im += y0 * z1 - y1 * z0;
        yy += y0 * y0 + y1 * y1;
    }
    if !(yy > 0.0) {
        return Err(FitError::DegenerateLandmarks(
            "the fitted projection has zero size".into(),
        ));
    }
    let scale = re.hypot(im) / yy;
    let (sp, cp) = im.atan2(re).sin_cos();
    let q1 = r0 * cp - r1 * sp;
    let q2 = r0 * sp + r1 * cp;
    let q = Mat3::from_rows(&[q1.transpose(), q2.transpose(), q0.row(2).into_owned()]);
    let xm = x
        .iter()
        .fold(Vec3::zeros(), |a, p| a + Vec3::from(*p))
        .map(|c| c / K as f64);
    let translation = [sm[0] - scale * q1.dot(&xm), sm[1] - scale * q2.dot(&xm)];
    let rotation = Rotation3::from_matrix_unchecked(head_from_camera(&q));
    let fitted: Vec<[f64; 2]> = x
        .iter()
        .map(|p| {
            let p = Vec3::from(*p);
            [
                scale * q1.dot(&p) + translation[0],
                scale * q2.dot(&p) + translation[1],
            ]
        })
        .collect();
    Ok(PlacedCamera {
        camera: Camera::orthographic(rotation, scale, translation),
        pose: Pose::of(&rotation),
        fitted,
    })
}

/// A finished stage of a fit (path search or refinement): its weights and
/// record, the camera and the errors.
#[derive(Debug, Clone)]
pub(crate) struct Solved {
    pub outcome: crate::path::PathOutcome,
    pub placed: PlacedCamera,
    pub kendall_error: f64,
    pub nme: f64,
}

/// Places `x = X(α, β)` of `outcome`'s weights on `points` and measures the errors.
///
/// # Errors
/// [`FitError::DegenerateLandmarks`] as [`place`] and `model::metrics::landmark_errors`.
pub(crate) fn solve(
    points: &[[f64; 2]; K],
    x: &[[f64; 3]; K],
    outcome: crate::path::PathOutcome,
) -> Result<Solved, FitError> {
    let placed = place(points, x, outcome.view)?;
    let (kendall_error, nme) = model::metrics::landmark_errors(points, &placed.fitted)?;
    Ok(Solved {
        outcome,
        placed,
        kendall_error,
        nme,
    })
}
