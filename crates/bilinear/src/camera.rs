//! Cameras: scaled orthographic (weak perspective) and perspective.
//!
//! # Convention
//! `rotation` is the head pose `R_head` of the project (`psks` and `regen`):
//! a head-frame point X (template frame: +x the subject's left, +y up, +z out
//! of the face) goes to camera coordinates `Y = R_head·X` in glTF camera axes
//! (+x right, +y up, +z towards the camera). Then
//!
//! ```text
//! scaled orthographic:  pixel = (s·Y_x + t_x,  −s·Y_y + t_y)
//! perspective:          Y = R_head·X + T,  d = −Y_z > 0,
//!                       pixel = (c_x + f·Y_x/d,  c_y − f·Y_y/d)
//! ```
//!
//! (f the focal length in pixels, c the principal point). The orthographic
//! camera is the perspective one with `f/d = s` held fixed as `d → ∞`;
//! [`InverseDepth`] parametrises both by `(s, t, κ = 1/d)`, κ = 0 the
//! orthographic one, so that one fit can choose between them.
//!
//! # Pose update
//! Both are fitted by Gauss–Newton on `(ω, s, t)` or `(ω, T)` with the left
//! perturbation `R ← exp([ω]×)·R` (so `∂Y/∂ω = −[R X]×`), a few steps from the
//! current estimate; each step solves a 6 × 6 normal system.

use nalgebra::{Matrix6, Rotation3, Vector3, Vector6};

/// How the image was formed.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraModel {
    /// Scaled orthographic projection (weak perspective): distant faces.
    Orthographic,
    /// Perspective with a known focal length and principal point, pixels.
    Perspective {
        /// Focal length, pixels.
        focal_px: f64,
        /// Principal point (usually the image centre), pixels.
        principal_point: [f64; 2],
    },
    /// Perspective with the focal length estimated (a 1D search over the
    /// face's distance in units of the focal length), principal point given.
    PerspectiveEstimated {
        /// Principal point, pixels.
        principal_point: [f64; 2],
    },
    /// Perspective with the focal length a parameter of the joint fit (log f,
    /// the seventh pose parameter, with a weak prior σ(log f) = 1 around the
    /// start): one fit, not a search. Starts with the face `distance_iod`
    /// inter-ocular distances of the model's mean face away.
    PerspectiveJoint {
        /// Principal point, pixels.
        principal_point: [f64; 2],
        /// Starting distance, in 3D inter-ocular distances of the mean face.
        distance_iod: f64,
    },
    /// Weak perspective extended by the inverse depth κ ≥ 0 as a seventh
    /// pose parameter ([`InverseDepth`]): the fit starts orthographic (κ = 0)
    /// and moves into perspective only as far as the landmarks ask, with the
    /// bound κ ≥ 0 keeping weak perspective reachable. One fit chooses
    /// between the two cameras.
    InverseDepth {
        /// Principal point, pixels.
        principal_point: [f64; 2],
    },
}

/// The projection part of a [`Camera`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Projection {
    /// `pixel = (s·Y_x + t_x, −s·Y_y + t_y)`.
    ScaledOrthographic {
        /// Pixels per template unit (metre).
        scale: f64,
        /// Image position of the head-frame origin, pixels.
        translation: [f64; 2],
    },
    /// `pixel = (c_x + f·Y_x/d, c_y − f·Y_y/d)`, `Y = R X + T`, `d = −Y_z`.
    Perspective {
        /// Focal length, pixels.
        focal_px: f64,
        /// Principal point, pixels.
        principal_point: [f64; 2],
        /// `T`: the head-frame origin in camera coordinates (metres; `T_z < 0`).
        translation: [f64; 3],
    },
}

/// A fitted camera: head pose and projection (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// `R_head`.
    pub rotation: Rotation3<f64>,
    /// The projection.
    pub projection: Projection,
}

