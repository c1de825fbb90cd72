//! Several frames of one face: the identity fitted jointly over frames, and
//! fast per-frame fits of the pose and expression with the identity held fixed.
//!
//! # Shared identity
//! For frames `f = 1…F` with landmarks `b_{f,j}`, noise `σ_f = noise_iod · IOD(b_f)`,
//! one identity `a` and per-frame cameras `π_f` and expressions `β_f`,
//!
//! ```text
//! E(a, {β_f, π_f}) = Σ_f [ Σ_j ‖b_{f,j} − π_f(X_j(a, β_f))‖² / σ_f² + w_β·E ‖β_{f,1..} − β⁰_{f,1..}‖² ]
//!                    + w_a·n ‖a‖²,
//! ```
//!
//! the single-image energy of [`crate::fit`] (divided by σ²) summed over the
//! frames with the identity prior counted once: F views of one face pin the
//! identity down better than any one of them. It is minimised by
//! Levenberg–Marquardt over `r + F·(6 + E − 1)` parameters (one dense
//! Cholesky per iteration; F is a handful of well-spread frames).
//!
//! # Fixed identity
//! With `a` fixed, `Z_e = V̄_e + Σ_k a_k H_{k,e}` at every model row is computed
//! once ([`FixedIdentity`]) and the model is linear in β:
//! `X(β) = Σ_e β_e Z_e`. A frame then costs a few damped Gauss–Newton steps of a
//! `136 × (6 + E − 1)` system, warm-started from the previous frame
//! ([`BilinearModel::fit_frame`]).

use crate::BilinearError;
use crate::basis::{BilinearModel, axpy, check_weights};
use crate::camera::{Camera, Projection, apply_delta, pose_rows, refine_pose_weighted};
use crate::contour::{JAW_POINTS, select};
use crate::fit::{
    FitOptions, JawPick, check_points, project_landmarks, residual_weights, reweighted, solve_spd,
};
use dlm::LANDMARK_COUNT;
use nalgebra::DMatrix;

const K: usize = LANDMARK_COUNT;

/// An identity held fixed: the expression columns `Z_e(a)` at every model row.
#[derive(Debug, Clone, PartialEq)]
pub struct FixedIdentity {
    a: Vec<f64>,
    alpha: Vec<f64>,
    /// `Z_e` at all rows, `E × 3S`.
    z: Vec<f64>,
    s3: usize,
    expressions: usize,
}

impl FixedIdentity {
    /// The identity coefficients `a`.
    #[must_use]
    pub fn identity_coefficients(&self) -> &[f64] {
        &self.a
    }

    /// The identity weights `α = 1/n + U_r a` over the template identities.
    #[must_use]
    pub fn identity_weights(&self) -> &[f64] {
        &self.alpha
    }

    /// The 68 landmarks `X(β) = Σ_e β_e Z_e` at the landmark vertices (jaw
    /// points on their fixed vertices), head frame.
    ///
    /// # Errors
    /// [`BilinearError::InvalidWeights`] when β does not have E finite entries.
    pub fn landmarks(&self, beta: &[f64]) -> Result<[[f64; 3]; K], BilinearError> {
        check_weights("expression", beta, self.expressions)?;
        let mut out = [[0.0; 3]; K];
        for (e, &b) in beta.iter().enumerate() {
            if b != 0.0 {
                for (j, p) in out.iter_mut().enumerate() {
                    let z = self.at(e, j);
                    for c in 0..3 {
                        p[c] += b * z[c];
                    }
                }
            }
        }
        Ok(out)
    }

    fn evaluate(&self, beta: &[f64], x: &mut [f64]) {
        x.fill(0.0);
        for (e, &b) in beta.iter().enumerate() {
            if b != 0.0 {
                axpy(x, b, &self.z[e * self.s3..(e + 1) * self.s3]);
            }
        }
    }

    fn at(&self, e: usize, r: usize) -> [f64; 3] {
        let o = e * self.s3 + 3 * r;
        [self.z[o], self.z[o + 1], self.z[o + 2]]
    }
}

/// Where a frame's fit starts: a camera and expression weights (e.g. the
/// previous frame's fit).
#[derive(Debug, Clone, PartialEq)]
pub struct FrameStart {
    /// The camera (its projection kind is kept; a perspective focal length is held).
    pub camera: Camera,
    /// Expression weights β (normalised to sum 1).
    pub expression_weights: Vec<f64>,
}

