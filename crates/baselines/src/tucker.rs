//! The FaceWarehouse bilinear face model (Vlasic et al. 2005; Cao et al.
//! 2014), fitted to 68 landmarks by alternating least squares.
//!
//! # The model
//! The template as a 3-mode tensor `T` (vertices × identities × expressions)
//! at the model rows ([`crate::Rows`]: the 68 landmarks and the jaw outline
//! candidates, the vertices the fit sees), uncentred as in FaceWarehouse. Its
//! HOSVD gives the mode factors `U_id` (`n × r_id`, the leading eigenvectors
//! of the identity-mode Gram matrix `T_(id) T_(id)ᵀ`) and `U_exp` (`E × r_exp`),
//! and the core `C = T ×_id U_idᵀ ×_exp U_expᵀ` (`3S × r_id × r_exp`). A face is
//!
//! ```text
//! X(w_id, w_exp) = C ×_id w_id ×_exp w_exp = Σ_{i,e} (U_id w_id)_i (U_exp w_exp)_e T_{·,i,e},
//! ```
//!
//! so its template weights are `α = U_id w_id`, `β = U_exp w_exp`, and the
//! template blend of those weights is the model on the whole mesh (exact).
//!
//! # Priors (Cao et al. 2014)
//! Template identity i has `w_id = U_id[i, ·]`, template expression e
//! `w_exp = U_exp[e, ·]`: the priors are the Gaussians of those rows, mean
//! `μ` and diagonal variances `v`, as Tikhonov terms
//! `λ_id Σ_k (w_id,k − μ_id,k)²/v_id,k` and the same for expressions, with
//! `λ = w·σ²`, `σ = noise_iod·IOD(b)` pixels.
//!
//! # The fit (ALS)
//! Initialised classically: the mean identity `w_id = μ_id`, the neutral
//! expression `w_exp = U_exp[0, ·]` and the affine camera of that face made a
//! scaled rotation (the same estimate as [`crate::threedmm`]). Each iteration
//! 1. re-picks the jaw points on the outline at the current pose
//!    ([`crate::Rows::pick_jaw`]; in the first three sweeps, where the pose
//!    settles, and once more at the end);
//! 2. `w_id` with `w_exp` fixed: the model is linear in `w_id` with columns
//!    `C ×_exp w_exp`; a regularised linear least-squares solve, together with
//!    one Gauss–Newton step of the pose ([`crate::solve`]);
//! 3. `w_exp` with `w_id` fixed: columns `C ×_id w_id`, the same;
//! 4. with [`FitOptions::line_search`], extrapolates the sweep,
//!    `w ← w_prev + f·(w − w_prev)`, `f = (it + 1)^{1/3}`, kept when the energy
//!    falls (Bro's line search for ALS).
//!
//! A last jaw pick and Gauss–Newton pose refinement close the fit. Plain ALS
//! (pose by itself, then identity, then expression) is slow on this coupled
//! problem: on its own noise-free faces at 25° yaw it still had 1.2° of pose
//! error after 30 sweeps; with the pose steps in the blocks 0.17°, with the
//! line search as well 0.035°.

use crate::solve::{self, at_rows, eigen_descending};
use crate::threedmm::{axpy, check};
use crate::{BaselineError, Rows};
use bilinear::Camera;
use dlm::LANDMARK_COUNT;
use nalgebra::DMatrix;
use template::TemplateDb;

const K: usize = LANDMARK_COUNT;

/// Sweeps that re-pick the jaw correspondences (then once more at the end):
/// the pose settles within the first sweeps.
const PICKS: usize = 3;

/// Options of [`TuckerModel::try_from_template`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct ModelOptions {
    /// Identity rank `r_id` of the core (capped at the identities). Default 40:
    /// see the crate docs.
    pub identity_rank: usize,
    /// Expression rank `r_exp` (capped at the expressions). Default 10: see
    /// the crate docs.
    pub expression_rank: usize,
    /// Build the jaw outline candidates ([`crate::Rows`]).
    pub jaw_outline: bool,
}

impl Default for ModelOptions {
    fn default() -> Self {
        Self {
            identity_rank: 40,
            expression_rank: 10,
            jaw_outline: true,
        }
    }
}