impl Camera {
    /// The pixel of a head-frame point.
    #[must_use]
    pub fn project(&self, x: [f64; 3]) -> [f64; 2] {
        let y = self.rotation * Vector3::from(x);
        match self.projection {
            Projection::ScaledOrthographic { scale, translation } => {
                [scale * y.x + translation[0], -scale * y.y + translation[1]]
            }
            Projection::Perspective {
                focal_px,
                principal_point: c,
                translation: t,
            } => {
                let d = -(y.z + t[2]);
                [
                    c[0] + focal_px * (y.x + t[0]) / d,
                    c[1] - focal_px * (y.y + t[1]) / d,
                ]
            }
        }
    }

    /// `∂pixel/∂X` at a head-frame point (2 × 3, rows).
    #[must_use]
    pub fn jacobian(&self, x: [f64; 3]) -> [[f64; 3]; 2] {
        let r = self.rotation.matrix();
        let row = |i: usize| [r[(i, 0)], r[(i, 1)], r[(i, 2)]];
        let (r0, r1, r2) = (row(0), row(1), row(2));
        match self.projection {
            Projection::ScaledOrthographic { scale, .. } => {
                [r0.map(|v| scale * v), r1.map(|v| -scale * v)]
            }
            Projection::Perspective {
                focal_px: f,
                translation: t,
                ..
            } => {
                let y = self.rotation * Vector3::from(x) + Vector3::from(t);
                let d = -y.z;
                let (a, b) = (f / d, f / (d * d));
                [
                    std::array::from_fn(|c| a * r0[c] + b * y.x * r2[c]),
                    std::array::from_fn(|c| -a * r1[c] - b * y.y * r2[c]),
                ]
            }
        }
    }

    /// The direction to the camera in the head frame, `Rᵀ e_z`.
    #[must_use]
    pub fn view_direction(&self) -> Vector3<f64> {
        self.rotation.inverse() * Vector3::z()
    }

    /// The scale in pixels per metre at the head-frame origin (`s`, or `f/d`).
    #[must_use]
    pub fn scale_at_origin(&self) -> f64 {
        match self.projection {
            Projection::ScaledOrthographic { scale, .. } => scale,
            Projection::Perspective {
                focal_px,
                translation,
                ..
            } => focal_px / -translation[2],
        }
    }
}

/// The 2D similarity that takes the orthographic projection of `x` under
/// `rotation` best onto `points`, folded into the camera: the returned
/// rotation includes the in-plane rotation. `None` when the projection has no size.
pub(crate) fn similarity_init(
    rotation: &Rotation3<f64>,
    x: &[[f64; 3]],
    points: &[[f64; 2]],
) -> Option<Camera> {
    let n = x.len() as f64;
    let proj: Vec<[f64; 2]> = x
        .iter()
        .map(|p| {
            let y = rotation * Vector3::from(*p);
            [y.x, -y.y]
        })
        .collect();
    let mean = |v: &[[f64; 2]]| {
        let s = v.iter().fold([0.0, 0.0], |a, p| [a[0] + p[0], a[1] + p[1]]);
        [s[0] / n, s[1] / n]
    };
    let (pm, bm) = (mean(&proj), mean(points));
    let (mut re, mut im, mut pp) = (0.0, 0.0, 0.0);
    for (p, b) in proj.iter().zip(points) {
        let (p0, p1, b0, b1) = (p[0] - pm[0], p[1] - pm[1], b[0] - bm[0], b[1] - bm[1]);
        re += p0 * b0 + p1 * b1;
        im += p0 * b1 - p1 * b0;
        pp += p0 * p0 + p1 * p1;
    }
    if !(pp > 0.0) {
        return None;
    }
    let scale = re.hypot(im) / pp;
    let psi = im.atan2(re);
    // Image rotation by ψ (y down) is the camera-frame rotation Rz(−ψ).
    let rotation = Rotation3::from_axis_angle(&Vector3::z_axis(), -psi) * rotation;
    let (c, s) = (psi.cos(), psi.sin());
    let rp = [c * pm[0] - s * pm[1], s * pm[0] + c * pm[1]];
    let translation = [bm[0] - scale * rp[0], bm[1] - scale * rp[1]];
    (scale.is_finite() && scale > 0.0).then_some(Camera {
        rotation,
        projection: Projection::ScaledOrthographic { scale, translation },
    })
}

