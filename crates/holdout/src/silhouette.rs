//! Where a landmark detector puts the jaw points: the cheek's silhouette on
//! the side turned away from the camera.
//!
//! Detectors report jaw points 0–16 on the visible outline of the face. On
//! the side turned towards the camera (and at yaw 0) the outline runs along
//! the jaw itself, where the template's jaw vertices are (they were placed
//! from a detector's output on frontal renders); on the side turned away
//! the jaw vertices rotate behind the cheek and the outline is the cheek's
//! *occluding contour*: the surface points whose normal is perpendicular to
//! the viewing ray. This module computes it from the posed mesh, by geometry
//! alone (independent of any fitting method's correspondence search):
//!
//! 1. vertex normals `n_v` (area-weighted sums of the counter-clockwise
//!    triangle normals, outward), and the facing value `g(X) = n̂(X)·ê(X)`,
//!    `ê` the unit direction from `X` to the camera (`+z` for weak perspective);
//! 2. jaw point `k` is *turned away* when the outward side axis of its half
//!    of the face, `a = R·(s, 0, 0)` (`s = −1` for points 0–7, the subject's
//!    right; `+1` for 9–16), points away from the camera at the jaw vertex:
//!    `a·ê(J_k) < 0`. Point 8 (the chin) and points on the side turned
//!    towards the camera stay on their vertex;
//! 3. for a turned-away point, the *section plane* through the jaw vertex
//!    `J_k` that holds the head's front–back axis (+z) and is perpendicular
//!    to the jaw curve seen from the front (normal: the head-frame (x, y)
//!    part of `J_{k+1} − J_{k−1}`; horizontal planes at the upper jaw, tilted
//!    ones towards the chin) cuts
//!    the mesh; on every cut segment (one per crossed triangle, ends
//!    interpolated linearly along the edges, with their normals) a sign change
//!    of `g` is a point of the occluding contour, found by linear
//!    interpolation of `g` along the segment;
//! 4. candidates are kept on the jaw point's side of the face, in front of
//!    it and off the nose and eyes (head frame: `s·x > 0`, `z ≥ z(J_k) −
//!    1 cm`, within 12 cm of `J_k`; seen from the front, outside the convex
//!    hull of the nose landmarks 27–35 widened by 8 mm, and 1 cm or more from
//!    the eye landmarks 36–47), which leaves out the nose, the eye openings
//!    and the ear (detectors do not put the jaw on the nose; they do on the
//!    lips' outline at large yaw); of those, the
//!    *visible* one (no triangle crosses the ray to the camera from the point
//!    lifted 2 mm off the surface along its normal) that projects outermost
//!    along the image direction of the jaw's outward normal (the frontal-plane
//!    normal of the jaw curve at `k`, pointing away from the nose tip, rotated
//!    with the head: sideways at the upper jaw, downwards at the chin) is the
//!    outline point; the jaw vertex itself competes while it still faces the
//!    camera (so the outline leaves the vertex continuously as the face turns,
//!    and interior folds less outward than the vertex never win). When every
//!    candidate is hidden (at large yaw the nose and the lips hide the far
//!    cheek's contour), the outermost hidden one is taken, as a detector
//!    guesses the contour it cannot see, and the point is marked invisible.
//!    When there is no candidate at all, the point stays on its vertex.

use crate::generator::{Camera, JAW_POINTS};
use dlm::LANDMARK_COUNT;
use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// A point is tested for visibility this far (metres) off the surface along
/// its normal: at a contour the viewing ray grazes the (faceted) surface,
/// which must not count as occlusion, while real occluders (the nose, the
/// other cheek) are centimetres away.
const LIFT: f64 = 0.002;
/// Hits closer than this (metres) to the lifted point do not occlude it.
const OCCLUSION_SKIP: f64 = 0.0005;
/// The nose's hull counts this much (metres, frontal view) wider.
const HULL_MARGIN: f64 = 0.008;
/// Candidates lie within this distance (metres) of the jaw vertex.
const REACH: f64 = 0.12;
/// Candidates lie no more than this (metres) behind the jaw vertex (head frame z).
const BEHIND: f64 = 0.01;
/// Nose landmarks (27–35): no outline inside their hull (widened by [`HULL_MARGIN`]).
const NOSE: std::ops::Range<usize> = 27..36;
/// Eye landmarks (36–47): no outline within [`EYE_MARGIN`] of them.
const EYES: std::ops::Range<usize> = 36..48;
/// Distance (metres, frontal view) from the eye landmarks that counts as the eye.
const EYE_MARGIN: f64 = 0.01;

