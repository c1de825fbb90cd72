//! Errors of landmark input and of DLM construction.

use crate::DlmVariant;
use std::path::{Path, PathBuf};

/// Why a landmark file (or an in-memory point list) was rejected.
///
/// Every variant carries the origin (the file name, or `<points>` for
/// [`Landmarks::try_from_points`](crate::Landmarks::try_from_points)) and its
/// message starts with it; where one point is at fault the message names its
/// 0-based index.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum InputError {
    /// The file could not be opened or read (missing, no permission, ...).
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The path names a directory or another non-regular file.
    #[error("{}: not a regular file", path.display())]
    NotAFile {
        /// The path.
        path: PathBuf,
    },
    /// The file is larger than [`MAX_INPUT_BYTES`](crate::MAX_INPUT_BYTES).
    #[error("{}: {size} bytes, more than the {limit}-byte limit for a landmark file", path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size in bytes (at least; reading stops past the limit).
        size: u64,
        /// The limit.
        limit: u64,
    },
    /// The file is empty or only white space.
    #[error("{}: the file is empty", path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The bytes are not UTF-8 text.
    #[error("{}: not UTF-8 text (invalid byte at offset {offset})", path.display())]
    InvalidUtf8 {
        /// The file.
        path: PathBuf,
        /// Byte offset of the first invalid byte.
        offset: usize,
    },
    /// The text is in none of the accepted formats.
    #[error(
        "{}: unknown format: expected JSON (an array of points or an object with \"landmarks\"), \
         an iBUG .pts file (\"version: 1\" header), an OpenFace CSV (x_0 … y_67 columns) \
         or plain text of one \"x y\" point a line (at least 3)",
        path.display()
    )]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },
    /// The text is not valid JSON.
    #[error("{}: invalid JSON at line {line}, column {column}: {message}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What the JSON parser found wrong.
        message: String,
    },
    /// Arrays or objects are nested deeper than the format needs.
    #[error("{}: {what} is nested deeper than a landmark file needs", path.display())]
    TooDeep {
        /// The file.
        path: PathBuf,
        /// Where: "point 3", "the document (depth 40, limit 32)", ...
        what: String,
    },
    /// The JSON document is valid but not of a landmark shape (wrong root
    /// type, `"landmarks"` missing or not an array).
    #[error("{}: {problem}", path.display())]
    UnexpectedJson {
        /// The file.
        path: PathBuf,
        /// What was expected and what was found.
        problem: String,
    },
    /// A point is not an array of 2 or 3 numbers.
    #[error("{}: point {index} is not an array of 2 or 3 numbers: {problem}", path.display())]
    NotAPoint {
        /// The file.
        path: PathBuf,
        /// 0-based index of the point.
        index: usize,
        /// What it is instead.
        problem: String,
    },
    /// A flat array of coordinates holds something that is not a number.
    #[error(
        "{}: value {position} of the flat coordinate array (point {index}) is {found}, not a number",
        path.display()
    )]
    NotANumber {
        /// The file.
        path: PathBuf,
        /// 0-based position in the flat array.
        position: usize,
        /// The point it belongs to (`position / 2`).
        index: usize,
        /// The JSON type found.
        found: &'static str,
    },
    /// Some points are 2D and others 3D.
    #[error(
        "{}: point {index} has {found} coordinates but point 0 has {expected}: mixed 2D and 3D points",
        path.display()
    )]
    MixedDimensions {
        /// The file.
        path: PathBuf,
        /// 0-based index of the first point that differs from point 0.
        index: usize,
        /// Coordinates of point 0.
        expected: usize,
        /// Coordinates of this point.
        found: usize,
    },
    /// A flat coordinate array of odd length cannot be read as `[x, y]` pairs.
    #[error("{}: a flat coordinate array needs an even number of values, found {len}", path.display())]
    OddFlatLength {
        /// The file.
        path: PathBuf,
        /// Its length.
        len: usize,
    },
    /// Not the 68 points of the iBUG scheme.
    #[error("{}: expected {expected} points, found {found}", path.display())]
    WrongPointCount {
        /// The file.
        path: PathBuf,
        /// Points found (for a `.pts` file: its `n_points` header).
        found: usize,
        /// Points expected.
        expected: usize,
    },
    /// Fewer points than any shape needs (a general configuration needs 3).
    #[error("{}: a configuration needs at least {needed} points, found {found}", path.display())]
    TooFewPoints {
        /// The file.
        path: PathBuf,
        /// Points found.
        found: usize,
        /// Points needed.
        needed: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("{}: point {index} has a non-finite {axis} coordinate", path.display())]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// 0-based index of the point.
        index: usize,
        /// `'x'`, `'y'` or `'z'`.
        axis: char,
    },
    /// A coordinate is larger in magnitude than
    /// [`MAX_COORDINATE`](crate::MAX_COORDINATE): no image is that large.
    #[error("{}: point {index} has an absurd {axis} coordinate {value:e} (|v| > {limit:e})", path.display())]
    OutOfRange {
        /// The file.
        path: PathBuf,
        /// 0-based index of the point.
        index: usize,
        /// `'x'`, `'y'` or `'z'`.
        axis: char,
        /// The value.
        value: f64,
        /// The limit.
        limit: f64,
    },
    /// All points coincide: the configuration has no size and no shape.
    #[error("{}: all {count} points coincide", path.display())]
    Coincident {
        /// The file.
        path: PathBuf,
        /// Number of points.
        count: usize,
    },
    /// All 68 landmarks lie on one line: not a face.
    #[error("{}: all {count} points lie on one line", path.display())]
    Collinear {
        /// The file.
        path: PathBuf,
        /// Number of points.
        count: usize,
    },
    /// The `"image"` object is malformed.
    #[error("{}: \"image\" {problem}", path.display())]
    InvalidImage {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        problem: String,
    },
    /// The image width or height is zero.
    #[error("{}: the image size {width}×{height} is zero", path.display())]
    ImageSizeZero {
        /// The file.
        path: PathBuf,
        /// Width given.
        width: u32,
        /// Height given.
        height: u32,
    },
    /// A `.pts` file does not follow the iBUG syntax.
    #[error("{}: line {line}: {problem}", path.display())]
    Pts {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        problem: String,
    },
    /// A plain-text point list does not follow its syntax.
    #[error("{}: line {line}: {problem}", path.display())]
    Text {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        problem: String,
    },
    /// An OpenFace CSV file does not follow its syntax (no landmark columns,
    /// a row of the wrong length, a field that is not a number).
    #[error("{}: line {line}: {problem}", path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        problem: String,
    },
    /// One face of a file of several (or a CSV row) is invalid.
    #[error("{}: face {face}{}: {}", path.display(), line_suffix(*line), problem.detail())]
    InFace {
        /// The file.
        path: PathBuf,
        /// 0-based index of the face in the file.
        face: usize,
        /// 1-based line of its row (CSV files).
        line: Option<usize>,
        /// What is wrong with it (its path is the file's too).
        problem: Box<InputError>,
    },
    /// The file lists no face with landmarks (an empty OpenFace CSV, or
    /// every row skipped).
    #[error("{}: no face in the file{}", path.display(), skipped_suffix(*skipped, reason.as_deref()))]
    NoFaces {
        /// The file.
        path: PathBuf,
        /// Faces listed but skipped.
        skipped: usize,
        /// Why the first of them was skipped.
        reason: Option<String>,
    },
    /// A face was asked for by index that the file does not hold, or skipped.
    #[error("{}: no face {index}: {problem}", path.display())]
    NoSuchFace {
        /// The file.
        path: PathBuf,
        /// The 0-based index asked for.
        index: usize,
        /// What the file holds instead.
        problem: String,
    },
    /// The file holds several faces where one point set is expected.
    #[error("{}: the file holds {count} faces, expected one point set", path.display())]
    SeveralFaces {
        /// The file.
        path: PathBuf,
        /// Faces in the file.
        count: usize,
    },
    /// The coordinates are normalised to the image size, and no size is
    /// known to turn them into pixels.
    #[error(
        "{}: the coordinates are normalised to [0, 1] ({why}), not pixels, and no image size is \
         known to scale them: add \"image\": {{\"width\": W, \"height\": H}} to the file or \
         give the image size (kfm: --image PHOTO or --image-size WxH); if they really are \
         pixels, say so (kfm: --pixels)",
        path.display()
    )]
    NormalisedWithoutSize {
        /// The file.
        path: PathBuf,
        /// Why they count as normalised.
        why: &'static str,
    },
    /// A `.pts` file lists a different number of points than its `n_points` header.
    #[error("{}: the header says n_points: {header} but {listed} points are listed", path.display())]
    PtsCount {
        /// The file.
        path: PathBuf,
        /// The header's count.
        header: usize,
        /// Points listed between the braces.
        listed: usize,
    },
}