/// The derivatives of the pixel of head-frame point `x` with respect to the
/// six pose parameters: `ω` (left perturbation), then `(s, t_x, t_y)` or `T`.
pub fn pose_rows(camera: &Camera, x: [f64; 3]) -> [[f64; 6]; 2] {
    let ry = camera.rotation * Vector3::from(x);
    let (dy, rest): ([[f64; 3]; 2], [[f64; 3]; 2]) = match camera.projection {
        Projection::ScaledOrthographic { scale, .. } => (
            [[scale, 0.0, 0.0], [0.0, -scale, 0.0]],
            [[ry.x, 1.0, 0.0], [-ry.y, 0.0, 1.0]],
        ),
        Projection::Perspective {
            focal_px: f,
            translation: t,
            ..
        } => {
            let y = ry + Vector3::from(t);
            let d = -y.z;
            let g = [
                [f / d, 0.0, f * y.x / (d * d)],
                [0.0, -f / d, -f * y.y / (d * d)],
            ];
            // ∂Y/∂T = I.
            (g, g)
        }
    };
    // ∂(ω × Y)/∂ω_k = e_k × Y.
    let wcols = [
        Vector3::new(0.0, -ry.z, ry.y),
        Vector3::new(ry.z, 0.0, -ry.x),
        Vector3::new(-ry.y, ry.x, 0.0),
    ];
    std::array::from_fn(|i| {
        let mut row = [0.0; 6];
        for k in 0..3 {
            row[k] = dy[i][0] * wcols[k].x + dy[i][1] * wcols[k].y + dy[i][2] * wcols[k].z;
            row[3 + k] = rest[i][k];
        }
        row
    })
}

/// The camera moved by a pose increment (the parameters of [`pose_rows`]);
/// `None` when it leaves the valid range (scale ≤ 0, face behind the camera)
/// or is not finite.
pub fn apply_delta(camera: &Camera, delta: &[f64]) -> Option<Camera> {
    if !delta[..6].iter().all(|v| v.is_finite()) {
        return None;
    }
    let mut c = *camera;
    c.rotation = Rotation3::new(Vector3::new(delta[0], delta[1], delta[2])) * c.rotation;
    match &mut c.projection {
        Projection::ScaledOrthographic { scale, translation } => {
            *scale += delta[3];
            translation[0] += delta[4];
            translation[1] += delta[5];
            (*scale > 0.0).then_some(c)
        }
        Projection::Perspective { translation, .. } => {
            for k in 0..3 {
                translation[k] += delta[3 + k];
            }
            (translation[2] < 0.0).then_some(c)
        }
    }
}

/// Gauss–Newton steps of the pose (see the module docs) for the model points
/// `x` against `points`; the projection kind is kept.
pub fn refine_pose(camera: &mut Camera, x: &[[f64; 3]], points: &[[f64; 2]], steps: usize) {
    refine_pose_by(camera, x, points, |_| 1.0, steps);
}

/// [`refine_pose`] minimising `Σ_j w_j² |b_j − π(x_j)|²` for the residual
/// weights `w_j = weights[j]` (one per point; a weight of 1 everywhere is
/// [`refine_pose`] to the bit).
///
/// # Panics
/// When `weights` has fewer entries than there are point pairs (the shorter
/// of `x` and `points`).
pub fn refine_pose_weighted(
    camera: &mut Camera,
    x: &[[f64; 3]],
    points: &[[f64; 2]],
    weights: &[f64],
    steps: usize,
) {
    assert!(
        weights.len() >= x.len().min(points.len()),
        "one weight per point"
    );
    refine_pose_by(camera, x, points, |j| weights[j], steps);
}