/// A mesh posed in camera coordinates, with what visibility tests need.
#[derive(Debug, Clone)]
pub struct PosedMesh<'a> {
    points: Vec<Vector3<f64>>,
    normals: Vec<Vector3<f64>>,
    triangles: &'a [[u32; 3]],
    camera: &'a Camera,
    /// Pixel bounding box of each triangle: `[min x, min y, max x, max y]`.
    boxes: Vec<[f64; 4]>,
}

impl<'a> PosedMesh<'a> {
    /// Poses `points` (camera coordinates) on `triangles` seen by `camera`.
    ///
    /// # Panics
    /// When a triangle index is out of range.
    #[must_use]
    pub fn new(points: Vec<Vector3<f64>>, triangles: &'a [[u32; 3]], camera: &'a Camera) -> Self {
        let mut normals = vec![Vector3::zeros(); points.len()];
        for t in triangles {
            let [a, b, c] = t.map(|i| points[i as usize]);
            let n = (b - a).cross(&(c - a));
            for &i in t {
                normals[i as usize] += n;
            }
        }
        for n in &mut normals {
            *n = n.try_normalize(1e-300).unwrap_or_else(Vector3::zeros);
        }
        let pixels: Vec<[f64; 2]> = points.iter().map(|p| camera.project(p)).collect();
        let boxes = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| pixels[i as usize]);
                [
                    a[0].min(b[0]).min(c[0]),
                    a[1].min(b[1]).min(c[1]),
                    a[0].max(b[0]).max(c[0]),
                    a[1].max(b[1]).max(c[1]),
                ]
            })
            .collect();
        Self {
            points,
            normals,
            triangles,
            camera,
            boxes,
        }
    }

    /// The vertices, camera coordinates.
    #[must_use]
    pub fn points(&self) -> &[Vector3<f64>] {
        &self.points
    }

    /// The unit vertex normals (outward), camera coordinates.
    #[must_use]
    pub fn normals(&self) -> &[Vector3<f64>] {
        &self.normals
    }

    /// `g = n̂·ê`: positive where the surface faces the camera.
    #[must_use]
    pub fn facing(&self, x: &Vector3<f64>, n: &Vector3<f64>) -> f64 {
        n.try_normalize(1e-300)
            .map_or(0.0, |n| n.dot(&self.camera.towards_camera(x)))
    }

    /// True when no triangle crosses the ray from `x + 2 mm·n̂` (the surface
    /// point `x` lifted along its normal `n`) to the camera (Möller–Trumbore
    /// on the triangles whose pixel box holds the projection of that point).
    #[must_use]
    pub fn visible(&self, x: &Vector3<f64>, n: &Vector3<f64>) -> bool {
        let x = &(x + LIFT * n.try_normalize(1e-300).unwrap_or_else(Vector3::zeros));
        let dir = self.camera.towards_camera(x);
        let length = self.camera.ray_length(x);
        let [u, v] = self.camera.project(x);
        for (t, b) in self.triangles.iter().zip(&self.boxes) {
            if u < b[0] - 0.5 || u > b[2] + 0.5 || v < b[1] - 0.5 || v > b[3] + 0.5 {
                continue;
            }
            let [p0, p1, p2] = t.map(|i| self.points[i as usize]);
            let (e1, e2) = (p1 - p0, p2 - p0);
            let h = dir.cross(&e2);
            let det = e1.dot(&h);
            if det.abs() < 1e-18 {
                continue;
            }
            let s = x - p0;
            let bu = s.dot(&h) / det;
            if !(0.0..=1.0).contains(&bu) {
                continue;
            }
            let q = s.cross(&e1);
            let bv = dir.dot(&q) / det;
            if bv < 0.0 || bu + bv > 1.0 {
                continue;
            }
            let d = e2.dot(&q) / det;
            if d > OCCLUSION_SKIP && d < length {
                return false;
            }
        }
        true
    }
}