/// Options of [`TuckerModel::fit`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct FitOptions {
    /// ALS iterations (each: camera, jaw, identity, expression).
    pub iterations: usize,
    /// Gauss–Newton pose steps after each linear camera estimate.
    pub camera_steps: usize,
    /// The landmark noise σ the priors assume, as a fraction of the input's
    /// inter-ocular distance.
    pub noise_iod: f64,
    /// Weight of the identity prior (1 = the template identities' variances).
    /// Default 3: see the crate docs.
    pub identity_prior: f64,
    /// Weight of the expression prior.
    pub expression_prior: f64,
    /// Re-pick the jaw correspondences on the outline at each pose.
    pub jaw_outline: bool,
    /// Extrapolate each ALS sweep and keep it when the energy falls (Bro's
    /// line search for alternating least squares).
    pub line_search: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            iterations: 6,
            camera_steps: 3,
            noise_iod: 0.01,
            identity_prior: 3.0,
            expression_prior: 1.0,
            jaw_outline: true,
            line_search: true,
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
                ("identity_prior", self.identity_prior),
                ("expression_prior", self.expression_prior),
            ],
        )
    }
}

/// The Gaussian prior of one mode: mean and variances of the template's rows
/// of the mode factor.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct ModePrior {
    mean: Vec<f64>,
    /// `1/v_k`.
    precision: Vec<f64>,
}

impl ModePrior {
    fn of(u: &DMatrix<f64>) -> Self {
        let (n, r) = (u.nrows() as f64, u.ncols());
        let mean: Vec<f64> = (0..r).map(|k| u.column(k).sum() / n).collect();
        let var: Vec<f64> = (0..r)
            .map(|k| {
                u.column(k)
                    .iter()
                    .map(|x| (x - mean[k]).powi(2))
                    .sum::<f64>()
                    / n
            })
            .collect();
        let floor = 1e-9 * var.iter().fold(0.0f64, |a, &b| a.max(b)).max(1e-300);
        Self {
            mean,
            precision: var.iter().map(|v| 1.0 / v.max(floor)).collect(),
        }
    }
}

/// A template as a Tucker-decomposed bilinear model (see the module docs).
///
/// `Serialize` so that a method can keep it between processes; its values
/// round-trip exactly.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TuckerModel {
    template: String,
    rows: Rows,
    /// `U_id`: `n × r_id`.
    u_id: DMatrix<f64>,
    /// `U_exp`: `E × r_exp`.
    u_exp: DMatrix<f64>,
    /// The core at the rows: `core[(k·r_exp + l)·3S + o]`.
    core: Vec<f64>,
    /// The same, row-major: `core_rows[(row·r_id·r_exp + k·r_exp + l)·3 + c]`
    /// (one contiguous block per row, for evaluating a few rows).
    core_rows: Vec<f64>,
    id_prior: ModePrior,
    exp_prior: ModePrior,
}

/// The result of [`TuckerModel::fit`].
#[derive(Debug, Clone, PartialEq)]
pub struct TuckerFit {
    /// `w_id` (`r_id` values).
    pub identity_coefficients: Vec<f64>,
    /// `w_exp` (`r_exp` values).
    pub expression_coefficients: Vec<f64>,
    /// `α = U_id w_id` over the template identities.
    pub identity_weights: Vec<f64>,
    /// `β = U_exp w_exp` over the template expressions.
    pub expression_weights: Vec<f64>,
    /// The camera (scaled orthographic).
    pub camera: Camera,
    /// The 68 model landmarks projected, pixels.
    pub fitted_landmarks: Vec<[f64; 2]>,
    /// The template vertex each jaw point 0–16 corresponds to.
    pub jaw_vertices: Vec<u32>,
    /// RMS landmark residual (pixels) after each iteration's camera estimate,
    /// then at the end.
    pub rms_history: Vec<f64>,
}

