//! A linear 3D morphable model of a template, fitted to 68 landmarks as eos
//! and Bas et al. (2016) fit theirs.
//!
//! # The model
//! With `n` identities, `E` expressions and `V_{i,e}` the template meshes,
//!
//! ```text
//! S(c, β) = m + Σ_k c_k σ_k p_k + Σ_{e≥1} β_e B_e,
//! m = V̄_0 (the mean neutral face),   B_e = V̄_e − V̄_0,
//! ```
//!
//! `p_k` the principal components of the neutral identities `V_{i,0} − m` on
//! the **whole mesh** (SVD through the `n × n` Gram matrix: `D Dᵀ = U Λ Uᵀ`,
//! `p_k = Dᵀu_k/√λ_k`), `σ_k² = λ_k/(n−1)` their variances, and `c` the shape
//! coefficients in standard deviations (prior `c ~ N(0, I)`, as the Basel
//! Face Model's). The expression part is the template's mean blendshape deltas
//! (eos's blendshapes), with weights `β_e ≥ 0`.
//!
//! In the template's weights the face is `α = 1/n + U_r c/√(n−1)` (which sums
//! to one) and `β₀ = 1 − Σ_{e≥1} β_e`: the template blend `Σ α_i β_e V_{i,e}` equals
//! `S(c, β)` when the template's expression deltas do not depend on the
//! identity (the default template's, see `bilinear::basis`); otherwise it
//! differs by the identity-dependent part of the deltas.
//!
//! # The fit (eos `fit_shape_and_pose`, Bas et al.'s landmark stage)
//! The camera starts as eos's: the affine camera of the mean face at the 68
//! landmarks, made a scaled rotation ([`crate::solve::scaled_orthographic`],
//! with [`FitOptions::camera_steps`] Gauss–Newton pose steps). Then each
//! iteration
//! 1. re-picks the jaw points 0–16 on the outline at the current pose
//!    ([`crate::Rows::pick_jaw`], the strips of `bilinear::contour`);
//! 2. fits the shape and expression coefficients by regularised linear least
//!    squares with the PCA prior, together with one Gauss–Newton step of the
//!    pose (linearised; the coefficients enter linearly),
//!    `‖b − π(m + Σσpc + Bβ)‖² + λ_c‖c‖² + λ_β‖β‖²`, `β ≥ 0` (eos's
//!    non-negative blendshapes; projected coordinate descent when the free
//!    solution breaks it);
//! 3. refines the pose for the new shape (Gauss–Newton).
//!
//! with `λ_c = w_c·σ²`, `λ_β = w_β·E·σ²` and `σ = noise_iod·IOD(b)` pixels
//! (MAP under Gaussian landmark noise σ; a one-hot β over the template has
//! per-coordinate variance ≈ 1/E). A last jaw pick and pose refinement close
//! the fit. eos alternates the expression and the shape solves and
//! re-estimates the affine camera each time; measured on this model's own
//! noise-free faces that alternation still had a 0.27° pose error after 30
//! iterations (the blocks are strongly coupled), the joint solve 0.0001°
//! after 3.
//!
//! # Choices, by measurement
//! See the crate docs: the components and prior weights were chosen on
//! synthetic faces of template identities held out of the model.

use crate::solve::{self, at_rows, eigen_descending};
use crate::{BaselineError, Rows};
use bilinear::Camera;
use dlm::LANDMARK_COUNT;
use nalgebra::DMatrix;
use template::TemplateDb;

const K: usize = LANDMARK_COUNT;

/// Options of [`MorphableModel::try_from_template`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct ModelOptions {
    /// Shape components kept (capped at `identities − 1`). Default 40: see the
    /// crate docs.
    pub components: usize,
    /// Build the jaw outline candidates ([`crate::Rows`]).
    pub jaw_outline: bool,
}

impl Default for ModelOptions {
    fn default() -> Self {
        Self {
            components: 40,
            jaw_outline: true,
        }
    }
}

