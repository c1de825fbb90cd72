//! Every face of a landmark file, with its metadata, in pixels.

use crate::input::{RawDocument, RawPoints, in_face, parse_document, read_limited};
use crate::landmarks::{check_coordinates, check_image_size};
use crate::{ImageSize, InputError, LANDMARK_COUNT, Landmarks, mediapipe};
use std::path::{Path, PathBuf};

/// The range that every x and y of a file must lie in for
/// [`Coordinates::Auto`] to take the file as normalised: [0, 1] with a margin
/// of half the image, for faces that run over the border (MediaPipe then
/// writes values slightly outside [0, 1]). No detector finds a face whose
/// landmarks all fit in a 2×2-pixel box, so no pixel file is mistaken.
pub const NORMALISED_RANGE: (f64, f64) = (-0.5, 1.5);

/// What the coordinates of a file are.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub enum Coordinates {
    /// Decide from the values: normalised when every x and y lies in
    /// [`NORMALISED_RANGE`], pixels otherwise.
    #[default]
    Auto,
    /// Pixels, whatever the values (for synthetic point sets that are small).
    Pixels,
    /// Normalised by the image size, whatever the values (x by the width, y
    /// by the height, (0, 0) the top-left corner of the image, (1, 1) the
    /// bottom-right one), as MediaPipe writes them.
    Normalised,
}

/// How to read a landmark file.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct ReadOptions {
    /// The size of the image the landmarks belong to, when the caller knows
    /// it (from the photo, or given by the user). Normalised coordinates are
    /// scaled with it in preference to the file's `"image"`; for pixel
    /// coordinates the file's own size, when it has one, is the one kept in
    /// [`Landmarks::image_size`] (so the caller can compare it with its photo).
    pub image_size: Option<ImageSize>,
    /// What the coordinates are.
    pub coordinates: Coordinates,
}

impl ReadOptions {
    /// The same options with the image size set.
    #[must_use]
    pub fn with_image_size(self, image_size: Option<ImageSize>) -> Self {
        Self { image_size, ..self }
    }

    /// The same options with the coordinate type set.
    #[must_use]
    pub fn with_coordinates(self, coordinates: Coordinates) -> Self {
        Self {
            coordinates,
            ..self
        }
    }
}

/// The format a file was read as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    /// JSON (see [`crate::json`]).
    Json,
    /// iBUG `.pts` (see [`crate::pts`]).
    Pts,
    /// OpenFace 2.0 CSV, one face per row.
    OpenFaceCsv,
    /// Plain text of one point per line (`np.savetxt`).
    Text,
}

impl Format {
    /// A short name: `json`, `pts`, `openface_csv`, `text`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Json => "json",
            Self::Pts => "pts",
            Self::OpenFaceCsv => "openface_csv",
            Self::Text => "text",
        }
    }
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Where a face is in its file, and what the file says about it.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
#[non_exhaustive]
pub struct FaceInfo {
    /// 0-based position among the faces of the file (skipped ones included:
    /// for a CSV file, the data row), in file order.
    pub index: usize,
    /// 1-based line of the face's row (CSV files).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub line: Option<usize>,
    /// OpenFace's `frame` (1-based video frame).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frame: Option<u64>,
    /// OpenFace's `face_id` (`face` for single images).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub face_id: Option<u64>,
    /// OpenFace's `timestamp`, in seconds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timestamp: Option<f64>,
    /// OpenFace's landmark `confidence`, in [0, 1].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub confidence: Option<f64>,
    /// OpenFace's `success`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub success: Option<bool>,
    /// Points the file gives for this face: 68, or 468/478 for a MediaPipe
    /// mesh (mapped to 68 with [`mediapipe::TO_IBUG`]).
    pub points_in_file: usize,
}

/// One face of a file: its 68 landmarks in pixels and where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Face {
    /// Position and metadata.
    pub info: FaceInfo,
    /// The 68 landmarks, 0-based pixels.
    pub landmarks: Landmarks,
}

/// A face the file lists but gives no landmarks for (an OpenFace row with
/// `success` 0): reported, not an error.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SkippedFace {
    /// Position and metadata.
    #[serde(flatten)]
    pub info: FaceInfo,
    /// Why it was skipped.
    pub reason: String,
}

/// Every face of a landmark file, in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct Faces {
    /// The file.
    pub path: PathBuf,
    /// The format it was read as.
    pub format: Format,
    /// The faces read, in file order.
    pub faces: Vec<Face>,
    /// The faces listed but skipped, in file order.
    pub skipped: Vec<SkippedFace>,
    /// Whether the coordinates were normalised and scaled to pixels.
    pub normalised: bool,
}

