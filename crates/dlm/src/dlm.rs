//! The discrete landmark model L_sr (Section 4, Eqs. 11–14); see [`Dlm`].

use crate::scheme::{NOSE_BRIDGE_TOP, NOSE_TIP, NOSE_WING_LEFT, NOSE_WING_RIGHT};
use crate::{DlmError, DlmVariant, LANDMARK_COUNT};
use kendall_core::{KendallError, Point, PreShape};

/// Relative size (to the largest |coordinate| of the input) below which a
/// configuration counts as a single point.
const ZERO_SIZE_RELATIVE: f64 = 1e-12;

/// Length of a nose-frame axis, in units of the largest |v_i| coordinate,
/// below which the axis counts as undefined.
const FRAME_TOLERANCE: f64 = 1e-9;

/// A discrete landmark model L_sr in R^M (M = 2 from an image, M = 3 from a model).
///
/// The points keep the input order (the iBUG scheme for 68 points).
///
/// Two constructions:
///
/// # `paper` (Eqs. 11–14)
///
/// For the 68 landmarks x₀ … x₆₇ (2D from an image, 3D from a model):
///
/// ```text
/// (11)  v_i  = x_i − B,            B = x₃₀ (the nose tip, the paper's benchmark)
/// (12)  v'_i = v_i / s,            s = Σ_i ‖v_i‖          (so Σ_i ‖v'_i‖ = 1)
/// (13)  L_sr = { T v'_i },         T the rotation into the nose frame
/// (14)  d(a, b) = arccos(â · b̂),   â = L_sr(a) / ‖L_sr(a)‖_F
/// ```
///
/// The nose frame (the paper's Fig. 2) is built from the bridge P1 → P2 =
/// x₂₇ → x₃₀ and, in 3D, the nose wings N1 → N2 = x₃₁ → x₃₅:
///
/// - e_y = (x₃₀ − x₂₇) / ‖·‖: +y points *down the nose*, from the bridge top to the tip;
/// - 2D: e_x = e_y rotated by −90°, (e_y.y, −e_y.x), so (e_x, e_y) is a proper
///   rotation of the image axes. An upright face in an image (x right, y down)
///   has e_y ≈ (0, 1), e_x ≈ (1, 0): T is near the identity and the DLM keeps the
///   image's orientation;
/// - 3D: e_x = the part of x₃₅ − x₃₁ orthogonal to e_y (Gram–Schmidt, the bridge
///   first), normalised: +x points from the subject's right wing to the left one;
///   e_z = e_x × e_y, so (e_x, e_y, e_z) is right-handed. For a head in the
///   template frame (+y up, +z out of the face, +x to the subject's left) this
///   is the camera-like frame x right, y down, z into the face. When the four
///   nose points lie in a plane parallel to the image (a frontal head), dropping
///   z of the 3D DLM gives the 2D DLM of its orthographic image up to scale;
///   otherwise the two frames differ by the tilt of the nose.
///
/// T(v) = (v·e_x, v·e_y[, v·e_z]). Because the frame is made of the points
/// themselves, the paper DLM is invariant to translation, scale and any
/// rotation of the input (in 3D any rotation in SO(3); in 2D any in SO(2)).
///
/// Eq. 14 needs unit vectors for the arccos to be a distance, and Σ‖v'_i‖ = 1
/// does not make ‖L_sr‖_F = 1, so both DLMs are normalised (Frobenius) first.
/// The arccos is evaluated in the chord form 2·asin(½‖â − b̂‖_F), exact near 0
/// where arccos(1 − ε) loses half the digits. The result lies in [0, π): no
/// rotation is optimised, so nothing bounds it by π/2 as in Kendall's case;
/// it never reaches π, because the bridge vectors v'₂₇ of both DLMs point
/// along −y, so â ≠ −b̂.
///
/// # `kendall`
///
/// The pre-shape Z = (X − x̄)/‖X − x̄‖_F ([`kendall_core::PreShape`], Eq. 6);
/// rotation is removed by Procrustes alignment (Eqs. 8–9) when two DLMs are
/// compared — the distance is [`kendall_core::distance`] ∈ [0, π/2], and
/// [`Dlm::aligned_to`] gives the representative rotated onto a reference. Any
/// k ≥ 3 points are accepted.
#[derive(Debug, Clone, PartialEq)]
pub struct Dlm<const M: usize> {
    repr: Repr<M>,
}