/// The jaw points of the outline variant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JawOutline {
    /// The 17 reported jaw points in camera coordinates, metres (the jaw
    /// vertex where the point did not move).
    pub points_3d: [[f64; 3]; JAW_POINTS],
    /// The point's side of the face is turned away from the camera.
    pub turned_away: [bool; JAW_POINTS],
    /// The point moved to the silhouette.
    pub moved: [bool; JAW_POINTS],
    /// The reported point is visible (false: a hidden contour point or jaw
    /// vertex, reported where a detector would guess it).
    pub visible: [bool; JAW_POINTS],
}

/// `−1` for jaw points 0–7 (the subject's right), `+1` for 9–16, `None` for the chin.
fn side(k: usize) -> Option<f64> {
    match k {
        0..=7 => Some(-1.0),
        9..=16 => Some(1.0),
        _ => None,
    }
}

/// The outline jaw points of a posed face (see the module docs).
#[must_use]
pub fn outline_jaw(
    mesh: &PosedMesh<'_>,
    rotation: &Rotation3<f64>,
    landmark_vertices: &[u32; LANDMARK_COUNT],
) -> JawOutline {
    let mut out = JawOutline {
        points_3d: [[0.0; 3]; JAW_POINTS],
        turned_away: [false; JAW_POINTS],
        moved: [false; JAW_POINTS],
        visible: [false; JAW_POINTS],
    };
    for k in 0..JAW_POINTS {
        let j = mesh.points[landmark_vertices[k] as usize];
        let away = side(k).is_some_and(|s| {
            (rotation * Vector3::new(s, 0.0, 0.0)).dot(&mesh.camera.towards_camera(&j)) < 0.0
        });
        out.turned_away[k] = away;
        let contour = if away {
            contour_point(mesh, rotation, landmark_vertices, k)
        } else {
            None
        };
        let (p, moved, visible) = match contour {
            Some((c, visible)) => (c, c != j, visible),
            None => (
                j,
                false,
                mesh.visible(&j, &mesh.normals[landmark_vertices[k] as usize]),
            ),
        };
        out.points_3d[k] = [p.x, p.y, p.z];
        out.moved[k] = moved;
        out.visible[k] = visible;
    }
    out
}

