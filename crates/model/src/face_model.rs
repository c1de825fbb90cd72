//! The face-model contract.

use crate::{FitError, LANDMARK_COUNT};

/// A face model: meshes of one topology parametrised by identity weights α
/// and expression weights β, with the vertex of each of the 68 iBUG landmarks.
///
/// The blend is bilinear in the raw vertices, `M(α, β) = Σ_i Σ_e α_i β_e V_{i,e}`
/// (head frame, metres, glTF axes; see [`crate::Fit`]), for any real weights.
/// Implementations must make zero weights free: a sparse fit (a few non-zero
/// weights, as PSKS's) costs only its used meshes. Object safe and
/// `Send + Sync`, so a `&dyn FaceModel` or `Arc<dyn FaceModel>` can be shared.
///
/// Implemented by `template::TemplateDb` (identity × expression grid).
pub trait FaceModel: Send + Sync {
    /// Short name, recorded in a fit (`Fit::template`).
    fn name(&self) -> &str;
    /// Number of identity weights.
    fn identity_count(&self) -> usize;
    /// Number of expression weights.
    fn expression_count(&self) -> usize;
    /// Vertices per mesh.
    fn vertex_count(&self) -> usize;
    /// Identity names, one per identity weight.
    fn identity_names(&self) -> &[String];
    /// Expression names, one per expression weight.
    fn expression_names(&self) -> &[String];
    /// The shared triangles (counter-clockwise seen from outside).
    fn triangles(&self) -> &[[u32; 3]];
    /// Per-vertex texture coordinates, when the model has them.
    fn uvs(&self) -> Option<&[[f32; 2]]>;
    /// The vertex of each iBUG landmark.
    fn landmark_vertices(&self) -> &[u32; LANDMARK_COUNT];

    /// The 68 landmark vertices of `M(α, β)` in f64 (head frame).
    ///
    /// # Errors
    /// [`FitError::WeightCount`] when the weight vectors do not match the counts.
    fn try_landmarks(
        &self,
        identity_weights: &[f64],
        expression_weights: &[f64],
    ) -> Result<[[f64; 3]; LANDMARK_COUNT], FitError>;

    /// Adds `M(α, β)` to `out` (f32, one entry per vertex): the caller zeroes
    /// the buffer first, or accumulates several blends in it.
    ///
    /// # Errors
    /// [`FitError::WeightCount`]; [`FitError::BufferLength`] when
    /// `out.len() != vertex_count()`.
    fn try_blend_mesh(
        &self,
        identity_weights: &[f64],
        expression_weights: &[f64],
        out: &mut [[f32; 3]],
    ) -> Result<(), FitError>;

    /// [`FaceModel::try_landmarks`] for weights known to fit.
    ///
    /// # Panics
    /// When the weight counts do not match the model.
    fn landmarks(
        &self,
        identity_weights: &[f64],
        expression_weights: &[f64],
    ) -> [[f64; 3]; LANDMARK_COUNT] {
        match self.try_landmarks(identity_weights, expression_weights) {
            Ok(x) => x,
            Err(e) => panic!("FaceModel::landmarks: {e}"),
        }
    }

    /// [`FaceModel::try_blend_mesh`] for weights and a buffer known to fit.
    ///
    /// # Panics
    /// When the weight counts or the buffer length do not match the model.
    fn blend_mesh(
        &self,
        identity_weights: &[f64],
        expression_weights: &[f64],
        out: &mut [[f32; 3]],
    ) {
        if let Err(e) = self.try_blend_mesh(identity_weights, expression_weights, out) {
            panic!("FaceModel::blend_mesh: {e}");
        }
    }

    /// Checks that weight vectors match the model's counts.
    ///
    /// # Errors
    /// [`FitError::WeightCount`].
    fn check_weights(
        &self,
        identity_weights: &[f64],
        expression_weights: &[f64],
    ) -> Result<(), FitError> {
        let (ni, ne) = (self.identity_count(), self.expression_count());
        if identity_weights.len() != ni || expression_weights.len() != ne {
            return Err(FitError::WeightCount {
                identity_weights: identity_weights.len(),
                expression_weights: expression_weights.len(),
                identities: ni,
                expressions: ne,
            });
        }
        Ok(())
    }
}