fn refine_pose_by(
    camera: &mut Camera,
    x: &[[f64; 3]],
    points: &[[f64; 2]],
    weight: impl Fn(usize) -> f64,
    steps: usize,
) {
    for _ in 0..steps {
        let mut jtj = Matrix6::<f64>::zeros();
        let mut jtr = Vector6::<f64>::zeros();
        for (j, (p, b)) in x.iter().zip(points).enumerate() {
            let pix = camera.project(*p);
            let w = weight(j);
            let res = [w * (b[0] - pix[0]), w * (b[1] - pix[1])];
            for (i, row) in pose_rows(camera, *p).iter().enumerate() {
                let row = w * Vector6::from_row_slice(row);
                jtj += row * row.transpose();
                jtr += row * res[i];
            }
        }
        // A whisker of damping keeps the system solvable for flat configurations.
        let damp = 1e-9 * jtj.trace().max(1e-300);
        for k in 0..6 {
            jtj[(k, k)] += damp;
        }
        let Some(delta) = jtj.cholesky().map(|c| c.solve(&jtr)) else {
            return;
        };
        let Some(next) = apply_delta(camera, delta.as_slice()) else {
            return;
        };
        *camera = next;
        if delta.fixed_rows::<3>(0).norm() < 1e-10 {
            return;
        }
    }
}

/// A camera in inverse-depth parameters about a principal point c:
///
/// ```text
/// Y = R_head·X,   w = 1 − κ·Y_z,
/// pixel = c + (s·Y_x + t_x − c_x,  −s·Y_y + t_y − c_y) / w
/// ```
///
/// κ = 0 is the scaled orthographic camera `(s, t)` exactly; κ > 0 is the
/// perspective camera at depth `d = 1/κ` (metres) with `f = s·d`,
/// `T = ((t_x − c_x)/s, (c_y − t_y)/s, −d)`. The pose parameters are
/// `(ω, s, t_x, t_y, κ)`; κ's bound 0 is weak perspective.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InverseDepth {
    /// `s`: pixels per metre at the head origin.
    pub scale: f64,
    /// `t`: the head origin's pixel at κ = 0.
    pub translation: [f64; 2],
    /// `κ = 1/d`, per metre.
    pub kappa: f64,
    /// `c`, pixels.
    pub principal_point: [f64; 2],
}

impl InverseDepth {
    /// The parameters of `camera` about `c` (a perspective camera keeps its
    /// own principal point).
    #[must_use]
    pub fn of(camera: &Camera, c: [f64; 2]) -> Self {
        match camera.projection {
            Projection::ScaledOrthographic { scale, translation } => Self {
                scale,
                translation,
                kappa: 0.0,
                principal_point: c,
            },
            Projection::Perspective {
                focal_px,
                principal_point: c,
                translation: t,
            } => {
                let d = -t[2];
                let s = focal_px / d;
                Self {
                    scale: s,
                    translation: [c[0] + s * t[0], c[1] - s * t[1]],
                    kappa: 1.0 / d,
                    principal_point: c,
                }
            }
        }
    }

    /// The camera of these parameters under `rotation`: scaled orthographic
    /// at κ = 0, perspective above; `None` for a scale or κ out of range.
    #[must_use]
    pub fn camera(&self, rotation: Rotation3<f64>) -> Option<Camera> {
        let Self {
            scale: s,
            translation: t,
            kappa,
            principal_point: c,
        } = *self;
        let finite = s.is_finite() && kappa.is_finite() && t.iter().all(|v| v.is_finite());
        if !(finite && s > 0.0 && kappa >= 0.0) {
            return None;
        }
        let projection = if kappa == 0.0 {
            Projection::ScaledOrthographic {
                scale: s,
                translation: t,
            }
        } else {
            let d = 1.0 / kappa;
            Projection::Perspective {
                focal_px: s * d,
                principal_point: c,
                translation: [(t[0] - c[0]) / s, (c[1] - t[1]) / s, -d],
            }
        };
        Some(Camera {
            rotation,
            projection,
        })
    }

