//! The face-model contract.

use crate::{FacePart, FitError, LANDMARK_COUNT};

/// One expression's offsets from the first expression on the vertices it may
/// move: `(vertices, offsets)`, vertices strictly increasing
/// ([`FaceModel::try_expression_offsets`]).
pub type ExpressionOffsets = (Vec<u32>, Vec<[f32; 3]>);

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
    /// Extra parts beside the face mesh (eyeballs, teeth, …; see
    /// [`FacePart`]), blended with the same weights. The provided
    /// implementation has none.
    fn parts(&self) -> &[FacePart] {
        &[]
    }

    /// Every part of [`FaceModel::parts`] at `(α, β)`, `P(α, β)` (f32, one
    /// position list per part, one position per part vertex, head frame;
    /// see [`FacePart`]).
    ///
    /// The provided implementation is each part's own blend,
    /// [`FacePart::try_blend`] (cost: non-zero α + non-zero β part meshes); a
    /// model with a reduced identity basis overrides it for dense α, with the
    /// same result up to f32 rounding.
    ///
    /// # Errors
    /// [`FitError::WeightCount`] when the weights do not match the parts' counts.
    fn try_part_blends(
        &self,
        identity_weights: &[f64],
        expression_weights: &[f64],
    ) -> Result<Vec<Vec<[f32; 3]>>, FitError> {
        self.parts()
            .iter()
            .map(|p| p.try_blend(identity_weights, expression_weights))
            .collect()
    }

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

    /// Overwrites `out` (`expression_count() × vertex_count()` entries,
    /// expression-major) with the identity blends `B_e = M(α, δ_e) = Σ_i α_i V_{i,e}`
    /// of every expression e: the fitted identity wearing each expression
    /// (what regeneration turns into morph targets).
    ///
    /// The provided implementation blends each expression with
    /// [`FaceModel::try_blend_mesh`] (cost: non-zero α × E meshes); a model
    /// with a cheaper factorisation for dense α (a reduced identity basis)
    /// overrides it, with the same result up to f32 rounding.
    ///
    /// # Errors
    /// [`FitError::WeightCount`]; [`FitError::BufferLength`] when
    /// `out.len() != expression_count() · vertex_count()`.
    fn try_identity_blends(
        &self,
        identity_weights: &[f64],
        out: &mut [[f32; 3]],
    ) -> Result<(), FitError> {
        let (ne, v) = (self.expression_count(), self.vertex_count());
        if out.len() != ne * v {
            return Err(FitError::BufferLength {
                len: out.len(),
                vertices: ne * v,
            });
        }
        out.fill([0.0; 3]);
        let mut one_hot = vec![0.0; ne];
        for (e, chunk) in out.chunks_exact_mut(v.max(1)).enumerate().take(ne) {
            one_hot[e] = 1.0;
            let blended = self.try_blend_mesh(identity_weights, &one_hot, chunk);
            one_hot[e] = 0.0;
            blended?;
        }
        if v == 0 {
            self.check_weights(identity_weights, &one_hot)?;
        }
        Ok(())
    }

    /// The identity blend of the first expression, `B_0 = M(α, δ_0)`, into
    /// `neutral` (`vertex_count()` points), and per expression e the offsets
    /// `B_e − B_0` on the vertices e may move, as `(vertices, offsets)`:
    /// vertices strictly increasing, every other vertex's offset zero (entry
    /// 0 is empty). What regeneration writes as sparse morph targets.
    ///
    /// The provided implementation takes [`FaceModel::try_identity_blends`]
    /// and keeps the vertices whose blend differs from `B_0`; a model that
    /// knows each expression's support (a reduced identity basis) overrides
    /// it at a cost proportional to the supports, with the same result up to
    /// f32 rounding.
    ///
    /// # Errors
    /// [`FitError::WeightCount`]; [`FitError::BufferLength`] when
    /// `neutral.len() != vertex_count()`.
    fn try_expression_offsets(
        &self,
        identity_weights: &[f64],
        neutral: &mut [[f32; 3]],
    ) -> Result<Vec<ExpressionOffsets>, FitError> {
        let (ne, v) = (self.expression_count(), self.vertex_count());
        if neutral.len() != v {
            return Err(FitError::BufferLength {
                len: neutral.len(),
                vertices: v,
            });
        }
        let mut all = vec![[0.0f32; 3]; ne * v];
        self.try_identity_blends(identity_weights, &mut all)?;
        if ne == 0 || v == 0 {
            return Ok(vec![(Vec::new(), Vec::new()); ne]);
        }
        let (b0, rest) = all.split_at(v);
        neutral.copy_from_slice(b0);
        let mut out = vec![(Vec::new(), Vec::new())];
        for b in rest.chunks_exact(v) {
            let (mut vertices, mut offsets) = (Vec::new(), Vec::new());
            for (i, (x, y)) in b.iter().zip(b0).enumerate() {
                if x != y {
                    vertices.push(i as u32);
                    offsets.push([x[0] - y[0], x[1] - y[1], x[2] - y[2]]);
                }
            }
            out.push((vertices, offsets));
        }
        Ok(out)
    }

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
