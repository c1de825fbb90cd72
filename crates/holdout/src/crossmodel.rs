//! The cross-model benchmark: faces of another face model than the
//! template's, with exact 3D truth, in the layout of the shared Surrey Face
//! Model set (`calib.json`, `test_fixed.json`, `test_silhouette.json`,
//! `expr_labelled.json`, each `{"meta": {...}, "faces": [...]}`).
//!
//! Unlike the hold-out benchmark ([`crate::metrics`]), whose pose error is the
//! rotation of the fitted landmarks, this one scores the rotation the method
//! *reports* (`Fit::camera.rotation`), as a user reads it.
//!
//! # Frames
//! The set's model frame is kfm's head frame (x to the subject's left, y up,
//! z out of the face); its camera frame is OpenCV's (x right, y down, z away
//! from the camera), so a fit's camera-from-model rotation there is
//! `R_fit = F · R_head` with `F = diag(1, −1, −1)` (kfm's camera axes are
//! glTF's, [`model::camera`]).
//!
//! # Metrics, per face (3D and 2D on the set's `fixed50` points)
//! - **pose error** `angle(R_trueᵀ · R_fit · R_offᵀ)`, with `R_off` the chordal
//!   mean of `R_trueᵀ · R_fit` over the calibration faces (frontal, neutral,
//!   noise-free): the method's constant frame offset. The **calibration
//!   spread** is the median of the same angle over the calibration faces;
//! - **Kabsch angle**: the angle of the rotation `K` that best aligns the
//!   fitted 3D landmarks (`R_fit · X`, centred) with the true ones: where the
//!   fitted face points, whatever the method reports;
//! - **pose gap** `angle(K · R_fit · R_offᵀ · R_trueᵀ)`: 0 when the reported
//!   rotation is off by exactly the rotation of the fitted face, so the
//!   report says where the fitted face points;
//! - **3D error**: the RMS distance after the best similarity (Umeyama) over
//!   the true 3D outer inter-ocular distance `|X₃₆ − X₄₅|`;
//! - **2D NME**: the mean distance of the fitted landmarks to the noise-free
//!   ones over their outer inter-ocular distance.

