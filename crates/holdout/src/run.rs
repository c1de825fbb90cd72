//! Scoring a fitting method ([`fit::Fitter`]) on the benchmark.
//!
//! A fit's 3D landmarks in camera coordinates are its model's landmark
//! vertices `M(α, β)` posed by the camera's rotation, `R_head · X` (glTF camera
//! axes; translation and scale do not matter to the metrics); its 2D landmarks
//! are `Fit::fitted_landmarks`.

use crate::metrics::{self, Estimate, FrameOffset, Score};
use crate::{Face, HoldoutError, Jaw, Table};
use model::{FaceModel, LANDMARK_COUNT};
use rayon::prelude::*;

/// One fit of `face` (jaw variant `jaw`) with `fitter`, as an [`Estimate`].
///
/// # Errors
/// [`HoldoutError::Fit`] when the method fails on the face.
pub fn estimate(fitter: &fit::Fitter, face: &Face, jaw: Jaw) -> Result<Estimate, HoldoutError> {
    estimate_input(fitter, face.index, face.landmarks(jaw), None)
}

/// One fit of any `input` (e.g. a face's landmarks with some displaced,
/// [`crate::distortion`]) as an [`Estimate`], the method's energy per
/// iteration appended to `energy` when given ([`fit::Fitter::fit_traced`]).
///
/// # Errors
/// [`HoldoutError::Fit`] (naming face `index`) when the method fails.
pub fn estimate_input(
    fitter: &fit::Fitter,
    index: usize,
    input: &dlm::Landmarks,
    energy: Option<&mut Vec<f64>>,
) -> Result<Estimate, HoldoutError> {
    fit_and_estimate(fitter, index, input, energy).map(|(_, e)| e)
}

/// [`estimate_input`], returning the method's [`model::Fit`] as well (for
/// its own metrics: Kendall error, NME against the input).
///
/// # Errors
/// As [`estimate_input`].
pub fn fit_and_estimate(
    fitter: &fit::Fitter,
    index: usize,
    input: &dlm::Landmarks,
    energy: Option<&mut Vec<f64>>,
) -> Result<(model::Fit, Estimate), HoldoutError> {
    let failed = |e: model::FitError| HoldoutError::Fit {
        face: index,
        method: fitter.options().method.name(),
        source: e,
    };
    let t = std::time::Instant::now();
    let fit = match energy {
        Some(e) => fitter.fit_traced(input, e),
        None => fitter.fit(input),
    }
    .map_err(failed)?;
    let millis = t.elapsed().as_secs_f64() * 1e3;
    let head = fitter
        .template()
        .try_landmarks(&fit.identity_weights, &fit.expression_weights)
        .map_err(failed)?;
    let r = fit.camera.rotation;
    let landmarks_3d = head.map(|x| (r * nalgebra::Vector3::from(x)).into());
    let landmarks_2d: [[f64; 2]; LANDMARK_COUNT] =
        fit.fitted_landmarks.as_slice().try_into().map_err(|_| {
            failed(model::FitError::DegenerateLandmarks(format!(
                "the method returned {} fitted landmarks",
                fit.fitted_landmarks.len()
            )))
        })?;
    let estimate = Estimate {
        landmarks_3d,
        landmarks_2d,
        millis: Some(millis),
    };
    Ok((fit, estimate))
}

/// Scores `fitter` on `faces` (both jaw variants) after calibrating its frame
/// offset on the frontal `calibration` faces (fixed jaw), in parallel; adds a
/// row group named `name` to `table` and returns the scores.
///
/// # Errors
/// The first failing fit or metric ([`HoldoutError`]).
pub fn evaluate(
    name: &str,
    fitter: &fit::Fitter,
    faces: &[Face],
    calibration: &[Face],
    table: &mut Table,
) -> Result<Vec<Score>, HoldoutError> {
    evaluate_with_progress(name, fitter, faces, calibration, table, &|| {})
}

/// [`evaluate`], calling `fitted` after every fit (calibration faces once,
/// test faces once per jaw variant: `calibration.len() + 2·faces.len()` calls,
/// from any thread), e.g. to advance a progress bar.
///
/// # Errors
/// As [`evaluate`].
pub fn evaluate_with_progress(
    name: &str,
    fitter: &fit::Fitter,
    faces: &[Face],
    calibration: &[Face],
    table: &mut Table,
    fitted: &(dyn Fn() + Sync),
) -> Result<Vec<Score>, HoldoutError> {
    let cal: Vec<Estimate> = calibration
        .par_iter()
        .map(|f| {
            let e = estimate(fitter, f, Jaw::Fixed);
            fitted();
            e
        })
        .collect::<Result<_, _>>()?;
    let offset = FrameOffset::calibrate(calibration.iter().zip(&cal))?;
    let scores: Vec<Score> = faces
        .par_iter()
        .flat_map_iter(|face| Jaw::ALL.into_iter().map(move |jaw| (face, jaw)))
        .map(|(face, jaw)| {
            let e = estimate(fitter, face, jaw);
            fitted();
            metrics::score(face, jaw, &e?, &offset)
        })
        .collect::<Result<_, _>>()?;
    table.add(name, offset, &scores);
    Ok(scores)
}
