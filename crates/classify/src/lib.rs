//! Expression classification by Kendall distance (Lv et al. 2019, section 6.4).
//!
//! # The method
//! A fit gives identity weights α and expression weights β on the face model
//! ([`model::Fit`]). *Identity attribute removing* keeps β and replaces α by
//! one common identity α_c for every face, giving the face's **DLM expression
//! model**: the 68 landmark vertices of the model at `(α_c, β)`, in 3D,
//!
//! ```text
//! x(β) = M(α_c, β)_landmarks = Σ_i Σ_e α_c,i · β_e · V_{i,e}[landmarks]   (68 × 3)
//! ```
//!
//! taken as a pre-shape (centred, unit Frobenius norm). A reference group
//! gives each label ℓ a set of expression models `x_ℓ,1 … x_ℓ,n`; the label's
//! reference model is their Fréchet mean in 3D Kendall shape space,
//! `μ_ℓ = argmin_μ Σ_j ρ(μ, x_ℓ,j)²` ([`kendall_core::frechet_mean`]), and a
//! face takes the label of the nearest reference model,
//!
//! ```text
//! label(β) = argmin_ℓ ρ(x(β), μ_ℓ)        ρ: full Procrustes distance in 3D
//! ```
//!
//! ([`kendall_core::distance`]). Because every model is built on the same
//! identity, the distances see only the expression, and because ρ is
//! rotation-invariant and the models are made in the head frame, the head pose
//! of the photo plays no part (beyond the fit's accuracy).
//!
//! # The metric
//! That rule is [`Metric::Kendall`]. The default, [`Metric::Pooled`], keeps
//! the identity removal and the expression models but measures against the
//! reference group's own spread: coordinates `c(x) = Qᵀ log_{x₀}(x)` in the
//! tangent space at the neutral model `x₀`, restricted to the directions the
//! template's expressions move; per label the members' mean `m_ℓ`; the
//! pooled within-label covariance shrunk toward isotropy by Ledoit and
//! Wolf's estimate, `Σ`; and `d_ℓ = √((c − m_ℓ)ᵀ Σ⁻¹ (c − m_ℓ))`. Why: a
//! fitted face's expression weights also carry what the identity basis
//! cannot say of its shape (another face model's neutral faces get a median
//! 0.92 weight beyond neutral), and a label may be several expressions
//! (`negative`); both spread a label's members along a few directions, which
//! the pooled metric discounts. On the cross-model set's own references it
//! classifies 69.9 % where ρ gives 61.6 %, on the anny hold-out with the
//! built-in group 91.2 % where ρ gives 89.0 % (docs/classify.md).
//!
//! # The common identity
//! [`CommonIdentity::Mean`] (the default) is the mean identity `α_c,i = 1/N`;
//! [`CommonIdentity::Index`] is one template identity (for the default
//! template identity 0 is MakeHuman's average human).
//!
//! # The built-in reference group
//! [`References::builtin`] makes the labels from the template's own
//! expressions ([`BUILTIN_GROUPS`]), each at the intensities
//! [`BuiltinOptions::intensities`] (`β = (1 − t)·neutral + t·expression`):
//!
//! | label | template expressions |
//! |---|---|
//! | `neutral` | neutral |
//! | `happy` | smile, grin, dimpler |
//! | `negative` | brow lower, anger, sadness, chin raiser |
//! | `exaggerated` | mouth stretch, brow raiser, and both together (surprise) |
//!
//! User groups ([`References::from_weights`], [`References::try_from_fits`]) are
//! any labels with fitted faces.
//!
//! ```no_run
//! # fn demo(db: template::TemplateDb, face: dlm::Landmarks) -> Result<(), classify::ClassifyError> {
//! use std::sync::Arc;
//! let fitter = fit::Fitter::new(Arc::new(db), &fit::FitOptions::default())?;
//! let refs = classify::References::builtin(&**fitter.template(), &Default::default())?;
//! let classifier = classify::Classifier::new(fitter, refs);
//! let (_fit, c) = classifier.try_classify(&face)?;
//! println!("{} {:?}", c.label, c.distances);
//! # Ok(()) }
//! ```
#![deny(missing_docs)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

