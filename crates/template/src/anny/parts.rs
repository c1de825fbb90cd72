//! The default template's extra parts ([`model::FacePart`]): eyeballs,
//! teeth, tongue, mouth interior and a neck cap, each with its own vertices
//! beside the head mesh.
//!
//! Where they come from (all from hm08 `base.obj` in the wheel):
//!
//! - **teeth, tongue**: the helper groups `helper-upper-teeth`,
//!   `helper-lower-teeth` and `helper-tongue` as they are (quads split like
//!   the head's). MakeHuman's identity targets move helper vertices with the
//!   skin (≈ 270 of them touch each helper), and the face units do too
//!   (`jawOpen`, `jawLeft`, … move the lower teeth and the tongue), so each
//!   identity's and expression's part is the helper blended exactly as the
//!   head is: `A_i = H_i − c_i`, `D_e = Σ_u w_eu · U_u` on the helper.
//! - **eyeballs**: `helper-l-eye` / `helper-r-eye` are 72-vertex spheres (1.5 cm radius)
//!   of low resolution; each identity's eye is the sphere fitted to its helper
//!   (centre: the helper's mean, radius: the mean distance to it), made as a
//!   smooth sphere looking down +z in three parts of their own material:
//!   pupil (polar angle ≤ [`PUPIL_DEG`]), iris (≤ [`IRIS_DEG`]), sclera.
//!   An expression moves the eye by its helper's mean offset.
//! - **mouth interior**: a dark cup (the back of an ellipsoid, facing
//!   inward) around the teeth: centred on the teeth's bounding box, radii
//!   [`MOUTH_RADII`] times its half-extents, open toward the lips. Its upper
//!   half follows the upper teeth, its lower half the lower teeth (blended
//!   by height), so it opens with the jaw.
//! - **neck cap**: a fan closing the head's lowest boundary loop (the cut
//!   under the jaw), its rim welded to the head's vertices, its centre the
//!   rim's mean.
//!
//! `c_i` is the identity's centre (the bounding-box centre of its neutral
//! head), so the parts sit in the database's frame with the head.

use super::assets::Obj;
use super::sources::{HeadTarget, add};
use model::{FacePart, PartMaterial};
use nalgebra::Vector3;
use std::f64::consts::PI;

/// hm08 helper groups kept as geometry (or fitted to), in this order.
pub const HELPER_GROUPS: [&str; 5] = [
    "helper-l-eye",
    "helper-r-eye",
    "helper-upper-teeth",
    "helper-lower-teeth",
    "helper-tongue",
];
const L_EYE: usize = 0;
const R_EYE: usize = 1;
const UPPER_TEETH: usize = 2;
const LOWER_TEETH: usize = 3;
const TONGUE: usize = 4;

/// Polar angle (from the gaze) of the pupil's edge, degrees.
pub const PUPIL_DEG: f64 = 8.0;
/// Polar angle of the iris's edge, degrees (≈ 6 mm on hm08's 15 mm eyeball radius).
pub const IRIS_DEG: f64 = 24.0;
/// Segments around an eyeball and the mouth cup.
const SEGMENTS: usize = 32;
/// The mouth cup's radii in units of the teeth's half-extents (x, y, z).
pub const MOUTH_RADII: [f64; 3] = [1.05, 1.5, 1.15];
/// The mouth cup spans polar angles up to this from the back (−z), degrees.
const MOUTH_OPEN_DEG: f64 = 100.0;

/// Marks a `base.obj` vertex that is in no helper group.
const NOT_IN_HELPERS: u32 = u32::MAX;

/// The helper groups of `base.obj`: their vertices renumbered compactly
/// (group by group), triangles per group in those numbers.
#[derive(Debug, Clone)]
pub struct Helpers {
    /// Original `base.obj` index of each helper vertex.
    pub vertices: Vec<u32>,
    /// For each original vertex its helper index, or `u32::MAX`.
    pub compact: Vec<u32>,
    /// Per group of [`HELPER_GROUPS`]: its helper vertices and triangles (in helper numbering).
    pub groups: Vec<(Vec<u32>, Vec<[u32; 3]>)>,
}