impl TuckerModel {
    /// Builds the model of `db` (see the module docs).
    ///
    /// # Errors
    /// [`BaselineError::InvalidModelOptions`] for a zero rank;
    /// [`BaselineError::DegenerateTemplate`] when the template has fewer than
    /// two identities, no shape or coincident eye corners.
    pub fn try_from_template(
        db: &TemplateDb,
        options: &ModelOptions,
    ) -> Result<Self, BaselineError> {
        if options.identity_rank == 0 || options.expression_rank == 0 {
            return Err(BaselineError::InvalidModelOptions(format!(
                "ranks must be ≥ 1 (identity_rank {}, expression_rank {})",
                options.identity_rank, options.expression_rank
            )));
        }
        let (n, ne) = (db.identity_count(), db.expression_count());
        let degenerate = |problem: String| BaselineError::DegenerateTemplate {
            template: db.name().to_owned(),
            problem,
        };
        if n < 2 {
            return Err(degenerate(format!(
                "{n} identity: a bilinear model needs at least two"
            )));
        }
        let rows = Rows::build(db, options.jaw_outline)?;
        let s3 = 3 * rows.len();
        // The tensor: column (e·n + i) holds mesh (i, e) at the rows.
        let mut t = DMatrix::<f64>::zeros(s3, n * ne);
        for e in 0..ne {
            for i in 0..n {
                rows.gather(db, i, e, t.column_mut(e * n + i).as_mut_slice());
            }
        }
        if !t.iter().all(|v| v.is_finite()) || t.norm() == 0.0 {
            return Err(degenerate("the meshes are not finite or all zero".into()));
        }
        // Mode Gram matrices.
        let mut g_id = DMatrix::<f64>::zeros(n, n);
        let mut g_exp = DMatrix::<f64>::zeros(ne, ne);
        for e in 0..ne {
            let block = t.columns(e * n, n);
            g_id += block.tr_mul(&block);
        }
        for i in 0..n {
            // Columns of identity i over expressions.
            let cols = DMatrix::from_fn(s3, ne, |o, e| t[(o, e * n + i)]);
            g_exp += cols.tr_mul(&cols);
        }
        let (r_id, r_exp) = (
            options.identity_rank.min(n),
            options.expression_rank.min(ne),
        );
        let (_, v_id) = eigen_descending(g_id);
        let (_, v_exp) = eigen_descending(g_exp);
        let u_id = v_id.columns(0, r_id).into_owned();
        let u_exp = v_exp.columns(0, r_exp).into_owned();
        // C = T ×_id U_idᵀ ×_exp U_expᵀ.
        let mut core = vec![0.0; r_id * r_exp * s3];
        let mut t1 = vec![0.0; s3];
        for e in 0..ne {
            for k in 0..r_id {
                t1.fill(0.0);
                for i in 0..n {
                    axpy(&mut t1, u_id[(i, k)], t.column(e * n + i).as_slice());
                }
                for l in 0..r_exp {
                    let o = (k * r_exp + l) * s3;
                    axpy(&mut core[o..o + s3], u_exp[(e, l)], &t1);
                }
            }
        }
        let entries = r_id * r_exp;
        let mut core_rows = vec![0.0; core.len()];
        for q in 0..entries {
            for r in 0..rows.len() {
                for c in 0..3 {
                    core_rows[(r * entries + q) * 3 + c] = core[q * s3 + 3 * r + c];
                }
            }
        }
        Ok(Self {
            template: db.name().to_owned(),
            core_rows,
            rows,
            id_prior: ModePrior::of(&u_id),
            exp_prior: ModePrior::of(&u_exp),
            u_id,
            u_exp,
            core,
        })
    }

    /// Whether every value of the model is finite (a template with a
    /// non-finite vertex builds a model that is not).
    #[must_use]
    pub fn is_finite(&self) -> bool {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        finite(self.u_id.as_slice())
            && finite(self.u_exp.as_slice())
            && finite(&self.core)
            && finite(&self.core_rows)
            && [&self.id_prior, &self.exp_prior]
                .iter()
                .all(|p| finite(&p.mean) && finite(&p.precision))
            && self.rows.inter_ocular().is_finite()
    }

    /// The template's name.
    #[must_use]
    pub fn template_name(&self) -> &str {
        &self.template
    }
    /// `r_id`.
    #[must_use]
    pub fn identity_rank(&self) -> usize {
        self.u_id.ncols()
    }
    /// `r_exp`.
    #[must_use]
    pub fn expression_rank(&self) -> usize {
        self.u_exp.ncols()
    }
    /// The rows the model is evaluated at.
    #[must_use]
    pub fn rows(&self) -> &Rows {
        &self.rows
    }
    /// Template identity i's coefficients `U_id[i, ·]` (`None` past the end).
    #[must_use]
    pub fn template_identity(&self, i: usize) -> Option<Vec<f64>> {
        (i < self.u_id.nrows()).then(|| self.u_id.row(i).iter().copied().collect())
    }
    /// Template expression e's coefficients `U_exp[e, ·]` (`None` past the end).
    #[must_use]
    pub fn template_expression(&self, e: usize) -> Option<Vec<f64>> {
        (e < self.u_exp.nrows()).then(|| self.u_exp.row(e).iter().copied().collect())
    }

