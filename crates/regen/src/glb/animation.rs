//! An animated glb: the mesh of [`super`] (one node, one primitive, its morph
//! targets) plus one glTF animation with keyframes at the frame times:
//!
//! - `weights` of the face node: one weight per morph target of the mesh per
//!   keyframe (the targets the writer leaves out for being all zero drop
//!   their columns, so the channel matches the primitive's targets);
//! - `rotation` of the face node (unit quaternions `[x, y, z, w]`);
//! - `translation` of the face node, when given;
//! - `weights` of the `parts` node (its child: eyeballs, teeth, …), the
//!   face's, when its mesh carries the same targets.
//!
//! The quantised layout's scale sits on the face node beside the animated
//! rotation and translation (glTF animates each of them on its own), so it
//! holds in every keyframe.
//!
//! All channels use `LINEAR` interpolation (glTF interpolates rotations
//! spherically). Players such as three.js and Blender read the animation as
//! shape-key and object keyframes.

use super::{Bin, Glb, GlbLayout, GlbOptions, build_root, finish, prepare};
use crate::{FaceMesh, RegenError};
use gltf_json as json;
use json::validation::Checked::Valid;
use kfm_io::{Durability, write_atomically};
use std::path::Path;

/// The keyframes of an animated glb (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Animation {
    /// The animation's name.
    pub name: String,
    /// Keyframe times, seconds, strictly increasing.
    pub times: Vec<f32>,
    /// The face node's rotation per keyframe, unit quaternions `[x, y, z, w]`.
    pub rotations: Vec<[f32; 4]>,
    /// The face node's translation per keyframe (scene units), if animated.
    pub translations: Option<Vec<[f32; 3]>>,
    /// Per keyframe, one weight per morph target of the mesh (in the mesh's
    /// target order).
    pub weights: Vec<Vec<f32>>,
}

impl Animation {
    fn validate(&self, targets: usize) -> Result<(), RegenError> {
        let bad = |m: String| Err(RegenError::InvalidFit(format!("animation: {m}")));
        let n = self.times.len();
        if n == 0 {
            return bad("no keyframes".into());
        }
        if let Some(k) = (0..n)
            .find(|&k| !self.times[k].is_finite() || (k > 0 && self.times[k] <= self.times[k - 1]))
        {
            return bad(format!(
                "keyframe {k}: time {} is not finite and after the previous one",
                self.times[k]
            ));
        }
        if self.rotations.len() != n || self.weights.len() != n {
            return bad(format!(
                "{n} times but {} rotations and {} weight sets",
                self.rotations.len(),
                self.weights.len()
            ));
        }
        if let Some(t) = &self.translations {
            if t.len() != n || !t.iter().flatten().all(|v| v.is_finite()) {
                return bad("translations: one finite value per keyframe".into());
            }
        }
        if let Some(k) = self.rotations.iter().position(|q| {
            let norm = q.iter().map(|c| c * c).sum::<f32>().sqrt();
            !q.iter().all(|c| c.is_finite()) || (norm - 1.0).abs() >= 1e-3
        }) {
            return bad(format!(
                "keyframe {k}: the rotation is not a unit quaternion"
            ));
        }
        if let Some(k) = self
            .weights
            .iter()
            .position(|w| w.len() != targets || !w.iter().all(|v| v.is_finite()))
        {
            return bad(format!(
                "keyframe {k}: {} weights for {targets} morph targets",
                self.weights[k].len()
            ));
        }
        Ok(())
    }
}

/// The animated glb of `mesh` with `animation` (see the module docs). The
/// vertices are the mesh's head-frame positions (its pose, if any, is
/// undone: the animation's rotations pose the node).
///
/// # Errors
/// [`RegenError::InvalidFit`] for an animation that does not fit the mesh
/// (no keyframes, times not increasing, counts that differ, a non-unit
/// quaternion, a weight count other than the mesh's morph target count);
/// otherwise as [`super::glb_bytes`].
pub fn animated_glb_bytes(mesh: &FaceMesh, animation: &Animation) -> Result<Vec<u8>, RegenError> {
    Ok(animated_glb_with(mesh, animation, GlbLayout::default())?.into_vec())
}

/// [`animated_glb_bytes`] in a [`GlbLayout`], as its two pieces ([`Glb`]).
///
/// # Errors
/// As [`animated_glb_bytes`].
pub fn animated_glb_with(
    mesh: &FaceMesh,
    animation: &Animation,
    layout: GlbLayout,
) -> Result<Glb, RegenError> {
    build(mesh, animation, layout)
}

