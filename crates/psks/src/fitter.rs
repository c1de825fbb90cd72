//! [`Fitter`]: everything per template computed once, then fits of many faces.

use crate::energy::{K, Shape, Source, energy_of_score, gram_self, moments, relative_shape, score};
use crate::pose::{
    Mat3, Vec3, camera_from_head, camera_of_view, dot3, head_from_camera, view_of_head,
    yaw_pitch_roll,
};
use crate::tensor::DlmTensor;
use crate::{FIT_FORMAT_VERSION, Fit, FitError, FitOptions, Pose, SearchKind, Timings};
use std::time::Instant;
use template::TemplateDb;

/// Per-template data shared by the searches.
#[derive(Debug, Clone)]
pub(crate) struct Prepared {
    pub identities: usize,
    pub expressions: usize,
    /// `X'_t = X_t − o(X_t)` per template t = i·E + e, block layout.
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

/// The initial DLM (Algorithm 3, step 4): a template and a head rotation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitialDlm {
    /// Template identity index.
    pub identity: usize,
    /// Template expression index.
    pub expression: usize,
    /// The head rotation `R_head` it was found under (for the factored search:
    /// the exact best view with zero roll; roll does not change the energy).
    pub rotation: [[f64; 3]; 3],
    /// Its energy (Eq. 15), radians.
    pub energy: f64,
}

/// A template database prepared for fitting: the DLM tensor (for
/// [`SearchKind::Paper`]), the per-template moments `C`, nose axes and
/// origin-relative landmark sets, computed once in [`Fitter::new`] and shared by
/// every fit (`fit` takes `&self`; a `Fitter` is `Sync`).
#[derive(Debug)]
pub struct Fitter<'a> {
    db: &'a TemplateDb,
    options: FitOptions,
    prepared: Prepared,
    tensor: Option<DlmTensor>,
    views: Vec<Vec3>,
}

impl<'a> Fitter<'a> {
    /// Prepares `db` for fits with `options`.
    ///
    /// # Panics
    /// When [`Fitter::try_new`] fails.
    #[must_use]
    pub fn new(db: &'a TemplateDb, options: &FitOptions) -> Self {
        match Self::try_new(db, options) {
            Ok(f) => f,
            Err(e) => panic!("Fitter::new: {e}"),
        }
    }

