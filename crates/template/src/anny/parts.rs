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
//! - **neck cap**: closes the head's lowest boundary loop (the cut under
//!   the jaw, which climbs 6–8 cm from the throat to the nape in steps
//!   along hm08's edges) with a planar cut: a *collar* of quads from the
//!   rim (welded to the head's vertices) straight along the plane's normal
//!   `n` down to a *ring* in the plane, and a fan over (a copy of) the ring from its
//!   mean. `n` and the plane's centre `c` are fitted to the base identity's
//!   rim (least squares); identity `i`'s ring is `v − ((v − c)·n − d_i) n`
//!   of its rim vertices `v`, `d_i` [`NECK_COLLAR`] beyond its lowest one,
//!   and an expression's ring offsets are the rim's `δ − (δ·n − s_e) n`,
//!   `s_e ≥ 0` what the expression moves any identity's rim past
//!   `d_i − NECK_COLLAR`.
//!   The ring is so a fixed affine function of the rim, the plane's normal
//!   is common to every identity and expression, and every blend's ring is
//!   planar.
//!
//! `c_i` is the identity's centre (the bounding-box centre of its neutral
//! head), so the parts sit in the database's frame with the head.

use super::assets::Obj;
use super::sources::{HeadTarget, add};
use model::{FacePart, PartMaterial};
use nalgebra::{Matrix3, Vector3};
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
/// How far the neck cap's plane lies beyond the rim's lowest vertex (metres),
/// so that no collar quad is degenerate.
pub const NECK_COLLAR: f64 = 0.002;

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

/// The neck cap's cut plane (module docs): through `centre`, the base
/// identity's rim mean, perpendicular to `normal`, the direction of least
/// spread of that rim (least squares), pointing out of the head.
#[derive(Debug, Clone, Copy)]
struct Cut {
    centre: Vector3<f64>,
    normal: Vector3<f64>,
}

impl Cut {
    /// The plane fitted to `rim` (at least 3 points), `normal` turned away
    /// from `head`'s mean.
    fn fit(rim: &[[f64; 3]], head: &[[f64; 3]]) -> Self {
        let centre = mean(rim);
        let scatter = rim.iter().fold(Matrix3::zeros(), |m, p| {
            let d = Vector3::from(*p) - centre;
            m + d * d.transpose()
        });
        let eig = scatter.symmetric_eigen();
        let mut normal: Vector3<f64> = eig.eigenvectors.column(eig.eigenvalues.imin()).into();
        if normal.dot(&(centre - mean(head))) < 0.0 {
            normal = -normal;
        }
        Self { centre, normal }
    }

    /// Signed distance of `p` beyond the plane through the centre, `(p − c)·n`.
    fn height(&self, p: [f64; 3]) -> f64 {
        (Vector3::from(p) - self.centre).dot(&self.normal)
    }

    /// `v` moved along `n` to height `d`: `v − ((v − c)·n − d) n`.
    fn onto(&self, v: [f64; 3], d: f64) -> [f64; 3] {
        (Vector3::from(v) - self.normal * (self.height(v) - d)).into()
    }

    /// An offset `δ` with its normal part replaced by `s`: `δ − (δ·n − s) n`.
    fn shift(&self, delta: [f64; 3], s: f64) -> [f64; 3] {
        let d = Vector3::from(delta);
        (d - self.normal * (d.dot(&self.normal) - s)).into()
    }
}

/// The neck cap's triangles for a rim of `n` vertices numbered `0..n` (in
/// the head's boundary direction), its ring `n..2n`, the ring again `2n..3n`
/// for the fan (so the cut's edge is sharp: the collar's and the fan's
/// normals are not averaged) and the ring's centre `3n`. The head's
/// triangles run along each rim edge `k → k+1`, so the collar's run
/// `k+1 → k`, its ring edges `k → k+1` and the fan's `k+1 → k`: one
/// orientation with the head, facing out of it.
fn neck_triangles(n: u32) -> Vec<[u32; 3]> {
    let mut t = Vec::with_capacity(3 * n as usize);
    for k in 0..n {
        let k1 = (k + 1) % n;
        t.push([k1, k, n + k]);
        t.push([k1, n + k, n + k1]);
    }
    t.extend((0..n).map(|k| [2 * n + (k + 1) % n, 2 * n + k, 3 * n]));
    t
}

