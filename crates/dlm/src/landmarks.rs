//! Validated point sets: the 68 landmarks of one image, and general configurations.

use crate::scheme::{OUTER_EYE_LEFT, OUTER_EYE_RIGHT};
use crate::{InputError, LANDMARK_COUNT};
use kendall_core::Point;
use std::path::Path;

/// Largest accepted coordinate magnitude, in pixels (or model units): no
/// image is 10⁷ pixels wide, so a larger value is a unit or parsing mistake.
pub const MAX_COORDINATE: f64 = 1e7;

/// The origin named in errors about points that did not come from a file.
pub const IN_MEMORY_ORIGIN: &str = "<points>";

/// Fewest points a general [`Configuration`] may have: with 2 points every
/// shape is the same, so Kendall distances start at 3.
pub const MIN_CONFIGURATION_POINTS: usize = 3;

/// Relative size below which all points count as coincident: the centred
/// Frobenius norm against `max(1, max |coordinate|)`.
const COINCIDENT_TOLERANCE: f64 = 1e-9;

/// Ratio of the second to the first singular value of the centred points
/// below which a planar point set counts as collinear. Float rounding of
/// exactly collinear input leaves ratios near 1e-8; real faces are near 0.5.
const COLLINEAR_TOLERANCE: f64 = 1e-6;

/// The size of the image the landmarks were detected in, in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct ImageSize {
    /// Width in pixels, ≥ 1.
    pub width: u32,
    /// Height in pixels, ≥ 1.
    pub height: u32,
}

/// The 68 iBUG landmarks of one face in one image, validated.
///
/// Coordinates are pixels, 0-based: (0, 0) is the centre of the top-left
/// pixel, x to the right, y down (a `.pts` file's 1-based coordinates have
/// been shifted by −1 on reading). Guaranteed: exactly 68 points, every
/// coordinate finite with |v| ≤ [`MAX_COORDINATE`], the points neither all
/// coincident nor all on one line, and the image size (when known) non-zero.
#[derive(Debug, Clone, PartialEq)]
pub struct Landmarks {
    points: [Point<2>; LANDMARK_COUNT],
    image_size: Option<ImageSize>,
}

impl Landmarks {
    /// Validates 68 points (and an optional image size); errors name [`IN_MEMORY_ORIGIN`].
    ///
    /// # Errors
    /// [`InputError::NonFinite`], [`InputError::OutOfRange`], [`InputError::Coincident`],
    /// [`InputError::Collinear`], [`InputError::ImageSizeZero`].
    pub fn try_new(
        points: [Point<2>; LANDMARK_COUNT],
        image_size: Option<ImageSize>,
    ) -> Result<Self, InputError> {
        Self::validated(points, image_size, Path::new(IN_MEMORY_ORIGIN))
    }

    /// Validates a slice of `[x, y]` pairs, which must hold exactly 68.
    ///
    /// # Errors
    /// [`InputError::WrongPointCount`] and the errors of [`Landmarks::try_new`].
    pub fn try_from_points(points: &[[f64; 2]]) -> Result<Self, InputError> {
        Self::from_pairs(points, None, Path::new(IN_MEMORY_ORIGIN))
    }

    pub(crate) fn from_pairs(
        points: &[[f64; 2]],
        image_size: Option<ImageSize>,
        origin: &Path,
    ) -> Result<Self, InputError> {
        let Ok(pairs) = <&[[f64; 2]; LANDMARK_COUNT]>::try_from(points) else {
            return Err(InputError::WrongPointCount {
                path: origin.to_path_buf(),
                found: points.len(),
                expected: LANDMARK_COUNT,
            });
        };
        Self::validated(pairs.map(Point::<2>::from), image_size, origin)
    }

    fn validated(
        points: [Point<2>; LANDMARK_COUNT],
        image_size: Option<ImageSize>,
        origin: &Path,
    ) -> Result<Self, InputError> {
        let pairs = points.map(|p| [p.x, p.y]);
        check_coordinates(&pairs, origin)?;
        check_not_coincident(&pairs, origin)?;
        if is_collinear(&pairs) {
            return Err(InputError::Collinear {
                path: origin.to_path_buf(),
                count: LANDMARK_COUNT,
            });
        }
        if let Some(size) = image_size {
            check_image_size(size, origin)?;
        }
        Ok(Self { points, image_size })
    }

    /// The same landmarks with the image size replaced.
    ///
    /// # Errors
    /// [`InputError::ImageSizeZero`] (naming [`IN_MEMORY_ORIGIN`]).
    pub fn try_with_image_size(self, image_size: Option<ImageSize>) -> Result<Self, InputError> {
        if let Some(size) = image_size {
            check_image_size(size, Path::new(IN_MEMORY_ORIGIN))?;
        }
        Ok(Self { image_size, ..self })
    }