impl InputError {
    /// The file (or `<points>`) the error is about.
    #[must_use]
    pub fn path(&self) -> &Path {
        match self {
            InputError::Io { path, .. }
            | InputError::NotAFile { path }
            | InputError::TooLarge { path, .. }
            | InputError::Empty { path }
            | InputError::InvalidUtf8 { path, .. }
            | InputError::UnknownFormat { path }
            | InputError::Json { path, .. }
            | InputError::TooDeep { path, .. }
            | InputError::UnexpectedJson { path, .. }
            | InputError::NotAPoint { path, .. }
            | InputError::NotANumber { path, .. }
            | InputError::MixedDimensions { path, .. }
            | InputError::OddFlatLength { path, .. }
            | InputError::WrongPointCount { path, .. }
            | InputError::TooFewPoints { path, .. }
            | InputError::NonFinite { path, .. }
            | InputError::OutOfRange { path, .. }
            | InputError::Coincident { path, .. }
            | InputError::Collinear { path, .. }
            | InputError::InvalidImage { path, .. }
            | InputError::ImageSizeZero { path, .. }
            | InputError::Pts { path, .. }
            | InputError::PtsCount { path, .. }
            | InputError::Text { path, .. }
            | InputError::Csv { path, .. }
            | InputError::InFace { path, .. }
            | InputError::NoFaces { path, .. }
            | InputError::NoSuchFace { path, .. }
            | InputError::SeveralFaces { path, .. }
            | InputError::NormalisedWithoutSize { path, .. } => path,
        }
    }