impl Helpers {
    /// Selects [`HELPER_GROUPS`] of `obj` (an absent group is empty).
    #[must_use]
    pub fn select(obj: &Obj) -> Self {
        let mut compact = vec![NOT_IN_HELPERS; obj.positions.len()];
        let mut vertices = Vec::new();
        let mut groups = Vec::new();
        for name in HELPER_GROUPS {
            let g = obj.groups.iter().position(|x| x == name);
            let mut own = Vec::new();
            let mut triangles = Vec::new();
            for f in obj.faces.iter().filter(|f| Some(f.group) == g) {
                let c: Vec<u32> = f
                    .vertices
                    .iter()
                    .map(|&v| {
                        let slot = &mut compact[v as usize];
                        if *slot == NOT_IN_HELPERS {
                            *slot = vertices.len() as u32;
                            vertices.push(v);
                            own.push(*slot);
                        }
                        *slot
                    })
                    .collect();
                for k in 1..c.len().saturating_sub(1) {
                    triangles.push([c[0], c[k], c[k + 1]]);
                }
            }
            groups.push((own, triangles));
        }
        Self {
            vertices,
            compact,
            groups,
        }
    }
}

/// What the parts are made from, per identity and per expression.
#[derive(Debug)]
pub struct PartInputs<'a> {
    /// Helper positions of each identity, centred like its head (metres).
    pub helper_identities: &'a [Vec<[f64; 3]>],
    /// Helper offsets of each expression.
    pub helper_expressions: &'a [Vec<[f64; 3]>],
    /// Head positions of each identity, centred (metres).
    pub head_identities: &'a [Vec<[f64; 3]>],
    /// Head offsets of each expression.
    pub head_expressions: &'a [Vec<[f64; 3]>],
    /// The head's triangles.
    pub head_triangles: &'a [[u32; 3]],
}

/// The default template's parts (module docs), in a fixed order: left eye
/// (pupil, iris, sclera), right eye (same), upper teeth, lower teeth,
/// tongue, mouth interior, neck cap.
///
/// # Errors
/// A message when a part is inconsistent (a bug).
pub fn build(helpers: &Helpers, input: &PartInputs<'_>) -> Result<Vec<FacePart>, String> {
    let mut parts = Vec::new();
    for (group, side) in [(L_EYE, "left"), (R_EYE, "right")] {
        parts.extend(eye(helpers, input, group, side)?);
    }
    for (group, name, material) in [
        (UPPER_TEETH, "upper teeth", PartMaterial::Teeth),
        (LOWER_TEETH, "lower teeth", PartMaterial::Teeth),
        (TONGUE, "tongue", PartMaterial::Tongue),
    ] {
        let (vertices, triangles) = &helpers.groups[group];
        if vertices.is_empty() {
            continue;
        }
        let local = local_triangles(vertices, triangles);
        let pick = |meshes: &[Vec<[f64; 3]>]| flat(meshes, |m| pick(m, vertices));
        parts.push(FacePart::try_new(
            name.to_owned(),
            material,
            vertices.len(),
            local,
            pick(input.helper_identities),
            pick(input.helper_expressions),
            vec![],
        )?);
    }
    parts.extend(mouth(helpers, input)?);
    parts.extend(neck_cap(input)?);
    Ok(parts)
}

fn f32s(p: [f64; 3]) -> [f32; 3] {
    p.map(|c| c as f32)
}

/// The rows `meshes[k]` mapped by `f` and concatenated, f32.
fn flat(meshes: &[Vec<[f64; 3]>], f: impl Fn(&[[f64; 3]]) -> Vec<[f64; 3]>) -> Vec<[f32; 3]> {
    meshes.iter().flat_map(|m| f(m)).map(f32s).collect()
}

fn pick(mesh: &[[f64; 3]], vertices: &[u32]) -> Vec<[f64; 3]> {
    vertices.iter().map(|&v| mesh[v as usize]).collect()
}

