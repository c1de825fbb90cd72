//! `kfm.FitResult`: one fit, its numbers as numpy arrays, its mesh and writers.

use crate::errors::{guard_error, output_error, photo_error, write_error};
use kfm::dlm::Landmarks;
use kfm::io::OutputGuard;
use kfm::model::Fit;
use kfm::regen::{Durability, FaceMesh, MeshFormat, Photo};
use kfm::template::TemplateDb;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyModule};
use serde::Serialize;
use std::path::PathBuf;
use std::sync::{Arc, OnceLock};

/// The 52 ARKit blendshape coefficients of the fitted expression, by ARKit
/// name in ARKit's order, for the default template (whose expressions are
/// made of ARKit's face units, [`kfm::arkit`]); `None` for other templates.
fn arkit_coefficients(template: &TemplateDb, fit: &Fit) -> Option<Vec<(&'static str, f64)>> {
    let c = kfm::arkit::fit_arkit(template, fit)?;
    Some(kfm::arkit::ARKIT_NAMES.iter().copied().zip(c).collect())
}

/// What `to_dict`/`to_json` serialise: the fields of `kfm fit`'s report
/// that do not name files (the camera's 4×4 is `camera.matrix`).
#[derive(Serialize)]
struct Report<'a> {
    #[serde(flatten)]
    fit: &'a Fit,
    image_from_model: kfm::regen::ImageFromModel,
    landmark_vertices: &'a [u32],
    #[serde(skip_serializing_if = "Option::is_none")]
    arkit: Option<serde_json::Map<String, serde_json::Value>>,
}

/// The landmark file a face was read from, and where in it.
#[derive(Debug, Clone)]
pub(crate) struct Source {
    /// The file.
    pub(crate) path: PathBuf,
    /// The face's place and metadata in it.
    pub(crate) info: kfm::dlm::FaceInfo,
    /// Whether the file holds several faces.
    pub(crate) several: bool,
    /// The format the file was read as.
    pub(crate) format: kfm::dlm::Format,
    /// Whether its coordinates were normalised and scaled to pixels.
    pub(crate) normalised: bool,
}

impl Source {
    /// The report's `source`, as `kfm fit` writes it for this face.
    fn face_source(&self) -> kfm::FaceSource<'_> {
        kfm::FaceSource {
            format: self.format,
            normalised: self.normalised,
            document: None,
            face: &self.info,
        }
    }
}

/// A photo of the face, read once: the texture of the glb and the
/// background of the preview.
#[derive(Debug, Clone)]
struct PhotoSource {
    /// The file, which no output may replace.
    path: PathBuf,
    photo: Arc<Photo>,
}

/// Reads the photo at `path` as `kfm fit --image` does.
fn open_photo(py: Python<'_>, path: PathBuf) -> PyResult<PhotoSource> {
    let photo = py
        .detach(|| Photo::open(&path))
        .map_err(|e| photo_error(&path, e))?;
    Ok(PhotoSource {
        path,
        photo: Arc::new(photo),
    })
}

/// One fitted face.
#[pyclass(name = "FitResult", module = "kfm", frozen)]
#[derive(Clone)]
pub(crate) struct PyFitResult {
    template: Arc<TemplateDb>,
    /// What regenerates the mesh: the fitter's own face model (`psks-prior`'s
    /// reduced-basis blend) or the template ([`kfm::Fitter::face_model`]).
    face_model: Arc<dyn kfm::model::FaceModel>,
    fit: Fit,
    mesh: OnceLock<FaceMesh>,
    source: Option<Source>,
    /// The landmarks fitted (with the image size they were given on): the
    /// preview draws them, and a photo must be of that size.
    landmarks: Landmarks,
    /// The photo `write_glb` textures from unless told another.
    photo: Option<PhotoSource>,
    /// The fitter's template files and kfm's cache, which no output may replace.
    protected: Arc<OutputGuard>,
}

