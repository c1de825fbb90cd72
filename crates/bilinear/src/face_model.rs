//! [`ReducedFaceModel`]: the template as a [`model::FaceModel`] whose mesh
//! blends go through the reduced identity basis ([`crate::regen`]), so that
//! regeneration with dense identity weights costs about `r + 9` neutral-mesh
//! blends instead of one per non-zero identity weight and expression.
//!
//! Everything but the blends is the template's: names, triangles, UVs and
//! landmark vertices. `try_blend_mesh` and `try_identity_blends` equal the
//! template's direct blends up to f32 rounding and the mesh basis's dropped
//! delta energy ([`BilinearModel::mesh_delta_rank`], ≤ tolerance²); the f64
//! landmarks ([`model::FaceModel::try_landmarks`]) go through the model's 68
//! landmark rows for weights in its span (f64 rounding and the dropped `ΔH`
//! energy) and are the template's own blend otherwise.

use crate::regen::PartBasis;
use crate::{BilinearError, BilinearModel};
use model::{FaceModel, FitError, LANDMARK_COUNT};
use std::sync::Arc;
use template::TemplateDb;

/// A template with its bilinear model's mesh basis (see the module docs).
#[derive(Debug, Clone)]
pub struct ReducedFaceModel {
    db: Arc<TemplateDb>,
    model: Arc<BilinearModel>,
    /// The template's parts through the identity modes, one per part.
    parts: Vec<PartBasis>,
}

impl ReducedFaceModel {
    /// `db` blended through `model`'s mesh basis.
    ///
    /// # Errors
    /// [`BilinearError::NoMeshBasis`] when `model` was built without its mesh
    /// part; [`BilinearError::TemplateMismatch`] when `db` is not its template.
    pub fn try_new(db: Arc<TemplateDb>, model: Arc<BilinearModel>) -> Result<Self, BilinearError> {
        if model.mesh.is_none() {
            return Err(BilinearError::NoMeshBasis);
        }
        model.check_template(&db)?;
        let parts = db
            .parts()
            .iter()
            .map(|p| PartBasis::build(p, &model.u))
            .collect();
        Ok(Self { db, model, parts })
    }

    /// The template.
    #[must_use]
    pub fn template(&self) -> &Arc<TemplateDb> {
        &self.db
    }

    /// The bilinear model.
    #[must_use]
    pub fn model(&self) -> &Arc<BilinearModel> {
        &self.model
    }
}

fn blend_error(e: BilinearError) -> FitError {
    FitError::InvalidOptions(e.to_string())
}