/// One frame fitted with a fixed identity.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameFit {
    /// The camera.
    pub camera: Camera,
    /// Expression weights β (sum 1).
    pub expression_weights: Vec<f64>,
    /// The 68 model landmarks projected, pixels.
    pub fitted_landmarks: Vec<[f64; 2]>,
    /// The 68 model landmarks in the head frame (at the jaw correspondences used).
    pub landmarks_3d: Vec<[f64; 3]>,
    /// The template vertex each jaw point 0–16 corresponds to.
    pub jaw_vertices: Vec<u32>,
    /// Mean landmark error / outer inter-ocular distance of the input.
    pub nme: f64,
    /// The model row of each landmark (jaw points on their correspondences).
    corr: [usize; K],
}

impl FrameFit {
    /// This fit as the start of the next frame.
    #[must_use]
    pub fn start(&self) -> FrameStart {
        FrameStart {
            camera: self.camera,
            expression_weights: self.expression_weights.clone(),
        }
    }
}

/// The result of [`BilinearModel::fit_shared_identity`].
#[derive(Debug, Clone, PartialEq)]
pub struct SharedIdentityFit {
    /// The identity, fixed.
    pub identity: FixedIdentity,
    /// Each frame fitted with it, in the order given.
    pub frames: Vec<FrameFit>,
    /// The energy (see the module docs) at the start and after each iteration.
    pub energy_history: Vec<f64>,
}

/// Solves `M x = g` for the arrow-shaped normal matrix of the shared fit
/// (the identity block `A` (r × r) first, then F frame blocks `D_f` (q × q)
/// coupled only through `B_f` (r × q)) by the Schur complement on the
/// identity: `(A − Σ B_f D_f⁻¹ B_fᵀ) x_a = g_a − Σ B_f D_f⁻¹ g_f`, then
/// `x_f = D_f⁻¹ (g_f − B_fᵀ x_a)`. `None` when a block is not positive definite.
fn solve_arrow(m: &DMatrix<f64>, g: &[f64], r: usize, q: usize, nf: usize) -> Option<Vec<f64>> {
    let mut schur = m.view((0, 0), (r, r)).into_owned();
    let mut rhs = nalgebra::DVector::from_column_slice(&g[..r]);
    let mut blocks = Vec::with_capacity(nf);
    for f in 0..nf {
        let o = r + f * q;
        let d = m.view((o, o), (q, q)).into_owned().cholesky()?;
        let b = m.view((0, o), (r, q)).into_owned();
        let gf = nalgebra::DVector::from_column_slice(&g[o..o + q]);
        let x = d.solve(&b.transpose());
        let y = d.solve(&gf);
        schur -= &b * &x;
        rhs -= &b * &y;
        blocks.push((x, y));
    }
    let xa = schur.cholesky()?.solve(&rhs);
    let mut out = xa.as_slice().to_vec();
    for (x, y) in &blocks {
        out.extend((y - x * &xa).iter());
    }
    out.iter().all(|v| v.is_finite()).then_some(out)
}

fn check_camera(camera: &Camera) -> Result<(), BilinearError> {
    let finite = camera.rotation.matrix().iter().all(|v| v.is_finite())
        && match camera.projection {
            Projection::ScaledOrthographic { scale, translation } => {
                scale > 0.0 && scale.is_finite() && translation.iter().all(|t| t.is_finite())
            }
            Projection::Perspective {
                focal_px,
                principal_point,
                translation,
            } => {
                focal_px > 0.0
                    && focal_px.is_finite()
                    && principal_point.iter().all(|c| c.is_finite())
                    && translation.iter().all(|t| t.is_finite())
                    && translation[2] < 0.0
            }
        };
    if finite {
        Ok(())
    } else {
        Err(BilinearError::InvalidInitialState(format!(
            "unusable start camera {camera:?}"
        )))
    }
}

fn normalised(model: &BilinearModel, beta: &[f64]) -> Result<Vec<f64>, BilinearError> {
    check_weights("expression", beta, model.expressions)?;
    let sb: f64 = beta.iter().sum();
    if !(sb.abs() > 1e-12) {
        return Err(BilinearError::InvalidWeights {
            kind: "expression",
            problem: "the weights sum to zero".into(),
        });
    }
    Ok(beta.iter().map(|b| b / sb).collect())
}

