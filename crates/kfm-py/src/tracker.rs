//! `kfm.Tracker`, `kfm.Take` and `kfm.Stream`: video landmarks → one
//! identity, smooth pose and expression curves, an animated glb
//! ([`kfm::Tracker`], [`kfm::Stream`]).

use crate::errors::write_error;
use crate::points::{FaceInput, read_face};
use crate::result::{rows, vector};
use kfm::io::OutputGuard;
use kfm::template::{LoadOptions, TemplateDb};
use kfm::track::{Frame, FrameStatus, Smoother, TrackError, TrackOptions, TrackedFrame};
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::sync::Arc;

fn track_error(e: TrackError) -> PyErr {
    match e {
        TrackError::NoFace | TrackError::InvalidOptions(_) | TrackError::Fit { .. } => {
            PyValueError::new_err(e.to_string())
        }
        other => PyRuntimeError::new_err(other.to_string()),
    }
}

fn status_name(s: FrameStatus) -> &'static str {
    match s {
        FrameStatus::Tracked => "tracked",
        FrameStatus::Missing => "missing",
        FrameStatus::Outlier => "outlier",
        FrameStatus::Failed => "failed",
    }
}

/// One face of a frame, or `None` (no face: bridged).
fn frame_landmarks(
    points: &Bound<'_, PyAny>,
    input: &FaceInput,
    k: Option<usize>,
) -> PyResult<Option<kfm::dlm::Landmarks>> {
    if points.is_none() {
        return Ok(None);
    }
    read_face(points, input, None)
        .map(Some)
        .map_err(|e| match k {
            Some(k) => PyValueError::new_err(format!("frame {k}: {}", e.value(points.py()))),
            None => e,
        })
}

/// Tracks takes: the default method's fitter (weak perspective) with the
/// identity held fixed over a take and smoothed pose and expression curves.
#[pyclass(name = "Tracker", module = "kfm", frozen)]
#[derive(Debug)]
pub(crate) struct PyTracker {
    inner: kfm::Tracker,
    options: LoadOptions,
    /// The template's files and kfm's cache, which no output may replace.
    protected: Arc<OutputGuard>,
}

#[pymethods]
impl PyTracker {
    #[new]
    #[pyo3(signature = (template = "default", *, smoother = "kalman", smoothing = 1.0, jaw = None, cache_dir = None, anny_wheel = None, template_landmarks = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        template: &str,
        smoother: &str,
        smoothing: f64,
        jaw: Option<&str>,
        cache_dir: Option<PathBuf>,
        anny_wheel: Option<PathBuf>,
        template_landmarks: Option<PathBuf>,
    ) -> PyResult<Self> {
        let smoother: Smoother = smoother
            .parse()
            .map_err(|e: String| PyValueError::new_err(e))?;
        let mut method = kfm::track::fit_method();
        if let (Some(jaw), Some(o)) = (jaw, method.psks_prior_options_mut()) {
            o.jaw = jaw
                .parse()
                .map_err(|e| PyValueError::new_err(format!("jaw {jaw:?}: {e}")))?;
        }
        let options = crate::load_options(cache_dir, anny_wheel, template_landmarks);
        let db: Arc<TemplateDb> = crate::load_template(py, template, &options)?;
        let fitter = py
            .detach(|| kfm::Fitter::new(db, &kfm::FitOptions::from(method)))
            .map_err(crate::errors::fit_error)?;
        let track_options = TrackOptions {
            smoother,
            smoothing,
            ..TrackOptions::default()
        };
        let inner = kfm::Tracker::new(fitter, &track_options).map_err(track_error)?;
        let protected = crate::protected(template, &options)?;
        Ok(Self {
            inner,
            options,
            protected,
        })
    }

    /// Tracks a whole take: `frames` is a sequence of faces (each as
    /// `Fitter.fit` takes it) or `None` for a frame without a face; `times`
    /// in seconds (default: `k / fps`). Returns a `Take`.
    #[pyo3(signature = (frames, times = None, *, fps = 30.0, image_size = None, coordinates = "auto"))]
    fn track(
        &self,
        py: Python<'_>,
        frames: &Bound<'_, PyAny>,
        times: Option<Vec<f64>>,
        fps: f64,
        image_size: Option<&Bound<'_, PyAny>>,
        coordinates: &str,
    ) -> PyResult<PyTake> {
        if !(fps > 0.0 && fps.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "fps must be positive, not {fps}"
            )));
        }
        let input = FaceInput::new(image_size, coordinates)?;
        let mut list = Vec::new();
        for (k, item) in frames.try_iter()?.enumerate() {
            let landmarks = frame_landmarks(&item?, &input, Some(k))?;
            list.push(Frame {
                time: k as f64 / fps,
                landmarks,
            });
        }
        if let Some(times) = times {
            if times.len() != list.len() {
                return Err(PyValueError::new_err(format!(
                    "{} times for {} frames",
                    times.len(),
                    list.len()
                )));
            }
            for (f, t) in list.iter_mut().zip(times) {
                f.time = t;
            }
        }
        // The glb's keyframes are f32 seconds after the first frame: times
        // it cannot hold apart are refused here, before the fitting.
        let times: Vec<f64> = list.iter().map(|f| f.time).collect();
        kfm::track::animation::keyframe_times(&times).map_err(track_error)?;
        let tracker = &self.inner;
        let take = py.detach(|| tracker.track(&list)).map_err(track_error)?;
        Ok(PyTake {
            take,
            tracker: self.inner.clone(),
            options: self.options.clone(),
            protected: Arc::clone(&self.protected),
        })
    }

    /// A `Stream`: frames pushed one at a time, tracked causally.
    fn stream(&self) -> PyStream {
        PyStream {
            inner: self.inner.stream(),
        }
    }

    /// Expression names, parallel to the expression weights.
    #[getter]
    fn expression_names(&self) -> Vec<String> {
        kfm::model::FaceModel::expression_names(&**self.inner.fitter().template()).to_vec()
    }

    fn __repr__(&self) -> String {
        format!(
            "kfm.Tracker(template={:?}, smoother={:?}, smoothing={})",
            kfm::model::FaceModel::name(&**self.inner.fitter().template()),
            self.inner.options().smoother,
            self.inner.options().smoothing
        )
    }
}