impl std::fmt::Debug for PyFitResult {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PyFitResult")
            .field("fit", &self.fit)
            .field("source", &self.source)
            .finish_non_exhaustive()
    }
}

impl PyFitResult {
    /// A fit of `landmarks` by `fitter`, whose outputs may not replace what
    /// `protected` holds.
    pub(crate) fn new(
        fitter: &kfm::Fitter,
        protected: &Arc<OutputGuard>,
        fit: Fit,
        landmarks: Landmarks,
    ) -> Self {
        Self {
            template: Arc::clone(fitter.template()),
            face_model: fitter.face_model(),
            fit,
            mesh: OnceLock::new(),
            source: None,
            landmarks,
            photo: None,
            protected: Arc::clone(protected),
        }
    }

    /// Refuses a photo whose size is not the image size the landmarks were
    /// given on, as `kfm fit --image` does: the landmarks are pixels of one
    /// picture, and texturing from another would put the face in the wrong place.
    fn check_photo(&self, photo: &PhotoSource) -> PyResult<()> {
        let Some(size) = self.landmarks.image_size() else {
            return Ok(());
        };
        let (w, h) = (photo.photo.width(), photo.photo.height());
        if (w, h) == (size.width, size.height) {
            return Ok(());
        }
        let origin = match &self.source {
            Some(s) => format!("{} gives landmarks", s.path.display()),
            None => "the landmarks were fitted".to_owned(),
        };
        Err(PyValueError::new_err(format!(
            "{}: the photo is {w}×{h} but {origin} on a {}×{} image",
            photo.path.display(),
            size.width,
            size.height
        )))
    }

    /// The same result, read from `source`.
    pub(crate) fn with_source(self, source: Source) -> Self {
        Self {
            source: Some(source),
            ..self
        }
    }

    /// The regenerated mesh, made on first use (without the GIL).
    fn mesh(&self, py: Python<'_>) -> PyResult<&FaceMesh> {
        if let Some(mesh) = self.mesh.get() {
            return Ok(mesh);
        }
        let mesh = py
            .detach(|| kfm::regen::regenerate(&*self.face_model, &self.fit))
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        // Another thread may have set it meanwhile: the same mesh either way.
        Ok(self.mesh.get_or_init(|| mesh))
    }

    fn report(&self) -> Report<'_> {
        Report {
            fit: &self.fit,
            image_from_model: kfm::regen::image_from_model(&self.fit),
            landmark_vertices: self.template.landmark_vertices(),
            arkit: arkit_coefficients(&self.template, &self.fit).map(|c| {
                c.into_iter()
                    .map(|(name, v)| (name.to_owned(), serde_json::Value::from(v)))
                    .collect()
            }),
        }
    }
}

fn matrix<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    m: &[[f64; C]; R],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    rows(py, m)
}

/// An n×C array of the rows.
pub(crate) fn rows<'py, T: numpy::Element + Copy, const C: usize>(
    py: Python<'py>,
    m: &[[T; C]],
) -> PyResult<Bound<'py, PyArray2<T>>> {
    let flat: Vec<T> = m.iter().flatten().copied().collect();
    PyArray1::from_vec(py, flat).reshape([m.len(), C])
}

pub(crate) fn vector<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    v: &[T],
) -> Bound<'py, PyArray1<T>> {
    PyArray1::from_slice(py, v)
}

#[pymethods]
impl PyFitResult {
    /// The landmark file of the face (`Fitter.fit_file`), else `None`.
    #[getter]
    fn input(&self) -> Option<PathBuf> {
        self.source.as_ref().map(|s| s.path.clone())
    }

    /// The face's 0-based index in its file (`Fitter.fit_file`), else `None`.
    #[getter]
    fn face_index(&self) -> Option<usize> {
        self.source.as_ref().map(|s| s.info.index)
    }

    /// The file stem for this face's outputs: `<stem>` for a file of one
    /// face, `<stem>_<index>` for one of several (`None` without a file).
    #[getter]
    fn output_stem(&self) -> Option<String> {
        let s = self.source.as_ref()?;
        let stem = s.path.file_stem()?.to_string_lossy().into_owned();
        Some(if s.several {
            format!("{stem}_{}", s.info.index)
        } else {
            stem
        })
    }

