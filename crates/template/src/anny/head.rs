//! The head region of the hm08 base mesh, triangulated and reindexed.
//!
//! A face of `base.obj` is kept when it is in the `body` group (not helper
//! geometry: eyeballs, eyelashes, teeth, tongue, hair/clothes proxies, joint
//! cubes) and every one of its vertices carries at least [`HEAD_WEIGHT`] of
//! the rig weights of the head bones ([`HEAD_BONES`]: head, jaw, eyes and the
//! facial bones of the default rig). That is the skull, face and ears, cut
//! under the jaw. The helper geometry is not part of the head: eyeballs,
//! teeth and tongue become separate parts beside it ([`super::parts`]).
//!
//! Quads are split along their first diagonal (`a b c d` → `a b c`, `a c d`),
//! which keeps the OBJ's counter-clockwise-from-outside winding. Vertices are
//! renumbered compactly in increasing order of their original index.
//!
//! Texture coordinates are per vertex: `base.obj` has more `vt` than `v`
//! (seams). A vertex on a seam takes the texture coordinate of the first kept
//! face that uses it, so a texture shows one seam edge stretched.

use super::assets::Obj;

/// Rig bones (name prefixes in `weights.default.json`) whose weights make the head.
pub const HEAD_BONES: [&str; 10] = [
    "head",
    "jaw",
    "eye.",
    "levator",
    "oculi",
    "orbicularis",
    "oris",
    "risorius",
    "special",
    "temporalis",
];
/// Minimum head-bone weight of every vertex of a kept face.
pub const HEAD_WEIGHT: f64 = 0.5;
/// The group of real skin geometry in `base.obj`.
pub const BODY_GROUP: &str = "body";

/// Marks a vertex that is not in the head.
pub const NOT_IN_HEAD: u32 = u32::MAX;

/// The head region.
#[derive(Debug, Clone)]
pub struct Head {
    /// Original `base.obj` index of each head vertex, ascending.
    pub vertices: Vec<u32>,
    /// For each original vertex, its head index or [`NOT_IN_HEAD`].
    pub compact: Vec<u32>,
    /// Triangles in head indices.
    pub triangles: Vec<[u32; 3]>,
    /// Per head vertex texture coordinates, when `base.obj` has them.
    pub uvs: Option<Vec<[f32; 2]>>,
}

/// Selects the head of `obj`, given the per-vertex head-bone weight.
#[must_use]
pub fn select(obj: &Obj, weight: &[f64]) -> Head {
    let body = obj.groups.iter().position(|g| g == BODY_GROUP);
    let kept: Vec<_> = obj
        .faces
        .iter()
        .filter(|f| Some(f.group) == body)
        .filter(|f| {
            f.vertices
                .iter()
                .all(|&v| weight.get(v as usize).is_some_and(|&w| w >= HEAD_WEIGHT))
        })
        .collect();
    let mut compact = vec![NOT_IN_HEAD; obj.positions.len()];
    for f in &kept {
        for &v in &f.vertices {
            compact[v as usize] = 0;
        }
    }
    let mut vertices = Vec::new();
    for (v, c) in compact.iter_mut().enumerate() {
        if *c != NOT_IN_HEAD {
            *c = u32::try_from(vertices.len()).unwrap_or(NOT_IN_HEAD);
            vertices.push(u32::try_from(v).unwrap_or(NOT_IN_HEAD));
        }
    }
    let mut triangles = Vec::with_capacity(kept.len() * 2);
    let mut uvs = vec![None; vertices.len()];
    for f in &kept {
        let c: Vec<u32> = f.vertices.iter().map(|&v| compact[v as usize]).collect();
        for k in 1..c.len() - 1 {
            triangles.push([c[0], c[k], c[k + 1]]);
        }
        for (&v, &t) in c.iter().zip(&f.uvs) {
            uvs[v as usize].get_or_insert(obj.texcoords[t as usize]);
        }
    }
    let uvs = uvs.into_iter().collect::<Option<Vec<_>>>();
    Head {
        vertices,
        compact,
        triangles,
        uvs,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::anny::assets::Obj;
    use crate::obj::ObjFace;

    /// Two quads in the body (one of them on a low-weight vertex) and a helper quad.
    fn obj() -> Obj {
        let face = |v: [u32; 4], group| ObjFace {
            vertices: v.to_vec(),
            uvs: v.to_vec(),
            group,
        };
        Obj {
            positions: (0..8).map(|i| [f64::from(i), 0.0, 0.0]).collect(),
            texcoords: (0..8).map(|i| [i as f32 / 8.0, 0.0]).collect(),
            groups: vec!["body".into(), "helper-tongue".into()],
            faces: vec![
                face([2, 3, 4, 5], 0),
                face([4, 5, 6, 7], 0),
                face([0, 1, 2, 3], 1),
            ],
        }
    }

    #[test]
    fn keeps_head_weighted_body_faces_compactly() {
        let weight = [1.0, 1.0, 1.0, 1.0, 0.9, 0.6, 0.5, 0.1];
        let h = select(&obj(), &weight);
        // the helper face is dropped; the second quad has vertex 7 below the threshold
        assert_eq!(h.vertices, vec![2, 3, 4, 5]);
        assert_eq!(h.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(h.compact[2], 0);
        assert_eq!(h.compact[7], NOT_IN_HEAD);
        assert_eq!(h.uvs.unwrap()[1], [3.0 / 8.0, 0.0]);
    }

    #[test]
    fn everything_kept_when_all_weights_pass() {
        let h = select(&obj(), &[1.0; 8]);
        assert_eq!(h.vertices, vec![2, 3, 4, 5, 6, 7]);
        assert_eq!(h.triangles.len(), 4);
        assert!(
            h.triangles
                .iter()
                .flatten()
                .all(|&v| (v as usize) < h.vertices.len())
        );
    }
}