    fn s3(&self) -> usize {
        3 * self.rows.len()
    }

    /// `C ×_exp w_exp` of a core with `s3` values per entry: `r_id` columns.
    fn identity_columns(&self, core: &[f64], s3: usize, w_exp: &[f64]) -> Vec<f64> {
        let (r_id, r_exp) = (self.identity_rank(), self.expression_rank());
        let mut out = vec![0.0; r_id * s3];
        for k in 0..r_id {
            for (l, &w) in w_exp.iter().enumerate() {
                let o = (k * r_exp + l) * s3;
                axpy(&mut out[k * s3..(k + 1) * s3], w, &core[o..o + s3]);
            }
        }
        out
    }

    /// `C ×_id w_id` of a core with `s3` values per entry: `r_exp` columns.
    fn expression_columns(&self, core: &[f64], s3: usize, w_id: &[f64]) -> Vec<f64> {
        let r_exp = self.expression_rank();
        let mut out = vec![0.0; r_exp * s3];
        for (k, &w) in w_id.iter().enumerate() {
            for l in 0..r_exp {
                let o = (k * r_exp + l) * s3;
                axpy(&mut out[l * s3..(l + 1) * s3], w, &core[o..o + s3]);
            }
        }
        out
    }

    /// The core at the rows `corr` (`3·68` values per entry).
    fn gather(&self, corr: &[usize; K]) -> Vec<f64> {
        let entries = self.identity_rank() * self.expression_rank();
        let mut out = vec![0.0; entries * 3 * K];
        for (j, &r) in corr.iter().enumerate() {
            self.gather_row(&mut out, j, r);
        }
        out
    }

    /// [`Self::gather`]'s `sub` moved from the rows `before` to `corr`: only
    /// the landmarks whose row changed (the jaw points) are copied.
    fn regather(&self, sub: &mut [f64], before: &[usize; K], corr: &[usize; K]) {
        for (j, (&r, &b)) in corr.iter().zip(before).enumerate() {
            if r != b {
                self.gather_row(sub, j, r);
            }
        }
    }

    /// Row `r` of the core as landmark `j` of a gathered core.
    fn gather_row(&self, out: &mut [f64], j: usize, r: usize) {
        let t3 = 3 * K;
        let entries = self.identity_rank() * self.expression_rank();
        let block = &self.core_rows[r * entries * 3..(r + 1) * entries * 3];
        for (q, b) in block.chunks_exact(3).enumerate() {
            out[q * t3 + 3 * j..q * t3 + 3 * j + 3].copy_from_slice(b);
        }
    }

    /// `X(w_id, w_exp)` at the rows `which` into `x` (all rows; the others
    /// are left as they are).
    fn evaluate_rows(&self, w_id: &[f64], w_exp: &[f64], which: &[usize], x: &mut [f64]) {
        let entries = self.identity_rank() * self.expression_rank();
        let omega: Vec<f64> = w_id
            .iter()
            .flat_map(|a| w_exp.iter().map(move |b| a * b))
            .collect();
        for &r in which {
            let block = &self.core_rows[r * entries * 3..(r + 1) * entries * 3];
            // Two entries per step, two accumulators per coordinate: shorter
            // dependency chains.
            let mut p = [0.0; 6];
            let (pairs, rest) = (omega.chunks_exact(2), block.chunks_exact(6));
            let (o_tail, b_tail) = (pairs.remainder(), rest.remainder());
            for (o, b) in pairs.zip(rest) {
                for c in 0..3 {
                    p[c] += o[0] * b[c];
                    p[3 + c] += o[1] * b[3 + c];
                }
            }
            let mut q = [p[0] + p[3], p[1] + p[4], p[2] + p[5]];
            if let (Some(&o), [b0, b1, b2]) = (o_tail.first(), b_tail) {
                q[0] += o * b0;
                q[1] += o * b1;
                q[2] += o * b2;
            }
            x[3 * r..3 * r + 3].copy_from_slice(&q);
        }
    }

