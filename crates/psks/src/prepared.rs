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
    /// The landmark sets of the bulk scoring of the factored search, in f32.
    pub bulk: Bulk,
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
            bulk: Bulk::Direct(Vec::new()),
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
                for (m, x) in prepared.mean.iter_mut().zip(&rel) {
                    *m += x / (ni * ne) as f64;
                }
                prepared.rel.push(rel);
                prepared.gram.push(c);
                prepared.nose.push(nose);
            }
        }
        prepared.mean_gram = gram_self(&prepared.mean);
        prepared.bulk = Bulk::new(&prepared.rel, ni, ne);
        Ok(prepared)
    }
}

/// The relative landmark sets `X'_t` (t = i·E + e) as the factored search's
/// bulk scoring reads them, in f32.
///
/// `X'` is linear in the landmarks, so when every expression moves the
/// landmarks by the same offset for every identity (the default template's
/// expressions are identity-independent deltas), `X'_{i,e} = X'_{i,0} + D_e`
/// with `D_e = (1/n) Σ_i (X'_{i,e} − X'_{i,0})`, and the moments of all
/// `n·E` templates follow from those of `n + E − 1` sets: the bulk scoring
/// reads 1/17 of the data (it fits in the L2 cache) and does 1/17 of the
/// multiply-adds.
#[derive(Debug, Clone)]
pub(crate) enum Bulk {
    /// Every template's `X'_t`.
    Direct(Vec<[f32; 3 * K]>),
    /// `X'_{i,0}` per identity and `D_e` per expression (`D_0 = 0`).
    Additive {
        /// `X'_{i,0}`, n sets.
        neutral: Vec<[f32; 3 * K]>,
        /// `D_e`, E sets.
        offsets: Vec<[f32; 3 * K]>,
    },
}

/// How far (relative to the largest coordinate) an identity's expression
/// offset may differ from the mean offset for [`Bulk::Additive`]: a few f32
/// roundings of a stored vertex, far below what the f32 scoring resolves.
const ADDITIVE_TOLERANCE: f64 = 1e-6;

impl Bulk {
    /// [`Bulk::Additive`] when `rel` (n·E sets, identity-major) is additive
    /// to [`ADDITIVE_TOLERANCE`], else [`Bulk::Direct`].
    fn new(rel: &[Shape], n: usize, ne: usize) -> Self {
        let direct = || Self::Direct(rel.iter().map(|x| x.map(|c| c as f32)).collect());
        if n < 2 || ne < 2 {
            return direct();
        }
        let scale = rel
            .iter()
            .flat_map(|x| x.iter())
            .fold(0.0f64, |m, c| m.max(c.abs()));
        let mut offsets = vec![[0.0f64; 3 * K]; ne];
        for i in 0..n {
            let x0 = &rel[i * ne];
            for (e, d) in offsets.iter_mut().enumerate().skip(1) {
                for ((d, x), y) in d.iter_mut().zip(&rel[i * ne + e]).zip(x0) {
                    *d += (x - y) / n as f64;
                }
            }
        }
        let additive = (0..n).all(|i| {
            let x0 = &rel[i * ne];
            (1..ne).all(|e| {
                rel[i * ne + e]
                    .iter()
                    .zip(x0)
                    .zip(&offsets[e])
                    .all(|((x, y), d)| (x - y - d).abs() <= ADDITIVE_TOLERANCE * scale)
            })
        });
        if !additive {
            return direct();
        }
        Self::Additive {
            neutral: (0..n).map(|i| rel[i * ne].map(|c| c as f32)).collect(),
            offsets: offsets.iter().map(|d| d.map(|c| c as f32)).collect(),
        }
    }
}
