//! ARKit's 52 blendshapes for fits of the default template.
//!
//! The default template's 20 expressions are weighted sums of the 52 ARKit
//! face units of the anny model ([`template::anny::expression::EXPRESSIONS`]):
//! its mesh (identity i, expression e) is `X_i + D_e − c_i` with
//! `D_e = Σ_u w_eu · U_u`. A fit's mesh is then
//!
//! ```text
//! M(α, β) = Σ_i Σ_e α_i β_e V_{i,e} = (Σ_e β_e) · N(α) + (Σ_i α_i) · Σ_u c_u · U_u,
//! c_u = Σ_e β_e · w_eu,       N(α) = Σ_i α_i (X_i − c_i)   (the fitted identity, neutral)
//! ```
//!
//! so the ARKit coefficients `c` ([`arkit_coefficients`]) reproduce the
//! fitted expression exactly, and a mesh with the rest positions `M − Σ_u c_u Δ_u`
//! (the neutral face: a fit's weights sum to 1) and the targets
//! `Δ_u = R_head · (Σ_i α_i) · U_u` at weights `c` shows the fitted face
//! ([`ArkitUnits::morph_targets`]). The unit deltas are the same for every
//! identity, read from the anny wheel ([`ArkitUnits::load`]).
//!
//! A tracked take gets the same set ([`ArkitUnits::animate`]): the units
//! as morph targets of the take's neutral face, keyed per frame at the
//! frame's coefficients.
//!
//! Other templates (FaceWarehouse, OBJ folders, synthetic) have expressions
//! that are meshes of their own, with no decomposition into units: for them
//! [`fit_arkit`] is `None` and the report has no `arkit` field.

use crate::model::{FaceModel, Fit};
use crate::regen::{Animation, FaceMesh, MorphTargets, RegenError};
use nalgebra::{Matrix3, Vector3};
use template::anny::{self, AnnyError, AnnyOptions, Sources, expression};
use template::{LoadOptions, Progress};

pub use template::anny::expression::{FACE_UNITS as ARKIT_NAMES, arkit_coefficients};

/// Whether `model` is the default template, whose expressions are made of
/// the ARKit units: its name is [`anny::NAME`] and its expressions are
/// [`expression::EXPRESSIONS`], in order.
#[must_use]
pub fn is_default_template(model: &dyn FaceModel) -> bool {
    model.name() == anny::NAME
        && model.expression_names().len() == expression::EXPRESSIONS.len()
        && model
            .expression_names()
            .iter()
            .zip(&expression::EXPRESSIONS)
            .all(|(a, b)| a == b.name)
}

/// The 52 ARKit coefficients of a fit (`c_u = Σ_e β_e · w_eu`, in
/// [`ARKIT_NAMES`] order), when `model` is the default template; `None` for
/// other templates (see the module docs).
#[must_use]
pub fn fit_arkit(model: &dyn FaceModel, fit: &Fit) -> Option<[f64; 52]> {
    if !is_default_template(model) {
        return None;
    }
    arkit_coefficients(&fit.expression_weights)
}

/// The 52 ARKit unit deltas of the default template, head frame, metres.
#[derive(Debug, Clone)]
pub struct ArkitUnits {
    vertex_count: usize,
    units: Vec<Vec<(u32, [f64; 3])>>,
}

impl ArkitUnits {
    /// The units of loaded anny sources.
    #[must_use]
    pub fn from_sources(sources: &Sources) -> Self {
        Self {
            vertex_count: sources.vertex_count(),
            units: sources.face_units().to_vec(),
        }
    }

    /// Reads the units from the anny wheel (the one the default template is
    /// built from: `options.anny_wheel` or the cached copy), about a second.
    ///
    /// # Errors
    /// [`AnnyError`] when the wheel cannot be had or read.
    pub fn load(options: &LoadOptions, progress: &dyn Progress) -> Result<Self, AnnyError> {
        let sources = Sources::load(
            &AnnyOptions {
                cache_dir: options.cache_dir.clone(),
                wheel: options.anny_wheel.clone(),
            },
            progress,
        )?;
        Ok(Self::from_sources(&sources))
    }