/// Options of [`MorphableModel::fit`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct FitOptions {
    /// Iterations (jaw pick, coefficients with a pose step, pose refinement).
    pub iterations: usize,
    /// Gauss–Newton pose steps after each linear camera estimate.
    pub camera_steps: usize,
    /// The landmark noise σ the priors assume, as a fraction of the input's
    /// inter-ocular distance.
    pub noise_iod: f64,
    /// `w_c`: weight of the shape prior (1 = the PCA variances). Default 3:
    /// see the crate docs.
    pub shape_prior: f64,
    /// `w_β`: weight of the expression prior.
    pub expression_prior: f64,
    /// Re-pick the jaw correspondences on the outline at each pose (needs a
    /// model built with [`ModelOptions::jaw_outline`]).
    pub jaw_outline: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            iterations: 6,
            camera_steps: 3,
            noise_iod: 0.01,
            shape_prior: 3.0,
            expression_prior: 1.0,
            jaw_outline: true,
        }
    }
}

impl FitOptions {
    /// Checks the options.
    ///
    /// # Errors
    /// [`BaselineError::InvalidFitOptions`] for out-of-range values.
    pub fn validate(&self) -> Result<(), BaselineError> {
        solve::check_options(
            self.iterations,
            &[
                ("noise_iod", self.noise_iod),
                ("shape_prior", self.shape_prior),
                ("expression_prior", self.expression_prior),
            ],
        )
    }
}

/// A linear morphable model of a template (see the module docs).
///
/// `Serialize` so that a method can keep it between processes; its values
/// round-trip exactly.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MorphableModel {
    template: String,
    identities: usize,
    expressions: usize,
    rows: Rows,
    /// `m` at the rows (`3S`).
    mean: Vec<f64>,
    /// `σ_k p_k` at the rows: `r × 3S`.
    shape: Vec<f64>,
    /// `B_e`, e ≥ 1, at the rows: `(E − 1) × 3S`.
    blendshapes: Vec<f64>,
    /// `U_r/√(n−1)` (`n × r`): identity weights per shape coefficient.
    to_identity: DMatrix<f64>,
    /// `σ_k` (template units), all `n − 1`, descending.
    sigma: Vec<f64>,
    /// The largest difference between two identities' expression deltas at
    /// the rows (template units; 0 up to rounding for the default template).
    coupling: f64,
}

/// The result of [`MorphableModel::fit`].
#[derive(Debug, Clone, PartialEq)]
pub struct MorphableFit {
    /// Shape coefficients c (standard deviations), one per component.
    pub shape_coefficients: Vec<f64>,
    /// Identity weights `α = 1/n + U_r c/√(n−1)` over the template identities.
    pub identity_weights: Vec<f64>,
    /// Expression weights over the template expressions (`β₀ = 1 − Σ_{e≥1} β_e`).
    pub expression_weights: Vec<f64>,
    /// The camera (scaled orthographic).
    pub camera: Camera,
    /// The 68 model landmarks projected, pixels.
    pub fitted_landmarks: Vec<[f64; 2]>,
    /// The template vertex each jaw point 0–16 corresponds to.
    pub jaw_vertices: Vec<u32>,
    /// RMS landmark residual (pixels) at the start of each iteration, then at the end.
    pub rms_history: Vec<f64>,
}