#[derive(Debug, Clone, PartialEq)]
enum Repr<const M: usize> {
    /// L_sr of Eq. 13 and its Frobenius norm, for Eq. 14.
    Paper {
        points: Vec<Point<M>>,
        frobenius: f64,
    },
    /// The pre-shape.
    Kendall(PreShape<M>),
}

/// A planar DLM, from an image.
pub type Dlm2 = Dlm<2>;
/// A spatial DLM, from a 3D model.
pub type Dlm3 = Dlm<3>;

impl<const M: usize> Dlm<M> {
    /// Evaluated by the constructor: a post-monomorphisation error for M ∉ {2, 3}.
    const SUPPORTED_DIMENSION: () = assert!(M == 2 || M == 3, "a DLM is planar or spatial");

    /// The fewest points the `kendall` construction accepts.
    pub const MIN_KENDALL_POINTS: usize = 3;

    /// Builds the DLM of `points` in the given construction.
    ///
    /// # Errors
    /// - [`DlmError::WrongPointCount`]: `paper` needs exactly 68 points, `kendall` at least 3;
    /// - [`DlmError::NonFinite`]: a NaN or infinite coordinate (the first such point);
    /// - [`DlmError::ZeroSize`]: all points coincide (for `paper`: with the nose tip);
    /// - [`DlmError::DegenerateNoseFrame`] (`paper`): the bridge 27→30 has no
    ///   length, or (3D) the wings 31→35 have none or are parallel to the bridge.
    pub fn try_new(points: &[Point<M>], variant: DlmVariant) -> Result<Self, DlmError> {
        let () = Self::SUPPORTED_DIMENSION;
        if let Some(index) = points.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(DlmError::NonFinite { index });
        }
        let repr = match variant {
            DlmVariant::Paper => paper(points)?,
            DlmVariant::Kendall => {
                if points.len() < Self::MIN_KENDALL_POINTS {
                    return Err(DlmError::WrongPointCount {
                        variant,
                        expected: Self::MIN_KENDALL_POINTS,
                        got: points.len(),
                    });
                }
                Repr::Kendall(PreShape::try_new(points).map_err(from_kendall)?)
            }
        };
        Ok(Self { repr })
    }

    /// [`Dlm::try_new`] for points known to be valid.
    ///
    /// # Panics
    /// When [`Dlm::try_new`] fails.
    #[must_use]
    pub fn new(points: &[Point<M>], variant: DlmVariant) -> Self {
        match Self::try_new(points, variant) {
            Ok(d) => d,
            Err(e) => panic!("Dlm::new: {e}"),
        }
    }

    /// The construction this DLM was built with.
    #[must_use]
    pub fn variant(&self) -> DlmVariant {
        match self.repr {
            Repr::Paper { .. } => DlmVariant::Paper,
            Repr::Kendall(_) => DlmVariant::Kendall,
        }
    }

    /// The points of L_sr: for `paper` the nose-frame vectors with Σ‖v'_i‖ = 1
    /// (the nose tip, point 30, is the origin); for `kendall` the pre-shape
    /// (centroid 0, Frobenius norm 1), in the input's orientation.
    #[must_use]
    pub fn points(&self) -> &[Point<M>] {
        match &self.repr {
            Repr::Paper { points, .. } => points,
            Repr::Kendall(z) => z.points(),
        }
    }

    /// Number of points k.
    #[must_use]
    pub fn len(&self) -> usize {
        self.points().len()
    }

    /// Always false: a DLM has at least 3 points.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.points().is_empty()
    }

    /// The pre-shape of a `kendall` DLM (`None` for `paper`).
    #[must_use]
    pub fn preshape(&self) -> Option<&PreShape<M>> {
        match &self.repr {
            Repr::Kendall(z) => Some(z),
            Repr::Paper { .. } => None,
        }
    }

    /// The distance between two DLMs of the same construction and size.
    ///
    /// `paper`: Eq. 14 on Frobenius-normalised DLMs, 2·asin(½‖â − b̂‖_F) ∈ [0, π).
    /// `kendall`: the Kendall distance [`kendall_core::distance`] ∈ [0, π/2].
    /// Both are symmetric and 0 for identical DLMs.
    ///
    /// # Errors
    /// [`DlmError::VariantMismatch`], [`DlmError::PointCountMismatch`].
    pub fn try_distance(&self, other: &Self) -> Result<f64, DlmError> {
        if self.len() != other.len() {
            return Err(DlmError::PointCountMismatch {
                left: self.len(),
                right: other.len(),
            });
        }
        match (&self.repr, &other.repr) {
            (
                Repr::Paper {
                    points: a,
                    frobenius: na,
                },
                Repr::Paper {
                    points: b,
                    frobenius: nb,
                },
            ) => {
                let chord = a
                    .iter()
                    .zip(b)
                    .map(|(pa, pb)| (pa / *na - pb / *nb).norm_squared())
                    .sum::<f64>()
                    .sqrt();
                Ok(2.0 * (0.5 * chord).min(1.0).asin())
            }
            (Repr::Kendall(a), Repr::Kendall(b)) => {
                kendall_core::try_distance(a, b).map_err(from_kendall)
            }
            _ => Err(DlmError::VariantMismatch {
                left: self.variant(),
                right: other.variant(),
            }),
        }
    }

    /// [`Dlm::try_distance`] for DLMs known to be comparable.
    ///
    /// # Panics
    /// When the variants or the point counts differ.
    #[must_use]
    pub fn distance(&self, other: &Self) -> f64 {
        match self.try_distance(other) {
            Ok(d) => d,
            Err(e) => panic!("Dlm::distance: {e}"),
        }
    }

    /// This DLM with its rotation removed against `reference`.
    ///
    /// `kendall`: the pre-shape rotated by the optimal Procrustes rotation onto
    /// the reference's (Eqs. 8–9; never a reflection), the representative of
    /// the shape closest to the reference. `paper`: unchanged — the nose frame
    /// has removed the rotation already.
    ///
    /// # Errors
    /// [`DlmError::VariantMismatch`], [`DlmError::PointCountMismatch`].
    pub fn aligned_to(&self, reference: &Self) -> Result<Self, DlmError> {
        if self.len() != reference.len() {
            return Err(DlmError::PointCountMismatch {
                left: self.len(),
                right: reference.len(),
            });
        }
        match (&self.repr, &reference.repr) {
            (Repr::Paper { .. }, Repr::Paper { .. }) => Ok(self.clone()),
            (Repr::Kendall(z), Repr::Kendall(r)) => Ok(Self {
                repr: Repr::Kendall(z.try_aligned_to(r).map_err(from_kendall)?),
            }),
            _ => Err(DlmError::VariantMismatch {
                left: self.variant(),
                right: reference.variant(),
            }),
        }
    }
}