    /// The derivatives of the pixel of head-frame point `x` with respect to
    /// `(ω, s, t_x, t_y, κ)` (the left perturbation of [`pose_rows`]).
    #[must_use]
    pub fn pose_rows(&self, rotation: &Rotation3<f64>, x: [f64; 3]) -> [[f64; 7]; 2] {
        let y = rotation * Vector3::from(x);
        let (s, t, kappa, c) = (
            self.scale,
            self.translation,
            self.kappa,
            self.principal_point,
        );
        let w = 1.0 - kappa * y.z;
        let (u, v) = (s * y.x + t[0] - c[0], -s * y.y + t[1] - c[1]);
        let iw = 1.0 / w;
        // ∂pixel/∂Y.
        let dy = [
            [s * iw, 0.0, kappa * u * iw * iw],
            [0.0, -s * iw, kappa * v * iw * iw],
        ];
        let wcols = [
            Vector3::new(0.0, -y.z, y.y),
            Vector3::new(y.z, 0.0, -y.x),
            Vector3::new(-y.y, y.x, 0.0),
        ];
        let rest = [
            [y.x * iw, iw, 0.0, u * y.z * iw * iw],
            [-y.y * iw, 0.0, iw, v * y.z * iw * iw],
        ];
        std::array::from_fn(|i| {
            let mut row = [0.0; 7];
            for k in 0..3 {
                row[k] = dy[i][0] * wcols[k].x + dy[i][1] * wcols[k].y + dy[i][2] * wcols[k].z;
            }
            row[3..].copy_from_slice(&rest[i]);
            row
        })
    }

    /// The camera moved by an increment of [`InverseDepth::pose_rows`]'s
    /// parameters, κ clamped at its bound 0; `None` when it leaves the valid
    /// range or is not finite.
    #[must_use]
    pub fn apply_delta(&self, rotation: &Rotation3<f64>, delta: &[f64]) -> Option<Camera> {
        if !delta[..7].iter().all(|v| v.is_finite()) {
            return None;
        }
        let rotation = Rotation3::new(Vector3::new(delta[0], delta[1], delta[2])) * rotation;
        Self {
            scale: self.scale + delta[3],
            translation: [
                self.translation[0] + delta[4],
                self.translation[1] + delta[5],
            ],
            kappa: (self.kappa + delta[6]).max(0.0),
            principal_point: self.principal_point,
        }
        .camera(rotation)
    }
}