/// The occluding-contour point of jaw point `k`'s section (steps 3 and 4 of
/// the module docs), whichever way the face is turned, and whether it is
/// visible; `None` for the chin (8) or when the section has no contour point
/// near the jaw.
#[must_use]
pub fn contour_point(
    mesh: &PosedMesh<'_>,
    rotation: &Rotation3<f64>,
    landmark_vertices: &[u32; LANDMARK_COUNT],
    k: usize,
) -> Option<(Vector3<f64>, bool)> {
    let s = side(k)?;
    let at = |i: usize| mesh.points[landmark_vertices[i] as usize];
    let j = at(k);
    let centre = Vector3::from(mesh.camera.head_centre);
    let head = |x: &Vector3<f64>| rotation.inverse() * (x - centre);
    // the jaw's tangent in the head frame's frontal (x, y) plane
    let t = rotation.inverse() * (at((k + 1).min(JAW_POINTS - 1)) - at(k.saturating_sub(1)));
    let normal = rotation * Vector3::new(t.x, t.y, 0.0).try_normalize(1e-12)?;
    let jh = head(&j);
    // outward: the jaw curve's normal in the frontal plane, away from the nose tip
    let mut o = Vector3::new(-t.y, t.x, 0.0);
    let from_nose = jh - head(&at(dlm::scheme::NOSE_TIP));
    if o.x * from_nose.x + o.y * from_nose.y < 0.0 {
        o = -o;
    }
    let a = rotation * o;
    let out_dir = nalgebra::Vector2::new(a.x, -a.y).try_normalize(1e-12)?;
    let frontal = |i: usize| {
        let h = head(&at(i));
        [h.x, h.y]
    };
    let inner = convex_hull(NOSE.map(frontal).collect());
    let eyes: Vec<[f64; 2]> = EYES.map(frontal).collect();
    let near_eye = |q: [f64; 2]| {
        eyes.iter()
            .any(|e| (e[0] - q[0]).hypot(e[1] - q[1]) < EYE_MARGIN)
    };
    let mut candidates: Vec<(f64, Vector3<f64>, Vector3<f64>)> = Vec::new();
    for t in mesh.triangles {
        let d = t.map(|i| normal.dot(&(mesh.points[i as usize] - j)));
        let above = d.map(|x| x >= 0.0);
        if above[0] == above[1] && above[1] == above[2] {
            continue;
        }
        // the two edge crossings of the plane
        let mut ends = Vec::with_capacity(2);
        for (e0, e1) in [(0, 1), (1, 2), (2, 0)] {
            if above[e0] != above[e1] {
                let l = d[e0] / (d[e0] - d[e1]);
                let (a0, a1) = (t[e0] as usize, t[e1] as usize);
                let x = mesh.points[a0] + l * (mesh.points[a1] - mesh.points[a0]);
                let n = mesh.normals[a0] + l * (mesh.normals[a1] - mesh.normals[a0]);
                ends.push((x, n, mesh.facing(&x, &n)));
            }
        }
        let [(x0, n0, g0), (x1, n1, g1)] = [ends[0], ends[1]];
        if g0 * g1 >= 0.0 || (g0 * g1).is_nan() {
            continue;
        }
        let m = g0 / (g0 - g1);
        let c = x0 + m * (x1 - x0);
        let cn = n0 + m * (n1 - n0);
        let ch = head(&c);
        if s * ch.x <= 0.0
            || ch.z < jh.z - BEHIND
            || (c - j).norm() > REACH
            || near_hull(&inner, [ch.x, ch.y], HULL_MARGIN)
            || near_eye([ch.x, ch.y])
        {
            continue;
        }
        let p = mesh.camera.project(&c);
        candidates.push((out_dir.x * p[0] + out_dir.y * p[1], c, cn));
    }
    // the jaw vertex itself, while it faces the camera
    let jn = mesh.normals[landmark_vertices[k] as usize];
    if mesh.facing(&j, &jn) > 0.0 {
        let p = mesh.camera.project(&j);
        candidates.push((out_dir.x * p[0] + out_dir.y * p[1], j, jn));
    }
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0));
    let outermost = candidates.first().map(|(_, c, _)| (*c, false));
    candidates
        .iter()
        .find(|(_, c, n)| mesh.visible(c, n))
        .map(|(_, c, _)| (*c, true))
        .or(outermost)
}

/// The convex hull (counter-clockwise, Andrew's monotone chain) of 2D points.
fn convex_hull(mut p: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let points: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in points {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// True when `q` is inside the counter-clockwise convex polygon `hull` or
/// within `margin` of it.
fn near_hull(hull: &[[f64; 2]], q: [f64; 2], margin: f64) -> bool {
    inside(hull, q)
        || (0..hull.len()).any(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
            let (ab, aq) = ([b[0] - a[0], b[1] - a[1]], [q[0] - a[0], q[1] - a[1]]);
            let l2 = ab[0] * ab[0] + ab[1] * ab[1];
            let t = if l2 > 0.0 {
                ((aq[0] * ab[0] + aq[1] * ab[1]) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (aq[0] - t * ab[0]).hypot(aq[1] - t * ab[1]) < margin
        })
}

/// True when `q` is inside the counter-clockwise convex polygon `hull`.
fn inside(hull: &[[f64; 2]], q: [f64; 2]) -> bool {
    hull.len() >= 3
        && (0..hull.len()).all(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
            (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0]) >= 0.0
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_and_inside() {
        let h = convex_hull(vec![
            [0.0, 0.0],
            [1.0, 0.0],
            [1.0, 1.0],
            [0.0, 1.0],
            [0.5, 0.5],
            [0.2, 0.9],
        ]);
        assert_eq!(h.len(), 4);
        assert!(inside(&h, [0.5, 0.5]));
        assert!(!inside(&h, [1.5, 0.5]));
        assert!(!inside(&h, [0.5, -0.1]));
        assert!(near_hull(&h, [0.5, -0.1], 0.2));
        assert!(!near_hull(&h, [0.5, -0.3], 0.2));
    }
}