impl Dlm<2> {
    /// The planar DLM of validated image landmarks.
    ///
    /// # Errors
    /// [`DlmError::DegenerateNoseFrame`] (`paper`, when points 27 and 30
    /// coincide); validated landmarks give no other error.
    pub fn try_from_landmarks(
        landmarks: &crate::Landmarks,
        variant: DlmVariant,
    ) -> Result<Self, DlmError> {
        Self::try_new(landmarks.points(), variant)
    }
}

fn from_kendall(e: KendallError) -> DlmError {
    match e {
        KendallError::NonFinite { index } => DlmError::NonFinite { index },
        KendallError::PointCountMismatch { left, right } => {
            DlmError::PointCountMismatch { left, right }
        }
        KendallError::TooFewPoints { needed, got } => DlmError::WrongPointCount {
            variant: DlmVariant::Kendall,
            expected: needed,
            got,
        },
        // ZeroSize, and the errors of operations this crate does not call.
        _ => DlmError::ZeroSize,
    }
}

/// Eqs. 11–13.
fn paper<const M: usize>(points: &[Point<M>]) -> Result<Repr<M>, DlmError> {
    if points.len() != LANDMARK_COUNT {
        return Err(DlmError::WrongPointCount {
            variant: DlmVariant::Paper,
            expected: LANDMARK_COUNT,
            got: points.len(),
        });
    }
    let magnitude = points.iter().map(|p| p.amax()).fold(0.0_f64, f64::max);
    // Eq. 11, then everything in units of the largest |v| coordinate so that
    // neither huge nor tiny inputs overflow or underflow (the result is scale-free).
    let benchmark = points[NOSE_TIP];
    let v: Vec<Point<M>> = points.iter().map(|p| p - benchmark).collect();
    let unit = v.iter().map(|p| p.amax()).fold(0.0_f64, f64::max);
    if unit == 0.0 || unit <= ZERO_SIZE_RELATIVE * magnitude {
        return Err(DlmError::ZeroSize);
    }
    let v: Vec<Point<M>> = v.into_iter().map(|p| p / unit).collect();
    // Eq. 13's frame (built before Eq. 12's scaling: it only needs directions).
    let frame = nose_frame(&v)?;
    // Eq. 12.
    let s: f64 = v.iter().map(|p| p.norm()).sum();
    let points: Vec<Point<M>> = v.iter().map(|p| (frame * p) / s).collect();
    let frobenius = points.iter().map(|p| p.norm_squared()).sum::<f64>().sqrt();
    Ok(Repr::Paper { points, frobenius })
}