    /// The 0-based index of the point at fault, when one is.
    #[must_use]
    pub fn point_index(&self) -> Option<usize> {
        match self {
            InputError::NotAPoint { index, .. }
            | InputError::NotANumber { index, .. }
            | InputError::MixedDimensions { index, .. }
            | InputError::NonFinite { index, .. }
            | InputError::OutOfRange { index, .. } => Some(*index),
            InputError::InFace { problem, .. } => problem.point_index(),
            _ => None,
        }
    }

    /// The 0-based index of the face at fault, in a file of several faces.
    #[must_use]
    pub fn face_index(&self) -> Option<usize> {
        match self {
            InputError::InFace { face, .. } => Some(*face),
            InputError::NoSuchFace { index, .. } => Some(*index),
            _ => None,
        }
    }

    /// The message without the leading file name (every message starts with
    /// `"{path}: "`).
    #[must_use]
    pub fn detail(&self) -> String {
        let full = self.to_string();
        let prefix = format!("{}: ", self.path().display());
        match full.strip_prefix(&prefix) {
            Some(rest) => rest.to_owned(),
            None => full,
        }
    }
}

fn line_suffix(line: Option<usize>) -> String {
    line.map(|l| format!(" (line {l})")).unwrap_or_default()
}

fn skipped_suffix(skipped: usize, reason: Option<&str>) -> String {
    match (skipped, reason) {
        (0, _) => String::new(),
        (n, Some(reason)) => format!(" ({n} skipped: {reason})"),
        (n, None) => format!(" ({n} skipped)"),
    }
}

/// Why a DLM could not be built or compared.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DlmError {
    /// The paper variant needs the 68 iBUG points (its benchmark and nose
    /// frame are named landmarks); the Kendall variant needs at least 3.
    #[error("the {variant} DLM needs {expected} points, got {got}")]
    WrongPointCount {
        /// The variant asked for.
        variant: DlmVariant,
        /// Points needed (exactly for `paper`, at least for `kendall`).
        expected: usize,
        /// Points given.
        got: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("point {index} has a non-finite coordinate")]
    NonFinite {
        /// 0-based index of the point.
        index: usize,
    },
    /// The configuration has zero size (all points at the benchmark, or all coincident).
    #[error("the configuration has zero size")]
    ZeroSize,
    /// The nose frame of the paper variant is undefined.
    #[error("degenerate nose frame: {0}")]
    DegenerateNoseFrame(&'static str),
    /// Two DLMs of different variants cannot be compared.
    #[error("cannot compare a {left} DLM with a {right} DLM")]
    VariantMismatch {
        /// Variant of the first.
        left: DlmVariant,
        /// Variant of the second.
        right: DlmVariant,
    },
    /// Two DLMs with different point counts cannot be compared.
    #[error("cannot compare DLMs of {left} and {right} points")]
    PointCountMismatch {
        /// Points of the first.
        left: usize,
        /// Points of the second.
        right: usize,
    },
}