mod confusion;
mod metric;
pub use confusion::Confusion;
use metric::{ExpressionCoordinates, PooledMetric};

use kendall_core::{FrechetOptions, KendallError, Point, PreShape3};
use model::{FaceModel, Fit, FitError};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The built-in labels and the template expressions (FaceWarehouse names;
/// `a+b` is the two expressions at once) that make each.
pub const BUILTIN_GROUPS: [(&str, &[&str]); 4] = [
    ("neutral", &["neutral"]),
    ("happy", &["smile", "grin", "dimpler"]),
    (
        "negative",
        &["brow lower", "anger", "sadness", "chin raiser"],
    ),
    (
        "exaggerated",
        &["mouth stretch", "brow raiser", "mouth stretch+brow raiser"],
    ),
];

/// Why a classification failed.
#[derive(Debug, thiserror::Error)]
pub enum ClassifyError {
    /// Fitting the landmarks failed.
    #[error("fit failed: {0}")]
    Fit(#[source] FitError),
    /// The weights do not match the face model (a fit of another template).
    #[error("the weights do not match the face model: {0}")]
    Model(#[source] FitError),
    /// An expression model is degenerate, or a Fréchet mean did not converge.
    #[error("label {label:?}: {source}")]
    Shape {
        /// The label (or `"input"` for the face being classified).
        label: String,
        /// The shape-space error.
        #[source]
        source: KendallError,
    },
    /// A label of a reference group has no members.
    #[error("reference label {0:?} has no faces")]
    EmptyLabel(String),
    /// A reference group has no labels.
    #[error("the reference group has no labels")]
    NoLabels,
    /// A label appears twice in a reference group.
    #[error("reference label {0:?} appears twice")]
    DuplicateLabel(String),
    /// The template lacks an expression the built-in group needs.
    #[error(
        "the template has no expression {0:?}, which the built-in reference group needs: give a reference group of your own"
    )]
    MissingExpression(String),
    /// An option is out of range.
    #[error("invalid option: {0}")]
    InvalidOptions(String),
}

impl From<FitError> for ClassifyError {
    fn from(e: FitError) -> Self {
        ClassifyError::Fit(e)
    }
}

/// Which identity every expression model is built on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CommonIdentity {
    /// The mean identity, `α_i = 1/N`.
    #[default]
    Mean,
    /// One template identity (one-hot α).
    Index(usize),
}

impl CommonIdentity {
    /// The identity weights α_c for `model`.
    ///
    /// # Errors
    /// [`ClassifyError::InvalidOptions`] for an index out of range or a model
    /// without identities.
    pub fn weights(self, model: &dyn FaceModel) -> Result<Vec<f64>, ClassifyError> {
        let n = model.identity_count();
        if n == 0 {
            return Err(ClassifyError::InvalidOptions(
                "the face model has no identities".into(),
            ));
        }
        Ok(match self {
            CommonIdentity::Mean => vec![1.0 / n as f64; n],
            CommonIdentity::Index(i) if i < n => {
                let mut a = vec![0.0; n];
                a[i] = 1.0;
                a
            }
            CommonIdentity::Index(i) => {
                return Err(ClassifyError::InvalidOptions(format!(
                    "common identity {i}: the model has {n} identities"
                )));
            }
        })
    }
}

/// The DLM expression model `M(α_c, β)` (68 landmark vertices, 3D) as a pre-shape.
///
/// # Errors
/// [`ClassifyError::Model`] when the weights do not match `model`;
/// [`ClassifyError::Shape`] (label `"input"`) for a degenerate configuration.
pub fn try_expression_model(
    model: &dyn FaceModel,
    common: &[f64],
    expression_weights: &[f64],
) -> Result<PreShape3, ClassifyError> {
    let x = model
        .try_landmarks(common, expression_weights)
        .map_err(ClassifyError::Model)?;
    let points: Vec<Point<3>> = x
        .iter()
        .map(|p| Point::<3>::new(p[0], p[1], p[2]))
        .collect();
    PreShape3::try_new(&points).map_err(|source| ClassifyError::Shape {
        label: "input".into(),
        source,
    })
}

