//! kfm's fitting methods as values.
//!
//! A [`Method`] names a fitting method and carries its options; [`FitOptions`]
//! holds the method; a [`Fitter`] is the method built once for one face model
//! (it owns the `Arc<TemplateDb>` and the method's prepared data), and
//! [`Fitter::fit`] turns 68 landmarks into a method-neutral [`model::Fit`].
//!
//! ```no_run
//! # fn demo(db: template::TemplateDb, faces: &[dlm::Landmarks]) -> Result<(), model::FitError> {
//! use std::sync::Arc;
//! let options: fit::FitOptions = "psks-refine".parse::<fit::Method>().map(fit::FitOptions::from)
//!     .map_err(|e| model::FitError::InvalidOptions(e.to_string()))?;
//! let fitter = fit::Fitter::new(Arc::new(db), &options)?;
//! for face in faces {
//!     let fit = fitter.fit(face)?;
//!     println!("{} {:?} NME {:.4}", fit.method, fit.pose, fit.nme);
//! }
//! # Ok(()) }
//! ```
//!
//! # Adding a method
//! One new module in `src/method/` with a type implementing [`FitMethod`],
//! and one [`Method`] variant (with its arms in [`Method::name`],
//! [`Method::build`] and [`Method::from_str`](std::str::FromStr) and an entry
//! in [`Method::ALL`]). Nothing else changes: the CLI lists [`Method::ALL`],
//! and writers read the [`model::Fit`].
#![deny(missing_docs)]

pub mod method;
pub mod model_cache;
pub mod verdict;

pub use method::FitMethod;
pub use model::{Fit, FitError};
pub use verdict::FaceLikeness;

use std::fmt;
use std::str::FromStr;
use std::sync::Arc;
use template::TemplateDb;

/// A fitting method and its options.
// A method is built once per fitter and then only read: the size of its
// largest options is of no account, and boxing it would cost every user a
// `Box::new` in a pattern.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "method", content = "options", rename_all = "kebab-case")]
pub enum Method {
    /// PSKS as the paper has it (initial search, path search); the options'
    /// `refine.enabled` is ignored (off). Name `psks`.
    Psks(psks::PsksOptions),
    /// PSKS followed by the affine-weight refinement (`psks::Refine`; its
    /// `ridge` and `rounds` are read from the options, `enabled` is forced on).
    /// Name `psks-refine`.
    PsksRefine(psks::PsksOptions),
    /// The default: PSKS's initial search, then the template's statistical
    /// prior beyond the convex hull (a reduced identity basis × the template
    /// expressions, jaw outline, optional perspective;
    /// [`method::psks_prior`]). Name `psks-prior`.
    PsksPrior(method::psks_prior::PsksPriorOptions),
    /// The paper's first competitor: a linear 3D morphable model of the
    /// template (whole-mesh PCA of the neutral identities, mean expression
    /// blendshapes) fitted as eos / Bas et al. ([`method::threedmm`]). Name `3dmm`.
    #[serde(rename = "3dmm")]
    ThreeDmm(method::threedmm::ThreeDmmOptions),
    /// The paper's second competitor: the FaceWarehouse bilinear model (Tucker
    /// core of the template, alternating least squares with Tikhonov priors;
    /// [`method::bilinear_als`]). Name `bilinear`.
    Bilinear(method::bilinear_als::BilinearAlsOptions),
}

impl Default for Method {
    fn default() -> Self {
        Method::PsksPrior(method::psks_prior::PsksPriorOptions::default())
    }
}

/// The error of parsing a [`Method`] name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown fitting method {0:?}: expected one of {names}", names = Method::names())]
pub struct ParseMethodError(pub String);