use crate::metrics::kabsch_points as kabsch;
pub use crate::table::YAW_SPLIT_DEG;
use crate::{HoldoutError, Summary};
use dlm::scheme::{OUTER_EYE_LEFT, OUTER_EYE_RIGHT};
use dlm::{ImageSize, LANDMARK_COUNT, Landmarks};
use model::FaceModel;
use nalgebra::{Matrix3, Rotation3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The four files of a set, in the order they are read.
pub const FILES: [&str; 4] = [
    "calib.json",
    "test_fixed.json",
    "test_silhouette.json",
    "expr_labelled.json",
];

/// Largest file read (the shared set's largest is 1.6 MB).
const MAX_FILE_BYTES: u64 = 256 << 20;

/// One face of the set.
#[derive(Debug, Clone)]
pub struct CrossFace {
    /// The face's id in its file.
    pub id: String,
    /// The noisy input landmarks, pixels, with the set's image size.
    pub landmarks: Landmarks,
    /// The noise-free landmarks, pixels.
    pub clean: [[f64; 2]; LANDMARK_COUNT],
    /// The true 3D landmarks in the camera frame (OpenCV axes), mm.
    pub x3d: [[f64; 3]; LANDMARK_COUNT],
    /// The true camera-from-model rotation (OpenCV axes).
    pub rotation: Rotation3<f64>,
    /// The true yaw, degrees.
    pub yaw_deg: f64,
    /// The face was projected in perspective.
    pub perspective: bool,
    /// The expression label (`expr_labelled.json` only).
    pub label: Option<String>,
}

/// A cross-model set: the faces of the four files and the metric points.
#[derive(Debug, Clone)]
pub struct CrossSet {
    /// The folder read.
    pub dir: PathBuf,
    /// Frontal, neutral, noise-free faces: the frame offset and the spread.
    pub calibration: Vec<CrossFace>,
    /// Test faces, jaw on fixed vertices.
    pub fixed: Vec<CrossFace>,
    /// The same faces, jaw on the silhouette.
    pub silhouette: Vec<CrossFace>,
    /// Faces with an expression label.
    pub labelled: Vec<CrossFace>,
    /// The landmark indices the metrics use (`meta.fixed50`).
    pub metric_points: Vec<usize>,
}

#[derive(Deserialize)]
struct RawFile {
    meta: RawMeta,
    faces: Vec<RawFace>,
}

#[derive(Deserialize)]
struct RawMeta {
    image: ImageSize,
    fixed50: Vec<usize>,
}

#[derive(Deserialize)]
struct RawProjection {
    kind: String,
}

#[derive(Deserialize)]
struct RawFace {
    id: String,
    landmarks: Vec<[f64; 2]>,
    clean_landmarks: Vec<[f64; 2]>,
    #[serde(rename = "X3d_mm")]
    x3d_mm: Vec<[f64; 3]>,
    #[serde(rename = "R")]
    r: [[f64; 3]; 3],
    ypr_deg: [f64; 3],
    proj: RawProjection,
    #[serde(default)]
    label: Option<String>,
}

fn read_file(path: &Path) -> Result<RawFile, HoldoutError> {
    let bad = |problem: String| HoldoutError::CrossModelFile {
        path: path.to_owned(),
        problem,
    };
    // Bounded, and the type checked before opening: a FIFO would block.
    let bytes = kfm_io::read_bounded(path, MAX_FILE_BYTES, "a cross-model set file")
        .map_err(|e| bad(e.into_io().to_string()))?;
    let text = std::str::from_utf8(&bytes).map_err(|e| bad(format!("not UTF-8 text ({e})")))?;
    kfm_io::json::check_unique_keys(text).map_err(|e| bad(e.to_string()))?;
    serde_json::from_str(text).map_err(|e| bad(e.to_string()))
}

fn convert(raw: RawFace, image: ImageSize, path: &Path) -> Result<CrossFace, HoldoutError> {
    let bad = |problem: String| HoldoutError::CrossModelFile {
        path: path.to_owned(),
        problem: format!("face {}: {problem}", raw.id),
    };
    let count = |n: usize, what: &str| {
        if n == LANDMARK_COUNT {
            Ok(())
        } else {
            Err(bad(format!("{what} has {n} points, not {LANDMARK_COUNT}")))
        }
    };
    count(raw.landmarks.len(), "landmarks")?;
    count(raw.clean_landmarks.len(), "clean_landmarks")?;
    count(raw.x3d_mm.len(), "X3d_mm")?;
    let landmarks = Landmarks::try_from_points(&raw.landmarks)
        .and_then(|l| l.try_with_image_size(Some(image)))
        .map_err(|e| bad(e.to_string()))?;
    let m = Matrix3::from_fn(|i, j| raw.r[i][j]);
    if !m.iter().all(|x| x.is_finite())
        || (m.transpose() * m - Matrix3::identity()).norm() > 1e-5
        || m.determinant() < 0.0
    {
        return Err(bad("R is not a rotation".into()));
    }
    let finite = raw.x3d_mm.iter().flatten().all(|x| x.is_finite())
        && raw.clean_landmarks.iter().flatten().all(|x| x.is_finite());
    if !finite {
        return Err(bad("a coordinate is not finite".into()));
    }
    let perspective = match raw.proj.kind.as_str() {
        "ortho" => false,
        "persp" => true,
        k => return Err(bad(format!("proj.kind {k:?}: not \"ortho\" or \"persp\""))),
    };
    Ok(CrossFace {
        id: raw.id,
        landmarks,
        clean: std::array::from_fn(|j| raw.clean_landmarks[j]),
        x3d: std::array::from_fn(|j| raw.x3d_mm[j]),
        rotation: Rotation3::from_matrix(&m),
        yaw_deg: raw.ypr_deg[0],
        perspective,
        label: raw.label,
    })
}

impl CrossSet {
    /// Reads the four files of `dir` ([`FILES`]).
    ///
    /// # Errors
    /// [`HoldoutError::CrossModelFile`] naming the file and the problem (missing,
    /// unreadable, not the layout, a face that is not 68 points, `fixed50`
    /// out of range or differing between files).
    pub fn load(dir: &Path) -> Result<Self, HoldoutError> {
        let mut sets: Vec<Vec<CrossFace>> = Vec::with_capacity(FILES.len());
        let mut metric_points: Option<Vec<usize>> = None;
        for name in FILES {
            let path = dir.join(name);
            let raw = read_file(&path)?;
            let bad = |problem: String| HoldoutError::CrossModelFile {
                path: path.clone(),
                problem,
            };
            let points = raw.meta.fixed50;
            if points.len() < 3 || points.iter().any(|&j| j >= LANDMARK_COUNT) {
                return Err(bad(format!(
                    "meta.fixed50 {points:?}: give at least 3 landmark indices below {LANDMARK_COUNT}"
                )));
            }
            match &metric_points {
                Some(p) if *p != points => {
                    return Err(bad("meta.fixed50 differs from the other files'".into()));
                }
                _ => metric_points = Some(points),
            }
            if raw.faces.is_empty() {
                return Err(bad("no faces".into()));
            }
            let image = raw.meta.image;
            sets.push(
                raw.faces
                    .into_iter()
                    .map(|f| convert(f, image, &path))
                    .collect::<Result<_, _>>()?,
            );
        }
        let labelled = sets.pop().unwrap_or_default();
        let silhouette = sets.pop().unwrap_or_default();
        let fixed = sets.pop().unwrap_or_default();
        let calibration = sets.pop().unwrap_or_default();
        if let Some(f) = labelled.iter().find(|f| f.label.is_none()) {
            return Err(HoldoutError::CrossModelFile {
                path: dir.join(FILES[3]),
                problem: format!("face {}: no label", f.id),
            });
        }
        Ok(Self {
            dir: dir.to_owned(),
            calibration,
            fixed,
            silhouette,
            labelled,
            metric_points: metric_points.unwrap_or_default(),
        })
    }
}

/// `F = diag(1, −1, −1)`: glTF camera axes to OpenCV's.
fn gltf_to_opencv() -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))
}

