//! Reading landmark files: size limit, text decoding, format detection.
//!
//! The format is chosen by content, then by extension:
//! - text starting with `[` or `{`, or any text in a file named `*.json`, is
//!   JSON (see [`crate::json`]);
//! - text starting with a `version:` or `n_points:` header, or any text in a
//!   file named `*.pts`, is iBUG `.pts` (see [`crate::pts`]);
//! - text whose first line is a CSV header with `x_0` and `y_0` columns is
//!   OpenFace CSV (see `parse_faces`);
//! - text whose first data line is 2 or 3 numbers is plain text, one point a
//!   line (`np.savetxt`);
//! - otherwise a file named `*.csv` is parsed as OpenFace CSV and `*.txt` as
//!   plain text, so that their parsers say what is wrong.
//!
//! A UTF-8 byte-order mark is skipped.

use crate::faces::{FaceInfo, Format, ReadOptions, SkippedFace, parse_faces};
use crate::{Configuration, ImageSize, InputError, Landmarks, json, openface, pts, text};
use std::path::Path;

/// Largest landmark file accepted, in bytes (16 MiB; a 68-point file is about 2 KiB).
pub const MAX_INPUT_BYTES: u64 = 16 << 20;

/// Points as read, before the count and value checks.
#[derive(Debug)]
pub(crate) enum RawPoints {
    Planar(Vec<[f64; 2]>),
    Spatial(Vec<[f64; 3]>),
}

impl RawPoints {
    pub(crate) fn len(&self) -> usize {
        match self {
            Self::Planar(p) => p.len(),
            Self::Spatial(p) => p.len(),
        }
    }

    /// The x, y of every point.
    pub(crate) fn planar_iter(&self) -> Box<dyn Iterator<Item = [f64; 2]> + '_> {
        match self {
            Self::Planar(p) => Box::new(p.iter().copied()),
            Self::Spatial(p) => Box::new(p.iter().map(|&[x, y, _]| [x, y])),
        }
    }
}

/// Points gathered one at a time, all of the first point's dimension (2 or 3).
#[derive(Debug, Default)]
pub(crate) struct PointsBuilder {
    planar: Vec<[f64; 2]>,
    spatial: Vec<[f64; 3]>,
    dimension: usize,
}

impl PointsBuilder {
    /// Points so far.
    pub(crate) fn len(&self) -> usize {
        self.planar.len() + self.spatial.len()
    }

    /// Adds the point `xyz[..n]` (`n` is 2 or 3, checked by the caller).
    ///
    /// # Errors
    /// [`InputError::MixedDimensions`] when `n` is not the first point's dimension.
    pub(crate) fn push(
        &mut self,
        xyz: [f64; 3],
        n: usize,
        origin: &Path,
    ) -> Result<(), InputError> {
        let index = self.len();
        if index == 0 {
            self.dimension = n;
        } else if n != self.dimension {
            return Err(InputError::MixedDimensions {
                path: origin.to_path_buf(),
                index,
                expected: self.dimension,
                found: n,
            });
        }
        if n == 2 {
            self.planar.push([xyz[0], xyz[1]]);
        } else {
            self.spatial.push(xyz);
        }
        Ok(())
    }

    /// The points, planar or spatial.
    pub(crate) fn finish(self) -> RawPoints {
        if self.dimension == 3 {
            RawPoints::Spatial(self.spatial)
        } else {
            RawPoints::Planar(self.planar)
        }
    }
}

/// One face as read.
#[derive(Debug)]
pub(crate) struct RawFace {
    pub(crate) info: FaceInfo,
    pub(crate) points: RawPoints,
}

/// A parsed document.
#[derive(Debug)]
pub(crate) struct RawDocument {
    pub(crate) format: Format,
    pub(crate) faces: Vec<RawFace>,
    pub(crate) skipped: Vec<SkippedFace>,
    pub(crate) image: Option<ImageSize>,
    /// Pixel coordinates are 1-based (`.pts`).
    pub(crate) one_based: bool,
}

impl RawDocument {
    /// A document of one face and no image size.
    pub(crate) fn single(format: Format, points: RawPoints, one_based: bool) -> Self {
        Self {
            format,
            faces: vec![RawFace {
                info: FaceInfo {
                    points_in_file: points.len(),
                    ..FaceInfo::default()
                },
                points,
            }],
            skipped: Vec::new(),
            image: None,
            one_based,
        }
    }
}

/// An error about one face of a file of several.
pub(crate) fn in_face(
    origin: &Path,
    face: usize,
    line: Option<usize>,
    e: InputError,
) -> InputError {
    InputError::InFace {
        path: origin.to_path_buf(),
        face,
        line,
        problem: Box::new(e),
    }
}

/// Reads the 68 landmarks of one face from a file (any format of [`parse_landmarks`]).
///
/// # Errors
/// [`InputError::Io`], [`InputError::NotAFile`], [`InputError::TooLarge`]
/// (checked on the metadata before reading), and every error of [`parse_landmarks`].
pub fn read_landmarks(path: &Path) -> Result<Landmarks, InputError> {
    parse_landmarks(&read_limited(path)?, path)
}

/// Reads a configuration of any k ≥ 3 points, 2D or 3D, from a file.
///
/// # Errors
/// As [`read_landmarks`], with the checks of [`parse_configuration`].
pub fn read_configuration(path: &Path) -> Result<Configuration, InputError> {
    parse_configuration(&read_limited(path)?, path)
}

