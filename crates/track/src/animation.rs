//! A tracked take as an animated glb: the take's identity on its neutral
//! face with the template expressions as morph targets, and one keyframe
//! per frame of the morph weights (the smoothed β_{e≥1}), the head rotation
//! (`R_head` as the node's rotation) and, when `translation` is asked, the
//! head's movement in the camera frame relative to the best frame (metres:
//! `(t − t_best)/s` with the image y axis flipped for weak perspective, the
//! change of `T` for a perspective camera).
//!
//! The mesh is `M = B_0 + Σ_e β_e (B_e − B_0)`, `B_e` the identity wearing
//! expression e: at the keyframe weights this is the tracked face
//! `Σ_e β_e B_e` exactly (β sums to 1).
//!
//! Keyframe times are seconds after the take's first frame
//! ([`Take::time_origin`]): glTF stores them as `f32`, whose spacing at an
//! epoch time (1.7·10⁹ s) is 128 s, so absolute times would collapse every
//! frame of a take onto one keyframe. [`keyframe_times`] checks a take's
//! times before it is tracked.

use crate::{Take, TrackError};
use model::{FaceModel, Fit};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use regen::{Animation, FaceMesh, RegenError};

/// The keyframe times of frames at `times` (seconds, increasing): seconds
/// after the first, as the glb stores them (`f32`).
///
/// # Errors
/// [`TrackError::InvalidOptions`] naming the frame whose time after the
/// first is not finite as `f32`, or not after the previous frame's once
/// rounded to `f32` (frames less than about 10⁻⁷ of the take's length apart).
pub fn keyframe_times(times: &[f64]) -> Result<Vec<f32>, TrackError> {
    let origin = times.first().copied().unwrap_or(0.0);
    let out: Vec<f32> = times.iter().map(|t| (t - origin) as f32).collect();
    for k in 0..out.len() {
        if !out[k].is_finite() {
            return Err(TrackError::InvalidOptions(format!(
                "frame {k}: time {} s ({} s after the first frame) is beyond the glb's \
                 keyframes (f32 seconds after the first frame)",
                times[k],
                times[k] - origin
            )));
        }
        if k > 0 && !(times[k] > times[k - 1]) {
            return Err(TrackError::InvalidOptions(format!(
                "frame {k}: time {} s is not after frame {}'s ({} s)",
                times[k],
                k - 1,
                times[k - 1]
            )));
        }
        if k > 0 && !(out[k] > out[k - 1]) {
            return Err(TrackError::InvalidOptions(format!(
                "frame {k} at {} s is {:e} s after frame {}: too close for the glb's keyframes \
                 (f32 seconds after the first frame, {} s here)",
                times[k],
                times[k] - times[k - 1],
                k - 1,
                out[k]
            )));
        }
    }
    Ok(out)
}

/// The fit the animation's base mesh is regenerated from: the take's
/// identity, the neutral expression, no pose (identity rotation, unit scale).
#[must_use]
pub fn base_fit(take: &Take, model: &dyn FaceModel) -> Fit {
    let ne = model.expression_count();
    let best = take.best_frame.min(take.frames.len().saturating_sub(1));
    let mut base: Fit = take.fit(best);
    base.expression_weights = (0..ne).map(|e| f64::from(u8::from(e == 0))).collect();
    base.camera = model::Camera::orthographic(Rotation3::identity(), 1.0, [0.0, 0.0]);
    base.pose = model::Pose::of(&base.camera.rotation);
    base
}

/// The base mesh (identity, neutral, unposed, with the expressions as morph
/// targets) and the animation of `take`, blended through `model` (e.g.
/// `fit::Fitter::face_model`).
///
/// # Errors
/// [`RegenError`] from regenerating the mesh (weights that do not match
/// `model`); [`RegenError::InvalidFit`] for frame times [`keyframe_times`]
/// refuses.
pub fn to_gltf(
    take: &Take,
    model: &dyn FaceModel,
    translation: bool,
) -> Result<(FaceMesh, Animation), RegenError> {
    let best = take.best_frame.min(take.frames.len().saturating_sub(1));
    let mesh = regen::regenerate(model, &base_fit(take, model))?;
    let origin = |f: &crate::TrackedFrame| -> Vector3<f64> {
        let c = &f.camera;
        match c.perspective {
            Some(p) => {
                let s = p.focal_px / p.depth;
                Vector3::new(
                    (c.translation[0] - p.principal_point[0]) / s,
                    (p.principal_point[1] - c.translation[1]) / s,
                    -p.depth,
                )
            }
            None => Vector3::new(c.translation[0] / c.scale, -c.translation[1] / c.scale, 0.0),
        }
    };
    let reference = take.frames.get(best).map_or_else(Vector3::zeros, origin);
    let times: Vec<f64> = take.frames.iter().map(|f| f.time).collect();
    let times = keyframe_times(&times).map_err(|e| RegenError::InvalidFit(e.to_string()))?;
    let rotations = take
        .frames
        .iter()
        .map(|f| {
            let q = UnitQuaternion::from_rotation_matrix(&f.camera.rotation);
            let q = [q.i, q.j, q.k, q.w].map(|c| c as f32);
            let n = q.iter().map(|c| c * c).sum::<f32>().sqrt();
            q.map(|c| c / n)
        })
        .collect();
    let translations = translation.then(|| {
        take.frames
            .iter()
            .map(|f| {
                let d = origin(f) - reference;
                [d.x as f32, d.y as f32, d.z as f32]
            })
            .collect()
    });
    let weights = take
        .frames
        .iter()
        .map(|f| f.expression_weights.iter().map(|&b| b as f32).collect())
        .collect();
    Ok((
        mesh,
        Animation {
            name: "take".to_owned(),
            times,
            rotations,
            translations,
            weights,
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::keyframe_times;

    #[test]
    fn keyframes_are_seconds_after_the_first_frame() {
        let epoch: Vec<f64> = (0..30)
            .map(|k| 1_766_571_000.0 + f64::from(k) / 30.0)
            .collect();
        let t = keyframe_times(&epoch).unwrap();
        assert_eq!(t[0], 0.0);
        assert!((f64::from(t[29]) - 29.0 / 30.0).abs() < 1e-6);
        assert!(t.windows(2).all(|w| w[1] > w[0]));
        let e = keyframe_times(&[0.0, 1000.0, 1000.00001]).unwrap_err();
        assert!(e.to_string().contains("frame 2 at 1000.00001 s"), "{e}");
        let e = keyframe_times(&[0.0, 1e300]).unwrap_err();
        assert!(e.to_string().contains("frame 1"), "{e}");
        assert!(keyframe_times(&[]).unwrap().is_empty());
    }
}