/// The neck cap (module docs): a collar from the head's lowest boundary
/// loop down to a plane, and a fan over its planar ring.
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
    let cut = Cut::fit(&pick(base, &rim), base);
    let heights: Vec<Vec<f64>> = input
        .head_identities
        .iter()
        .map(|m| rim.iter().map(|&v| cut.height(m[v as usize])).collect())
        .collect();
    // Each identity's plane lies NECK_COLLAR beyond its lowest rim vertex.
    let offsets: Vec<f64> = heights
        .iter()
        .map(|h| h.iter().copied().fold(f64::NEG_INFINITY, f64::max) + NECK_COLLAR)
        .collect();
    let with_ring = |rim_points: Vec<[f64; 3]>, ring: Vec<[f64; 3]>| {
        let mut v = rim_points;
        let centre: [f64; 3] = mean(&ring).into();
        v.extend(&ring);
        v.extend(ring);
        v.push(centre);
        v
    };
    let identities = input
        .head_identities
        .iter()
        .zip(&offsets)
        .flat_map(|(m, &d)| {
            let r = pick(m, &rim);
            let ring = r.iter().map(|&p| cut.onto(p, d)).collect();
            with_ring(r, ring)
        })
        .map(f32s)
        .collect();
    // An expression shifts the plane by what its worst identity's rim moves
    // past the plane less NECK_COLLAR (nothing for most), so that every convex blend's ring stays
    // beyond its rim; the plane's normal is common, so every blend's ring is
    // planar.
    let expressions = input
        .head_expressions
        .iter()
        .flat_map(|e| {
            let r = pick(e, &rim);
            let past = heights
                .iter()
                .zip(&offsets)
                .flat_map(|(h, &d)| {
                    h.iter().zip(&r).map(move |(&h, q)| {
                        h + Vector3::from(*q).dot(&cut.normal) + NECK_COLLAR - d
                    })
                })
                .fold(0.0, f64::max);
            let ring = r.iter().map(|&q| cut.shift(q, past)).collect();
            with_ring(r, ring)
        })
        .map(f32s)
        .collect();
    let n = rim.len();
    FacePart::try_new(
        "neck cap".to_owned(),
        PartMaterial::Skin,
        3 * n + 1,
        neck_triangles(n as u32),
        identities,
        expressions,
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

/// Checks a neck cap blended to `cap` (its positions) on the head blended to
/// `head` (triangles `triangles`): head and cap form one closed oriented
/// surface enclosing a positive volume, the rim is the head's boundary, the
/// ring is planar and at least half [`NECK_COLLAR`] beyond the rim (the
/// fan's copy of it in the same place), and every
/// cap triangle faces out (the collar's away from the axis through the
/// ring's centre, the fan's along the plane's outward normal). Returns the
/// longest collar edge (metres).
///
/// # Errors
/// What is wrong.
#[cfg(test)]
pub(crate) fn check_neck_cap(
    part: &FacePart,
    cap: &[Vector3<f64>],
    head: &[Vector3<f64>],
    triangles: &[[u32; 3]],
) -> Result<f64, String> {
    let nv = head.len() as u32;
    let n = part.welded().len();
    if part.vertex_count() != 3 * n + 1 || cap.len() != 3 * n + 1 {
        return Err(format!("{} vertices for a rim of {n}", cap.len()));
    }
    for k in n..2 * n {
        if (cap[k] - cap[k + n]).norm() > 1e-6 {
            return Err(format!(
                "the fan's ring vertex {} is not the collar's {k}",
                k + n
            ));
        }
    }
    // The fan's ring copies stand for the collar's ring.
    let map = |k: u32| {
        let k = if k as usize >= 2 * n && (k as usize) < 3 * n {
            k - n as u32
        } else {
            k
        };
        part.welded()
            .iter()
            .find(|&&(p, _)| p == k)
            .map_or(nv + k, |&(_, v)| v)
    };
    let all: Vec<[u32; 3]> = triangles
        .iter()
        .copied()
        .chain(part.triangles().iter().map(|t| t.map(map)))
        .collect();
    let mut edges = std::collections::HashMap::new();
    for t in &all {
        for e in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            *edges.entry(e).or_insert(0) += 1;
        }
    }
    if let Some(((a, b), _)) = edges
        .iter()
        .find(|&(&(a, b), &c)| c != 1 || edges.get(&(b, a)) != Some(&1))
    {
        return Err(format!("head + cap: edge {a} → {b} is not closed once"));
    }
    for &(k, v) in part.welded() {
        if (cap[k as usize] - head[v as usize]).norm() > 1e-5 {
            return Err(format!("rim {k} is not on head vertex {v}"));
        }
    }
    let ring = &cap[n..2 * n];
    let centre = cap[3 * n];
    let mean = ring.iter().sum::<Vector3<f64>>() / n as f64;
    if (centre - mean).norm() > 1e-5 {
        return Err("the fan's centre is not the ring's mean".into());
    }
    let scatter = ring.iter().fold(Matrix3::zeros(), |m, p| {
        m + (p - mean) * (p - mean).transpose()
    });
    let eig = scatter.symmetric_eigen();
    let k = eig.eigenvalues.imin();
    let spread = (eig.eigenvalues[k] / n as f64).max(0.0).sqrt();
    if spread > 1e-5 {
        return Err(format!("the ring is {spread} m (rms) off its plane"));
    }
    let mut normal: Vector3<f64> = eig.eigenvectors.column(k).into();
    let head_mean = head.iter().sum::<Vector3<f64>>() / head.len() as f64;
    if normal.dot(&(centre - head_mean)) < 0.0 {
        normal = -normal;
    }
    let mut longest = 0.0f64;
    for k in 0..n {
        let below = (ring[k] - cap[k]).dot(&normal);
        if below < 0.5 * NECK_COLLAR {
            return Err(format!("ring {k} only {below} m beyond the rim"));
        }
        longest = longest.max((ring[k] - cap[k]).norm());
    }
    for (j, t) in part.triangles().iter().enumerate() {
        let [a, b, c] = t.map(|i| cap[i as usize]);
        let face = (b - a).cross(&(c - a));
        if face.norm() < 1e-9 {
            return Err(format!("cap triangle {j} {t:?} is degenerate"));
        }
        let out = if j < 2 * n {
            let m = (a + b + c) / 3.0 - centre;
            m - normal * m.dot(&normal)
        } else {
            normal
        };
        if face.dot(&out) <= 0.0 {
            return Err(format!("cap triangle {j} {t:?} faces inward"));
        }
    }
    let q = |i: u32| {
        if i < nv {
            head[i as usize]
        } else {
            cap[(i - nv) as usize]
        }
    };
    let volume: f64 = all
        .iter()
        .map(|t| q(t[0]).dot(&q(t[1]).cross(&q(t[2]))) / 6.0)
        .sum();
    if volume <= 0.0 {
        return Err(format!("head + cap enclose {volume} m³"));
    }
    Ok(longest)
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

    /// Vertex positions of several meshes.
    type Meshes = Vec<Vec<[f64; 3]>>;

    /// A small open "head": a sphere with its pole at +y, open below 120°
    /// from it, the open rim jagged (a tilt and a zigzag along y), in a few
    /// identities (scaled, stretched) and expressions (the rim's front drops).
    fn small_head() -> (Meshes, Meshes, Vec<[u32; 3]>) {
        let angles: Vec<f64> = (0..=8).map(|k| 2.1 * f64::from(k) / 8.0).collect();
        let (dirs, triangles) = rings(&angles, 1.0, false);
        let last = dirs.len() - SEGMENTS;
        // (x, y, z) → (x, z, −y) is a rotation: pole at +y, winding kept.
        let base: Vec<Vector3<f64>> = dirs
            .iter()
            .enumerate()
            .map(|(k, d)| {
                let mut p = Vector3::new(d.x, d.z, -d.y) * 0.1;
                if k >= last {
                    let s = (k - last) as f64;
                    p.y += 0.03 * p.z + if s as usize % 2 == 0 { 0.008 } else { -0.004 };
                }
                p
            })
            .collect();
        let identities = [(1.0, 1.0), (1.2, 0.9), (0.85, 1.15)]
            .iter()
            .map(|&(s, h)| {
                base.iter()
                    .map(|p| [p.x * s, p.y * s * h, p.z * s])
                    .collect()
            })
            .collect();
        let expressions = (0..3)
            .map(|e| {
                base.iter()
                    .enumerate()
                    .map(|(k, p)| {
                        let drop = if k >= last && p.z > 0.0 {
                            0.004 * f64::from(e)
                        } else {
                            0.0
                        };
                        [0.001 * f64::from(e) * p.x, -drop, 0.0]
                    })
                    .collect()
            })
            .collect();
        (identities, expressions, triangles)
    }

    #[test]
    fn the_neck_cap_is_a_closed_outward_collar_with_a_planar_ring() {
        let (ids, exs, triangles) = small_head();
        let input = PartInputs {
            helper_identities: &[],
            helper_expressions: &[],
            head_identities: &ids,
            head_expressions: &exs,
            head_triangles: &triangles,
        };
        let cap = neck_cap(&input).unwrap().expect("an open head has a cap");
        assert_eq!(cap.welded().len(), SEGMENTS);
        // Convex blends (seeded): the rim is the head's boundary, the ring
        // planar and beyond it, every triangle facing out.
        let mut rng = crate::rng::SplitMix64::new(7);
        let mut simplex = |k: usize| {
            let w: Vec<f64> = (0..k).map(|_| rng.uniform() + 1e-3).collect();
            let s: f64 = w.iter().sum();
            w.into_iter().map(|x| x / s).collect::<Vec<_>>()
        };
        for trial in 0..20 {
            let (alpha, beta) = if trial < 9 {
                let one = |k: usize| (0..3).map(|j| f64::from(u8::from(j == k))).collect();
                (one(trial / 3), one(trial % 3))
            } else {
                (simplex(3), simplex(3))
            };
            let head: Vec<Vector3<f64>> = (0..ids[0].len())
                .map(|v| {
                    (0..3).fold(Vector3::zeros(), |acc, i| {
                        acc + Vector3::from(ids[i][v]) * alpha[i]
                    }) + (0..3).fold(Vector3::zeros(), |acc, e| {
                        acc + Vector3::from(exs[e][v]) * beta[e]
                    })
                })
                .collect();
            let p: Vec<Vector3<f64>> = cap
                .try_blend(&alpha, &beta)
                .unwrap()
                .iter()
                .map(|q| Vector3::from(*q).cast())
                .collect();
            if let Err(e) = check_neck_cap(&cap, &p, &head, &triangles) {
                panic!("blend {alpha:?} {beta:?}: {e}");
            }
        }
    }
}
