//! A numpy array (or anything `numpy.asarray` takes) → 68 landmarks in pixels.

use kfm::dlm::{Coordinates, ImageSize, Landmarks, PointArray, ReadOptions, face_from_points};
use numpy::{AllowTypeChange, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The shapes a face may have, for messages.
const SHAPES: &str = "(68, 2), (68, 3), (468, 2|3) or (478, 2|3) (a MediaPipe face mesh)";

/// How to read one face: the image size and the coordinate type.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FaceInput {
    options: ReadOptions,
}

impl FaceInput {
    /// The read options.
    pub(crate) fn options(&self) -> &ReadOptions {
        &self.options
    }

    /// `image_size` is `(width, height)` (or `None`); `coordinates` `auto`,
    /// `pixels` or `normalised`.
    pub(crate) fn new(image_size: Option<&Bound<'_, PyAny>>, coordinates: &str) -> PyResult<Self> {
        Self::from_size(image_size_arg(image_size)?, coordinates)
    }

    /// [`FaceInput::new`] for a size already checked.
    pub(crate) fn from_size(image_size: Option<(u32, u32)>, coordinates: &str) -> PyResult<Self> {
        let coordinates = match coordinates {
            "auto" => Coordinates::Auto,
            "pixels" => Coordinates::Pixels,
            "normalised" | "normalized" => Coordinates::Normalised,
            other => {
                return Err(PyValueError::new_err(format!(
                    "coordinates must be \"auto\", \"pixels\" or \"normalised\", not {other:?}"
                )));
            }
        };
        let image_size = image_size.map(|(width, height)| ImageSize { width, height });
        Ok(Self {
            options: ReadOptions::default()
                .with_image_size(image_size)
                .with_coordinates(coordinates),
        })
    }
}

/// An `image_size` argument: `None`, or `(width, height)` of positive
/// integers. Anything else is a `ValueError` (not the `OverflowError` or
/// `TypeError` a negative or huge number would give as a `u32`).
pub(crate) fn image_size_arg(size: Option<&Bound<'_, PyAny>>) -> PyResult<Option<(u32, u32)>> {
    let Some(size) = size.filter(|s| !s.is_none()) else {
        return Ok(None);
    };
    let bad = || {
        PyValueError::new_err(format!(
            "image_size must be (width, height), two positive integers, not {}",
            size.repr()
                .map_or_else(|_| "that".to_owned(), |r| r.to_string())
        ))
    };
    let (w, h) = size.extract::<(i64, i64)>().map_err(|_| bad())?;
    match (u32::try_from(w), u32::try_from(h)) {
        (Ok(w), Ok(h)) if w > 0 && h > 0 => Ok(Some((w, h))),
        _ => Err(bad()),
    }
}

/// Reads one face; errors are `ValueError`s, prefixed with `face {index}: `
/// when an index is given.
pub(crate) fn read_face(
    points: &Bound<'_, PyAny>,
    input: &FaceInput,
    index: Option<usize>,
) -> PyResult<Landmarks> {
    let prefix = |m: String| match index {
        Some(i) => format!("face {i}: {m}"),
        None => m,
    };
    let array: PyArrayLikeDyn<'_, f64, AllowTypeChange> = points.extract().map_err(|e| {
        PyValueError::new_err(prefix(format!(
            "points must be a numeric array of shape {SHAPES}: {e}"
        )))
    })?;
    let shape = array.shape().to_vec();
    let (n, dim) = match shape.as_slice() {
        &[n, dim @ (2 | 3)] if n == kfm::dlm::LANDMARK_COUNT || kfm::dlm::mediapipe::is_mesh(n) => {
            (n, dim)
        }
        _ => {
            let hint = if shape.len() == 3 {
                " (several faces: pass one, e.g. preds[0], or use fit_many)"
            } else {
                ""
            };
            return Err(PyValueError::new_err(prefix(format!(
                "points must have shape {SHAPES}, not {shape:?}{hint}"
            ))));
        }
    };
    // Row-major whatever the memory layout.
    let flat: Vec<f64> = array.as_array().iter().copied().collect();
    debug_assert_eq!(flat.len(), n * dim);
    let face = if dim == 2 {
        let planar: Vec<[f64; 2]> = flat.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
        face_from_points(PointArray::Planar(&planar), &input.options)
    } else {
        let spatial: Vec<[f64; 3]> = flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        face_from_points(PointArray::Spatial(&spatial), &input.options)
    };
    face.map(|f| f.landmarks)
        .map_err(|e| PyValueError::new_err(prefix(e.to_string())))
}
