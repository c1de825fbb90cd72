//! The fitting methods: one module per method, each a type implementing
//! [`FitMethod`], built by [`crate::Method::build`].

pub mod bilinear_als;
pub mod principal_point;
pub mod psks;
pub mod psks_prior;
pub mod threedmm;

/// A fitting method built for one face model.
///
/// `fit` takes `&self` and must be deterministic (the same landmarks give the
/// same [`model::Fit`] bit for bit, except the timings), so one instance
/// serves many threads.
pub trait FitMethod: Send + Sync + std::fmt::Debug {
    /// The method's name, recorded as `Fit::method` (see [`crate::Method::ALL`]).
    fn name(&self) -> &str;

    /// Fits 68 landmarks (pixels, x right, y down, iBUG order).
    ///
    /// # Errors
    /// [`model::FitError::DegenerateLandmarks`] when the landmarks cannot be
    /// fitted; other variants as the method documents.
    fn fit(&self, landmarks: &dlm::Landmarks) -> Result<model::Fit, model::FitError>;

    /// [`FitMethod::fit`], appending the method's energy to `energy` at its
    /// start and after each of its iterations, for convergence plots: `psks`
    /// E_synthesis (the Kendall distance of the DLMs, after the initial search
    /// and every accepted path step); `3dmm` and `bilinear` their MAP / ALS
    /// objectives (pixels², data term plus priors); `psks-prior` the landmark
    /// term `Σ‖b − π(X)‖²` of its Levenberg–Marquardt energy. The provided
    /// default records nothing. The fit is the same as `fit`'s, and `fit`
    /// itself pays nothing for the trace.
    ///
    /// # Errors
    /// As [`FitMethod::fit`].
    fn fit_traced(
        &self,
        landmarks: &dlm::Landmarks,
        energy: &mut Vec<f64>,
    ) -> Result<model::Fit, model::FitError> {
        let _ = energy;
        self.fit(landmarks)
    }

    /// The face model to regenerate this method's fits with, when it is not
    /// the template itself (e.g. the template blended through a reduced
    /// identity basis, so that dense weights regenerate fast); `None` (the
    /// provided default) means the template. See [`crate::Fitter::face_model`].
    fn face_model(&self) -> Option<std::sync::Arc<dyn model::FaceModel>> {
        None
    }

    /// The reduced bilinear model the method fits, when it fits one
    /// (`psks-prior`); `None` (the provided default) otherwise. Sequence
    /// tracking holds its identity fixed in this model.
    fn bilinear_model(&self) -> Option<std::sync::Arc<bilinear::BilinearModel>> {
        None
    }
}