/// Triangles in helper numbering → numbering local to the group's vertex list.
fn local_triangles(vertices: &[u32], triangles: &[[u32; 3]]) -> Vec<[u32; 3]> {
    let first = vertices.first().copied().unwrap_or(0);
    // A group's helper vertices are numbered consecutively (select).
    triangles.iter().map(|t| t.map(|v| v - first)).collect()
}

fn mean(points: &[[f64; 3]]) -> Vector3<f64> {
    points
        .iter()
        .map(|p| Vector3::from(*p))
        .sum::<Vector3<f64>>()
        / points.len().max(1) as f64
}

/// A sphere cap in rings of polar angle from the pole `axis`: vertices (unit
/// directions) and triangles counter-clockwise seen from outside (from
/// inside when `inward`). `angles` are the rings' polar angles (radians,
/// increasing); a ring at 0 or π is a single pole vertex.
fn rings(angles: &[f64], axis: f64, inward: bool) -> (Vec<Vector3<f64>>, Vec<[u32; 3]>) {
    let mut vertices = Vec::new();
    let mut starts = Vec::new();
    for &t in angles {
        starts.push(vertices.len() as u32);
        let pole = t.abs() < 1e-9 || (t - PI).abs() < 1e-9;
        let n = if pole { 1 } else { SEGMENTS };
        for s in 0..n {
            let phi = 2.0 * PI * s as f64 / SEGMENTS as f64;
            let r = t.sin();
            vertices.push(Vector3::new(r * phi.cos(), r * phi.sin(), axis * t.cos()));
        }
    }
    let count = |k: usize| {
        let end = starts.get(k + 1).copied().unwrap_or(vertices.len() as u32);
        (end - starts[k]) as usize
    };
    let mut triangles = Vec::new();
    let seg = SEGMENTS as u32;
    for k in 0..angles.len().saturating_sub(1) {
        let (a, b) = (starts[k], starts[k + 1]);
        let (na, nb) = (count(k), count(k + 1));
        for s in 0..seg {
            let s1 = (s + 1) % seg;
            let mut push = |t: [u32; 3]| triangles.push(t);
            match (na, nb) {
                (1, _) => push([a, b + s, b + s1]),
                (_, 1) => push([a + s, b, a + s1]),
                _ => {
                    push([a + s, b + s, b + s1]);
                    push([a + s, b + s1, a + s1]);
                }
            }
        }
    }
    // With the pole at +z (axis = 1) and φ counter-clockwise about +z, the
    // order (ring k, ring k+1, …) winds counter-clockwise seen from outside;
    // axis = −1 mirrors z and so the winding.
    let flip = (axis > 0.0) == inward;
    if flip {
        for t in &mut triangles {
            t.swap(1, 2);
        }
    }
    (vertices, triangles)
}

/// The three parts of one eyeball (module docs).
fn eye(
    helpers: &Helpers,
    input: &PartInputs<'_>,
    group: usize,
    side: &str,
) -> Result<Vec<FacePart>, String> {
    let vertices = &helpers.groups[group].0;
    if vertices.is_empty() {
        return Ok(vec![]);
    }
    let (p, i) = (PUPIL_DEG.to_radians(), IRIS_DEG.to_radians());
    let sclera: Vec<f64> = (0..=8).map(|k| i + (PI - i) * f64::from(k) / 8.0).collect();
    let pieces = [
        ("pupil", PartMaterial::Pupil, vec![0.0, p]),
        ("iris", PartMaterial::Iris, vec![p, 0.5 * (p + i), i]),
        ("sclera", PartMaterial::Sclera, sclera),
    ];
    // Sphere per identity: centre and radius of its helper.
    let spheres: Vec<(Vector3<f64>, f64)> = input
        .helper_identities
        .iter()
        .map(|m| {
            let pts = pick(m, vertices);
            let c = mean(&pts);
            let r = pts
                .iter()
                .map(|q| (Vector3::from(*q) - c).norm())
                .sum::<f64>()
                / pts.len() as f64;
            (c, r)
        })
        .collect();
    let shifts: Vec<Vector3<f64>> = input
        .helper_expressions
        .iter()
        .map(|d| mean(&pick(d, vertices)))
        .collect();
    let mut out = Vec::new();
    for (name, material, angles) in pieces {
        let (dirs, triangles) = rings(&angles, 1.0, false);
        let identities = spheres
            .iter()
            .flat_map(|(c, r)| dirs.iter().map(move |d| f32s((c + d * *r).into())))
            .collect();
        let expressions = shifts
            .iter()
            .flat_map(|s| dirs.iter().map(move |_| f32s((*s).into())))
            .collect();
        out.push(FacePart::try_new(
            format!("{side} eye {name}"),
            material,
            dirs.len(),
            triangles,
            identities,
            expressions,
            vec![],
        )?);
    }
    Ok(out)
}