/// Writes [`animated_glb_bytes`] to `path` atomically ([`kfm_io::write_atomically`]).
///
/// # Errors
/// As [`animated_glb_bytes`], and [`RegenError::Write`] naming `path`.
pub fn write_animated_glb(
    path: &Path,
    mesh: &FaceMesh,
    animation: &Animation,
    durability: Durability,
) -> Result<(), RegenError> {
    let glb = build(mesh, animation, GlbLayout::default())?;
    Ok(write_atomically(path, durability, |w| glb.write_to(w))?)
}

fn build(mesh: &FaceMesh, animation: &Animation, layout: GlbLayout) -> Result<Glb, RegenError> {
    let targets = mesh.morph_targets();
    animation.validate(targets.map_or(0, crate::MorphTargets::len))?;
    // The vertices stay in the head frame: the animation's rotations pose the node.
    let options = GlbOptions {
        bake_pose: false,
        layout,
    };
    let prep = prepare(mesh, None, &options)?;
    // The targets `prepare` kept, in order.
    let kept: Vec<usize> = targets.map_or_else(Vec::new, |t| {
        t.names()
            .iter()
            .enumerate()
            .filter(|(_, n)| !prep.dropped.contains(n))
            .map(|(i, _)| i)
            .collect()
    });
    let (mut bin, node, parts) = build_root(&prep, mesh)?;
    add_animation(&mut bin, node, parts, animation, &kept);
    finish(bin)
}

fn add_animation(
    bin: &mut Bin,
    node: json::Index<json::Node>,
    parts: Option<json::Index<json::Node>>,
    animation: &Animation,
    kept: &[usize],
) {
    use json::accessor::{ComponentType as C, Type as T};
    use json::animation::{Channel, Interpolation, Property, Sampler, Target};
    let n = animation.times.len();
    let v = bin.view(&super::le_bytes(&animation.times), None);
    let (t0, t1) = (animation.times[0], animation.times[n - 1]);
    let input = bin.root.push(json::Accessor {
        buffer_view: Some(v),
        byte_offset: None,
        count: json::validation::USize64::from(n),
        component_type: Valid(json::accessor::GenericComponentType(C::F32)),
        extensions: None,
        extras: Default::default(),
        type_: Valid(T::Scalar),
        // glTF requires min and max on animation inputs.
        min: Some(serde_json::json!([t0])),
        max: Some(serde_json::json!([t1])),
        name: None,
        normalized: false,
        sparse: None,
    });
    let mut samplers = Vec::new();
    let mut channels = Vec::new();
    // The parts node's mesh takes the face's weights when it has the targets.
    let parts = parts.filter(|p| {
        let mesh = bin.root.nodes[p.value()].mesh;
        mesh.is_some_and(|m| bin.root.meshes[m.value()].weights.is_some())
    });
    let mut add = |output: json::Index<json::Accessor>, path: Property, node| {
        samplers.push(Sampler {
            input,
            interpolation: Valid(Interpolation::Linear),
            output,
            extensions: None,
            extras: Default::default(),
        });
        channels.push(Channel {
            sampler: json::Index::new(samplers.len() as u32 - 1),
            target: Target {
                node,
                path: Valid(path),
                extensions: None,
                extras: Default::default(),
            },
            extensions: None,
            extras: Default::default(),
        });
    };
    let v = bin.view(&super::f32_bytes(&animation.rotations), None);
    let out = bin.accessor(Some(v), n, C::F32, T::Vec4, None, None);
    add(out, Property::Rotation, node);
    if let Some(t) = &animation.translations {
        let v = bin.view(&super::f32_bytes(t), None);
        let out = bin.accessor(Some(v), n, C::F32, T::Vec3, None, None);
        add(out, Property::Translation, node);
    }
    if !kept.is_empty() {
        let w: Vec<f32> = animation
            .weights
            .iter()
            .flat_map(|w| kept.iter().map(move |&i| w[i]))
            .collect();
        let v = bin.view(&super::le_bytes(&w), None);
        let out = bin.accessor(Some(v), w.len(), C::F32, T::Scalar, None, None);
        add(out, Property::MorphTargetWeights, node);
        if let Some(p) = parts {
            add(out, Property::MorphTargetWeights, p);
        }
    }
    bin.root.push(json::Animation {
        name: Some(animation.name.clone()),
        channels,
        samplers,
        extensions: None,
        extras: Default::default(),
    });
}