/// Puts the β increment into `beta` (projected to `β_{e≥1} ≥ 0` when asked).
fn step_beta(beta: &mut [f64], delta: &[f64], nonnegative: bool) {
    for e in 1..beta.len() {
        beta[e] += delta[e - 1];
        if nonnegative {
            beta[e] = beta[e].max(0.0);
        }
    }
    beta[0] = 1.0 - beta[1..].iter().sum::<f64>();
}

fn prior_beta(beta: &[f64], centre: &[f64]) -> f64 {
    beta[1..]
        .iter()
        .zip(&centre[1..])
        .map(|(x, c)| (x - c).powi(2))
        .sum()
}

/// `Σ_j w_j² |b_j − π(x_{corr_j})|²`.
fn residual_sq(
    camera: &Camera,
    x: &[f64],
    corr: &[usize; K],
    points: &[[f64; 2]; K],
    w: &[f64; K],
) -> f64 {
    corr.iter()
        .zip(points)
        .zip(w)
        .map(|((&r, b), w)| {
            let p = camera.project([x[3 * r], x[3 * r + 1], x[3 * r + 2]]);
            w * w * ((p[0] - b[0]).powi(2) + (p[1] - b[1]).powi(2))
        })
        .sum()
}

fn current(x: &[f64], corr: &[usize; K]) -> Vec<[f64; 3]> {
    corr.iter()
        .map(|&r| [x[3 * r], x[3 * r + 1], x[3 * r + 2]])
        .collect()
}

impl BilinearModel {
    /// Holds identity coefficients `a` fixed (see the module docs).
    ///
    /// # Errors
    /// [`BilinearError::InvalidWeights`] when `a` does not have `r` finite entries.
    pub fn fix_identity(&self, a: &[f64]) -> Result<FixedIdentity, BilinearError> {
        let alpha = self.try_identity_weights(a)?;
        let s3 = 3 * self.row_count();
        let mut z = vec![0.0; self.expressions * s3];
        self.expression_columns(&self.full_view(), a, &mut z);
        Ok(FixedIdentity {
            a: a.to_vec(),
            alpha,
            z,
            s3,
            expressions: self.expressions,
        })
    }

    fn pick(
        &self,
        on: bool,
        camera: &Camera,
        x: &[f64],
        margin: f64,
        observed: Option<&[[f64; 2]]>,
        corr: &mut [usize; K],
    ) {
        if on {
            select(
                &self.strips[..JAW_POINTS],
                x,
                &|p| camera.project(p),
                camera.view_direction().x,
                margin,
                observed,
                corr,
            );
        }
    }

