//! [`Fitter`]: the orchestration of a PSKS fit over an owned template.
//!
//! ```text
//! points ─► Source ─► initial search (tensor | factored) ─► path search ─► camera
//!                                                            └─► refinement (optional) ─► camera
//! ```
//!
//! The stages live in their own modules (`prepared`, `tensor`, `factored`,
//! `path`, `camera`, `refine`); this one only sequences them and assembles the
//! [`model::Fit`].

use crate::camera::{PlacedCamera, Solved, solve};
use crate::details::PsksDetails;
use crate::energy::{K, Source, energy_of_score, moments, score};
use crate::options::{PsksOptions, SearchKind};
use crate::pose::{Vec3, camera_of_view, head_from_camera, head_matrix, view_of_head};
use crate::prepared::Prepared;
use crate::tensor::DlmTensor;
use model::{FIT_FORMAT_VERSION, FaceModel, Fit, FitError, Timings};
use nalgebra::Rotation3;
use std::sync::Arc;
use std::time::Instant;
use template::TemplateDb;

/// The method name a fitter records in its fits: `psks`, or `psks-refine`
/// when the refinement is enabled.
#[must_use]
pub fn method_name(options: &PsksOptions) -> &'static str {
    if options.refine.enabled {
        "psks-refine"
    } else {
        "psks"
    }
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
    pub rotation: Rotation3<f64>,
    /// Its energy (Eq. 15), radians.
    pub energy: f64,
}

/// A template database prepared for PSKS fits: the DLM tensor (for
/// [`SearchKind::Paper`]), the per-template moments `C`, nose axes and
/// origin-relative landmark sets, computed once in [`Fitter::try_new`] and
/// shared by every fit. Owns its template (`Arc`), so it is `Send + Sync +
/// 'static`: share one across threads or keep it in a long-lived object.
#[derive(Debug)]
pub struct Fitter {
    db: Arc<TemplateDb>,
    options: PsksOptions,
    prepared: Prepared,
    tensor: Option<DlmTensor>,
    views: Vec<Vec3>,
}

