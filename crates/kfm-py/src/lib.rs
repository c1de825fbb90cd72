//! `kfm` from Python: the native module `kfm._kfm` behind the `kfm` package.
//!
//! `PyFitter` (`kfm.Fitter`) owns a [`kfm::Fitter`] (the template and the
//! method's prepared data, built once); `fit` turns one face given as a numpy
//! array — 68 points, or a MediaPipe mesh of 468/478 — into a `PyFitResult`
//! (`kfm.FitResult`), and `fit_many` fits many faces on rayon's threads with
//! the GIL released. Points are read by [`kfm::dlm::face_from_points`], so an
//! array is read exactly as a landmark file holding the same points
//! (normalised coordinates scaled with the image size, never taken as
//! pixels). Bad input raises `ValueError` with the Rust message.
#![deny(missing_docs)]

mod errors;
mod points;
mod result;
mod tracker;

use errors::{fit_error, input_error, template_error};
use kfm::io::OutputGuard;
use kfm::template::{LoadOptions, NoProgress, TemplateDb, TemplateSpec};
use points::{FaceInput, image_size_arg, read_face};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use rayon::prelude::*;
use result::PyFitResult;
use std::path::PathBuf;
use std::sync::Arc;

/// What `fit_many` does with a face that cannot be fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum OnError {
    /// Raise `ValueError` naming the face (the first failing face in input order).
    Raise,
    /// Put `None` in its place.
    Skip,
}

/// Template load options: the environment's, with the keyword arguments
/// that `Fitter` and `Tracker` share.
pub(crate) fn load_options(
    cache_dir: Option<PathBuf>,
    anny_wheel: Option<PathBuf>,
    template_landmarks: Option<PathBuf>,
) -> LoadOptions {
    let mut options = LoadOptions::from_env();
    if let Some(dir) = cache_dir {
        options = options.with_cache_dir(dir);
    }
    options.anny_wheel = anny_wheel.or_else(|| {
        std::env::var_os("KFM_ANNY_WHEEL")
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    });
    options.landmarks = template_landmarks;
    options
}

/// Loads (or builds, on first use) a template without the GIL.
pub(crate) fn load_template(
    py: Python<'_>,
    template: &str,
    options: &LoadOptions,
) -> PyResult<Arc<TemplateDb>> {
    let spec = TemplateSpec::parse(template).map_err(|e| template_error(template, e))?;
    py.detach(|| kfm::template::load(&spec, options, &NoProgress))
        .map(Arc::new)
        .map_err(|e| template_error(template, e))
}

/// A guard (no hint yet) holding what no output of a user of this template
/// may replace: the template's files and kfm's cache ([`kfm::template::protect`]).
pub(crate) fn protected(template: &str, options: &LoadOptions) -> PyResult<Arc<OutputGuard>> {
    let spec = TemplateSpec::parse(template).map_err(|e| template_error(template, e))?;
    let mut guard = OutputGuard::new("");
    kfm::template::protect(&spec, options, &mut guard).map_err(|e| template_error(template, e))?;
    Ok(Arc::new(guard))
}

/// A fitting method built once for one template; fit any number of faces
/// from any number of threads.
#[pyclass(name = "Fitter", module = "kfm", frozen)]
#[derive(Debug)]
struct PyFitter {
    inner: kfm::Fitter,
    spec: String,
    /// The template's files and kfm's cache, which no output may replace.
    protected: Arc<OutputGuard>,
}

#[pymethods]
impl PyFitter {
    #[new]
    #[pyo3(signature = (template = "default", method = None, *, cache_dir = None, anny_wheel = None, template_landmarks = None))]
    fn new(
        py: Python<'_>,
        template: &str,
        method: Option<&str>,
        cache_dir: Option<PathBuf>,
        anny_wheel: Option<PathBuf>,
        template_landmarks: Option<PathBuf>,
    ) -> PyResult<Self> {
        let method = match method {
            None => kfm::Method::default(),
            Some(name) => name
                .parse::<kfm::Method>()
                .map_err(|e| PyValueError::new_err(e.to_string()))?,
        };
        let options = load_options(cache_dir, anny_wheel, template_landmarks);
        let db = load_template(py, template, &options)?;
        let protected = protected(template, &options)?;
        let options_fit = kfm::FitOptions::from(method);
        let inner = py
            .detach(|| kfm::Fitter::new(db, &options_fit))
            .map_err(fit_error)?;
        Ok(Self {
            inner,
            spec: template.to_owned(),
            protected,
        })
    }