impl MorphableModel {
    /// Builds the model of `db` (see the module docs).
    ///
    /// # Errors
    /// [`BaselineError::InvalidModelOptions`] for zero components;
    /// [`BaselineError::DegenerateTemplate`] when the template has fewer than
    /// two identities, its neutral faces do not vary or its mean face has no
    /// inter-ocular distance.
    pub fn try_from_template(
        db: &TemplateDb,
        options: &ModelOptions,
    ) -> Result<Self, BaselineError> {
        if options.components == 0 {
            return Err(BaselineError::InvalidModelOptions(
                "components must be ≥ 1".into(),
            ));
        }
        let (n, ne) = (db.identity_count(), db.expression_count());
        let degenerate = |problem: String| BaselineError::DegenerateTemplate {
            template: db.name().to_owned(),
            problem,
        };
        if n < 2 {
            return Err(degenerate(format!(
                "{n} identity: a morphable model needs at least two"
            )));
        }
        let rows = Rows::build(db, options.jaw_outline)?;
        // The neutral identities, centred, on the whole mesh: D (3V × n).
        let nv = db.vertex_count();
        let mut d = DMatrix::<f64>::zeros(3 * nv, n);
        for (i, mut col) in d.column_iter_mut().enumerate() {
            for (v, p) in db.vertices(i, 0).iter().enumerate() {
                for c in 0..3 {
                    col[3 * v + c] = f64::from(p[c]);
                }
            }
        }
        for mut row in d.row_iter_mut() {
            let m = row.mean();
            row.add_scalar_mut(-m);
        }
        let (values, vectors) = eigen_descending(d.tr_mul(&d));
        drop(d);
        let total: f64 = values.iter().map(|v| v.max(0.0)).sum();
        if !(total > 0.0 && total.is_finite()) {
            return Err(degenerate(
                "the neutral faces are the same for every identity".into(),
            ));
        }
        // The centred Gram matrix has 1 in its null space: n − 1 components.
        let sigma: Vec<f64> = values[..n - 1]
            .iter()
            .map(|v| (v.max(0.0) / (n - 1) as f64).sqrt())
            .collect();
        let r = options.components.min(n - 1);
        let scale = 1.0 / ((n - 1) as f64).sqrt();
        // The kept eigenvectors are orthogonal to 1 (up to rounding, removed).
        let mut to_identity = DMatrix::from_fn(n, r, |i, k| vectors[(i, k)] * scale);
        for mut col in to_identity.column_iter_mut() {
            let m = col.mean();
            col.add_scalar_mut(-m);
        }

        let s3 = 3 * rows.len();
        let mut t = vec![0.0; s3];
        // The neutral faces at the rows (s3 × n) and the expression means.
        let mut neutral = DMatrix::<f64>::zeros(s3, n);
        let mut means = vec![0.0; ne * s3];
        // The expression deltas of identity 0, and how far any identity's
        // deltas stray from them (0: the blendshapes are the template's own).
        let mut first = vec![0.0; ne * s3];
        let mut coupling = 0.0f64;
        for i in 0..n {
            for e in 0..ne {
                rows.gather(db, i, e, &mut t);
                for (m, v) in means[e * s3..(e + 1) * s3].iter_mut().zip(&t) {
                    *m += v / n as f64;
                }
                if e == 0 {
                    neutral.column_mut(i).copy_from_slice(&t);
                }
                let base = neutral.column(i);
                let d0 = &mut first[e * s3..(e + 1) * s3];
                for o in 0..s3 {
                    let d = t[o] - base[o];
                    if i == 0 {
                        d0[o] = d;
                    } else {
                        coupling = coupling.max((d - d0[o]).abs());
                    }
                }
            }
        }
        let mean = means[..s3].to_vec();
        for mut col in neutral.column_iter_mut() {
            for (x, m) in col.iter_mut().zip(&mean) {
                *x -= m;
            }
        }
        // σ_k p_k = D u_k/√(n−1): the column-major product is the r × 3S layout.
        let shape = (&neutral * &to_identity).as_slice().to_vec();
        let mut blendshapes = vec![0.0; (ne - 1) * s3];
        for e in 1..ne {
            for o in 0..s3 {
                blendshapes[(e - 1) * s3 + o] = means[e * s3 + o] - mean[o];
            }
        }
        Ok(Self {
            template: db.name().to_owned(),
            identities: n,
            expressions: ne,
            rows,
            mean,
            shape,
            blendshapes,
            to_identity,
            sigma,
            coupling,
        })
    }

    /// Whether every value of the model is finite (a template with a
    /// non-finite vertex builds a model that is not).
    #[must_use]
    pub fn is_finite(&self) -> bool {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        finite(&self.mean)
            && finite(&self.shape)
            && finite(&self.blendshapes)
            && finite(self.to_identity.as_slice())
            && finite(&self.sigma)
            && self.coupling.is_finite()
            && self.rows.inter_ocular().is_finite()
    }

    /// The template's name.
    #[must_use]
    pub fn template_name(&self) -> &str {
        &self.template
    }
    /// Shape components kept, `r`.
    #[must_use]
    pub fn components(&self) -> usize {
        self.to_identity.ncols()
    }
    /// Template expressions `E` (the model has `E − 1` blendshapes).
    #[must_use]
    pub fn expression_count(&self) -> usize {
        self.expressions
    }
    /// Template identities `n`.
    #[must_use]
    pub fn identity_count(&self) -> usize {
        self.identities
    }
    /// The standard deviations σ_k of all `n − 1` components, descending.
    #[must_use]
    pub fn standard_deviations(&self) -> &[f64] {
        &self.sigma
    }
    /// The rows the model is evaluated at.
    #[must_use]
    pub fn rows(&self) -> &Rows {
        &self.rows
    }

