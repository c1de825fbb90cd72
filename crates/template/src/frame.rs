//! The canonical head frame: a template's identities aligned by generalized
//! Procrustes analysis, so that no blend of identities turns or shifts the
//! face.
//!
//! # Why
//! Every method blends identities linearly (`Σ_i α_i V_i`). When the
//! template's identities are turned against one another (the default
//! template's differ by up to 6° in their inner landmarks, FaceWarehouse's
//! scans likewise), the identity space spans rotation: a fit can turn the
//! face with its identity weights instead of its camera, and the head pose it
//! reports is then not where the face points. Faces of other models and real
//! people make the fit use that freedom.
//!
//! # What
//! Let `X_i` be identity i's neutral (expression 0) landmarks 17–67 (the 51
//! inner points: brows, nose, eyes, mouth; the jaw points are left out, as a
//! detector places them on the outline), `c_i` their centroid and
//! `Y_i = X_i − c_i`. GPA finds rotations `R_i` and a mean `m` with
//!
//! ```text
//! m = (1/n) Σ_i R_i Y_i,        R_i = argmin_{R ∈ SO(3)} ‖R Y_i − m‖_F,
//! ```
//!
//! iterating the two steps from `m = Ȳ` (the mean of the unaligned
//! shapes); after each step the mean is turned back onto `Ȳ`'s orientation
//! (Kabsch), so the frame's axes stay the template's average ones: pose 0 is
//! the average identity looking down +z, as before. Identity i's meshes then
//! become
//!
//! ```text
//! V'_{i,0} = R_i (V_{i,0} − c_i) + c̄,      V'_{i,e} = V'_{i,0} + (V_{i,e} − V_{i,0}),
//! ```
//!
//! with `c̄ = (1/n) Σ_i c_i`: the neutral face moves rigidly and each
//! expression keeps its offsets from neutral as the template gave them (the
//! default template's offsets do not depend on the identity, and keeping
//! them keeps it so; the extra parts' `A_i` move with their identity, their
//! `D_e` stay). Scale is left alone: head size is identity.
//!
//! At convergence each `Y'_i = R_i Y_i` satisfies the Kabsch condition
//! against `m`, `Σ_j m_j × (Y'_{ij} − m_j) = 0`, which is linear in the
//! shape: so does every affine blend `Σ α_i Y'_i` (`Σ α_i = 1`), whose
//! optimal rotation onto `m` is therefore the identity. This is what makes
//! the reported rotation the rotation of the face.

use kendall_core::PreShape;
use nalgebra::{Rotation3, Vector3};

/// Version of the alignment: part of the prepared caches' key, bumped when
/// the same template would be aligned differently.
pub const FRAME_VERSION: u32 = 1;

/// The landmarks the identities are aligned on: 17–67, the inner 51.
pub const ALIGNMENT_LANDMARKS: std::ops::Range<usize> = 17..68;

/// Most GPA iterations (the default template converges in about 10).
const MAX_ITERATIONS: usize = 200;

/// GPA stops when no rotation changes by more than this, radians.
const TOLERANCE: f64 = 1e-13;

/// The rigid motion of one identity: `x ↦ rotation · (x − from) + to`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidMotion {
    /// `R_i`.
    pub rotation: Rotation3<f64>,
    /// `c_i`, the centroid of the identity's alignment landmarks.
    pub from: Vector3<f64>,
    /// `c̄`, the mean centroid.
    pub to: Vector3<f64>,
}

impl RigidMotion {
    /// Applies the motion to a point.
    #[must_use]
    pub fn apply(&self, x: Vector3<f64>) -> Vector3<f64> {
        self.rotation * (x - self.from) + self.to
    }
}