/// A tracked take: per-frame curves as numpy arrays, one identity, and the
/// animated glb.
#[pyclass(name = "Take", module = "kfm", frozen)]
#[derive(Debug)]
pub(crate) struct PyTake {
    take: kfm::Take,
    tracker: kfm::Tracker,
    options: LoadOptions,
    protected: Arc<OutputGuard>,
}

#[pymethods]
impl PyTake {
    /// Frame times, seconds (n).
    #[getter]
    fn times<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let t: Vec<f64> = self.take.frames.iter().map(|f| f.time).collect();
        vector(py, &t)
    }

    /// Per frame: "tracked", "missing", "outlier" or "failed".
    #[getter]
    fn status(&self) -> Vec<&'static str> {
        self.take
            .frames
            .iter()
            .map(|f| status_name(f.status))
            .collect()
    }

    /// Smoothed (yaw, pitch, roll) per frame, degrees (n × 3).
    #[getter]
    fn poses<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let p: Vec<[f64; 3]> = self
            .take
            .frames
            .iter()
            .map(|f| [f.pose.yaw_deg, f.pose.pitch_deg, f.pose.roll_deg])
            .collect();
        rows(py, &p)
    }

    /// Head rotation per frame (n × 3 × 3, model to camera).
    #[getter]
    fn rotations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let flat: Vec<f64> = self
            .take
            .frames
            .iter()
            .flat_map(|f| f.camera.rotation_rows().into_iter().flatten())
            .collect();
        PyArray1::from_vec(py, flat).reshape([self.take.frames.len(), 3, 3])
    }

    /// Smoothed expression weights per frame (n × expressions).
    #[getter]
    fn expression_weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let ne = self.take.expression_names.len();
        let flat: Vec<f64> = self
            .take
            .frames
            .iter()
            .flat_map(|f| f.expression_weights.iter().copied())
            .collect();
        PyArray1::from_vec(py, flat).reshape([self.take.frames.len(), ne])
    }

    /// ARKit's 52 coefficients per frame (n × 52, `kfm.ARKIT_NAMES` order)
    /// for the default template; `None` for others.
    #[getter]
    fn arkit<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let model = self.tracker.fitter().face_model();
        if !kfm::arkit::is_default_template(&*model) {
            return Ok(None);
        }
        let c: Option<Vec<[f64; 52]>> = self
            .take
            .frames
            .iter()
            .map(|f| kfm::arkit::arkit_coefficients(&f.expression_weights))
            .collect();
        c.map(|c| rows(py, &c)).transpose()
    }

    /// Landmark residual per frame / outer inter-ocular distance (NaN
    /// without landmarks).
    #[getter]
    fn nme<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let v: Vec<f64> = self
            .take
            .frames
            .iter()
            .map(|f| f.nme.unwrap_or(f64::NAN))
            .collect();
        vector(py, &v)
    }

    /// The take's identity weights (one per template identity).
    #[getter]
    fn identity_weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, &self.take.identity_weights)
    }

    /// The frame the identity was fitted around (lowest residual, frontal
    /// preferred), and all frames it was fitted on.
    #[getter]
    fn best_frame(&self) -> usize {
        self.take.best_frame
    }

    #[getter]
    fn identity_frames(&self) -> Vec<usize> {
        self.take.identity_frames.clone()
    }

    /// Writes the take as an animated glb (atomically): the identity with
    /// the template's expressions (`morph_targets="expressions"`) or ARKit's
    /// 52 blendshapes (`"arkit"`, default template) as morph targets, and
    /// keyframes of the morph weights, head rotation and translation.
    #[pyo3(signature = (path, *, morph_targets = "expressions", sync = true))]
    fn write_glb(
        &self,
        py: Python<'_>,
        path: PathBuf,
        morph_targets: &str,
        sync: bool,
    ) -> PyResult<()> {
        let arkit = match morph_targets {
            "expressions" => false,
            "arkit" => true,
            other => {
                return Err(PyValueError::new_err(format!(
                    "morph_targets must be \"expressions\" or \"arkit\", not {other:?}"
                )));
            }
        };
        (*self.protected)
            .clone()
            .with_hint("write the take elsewhere")
            .output(&path)
            .map_err(crate::errors::guard_error)?;
        let model = self.tracker.fitter().face_model();
        py.detach(|| {
            let (mesh, animation) = if arkit {
                let units = kfm::arkit::ArkitUnits::load(&self.options, &kfm::template::NoProgress)
                    .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
                units.animate(&self.take, &*model, true)
            } else {
                kfm::track::animation::to_gltf(&self.take, &*model, true)
            }
            .map_err(write_error)?;
            let durability = if sync {
                kfm::regen::Durability::Sync
            } else {
                kfm::regen::Durability::NoSync
            };
            kfm::regen::write_animated_glb(&path, &mesh, &animation, durability)
                .map_err(write_error)
        })
    }

    fn __len__(&self) -> usize {
        self.take.frames.len()
    }

    fn __repr__(&self) -> String {
        let [tracked, missing, outlier, failed] = self.take.counts();
        format!(
            "kfm.Take({} frames: {tracked} tracked, {missing} missing, {outlier} outliers, {failed} failed)",
            self.take.frames.len()
        )
    }
}

