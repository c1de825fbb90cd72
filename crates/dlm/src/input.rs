//! Reading landmark files: size limit, text decoding, format detection.
//!
//! The format is chosen by content: text starting with `[` or `{`, or any
//! text in a file named `*.json`, is JSON (see [`crate::json`]); text starting with a `version:` or `n_points:`
//! header, or any text in a file named `*.pts`, is iBUG `.pts` (see
//! [`crate::pts`]). A UTF-8 byte-order mark is skipped.

use crate::landmarks::check_coordinates;
use crate::{Configuration, ImageSize, InputError, LANDMARK_COUNT, Landmarks, json, pts};
use std::path::Path;

/// Largest landmark file accepted, in bytes (16 MiB; a 68-point file is about 2 KiB).
pub const MAX_INPUT_BYTES: u64 = 16 << 20;

/// Points as read, before the count and value checks.
#[derive(Debug)]
pub(crate) enum RawPoints {
    Planar(Vec<[f64; 2]>),
    Spatial(Vec<[f64; 3]>),
}

/// A parsed document.
#[derive(Debug)]
pub(crate) struct RawDocument {
    pub(crate) points: RawPoints,
    pub(crate) image: Option<ImageSize>,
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

/// Parses the 68 landmarks of one face; `origin` names the file in errors
/// (and a `.pts` extension selects that format for text without a header).
///
/// Accepted: the JSON forms of [`crate::json`] and iBUG `.pts`. 3D points
/// (`[x, y, z]` triples, 3-number `.pts` lines) are read with z ignored, as
/// 3D landmark detectors write the image-plane position in x, y.
///
/// # Errors
/// One [`InputError`] variant per cause: size, UTF-8, format, JSON syntax,
/// nesting, point structure, count (≠ 68), non-finite or absurd coordinates,
/// coincident or collinear points, image size.
pub fn parse_landmarks(bytes: &[u8], origin: &Path) -> Result<Landmarks, InputError> {
    let doc = parse_document(bytes, origin)?;
    let pairs: Vec<[f64; 2]> = match doc.points {
        RawPoints::Planar(p) => p,
        RawPoints::Spatial(p) => {
            if p.len() != LANDMARK_COUNT {
                return Err(InputError::WrongPointCount {
                    path: origin.to_path_buf(),
                    found: p.len(),
                    expected: LANDMARK_COUNT,
                });
            }
            // z is dropped, but a garbage z still marks a broken file.
            check_coordinates(&p, origin)?;
            p.iter().map(|&[x, y, _]| [x, y]).collect()
        }
    };
    Landmarks::from_pairs(&pairs, doc.image, origin)
}

/// Parses a configuration of any k ≥ 3 points, planar or spatial (z kept);
/// the formats of [`parse_landmarks`], a flat array giving k = len / 2 planar points.
/// An `"image"` object, if present, is validated and dropped.
///
/// # Errors
/// As [`parse_landmarks`], except that any k ≥ 3 is fine
/// ([`InputError::TooFewPoints`] below) and collinear points are accepted.
pub fn parse_configuration(bytes: &[u8], origin: &Path) -> Result<Configuration, InputError> {
    let doc = parse_document(bytes, origin)?;
    match doc.points {
        RawPoints::Planar(p) => Configuration::from_planar(&p, origin),
        RawPoints::Spatial(p) => Configuration::from_spatial(&p, origin),
    }
}

fn parse_document(bytes: &[u8], origin: &Path) -> Result<RawDocument, InputError> {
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
fn read_limited(path: &Path) -> Result<Vec<u8>, InputError> {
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