    /// Number of head vertices the units move.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.vertex_count
    }

    /// The 52 units as morph targets of the regenerated `mesh` of `fit`,
    /// named as ARKit names them, weighted by the fit's coefficients, with
    /// the rest positions `M − Σ_u c_u Δ_u` (module docs).
    ///
    /// # Errors
    /// [`RegenError::InvalidFit`] when `model` is not the default template or
    /// has another vertex count than the units.
    pub fn morph_targets(
        &self,
        model: &dyn FaceModel,
        fit: &Fit,
        mesh: &FaceMesh,
    ) -> Result<MorphTargets, RegenError> {
        let coefficients = fit_arkit(model, fit).ok_or_else(|| {
            RegenError::InvalidFit(format!(
                "ARKit morph targets need the default template, whose expressions are made of \
                 the 52 ARKit units; `{}` is another template",
                model.name()
            ))
        })?;
        let n = mesh.positions().len();
        if n != self.vertex_count || model.vertex_count() != n {
            return Err(RegenError::InvalidFit(format!(
                "the ARKit units move {} vertices, the mesh has {n}",
                self.vertex_count
            )));
        }
        let r: Matrix3<f64> = *fit.camera.rotation.matrix();
        let gain: f64 = fit.identity_weights.iter().sum();
        let mut rest: Vec<[f64; 3]> = mesh.positions().iter().map(|p| p.map(f64::from)).collect();
        let mut deltas = Vec::with_capacity(self.units.len());
        for (unit, &c) in self.units.iter().zip(&coefficients) {
            let mut d = vec![[0.0f32; 3]; n];
            for &(v, u) in unit {
                let Some(slot) = d.get_mut(v as usize) else {
                    return Err(RegenError::InvalidFit(format!(
                        "an ARKit unit moves vertex {v} of a {n}-vertex mesh"
                    )));
                };
                let posed = r * (Vector3::from(u) * gain);
                let rest_v = &mut rest[v as usize];
                for k in 0..3 {
                    rest_v[k] -= c * posed[k];
                }
                for k in 0..3 {
                    #[allow(clippy::cast_possible_truncation)]
                    let x = posed[k] as f32;
                    slot[k] += x;
                }
            }
            deltas.push(d);
        }
        #[allow(clippy::cast_possible_truncation)]
        let rest32 = rest.iter().map(|p| p.map(|x| x as f32)).collect();
        #[allow(clippy::cast_possible_truncation)]
        let weights = coefficients.iter().map(|&c| c as f32).collect();
        MorphTargets::try_new(
            ARKIT_NAMES.iter().map(|s| (*s).to_owned()).collect(),
            weights,
            deltas,
            Some(rest32),
            n,
        )
    }

    /// The animated glb of a tracked take with the 52 ARKit units as its
    /// morph targets instead of the template expressions: the base mesh and
    /// node keyframes of [`track::animation::to_gltf`], the units on the
    /// take's neutral face, and per frame the frame's ARKit coefficients as
    /// the morph weights (at which the mesh is the tracked face exactly; see
    /// the module docs).
    ///
    /// # Errors
    /// As [`ArkitUnits::morph_targets`]: [`RegenError::InvalidFit`] when
    /// `model` is not the default template.
    pub fn animate(
        &self,
        take: &track::Take,
        model: &dyn FaceModel,
        translation: bool,
    ) -> Result<(FaceMesh, Animation), RegenError> {
        let (mesh, mut animation) = track::animation::to_gltf(take, model, translation)?;
        let base = track::animation::base_fit(take, model);
        let targets = self.morph_targets(model, &base, &mesh)?;
        let mesh = mesh.with_morph_targets(targets)?;
        animation.weights = take
            .frames
            .iter()
            .map(|f| {
                arkit_coefficients(&f.expression_weights)
                    .map(|c| c.iter().map(|&x| x as f32).collect())
                    .ok_or_else(|| {
                        RegenError::InvalidFit(format!(
                            "frame {}: {} expression weights, the default template has {}",
                            f.index,
                            f.expression_weights.len(),
                            expression::EXPRESSIONS.len()
                        ))
                    })
            })
            .collect::<Result<_, _>>()?;
        Ok((mesh, animation))
    }
}