/// Parses the 68 landmarks of one face — the first of the file — with the
/// default [`ReadOptions`]; `origin` names the file in errors (and its
/// extension helps to pick the format, see the module documentation).
///
/// Accepted: every format of [`crate::parse_faces`] (JSON in its forms,
/// iBUG `.pts`, OpenFace CSV, plain text, MediaPipe meshes). 3D points
/// (`[x, y, z]` triples, 3-number `.pts` lines) are read with z ignored, as
/// 3D landmark detectors write the image-plane position in x, y.
/// Normalised coordinates are scaled with the file's image size, and refused
/// without one; use [`crate::parse_faces`] to give the size or to say what
/// the coordinates are.
///
/// # Errors
/// One [`InputError`] variant per cause: size, UTF-8, format, JSON syntax,
/// nesting, point structure, count (≠ 68), non-finite or absurd coordinates,
/// coincident or collinear points, image size, normalised coordinates
/// without a size, no face in the file.
pub fn parse_landmarks(bytes: &[u8], origin: &Path) -> Result<Landmarks, InputError> {
    parse_faces(bytes, origin, &ReadOptions::default())?
        .into_first()
        .map(|face| face.landmarks)
}

/// Parses a configuration of any k ≥ 3 points, planar or spatial (z kept);
/// the formats of [`parse_landmarks`], a flat array giving k = len / 2 planar
/// points, as written (no unit conversion, no MediaPipe mapping; `.pts`
/// coordinates shifted to 0-based). An `"image"` object, if present, is
/// validated and dropped. The file must hold one face.
///
/// # Errors
/// As [`parse_landmarks`], except that any k ≥ 3 is fine
/// ([`InputError::TooFewPoints`] below) and collinear points are accepted;
/// [`InputError::SeveralFaces`] for a file of several faces.
pub fn parse_configuration(bytes: &[u8], origin: &Path) -> Result<Configuration, InputError> {
    let doc = parse_document(bytes, origin)?;
    let shift = if doc.one_based { 1.0 } else { 0.0 };
    let count = doc.faces.len();
    let mut faces = doc.faces.into_iter();
    let (Some(face), None) = (faces.next(), faces.next()) else {
        return Err(if count == 0 {
            InputError::NoFaces {
                path: origin.to_path_buf(),
                skipped: doc.skipped.len(),
                reason: doc.skipped.first().map(|s| s.reason.clone()),
            }
        } else {
            InputError::SeveralFaces {
                path: origin.to_path_buf(),
                count,
            }
        });
    };
    match face.points {
        RawPoints::Planar(p) => {
            let p: Vec<[f64; 2]> = p.iter().map(|&[x, y]| [x - shift, y - shift]).collect();
            Configuration::from_planar(&p, origin)
        }
        RawPoints::Spatial(p) => {
            let p: Vec<[f64; 3]> = p
                .iter()
                .map(|&[x, y, z]| [x - shift, y - shift, z])
                .collect();
            Configuration::from_spatial(&p, origin)
        }
    }
}

pub(crate) fn parse_document(bytes: &[u8], origin: &Path) -> Result<RawDocument, InputError> {
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(InputError::TooLarge {
            path: origin.to_path_buf(),
            size: bytes.len() as u64,
            limit: MAX_INPUT_BYTES,
        });
    }
    const BOM: &[u8] = b"\xEF\xBB\xBF";
    let (skipped, body) = match bytes.strip_prefix(BOM) {
        Some(rest) => (BOM.len(), rest),
        None => (0, bytes),
    };
    let text = std::str::from_utf8(body).map_err(|e| InputError::InvalidUtf8 {
        path: origin.to_path_buf(),
        offset: skipped + e.valid_up_to(),
    })?;
    let start = text.trim_start();
    if start.is_empty() {
        return Err(InputError::Empty {
            path: origin.to_path_buf(),
        });
    }
    let doc = if start.starts_with(['[', '{']) {
        json::parse(text, origin)?
    } else if looks_like_pts_header(start) || has_extension(origin, "pts") {
        pts::parse(text, origin)?
    } else if has_extension(origin, "json") {
        // Let the JSON parser say what is wrong with a file that claims to be JSON.
        json::parse(text, origin)?
    } else if openface::looks_like(start) {
        openface::parse(text, origin)?
    } else if text::looks_like(start) {
        text::parse(text, origin)?
    } else if has_extension(origin, "csv") {
        openface::parse(text, origin)?
    } else if has_extension(origin, "txt") {
        text::parse(text, origin)?
    } else {
        return Err(InputError::UnknownFormat {
            path: origin.to_path_buf(),
        });
    };
    if let Some(size) = doc.image {
        crate::landmarks::check_image_size(size, origin)?;
    }
    Ok(doc)
}

fn looks_like_pts_header(start: &str) -> bool {
    let head = start.get(..8).unwrap_or(start);
    head.eq_ignore_ascii_case("version:")
        || head.eq_ignore_ascii_case("version ")
        || head.eq_ignore_ascii_case("n_points")
}

fn has_extension(path: &Path, extension: &str) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case(extension))
}

/// The file's bytes, refusing non-files and files over [`MAX_INPUT_BYTES`]
/// (by metadata first, then by a bounded read in case the file grows).
pub(crate) fn read_limited(path: &Path) -> Result<Vec<u8>, InputError> {
    let io = |source| InputError::Io {
        path: path.to_path_buf(),
        source,
    };
    // kfm's one bounded reader (also used for photos, template files, wheels).
    kfm_io::read_bounded(path, MAX_INPUT_BYTES, "a landmark file").map_err(|e| match e {
        kfm_io::IoError::NotAFile { .. } => InputError::NotAFile {
            path: path.to_path_buf(),
        },
        kfm_io::IoError::TooLarge { size, .. } => InputError::TooLarge {
            path: path.to_path_buf(),
            size,
            limit: MAX_INPUT_BYTES,
        },
        other => io(other.into_io()),
    })
}