    /// The method's name (as in `kfm.methods()`).
    #[getter]
    fn method(&self) -> &'static str {
        self.inner.options().method.name()
    }

    /// The template's name (recorded in every fit).
    #[getter]
    fn template(&self) -> String {
        kfm::model::FaceModel::name(&**self.inner.template()).to_owned()
    }

    /// Identity names, parallel to `FitResult.identity_weights`.
    #[getter]
    fn identity_names(&self) -> Vec<String> {
        kfm::model::FaceModel::identity_names(&**self.inner.template()).to_vec()
    }

    /// Expression names, parallel to `FitResult.expression_weights`.
    #[getter]
    fn expression_names(&self) -> Vec<String> {
        kfm::model::FaceModel::expression_names(&**self.inner.template()).to_vec()
    }

    /// Fits one face.
    #[pyo3(signature = (points, image_size = None, *, coordinates = "auto"))]
    fn fit(
        &self,
        py: Python<'_>,
        points: &Bound<'_, PyAny>,
        image_size: Option<&Bound<'_, PyAny>>,
        coordinates: &str,
    ) -> PyResult<PyFitResult> {
        let input = FaceInput::new(image_size, coordinates)?;
        let landmarks = read_face(points, &input, None)?;
        let fitter = &self.inner;
        let fit = py.detach(|| fitter.fit(&landmarks)).map_err(fit_error)?;
        Ok(PyFitResult::new(fitter, &self.protected, fit, landmarks))
    }

    /// Fits every face of a landmark file (any format `kfm fit` reads), in
    /// file order, on this thread.
    #[pyo3(signature = (path, image_size = None, *, coordinates = "auto"))]
    fn fit_file(
        &self,
        py: Python<'_>,
        path: PathBuf,
        image_size: Option<&Bound<'_, PyAny>>,
        coordinates: &str,
    ) -> PyResult<Vec<PyFitResult>> {
        let input = FaceInput::new(image_size, coordinates)?;
        let fitter = &self.inner;
        py.detach(|| {
            let faces = kfm::dlm::read_faces(&path, input.options()).map_err(input_error)?;
            let several = faces.len() > 1;
            let (format, normalised) = (faces.format, faces.normalised);
            faces
                .faces
                .into_iter()
                .map(|face| {
                    let fit = fitter.fit(&face.landmarks).map_err(|e| {
                        let e = fit_error(e);
                        if several {
                            PyValueError::new_err(format!(
                                "{}: face {}: {e}",
                                path.display(),
                                face.info.index
                            ))
                        } else {
                            PyValueError::new_err(format!("{}: {e}", path.display()))
                        }
                    })?;
                    let source = result::Source {
                        path: path.clone(),
                        info: face.info,
                        several,
                        format,
                        normalised,
                    };
                    Ok(
                        PyFitResult::new(fitter, &self.protected, fit, face.landmarks)
                            .with_source(source),
                    )
                })
                .collect()
        })
    }

    /// Fits many faces in parallel, the GIL released.
    #[pyo3(signature = (faces, image_size = None, *, coordinates = "auto", errors = "raise", threads = None))]
    fn fit_many(
        &self,
        py: Python<'_>,
        faces: &Bound<'_, PyAny>,
        image_size: Option<&Bound<'_, PyAny>>,
        coordinates: &str,
        errors: &str,
        threads: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Vec<Option<PyFitResult>>> {
        let on_error = match errors {
            "raise" => OnError::Raise,
            "skip" => OnError::Skip,
            other => {
                return Err(PyValueError::new_err(format!(
                    "errors must be \"raise\" or \"skip\", not {other:?}"
                )));
            }
        };
        let threads = match threads_arg(threads)? {
            Some(n) if n > kfm::fit::max_threads() => {
                let max = kfm::fit::max_threads();
                // As `kfm fit --jobs`: clamped, with a warning (a script
                // written for a bigger machine still runs).
                PyErr::warn(
                    py,
                    &py.get_type::<pyo3::exceptions::PyRuntimeWarning>(),
                    &std::ffi::CString::new(format!(
                        "threads={n}: running on at most {max} threads ({} per CPU; more only slow the work down)",
                        kfm::fit::THREADS_PER_CPU
                    ))
                    .unwrap_or_default(),
                    1,
                )?;
                Some(max)
            }
            other => other,
        };
        let items: Vec<Bound<'_, PyAny>> = faces
            .try_iter()
            .map_err(|_| PyTypeError::new_err("faces must be an iterable of point arrays"))?
            .collect::<PyResult<_>>()?;
        let sizes = image_sizes(image_size, items.len())?;
        // Read every face with the GIL held (cheap), then fit without it.
        let mut landmarks = Vec::with_capacity(items.len());
        for (index, (item, size)) in items.iter().zip(sizes).enumerate() {
            let input = FaceInput::from_size(size, coordinates)?;
            match read_face(item, &input, Some(index)) {
                Ok(l) => landmarks.push(Ok(l)),
                Err(e) if on_error == OnError::Skip && e.is_instance_of::<PyValueError>(py) => {
                    landmarks.push(Err(()));
                }
                Err(e) => return Err(e),
            }
        }
        let fitter = &self.inner;
        let pool = match threads {
            None => None,
            Some(n) => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .map_err(|e| PyValueError::new_err(format!("threads: {e}")))?,
            ),
        };
        let workers = pool.as_ref().map_or_else(
            rayon::current_num_threads,
            rayon::ThreadPool::current_num_threads,
        );
        // In chunks, with Python's signal handlers run between them, so that
        // Ctrl-C stops a long batch within a fraction of a second.
        let chunk = (8 * workers).max(64);
        let mut fits = Vec::with_capacity(landmarks.len());
        for part in landmarks.chunks(chunk) {
            let run = || {
                part.par_iter()
                    .map(|l| l.as_ref().ok().map(|l| fitter.fit(l)))
                    .collect::<Vec<_>>()
            };
            fits.extend(py.detach(|| match &pool {
                None => run(),
                Some(pool) => pool.install(run),
            }));
            py.check_signals()?;
        }
        let mut out = Vec::with_capacity(fits.len());
        for (index, (fit, landmarks)) in fits.into_iter().zip(landmarks).enumerate() {
            out.push(match (fit, landmarks) {
                (Some(Ok(fit)), Ok(landmarks)) => {
                    Some(PyFitResult::new(fitter, &self.protected, fit, landmarks))
                }
                (Some(Err(e)), _) if on_error == OnError::Raise => {
                    return Err(PyValueError::new_err(format!("face {index}: {e}")));
                }
                _ => None,
            });
        }
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!(
            "kfm.Fitter(template={:?}, method={:?})",
            self.spec,
            self.method()
        )
    }
}