    /// Whether the template's expression deltas at the rows are the same for
    /// every identity (within 10⁻⁶ of the mean face's inter-ocular distance,
    /// f32 rounding): then the template blend of a fit's weights is the model
    /// itself at the rows, `S(c, β)`.
    #[must_use]
    pub fn blendshapes_are_exact(&self) -> bool {
        self.coupling <= 1e-6 * self.rows.inter_ocular()
    }

    /// The identity weights over the template of shape coefficients `c`.
    ///
    /// # Errors
    /// [`BaselineError::InvalidCoefficients`] when `c` does not have `r`
    /// finite entries.
    pub fn identity_weights(&self, c: &[f64]) -> Result<Vec<f64>, BaselineError> {
        check("shape", c, self.components())?;
        let n = self.identities;
        Ok((0..n)
            .map(|i| {
                1.0 / n as f64
                    + (0..c.len())
                        .map(|k| self.to_identity[(i, k)] * c[k])
                        .sum::<f64>()
            })
            .collect())
    }

    /// `S(c, β)` at all rows (`β` the `E − 1` blendshape weights).
    fn evaluate(&self, c: &[f64], beta: &[f64], x: &mut [f64]) {
        let s3 = self.mean.len();
        x.copy_from_slice(&self.mean);
        for (k, &ck) in c.iter().enumerate() {
            axpy(x, ck, &self.shape[k * s3..(k + 1) * s3]);
        }
        for (e, &b) in beta.iter().enumerate() {
            if b != 0.0 {
                axpy(x, b, &self.blendshapes[e * s3..(e + 1) * s3]);
            }
        }
    }

    /// The 68 landmarks `S(c, β)` in the head frame (`β`: the `E − 1`
    /// blendshape weights, expressions 1…E−1), at the fixed landmark vertices.
    ///
    /// # Errors
    /// [`BaselineError::InvalidCoefficients`] for wrong lengths or non-finite entries.
    pub fn landmarks(&self, c: &[f64], beta: &[f64]) -> Result<[[f64; 3]; K], BaselineError> {
        check("shape", c, self.components())?;
        check("expression", beta, self.expressions - 1)?;
        let mut x = vec![0.0; self.mean.len()];
        self.evaluate(c, beta, &mut x);
        Ok(std::array::from_fn(|j| {
            [x[3 * j], x[3 * j + 1], x[3 * j + 2]]
        }))
    }

    /// Fits the model to 68 landmarks (pixels, x right, y down, iBUG order):
    /// see the module docs.
    ///
    /// # Errors
    /// [`BaselineError::InvalidFitOptions`]; [`BaselineError::DegenerateLandmarks`]
    /// for non-finite points, coincident eye corners or points with no extent.
    pub fn fit(
        &self,
        points: &[[f64; 2]; K],
        options: &FitOptions,
    ) -> Result<MorphableFit, BaselineError> {
        self.fit_traced(points, options, None)
    }