impl FaceModel for ReducedFaceModel {
    fn name(&self) -> &str {
        self.db.name()
    }
    fn identity_count(&self) -> usize {
        self.db.identity_count()
    }
    fn expression_count(&self) -> usize {
        self.db.expression_count()
    }
    fn vertex_count(&self) -> usize {
        self.db.vertex_count()
    }
    fn identity_names(&self) -> &[String] {
        self.db.identity_names()
    }
    fn expression_names(&self) -> &[String] {
        self.db.expression_names()
    }
    fn triangles(&self) -> &[[u32; 3]] {
        self.db.triangles()
    }
    fn uvs(&self) -> Option<&[[f32; 2]]> {
        self.db.uvs()
    }
    fn landmark_vertices(&self) -> &[u32; LANDMARK_COUNT] {
        self.db.landmark_vertices()
    }
    fn parts(&self) -> &[model::FacePart] {
        self.db.parts()
    }
    fn try_part_blends(
        &self,
        identity_weights: &[f64],
        expression_weights: &[f64],
    ) -> Result<Vec<Vec<[f32; 3]>>, FitError> {
        self.check_weights(identity_weights, expression_weights)?;
        self.model.part_blends(
            self.db.parts(),
            &self.parts,
            identity_weights,
            expression_weights,
        )
    }
    fn try_landmarks(
        &self,
        identity_weights: &[f64],
        expression_weights: &[f64],
    ) -> Result<[[f64; 3]; LANDMARK_COUNT], FitError> {
        self.check_weights(identity_weights, expression_weights)?;
        Ok(self
            .model
            .landmarks_of(&self.db, identity_weights, expression_weights))
    }
    fn try_blend_mesh(
        &self,
        identity_weights: &[f64],
        expression_weights: &[f64],
        out: &mut [[f32; 3]],
    ) -> Result<(), FitError> {
        self.check_weights(identity_weights, expression_weights)?;
        if out.len() != self.vertex_count() {
            return Err(FitError::BufferLength {
                len: out.len(),
                vertices: self.vertex_count(),
            });
        }
        self.model
            .add_blend(&self.db, identity_weights, expression_weights, out)
            .map_err(blend_error)
    }
    fn try_identity_blends(
        &self,
        identity_weights: &[f64],
        out: &mut [[f32; 3]],
    ) -> Result<(), FitError> {
        let (ne, v) = (self.expression_count(), self.vertex_count());
        self.check_weights(identity_weights, &vec![0.0; ne])?;
        if out.len() != ne * v {
            return Err(FitError::BufferLength {
                len: out.len(),
                vertices: ne * v,
            });
        }
        self.model
            .identity_blends(&self.db, identity_weights, out)
            .map_err(blend_error)
    }
    fn try_expression_offsets(
        &self,
        identity_weights: &[f64],
        neutral: &mut [[f32; 3]],
    ) -> Result<Vec<model::ExpressionOffsets>, FitError> {
        let ne = self.expression_count();
        self.check_weights(identity_weights, &vec![0.0; ne])?;
        if neutral.len() != self.vertex_count() {
            return Err(FitError::BufferLength {
                len: neutral.len(),
                vertices: self.vertex_count(),
            });
        }
        self.model
            .expression_offsets(&self.db, identity_weights, neutral)
            .map_err(blend_error)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::BasisOptions;
    use template::synthetic::{SyntheticSpec, generate};

    fn max_diff(a: &[[f32; 3]], b: &[[f32; 3]]) -> f32 {
        a.as_flattened()
            .iter()
            .zip(b.as_flattened())
            .fold(0.0, |m, (x, y)| m.max((x - y).abs()))
    }

    /// Dense-weight regeneration equals the direct blend: the identity blends
    /// and the mesh of dense weights in the model's span (a fit's) and outside
    /// it (arbitrary dense weights), against the template's own blends.
    #[test]
    fn dense_blends_equal_the_direct_blend() {
        // A part of 7 vertices with its own identity and expression meshes.
        let m = 7;
        let wave = |k: usize, scale: f32| {
            [0, 1, 2].map(|c| scale * ((k * 31 + c * 17) % 13) as f32 / 13.0)
        };
        let part = model::FacePart::try_new(
            "p".into(),
            model::PartMaterial::Teeth,
            m,
            vec![[0, 1, 2], [2, 3, 4]],
            (0..30 * m).map(|k| wave(k, 0.05)).collect(),
            (0..6 * m).map(|k| wave(k + 5, 0.01)).collect(),
            vec![],
        )
        .unwrap();
        let db = Arc::new(
            generate(&SyntheticSpec::new(30, 6, 3).with_vertices(700))
                .with_parts(vec![part])
                .unwrap(),
        );
        let model = Arc::new(BilinearModel::from_template(
            &db,
            &BasisOptions {
                identity_rank: 12,
                ..BasisOptions::default()
            },
        ));
        let reduced = ReducedFaceModel::try_new(Arc::clone(&db), Arc::clone(&model)).unwrap();
        let a: Vec<f64> = (0..12)
            .map(|k| 0.3 * ((k * 37 % 11) as f64 - 5.0) / 5.0)
            .collect();
        let in_span = model.identity_weights(&a);
        let outside: Vec<f64> = (0..30)
            .map(|i| 0.02 + 0.03 * ((i * 7 % 5) as f64))
            .collect();
        let beta = [0.4, 0.1, 0.0, 0.3, 0.15, 0.05];
        let (ne, v) = (db.expression_count(), db.vertex_count());
        let scale = db
            .positions()
            .as_flattened()
            .iter()
            .fold(0f32, |m, x| m.max(x.abs()));
        for alpha in [&in_span, &outside] {
            let (mut fast, mut slow) = (vec![[0f32; 3]; ne * v], vec![[0f32; 3]; ne * v]);
            reduced.try_identity_blends(alpha, &mut fast).unwrap();
            db.try_identity_blends(alpha, &mut slow).unwrap();
            assert!(
                max_diff(&fast, &slow) <= 1e-5 * scale,
                "{}",
                max_diff(&fast, &slow)
            );
            // The sparse offsets B_e − B_0 (the reduced model's supports A_e,
            // the template's through the provided method) agree as dense lists.
            let dense = |offsets: &[model::ExpressionOffsets]| -> Vec<[f32; 3]> {
                let mut out = vec![[0f32; 3]; ne * v];
                for (e, (vs, ds)) in offsets.iter().enumerate() {
                    assert!(vs.windows(2).all(|w| w[0] < w[1]));
                    for (&i, d) in vs.iter().zip(ds) {
                        out[e * v + i as usize] = *d;
                    }
                }
                out
            };
            let (mut n_fast, mut n_slow) = (vec![[0f32; 3]; v], vec![[0f32; 3]; v]);
            let fast_o = reduced.try_expression_offsets(alpha, &mut n_fast).unwrap();
            let slow_o = db.try_expression_offsets(alpha, &mut n_slow).unwrap();
            assert_eq!((fast_o.len(), slow_o.len()), (ne, ne));
            assert!(fast_o[0].0.is_empty() && slow_o[0].0.is_empty());
            assert!(max_diff(&n_fast, &n_slow) <= 1e-5 * scale);
            assert!(max_diff(&dense(&fast_o), &dense(&slow_o)) <= 1e-5 * scale);
            // … and B_0 + offsets are the identity blends.
            let mut again = dense(&fast_o);
            for chunk in again.chunks_exact_mut(v) {
                for (p, b) in chunk.iter_mut().zip(&n_fast) {
                    *p = [0, 1, 2].map(|c| p[c] + b[c]);
                }
            }
            assert!(max_diff(&again, &slow) <= 1e-5 * scale);
            let (mut fast, mut slow) = (vec![[0f32; 3]; v], vec![[0f32; 3]; v]);
            reduced.try_blend_mesh(alpha, &beta, &mut fast).unwrap();
            db.try_blend_mesh(alpha, &beta, &mut slow).unwrap();
            assert!(
                max_diff(&fast, &slow) <= 1e-5 * scale,
                "{}",
                max_diff(&fast, &slow)
            );
            let (fast, slow) = (
                reduced.try_landmarks(alpha, &beta).unwrap(),
                db.try_landmarks(alpha, &beta).unwrap(),
            );
            let worst = fast
                .iter()
                .flatten()
                .zip(slow.iter().flatten())
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(
                worst <= 1e-6 * f64::from(scale),
                "landmarks differ by {worst}"
            );
        }
        // The parts: through the part basis in the span, directly outside it.
        // Weights that do not sum to 1 check the Σα and Σβ factors.
        let part = &db.parts()[0];
        let scaled: Vec<f64> = in_span.iter().map(|x| 1.7 * x).collect();
        let beta_scaled = beta.map(|b| 0.6 * b);
        for (alpha, beta) in [
            (&in_span, &beta),
            (&outside, &beta),
            (&scaled, &beta_scaled),
        ] {
            let fast = reduced.try_part_blends(alpha, beta).unwrap();
            let slow = part.try_blend(alpha, beta).unwrap();
            assert_eq!(fast.len(), 1);
            let pscale = slow.as_flattened().iter().fold(0f32, |m, x| m.max(x.abs()));
            assert!(
                max_diff(&fast[0], &slow) <= 1e-5 * pscale,
                "{}",
                max_diff(&fast[0], &slow)
            );
        }
        assert!(matches!(
            reduced.try_part_blends(&in_span, &beta[1..]),
            Err(FitError::WeightCount { .. })
        ));
        let mut short = vec![[0f32; 3]; v - 1];
        assert!(matches!(
            reduced.try_blend_mesh(&in_span, &beta, &mut short),
            Err(FitError::BufferLength { .. })
        ));
        assert!(matches!(
            reduced.try_identity_blends(&in_span[1..], &mut vec![[0f32; 3]; ne * v]),
            Err(FitError::WeightCount { .. })
        ));
    }
}
