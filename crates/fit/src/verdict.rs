//! The verdict of a fit: whether the landmarks look like a face at all.
//!
//! Any 68 points can be fitted — the model bends as far as its weights let it
//! — so a fit of random points, or of a detector's false positive, comes out
//! as a crumpled face with no error. The verdict compares three measures of
//! the fit with what real and synthetic faces give ([`FaceLikeness`]):
//!
//! - the Kendall error (`Fit::kendall_error`): how far the input's shape is
//!   from the closest face the model makes, overall;
//! - the largest landmark residual relative to the input's size: a few
//!   points far from where a face has them, which the overall error averages
//!   away;
//! - how far the expression weights leave [0, 1]: a face the model has to
//!   exaggerate beyond any of its expressions to reach.
//!
//! Each measure is divided by its limit ([`KENDALL_LIMIT`], [`RESIDUAL_LIMIT`],
//! [`EXPRESSION_LIMIT`]), and the score is the largest ratio: at most 1 for
//! the faces the limits were set on, more for points no face gives. The limits
//! and the measured false-alarm and miss rates are in `docs/verdict.md`, with
//! the command that measures them.
//!
//! The verdict reads only the landmarks and the fit. Whether a photo agrees
//! with the points is the writer's check (`kfm::verdict::photo_check`), since the
//! fitter never sees the photo.

use crate::Fit;

/// The Kendall error (radians) above which points are not a face: above the
/// 0.18 that faces of another face model reach (picked on the cross-model
/// set, confirmed on the hold-out; `docs/verdict.md`), a sixth of what
/// random points give.
pub const KENDALL_LIMIT: f64 = 0.25;

/// The largest landmark residual, as a share of the input's RMS radius (the
/// root mean squared distance of the 68 points from their centroid), above
/// which points are not a face.
pub const RESIDUAL_LIMIT: f64 = 1.0;

/// How far an expression weight may leave [0, 1] (below 0 or above 1) before
/// the points are not a face.
pub const EXPRESSION_LIMIT: f64 = 3.0;

/// The verdict's plain values (`details.face_likeness.verdict`).
pub mod verdicts {
    /// The points look like a face, and the photo (if any) agrees.
    pub const FACE: &str = "face";
    /// The points do not look like a face.
    pub const NOT_A_FACE: &str = "not a face";
    /// The points look like a face, but not one on this photo.
    pub const NOT_THIS_PHOTO: &str = "not this photo's face";
}

/// How face-like a fit's landmarks are (`details.face_likeness`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FaceLikeness {
    /// [`verdicts::FACE`], [`verdicts::NOT_A_FACE`] or [`verdicts::NOT_THIS_PHOTO`].
    pub verdict: String,
    /// The largest of the three measures over its limit: ≤ 1 is a face.
    pub score: f64,
    /// `Fit::kendall_error`, radians.
    pub kendall_error: f64,
    /// The largest landmark residual over the input's RMS radius.
    pub max_residual: f64,
    /// The landmark of [`FaceLikeness::max_residual`] (0-based iBUG index).
    pub max_residual_landmark: usize,
    /// How far the farthest expression weight lies outside [0, 1].
    pub expression_excess: f64,
    /// Whether the photo agrees with the points: `None` without a photo,
    /// else the reason it does not (empty: it agrees).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub photo: Option<String>,
    /// The photo edge test's score (`kfm::verdict::edges`): how well the
    /// points sit on the photo's edges, the weakest face part's z-score
    /// against copies of the shape elsewhere in the photo. `None` without a
    /// photo, or when the test could not say (a photo of the wrong size, or
    /// one the face fills).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub photo_edge_score: Option<f64>,
}