    /// `Σ_k w_k cols_k`.
    fn combine(cols: &[f64], w: &[f64], s3: usize) -> Vec<f64> {
        let mut x = vec![0.0; s3];
        for (k, &wk) in w.iter().enumerate() {
            axpy(&mut x, wk, &cols[k * s3..(k + 1) * s3]);
        }
        x
    }

    /// The 68 landmarks `X(w_id, w_exp)` in the head frame (at the fixed
    /// landmark vertices).
    ///
    /// # Errors
    /// [`BaselineError::InvalidCoefficients`] for wrong lengths or non-finite entries.
    pub fn landmarks(&self, w_id: &[f64], w_exp: &[f64]) -> Result<[[f64; 3]; K], BaselineError> {
        check("identity", w_id, self.identity_rank())?;
        check("expression", w_exp, self.expression_rank())?;
        let x = Self::combine(
            &self.identity_columns(&self.core, self.s3(), w_exp),
            w_id,
            self.s3(),
        );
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
    ) -> Result<TuckerFit, BaselineError> {
        self.fit_traced(points, options, None)
    }

    /// [`TuckerModel::fit`], appending to `energy` (when given) the ALS
    /// objective `‖b − π(X)‖² + λ_id Σ(w_id − μ)²/v + λ_exp Σ(w_exp − μ)²/v`
    /// (pixels²) at the start of each sweep and at the end:
    /// `iterations + 1` values. The fit is the same with or without a trace.
    ///
    /// # Errors
    /// As [`TuckerModel::fit`].
    pub fn fit_traced(
        &self,
        points: &[[f64; 2]; K],
        options: &FitOptions,
        mut trace: Option<&mut Vec<f64>>,
    ) -> Result<TuckerFit, BaselineError> {
        options.validate()?;
        let s3 = self.s3();
        let (iod, sigma2) = solve::noise_scale(points, options.noise_iod)?;
        let scaled = |p: &ModePrior, w: f64| -> Vec<f64> {
            p.precision.iter().map(|q| w * sigma2 * q).collect()
        };
        let lambda_id = scaled(&self.id_prior, options.identity_prior);
        let lambda_exp = scaled(&self.exp_prior, options.expression_prior);
        let jaw = options.jaw_outline && self.rows.has_jaw_outline();
        let mut w_id = self.id_prior.mean.clone();
        let mut w_exp: Vec<f64> = self.u_exp.row(0).iter().copied().collect();
        // The solves see the 68 current rows only (`sub`, `t3` values per
        // core entry, correspondences 0..68); the jaw pick sees all rows.
        let ident: [usize; K] = std::array::from_fn(|j| j);
        let mut corr = ident;
        let t3 = 3 * K;
        let mut sub = self.gather(&corr);
        let mut cols_id = self.identity_columns(&sub, t3, &w_exp);
        let mut x = Self::combine(&cols_id, &w_id, t3);
        let zero = vec![0.0; t3];
        let mut history = Vec::with_capacity(options.iterations + 1);
        // The classical start: the affine camera of the mean neutral face.
        let mut camera =
            solve::scaled_orthographic(&at_rows(&x, &ident), points, options.camera_steps)
                .ok_or_else(solve::no_extent)?;
        let prior = |w: &[f64], p: &ModePrior, lambda: &[f64]| -> f64 {
            w.iter()
                .zip(&p.mean)
                .zip(lambda)
                .map(|((w, m), l)| l * (w - m).powi(2))
                .sum()
        };
        let energy = |camera: &Camera, x: &[f64], w_id: &[f64], w_exp: &[f64]| {
            K as f64 * solve::rms(camera, x, &ident, points).powi(2)
                + prior(w_id, &self.id_prior, &lambda_id)
                + prior(w_exp, &self.exp_prior, &lambda_exp)
        };
        // The jaw pick sees the rows it reads: the jaw landmarks, and the
        // strips of the jaw points on the side turned away from the camera.
        let mut full = vec![0.0; s3];
        let jaw_rows: Vec<usize> = (0..bilinear::contour::JAW_POINTS).collect();
        let mut pick = |camera: &Camera, w_id: &[f64], w_exp: &[f64], corr: &mut [usize; K]| {
            self.evaluate_rows(w_id, w_exp, &jaw_rows, &mut full);
            let view_x = camera.view_direction().x;
            let far: Vec<usize> = jaw_rows
                .iter()
                .filter(|&&j| full[3 * j] * view_x < 0.0)
                .flat_map(|&j| self.rows.strip(j).iter().skip(1).copied())
                .collect();
            self.evaluate_rows(w_id, w_exp, &far, &mut full);
            let before = *corr;
            self.rows.pick_jaw(&full, camera, points, iod, corr);
            *corr != before
        };
        for it in 0..options.iterations {
            let before = corr;
            if jaw && it < PICKS && pick(&camera, &w_id, &w_exp, &mut corr) {
                self.regather(&mut sub, &before, &corr);
                cols_id = self.identity_columns(&sub, t3, &w_exp);
                x = Self::combine(&cols_id, &w_id, t3);
            }
            history.push(solve::rms(&camera, &x, &ident, points));
            if let Some(t) = trace.as_deref_mut() {
                t.push(energy(&camera, &x, &w_id, &w_exp));
            }
            let (prev_id, prev_exp) = (w_id.clone(), w_exp.clone());
            let prev_cols = cols_id.clone();
            // Identity with the expression fixed, then expression with the
            // identity fixed, each with a pose step.
            (camera, w_id) = solve::pose_and_part(
                &camera,
                &zero,
                &cols_id,
                t3,
                &ident,
                points,
                &w_id,
                &lambda_id,
                &self.id_prior.mean,
                None,
            )
            .ok_or_else(solve::no_extent)?;
            let cols_exp = self.expression_columns(&sub, t3, &w_id);
            (camera, w_exp) = solve::pose_and_part(
                &camera,
                &zero,
                &cols_exp,
                t3,
                &ident,
                points,
                &w_exp,
                &lambda_exp,
                &self.exp_prior.mean,
                None,
            )
            .ok_or_else(solve::no_extent)?;
            x = Self::combine(&cols_exp, &w_exp, t3);
            cols_id = self.identity_columns(&sub, t3, &w_exp);
            if options.line_search && it > 0 {
                // Extrapolate the sweep (Bro 1998): w ← w_prev + f·(w − w_prev),
                // f = (it + 1)^{1/3}, kept when the energy falls.
                let f = ((it + 1) as f64).cbrt();
                let ext = |a: &[f64], b: &[f64]| -> Vec<f64> {
                    a.iter().zip(b).map(|(p, n)| p + f * (n - p)).collect()
                };
                let (e_id, e_exp) = (ext(&prev_id, &w_id), ext(&prev_exp, &w_exp));
                // The columns are linear in w_exp: extrapolated as well.
                let e_cols = ext(&prev_cols, &cols_id);
                let e_x = Self::combine(&e_cols, &e_id, t3);
                let mut e_camera = camera;
                bilinear::camera::refine_pose(
                    &mut e_camera,
                    &at_rows(&e_x, &ident),
                    points,
                    options.camera_steps,
                );
                if energy(&e_camera, &e_x, &e_id, &e_exp) < energy(&camera, &x, &w_id, &w_exp) {
                    (w_id, w_exp, x, cols_id, camera) = (e_id, e_exp, e_x, e_cols, e_camera);
                }
            }
        }
        let before = corr;
        if jaw && pick(&camera, &w_id, &w_exp, &mut corr) {
            self.regather(&mut sub, &before, &corr);
            x = Self::combine(&self.identity_columns(&sub, t3, &w_exp), &w_id, t3);
        }
        bilinear::camera::refine_pose(
            &mut camera,
            &at_rows(&x, &ident),
            points,
            options.camera_steps,
        );
        history.push(solve::rms(&camera, &x, &ident, points));
        if let Some(t) = trace {
            t.push(energy(&camera, &x, &w_id, &w_exp));
        }
        let fitted_landmarks = solve::project_rows(&camera, &x, &ident);
        let identity_weights = (&self.u_id * nalgebra::DVector::from_column_slice(&w_id))
            .as_slice()
            .to_vec();
        let expression_weights = (&self.u_exp * nalgebra::DVector::from_column_slice(&w_exp))
            .as_slice()
            .to_vec();
        Ok(TuckerFit {
            identity_coefficients: w_id,
            expression_coefficients: w_exp,
            identity_weights,
            expression_weights,
            camera,
            fitted_landmarks,
            jaw_vertices: self.rows.jaw_vertices(&corr),
            rms_history: history,
        })
    }
}