impl Method {
    /// Every method: its name and a one-line description, in `--help` order.
    pub const ALL: &'static [(&'static str, &'static str)] = &[
        (
            "psks-prior",
            "the default: psks's initial search, then a reduced identity basis with the template's prior, jaw outline, optional perspective",
        ),
        (
            "psks",
            "the paper's path search in Kendall shape space (convex weights)",
        ),
        (
            "psks-refine",
            "psks, then affine identity and expression weights with a ridge prior (closer landmarks, ~2 ms more)",
        ),
        (
            "3dmm",
            "baseline: linear 3D morphable model (PCA identities + expression blendshapes), eos-style fit",
        ),
        (
            "bilinear",
            "baseline: FaceWarehouse bilinear model (Tucker core), alternating least squares",
        ),
    ];

    /// The method's name (`psks-prior`, `psks`, `psks-refine`), as in
    /// [`Method::ALL`] and `Fit::method`.
    #[must_use]
    pub fn name(&self) -> &'static str {
        match self {
            Method::Psks(_) => "psks",
            Method::PsksRefine(_) => "psks-refine",
            Method::PsksPrior(_) => "psks-prior",
            Method::ThreeDmm(_) => "3dmm",
            Method::Bilinear(_) => "bilinear",
        }
    }

    /// The PSKS options of a method that runs PSKS (`psks-prior` uses those
    /// of the initial search; the baselines `3dmm` and `bilinear` run none).
    #[must_use]
    pub fn psks_options(&self) -> Option<&psks::PsksOptions> {
        match self {
            Method::Psks(o) | Method::PsksRefine(o) => Some(o),
            Method::PsksPrior(o) => Some(&o.psks),
            Method::ThreeDmm(_) | Method::Bilinear(_) => None,
        }
    }

    /// [`Method::psks_options`], mutable (e.g. for `--search` and `--dlm`).
    pub fn psks_options_mut(&mut self) -> Option<&mut psks::PsksOptions> {
        match self {
            Method::Psks(o) | Method::PsksRefine(o) => Some(o),
            Method::PsksPrior(o) => Some(&mut o.psks),
            Method::ThreeDmm(_) | Method::Bilinear(_) => None,
        }
    }

    /// Where the input's jaw points lie, for the methods that fit the jaw
    /// outline (`psks-prior`, `3dmm`, `bilinear`; for `--jaw`).
    pub fn jaw_mut(&mut self) -> Option<&mut method::psks_prior::Jaw> {
        match self {
            Method::PsksPrior(o) => Some(&mut o.jaw),
            Method::ThreeDmm(o) => Some(&mut o.jaw),
            Method::Bilinear(o) => Some(&mut o.jaw),
            Method::Psks(_) | Method::PsksRefine(_) => None,
        }
    }

    /// The options of `psks-prior`, when this is it (for `--jaw`, `--focal-length`).
    pub fn psks_prior_options_mut(&mut self) -> Option<&mut method::psks_prior::PsksPriorOptions> {
        match self {
            Method::PsksPrior(o) => Some(o),
            _ => None,
        }
    }

    /// Builds the method for one face model (the expensive, once-per-model step).
    ///
    /// # Errors
    /// The method's own: [`FitError::InvalidOptions`],
    /// [`FitError::DegenerateTemplate`].
    pub fn build(&self, model: Arc<TemplateDb>) -> Result<Arc<dyn FitMethod>, FitError> {
        Ok(match self {
            Method::Psks(o) => Arc::new(method::psks::Psks::try_new(model, o, false)?),
            Method::PsksRefine(o) => Arc::new(method::psks::Psks::try_new(model, o, true)?),
            Method::PsksPrior(o) => Arc::new(method::psks_prior::PsksPrior::try_new(model, o)?),
            Method::ThreeDmm(o) => Arc::new(method::threedmm::ThreeDmm::try_new(model, o)?),
            Method::Bilinear(o) => Arc::new(method::bilinear_als::BilinearAls::try_new(model, o)?),
        })
    }

    fn names() -> String {
        Method::ALL
            .iter()
            .map(|(n, _)| format!("{n:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = ParseMethodError;

    /// A method with its default options, by name (any case).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "psks" => Ok(Method::Psks(psks::PsksOptions::default())),
            "psks-refine" => Ok(Method::PsksRefine(psks::PsksOptions::default())),
            "psks-prior" => Ok(Method::PsksPrior(
                method::psks_prior::PsksPriorOptions::default(),
            )),
            "3dmm" => Ok(Method::ThreeDmm(
                method::threedmm::ThreeDmmOptions::default(),
            )),
            "bilinear" => Ok(Method::Bilinear(
                method::bilinear_als::BilinearAlsOptions::default(),
            )),
            _ => Err(ParseMethodError(s.to_owned())),
        }
    }
}