impl FaceLikeness {
    /// The verdict on `fit` of `landmarks`.
    #[must_use]
    pub fn of(fit: &Fit, landmarks: &dlm::Landmarks) -> Self {
        let points = landmarks.to_arrays();
        let n = points.len() as f64;
        let c = points
            .iter()
            .fold([0.0, 0.0], |c, p| [c[0] + p[0] / n, c[1] + p[1] / n]);
        let radius = (points
            .iter()
            .map(|p| (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        let (max_residual_landmark, max_residual) = points
            .iter()
            .zip(&fit.fitted_landmarks)
            .map(|(p, f)| (p[0] - f[0]).hypot(p[1] - f[1]) / radius)
            .enumerate()
            .fold((0, 0.0), |best, (j, r)| {
                // NaN (an empty fit) counts as the worst residual.
                if r > best.1 || r.is_nan() {
                    (j, if r.is_nan() { f64::INFINITY } else { r })
                } else {
                    best
                }
            });
        let expression_excess = fit
            .expression_weights
            .iter()
            .map(|&b| (b - 1.0).max(-b).max(0.0))
            .fold(0.0, f64::max);
        let ratio = |x: f64, limit: f64| if x.is_nan() { f64::INFINITY } else { x / limit };
        let score = ratio(fit.kendall_error, KENDALL_LIMIT)
            .max(ratio(max_residual, RESIDUAL_LIMIT))
            .max(ratio(expression_excess, EXPRESSION_LIMIT));
        Self {
            verdict: if score <= 1.0 {
                verdicts::FACE
            } else {
                verdicts::NOT_A_FACE
            }
            .to_owned(),
            score,
            kendall_error: fit.kendall_error,
            max_residual,
            max_residual_landmark,
            expression_excess,
            photo: None,
            photo_edge_score: None,
        }
    }

    /// Whether the verdict is [`verdicts::FACE`].
    #[must_use]
    pub fn is_face(&self) -> bool {
        self.verdict == verdicts::FACE
    }

    /// The warning of points that are not a face (`None` for a face).
    #[must_use]
    pub fn warning(&self) -> Option<String> {
        if self.verdict != verdicts::NOT_A_FACE {
            return None;
        }
        let (what, value, limit) = [
            ("Kendall error", self.kendall_error, KENDALL_LIMIT),
            (
                "largest landmark residual",
                self.max_residual,
                RESIDUAL_LIMIT,
            ),
            (
                "an expression weight outside [0, 1] by",
                self.expression_excess,
                EXPRESSION_LIMIT,
            ),
        ]
        .into_iter()
        .max_by(|a, b| (a.1 / a.2).total_cmp(&(b.1 / b.2)))
        .unwrap_or(("Kendall error", self.kendall_error, KENDALL_LIMIT));
        Some(format!(
            "{NOT_A_FACE_WARNING} (face-likeness score {:.2}; faces score at most 1): {what} {value:.3}, faces reach {limit}",
            self.score
        ))
    }
}

/// The start of the warning of points that are not a face.
pub const NOT_A_FACE_WARNING: &str = "the points do not look like a face";

/// The start of the warning of points that do not belong to the photo.
pub const NOT_THIS_PHOTO_WARNING: &str = "the photo does not agree with the points";

/// The verdict a fit's `details.face_likeness` holds (`None`: none recorded).
#[must_use]
pub fn face_likeness(fit: &Fit) -> Option<FaceLikeness> {
    fit.details
        .get("face_likeness")
        .and_then(|v| serde_json::from_value(v.clone()).ok())
}

/// Records `verdict` in `fit.details.face_likeness`, replacing the one there,
/// and its warning (if any) in `details.warnings`.
pub fn record(fit: &mut Fit, verdict: &FaceLikeness) {
    if let Some(details) = details_mut(fit) {
        insert(details, verdict);
        if let Some(w) = verdict.warning() {
            crate::push_warning(details, w);
        }
    }
}

/// Records whether the photo agrees with the points: `disagreement` is the
/// reason it does not (`None`: it agrees), `edge_score` the photo edge test's
/// score when it ran. A fit whose points are a face
/// becomes [`verdicts::NOT_THIS_PHOTO`]; a disagreement is warned of in
/// `details.warnings` either way. A fit without a verdict gets one by
/// [`FaceLikeness::of`].
pub fn record_photo(
    fit: &mut Fit,
    landmarks: &dlm::Landmarks,
    disagreement: Option<String>,
    edge_score: Option<f64>,
) {
    let mut verdict = face_likeness(fit).unwrap_or_else(|| FaceLikeness::of(fit, landmarks));
    if disagreement.is_some() && verdict.verdict == verdicts::FACE {
        verdict.verdict = verdicts::NOT_THIS_PHOTO.to_owned();
    }
    verdict.photo = Some(disagreement.clone().unwrap_or_default());
    verdict.photo_edge_score = edge_score;
    if let Some(details) = details_mut(fit) {
        insert(details, &verdict);
        if let Some(reason) = disagreement {
            crate::push_warning(details, format!("{NOT_THIS_PHOTO_WARNING}: {reason}"));
        }
    }
}

fn details_mut(fit: &mut Fit) -> Option<&mut serde_json::Map<String, serde_json::Value>> {
    if fit.details.is_null() {
        fit.details = serde_json::Value::Object(serde_json::Map::new());
    }
    fit.details.as_object_mut()
}

fn insert(details: &mut serde_json::Map<String, serde_json::Value>, verdict: &FaceLikeness) {
    // A derived Serialize of plain fields into a Value cannot fail.
    details.insert(
        "face_likeness".into(),
        serde_json::to_value(verdict).unwrap_or_default(),
    );
}