/// A fit of one face as the metrics need it.
#[derive(Debug, Clone)]
pub struct CrossFit {
    /// The fit.
    pub fit: model::Fit,
    /// `R_fit`: the reported camera-from-model rotation in OpenCV axes.
    pub rotation: Rotation3<f64>,
    /// The fitted 3D landmarks, `R_fit · X` (OpenCV axes, model units).
    pub landmarks_3d: [[f64; 3]; LANDMARK_COUNT],
    /// How far the fitted face is turned in its own model frame: the angle
    /// of the rotation taking the template's mean neutral landmarks onto the
    /// fitted `X` (Kabsch, inner landmarks 17–67), degrees.
    pub model_rotation_deg: f64,
}

/// Fits `face` with `fitter`; `mean` is the template's mean neutral face
/// ([`mean_landmarks`]), against which the fitted face's own turn is measured.
///
/// # Errors
/// [`HoldoutError::Fit`] (naming the face's position `index`).
pub fn fit_face(
    fitter: &fit::Fitter,
    mean: &[[f64; 3]; LANDMARK_COUNT],
    index: usize,
    face: &CrossFace,
) -> Result<CrossFit, HoldoutError> {
    let failed = |e: model::FitError| HoldoutError::Fit {
        face: index,
        method: fitter.options().method.name(),
        source: e,
    };
    let fit = fitter.fit(&face.landmarks).map_err(failed)?;
    let head = fitter
        .template()
        .try_landmarks(&fit.identity_weights, &fit.expression_weights)
        .map_err(failed)?;
    let model_rotation_deg = angle_deg(&model_rotation(mean, &head));
    let r = gltf_to_opencv() * fit.camera.rotation.matrix();
    let rotation = Rotation3::from_matrix_unchecked(r);
    let landmarks_3d = head.map(|x| (r * Vector3::from(x)).into());
    Ok(CrossFit {
        fit,
        rotation,
        landmarks_3d,
        model_rotation_deg,
    })
}

/// The 68 landmarks of `model`'s mean neutral face (identity weights `1/n`,
/// expression 0).
///
/// # Errors
/// As [`FaceModel::try_landmarks`].
pub fn mean_landmarks(
    model: &dyn FaceModel,
) -> Result<[[f64; 3]; LANDMARK_COUNT], model::FitError> {
    let n = model.identity_count();
    #[allow(clippy::cast_precision_loss)]
    let alpha = vec![1.0 / n.max(1) as f64; n];
    let mut beta = vec![0.0; model.expression_count()];
    if let Some(b) = beta.first_mut() {
        *b = 1.0;
    }
    model.try_landmarks(&alpha, &beta)
}