/// Options of a fit: which method, with its options. The default is
/// [`Method::PsksPrior`] with its measured options.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FitOptions {
    /// The method.
    #[serde(flatten)]
    pub method: Method,
}

impl From<Method> for FitOptions {
    fn from(method: Method) -> Self {
        Self { method }
    }
}

/// A fitting method built for one face model: owns the model (`Arc`) and the
/// method's prepared data, `Send + Sync + 'static`, and cheap to clone (clones
/// share the prepared data). Fit from as many threads as you like.
#[derive(Debug, Clone)]
pub struct Fitter {
    model: Arc<TemplateDb>,
    options: FitOptions,
    method: Arc<dyn FitMethod>,
}

impl Fitter {
    /// Builds `options.method` for `model`.
    ///
    /// # Errors
    /// [`FitError::InvalidOptions`]; [`FitError::DegenerateTemplate`].
    pub fn new(model: Arc<TemplateDb>, options: &FitOptions) -> Result<Self, FitError> {
        let method = options.method.build(Arc::clone(&model))?;
        Ok(Self {
            model,
            options: options.clone(),
            method,
        })
    }

    /// Fits 68 landmarks (pixels).
    ///
    /// # Errors
    /// [`FitError::DegenerateLandmarks`] when the landmarks cannot be fitted;
    /// other variants as the method documents.
    pub fn fit(&self, landmarks: &dlm::Landmarks) -> Result<Fit, FitError> {
        self.method
            .fit(landmarks)
            .map(|fit| with_warnings(fit, landmarks))
    }

    /// [`Fitter::fit`] with the method's energy per iteration appended to
    /// `energy` ([`FitMethod::fit_traced`]).
    ///
    /// # Errors
    /// As [`Fitter::fit`].
    pub fn fit_traced(
        &self,
        landmarks: &dlm::Landmarks,
        energy: &mut Vec<f64>,
    ) -> Result<Fit, FitError> {
        self.method
            .fit_traced(landmarks, energy)
            .map(|fit| with_warnings(fit, landmarks))
    }

    /// The face model.
    #[must_use]
    pub fn template(&self) -> &Arc<TemplateDb> {
        &self.model
    }

    /// The options it was built with.
    #[must_use]
    pub fn options(&self) -> &FitOptions {
        &self.options
    }

    /// The built method.
    #[must_use]
    pub fn method(&self) -> &dyn FitMethod {
        &*self.method
    }

    /// The face model to regenerate this fitter's fits with: the method's own
    /// ([`FitMethod::face_model`], e.g. `psks-prior`'s reduced-basis blend,
    /// fast for dense identity weights) or the template. Its blends equal the
    /// template's (up to f32 rounding).
    #[must_use]
    pub fn face_model(&self) -> Arc<dyn model::FaceModel> {
        self.method
            .face_model()
            .unwrap_or_else(|| Arc::clone(&self.model) as Arc<dyn model::FaceModel>)
    }
}

/// The warning a fit of mirrored points carries ([`warnings`]).
pub const MIRRORED_WARNING: &str = "the points look mirrored (left and right swapped, as a selfie \
     camera shows them), so the face is fitted as seen from behind: flip x, or the image";