impl Fitter {
    /// Prepares `db` for fits with `options`.
    ///
    /// # Panics
    /// When [`Fitter::try_new`] fails.
    #[must_use]
    pub fn new(db: Arc<TemplateDb>, options: &PsksOptions) -> Self {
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
    pub fn try_new(db: Arc<TemplateDb>, options: &PsksOptions) -> Result<Self, FitError> {
        options.validate()?;
        let prepared = Prepared::try_new(&db, options.dlm)?;
        let tensor = (options.search == SearchKind::Paper)
            .then(|| DlmTensor::build(&db, &options.rotation_grid, options.dlm));
        let views =
            options
                .view_grid
                .yaw_deg
                .iter()
                .flat_map(|&y| {
                    options.view_grid.pitch_deg.iter().map(move |&p| {
                        view_of_head(&head_matrix(y.to_radians(), p.to_radians(), 0.0))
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
    pub fn options(&self) -> &PsksOptions {
        &self.options
    }

    /// The template database.
    #[must_use]
    pub fn template(&self) -> &Arc<TemplateDb> {
        &self.db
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
        let source = Source::try_new(points, self.options.dlm)?;
        let mut solved = self.solve_path(points, &source, &initial)?;
        let t2 = Instant::now();
        let mut refined = false;
        if self.options.refine.enabled {
            if let Some(better) =
                crate::refine::refine(&self.db, &source, points, &self.options.refine, &solved)?
            {
                solved = better;
                refined = true;
            }
        }
        let t3 = Instant::now();
        let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
        let timings = Timings {
            total: ms(t0, t3),
            stages: [
                ("initial_search", ms(t0, t1)),
                ("path_search", ms(t1, t2)),
                ("refine", ms(t2, t3)),
            ]
            .into_iter()
            .map(|(k, v)| (k.to_owned(), v))
            .collect(),
        };
        Ok(self.assemble(solved, refined, timings))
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
            rotation: Rotation3::from_matrix_unchecked(rotation),
            energy,
        })
    }

    /// The path search from an initial DLM, and the [`Fit`] it ends in (no
    /// refinement, `timings_ms` zero).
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
        let solved = self.solve_path(points, &source, initial)?;
        Ok(self.assemble(solved, false, Timings::default()))
    }

    /// The final refinement ([`crate::Refine`], with this fitter's
    /// `options().refine.ridge` and `rounds`, whether or not `enabled`) of a
    /// path-search fit of `points` by this fitter (its `details` must hold the
    /// path search's record, as [`Fitter::path_search`] or an unrefined
    /// [`Fitter::fit`] leave it): affine α, then affine β, then the view, roll,
    /// scale and translation, `rounds` times. Returns the round with the
    /// lowest NME if it is lower than `fit.nme` (with the refined energy
    /// appended to the energy history and `refined` set), otherwise `fit`
    /// unchanged.
    ///
    /// # Errors
    /// [`FitError::DegenerateLandmarks`] as [`Fitter::fit`];
    /// [`FitError::WeightCount`] when `fit` has weights of the wrong lengths;
    /// [`FitError::InvalidOptions`] when `fit.details` is not a PSKS record.
    pub fn refine(&self, points: &[[f64; 2]; K], fit: Fit) -> Result<Fit, FitError> {
        self.db
            .check_weights(&fit.identity_weights, &fit.expression_weights)?;
        let details = PsksDetails::of(&fit)
            .map_err(|e| FitError::InvalidOptions(format!("not a PSKS fit: {e}")))?;
        let source = Source::try_new(points, self.options.dlm)?;
        let start = Solved {
            outcome: crate::path::PathOutcome {
                alpha: fit.identity_weights.clone(),
                beta: fit.expression_weights.clone(),
                view: view_of_head(fit.camera.rotation.matrix()),
                path: details.path,
                history: details.energy_history,
            },
            placed: PlacedCamera {
                camera: fit.camera,
                pose: fit.pose,
                fitted: fit.fitted_landmarks.clone(),
            },
            kendall_error: fit.kendall_error,
            nme: fit.nme,
        };
        Ok(
            match crate::refine::refine(&self.db, &source, points, &self.options.refine, &start)? {
                Some(better) => Fit {
                    timings_ms: fit.timings_ms,
                    ..self.assemble(better, true, Timings::default())
                },
                None => fit,
            },
        )
    }

    /// The path search and its camera.
    fn solve_path(
        &self,
        points: &[[f64; 2]; K],
        source: &Source,
        initial: &InitialDlm,
    ) -> Result<Solved, FitError> {
        let (ni, ne) = (self.prepared.identities, self.prepared.expressions);
        if initial.identity >= ni || initial.expression >= ne {
            return Err(FitError::InvalidOptions(format!(
                "initial DLM ({}, {}) outside {ni} × {ne} templates",
                initial.identity, initial.expression
            )));
        }
        let out = crate::path::search(
            &self.prepared,
            source,
            &self.options,
            (initial.identity, initial.expression),
            view_of_head(initial.rotation.matrix()),
        );
        let x = FaceModel::landmarks(&*self.db, &out.alpha, &out.beta);
        solve(points, &x, out)
    }

    /// The [`Fit`] of a solved stage.
    fn assemble(&self, solved: Solved, refined: bool, timings_ms: Timings) -> Fit {
        let db = &*self.db;
        let details = PsksDetails {
            search: self.options.search,
            dlm: self.options.dlm,
            path: solved.outcome.path,
            energy_history: solved.outcome.history,
            refined,
        };
        Fit {
            version: FIT_FORMAT_VERSION,
            method: method_name(&self.options).to_owned(),
            template: db.name().to_owned(),
            identity_weights: solved.outcome.alpha,
            expression_weights: solved.outcome.beta,
            identity_names: db.identity_names().to_vec(),
            expression_names: db.expression_names().to_vec(),
            camera: solved.placed.camera,
            pose: solved.placed.pose,
            fitted_landmarks: solved.placed.fitted,
            kendall_error: solved.kendall_error,
            nme: solved.nme,
            timings_ms,
            // A derived Serialize of plain fields into a Value cannot fail.
            details: serde_json::to_value(details).unwrap_or_default(),
        }
    }
}

/// Fits `template` to `landmarks` (prepares a [`Fitter`] for this one call; to
/// fit many faces, build the `Fitter` once).
///
/// # Errors
/// See [`Fitter::try_new`] and [`Fitter::fit`].
pub fn fit(
    template: &Arc<TemplateDb>,
    landmarks: &dlm::Landmarks,
    options: &PsksOptions,
) -> Result<Fit, FitError> {
    Fitter::try_new(Arc::clone(template), options)?.fit(landmarks)
}