/// [`try_expression_model`] for weights known to fit.
///
/// # Panics
/// On any error of [`try_expression_model`].
#[must_use]
pub fn expression_model(
    model: &dyn FaceModel,
    common: &[f64],
    expression_weights: &[f64],
) -> PreShape3 {
    match try_expression_model(model, common, expression_weights) {
        Ok(x) => x,
        Err(e) => panic!("expression_model: {e}"),
    }
}

/// How the distance of a face to a label is measured.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Metric {
    /// The paper's: ρ to the label's Fréchet mean (radians), every
    /// direction of shape space alike.
    Kendall,
    /// Against the reference group's own spread (the default): Mahalanobis
    /// distance in the tangent space at the neutral expression model,
    /// restricted to the directions the template's expressions move, with
    /// the group's pooled within-label covariance shrunk by Ledoit and
    /// Wolf's estimate (dimensionless; see `metric` in the crate source and
    /// docs/classify.md).
    #[default]
    Pooled,
}

/// Options of the built-in reference group.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BuiltinOptions {
    /// The common identity.
    pub common: CommonIdentity,
    /// Intensities `t ∈ (0, 1]` of each expression: one reference model per
    /// expression and intensity, `β = (1 − t)·neutral + t·expression`.
    /// Default `[0.3, 0.6, 1.0]`, chosen on hold-out seed 7 (not the benchmark's).
    pub intensities: Vec<f64>,
}

impl Default for BuiltinOptions {
    fn default() -> Self {
        Self {
            common: CommonIdentity::Mean,
            intensities: vec![0.3, 0.6, 1.0],
        }
    }
}

/// One label's reference model.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceModel {
    /// The label.
    pub label: String,
    /// The Fréchet mean of the members' expression models.
    pub mean: PreShape3,
    /// Number of members.
    pub members: usize,
    /// Root mean square distance of the members to the mean, radians.
    pub spread: f64,
}

/// The distance of a face to one label's reference model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LabelDistance {
    /// The label.
    pub label: String,
    /// The distance by the group's [`Metric`]: `ρ(x, μ_label)` in radians
    /// (3D full Procrustes) for [`Metric::Kendall`], the dimensionless
    /// Mahalanobis distance for [`Metric::Pooled`].
    pub distance: f64,
}

/// The result of classifying one face.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Classification {
    /// The label at the smallest distance.
    pub label: String,
    /// The distance to every label, in reference-group order.
    pub distances: Vec<LabelDistance>,
}

/// A reference group: one [`ReferenceModel`] per label, on one common
/// identity, and the [`Metric`] faces are compared with.
#[derive(Debug, Clone, PartialEq)]
pub struct References {
    common: Vec<f64>,
    models: Vec<ReferenceModel>,
    pooled: PooledMetric,
    metric: Metric,
}

fn normalise_name(s: &str) -> String {
    s.trim().to_lowercase().replace(['_', '-'], " ")
}

impl References {
    /// The built-in group ([`BUILTIN_GROUPS`]) from `model`'s own expressions
    /// (matched by name, case, `_` and `-` ignored).
    ///
    /// # Errors
    /// [`ClassifyError::MissingExpression`]; [`ClassifyError::InvalidOptions`]
    /// for intensities outside (0, 1] or none; as [`References::from_weights`].
    pub fn builtin(model: &dyn FaceModel, options: &BuiltinOptions) -> Result<Self, ClassifyError> {
        if options.intensities.is_empty()
            || options
                .intensities
                .iter()
                .any(|t| !(t.is_finite() && *t > 0.0 && *t <= 1.0))
        {
            return Err(ClassifyError::InvalidOptions(format!(
                "intensities {:?}: give at least one in (0, 1]",
                options.intensities
            )));
        }
        let names: Vec<String> = model
            .expression_names()
            .iter()
            .map(|n| normalise_name(n))
            .collect();
        let index = |name: &str| {
            names
                .iter()
                .position(|n| *n == name)
                .ok_or_else(|| ClassifyError::MissingExpression(name.to_owned()))
        };
        let neutral = index("neutral")?;
        let ne = model.expression_count();
        let mut groups = Vec::new();
        for (label, members) in BUILTIN_GROUPS {
            let mut weights = Vec::new();
            for member in members {
                let parts = member
                    .split('+')
                    .map(index)
                    .collect::<Result<Vec<_>, _>>()?;
                if parts == [neutral] {
                    let mut b = vec![0.0; ne];
                    b[neutral] = 1.0;
                    weights.push(b);
                    continue;
                }
                for &t in &options.intensities {
                    // Several parts: each at full intensity t on top of neutral
                    // (the blend is linear in β: Σβ ≠ 1 adds the offsets).
                    let mut b = vec![0.0; ne];
                    b[neutral] = 1.0 - t * parts.len() as f64;
                    for &p in &parts {
                        b[p] += t;
                    }
                    weights.push(b);
                }
            }
            groups.push((label.to_owned(), weights));
        }
        Self::from_weights(model, options.common.weights(model)?, groups)
    }