/// The warnings of a fit: strings in `details.warnings` (absent: none).
/// [`Fitter::fit`] adds [`MIRRORED_WARNING`] for landmarks that
/// [look mirrored](dlm::Landmarks::looks_mirrored): a mirrored image is
/// legitimate input, so it is fitted, but the face comes out turned away;
/// and one starting with [`verdict::NOT_A_FACE_WARNING`] for points whose
/// [verdict](verdict::FaceLikeness) is not a face.
#[must_use]
pub fn warnings(fit: &Fit) -> Vec<&str> {
    fit.details
        .get("warnings")
        .and_then(serde_json::Value::as_array)
        .map(|w| w.iter().filter_map(serde_json::Value::as_str).collect())
        .unwrap_or_default()
}

/// `fit` with its verdict in `details.face_likeness` and the warnings about
/// `landmarks` in `details.warnings` (a method without details gets an
/// object holding only them).
fn with_warnings(mut fit: Fit, landmarks: &dlm::Landmarks) -> Fit {
    let verdict = verdict::FaceLikeness::of(&fit, landmarks);
    verdict::record(&mut fit, &verdict);
    if landmarks.looks_mirrored() {
        if let Some(details) = fit.details.as_object_mut() {
            push_warning(details, MIRRORED_WARNING.into());
        }
    }
    fit
}

/// Appends `warning` to `details.warnings`.
fn push_warning(details: &mut serde_json::Map<String, serde_json::Value>, warning: String) {
    let list = details
        .entry("warnings")
        .or_insert_with(|| serde_json::Value::Array(Vec::new()));
    if let Some(list) = list.as_array_mut() {
        list.push(warning.into());
    }
}

/// Threads per CPU that a batch may ask for at most ([`max_threads`]).
///
/// Fitting is CPU-bound: past one thread per CPU, more threads only add
/// switching and memory (a batch's chunk of faces grows with its threads),
/// and 3 000 threads made 300 faces take 16 s instead of 0.6 s. Four per CPU
/// leaves room for the threads that wait on reading photos and writing meshes.
pub const THREADS_PER_CPU: usize = 4;

/// The most threads a batch of fits runs on: [`THREADS_PER_CPU`] × the CPUs
/// this process may use (`std::thread::available_parallelism`; 1 when unknown).
/// The CLI clamps `--jobs` to it with a warning; the Python package's
/// `threads=` should do the same.
#[must_use]
pub fn max_threads() -> usize {
    let cpus = std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get);
    THREADS_PER_CPU.saturating_mul(cpus)
}

/// Fits `model` to `landmarks` once (builds a [`Fitter`] for this one call; to
/// fit many faces, build the `Fitter` once).
///
/// # Errors
/// See [`Fitter::new`] and [`Fitter::fit`].
pub fn fit(
    model: &Arc<TemplateDb>,
    landmarks: &dlm::Landmarks,
    options: &FitOptions,
) -> Result<Fit, FitError> {
    Fitter::new(Arc::clone(model), options)?.fit(landmarks)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fitter can be shared by threads and stored in long-lived objects.
    const _: () = {
        const fn assert_send_sync_static<T: Send + Sync + 'static>() {}
        assert_send_sync_static::<Fitter>();
        assert_send_sync_static::<Arc<dyn FitMethod>>();
    };

    #[test]
    fn the_thread_cap_is_four_per_cpu() {
        let max = max_threads();
        assert!(max >= THREADS_PER_CPU);
        let cpus = std::thread::available_parallelism().map_or(1, usize::from);
        assert_eq!(max, THREADS_PER_CPU * cpus);
    }

    #[test]
    fn method_names_round_trip() {
        for (name, _) in Method::ALL {
            let m: Method = name.parse().expect("a listed name parses");
            assert_eq!(m.name(), *name);
            assert_eq!(m.to_string(), *name);
        }
        assert_eq!(
            "PSKS-Refine".parse::<Method>().map(|m| m.name()),
            Ok("psks-refine")
        );
        let e = "eos".parse::<Method>().unwrap_err().to_string();
        assert!(
            e.contains("eos") && e.contains("3dmm") && e.contains("bilinear"),
            "{e}"
        );
        assert_eq!(FitOptions::default().method.name(), "psks-prior");
    }
}