    /// Fits one frame's camera and expression with the identity fixed, from
    /// `start` (see the module docs). Uses `options`' iterations, camera
    /// steps, priors, non-negativity, jaw outline and jaw pick; the camera
    /// keeps `start`'s projection kind (`options.camera` is not read).
    ///
    /// # Errors
    /// [`BilinearError::InvalidFitOptions`]; [`BilinearError::InvalidWeights`]
    /// for weights of the wrong length, non-finite or summing to zero;
    /// [`BilinearError::InvalidInitialState`] for an unusable camera;
    /// [`BilinearError::DegenerateLandmarks`] for non-finite points,
    /// coincident eye corners or a diverged fit.
    pub fn fit_frame(
        &self,
        identity: &FixedIdentity,
        points: &[[f64; 2]; K],
        start: &FrameStart,
        options: &FitOptions,
    ) -> Result<FrameFit, BilinearError> {
        options.validate()?;
        if identity.s3 != 3 * self.row_count() || identity.expressions != self.expressions {
            return Err(BilinearError::InvalidWeights {
                kind: "identity",
                problem: "the fixed identity belongs to another model".into(),
            });
        }
        let iod = check_points(points)?;
        check_camera(&start.camera)?;
        let mut beta = normalised(self, &start.expression_weights)?;
        let ne = self.expressions;
        let sigma2 = (options.noise_iod * iod).powi(2);
        let lambda_b = options.expression_prior * ne as f64 * sigma2;
        let margin = 0.003 * iod;
        let observed = match options.jaw_pick {
            JawPick::Outermost => None,
            JawPick::Nearest => Some(&points[..]),
        };
        let jaw = options.jaw_outline && self.has_jaw_outline();
        let centre: Vec<f64> = if options.expression_prior_initial {
            beta.clone()
        } else {
            (0..ne).map(|e| f64::from(u8::from(e == 0))).collect()
        };
        let mut camera = start.camera;
        let mut x = vec![0.0; identity.s3];
        identity.evaluate(&beta, &mut x);
        let mut corr: [usize; K] = std::array::from_fn(|j| j);
        self.pick(jaw, &camera, &x, margin, observed, &mut corr);
        refine_pose_weighted(
            &mut camera,
            &current(&x, &corr),
            points,
            &residual_weights(&corr, options.outline_weight),
            options.camera_steps,
        );
        let q = 6 + ne - 1;
        let mut jt = DMatrix::<f64>::zeros(q, 2 * K);
        let mut res = nalgebra::DVector::<f64>::zeros(2 * K);
        let mut xt = vec![0.0; identity.s3];
        let mut mu = 1e-4;
        let r2 = |camera: &Camera, x: &[f64], corr: &[usize; K], j: usize| {
            let r = corr[j];
            let p = camera.project([x[3 * r], x[3 * r + 1], x[3 * r + 2]]);
            (p[0] - points[j][0]).powi(2) + (p[1] - points[j][1]).powi(2)
        };
        for _ in 0..options.iterations {
            self.pick(jaw, &camera, &x, margin, observed, &mut corr);
            let w = reweighted(&corr, options, sigma2, |j| r2(&camera, &x, &corr, j));
            for (j, &r) in corr.iter().enumerate() {
                let x0 = [x[3 * r], x[3 * r + 1], x[3 * r + 2]];
                let jac = camera.jacobian(x0);
                let p = camera.project(x0);
                let pose = pose_rows(&camera, x0);
                let z0 = identity.at(0, r);
                for i in 0..2 {
                    let ri = 2 * j + i;
                    res[ri] = w[j] * (points[j][i] - p[i]);
                    let col = &mut jt.as_mut_slice()[ri * q..(ri + 1) * q];
                    col[..6].copy_from_slice(&pose[i]);
                    let jr = jac[i];
                    for e in 1..ne {
                        let ze = identity.at(e, r);
                        col[5 + e] = jr[0] * (ze[0] - z0[0])
                            + jr[1] * (ze[1] - z0[1])
                            + jr[2] * (ze[2] - z0[2]);
                    }
                    if w[j] != 1.0 {
                        col.iter_mut().for_each(|c| *c *= w[j]);
                    }
                }
            }
            let mut normal = &jt * jt.transpose();
            let mut grad = &jt * &res;
            for e in 1..ne {
                normal[(5 + e, 5 + e)] += lambda_b;
                grad[5 + e] -= lambda_b * (beta[e] - centre[e]);
            }
            let cost0 = res.norm_squared() + lambda_b * prior_beta(&beta, &centre);
            let diag: Vec<f64> = (0..q).map(|k| normal[(k, k)].max(1e-300)).collect();
            let mut accepted = false;
            let mut converged = false;
            for _ in 0..3 {
                let mut m = normal.clone();
                for k in 0..q {
                    m[(k, k)] += mu * diag[k];
                }
                let Some(delta) = solve_spd(m.as_mut_slice(), grad.as_slice()) else {
                    mu *= 10.0;
                    continue;
                };
                let Some(cam) = apply_delta(&camera, &delta) else {
                    mu *= 10.0;
                    continue;
                };
                let mut b = beta.clone();
                step_beta(&mut b, &delta[6..], options.expression_nonnegative);
                identity.evaluate(&b, &mut xt);
                let cost =
                    residual_sq(&cam, &xt, &corr, points, &w) + lambda_b * prior_beta(&b, &centre);
                if cost.is_finite() && cost <= cost0 {
                    converged = cost > cost0 * (1.0 - 1e-6);
                    (camera, beta) = (cam, b);
                    std::mem::swap(&mut x, &mut xt);
                    mu = (mu / 3.0).max(1e-7);
                    accepted = true;
                    break;
                }
                mu *= 10.0;
            }
            if !accepted || converged {
                break;
            }
        }
        self.pick(jaw, &camera, &x, margin, observed, &mut corr);
        let w = reweighted(&corr, options, sigma2, |j| r2(&camera, &x, &corr, j));
        refine_pose_weighted(&mut camera, &current(&x, &corr), points, &w, 1);
        self.frame_result(camera, beta, &x, &corr, points, iod)
    }