/// The rotation taking the `mean` neutral landmarks ([`mean_landmarks`])
/// onto `landmarks` in the model frame (Kabsch on
/// [`template::frame::ALIGNMENT_LANDMARKS`]).
#[must_use]
pub fn model_rotation(
    mean: &[[f64; 3]; LANDMARK_COUNT],
    landmarks: &[[f64; 3]; LANDMARK_COUNT],
) -> Rotation3<f64> {
    let pick = |p: &[[f64; 3]; LANDMARK_COUNT]| -> Vec<Vector3<f64>> {
        p[template::frame::ALIGNMENT_LANDMARKS]
            .iter()
            .map(|q| Vector3::from(*q))
            .collect()
    };
    template::frame::kabsch(&pick(mean), &pick(landmarks))
}

/// The angle of `r`, degrees ([`model::rotation_angle_between`] to the
/// identity: exact near 0, where `acos` of the trace loses precision or
/// turns NaN a rounding above 3).
fn angle_deg(r: &Rotation3<f64>) -> f64 {
    model::rotation_angle_between(r, &Rotation3::identity()).to_degrees()
}

fn subset<const D: usize>(p: &[[f64; D]; LANDMARK_COUNT], points: &[usize]) -> Vec<[f64; D]> {
    points.iter().map(|&j| p[j]).collect()
}

/// RMS distance after the best similarity of `fitted` onto `truth`
/// ([`crate::metrics::similarity_residuals`]).
///
/// # Errors
/// As [`crate::metrics::kabsch_points`].
pub fn similarity_rms(fitted: &[[f64; 3]], truth: &[[f64; 3]]) -> Result<f64, HoldoutError> {
    let r = crate::metrics::similarity_residuals(fitted, truth)?;
    #[allow(clippy::cast_precision_loss)]
    let ms = r.iter().map(Vector3::norm_squared).sum::<f64>() / r.len().max(1) as f64;
    Ok(ms.sqrt())
}

/// The scores of one test face.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CrossScore {
    /// The face's id.
    pub id: String,
    /// `true` for the silhouette jaw.
    pub silhouette: bool,
    /// The true yaw, degrees.
    pub yaw_deg: f64,
    /// Pose error of the reported rotation, degrees.
    pub pose_deg: f64,
    /// Kabsch angle of the fitted landmarks, degrees.
    pub kabsch_deg: f64,
    /// Angle between the reported rotation's error and the fitted face's, degrees.
    pub gap_deg: f64,
    /// 3D RMS error / 3D IOD.
    pub error_3d: f64,
    /// 2D NME to the noise-free points.
    pub nme: f64,
    /// [`CrossFit::model_rotation_deg`].
    pub model_rotation_deg: f64,
}

/// Scores one fit of a test face (see the module docs).
///
/// # Errors
/// As [`kabsch`]; [`HoldoutError::Degenerate`] for coincident eye corners.
pub fn score(
    face: &CrossFace,
    fit: &CrossFit,
    offset: &Rotation3<f64>,
    points: &[usize],
    silhouette: bool,
) -> Result<CrossScore, HoldoutError> {
    let (fitted, truth) = (subset(&fit.landmarks_3d, points), subset(&face.x3d, points));
    let k = kabsch(&fitted, &truth)?;
    let reported = fit.rotation * offset.inverse();
    let pose = face.rotation.inverse() * reported;
    let gap = k * reported * face.rotation.inverse();
    let iod3 =
        (Vector3::from(face.x3d[OUTER_EYE_RIGHT]) - Vector3::from(face.x3d[OUTER_EYE_LEFT])).norm();
    let d2 = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    let iod2 = d2(face.clean[OUTER_EYE_RIGHT], face.clean[OUTER_EYE_LEFT]);
    if !(iod3 > 0.0 && iod2 > 0.0) {
        return Err(HoldoutError::Degenerate {
            what: "true landmarks (outer eye corners)",
        });
    }
    #[allow(clippy::cast_precision_loss)]
    let nme = points
        .iter()
        .map(|&j| d2(fit.fit.fitted_landmarks[j], face.clean[j]))
        .sum::<f64>()
        / points.len() as f64
        / iod2;
    Ok(CrossScore {
        id: face.id.clone(),
        silhouette,
        yaw_deg: face.yaw_deg,
        pose_deg: angle_deg(&pose),
        kabsch_deg: angle_deg(&k),
        gap_deg: angle_deg(&gap),
        error_3d: similarity_rms(&fitted, &truth)? / iod3,
        nme,
        model_rotation_deg: fit.model_rotation_deg,
    })
}