impl Faces {
    /// The number of faces read.
    #[must_use]
    pub fn len(&self) -> usize {
        self.faces.len()
    }

    /// True when no face was read (all skipped, or an empty CSV).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.faces.is_empty()
    }

    /// The first face.
    ///
    /// # Errors
    /// [`InputError::NoFaces`] when there is none.
    pub fn into_first(self) -> Result<Face, InputError> {
        let Self {
            path,
            faces,
            skipped,
            ..
        } = self;
        faces.into_iter().next().ok_or_else(|| InputError::NoFaces {
            path,
            skipped: skipped.len(),
            reason: skipped.first().map(|s| s.reason.clone()),
        })
    }

    /// The face whose [`FaceInfo::index`] is `index`.
    ///
    /// # Errors
    /// [`InputError::NoSuchFace`] when the file has no such face, or skipped it.
    pub fn get(&self, index: usize) -> Result<&Face, InputError> {
        if let Some(face) = self.faces.iter().find(|f| f.info.index == index) {
            return Ok(face);
        }
        let problem = match self.skipped.iter().find(|s| s.info.index == index) {
            Some(s) => format!("it was skipped: {}", s.reason),
            None => {
                let listed = self.faces.len() + self.skipped.len();
                match listed {
                    0 => "the file holds no face".to_owned(),
                    1 => "the file holds one face, face 0".to_owned(),
                    n => format!("the file holds {n} faces, 0 to {}", n - 1),
                }
            }
        };
        Err(InputError::NoSuchFace {
            path: self.path.clone(),
            index,
            problem,
        })
    }
}

/// Reads every face of a landmark file (any format of [`parse_faces`]).
///
/// # Errors
/// [`InputError::Io`], [`InputError::NotAFile`], [`InputError::TooLarge`]
/// and every error of [`parse_faces`].
pub fn read_faces(path: &Path, options: &ReadOptions) -> Result<Faces, InputError> {
    parse_faces(&read_limited(path)?, path, options)
}

/// Parses every face of a landmark file; `origin` names the file in errors
/// (and its extension helps to pick the format, see [`crate::read_landmarks`]).
///
/// Formats: JSON ([`crate::json`]: point arrays, point objects, lists of
/// faces), iBUG `.pts`, OpenFace 2.0 CSV, plain text (`np.savetxt`). A face
/// has 68 points, or 468/478 for a MediaPipe mesh, which is mapped to the 68
/// with [`mediapipe::TO_IBUG`]; z coordinates are read and dropped.
///
/// Units, per [`ReadOptions::coordinates`]: normalised coordinates are
/// scaled to 0-based pixels, x ↦ x·W − ½, y ↦ y·H − ½ (normalised (0, 0)
/// is the image's top-left corner, pixel (0, 0) the centre of its top-left
/// pixel), with the caller's image size or else the file's; without either
/// they are refused ([`InputError::NormalisedWithoutSize`]), never taken as
/// pixels. `.pts` pixels are shifted from 1-based to 0-based.
///
/// In a file of several faces (or any CSV), an error about one face is
/// [`InputError::InFace`], naming the face and its line.
///
/// # Errors
/// Those of [`crate::parse_landmarks`] for each face, and
/// [`InputError::NormalisedWithoutSize`], [`InputError::Csv`],
/// [`InputError::Text`], [`InputError::InFace`], [`InputError::ImageSizeZero`]
/// (for a zero caller-given size).
pub fn parse_faces(
    bytes: &[u8],
    origin: &Path,
    options: &ReadOptions,
) -> Result<Faces, InputError> {
    if let Some(size) = options.image_size {
        check_image_size(size, origin)?;
    }
    let doc = parse_document(bytes, origin)?;
    faces_from_document(doc, origin, options)
}