    fn frame_result(
        &self,
        camera: Camera,
        beta: Vec<f64>,
        x: &[f64],
        corr: &[usize; K],
        points: &[[f64; 2]; K],
        iod: f64,
    ) -> Result<FrameFit, BilinearError> {
        let landmarks_3d = current(x, corr);
        let (fitted, nme) = project_landmarks(&camera, &landmarks_3d, points, iod)?;
        Ok(FrameFit {
            camera,
            expression_weights: beta,
            fitted_landmarks: fitted,
            landmarks_3d,
            jaw_vertices: (0..JAW_POINTS).map(|j| self.rows[corr[j]]).collect(),
            nme,
            corr: *corr,
        })
    }

    /// The frame `like` at another camera and expression (e.g. smoothed
    /// values): landmarks at `like`'s correspondences, projected; `nme`
    /// against `points`, or NaN without them.
    ///
    /// # Errors
    /// [`BilinearError::InvalidWeights`] for β of the wrong length, non-finite
    /// or summing to zero; [`BilinearError::InvalidInitialState`] for an
    /// unusable camera; [`BilinearError::DegenerateLandmarks`] as
    /// [`BilinearModel::fit_frame`].
    pub fn frame_at(
        &self,
        identity: &FixedIdentity,
        like: &FrameFit,
        camera: Camera,
        expression_weights: &[f64],
        points: Option<&[[f64; 2]; K]>,
    ) -> Result<FrameFit, BilinearError> {
        check_camera(&camera)?;
        let beta = normalised(self, expression_weights)?;
        let mut x = vec![0.0; identity.s3];
        identity.evaluate(&beta, &mut x);
        match points {
            Some(p) => {
                let iod = check_points(p)?;
                self.frame_result(camera, beta, &x, &like.corr, p, iod)
            }
            None => {
                let dummy = [[0.0; 2]; K];
                let mut f = self.frame_result(camera, beta, &x, &like.corr, &dummy, 1.0)?;
                f.nme = f64::NAN;
                Ok(f)
            }
        }
    }