/// The chordal mean of `R_trueᵀ · R_fit` over calibration fits, and the
/// angles of each calibration face after it.
///
/// # Errors
/// [`HoldoutError::EmptyCalibration`]; [`HoldoutError::Degenerate`] when the
/// sum has no rotation factor.
pub fn calibrate(
    faces: &[CrossFace],
    fits: &[CrossFit],
) -> Result<(Rotation3<f64>, Vec<f64>), HoldoutError> {
    if faces.is_empty() {
        return Err(HoldoutError::EmptyCalibration);
    }
    let sum: Matrix3<f64> = faces
        .iter()
        .zip(fits)
        .map(|(face, fit)| (face.rotation.inverse() * fit.rotation).into_inner())
        .sum();
    let offset = crate::metrics::chordal_mean(&sum)?;
    let angles = faces
        .iter()
        .zip(fits)
        .map(|(face, fit)| angle_deg(&(face.rotation.inverse() * fit.rotation * offset.inverse())))
        .collect();
    Ok((offset, angles))
}

/// The medians of one jaw × yaw cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// `fixed` or `silhouette`.
    pub jaw: String,
    /// `|yaw| <= 30` or `|yaw| > 30`.
    pub yaw: String,
    /// Faces in the cell.
    pub faces: usize,
    /// Median pose error, degrees.
    pub pose_deg: f64,
    /// Median Kabsch angle, degrees.
    pub kabsch_deg: f64,
    /// Median pose gap, degrees.
    pub gap_deg: f64,
    /// Median 3D error / 3D IOD.
    pub error_3d: f64,
    /// Median 2D NME.
    pub nme: f64,
    /// Median turn of the fitted face in its model frame, degrees.
    pub model_rotation_deg: f64,
    /// Largest turn of the fitted face in its model frame, degrees.
    pub model_rotation_max_deg: f64,
}

/// The geometric part of a cross-model evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CrossReport {
    /// The method's name.
    pub method: String,
    /// Angle of the calibrated frame offset `R_off`, degrees.
    pub offset_deg: f64,
    /// Calibration faces.
    pub calibration_faces: usize,
    /// Median angle of the calibration faces after the offset, degrees.
    pub calibration_spread_deg: f64,
    /// Largest of those angles, degrees.
    pub calibration_max_deg: f64,
    /// The four cells: fixed ≤ 30, fixed > 30, silhouette ≤ 30, silhouette > 30.
    pub cells: Vec<Cell>,
    /// Mean of the cells' median 3D errors.
    pub mean_error_3d: f64,
    /// Mean of the cells' median NMEs.
    pub mean_nme: f64,
    /// Every test score.
    pub scores: Vec<CrossScore>,
}

/// Fits and scores the calibration and test faces of `set` with `fitter`, in
/// parallel, calling `fitted` after each fit (`calibration + 2 · tests` calls).
///
/// # Errors
/// The first failing fit or metric.
pub fn evaluate(
    set: &CrossSet,
    fitter: &fit::Fitter,
    fitted: &(dyn Fn() + Sync),
) -> Result<CrossReport, HoldoutError> {
    let mean = mean_landmarks(fitter.template().as_ref()).map_err(HoldoutError::MeanFace)?;
    let fits = |faces: &[CrossFace]| -> Result<Vec<CrossFit>, HoldoutError> {
        faces
            .par_iter()
            .enumerate()
            .map(|(i, f)| {
                let r = fit_face(fitter, &mean, i, f);
                fitted();
                r
            })
            .collect()
    };
    let cal = fits(&set.calibration)?;
    let (offset, angles) = calibrate(&set.calibration, &cal)?;
    let mut scores = Vec::with_capacity(set.fixed.len() + set.silhouette.len());
    for (faces, silhouette) in [(&set.fixed, false), (&set.silhouette, true)] {
        let f = fits(faces)?;
        for (face, fit) in faces.iter().zip(&f) {
            scores.push(score(face, fit, &offset, &set.metric_points, silhouette)?);
        }
    }
    let mut cells = Vec::new();
    for silhouette in [false, true] {
        for wide in [false, true] {
            let members: Vec<&CrossScore> = scores
                .iter()
                .filter(|s| s.silhouette == silhouette && (s.yaw_deg.abs() > YAW_SPLIT_DEG) == wide)
                .collect();
            let med = |f: fn(&CrossScore) -> f64| {
                let v: Vec<f64> = members.iter().map(|s| f(s)).collect();
                Summary::of(&v).map_or(f64::NAN, |s| s.median)
            };
            cells.push(Cell {
                jaw: if silhouette { "silhouette" } else { "fixed" }.into(),
                yaw: if wide { "|yaw| > 30" } else { "|yaw| <= 30" }.into(),
                faces: members.len(),
                pose_deg: med(|s| s.pose_deg),
                kabsch_deg: med(|s| s.kabsch_deg),
                gap_deg: med(|s| s.gap_deg),
                error_3d: med(|s| s.error_3d),
                nme: med(|s| s.nme),
                model_rotation_deg: med(|s| s.model_rotation_deg),
                model_rotation_max_deg: members
                    .iter()
                    .map(|s| s.model_rotation_deg)
                    .fold(0.0, f64::max),
            });
        }
    }
    #[allow(clippy::cast_precision_loss)]
    let mean = |f: fn(&Cell) -> f64| cells.iter().map(f).sum::<f64>() / cells.len() as f64;
    Ok(CrossReport {
        method: fitter.options().method.name().to_owned(),
        offset_deg: angle_deg(&offset),
        calibration_faces: angles.len(),
        calibration_spread_deg: Summary::of(&angles).map_or(f64::NAN, |s| s.median),
        calibration_max_deg: angles.iter().copied().fold(0.0, f64::max),
        mean_error_3d: mean(|c| c.error_3d),
        mean_nme: mean(|c| c.nme),
        cells,
        scores,
    })
}