    /// [`MorphableModel::fit`], appending to `energy` (when given) the MAP
    /// objective `‖b − π(S)‖² + λ_c‖c‖² + λ_β‖β‖²` (pixels²) at the start of
    /// each iteration and at the end: `iterations + 1` values. The fit is the
    /// same with or without a trace.
    ///
    /// # Errors
    /// As [`MorphableModel::fit`].
    pub fn fit_traced(
        &self,
        points: &[[f64; 2]; K],
        options: &FitOptions,
        mut energy: Option<&mut Vec<f64>>,
    ) -> Result<MorphableFit, BaselineError> {
        options.validate()?;
        let (r, nb, s3) = (self.components(), self.expressions - 1, self.mean.len());
        let (iod, sigma2) = solve::noise_scale(points, options.noise_iod)?;
        let mut lambda = vec![options.shape_prior * sigma2; r];
        lambda.extend(std::iter::repeat_n(
            options.expression_prior * self.expressions as f64 * sigma2,
            nb,
        ));
        let zero = vec![0.0; r + nb];
        // The shape components, then the blendshapes, at every row.
        let mut cols = self.shape.clone();
        cols.extend_from_slice(&self.blendshapes);
        let jaw = options.jaw_outline && self.rows.has_jaw_outline();
        let mut c = vec![0.0; r];
        let mut beta = vec![0.0; nb];
        let mut corr: [usize; K] = std::array::from_fn(|j| j);
        let mut x = vec![0.0; s3];
        let mut history = Vec::with_capacity(options.iterations + 1);
        self.evaluate(&c, &beta, &mut x);
        // The affine camera of the mean face; later iterations refine it.
        let mut camera =
            solve::scaled_orthographic(&at_rows(&x, &corr), points, options.camera_steps)
                .ok_or_else(solve::no_extent)?;
        for _ in 0..options.iterations {
            if jaw {
                self.rows.pick_jaw(&x, &camera, points, iod, &mut corr);
            }
            history.push(solve::rms(&camera, &x, &corr, points));
            if let Some(trace) = energy.as_deref_mut() {
                trace.push(objective(&history, &c, &beta, &lambda));
            }
            // Shape and expressions together with a pose step: the face
            // m + Σ c_k σ_k p_k + Σ β_e B_e is linear in (c, β), β ≥ 0.
            let mut w = c.clone();
            w.extend_from_slice(&beta);
            (camera, w) = solve::pose_and_part(
                &camera,
                &self.mean,
                &cols,
                s3,
                &corr,
                points,
                &w,
                &lambda,
                &zero,
                Some(r),
            )
            .ok_or_else(solve::no_extent)?;
            c = w[..r].to_vec();
            beta = w[r..].to_vec();
            self.evaluate(&c, &beta, &mut x);
            bilinear::camera::refine_pose(
                &mut camera,
                &at_rows(&x, &corr),
                points,
                options.camera_steps,
            );
        }
        if jaw {
            self.rows.pick_jaw(&x, &camera, points, iod, &mut corr);
            bilinear::camera::refine_pose(
                &mut camera,
                &at_rows(&x, &corr),
                points,
                options.camera_steps,
            );
        }
        history.push(solve::rms(&camera, &x, &corr, points));
        if let Some(trace) = energy {
            trace.push(objective(&history, &c, &beta, &lambda));
        }
        let fitted_landmarks = solve::project_rows(&camera, &x, &corr);
        let mut expression_weights = Vec::with_capacity(self.expressions);
        expression_weights.push(1.0 - beta.iter().sum::<f64>());
        expression_weights.extend_from_slice(&beta);
        Ok(MorphableFit {
            identity_weights: self.identity_weights(&c)?,
            shape_coefficients: c,
            expression_weights,
            camera,
            fitted_landmarks,
            jaw_vertices: self.rows.jaw_vertices(&corr),
            rms_history: history,
        })
    }
}

/// The MAP objective of the last RMS residual in `history` and the
/// coefficients `(c, β)` with their prior weights `lambda` (zero-mean priors).
fn objective(history: &[f64], c: &[f64], beta: &[f64], lambda: &[f64]) -> f64 {
    let rms = history.last().copied().unwrap_or(0.0);
    K as f64 * rms * rms
        + c.iter()
            .chain(beta)
            .zip(lambda)
            .map(|(w, l)| l * w * w)
            .sum::<f64>()
}

/// `y += a·x`.
pub(crate) fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    for (y, x) in y.iter_mut().zip(x) {
        *y += a * x;
    }
}

/// Checks a coefficient vector's length and finiteness.
pub(crate) fn check(kind: &'static str, w: &[f64], len: usize) -> Result<(), BaselineError> {
    if w.len() != len {
        return Err(BaselineError::InvalidCoefficients {
            kind,
            problem: format!("{} values for {len}", w.len()),
        });
    }
    if let Some(k) = w.iter().position(|x| !x.is_finite()) {
        return Err(BaselineError::InvalidCoefficients {
            kind,
            problem: format!("entry {k} = {} is not finite", w[k]),
        });
    }
    Ok(())
}