    /// Fits one identity to several frames jointly with their cameras and
    /// expressions (see the module docs), from identity coefficients `a0` and
    /// one start per frame; then fits each frame once more with that identity
    /// fixed ([`BilinearModel::fit_frame`]).
    ///
    /// # Errors
    /// As [`BilinearModel::fit_frame`]; [`BilinearError::InvalidInitialState`]
    /// when no frames are given or `frames` and `starts` differ in length.
    pub fn fit_shared_identity(
        &self,
        frames: &[[[f64; 2]; K]],
        starts: &[FrameStart],
        a0: &[f64],
        options: &FitOptions,
    ) -> Result<SharedIdentityFit, BilinearError> {
        options.validate()?;
        check_weights("identity coefficient", a0, self.rank)?;
        if frames.is_empty() || frames.len() != starts.len() {
            return Err(BilinearError::InvalidInitialState(format!(
                "{} frames and {} starts: give one start per frame, at least one",
                frames.len(),
                starts.len()
            )));
        }
        let (r, ne, nf) = (self.rank, self.expressions, frames.len());
        let q = 6 + ne - 1;
        let np = r + nf * q;
        let jaw = options.jaw_outline && self.has_jaw_outline();
        let s_all = 3 * self.row_count();
        // Per frame: 1/σ², margin, camera, β, prior centre, correspondences, rows.
        let mut inv_s2 = Vec::with_capacity(nf);
        let mut margins = Vec::with_capacity(nf);
        let mut cams = Vec::with_capacity(nf);
        let mut betas = Vec::with_capacity(nf);
        let mut centres = Vec::with_capacity(nf);
        for (points, start) in frames.iter().zip(starts) {
            let iod = check_points(points)?;
            check_camera(&start.camera)?;
            inv_s2.push(1.0 / (options.noise_iod.max(1e-6) * iod).powi(2));
            margins.push(0.003 * iod);
            cams.push(start.camera);
            let beta = normalised(self, &start.expression_weights)?;
            centres.push(if options.expression_prior_initial {
                beta.clone()
            } else {
                (0..ne).map(|e| f64::from(u8::from(e == 0))).collect()
            });
            betas.push(beta);
        }
        let observed = |f: usize| match options.jaw_pick {
            JawPick::Outermost => None,
            JawPick::Nearest => Some(&frames[f][..]),
        };
        let lambda_a = options.identity_prior * self.identities as f64;
        let lambda_b = options.expression_prior * ne as f64;
        let mut a = a0.to_vec();
        let mut corrs = vec![std::array::from_fn::<usize, K, _>(|j| j); nf];
        let mut x = vec![0.0; s_all];
        for f in 0..nf {
            self.evaluate_rows(&self.full_view(), &a, &betas[f], &mut x);
            self.pick(jaw, &cams[f], &x, margins[f], observed(f), &mut corrs[f]);
            refine_pose_weighted(
                &mut cams[f],
                &current(&x, &corrs[f]),
                &frames[f],
                &residual_weights(&corrs[f], options.outline_weight),
                options.camera_steps,
            );
        }
        let weights_of = |corrs: &[[usize; K]]| -> Vec<[f64; K]> {
            corrs
                .iter()
                .map(|c| residual_weights(c, options.outline_weight))
                .collect()
        };
        // The energy at the current correspondences.
        let energy = |a: &[f64],
                      cams: &[Camera],
                      betas: &[Vec<f64>],
                      subs: &[crate::basis::RowData],
                      ws: &[[f64; K]]| {
            let mut e = lambda_a * a.iter().map(|v| v * v).sum::<f64>();
            let mut z = vec![0.0; ne * 3 * K];
            let mut x68 = vec![0.0; 3 * K];
            let ident: [usize; K] = std::array::from_fn(|j| j);
            for f in 0..nf {
                self.expression_columns(&subs[f].view(), a, &mut z);
                x68.fill(0.0);
                for (k, &b) in betas[f].iter().enumerate() {
                    axpy(&mut x68, b, &z[k * 3 * K..(k + 1) * 3 * K]);
                }
                e += residual_sq(&cams[f], &x68, &ident, &frames[f], &ws[f]) * inv_s2[f]
                    + lambda_b * prior_beta(&betas[f], &centres[f]);
            }
            e
        };
        let mut subs: Vec<_> = corrs.iter().map(|c| self.subset(c)).collect();
        let mut ws = weights_of(&corrs);
        let mut history = vec![energy(&a, &cams, &betas, &subs, &ws)];
        let s3 = 3 * K;
        let mut y = vec![0.0; r * s3];
        let mut base = vec![0.0; s3];
        let mut z = vec![0.0; ne * s3];
        let lq = 6 + r + ne - 1;
        let mut jt = DMatrix::<f64>::zeros(lq, 2 * K);
        let mut res = nalgebra::DVector::<f64>::zeros(2 * K);
        let mut mu = 1e-4;
        for it in 0..options.iterations {
            if jaw && it > 0 {
                for f in 0..nf {
                    self.evaluate_rows(&self.full_view(), &a, &betas[f], &mut x);
                    let before = corrs[f];
                    self.pick(jaw, &cams[f], &x, margins[f], observed(f), &mut corrs[f]);
                    self.update_subset(&mut subs[f], &before, &corrs[f]);
                }
            }
            ws = weights_of(&corrs);
            let cost0 = energy(&a, &cams, &betas, &subs, &ws);
            let mut normal = DMatrix::<f64>::zeros(np, np);
            let mut grad = vec![0.0; np];
            for f in 0..nf {
                let v = subs[f].view();
                self.identity_columns(&v, &betas[f], &mut y, &mut base);
                self.expression_columns(&v, &a, &mut z);
                let sw = inv_s2[f].sqrt();
                for j in 0..K {
                    let w = sw * ws[f][j];
                    let o = 3 * j;
                    let mut x0 = [0.0; 3];
                    for (e, &b) in betas[f].iter().enumerate() {
                        for c in 0..3 {
                            x0[c] += b * z[e * s3 + o + c];
                        }
                    }
                    let jac = cams[f].jacobian(x0);
                    let p = cams[f].project(x0);
                    let pose = pose_rows(&cams[f], x0);
                    for i in 0..2 {
                        let ri = 2 * j + i;
                        let jr = jac[i];
                        res[ri] = w * (frames[f][j][i] - p[i]);
                        let col = &mut jt.as_mut_slice()[ri * lq..(ri + 1) * lq];
                        for k in 0..6 {
                            col[k] = w * pose[i][k];
                        }
                        for k in 0..r {
                            let yk = &y[k * s3 + o..k * s3 + o + 3];
                            col[6 + k] = w * (jr[0] * yk[0] + jr[1] * yk[1] + jr[2] * yk[2]);
                        }
                        for e in 1..ne {
                            let ze = &z[e * s3 + o..e * s3 + o + 3];
                            let z0 = &z[o..o + 3];
                            col[5 + r + e] = w
                                * (jr[0] * (ze[0] - z0[0])
                                    + jr[1] * (ze[1] - z0[1])
                                    + jr[2] * (ze[2] - z0[2]));
                        }
                    }
                }
                let ln = &jt * jt.transpose();
                let lg = &jt * &res;
                // Local index → global: pose k → r + f·q + k, a k → k,
                // β_e → r + f·q + 6 + (e − 1).
                let global = |l: usize| {
                    if l < 6 {
                        r + f * q + l
                    } else if l < 6 + r {
                        l - 6
                    } else {
                        r + f * q + (l - r)
                    }
                };
                for l1 in 0..lq {
                    let g1 = global(l1);
                    grad[g1] += lg[l1];
                    for l2 in 0..lq {
                        normal[(g1, global(l2))] += ln[(l1, l2)];
                    }
                }
                for e in 1..ne {
                    let g = r + f * q + 5 + e;
                    normal[(g, g)] += lambda_b;
                    grad[g] -= lambda_b * (betas[f][e] - centres[f][e]);
                }
            }
            for k in 0..r {
                normal[(k, k)] += lambda_a;
                grad[k] -= lambda_a * a[k];
            }
            let diag: Vec<f64> = (0..np).map(|k| normal[(k, k)].max(1e-300)).collect();
            let mut accepted = false;
            let mut converged = false;
            for _ in 0..3 {
                let mut m = normal.clone();
                for k in 0..np {
                    m[(k, k)] += mu * diag[k];
                }
                let Some(delta) = solve_arrow(&m, &grad, r, q, nf) else {
                    mu *= 10.0;
                    continue;
                };
                let na: Vec<f64> = (0..r).map(|k| a[k] + delta[k]).collect();
                let mut ncams = Vec::with_capacity(nf);
                let mut nbetas = Vec::with_capacity(nf);
                for f in 0..nf {
                    let d = &delta[r + f * q..r + (f + 1) * q];
                    let Some(c) = apply_delta(&cams[f], d) else {
                        break;
                    };
                    ncams.push(c);
                    let mut b = betas[f].clone();
                    step_beta(&mut b, &d[6..], options.expression_nonnegative);
                    nbetas.push(b);
                }
                if ncams.len() < nf {
                    mu *= 10.0;
                    continue;
                }
                let cost = energy(&na, &ncams, &nbetas, &subs, &ws);
                if cost.is_finite() && cost <= cost0 {
                    converged = cost > cost0 * (1.0 - 1e-6);
                    (a, cams, betas) = (na, ncams, nbetas);
                    mu = (mu / 3.0).max(1e-7);
                    accepted = true;
                    history.push(cost);
                    break;
                }
                mu *= 10.0;
            }
            if !accepted || (converged && !jaw) {
                break;
            }
        }
        let identity = self.fix_identity(&a)?;
        let once = FitOptions {
            iterations: 1,
            camera_steps: 1,
            ..options.clone()
        };
        let frames = frames
            .iter()
            .zip(cams.iter().zip(&betas))
            .map(|(points, (camera, beta))| {
                let start = FrameStart {
                    camera: *camera,
                    expression_weights: beta.clone(),
                };
                self.fit_frame(&identity, points, &start, &once)
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(SharedIdentityFit {
            identity,
            frames,
            energy_history: history,
        })
    }
}
