//! The iBUG 68-point scheme, landmark file formats and the discrete landmark model.
//!
//! - [`scheme`]: the 68 points, their groups, names and left/right mirror map.
//! - [`read_landmarks`] / [`parse_landmarks`]: the 68 landmarks of one face
//!   from the files detectors write (JSON in several shapes — face_alignment's
//!   lists, `{"x", "y"}` points, MediaPipe meshes —, iBUG `.pts`, OpenFace 2.0
//!   CSV, `np.savetxt` text), validated into [`Landmarks`]; [`read_faces`] /
//!   [`parse_faces`]: every face of such a file with its metadata, with
//!   [`ReadOptions`] for the image size and the coordinate type (normalised
//!   coordinates are scaled to pixels, never taken as pixels);
//!   [`mediapipe`]: the 478 → 68 index table; [`read_configuration`] /
//!   [`parse_configuration`]: any k ≥ 3 points in 2D or 3D, for distances.
//!   Every rejection is a typed [`InputError`] naming the file and, where one
//!   is at fault, the point. No input panics.
//! - [`Dlm`]: the paper's discrete landmark model L_sr (Eqs. 11–14), in the
//!   paper's construction or Kendall's ([`DlmVariant`]).
//!
//! ```
//! use dlm::{Dlm, DlmVariant, parse_landmarks};
//! use std::path::Path;
//!
//! // 68 points of some face, as a detector might write them.
//! let points: Vec<[f64; 2]> = (0..68)
//!     .map(|i| {
//!         let t = i as f64 * 0.37;
//!         [320.0 + 80.0 * t.cos() + i as f64, 240.0 + 100.0 * t.sin()]
//!     })
//!     .collect();
//! let json = serde_json::json!({ "landmarks": points, "image": { "width": 640, "height": 480 } });
//! let landmarks = parse_landmarks(json.to_string().as_bytes(), Path::new("face.json"))?;
//! assert_eq!(landmarks.image_size().map(|s| s.width), Some(640));
//!
//! let a = Dlm::try_from_landmarks(&landmarks, DlmVariant::Paper)?;
//! assert!(a.distance(&a) == 0.0);
//!
//! let e = parse_landmarks(b"[[1, 2], [3, 4]]", Path::new("face.json")).unwrap_err();
//! assert_eq!(e.to_string(), "face.json: expected 68 points, found 2");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

mod dlm;
mod error;
pub mod face_recognition;
mod faces;
mod input;
pub mod json;
mod landmarks;
pub mod mediapipe;
mod openface;
pub mod pts;
pub mod scheme;
mod text;
mod variant;

pub use dlm::{Dlm, Dlm2, Dlm3};
pub use error::{DlmError, InputError};
pub use faces::{
    Coordinates, Face, FaceInfo, Faces, Format, NORMALISED_RANGE, PointArray, ReadOptions,
    SkippedFace, face_from_points, parse_faces, read_faces,
};
pub use input::{
    MAX_INPUT_BYTES, parse_configuration, parse_landmarks, read_configuration, read_landmarks,
};
pub use landmarks::{
    Configuration, IN_MEMORY_ORIGIN, ImageSize, Landmarks, MAX_COORDINATE, MIN_CONFIGURATION_POINTS,
};
pub use variant::{DlmVariant, ParseVariantError};

/// Number of landmarks in the iBUG 68-point scheme.
pub const LANDMARK_COUNT: usize = 68;
