//! The fitting methods: one module per method, each a type implementing
//! [`FitMethod`], built by [`crate::Method::build`].

pub mod bilinear_als;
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