/// The `threads` argument: `None`, or a whole number ≥ 1. Anything else is
/// a `ValueError` (not the `OverflowError` a negative or huge number gives).
fn threads_arg(threads: Option<&Bound<'_, PyAny>>) -> PyResult<Option<usize>> {
    let Some(threads) = threads.filter(|t| !t.is_none()) else {
        return Ok(None);
    };
    let bad = || {
        PyValueError::new_err(format!(
            "threads must be a whole number of at least 1, not {}",
            threads
                .repr()
                .map_or_else(|_| "that".to_owned(), |r| r.to_string())
        ))
    };
    match threads.extract::<i64>() {
        Ok(n) if n >= 1 => Ok(Some(usize::try_from(n).unwrap_or(usize::MAX))),
        _ => Err(bad()),
    }
}

/// `image_size` of `fit_many`: none, one `(width, height)` for every face,
/// or a sequence of them (or `None`) parallel to the faces.
fn image_sizes(
    image_size: Option<&Bound<'_, PyAny>>,
    faces: usize,
) -> PyResult<Vec<Option<(u32, u32)>>> {
    let Some(size) = image_size.filter(|s| !s.is_none()) else {
        return Ok(vec![None; faces]);
    };
    if let Ok(one) = image_size_arg(Some(size)) {
        return Ok(vec![one; faces]);
    }
    let each: Vec<Option<(u32, u32)>> = size
        .try_iter()
        .and_then(|items| {
            items
                .map(|item| image_size_arg(Some(&item?)))
                .collect::<PyResult<_>>()
        })
        .map_err(|_| {
            PyValueError::new_err(
                "image_size must be (width, height) of positive integers, or a sequence of them (or None) with one per face",
            )
        })?;
    if each.len() != faces {
        return Err(PyValueError::new_err(format!(
            "image_size gives {} sizes for {faces} faces",
            each.len()
        )));
    }
    Ok(each)
}

/// Every fitting method: `(name, description)`, the default first.
#[pyfunction]
fn methods() -> Vec<(&'static str, &'static str)> {
    let default = kfm::Method::default();
    let mut all: Vec<_> = kfm::Method::ALL.to_vec();
    all.sort_by_key(|(name, _)| *name != default.name());
    all
}

/// The name of the default method (`kfm::Method::default()`).
#[pyfunction]
fn default_method() -> &'static str {
    kfm::Method::default().name()
}

/// The native part of the `kfm` package.
#[pymodule]
fn _kfm(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyFitter>()?;
    m.add_class::<PyFitResult>()?;
    m.add_class::<tracker::PyTracker>()?;
    m.add_class::<tracker::PyTake>()?;
    m.add_class::<tracker::PyStream>()?;
    m.add_function(wrap_pyfunction!(methods, m)?)?;
    m.add_function(wrap_pyfunction!(default_method, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("LANDMARK_COUNT", kfm::dlm::LANDMARK_COUNT)?;
    m.add("MEDIAPIPE_TO_IBUG", kfm::dlm::mediapipe::TO_IBUG.to_vec())?;
    Ok(())
}
