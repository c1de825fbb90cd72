//! The errors every fit reports: the Kendall error and the NME.

use crate::FitError;
use dlm::scheme::{OUTER_EYE_LEFT, OUTER_EYE_RIGHT};
use kendall_core::{Point, PreShape2};

/// The Kendall distance (radians, full Procrustes in 2D) between two planar
/// configurations, by `kendall_core::planar::distance` on their pre-shapes.
///
/// # Errors
/// [`FitError::DegenerateLandmarks`] when the counts differ or either set has
/// zero size (all points coincide).
pub fn kendall_error(a: &[[f64; 2]], b: &[[f64; 2]]) -> Result<f64, FitError> {
    let pre = |v: &[[f64; 2]], which: &str| {
        let points: Vec<Point<2>> = v.iter().map(|p| Point::<2>::new(p[0], p[1])).collect();
        PreShape2::try_new(&points)
            .map_err(|e| FitError::DegenerateLandmarks(format!("{which} landmarks: {e}")))
    };
    kendall_core::planar::try_distance(&pre(a, "the input")?, &pre(b, "the fitted")?)
        .map_err(|e| FitError::DegenerateLandmarks(e.to_string()))
}

/// The outer inter-ocular distance (landmarks 36 and 45), pixels.
///
/// # Errors
/// [`FitError::DegenerateLandmarks`] when there are fewer than 68 points or
/// the two eye corners coincide.
pub fn inter_ocular(points: &[[f64; 2]]) -> Result<f64, FitError> {
    let (Some(r), Some(l)) = (points.get(OUTER_EYE_RIGHT), points.get(OUTER_EYE_LEFT)) else {
        return Err(FitError::DegenerateLandmarks(format!(
            "{} landmarks: no outer eye corners ({OUTER_EYE_RIGHT}, {OUTER_EYE_LEFT})",
            points.len()
        )));
    };
    let iod = (r[0] - l[0]).hypot(r[1] - l[1]);
    if !(iod > 0.0) {
        return Err(FitError::DegenerateLandmarks(format!(
            "the outer eye corners ({OUTER_EYE_RIGHT}, {OUTER_EYE_LEFT}) coincide: no inter-ocular distance"
        )));
    }
    Ok(iod)
}

/// Landmark-wise mean Euclidean distance divided by `norm`:
/// `Σ_j |a_j − b_j| / (n · norm)`.
#[must_use]
pub fn normalised_mean_error(a: &[[f64; 2]], b: &[[f64; 2]], norm: f64) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
        .sum::<f64>()
        / (a.len() as f64 * norm)
}

/// `(kendall_error, nme)` of fitted landmarks against the input: the two
/// errors of [`crate::Fit`] (the NME over the input's outer inter-ocular distance).
///
/// # Errors
/// As [`kendall_error`] and [`inter_ocular`].
pub fn landmark_errors(input: &[[f64; 2]], fitted: &[[f64; 2]]) -> Result<(f64, f64), FitError> {
    let iod = inter_ocular(input)?;
    let nme = normalised_mean_error(fitted, input, iod);
    Ok((kendall_error(input, fitted)?, nme))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_of_a_similar_copy_are_zero_in_kendall_and_not_in_nme() {
        let a: Vec<[f64; 2]> = (0..68)
            .map(|j| {
                let t = j as f64 * 0.3;
                [100.0 * t.cos() + 3.0 * t, 80.0 * (1.7 * t).sin()]
            })
            .collect();
        // Rotated by 30°, scaled by 2, shifted: the same shape.
        let (s, c) = 30f64.to_radians().sin_cos();
        let b: Vec<[f64; 2]> = a
            .iter()
            .map(|p| {
                [
                    2.0 * (c * p[0] - s * p[1]) + 5.0,
                    2.0 * (s * p[0] + c * p[1]) - 7.0,
                ]
            })
            .collect();
        let (k, nme) = landmark_errors(&a, &b).unwrap();
        assert!(k < 1e-7, "{k}");
        assert!(nme > 0.1);
        assert_eq!(landmark_errors(&a, &a).unwrap(), (0.0, 0.0));
        assert!(matches!(
            landmark_errors(&a, &[[1.0, 1.0]; 68]),
            Err(FitError::DegenerateLandmarks(_))
        ));
        let mut eyes = a.clone();
        eyes[OUTER_EYE_LEFT] = eyes[OUTER_EYE_RIGHT];
        assert!(
            matches!(inter_ocular(&eyes), Err(FitError::DegenerateLandmarks(m)) if m.contains("coincide"))
        );
    }
}