/// The rotation `R` minimising `Σ_j ‖R a_j − b_j‖²` over the point sets,
/// each centred first (Kabsch, [`kendall_core::optimal_rotation`]; the identity when
/// either set is degenerate).
#[must_use]
pub fn kabsch(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> Rotation3<f64> {
    let shape = |s: &[Vector3<f64>]| PreShape::<3>::try_new(s);
    match (shape(a), shape(b)) {
        // b ≈ a·Q with rows as points, i.e. b_j ≈ Qᵀ a_j
        (Ok(a), Ok(b)) => {
            Rotation3::from_matrix_unchecked(kendall_core::optimal_rotation(&b, &a).transpose())
        }
        _ => Rotation3::identity(),
    }
}

/// GPA of `shapes` (see the module docs): one motion per shape. Shapes of
/// fewer than three points, or a single shape, get the identity rotation.
#[must_use]
pub fn generalized_procrustes(shapes: &[Vec<Vector3<f64>>]) -> Vec<RigidMotion> {
    let n = shapes.len();
    let centroid = |s: &[Vector3<f64>]| {
        #[allow(clippy::cast_precision_loss)]
        let k = s.len().max(1) as f64;
        s.iter().sum::<Vector3<f64>>() / k
    };
    let centroids: Vec<Vector3<f64>> = shapes.iter().map(|s| centroid(s)).collect();
    #[allow(clippy::cast_precision_loss)]
    let to = centroids.iter().sum::<Vector3<f64>>() / n.max(1) as f64;
    let centred: Vec<Vec<Vector3<f64>>> = shapes
        .iter()
        .zip(&centroids)
        .map(|(s, c)| s.iter().map(|p| p - c).collect())
        .collect();
    let k = centred.first().map_or(0, Vec::len);
    let mean_of = |rotations: &[Rotation3<f64>]| -> Vec<Vector3<f64>> {
        #[allow(clippy::cast_precision_loss)]
        let w = 1.0 / n as f64;
        (0..k)
            .map(|j| {
                centred
                    .iter()
                    .zip(rotations)
                    .map(|(s, r)| r * s[j])
                    .sum::<Vector3<f64>>()
                    * w
            })
            .collect()
    };
    let mut rotations = vec![Rotation3::identity(); n];
    if n >= 2 && k >= 3 && centred.iter().all(|s| s.len() == k) {
        let reference = mean_of(&rotations);
        let mut mean = reference.clone();
        for _ in 0..MAX_ITERATIONS {
            let next: Vec<Rotation3<f64>> = centred.iter().map(|s| kabsch(s, &mean)).collect();
            let change = next
                .iter()
                .zip(&rotations)
                // `angle()` is NaN a rounding from the identity: this is exact.
                .map(|(a, b)| model::rotation_angle_between(a, b))
                .fold(0.0, f64::max);
            rotations = next;
            let m = mean_of(&rotations);
            // Keep the average orientation: turn the mean back onto the
            // unaligned mean's, and every rotation with it.
            let g = kabsch(&m, &reference);
            for r in &mut rotations {
                *r = g * *r;
            }
            mean = m.iter().map(|p| g * p).collect();
            if change < TOLERANCE {
                break;
            }
        }
    }
    rotations
        .into_iter()
        .zip(centroids)
        .map(|(rotation, from)| RigidMotion { rotation, from, to })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn shape(seed: u64, k: usize) -> Vec<Vector3<f64>> {
        let mut rng = crate::rng::SplitMix64::new(seed);
        (0..k)
            .map(|_| Vector3::new(rng.normal(), rng.normal(), 0.5 * rng.normal()))
            .collect()
    }

    proptest! {
        /// Shapes that are one shape turned and shifted come out as that
        /// shape, at its average orientation and centroid.
        #[test]
        fn turned_copies_of_one_shape_are_aligned_exactly(
            seed in 0u64..1000,
            angles in proptest::collection::vec((-0.3f64..0.3, -0.3f64..0.3, -0.3f64..0.3), 2..8),
        ) {
            let base = shape(seed, 20);
            let shapes: Vec<Vec<Vector3<f64>>> = angles
                .iter()
                .enumerate()
                .map(|(i, &(a, b, c))| {
                    let r = Rotation3::from_euler_angles(a, b, c);
                    #[allow(clippy::cast_precision_loss)]
                    let t = Vector3::new(i as f64, -2.0, 0.5);
                    base.iter().map(|p| r * p + t).collect()
                })
                .collect();
            let motions = generalized_procrustes(&shapes);
            let aligned: Vec<Vec<Vector3<f64>>> = shapes
                .iter()
                .zip(&motions)
                .map(|(s, m)| s.iter().map(|p| m.apply(*p)).collect())
                .collect();
            for s in &aligned[1..] {
                for (p, q) in s.iter().zip(&aligned[0]) {
                    prop_assert!((p - q).norm() < 1e-9, "{p} vs {q}");
                }
            }
        }

        /// After alignment, every affine blend of the shapes is at the
        /// optimal rotation onto the mean already (the Kabsch condition is
        /// linear in the shape).
        #[test]
        fn blends_of_aligned_shapes_do_not_turn(
            seed in 0u64..1000,
            weights in proptest::collection::vec(-1.0f64..2.0, 6),
        ) {
            let base = shape(seed, 30);
            let shapes: Vec<Vec<Vector3<f64>>> = (0..6u64)
                .map(|i| {
                    let noise = shape(seed * 31 + i + 1, 30);
                    #[allow(clippy::cast_precision_loss)]
                    let r = Rotation3::from_euler_angles(0.05 * i as f64, -0.04 * i as f64, 0.03);
                    base.iter().zip(&noise).map(|(p, d)| r * (p + 0.2 * d)).collect()
                })
                .collect();
            let motions = generalized_procrustes(&shapes);
            let aligned: Vec<Vec<Vector3<f64>>> = shapes
                .iter()
                .zip(&motions)
                .map(|(s, m)| s.iter().map(|p| m.apply(*p) - m.to).collect())
                .collect();
            let total: f64 = weights.iter().sum();
            prop_assume!(total.abs() > 0.2);
            let w: Vec<f64> = weights.iter().map(|x| x / total).collect();
            #[allow(clippy::cast_precision_loss)]
            let mean: Vec<Vector3<f64>> = (0..30)
                .map(|j| aligned.iter().map(|s| s[j]).sum::<Vector3<f64>>() / 6.0)
                .collect();
            let blend: Vec<Vector3<f64>> = (0..30)
                .map(|j| aligned.iter().zip(&w).map(|(s, x)| *x * s[j]).sum())
                .collect();
            let bc: Vector3<f64> = blend.iter().sum::<Vector3<f64>>() / 30.0;
            let centred: Vec<Vector3<f64>> = blend.iter().map(|p| p - bc).collect();
            let k = kabsch(&centred, &mean);
            prop_assert!(model::rotation_angle_between(&k, &Rotation3::identity()) < 1e-8);
        }
    }
}