    /// A group from expression weights per label (each a β for `model`).
    ///
    /// # Errors
    /// [`ClassifyError::NoLabels`], [`ClassifyError::EmptyLabel`],
    /// [`ClassifyError::DuplicateLabel`], [`ClassifyError::Model`],
    /// [`ClassifyError::Shape`] (a degenerate model or a Fréchet mean that
    /// does not converge).
    pub fn from_weights(
        model: &dyn FaceModel,
        common: Vec<f64>,
        groups: Vec<(String, Vec<Vec<f64>>)>,
    ) -> Result<Self, ClassifyError> {
        if groups.is_empty() {
            return Err(ClassifyError::NoLabels);
        }
        let mut models: Vec<ReferenceModel> = Vec::with_capacity(groups.len());
        let mut members_of: Vec<Vec<PreShape3>> = Vec::with_capacity(groups.len());
        for (label, members) in groups {
            if models.iter().any(|m| m.label == label) {
                return Err(ClassifyError::DuplicateLabel(label));
            }
            if members.is_empty() {
                return Err(ClassifyError::EmptyLabel(label));
            }
            let shapes = members
                .iter()
                .map(|b| try_expression_model(model, &common, b))
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| relabel(e, &label))?;
            let mean = kendall_core::try_frechet_mean(&shapes, FrechetOptions::default())
                .map_err(|source| ClassifyError::Shape {
                    label: label.clone(),
                    source,
                })?
                .mean;
            let spread = (shapes
                .iter()
                .map(|s| kendall_core::distance(s, &mean).powi(2))
                .sum::<f64>()
                / shapes.len() as f64)
                .sqrt();
            models.push(ReferenceModel {
                label,
                mean,
                members: shapes.len(),
                spread,
            });
            members_of.push(shapes);
        }
        let pooled = PooledMetric::new(expression_coordinates(model, &common)?, &members_of)?;
        Ok(Self {
            common,
            models,
            pooled,
            metric: Metric::default(),
        })
    }

    /// The group measuring with `metric`.
    #[must_use]
    pub fn with_metric(mut self, metric: Metric) -> Self {
        self.metric = metric;
        self
    }

    /// The metric faces are compared with.
    #[must_use]
    pub fn metric(&self) -> Metric {
        self.metric
    }

    /// Ledoit–Wolf's shrinkage intensity of the pooled covariance
    /// ([`Metric::Pooled`]): 1 for a group without spread.
    #[must_use]
    pub fn shrinkage(&self) -> f64 {
        self.pooled.shrinkage()
    }

    /// A group from fits per label (the fits' expression weights; their
    /// identities are removed).
    ///
    /// # Errors
    /// As [`References::from_weights`].
    pub fn try_from_fits(
        model: &dyn FaceModel,
        common: CommonIdentity,
        groups: Vec<(String, Vec<Fit>)>,
    ) -> Result<Self, ClassifyError> {
        let groups = groups
            .into_iter()
            .map(|(l, fits)| (l, fits.into_iter().map(|f| f.expression_weights).collect()))
            .collect();
        Self::from_weights(model, common.weights(model)?, groups)
    }

    /// The reference models, one per label.
    #[must_use]
    pub fn models(&self) -> &[ReferenceModel] {
        &self.models
    }

    /// The labels, in group order.
    pub fn labels(&self) -> impl Iterator<Item = &str> {
        self.models.iter().map(|m| m.label.as_str())
    }

    /// The common identity weights α_c.
    #[must_use]
    pub fn common(&self) -> &[f64] {
        &self.common
    }

    /// Classifies expression weights β (see the crate docs).
    ///
    /// # Errors
    /// [`ClassifyError::Model`] when β does not match `model` (or `model` is
    /// not the one the group was made with); [`ClassifyError::Shape`].
    pub fn try_classify_weights(
        &self,
        model: &dyn FaceModel,
        expression_weights: &[f64],
    ) -> Result<Classification, ClassifyError> {
        let x = try_expression_model(model, &self.common, expression_weights)?;
        let values: Vec<f64> = match self.metric {
            Metric::Kendall => self
                .models
                .iter()
                .map(|m| kendall_core::distance(&x, &m.mean))
                .collect(),
            Metric::Pooled => self.pooled.distances(&x)?,
        };
        let distances: Vec<LabelDistance> = self
            .models
            .iter()
            .zip(values)
            .map(|(m, distance)| LabelDistance {
                label: m.label.clone(),
                distance,
            })
            .collect();
        let best = distances
            .iter()
            .min_by(|a, b| a.distance.total_cmp(&b.distance))
            .map(|d| d.label.clone())
            .ok_or(ClassifyError::NoLabels)?;
        Ok(Classification {
            label: best,
            distances,
        })
    }

    /// [`References::try_classify_weights`] for weights known to fit.
    ///
    /// # Panics
    /// On any error of [`References::try_classify_weights`].
    #[must_use]
    pub fn classify_weights(
        &self,
        model: &dyn FaceModel,
        expression_weights: &[f64],
    ) -> Classification {
        match self.try_classify_weights(model, expression_weights) {
            Ok(c) => c,
            Err(e) => panic!("classify_weights: {e}"),
        }
    }

    /// Classifies a fit by its expression weights.
    ///
    /// # Errors
    /// As [`References::try_classify_weights`].
    pub fn try_classify_fit(
        &self,
        model: &dyn FaceModel,
        fit: &Fit,
    ) -> Result<Classification, ClassifyError> {
        self.try_classify_weights(model, &fit.expression_weights)
    }
}