impl std::fmt::Display for CrossReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{}: frame offset {:.2}°, calibration spread {:.2}° (median of {} frontal faces, max {:.2}°)\n",
            self.method,
            self.offset_deg,
            self.calibration_spread_deg,
            self.calibration_faces,
            self.calibration_max_deg
        )?;
        writeln!(
            f,
            "| jaw | \\|yaw\\| | faces | pose | Kabsch | gap | 3D / IOD | NME | model turn (max) |"
        )?;
        writeln!(f, "|---|---|---|---|---|---|---|---|---|")?;
        for c in &self.cells {
            writeln!(
                f,
                "| {} | {} | {} | {:.2}° | {:.2}° | {:.2}° | {:.2} % | {:.2} % | {:.2}° ({:.2}°) |",
                c.jaw,
                c.yaw.replace("|yaw| ", "").replace("<=", "≤"),
                c.faces,
                c.pose_deg,
                c.kabsch_deg,
                c.gap_deg,
                100.0 * c.error_3d,
                100.0 * c.nme,
                c.model_rotation_deg,
                c.model_rotation_max_deg
            )?;
        }
        writeln!(
            f,
            "\nmean of the cells' medians: 3D {:.2} %, NME {:.2} %",
            100.0 * self.mean_error_3d,
            100.0 * self.mean_nme
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape() -> Vec<[f64; 3]> {
        (0..50)
            .map(|k| {
                let t = f64::from(k) * 0.37;
                [
                    50.0 * t.sin(),
                    60.0 * (1.3 * t).cos(),
                    20.0 * (0.7 * t).sin() + f64::from(k),
                ]
            })
            .collect()
    }

    #[test]
    fn kabsch_recovers_a_known_rotation_and_similarity_rms_ignores_it() {
        let x = shape();
        let r = Rotation3::from_euler_angles(0.1, -0.2, 0.05);
        let y: Vec<[f64; 3]> = x
            .iter()
            .map(|p| (2.5 * (r * Vector3::from(*p)) + Vector3::new(1.0, 2.0, 3.0)).into())
            .collect();
        let k = kabsch(&x, &y).unwrap();
        assert!((k.inverse() * r).angle() < 1e-9);
        assert!(similarity_rms(&x, &y).unwrap() < 1e-9);
        let mut z = y.clone();
        z[3][2] += 10.0;
        let rms = similarity_rms(&x, &z).unwrap();
        assert!(rms > 0.5 && rms < 10.0, "{rms}");
    }

    #[test]
    fn a_missing_folder_names_the_file() {
        let dir = std::env::temp_dir().join("kfm-crossmodel-missing-folder");
        let err = CrossSet::load(&dir).unwrap_err().to_string();
        assert!(err.contains("calib.json"), "{err}");
    }
}