    /// The 68 points, pixels, 0-based, in scheme order (see [`crate::scheme`]).
    #[must_use]
    pub fn points(&self) -> &[Point<2>; LANDMARK_COUNT] {
        &self.points
    }

    /// The points as `[x, y]` pairs.
    #[must_use]
    pub fn to_arrays(&self) -> [[f64; 2]; LANDMARK_COUNT] {
        self.points.map(|p| [p.x, p.y])
    }

    /// The image size, when the file gave one.
    #[must_use]
    pub fn image_size(&self) -> Option<ImageSize> {
        self.image_size
    }

    /// The outer inter-ocular distance ‖x₃₆ − x₄₅‖ in pixels, the 300-W
    /// normaliser of the NME. May be 0 for a degenerate (but valid) set.
    #[must_use]
    pub fn inter_ocular(&self) -> f64 {
        (self.points[OUTER_EYE_RIGHT] - self.points[OUTER_EYE_LEFT]).norm()
    }

    /// Whether the points look mirrored: the face's left and right swapped
    /// (x → −x of a face), as a selfie camera's preview or a flipped image
    /// shows it. No face seen from the front has this handedness, so a fit
    /// of it is a face seen from behind.
    ///
    /// The test is the orientation of the triangle (right eye, left eye,
    /// mouth), each the centre of its landmarks: in an image (y down) of an
    /// upright face the turn from the right eye's centre to the left eye's and
    /// on to the mouth's is clockwise on screen, whatever the in-plane
    /// rotation (a face upside down is not mirrored). The points count as
    /// mirrored when the mouth lies more than 30° on the wrong side of the
    /// eye line, so that noise on a profile view (eyes almost on top of one
    /// another) does not trip it.
    #[must_use]
    pub fn looks_mirrored(&self) -> bool {
        let centre = |r: std::ops::Range<usize>| {
            let n = r.len() as f64;
            let (x, y) = self.points[r]
                .iter()
                .fold((0.0, 0.0), |(x, y), p| (x + p.x, y + p.y));
            [x / n, y / n]
        };
        let right = centre(crate::scheme::Group::RightEye.range());
        let left = centre(crate::scheme::Group::LeftEye.range());
        let mouth = centre(
            crate::scheme::Group::OuterLips.range().start
                ..crate::scheme::Group::InnerLips.range().end,
        );
        let eyes = [left[0] - right[0], left[1] - right[1]];
        let down = [
            mouth[0] - 0.5 * (left[0] + right[0]),
            mouth[1] - 0.5 * (left[1] + right[1]),
        ];
        let cross = eyes[0] * down[1] - eyes[1] * down[0];
        let norms = eyes[0].hypot(eyes[1]) * down[0].hypot(down[1]);
        // sin of the angle from the eye line to the mouth: +1 for an upright
        // face, −1 for its mirror image; −0.5 is 30° past the eye line.
        norms > 0.0 && cross < -0.5 * norms
    }
}

/// k ≥ 3 points in the plane or in space, validated: the input of `kfm distance`.
///
/// The constructors of this crate guarantee finite coordinates with
/// |v| ≤ [`MAX_COORDINATE`] and points that do not all coincide. Collinear
/// points are accepted: a collinear configuration has a pre-shape and a
/// well-defined Kendall distance to any other (it is one point of shape
/// space like any other), so only [`Landmarks`], which must be a face, reject them.
#[derive(Debug, Clone, PartialEq)]
pub enum Configuration {
    /// Points in R².
    Planar(Vec<Point<2>>),
    /// Points in R³.
    Spatial(Vec<Point<3>>),
}

impl Configuration {
    /// Validates planar points; errors name [`IN_MEMORY_ORIGIN`].
    ///
    /// # Errors
    /// [`InputError::TooFewPoints`], [`InputError::NonFinite`],
    /// [`InputError::OutOfRange`], [`InputError::Coincident`].
    pub fn try_from_planar(points: &[[f64; 2]]) -> Result<Self, InputError> {
        Self::from_planar(points, Path::new(IN_MEMORY_ORIGIN))
    }

    /// Validates spatial points; errors name [`IN_MEMORY_ORIGIN`].
    ///
    /// # Errors
    /// As [`Configuration::try_from_planar`].
    pub fn try_from_spatial(points: &[[f64; 3]]) -> Result<Self, InputError> {
        Self::from_spatial(points, Path::new(IN_MEMORY_ORIGIN))
    }