/// The rotation T (rows e_x, e_y[, e_z]) of the nose frame, from the nose-tip vectors v.
fn nose_frame<const M: usize>(v: &[Point<M>]) -> Result<nalgebra::SMatrix<f64, M, M>, DlmError> {
    // v₃₀ = 0, so the bridge P1 → P2 = x₃₀ − x₂₇ = −v₂₇.
    let bridge = v[NOSE_TIP] - v[NOSE_BRIDGE_TOP];
    let length = bridge.norm();
    if length <= FRAME_TOLERANCE {
        return Err(DlmError::DegenerateNoseFrame(
            "the nose bridge top (27) and the nose tip (30) coincide",
        ));
    }
    let ey = bridge / length;
    let mut t = nalgebra::SMatrix::<f64, M, M>::zeros();
    if M == 2 {
        let ex = [ey[1], -ey[0]];
        for j in 0..2 {
            t[(0, j)] = ex[j];
            t[(1, j)] = ey[j];
        }
    } else {
        let wings = v[NOSE_WING_LEFT] - v[NOSE_WING_RIGHT];
        if wings.norm() <= FRAME_TOLERANCE {
            return Err(DlmError::DegenerateNoseFrame(
                "the nose wings (31 and 35) coincide",
            ));
        }
        // Gram–Schmidt: the bridge is kept, the wing axis made orthogonal to it.
        let across = wings - ey * wings.dot(&ey);
        let width = across.norm();
        if width <= FRAME_TOLERANCE {
            return Err(DlmError::DegenerateNoseFrame(
                "the nose-wing axis 31→35 is parallel to the bridge 27→30",
            ));
        }
        let ex = across / width;
        let ez = [
            ex[1] * ey[2] - ex[2] * ey[1],
            ex[2] * ey[0] - ex[0] * ey[2],
            ex[0] * ey[1] - ex[1] * ey[0],
        ];
        for j in 0..3 {
            t[(0, j)] = ex[j];
            t[(1, j)] = ey[j];
            t[(2, j)] = ez[j];
        }
    }
    Ok(t)
}
