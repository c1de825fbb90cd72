//! Per-template data, computed once per (template database, DLM variant) and
//! shared by every search of every fit.

use crate::energy::{K, NOSE_TIP, NOSE_TOP, Shape, gram_self, relative_shape};
use crate::pose::{Mat3, Vec3};
use dlm::DlmVariant;
use model::FitError;
use template::TemplateDb;

/// Per-template data shared by the searches (template t = i·E + e).
#[derive(Debug, Clone)]
pub(crate) struct Prepared {
    pub identities: usize,
    pub expressions: usize,
    /// `X'_t = X_t − o(X_t)` per template, block layout.
    pub rel: Vec<Shape>,
    /// `C_t = Σ X'_j X'_jᵀ`.
    pub gram: Vec<Mat3>,
    /// Nose axis `X₃₀ − X₂₇`.
    pub nose: Vec<Vec3>,
    /// `rel` in f32, for the bulk scoring of the factored search.
    pub rel32: Vec<[f32; 3 * K]>,
    /// The mean of `rel` over all templates.
    pub mean: Shape,
    /// `C` of `mean`.
    pub mean_gram: Mat3,
}

impl Prepared {
    /// Prepares every template of `db` for the DLM `variant`.
    ///
    /// # Errors
    /// [`FitError::DegenerateTemplate`] when a template's landmarks all
    /// coincide or (paper variant) its nose axis has zero length.
    pub(crate) fn try_new(db: &TemplateDb, variant: DlmVariant) -> Result<Self, FitError> {
        let (ni, ne) = (db.identity_count(), db.expression_count());
        let mut prepared = Self {
            identities: ni,
            expressions: ne,
            rel: Vec::with_capacity(ni * ne),
            gram: Vec::with_capacity(ni * ne),
            nose: Vec::with_capacity(ni * ne),
            rel32: Vec::with_capacity(ni * ne),
            mean: [0.0; 3 * K],
            mean_gram: Mat3::zeros(),
        };
        for i in 0..ni {
            for e in 0..ne {
                let x = db.landmarks(i, e);
                let rel = relative_shape(variant, x);
                let c = gram_self(&rel);
                let nose = Vec3::from(x[NOSE_TIP]) - Vec3::from(x[NOSE_TOP]);
                let bad = |problem: String| FitError::DegenerateTemplate {
                    name: db.name().to_owned(),
                    problem,
                };
                if !(c.trace() > 0.0) {
                    return Err(bad(format!(
                        "the landmarks of mesh ({i}, {e}) all coincide"
                    )));
                }
                if variant == DlmVariant::Paper && nose.norm_squared() == 0.0 {
                    return Err(bad(format!("mesh ({i}, {e}) has a zero-length nose axis")));
                }
                prepared.rel32.push(rel.map(|x| x as f32));
                for (m, x) in prepared.mean.iter_mut().zip(&rel) {
                    *m += x / (ni * ne) as f64;
                }
                prepared.rel.push(rel);
                prepared.gram.push(c);
                prepared.nose.push(nose);
            }
        }
        prepared.mean_gram = gram_self(&prepared.mean);
        Ok(prepared)
    }
}
