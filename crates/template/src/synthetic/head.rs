//! The synthetic mean head: a closed, star-shaped surface `r(d)·d` over unit
//! directions `d`, triangulated as a latitude/longitude grid plus two pole
//! fans, denser towards the face.
//!
//! The radius is `r(d) = r_e(d) + f(d) + Σ_k w_k φ(|d − d_k|)`: `r_e` an
//! off-centre ellipsoid (the skull), `f` a few smooth facial features (lower
//! face mass, nose ridge, eye sockets) and a Gaussian radial-basis correction
//! `φ(s) = exp(−s²/2σ²)` whose weights solve `(Φ + λI) w = r` so the surface
//! passes through every point of the mean face ([`MEAN_FACE`]), where
//! `d_k` are the mean-face directions and `r_k = |L_k| − (r_e + f)(d_k)`.

use super::mean_face::MEAN_FACE;
use super::shape::{gauss2, smoothstep};
use dlm::LANDMARK_COUNT;
use nalgebra::{DMatrix, DVector, Vector3};
use std::f64::consts::PI;

/// Width of the radial-basis correction, as a chord between unit directions
/// (≈ 7 mm on the face).
const RBF_SIGMA: f64 = 0.07;
/// Tikhonov regularisation of the radial-basis solve.
const RBF_LAMBDA: f64 = 1e-9;
/// Longitude warp: the grid is `1/(1 − β)` times denser at the front.
const LON_WARP: f64 = 0.6;
/// Latitude warp: the grid is `1/(1 − γ)` times denser at the equator.
const LAT_WARP: f64 = 0.5;

/// The mean head: positions, triangles, uvs and the landmark vertices.
pub(crate) struct Head {
    pub positions: Vec<Vector3<f64>>,
    pub triangles: Vec<[u32; 3]>,
    pub uvs: Vec<[f32; 2]>,
    pub landmark_vertices: [u32; LANDMARK_COUNT],
}

/// Grid size `(rows, cols)` with `rows·cols + 2 ≈ vertices`, `cols ≈ 1.5 rows`.
pub(crate) fn grid_size(vertices: usize) -> (usize, usize) {
    let n = vertices.saturating_sub(2).max(1) as f64;
    let rows = (n / 1.5).sqrt().round().max(12.0) as usize;
    let cols = ((n / rows as f64).round() as usize).max(18);
    (rows, cols)
}

/// Unit direction of grid parameters `u` (longitude, 0 at the front, towards
/// +x) and `v ∈ (0, 1)` (latitude, 0 at the bottom).
fn direction(u: f64, v: f64) -> Vector3<f64> {
    let lon = 2.0 * PI * u - LON_WARP * (2.0 * PI * u).sin();
    let t = v - 0.5;
    let lat = PI * t - 0.5 * LAT_WARP * (2.0 * PI * t).sin();
    Vector3::new(lat.cos() * lon.sin(), lat.sin(), lat.cos() * lon.cos())
}

/// Distance along unit `d` from the origin to the skull ellipsoid.
fn ellipsoid_radius(d: &Vector3<f64>) -> f64 {
    const C: [f64; 3] = [0.0, 0.005, -0.005];
    const A: [f64; 3] = [0.078, 0.125, 0.095];
    // |(t d − c) / a|² = 1  →  α t² − 2 β t + γ = 0.
    let (mut a, mut b, mut g) = (0.0, 0.0, -1.0);
    for i in 0..3 {
        a += (d[i] / A[i]).powi(2);
        b += d[i] * C[i] / (A[i] * A[i]);
        g += (C[i] / A[i]).powi(2);
    }
    (b + (b * b - a * g).sqrt()) / a
}

/// Smooth facial features as a radial offset at skull point `p`.
fn features(p: &Vector3<f64>) -> f64 {
    let front = smoothstep(0.0, 0.05, p.z);
    // The jaw and chin: the lower face stands forward of the skull.
    let jaw = 0.050 * gauss2(p, [0.0, -0.088], [0.040, 0.026]);
    // Nose ridge: height grows from the nasion to the tip, then drops to the lip.
    let t = ((0.014 - p.y) / 0.042).clamp(0.0, 1.0);
    let cut = 1.0 - smoothstep(-0.030, -0.043, p.y);
    let top = smoothstep(0.030, 0.012, p.y);
    let width = 0.006 + 0.006 * t;
    let nose = (0.004 + 0.022 * t) * cut * top * (-0.5 * (p.x / width).powi(2)).exp();
    // Eye sockets.
    let eyes = -0.006
        * (gauss2(p, [-0.032, 0.010], [0.014, 0.009]) + gauss2(p, [0.032, 0.010], [0.014, 0.009]));
    front * (jaw + nose + eyes)
}