/// Bounding box (lo, hi) of some points.
fn bbox(points: impl Iterator<Item = [f64; 3]>) -> (Vector3<f64>, Vector3<f64>) {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for p in points {
        let p = Vector3::from(p);
        lo = lo.inf(&p);
        hi = hi.sup(&p);
    }
    (lo, hi)
}

/// The mouth cup (module docs).
fn mouth(helpers: &Helpers, input: &PartInputs<'_>) -> Result<Option<FacePart>, String> {
    let (upper, lower) = (
        &helpers.groups[UPPER_TEETH].0,
        &helpers.groups[LOWER_TEETH].0,
    );
    if upper.is_empty() || lower.is_empty() {
        return Ok(None);
    }
    let angles: Vec<f64> = (0..=8)
        .map(|k| MOUTH_OPEN_DEG.to_radians() * f64::from(k) / 8.0)
        .collect();
    // Pole at −z (the back), facing inward.
    let (dirs, triangles) = rings(&angles, -1.0, true);
    // Lower-teeth share of each vertex: 0 at the top, 1 at the bottom.
    let lower_share: Vec<f64> = dirs
        .iter()
        .map(|d| (0.5 - 0.5 * d.y).clamp(0.0, 1.0))
        .collect();
    let identities = input
        .helper_identities
        .iter()
        .flat_map(|m| {
            let (lo, hi) = bbox(upper.iter().chain(lower).map(|&v| m[v as usize]));
            let (c, h) = ((lo + hi) * 0.5, (hi - lo) * 0.5);
            let r = Vector3::from(MOUTH_RADII).component_mul(&h);
            dirs.iter()
                .map(move |d| f32s((c + d.component_mul(&r)).into()))
                .collect::<Vec<_>>()
        })
        .collect();
    let expressions = input
        .helper_expressions
        .iter()
        .flat_map(|d| {
            let (u, l) = (mean(&pick(d, upper)), mean(&pick(d, lower)));
            lower_share
                .iter()
                .map(move |&w| f32s((u * (1.0 - w) + l * w).into()))
                .collect::<Vec<_>>()
        })
        .collect();
    FacePart::try_new(
        "mouth interior".to_owned(),
        PartMaterial::MouthInterior,
        dirs.len(),
        triangles,
        identities,
        expressions,
        vec![],
    )
    .map(Some)
}

/// The boundary loops of a triangle mesh: chains of directed edges used by
/// one triangle only, each loop in the triangles' edge direction.
#[must_use]
pub fn boundary_loops(triangles: &[[u32; 3]]) -> Vec<Vec<u32>> {
    use std::collections::{HashMap, HashSet};
    let edges: HashSet<(u32, u32)> = triangles
        .iter()
        .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
        .collect();
    let mut next: HashMap<u32, Vec<u32>> = HashMap::new();
    for &(a, b) in &edges {
        if !edges.contains(&(b, a)) {
            next.entry(a).or_default().push(b);
        }
    }
    for v in next.values_mut() {
        v.sort_unstable();
    }
    let mut starts: Vec<u32> = next.keys().copied().collect();
    starts.sort_unstable();
    let mut loops = Vec::new();
    for s in starts {
        while next.get(&s).is_some_and(|v| !v.is_empty()) {
            let mut chain = vec![s];
            let mut at = s;
            while let Some(b) = next.get_mut(&at).and_then(Vec::pop) {
                if b == s {
                    break;
                }
                chain.push(b);
                at = b;
            }
            loops.push(chain);
        }
    }
    loops
}