/// A take tracked frame by frame (causal): `push` returns the frames that
/// are ready (none during the warm-up, then one per push), `finish` the rest.
#[pyclass(name = "Stream", module = "kfm")]
#[derive(Debug)]
pub(crate) struct PyStream {
    inner: kfm::Stream,
}

fn frame_dict<'py>(py: Python<'py>, f: &TrackedFrame) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("index", f.index)?;
    d.set_item("time", f.time)?;
    d.set_item("status", status_name(f.status))?;
    d.set_item("pose", (f.pose.yaw_deg, f.pose.pitch_deg, f.pose.roll_deg))?;
    d.set_item("rotation", rows(py, &f.camera.rotation_rows())?)?;
    d.set_item("expression_weights", vector(py, &f.expression_weights))?;
    d.set_item("nme", f.nme)?;
    Ok(d)
}

#[pymethods]
impl PyStream {
    /// Adds the next frame (`points` as `Fitter.fit` takes them, or `None`
    /// for no face) at `time` seconds (after the previous frame's); returns
    /// the frames that are ready, as dicts (index, time, status, pose,
    /// rotation, expression_weights, nme).
    #[pyo3(signature = (points, time, *, image_size = None, coordinates = "auto"))]
    fn push<'py>(
        &mut self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        time: f64,
        image_size: Option<&Bound<'_, PyAny>>,
        coordinates: &str,
    ) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let input = FaceInput::new(image_size, coordinates)?;
        let landmarks = frame_landmarks(points, &input, None)?;
        let stream = &mut self.inner;
        let ready = py
            .detach(|| stream.push(Frame { time, landmarks }))
            .map_err(track_error)?;
        ready.iter().map(|f| frame_dict(py, f)).collect()
    }

    /// Ends the stream: the frames still held by the warm-up.
    fn finish<'py>(&mut self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let stream = &mut self.inner;
        let ready = py.detach(|| stream.finish()).map_err(track_error)?;
        ready.iter().map(|f| frame_dict(py, f)).collect()
    }

    /// The take's identity weights once the warm-up is over, else `None`.
    #[getter]
    fn identity_weights<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner.identity_weights().map(|w| vector(py, w))
    }
}