    /// Prepares `db` for fits with `options`.
    ///
    /// # Errors
    /// [`FitError::InvalidOptions`]; [`FitError::DegenerateTemplate`] when a
    /// template's landmarks all coincide or its nose axis has zero length.
    pub fn try_new(db: &'a TemplateDb, options: &FitOptions) -> Result<Self, FitError> {
        options.validate()?;
        let variant = options.dlm;
        let (ni, ne) = (db.identity_count(), db.expression_count());
        let mut prepared = Prepared {
            identities: ni,
            expressions: ne,
            rel: Vec::with_capacity(ni * ne),
            gram: Vec::with_capacity(ni * ne),
            nose: Vec::with_capacity(ni * ne),
            rel32: Vec::with_capacity(ni * ne),
            mean: [0.0; 3 * K],
            mean_gram: [[0.0; 3]; 3],
        };
        for i in 0..ni {
            for e in 0..ne {
                let x = db.landmarks(i, e);
                let rel = relative_shape(variant, x);
                let c = gram_self(&rel);
                let nose = [0, 1, 2]
                    .map(|c| x[crate::energy::NOSE_TIP][c] - x[crate::energy::NOSE_TOP][c]);
                let bad = |problem: String| FitError::DegenerateTemplate {
                    name: db.name().to_owned(),
                    problem,
                };
                if !(c[0][0] + c[1][1] + c[2][2] > 0.0) {
                    return Err(bad(format!(
                        "the landmarks of mesh ({i}, {e}) all coincide"
                    )));
                }
                if variant == dlm::DlmVariant::Paper && dot3(nose, nose) == 0.0 {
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
        let tensor = (options.search == SearchKind::Paper)
            .then(|| DlmTensor::build(db, &options.rotation_grid, variant));
        let views = options
            .view_grid
            .yaw_deg
            .iter()
            .flat_map(|&y| {
                options.view_grid.pitch_deg.iter().map(move |&p| {
                    view_of_head(&crate::pose::head_rotation(
                        y.to_radians(),
                        p.to_radians(),
                        0.0,
                    ))
                })
            })
            .collect();
        Ok(Self {
            db,
            options: options.clone(),
            prepared,
            tensor,
            views,
        })
    }

    /// The options this fitter was prepared with.
    #[must_use]
    pub fn options(&self) -> &FitOptions {
        &self.options
    }

    /// The template database.
    #[must_use]
    pub fn template(&self) -> &'a TemplateDb {
        self.db
    }

    /// Fits the template to 68 landmarks (pixels).
    ///
    /// # Errors
    /// [`FitError::DegenerateLandmarks`] when the landmarks have no DLM of the
    /// chosen variant or no inter-ocular distance.
    pub fn fit(&self, landmarks: &dlm::Landmarks) -> Result<Fit, FitError> {
        self.fit_points(&landmarks.to_arrays())
    }

    /// [`Fitter::fit`] on raw points (pixels, x right, y down, iBUG order).
    ///
    /// # Errors
    /// As [`Fitter::fit`].
    pub fn fit_points(&self, points: &[[f64; 2]; K]) -> Result<Fit, FitError> {
        let t0 = Instant::now();
        let initial = self.initial_search(points)?;
        let t1 = Instant::now();
        let mut fit = self.path_search(points, &initial)?;
        let t2 = Instant::now();
        if self.options.refine.enabled {
            fit = self.refine(points, fit)?;
        }
        let t3 = Instant::now();
        fit.timings_ms = Timings {
            initial_search: (t1 - t0).as_secs_f64() * 1e3,
            path_search: (t2 - t1).as_secs_f64() * 1e3,
            refine: (t3 - t2).as_secs_f64() * 1e3,
            total: (t3 - t0).as_secs_f64() * 1e3,
        };
        Ok(fit)
    }

    /// The initial search alone (explicit tensor or factored, per the options).
    ///
    /// # Errors
    /// [`FitError::DegenerateLandmarks`].
    pub fn initial_search(&self, points: &[[f64; 2]; K]) -> Result<InitialDlm, FitError> {
        let source = Source::try_new(points, self.options.dlm)?;
        let ne = self.prepared.expressions;
        let (template, rotation) = match &self.tensor {
            Some(tensor) => {
                let hit = tensor.search(&source)?;
                (hit.template, tensor.rotations[hit.rotation])
            }
            None => {
                let c = crate::factored::search(
                    &self.prepared,
                    &source,
                    &self.views,
                    self.options.refine_top,
                );
                (c.template, head_from_camera(&camera_of_view(c.view)))
            }
        };
        let m = moments(&source, &self.prepared.rel[template]);
        let energy = energy_of_score(
            source.variant,
            score(source.variant, &m, view_of_head(&rotation)),
        );
        Ok(InitialDlm {
            identity: template / ne,
            expression: template % ne,
            rotation,
            energy,
        })
    }

    /// The path search from an initial DLM, and the [`Fit`] it ends in
    /// (`timings_ms` left zero).
    ///
    /// # Errors
    /// [`FitError::DegenerateLandmarks`]; [`FitError::InvalidOptions`] when the
    /// initial DLM indexes no template.
    pub fn path_search(
        &self,
        points: &[[f64; 2]; K],
        initial: &InitialDlm,
    ) -> Result<Fit, FitError> {
        let source = Source::try_new(points, self.options.dlm)?;
        let (ni, ne) = (self.prepared.identities, self.prepared.expressions);
        if initial.identity >= ni || initial.expression >= ne {
            return Err(FitError::InvalidOptions(format!(
                "initial DLM ({}, {}) outside {ni} × {ne} templates",
                initial.identity, initial.expression
            )));
        }
        let out = crate::path::search(
            &self.prepared,
            &source,
            &self.options,
            (initial.identity, initial.expression),
            view_of_head(&initial.rotation),
        );
        self.assemble(points, out)
    }

    /// The final refinement ([`crate::Refine`], with this fitter's
    /// `options().refine.ridge` and `rounds`, whether or not `enabled`) of a fit
    /// of `points` by this fitter: affine α, then affine β, then the view, roll,
    /// scale and translation, `rounds` times. Returns the round with the lowest
    /// NME if it is lower than `fit.nme` (with the refined energy appended to
    /// `energy_history`), otherwise `fit` unchanged.
    ///
    /// # Errors
    /// [`FitError::DegenerateLandmarks`] as [`Fitter::fit`];
    /// [`FitError::WeightCount`] when `fit` has weights of the wrong lengths.
    pub fn refine(&self, points: &[[f64; 2]; K], fit: Fit) -> Result<Fit, FitError> {
        use crate::refine::{Projected, centre, constrained_ridge};
        let db = self.db;
        let (ni, ne) = (self.prepared.identities, self.prepared.expressions);
        if fit.alpha.len() != ni || fit.beta.len() != ne {
            return Err(FitError::WeightCount {
                alpha: fit.alpha.len(),
                beta: fit.beta.len(),
                identities: ni,
                expressions: ne,
            });
        }
        let source = Source::try_new(points, self.options.dlm)?;
        let variant = source.variant;
        let options = self.options.refine;
        let mut target: Projected = [0.0; 2 * K];
        for (j, p) in points.iter().enumerate() {
            target[j] = p[0];
            target[K + j] = p[1];
        }
        centre(&mut target);
        let (alpha0, beta0) = (fit.alpha.clone(), fit.beta.clone());
        let mut current = fit.clone();
        let mut best: Option<Fit> = None;
        for _ in 0..options.rounds {
            // Candidates are blended in the head frame (Y_i = Σ_e β_e X_{i,e},
            // Z_e = Σ_i α_i X_{i,e}), then projected s·(q₁·Y, q₂·Y) and centred.
            let q = camera_from_head(&current.rotation);
            let s = current.scale;
            let column = |weights: &[f64], index: &dyn Fn(usize) -> (usize, usize)| {
                let mut y = [[0.0; 3]; K];
                for (n, &w) in weights.iter().enumerate() {
                    if w != 0.0 {
                        let (i, e) = index(n);
                        for (acc, p) in y.iter_mut().zip(db.landmarks(i, e)) {
                            for c in 0..3 {
                                acc[c] += w * p[c];
                            }
                        }
                    }
                }
                let mut p: Projected = [0.0; 2 * K];
                for (j, yj) in y.iter().enumerate() {
                    p[j] = s * dot3(q[0], *yj);
                    p[K + j] = s * dot3(q[1], *yj);
                }
                centre(&mut p);
                (y, p)
            };
            let beta = current.beta.clone();
            let columns: Vec<Projected> = (0..ni).map(|i| column(&beta, &|e| (i, e)).1).collect();
            let Some(alpha) = constrained_ridge(&columns, &target, &alpha0, options.ridge) else {
                break;
            };
            let (z, columns): (Vec<_>, Vec<Projected>) =
                (0..ne).map(|e| column(&alpha, &|i| (i, e))).unzip();
            let Some(beta) = constrained_ridge(&columns, &target, &beta0, options.ridge) else {
                break;
            };
            // X(α, β) = Σ_e β_e Z_e.
            let mut x = [[0.0; 3]; K];
            for (ze, &b) in z.iter().zip(&beta) {
                for (acc, p) in x.iter_mut().zip(ze) {
                    for c in 0..3 {
                        acc[c] += b * p[c];
                    }
                }
            }
            // The view for the new shape, from the current one (as after a path step).
            let shape = relative_shape(variant, &x);
            let m = moments(&source, &shape);
            let (view, sc) = crate::view::refine(
                |v| score(variant, &m, v),
                view_of_head(&current.rotation),
                crate::path::ROTATION_ITERATIONS,
            );
            let mut history = fit.energy_history.clone();
            history.push(energy_of_score(variant, sc));
            current = self.assemble_shape(
                points,
                &x,
                crate::path::PathOutcome {
                    alpha,
                    beta,
                    view,
                    path: fit.path.clone(),
                    history,
                },
            )?;
            if best.as_ref().is_none_or(|b| current.nme < b.nme) {
                best = Some(current.clone());
            }
        }
        Ok(match best {
            Some(b) if b.nme < fit.nme => b,
            _ => fit,
        })
    }

    /// The fitted landmark set, pose, scale and translation, and the metrics.
    fn assemble(
        &self,
        points: &[[f64; 2]; K],
        out: crate::path::PathOutcome,
    ) -> Result<Fit, FitError> {
        let x = crate::regenerate::blend_landmarks(self.db, &out.alpha, &out.beta);
        self.assemble_shape(points, &x, out)
    }

    /// [`Fitter::assemble`] with the blend `x = X(α, β)` of `out`'s weights given.
    fn assemble_shape(
        &self,
        points: &[[f64; 2]; K],
        x: &[[f64; 3]; K],
        out: crate::path::PathOutcome,
    ) -> Result<Fit, FitError> {
        let db = self.db;
        // Procrustes in the image plane: pixel ≈ λ·y with complex λ = s·e^{iψ}.
        let q0 = camera_of_view(out.view);
        let proj = x.map(|p| [dot3(q0[0], p), dot3(q0[1], p)]);
        let mean = |v: &[[f64; 2]; K]| {
            let (sx, sy) = v.iter().fold((0.0, 0.0), |(a, b), p| (a + p[0], b + p[1]));
            [sx / K as f64, sy / K as f64]
        };
        let (pm, sm) = (mean(&proj), mean(points));
        let (mut re, mut im, mut yy) = (0.0, 0.0, 0.0);
        for (y, z) in proj.iter().zip(points) {
            let (y0, y1, z0, z1) = (y[0] - pm[0], y[1] - pm[1], z[0] - sm[0], z[1] - sm[1]);
            // conj(y)·z
            re += y0 * z0 + y1 * z1;
            im += y0 * z1 - y1 * z0;
            yy += y0 * y0 + y1 * y1;
        }
        if !(yy > 0.0) {
            return Err(FitError::DegenerateLandmarks(
                "the fitted projection has zero size".into(),
            ));
        }
        let scale = re.hypot(im) / yy;
        let (sp, cp) = im.atan2(re).sin_cos();
        let q1 = [0, 1, 2].map(|c| cp * q0[0][c] - sp * q0[1][c]);
        let q2 = [0, 1, 2].map(|c| sp * q0[0][c] + cp * q0[1][c]);
        let q: Mat3 = [q1, q2, q0[2]];
        let xm = x
            .iter()
            .fold([0.0; 3], |a, p| [a[0] + p[0], a[1] + p[1], a[2] + p[2]])
            .map(|c| c / K as f64);
        let translation = [sm[0] - scale * dot3(q1, xm), sm[1] - scale * dot3(q2, xm)];
        let rotation = head_from_camera(&q);
        let fitted: Vec<[f64; 2]> = x
            .iter()
            .map(|p| {
                [
                    scale * dot3(q1, *p) + translation[0],
                    scale * dot3(q2, *p) + translation[1],
                ]
            })
            .collect();
        let (yaw, pitch, roll) = yaw_pitch_roll(&rotation);
        debug_assert!({
            let r2 = camera_from_head(&rotation);
            (0..3).all(|i| (0..3).all(|j| (r2[i][j] - q[i][j]).abs() < 1e-12))
        });
        let iod = (points[36][0] - points[45][0]).hypot(points[36][1] - points[45][1]);
        if !(iod > 0.0) {
            return Err(FitError::DegenerateLandmarks(
                "the outer eye corners (36, 45) coincide: no inter-ocular distance".into(),
            ));
        }
        let nme = crate::metrics::normalised_mean_error(&fitted, points, iod);
        let kendall_error = crate::metrics::kendall_distance_2d(points, &fitted);
        Ok(Fit {
            version: FIT_FORMAT_VERSION,
            template: db.name().to_owned(),
            alpha: out.alpha,
            beta: out.beta,
            identity_names: db.identity_names().to_vec(),
            expression_names: db.expression_names().to_vec(),
            pose: Pose {
                yaw_deg: yaw.to_degrees(),
                pitch_deg: pitch.to_degrees(),
                roll_deg: roll.to_degrees(),
            },
            rotation,
            scale,
            translation,
            path: out.path,
            energy_history: out.history,
            kendall_error,
            nme,
            fitted_landmarks: fitted,
            timings_ms: Timings::default(),
        })
    }
}

/// Fits `template` to `landmarks` (prepares a [`Fitter`] for this one call; to
/// fit many faces, build the `Fitter` once).
///
/// # Errors
/// See [`Fitter::try_new`] and [`Fitter::fit`].
pub fn fit(
    template: &TemplateDb,
    landmarks: &dlm::Landmarks,
    options: &FitOptions,
) -> Result<Fit, FitError> {
    Fitter::try_new(template, options)?.fit(landmarks)
}