/// The pooled metric's coordinates: at the common identity's first
/// expression (neutral), along every other expression's model.
fn expression_coordinates(
    model: &dyn FaceModel,
    common: &[f64],
) -> Result<ExpressionCoordinates, ClassifyError> {
    let ne = model.expression_count();
    let onehot = |e: usize| {
        let mut b = vec![0.0; ne];
        b[e] = 1.0;
        b
    };
    let directions = (1..ne)
        .map(|e| try_expression_model(model, common, &onehot(e)))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| relabel(e, "expression directions"))?;
    let base = try_expression_model(model, common, &onehot(0))
        .map_err(|e| relabel(e, "expression directions"))?;
    ExpressionCoordinates::new(base, &directions)
}

fn relabel(e: ClassifyError, label: &str) -> ClassifyError {
    match e {
        ClassifyError::Shape { source, .. } => ClassifyError::Shape {
            label: label.to_owned(),
            source,
        },
        e => e,
    }
}

/// A fitter and a reference group: landmarks in, labels out.
#[derive(Debug, Clone)]
pub struct Classifier {
    fitter: fit::Fitter,
    references: References,
}

impl Classifier {
    /// A classifier fitting with `fitter` and comparing with `references`
    /// (made on `fitter`'s template).
    #[must_use]
    pub fn new(fitter: fit::Fitter, references: References) -> Self {
        Self { fitter, references }
    }

    /// The fitter.
    #[must_use]
    pub fn fitter(&self) -> &fit::Fitter {
        &self.fitter
    }

    /// The reference group.
    #[must_use]
    pub fn references(&self) -> &References {
        &self.references
    }