/// The points of one face held in memory (a numpy array, a detector's
/// return value): 68 points, or a MediaPipe mesh of 468/478.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PointArray<'a> {
    /// `[x, y]` per point.
    Planar(&'a [[f64; 2]]),
    /// `[x, y, z]` per point: z is checked (finite, in range) and dropped.
    Spatial(&'a [[f64; 3]]),
}

/// The face of points already in memory, read as [`parse_faces`] reads one
/// face of a file: a MediaPipe mesh is mapped to the 68 with
/// [`mediapipe::TO_IBUG`], and [`ReadOptions`] say what the coordinates are
/// (normalised ones are scaled to pixels with `options.image_size`, or
/// refused without it). Errors name [`crate::IN_MEMORY_ORIGIN`].
///
/// # Errors
/// [`InputError::WrongPointCount`], [`InputError::NormalisedWithoutSize`],
/// [`InputError::ImageSizeZero`] and the errors of [`Landmarks::try_new`].
pub fn face_from_points(points: PointArray<'_>, options: &ReadOptions) -> Result<Face, InputError> {
    let origin = Path::new(crate::IN_MEMORY_ORIGIN);
    if let Some(size) = options.image_size {
        check_image_size(size, origin)?;
    }
    let points = match points {
        PointArray::Planar(p) => RawPoints::Planar(p.to_vec()),
        PointArray::Spatial(p) => RawPoints::Spatial(p.to_vec()),
    };
    let doc = RawDocument::single(Format::Json, points, false);
    faces_from_document(doc, origin, options)?.into_first()
}

fn faces_from_document(
    doc: RawDocument,
    origin: &Path,
    options: &ReadOptions,
) -> Result<Faces, InputError> {
    let RawDocument {
        format,
        faces: raw_faces,
        skipped,
        image,
        one_based,
    } = doc;
    let several = format == Format::OpenFaceCsv || raw_faces.len() > 1;
    let context = |info: &crate::FaceInfo, e: InputError| {
        if several {
            in_face(origin, info.index, info.line, e)
        } else {
            e
        }
    };
    // The points as written, counted and checked, meshes reduced to 68.
    let mut written = Vec::with_capacity(raw_faces.len());
    let mut in_range = true;
    for face in &raw_faces {
        let points = sixty_eight(&face.points, origin).map_err(|e| context(&face.info, e))?;
        in_range &= face.points.planar_iter().all(|[x, y]| {
            let (lo, hi) = NORMALISED_RANGE;
            (lo..=hi).contains(&x) && (lo..=hi).contains(&y)
        });
        written.push(points);
    }
    let normalised = match options.coordinates {
        Coordinates::Pixels => false,
        Coordinates::Normalised => true,
        Coordinates::Auto => in_range && !written.is_empty(),
    };
    let (scale, image) = if normalised {
        let Some(size) = options.image_size.or(image) else {
            return Err(InputError::NormalisedWithoutSize {
                path: origin.to_path_buf(),
                why: if options.coordinates == Coordinates::Normalised {
                    "as the caller said"
                } else {
                    "every x and y lies within [-0.5, 1.5]"
                },
            });
        };
        (Some(size), Some(size))
    } else {
        (None, image.or(options.image_size))
    };
    let mut faces = Vec::with_capacity(written.len());
    for (face, points) in raw_faces.into_iter().zip(written) {
        let pixels: Vec<[f64; 2]> = match scale {
            Some(size) => {
                let (w, h) = (f64::from(size.width), f64::from(size.height));
                points
                    .iter()
                    .map(|&[x, y]| [x * w - 0.5, y * h - 0.5])
                    .collect()
            }
            None if one_based => points.iter().map(|&[x, y]| [x - 1.0, y - 1.0]).collect(),
            None => points,
        };
        let landmarks =
            Landmarks::from_pairs(&pixels, image, origin).map_err(|e| context(&face.info, e))?;
        faces.push(crate::Face {
            info: face.info,
            landmarks,
        });
    }
    Ok(Faces {
        path: origin.to_path_buf(),
        format,
        faces,
        skipped,
        normalised,
    })
}

/// The 68 planar points of a face as written: 68 points, or a MediaPipe mesh
/// reduced to 68; every coordinate (z included) finite and in range.
fn sixty_eight(points: &RawPoints, origin: &Path) -> Result<Vec<[f64; 2]>, InputError> {
    let n = points.len();
    if n != LANDMARK_COUNT && !mediapipe::is_mesh(n) {
        return Err(InputError::WrongPointCount {
            path: origin.to_path_buf(),
            found: n,
            expected: LANDMARK_COUNT,
        });
    }
    let planar: Vec<[f64; 2]> = match points {
        RawPoints::Planar(p) => {
            check_coordinates(p, origin)?;
            p.clone()
        }
        RawPoints::Spatial(p) => {
            // z is dropped, but a garbage z still marks a broken file.
            check_coordinates(p, origin)?;
            p.iter().map(|&[x, y, _]| [x, y]).collect()
        }
    };
    Ok(match mediapipe::try_to_ibug(&planar) {
        Some(picked) if n != LANDMARK_COUNT => picked.to_vec(),
        _ => planar,
    })
}