fn base_radius(d: &Vector3<f64>) -> f64 {
    let r = ellipsoid_radius(d);
    r + features(&(d * r))
}

/// The radial-basis correction through the mean face.
struct Correction {
    centres: Vec<Vector3<f64>>,
    weights: DVector<f64>,
}

impl Correction {
    fn new() -> Self {
        let centres: Vec<Vector3<f64>> = MEAN_FACE
            .iter()
            .map(|p| Vector3::from(*p).normalize())
            .collect();
        let n = centres.len();
        let phi = DMatrix::from_fn(n, n, |i, j| {
            rbf((centres[i] - centres[j]).norm()) + if i == j { RBF_LAMBDA } else { 0.0 }
        });
        let rhs = DVector::from_fn(n, |k, _| {
            Vector3::from(MEAN_FACE[k]).norm() - base_radius(&centres[k])
        });
        // Φ is a Gaussian kernel matrix of distinct centres: symmetric positive
        // definite; fall back to zero correction if rounding ever breaks that.
        let weights = phi
            .cholesky()
            .map_or_else(|| DVector::zeros(n), |c| c.solve(&rhs));
        Self { centres, weights }
    }

    fn at(&self, d: &Vector3<f64>) -> f64 {
        self.centres
            .iter()
            .zip(self.weights.iter())
            .map(|(c, w)| w * rbf((d - c).norm()))
            .sum()
    }
}

fn rbf(s: f64) -> f64 {
    (-0.5 * (s / RBF_SIGMA).powi(2)).exp()
}

/// Builds the mean head with about `vertices` vertices.
pub(crate) fn mean_head(vertices: usize) -> Head {
    let (rows, cols) = grid_size(vertices);
    let correction = Correction::new();
    let mut positions = Vec::with_capacity(rows * cols + 2);
    let mut uvs = Vec::with_capacity(rows * cols + 2);
    let surface = |d: Vector3<f64>| d * (base_radius(&d) + correction.at(&d));
    for j in 0..rows {
        let v = (j as f64 + 1.0) / (rows as f64 + 1.0);
        for i in 0..cols {
            let u = i as f64 / cols as f64;
            positions.push(surface(direction(u, v)));
            uvs.push([u as f32, v as f32]);
        }
    }
    positions.push(surface(-Vector3::y()));
    uvs.push([0.5, 0.0]);
    positions.push(surface(Vector3::y()));
    uvs.push([0.5, 1.0]);

    let at = |j: usize, i: usize| (j * cols + i % cols) as u32;
    let (south, north) = ((rows * cols) as u32, (rows * cols + 1) as u32);
    let mut triangles = Vec::with_capacity(2 * rows * cols);
    for j in 0..rows - 1 {
        for i in 0..cols {
            let (a, b, c, d) = (at(j, i), at(j, i + 1), at(j + 1, i + 1), at(j + 1, i));
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    for i in 0..cols {
        triangles.push([south, at(0, i + 1), at(0, i)]);
        triangles.push([at(rows - 1, i), at(rows - 1, i + 1), north]);
    }

    let landmark_vertices = pick_landmark_vertices(&positions);
    Head {
        positions,
        triangles,
        uvs,
        landmark_vertices,
    }
}

/// For each mean-face point in turn, the nearest vertex (by direction from
/// the head centre) not already taken by an earlier landmark, so the 68
/// landmark vertices are distinct even on coarse grids.
fn pick_landmark_vertices(positions: &[Vector3<f64>]) -> [u32; LANDMARK_COUNT] {
    let dirs: Vec<Vector3<f64>> = positions.iter().map(|p| p.normalize()).collect();
    let mut taken = vec![false; positions.len()];
    let mut out = [0u32; LANDMARK_COUNT];
    for (k, l) in MEAN_FACE.iter().enumerate() {
        let target = Vector3::from(*l).normalize();
        let best = dirs
            .iter()
            .enumerate()
            .filter(|(v, _)| !taken[*v])
            .min_by(|(_, a), (_, b)| {
                (*a - target)
                    .norm_squared()
                    .total_cmp(&(*b - target).norm_squared())
            })
            .map_or(0, |(v, _)| v);
        taken[best] = true;
        out[k] = best as u32;
    }
    out
}