/// The perspective camera with focal length `f` and principal point `c` that
/// matches an orthographic one at the head origin (`f/d = s`).
pub(crate) fn perspective_from(ortho: &Camera, f: f64, c: [f64; 2]) -> Camera {
    let (s, t) = match ortho.projection {
        Projection::ScaledOrthographic { scale, translation } => (scale, translation),
        Projection::Perspective { .. } => return *ortho,
    };
    let d = f / s;
    Camera {
        rotation: ortho.rotation,
        projection: Projection::Perspective {
            focal_px: f,
            principal_point: c,
            translation: [(t[0] - c[0]) / s, (c[1] - t[1]) / s, -d],
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn rotation(w: [f64; 3]) -> Rotation3<f64> {
        Rotation3::new(Vector3::from(w))
    }

    #[test]
    fn inverse_depth_zero_is_the_orthographic_camera() {
        let ortho = Camera {
            rotation: rotation([0.2, -0.5, 0.1]),
            projection: Projection::ScaledOrthographic {
                scale: 3000.0,
                translation: [320.0, 240.0],
            },
        };
        let p = InverseDepth::of(&ortho, [300.0, 200.0]);
        assert_eq!(p.kappa, 0.0);
        assert_eq!(p.camera(ortho.rotation), Some(ortho));
    }

    proptest! {
        /// A perspective camera survives the trip through its inverse-depth
        /// parameters, and projects every point as they say it does.
        #[test]
        fn inverse_depth_round_trips_a_perspective_camera(
            w in proptest::array::uniform3(-1.0f64..1.0),
            t in proptest::array::uniform2(-0.1f64..0.1),
            depth in 0.3f64..3.0,
            focal in 500.0f64..3000.0,
            x in proptest::array::uniform3(-0.1f64..0.1),
        ) {
            let c = [640.0, 360.0];
            let camera = Camera {
                rotation: rotation(w),
                projection: Projection::Perspective {
                    focal_px: focal,
                    principal_point: c,
                    translation: [t[0], t[1], -depth],
                },
            };
            let p = InverseDepth::of(&camera, [0.0, 0.0]);
            let back = p.camera(camera.rotation).unwrap();
            let (a, b) = (camera.project(x), back.project(x));
            prop_assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9, "{a:?} vs {b:?}");
            // pixel = c + (s·Y_x + t_x − c_x, −s·Y_y + t_y − c_y) / (1 − κ·Y_z).
            let y = camera.rotation * Vector3::from(x);
            let wd = 1.0 - p.kappa * y.z;
            let formula = [
                c[0] + (p.scale * y.x + p.translation[0] - c[0]) / wd,
                c[1] + (-p.scale * y.y + p.translation[1] - c[1]) / wd,
            ];
            prop_assert!((a[0] - formula[0]).abs() < 1e-9 && (a[1] - formula[1]).abs() < 1e-9);
        }

        /// `pose_rows` are the derivatives of the pixel under `apply_delta`'s
        /// increments (central differences), at κ > 0.
        #[test]
        fn inverse_depth_pose_rows_are_the_derivatives(
            w in proptest::array::uniform3(-1.0f64..1.0),
            x in proptest::array::uniform3(-0.1f64..0.1),
            kappa in 0.3f64..3.0,
        ) {
            let p = InverseDepth {
                scale: 2500.0,
                translation: [600.0, 380.0],
                kappa,
                principal_point: [640.0, 360.0],
            };
            let r = rotation(w);
            let rows = p.pose_rows(&r, x);
            for k in 0..7 {
                let h = if k < 3 { 1e-6 } else if k == 3 { 1e-3 } else if k < 6 { 1e-4 } else { 1e-6 };
                let mut d = [0.0; 7];
                d[k] = h;
                let plus = p.apply_delta(&r, &d).unwrap().project(x);
                d[k] = -h;
                let minus = p.apply_delta(&r, &d).unwrap().project(x);
                for i in 0..2 {
                    let fd = (plus[i] - minus[i]) / (2.0 * h);
                    prop_assert!(
                        (fd - rows[i][k]).abs() <= 1e-4 * (1.0 + fd.abs()),
                        "row {i} parameter {k}: {fd} vs {}", rows[i][k]
                    );
                }
            }
        }
    }

    /// A ring of 12 points with some depth (a face-like spread, metres).
    fn ring() -> Vec<[f64; 3]> {
        (0..12)
            .map(|k| {
                let t = f64::from(k) * 0.52;
                [0.06 * t.cos(), 0.07 * t.sin(), 0.02 * (2.0 * t).cos()]
            })
            .collect()
    }

    proptest! {
        /// Unit weights are `refine_pose` to the bit; a point of weight 0
        /// does not move the pose wherever it is observed.
        #[test]
        fn weighted_pose_steps_follow_their_weights(
            w in proptest::array::uniform3(-0.6f64..0.6),
            noise in proptest::collection::vec(-3.0f64..3.0, 24),
            far in proptest::array::uniform2(-200.0f64..200.0),
        ) {
            let truth = Camera {
                rotation: rotation(w),
                projection: Projection::ScaledOrthographic {
                    scale: 3000.0,
                    translation: [320.0, 240.0],
                },
            };
            let x = ring();
            let mut points: Vec<[f64; 2]> = x.iter().map(|p| truth.project(*p)).collect();
            for (p, n) in points.iter_mut().zip(noise.chunks_exact(2)) {
                p[0] += n[0];
                p[1] += n[1];
            }
            let start = Camera {
                rotation: rotation([w[0] + 0.05, w[1] - 0.04, w[2]]),
                ..truth
            };
            let (mut plain, mut unit) = (start, start);
            refine_pose(&mut plain, &x, &points, 4);
            refine_pose_weighted(&mut unit, &x, &points, &[1.0; 12], 4);
            prop_assert_eq!(plain, unit);

            let mut weights = [1.0; 12];
            weights[5] = 0.0;
            let (mut here, mut there) = (start, start);
            refine_pose_weighted(&mut here, &x, &points, &weights, 4);
            points[5] = [points[5][0] + far[0], points[5][1] + far[1]];
            refine_pose_weighted(&mut there, &x, &points, &weights, 4);
            prop_assert_eq!(here, there);
        }
    }
}