    pub(crate) fn from_planar(points: &[[f64; 2]], origin: &Path) -> Result<Self, InputError> {
        check_configuration(points, origin)?;
        Ok(Self::Planar(
            points.iter().map(|&p| Point::<2>::from(p)).collect(),
        ))
    }

    pub(crate) fn from_spatial(points: &[[f64; 3]], origin: &Path) -> Result<Self, InputError> {
        check_configuration(points, origin)?;
        Ok(Self::Spatial(
            points.iter().map(|&p| Point::<3>::from(p)).collect(),
        ))
    }

    /// Number of points k.
    #[must_use]
    pub fn len(&self) -> usize {
        match self {
            Self::Planar(p) => p.len(),
            Self::Spatial(p) => p.len(),
        }
    }

    /// True when there are no points (never for a validated configuration).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The dimension m: 2 or 3.
    #[must_use]
    pub fn dimension(&self) -> usize {
        match self {
            Self::Planar(_) => 2,
            Self::Spatial(_) => 3,
        }
    }
}

impl From<&Landmarks> for Configuration {
    fn from(l: &Landmarks) -> Self {
        Self::Planar(l.points.to_vec())
    }
}

fn check_configuration<const N: usize>(
    points: &[[f64; N]],
    origin: &Path,
) -> Result<(), InputError> {
    if points.len() < MIN_CONFIGURATION_POINTS {
        return Err(InputError::TooFewPoints {
            path: origin.to_path_buf(),
            found: points.len(),
            needed: MIN_CONFIGURATION_POINTS,
        });
    }
    check_coordinates(points, origin)?;
    check_not_coincident(points, origin)
}

/// Every coordinate finite and at most [`MAX_COORDINATE`] in magnitude.
pub(crate) fn check_coordinates<const N: usize>(
    points: &[[f64; N]],
    origin: &Path,
) -> Result<(), InputError> {
    for (index, p) in points.iter().enumerate() {
        for (&value, axis) in p.iter().zip(['x', 'y', 'z']) {
            if !value.is_finite() {
                return Err(InputError::NonFinite {
                    path: origin.to_path_buf(),
                    index,
                    axis,
                });
            }
            if value.abs() > MAX_COORDINATE {
                return Err(InputError::OutOfRange {
                    path: origin.to_path_buf(),
                    index,
                    axis,
                    value,
                    limit: MAX_COORDINATE,
                });
            }
        }
    }
    Ok(())
}

/// The points (finite, non-empty) do not all coincide, to a relative tolerance.
fn check_not_coincident<const N: usize>(
    points: &[[f64; N]],
    origin: &Path,
) -> Result<(), InputError> {
    let k = points.len() as f64;
    let mut centroid = [0.0; N];
    let mut magnitude = 1.0_f64;
    for p in points {
        for d in 0..N {
            centroid[d] += p[d] / k;
            magnitude = magnitude.max(p[d].abs());
        }
    }
    let spread = points
        .iter()
        .map(|p| (0..N).map(|d| (p[d] - centroid[d]).powi(2)).sum::<f64>())
        .sum::<f64>()
        .sqrt();
    if spread > COINCIDENT_TOLERANCE * magnitude {
        Ok(())
    } else {
        Err(InputError::Coincident {
            path: origin.to_path_buf(),
            count: points.len(),
        })
    }
}

/// σ₂ ≤ tolerance · σ₁ for the singular values of the centred 2D points.
fn is_collinear(points: &[[f64; 2]]) -> bool {
    let k = points.len() as f64;
    let cx = points.iter().map(|p| p[0]).sum::<f64>() / k;
    let cy = points.iter().map(|p| p[1]).sum::<f64>() / k;
    let (mut a, mut b, mut d) = (0.0, 0.0, 0.0);
    for p in points {
        let (x, y) = (p[0] - cx, p[1] - cy);
        a += x * x;
        b += x * y;
        d += y * y;
    }
    // Eigenvalues of [[a, b], [b, d]]: λ₁ from the stable formula, λ₂ = det / λ₁.
    let l1 = 0.5 * (a + d + ((a - d).powi(2) + 4.0 * b * b).sqrt());
    if l1 <= 0.0 {
        return true;
    }
    let l2 = ((a * d - b * b) / l1).max(0.0);
    l2 <= COLLINEAR_TOLERANCE * COLLINEAR_TOLERANCE * l1
}

pub(crate) fn check_image_size(size: ImageSize, origin: &Path) -> Result<(), InputError> {
    if size.width == 0 || size.height == 0 {
        return Err(InputError::ImageSizeZero {
            path: origin.to_path_buf(),
            width: size.width,
            height: size.height,
        });
    }
    Ok(())
}