/// The neck cap (module docs): a fan over the lowest boundary loop.
fn neck_cap(input: &PartInputs<'_>) -> Result<Option<FacePart>, String> {
    let Some(base) = input.head_identities.first() else {
        return Ok(None);
    };
    let lowest = boundary_loops(input.head_triangles)
        .into_iter()
        .filter(|l| l.len() >= 8)
        .min_by(|a, b| {
            let y = |l: &Vec<u32>| mean(&pick(base, l)).y;
            y(a).total_cmp(&y(b))
        });
    let Some(rim) = lowest else {
        return Ok(None);
    };
    let n = rim.len() as u32;
    // The loop runs along the head's triangles; the cap's triangles run the
    // other way along each rim edge, so they face out of the head.
    let triangles = (0..n).map(|k| [(k + 1) % n, k, n]).collect();
    let with_centre = |m: &[[f64; 3]]| {
        let mut v = pick(m, &rim);
        v.push(mean(&v).into());
        v
    };
    FacePart::try_new(
        "neck cap".to_owned(),
        PartMaterial::Skin,
        rim.len() + 1,
        triangles,
        flat(input.head_identities, with_centre),
        flat(input.head_expressions, with_centre),
        rim.iter()
            .enumerate()
            .map(|(k, &v)| (k as u32, v))
            .collect(),
    )
    .map(Some)
}

/// The helper restriction of a `base.obj` target (helper numbering, metres).
#[must_use]
pub fn restrict(t: &super::assets::Target, compact: &[u32], scale: f64) -> HeadTarget {
    t.iter()
        .filter_map(|&(v, d)| {
            let c = *compact.get(v as usize)?;
            (c != NOT_IN_HELPERS).then(|| (c, d.map(|x| x * scale)))
        })
        .collect()
}

/// `base + Σ w · t` over helper targets.
#[must_use]
pub fn blend(base: &[[f64; 3]], targets: &[(&HeadTarget, f64)]) -> Vec<[f64; 3]> {
    let mut m = base.to_vec();
    for &(t, w) in targets {
        add(&mut m, t, w);
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rings_make_a_closed_outward_sphere() {
        let angles: Vec<f64> = (0..=6).map(|k| PI * f64::from(k) / 6.0).collect();
        let (v, t) = rings(&angles, 1.0, false);
        // Closed: every directed edge has its reverse.
        let edges: std::collections::HashSet<(u32, u32)> = t
            .iter()
            .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
            .collect();
        assert!(edges.iter().all(|&(a, b)| edges.contains(&(b, a))));
        // Outward: every triangle's normal points away from the centre.
        for tri in &t {
            let [a, b, c] = tri.map(|i| v[i as usize]);
            let n = (b - a).cross(&(c - a));
            assert!(n.dot(&(a + b + c)) > 0.0, "{tri:?} faces inward");
        }
        // Inward cup: normals toward the centre.
        let (v, t) = rings(&angles[..4], -1.0, true);
        for tri in &t {
            let [a, b, c] = tri.map(|i| v[i as usize]);
            assert!((b - a).cross(&(c - a)).dot(&(a + b + c)) < 0.0);
        }
        assert!(v.iter().all(|d| d.z <= 1e-9), "the cup is the back half");
    }

    #[test]
    fn boundary_loops_of_a_square_with_a_hole() {
        // A 3 × 3 grid of quads with the middle one missing: two loops.
        let idx = |x: u32, y: u32| y * 4 + x;
        let mut t = Vec::new();
        for y in 0..3 {
            for x in 0..3 {
                if (x, y) != (1, 1) {
                    t.push([idx(x, y), idx(x + 1, y), idx(x + 1, y + 1)]);
                    t.push([idx(x, y), idx(x + 1, y + 1), idx(x, y + 1)]);
                }
            }
        }
        let mut loops = boundary_loops(&t);
        loops.sort_by_key(Vec::len);
        assert_eq!(loops.iter().map(Vec::len).collect::<Vec<_>>(), vec![4, 12]);
        assert!(loops[0].contains(&idx(1, 1)) && loops[0].contains(&idx(2, 2)));
    }
}