    /// What the file says about the face (index, OpenFace frame, face_id, …).
    #[getter]
    fn face_info<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let Some(s) = &self.source else {
            return Ok(None);
        };
        let text = serde_json::to_string(&s.info)
            .map_err(|e| PyValueError::new_err(format!("cannot serialise the face info: {e}")))?;
        Ok(Some(
            PyModule::import(py, "json")?.call_method1("loads", (text,))?,
        ))
    }

    /// The photo `write_glb` textures from by default (`with_photo`,
    /// `kfm.fit_photo`), else `None`.
    #[getter]
    fn photo(&self) -> Option<PathBuf> {
        self.photo.as_ref().map(|p| p.path.clone())
    }

    /// The same fit, remembering the photo at `photo` (PNG or JPEG, read
    /// now) for `write_glb`; `None` forgets it.
    fn with_photo(&self, py: Python<'_>, photo: Option<PathBuf>) -> PyResult<Self> {
        let photo = match photo {
            None => None,
            Some(path) => {
                let photo = open_photo(py, path)?;
                self.check_photo(&photo)?;
                Some(photo)
            }
        };
        Ok(Self {
            photo,
            ..self.clone()
        })
    }

    /// The method that made the fit.
    #[getter]
    fn method(&self) -> &str {
        &self.fit.method
    }

    /// The template's name.
    #[getter]
    fn template(&self) -> &str {
        &self.fit.template
    }

    /// `(yaw, pitch, roll)` in degrees, `R_head = Rz(roll) · Rx(pitch) · Ry(yaw)`.
    #[getter]
    fn pose(&self) -> (f64, f64, f64) {
        let p = self.fit.pose;
        (p.yaw_deg, p.pitch_deg, p.roll_deg)
    }

    /// Yaw in degrees (about the head's +y axis).
    #[getter]
    fn yaw(&self) -> f64 {
        self.fit.pose.yaw_deg
    }

    /// Pitch in degrees (about the head's +x axis).
    #[getter]
    fn pitch(&self) -> f64 {
        self.fit.pose.pitch_deg
    }

    /// Roll in degrees (about the head's +z axis).
    #[getter]
    fn roll(&self) -> f64 {
        self.fit.pose.roll_deg
    }

    /// `R_head` (3×3): head frame → camera frame.
    #[getter]
    fn rotation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, &self.fit.camera.rotation_rows())
    }

    /// The 4×4 model-to-camera transform (`model::Camera::model_to_camera`).
    #[getter]
    fn model_to_camera<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, &self.fit.camera.model_to_camera())
    }

    /// The 2×4 map from a `vertices` row `(x, y, z, 1)` to image pixels: the
    /// whole camera of a weak-perspective fit, the orthographic part at the
    /// head origin of a perspective one (see `perspective`).
    #[getter]
    fn image_from_model<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, &kfm::regen::image_from_model(&self.fit))
    }

    /// The perspective part of the camera, `{"focal_px", "principal_point",
    /// "depth"}`, or `None` for weak perspective.
    #[getter]
    fn perspective<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(p) = self.fit.camera.perspective else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("focal_px", p.focal_px)?;
        d.set_item(
            "principal_point",
            (p.principal_point[0], p.principal_point[1]),
        )?;
        d.set_item("depth", p.depth)?;
        Ok(Some(d))
    }

    /// Pixels per metre (the weak-perspective scale).
    #[getter]
    fn scale(&self) -> f64 {
        self.fit.camera.scale
    }

    /// Image position (pixels) of the head origin.
    #[getter]
    fn translation(&self) -> (f64, f64) {
        let [x, y] = self.fit.camera.translation;
        (x, y)
    }

    /// Identity weights α.
    #[getter]
    fn identity_weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, &self.fit.identity_weights)
    }

    /// Expression weights β.
    #[getter]
    fn expression_weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, &self.fit.expression_weights)
    }

    /// Identity names, parallel to `identity_weights`.
    #[getter]
    fn identity_names(&self) -> Vec<String> {
        self.fit.identity_names.clone()
    }

    /// Expression names, parallel to `expression_weights`.
    #[getter]
    fn expression_names(&self) -> Vec<String> {
        self.fit.expression_names.clone()
    }

    /// The 52 ARKit coefficients by name, or `None` for this template.
    #[getter]
    fn arkit<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(coefficients) = arkit_coefficients(&self.template, &self.fit) else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        for (name, v) in coefficients {
            d.set_item(name, v)?;
        }
        Ok(Some(d))
    }

    /// The 68 fitted landmarks in pixels (68×2).
    #[getter]
    fn fitted_landmarks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows(py, &self.fit.fitted_landmarks)
    }

    /// Kendall distance between the input and fitted landmarks (radians).
    #[getter]
    fn kendall_error(&self) -> f64 {
        self.fit.kendall_error
    }

    /// Mean landmark error / outer inter-ocular distance.
    #[getter]
    fn nme(&self) -> f64 {
        self.fit.nme
    }

    /// Wall-clock times of the fit, milliseconds: `total` and the stages.
    #[getter]
    fn timings_ms(&self) -> Vec<(String, f64)> {
        let t = &self.fit.timings_ms;
        std::iter::once(("total".to_owned(), t.total))
            .chain(t.stages.iter().map(|(k, v)| (k.clone(), *v)))
            .collect()
    }

    /// Mesh vertices (V×3, float32), posed: `R_head · X`, metres.
    #[getter]
    fn vertices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        rows(py, self.mesh(py)?.positions())
    }

    /// Vertex normals (V×3, float32), posed.
    #[getter]
    fn normals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        rows(py, self.mesh(py)?.normals())
    }

    /// Triangles (F×3, uint32 indices into `vertices`, counter-clockwise seen from outside).
    #[getter]
    fn faces<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u32>>> {
        rows(py, self.mesh(py)?.triangles())
    }

    /// Texture coordinates (V×2, float32), when the template has them.
    #[getter]
    fn uvs<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f32>>>> {
        self.mesh(py)?.uvs().map(|uv| rows(py, uv)).transpose()
    }

    /// The vertex behind each of the 68 fitted landmarks (indices into
    /// `vertices`): the template's landmark vertices, with the jaw points
    /// 0–16 at the outline vertices a `psks-prior` fit matched them to.
    #[getter]
    fn landmark_vertices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        let mut vertices = self.template.landmark_vertices().to_vec();
        if let Ok(details) = kfm::fit::method::psks_prior::PsksPriorDetails::of(&self.fit) {
            for (v, &jaw) in vertices.iter_mut().zip(&details.jaw_vertices) {
                *v = jaw;
            }
        }
        vector(py, &vertices)
    }

    /// The fit as JSON text (the fit report without the file fields).
    #[pyo3(signature = (indent = None))]
    fn to_json(&self, indent: Option<usize>) -> PyResult<String> {
        let report = self.report();
        let text = match indent {
            None => serde_json::to_string(&report),
            Some(n) => {
                let pad = vec![b' '; n];
                let mut out = Vec::new();
                let fmt = serde_json::ser::PrettyFormatter::with_indent(&pad);
                let mut ser = serde_json::Serializer::with_formatter(&mut out, fmt);
                report
                    .serialize(&mut ser)
                    .map(|()| String::from_utf8_lossy(&out).into_owned())
            }
        };
        text.map_err(|e| PyValueError::new_err(format!("cannot serialise the fit: {e}")))
    }

    /// The fit as a dict (`json.loads(to_json())`).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let json = PyModule::import(py, "json")?;
        json.call_method1("loads", (self.to_json(None)?,))
    }

    /// Writes the mesh as binary glTF, atomically; with `report`, the fit
    /// report too, and with `preview` a preview PNG, all or none (one
    /// transaction, as `kfm fit` writes them: for a face of `Fitter.fit_file`
    /// and no other `input`, the same report, `source` included). With
    /// `photo` (or the photo the result remembers), the glb carries the
    /// photo baked into its texture and the preview shows it, as
    /// `kfm fit --image`. `layout` is `"quantized"` (KHR_mesh_quantization, a
    /// third of the size) or `"plain"` (f32), as `kfm fit --glb-layout`.
    #[pyo3(signature = (path, report = None, *, input = None, photo = None, preview = None, sync = true, layout = "quantized"))]
    #[allow(clippy::too_many_arguments)]
    fn write_glb(
        &self,
        py: Python<'_>,
        path: PathBuf,
        report: Option<PathBuf>,
        input: Option<PathBuf>,
        photo: Option<PathBuf>,
        preview: Option<PathBuf>,
        sync: bool,
        layout: &str,
    ) -> PyResult<()> {
        let glb_layout: kfm::regen::GlbLayout = layout
            .parse()
            .map_err(|e: kfm::regen::ParseGlbLayoutError| PyValueError::new_err(e.to_string()))?;
        let durability = if sync {
            Durability::Sync
        } else {
            Durability::NoSync
        };
        let photo = match photo {
            Some(path) => {
                let photo = open_photo(py, path)?;
                self.check_photo(&photo)?;
                Some(photo)
            }
            None => self.photo.clone(),
        };
        // What the outputs may not replace, as `kfm fit` refuses it: the
        // template's files, kfm's cache, the landmark file read, `input`
        // and the photo.
        let mut guard = (*self.protected)
            .clone()
            .with_hint("give the mesh, the report and the preview other names");
        guard
            .inputs(self.source.as_ref().map(|s| s.path.as_path()))
            .inputs(input.as_deref())
            .inputs(photo.as_ref().map(|p| p.path.as_path()));
        if report.is_none() && preview.is_none() && photo.is_none() {
            guard.output(&path).map_err(guard_error)?;
            let mesh = self.mesh(py)?;
            return py
                .detach(|| {
                    let options = kfm::regen::GlbOptions {
                        bake_pose: false,
                        layout: glb_layout,
                    };
                    kfm::regen::write_glb_with(&path, mesh, None, &options, durability)
                })
                .map_err(write_error);
        }
        // The face's place in its file, when the report names that file.
        let source = self.source.as_ref().filter(|_| input.is_none());
        let input = input
            .or_else(|| self.source.as_ref().map(|s| s.path.clone()))
            .unwrap_or_else(|| PathBuf::from(kfm::dlm::IN_MEMORY_ORIGIN));
        let landmarks = self.landmarks.to_arrays();
        let outputs = kfm::FitOutputs {
            input: &input,
            source: source.map(Source::face_source),
            mesh: Some(&path),
            format: MeshFormat::Glb,
            report: report.as_deref(),
            preview: preview.as_deref().map(|p| (p, &landmarks[..])),
            photo: photo.as_ref().map(|p| &*p.photo),
            durability,
            morph_targets: kfm::MorphTargetSet::default(),
            bake_pose: false,
            glb_layout,
            guard: Some(&guard),
        };
        let written = py
            .detach(|| kfm::write_fit(&*self.face_model, &self.fit, &outputs))
            .map_err(output_error)?;
        // The same mesh `vertices` would regenerate: kept, not made again.
        if let Some(mesh) = written.mesh {
            let _ = self.mesh.set(mesh);
        }
        Ok(())
    }

    fn __repr__(&self) -> String {
        let p = self.fit.pose;
        format!(
            "kfm.FitResult(method={:?}, yaw={:.1}, pitch={:.1}, roll={:.1}, kendall_error={:.4}, nme={:.4})",
            self.fit.method,
            p.yaw_deg,
            p.pitch_deg,
            p.roll_deg,
            self.fit.kendall_error,
            self.fit.nme
        )
    }
}