    /// Fits one face and classifies the fit.
    ///
    /// # Errors
    /// [`ClassifyError::Fit`]; as [`References::try_classify_weights`].
    pub fn try_classify(
        &self,
        landmarks: &dlm::Landmarks,
    ) -> Result<(Fit, Classification), ClassifyError> {
        let fit = self.fitter.fit(landmarks)?;
        let c = self
            .references
            .try_classify_fit(&**self.fitter.template(), &fit)?;
        Ok((fit, c))
    }

    /// [`Classifier::try_classify`] for many faces in parallel, in input order.
    #[must_use]
    pub fn classify_all(
        &self,
        faces: &[dlm::Landmarks],
    ) -> Vec<Result<(Fit, Classification), ClassifyError>> {
        faces.par_iter().map(|f| self.try_classify(f)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use template::synthetic::SyntheticSpec;

    fn db() -> template::TemplateDb {
        template::synthetic::generate(&SyntheticSpec::new(12, 20, 3).with_vertices(400))
    }

    fn onehot(n: usize, e: usize) -> Vec<f64> {
        let mut b = vec![0.0; n];
        b[e] = 1.0;
        b
    }

    #[test]
    fn a_members_own_expression_is_at_distance_zero_of_a_singleton_label() {
        let db = db();
        let common = CommonIdentity::Mean.weights(&db).unwrap();
        let refs = References::from_weights(
            &db,
            common,
            vec![
                ("a".into(), vec![onehot(20, 0)]),
                ("b".into(), vec![onehot(20, 2)]),
            ],
        )
        .unwrap();
        let c = refs.classify_weights(&db, &onehot(20, 2));
        assert_eq!(c.label, "b");
        assert!(c.distances[1].distance < 1e-6, "{c:?}");
        assert!(c.distances[0].distance > 1e-3, "{c:?}");
    }

    #[test]
    fn identity_is_removed() {
        // Two fits with different identities but the same β give the same model.
        let db = db();
        let refs = References::builtin(&db, &BuiltinOptions::default()).unwrap();
        let beta = onehot(20, 2);
        let mut f1 = fit_of(&db);
        f1.identity_weights = onehot(12, 1);
        f1.expression_weights = beta.clone();
        let c1 = refs.try_classify_fit(&db, &f1).unwrap();
        f1.identity_weights = onehot(12, 7);
        let c2 = refs.try_classify_fit(&db, &f1).unwrap();
        assert_eq!(c1, c2);
        assert_eq!(c1.label, "happy");
    }

    #[test]
    fn builtin_labels_their_own_expressions_by_either_metric() {
        let db = db();
        for metric in [Metric::Pooled, Metric::Kendall] {
            let refs = References::builtin(&db, &BuiltinOptions::default())
                .unwrap()
                .with_metric(metric);
            let labels: Vec<_> = refs.labels().collect();
            assert_eq!(labels, ["neutral", "happy", "negative", "exaggerated"]);
            for (e, want) in [
                (0, "neutral"),
                (2, "happy"),
                (17, "happy"),
                (5, "negative"),
                (1, "exaggerated"),
            ] {
                assert_eq!(
                    refs.classify_weights(&db, &onehot(20, e)).label,
                    want,
                    "expression {e}, {metric:?}"
                );
            }
        }
    }

    /// `neutral + Σ t_e·e` for `(e, t_e)` pairs.
    fn blend(pairs: &[(usize, f64)]) -> Vec<f64> {
        let mut b = onehot(20, 0);
        for &(e, t) in pairs {
            b[e] += t;
            b[0] -= t;
        }
        b
    }

    #[test]
    fn the_pooled_metric_discounts_what_varies_within_the_labels() {
        // Both labels spread along expression 5 (a nuisance, as identity
        // residue or a label that is several expressions); expression 2 tells
        // them apart. A face of label a, moved along the nuisance towards b's
        // members, is nearer b's Fréchet mean in ρ but stays a's.
        let db = db();
        let spread = [-0.3, -0.1, 0.1, 0.3];
        let a: Vec<_> = spread.iter().map(|&s| blend(&[(1, 0.3), (5, s)])).collect();
        let b: Vec<_> = spread
            .iter()
            .map(|&s| blend(&[(1, 0.3), (2, 0.15), (5, 0.6 + s)]))
            .collect();
        let refs = References::from_weights(
            &db,
            CommonIdentity::Mean.weights(&db).unwrap(),
            vec![("a".into(), a), ("b".into(), b)],
        )
        .unwrap();
        let face = blend(&[(1, 0.3), (5, 0.6)]);
        let kendall = refs.clone().with_metric(Metric::Kendall);
        assert_eq!(kendall.classify_weights(&db, &face).label, "b");
        let pooled = refs.classify_weights(&db, &face);
        assert_eq!(pooled.label, "a", "{pooled:?}");
        assert!(
            refs.shrinkage() > 0.0 && refs.shrinkage() < 1.0,
            "{}",
            refs.shrinkage()
        );
    }

    #[test]
    fn a_reference_expression_on_an_unseen_identity_gets_its_label() {
        // References from faces of identities 0–5; faces of identities 6–11
        // wearing the labels' expressions at other intensities.
        let db = db();
        let groups: Vec<(String, Vec<Vec<f64>>)> = [("smile", 2), ("brows", 4), ("open", 1)]
            .iter()
            .map(|&(l, e)| {
                let members = [0.4, 0.6, 0.8, 1.0]
                    .iter()
                    .map(|&t| blend(&[(e, t)]))
                    .collect();
                (l.to_owned(), members)
            })
            .collect();
        let refs =
            References::from_weights(&db, CommonIdentity::Mean.weights(&db).unwrap(), groups)
                .unwrap();
        for (want, e) in [("smile", 2), ("brows", 4), ("open", 1)] {
            for i in 6..12 {
                let fit = Fit {
                    identity_weights: onehot(12, i),
                    expression_weights: blend(&[(e, 0.5)]),
                    ..fit_of(&db)
                };
                assert_eq!(refs.try_classify_fit(&db, &fit).unwrap().label, want);
            }
        }
    }

    fn fit_of(db: &template::TemplateDb) -> Fit {
        Fit {
            version: model::FIT_FORMAT_VERSION,
            method: "test".into(),
            template: db.name().into(),
            identity_weights: onehot(12, 0),
            expression_weights: onehot(20, 0),
            identity_names: vec![],
            expression_names: vec![],
            camera: model::Camera::orthographic(nalgebra::Rotation3::identity(), 1.0, [0.0, 0.0]),
            pose: model::Pose::of(&nalgebra::Rotation3::identity()),
            fitted_landmarks: vec![],
            kendall_error: 0.0,
            nme: 0.0,
            timings_ms: model::Timings::default(),
            details: serde_json::Value::Null,
        }
    }

    #[test]
    fn bad_groups_are_typed_errors() {
        let db = db();
        let c = CommonIdentity::Mean.weights(&db).unwrap();
        assert!(matches!(
            References::from_weights(&db, c.clone(), vec![]),
            Err(ClassifyError::NoLabels)
        ));
        assert!(matches!(
            References::from_weights(&db, c.clone(), vec![("x".into(), vec![])]),
            Err(ClassifyError::EmptyLabel(l)) if l == "x"
        ));
        assert!(matches!(
            References::from_weights(
                &db,
                c.clone(),
                vec![
                    ("x".into(), vec![onehot(20, 0)]),
                    ("x".into(), vec![onehot(20, 1)])
                ]
            ),
            Err(ClassifyError::DuplicateLabel(_))
        ));
        assert!(matches!(
            References::from_weights(&db, c, vec![("x".into(), vec![vec![1.0; 3]])]),
            Err(ClassifyError::Model(_))
        ));
        assert!(matches!(
            CommonIdentity::Index(99).weights(&db),
            Err(ClassifyError::InvalidOptions(_))
        ));
        let o = BuiltinOptions {
            intensities: vec![1.5],
            ..Default::default()
        };
        assert!(matches!(
            References::builtin(&db, &o),
            Err(ClassifyError::InvalidOptions(_))
        ));
    }
}
