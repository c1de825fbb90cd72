//! What regeneration needs from a fit: the blend of Algorithm 2 and the camera.
//!
//! A [`Fit`] regenerates exactly: with the raw template vertices `V_{i,e}` (head
//! frame, as stored in the [`TemplateDb`]), the mesh is `Σ_i Σ_e α_i β_e V_{i,e}`
//! and a vertex X lands at `scale · P · F · R_head · X + translation`. Applied to
//! the 68 landmark vertices this reproduces `Fit::fitted_landmarks`.

use crate::energy::K;
use crate::pose::camera_from_head;
use crate::{Fit, FitError};
use template::TemplateDb;

/// `Σ_i Σ_e α_i β_e X_{i,e}`: the blended 68 landmarks in the head frame.
///
/// # Panics
/// When `alpha` or `beta` does not match the database's identity or expression
/// count; see [`try_blend_landmarks`].
#[must_use]
pub fn blend_landmarks(db: &TemplateDb, alpha: &[f64], beta: &[f64]) -> [[f64; 3]; K] {
    match try_blend_landmarks(db, alpha, beta) {
        Ok(x) => x,
        Err(e) => panic!("blend_landmarks: {e}"),
    }
}

/// [`blend_landmarks`] for weights that come from a user (an edited fit report).
///
/// # Errors
/// [`FitError::WeightCount`] when `alpha` or `beta` does not match the
/// database's identity or expression count.
pub fn try_blend_landmarks(
    db: &TemplateDb,
    alpha: &[f64],
    beta: &[f64],
) -> Result<[[f64; 3]; K], FitError> {
    if alpha.len() != db.identity_count() || beta.len() != db.expression_count() {
        return Err(FitError::WeightCount {
            alpha: alpha.len(),
            beta: beta.len(),
            identities: db.identity_count(),
            expressions: db.expression_count(),
        });
    }
    let mut x = [[0.0; 3]; K];
    for (i, &a) in alpha.iter().enumerate() {
        for (e, &b) in beta.iter().enumerate() {
            let w = a * b;
            if w != 0.0 {
                for (acc, p) in x.iter_mut().zip(db.landmarks(i, e)) {
                    for c in 0..3 {
                        acc[c] += w * p[c];
                    }
                }
            }
        }
    }
    Ok(x)
}

/// The 2×4 affine camera `[scale · (F R_head)_{0..2} | translation]` of a fit:
/// pixel = M · (X, 1) for an unposed head-frame point X (a template vertex).
/// For the vertices of the regenerated, posed mesh use
/// `regen::image_from_model`, which is this camera with `R_head` applied first.
#[must_use]
pub fn image_from_head(fit: &Fit) -> [[f64; 4]; 2] {
    let q = camera_from_head(&fit.rotation);
    let row = |r: usize| {
        [
            fit.scale * q[r][0],
            fit.scale * q[r][1],
            fit.scale * q[r][2],
            fit.translation[r],
        ]
    };
    [row(0), row(1)]
}

/// Projects a head-frame point with a fit's camera.
#[must_use]
pub fn project(fit: &Fit, x: [f64; 3]) -> [f64; 2] {
    let m = image_from_head(fit);
    [0, 1].map(|r| m[r][0] * x[0] + m[r][1] * x[1] + m[r][2] * x[2] + m[r][3])
}
