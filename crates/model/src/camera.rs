//! The camera of a fit and the head-pose convention.
//!
//! # Frames
//! The model's head frame has +x towards the subject's left, +y up, +z out of
//! the face (glTF axes, the face looking down +z), metres. Image pixels have x
//! right and y down. The head pose is
//!
//! ```text
//! R_head = Rz(roll) · Rx(pitch) · Ry(yaw)
//! ```
//!
//! (angles in the head frame: positive yaw about +y turns the face to the
//! image's right, pitch about +x, roll about +z). This is an intrinsic
//! y-x-z sequence, not nalgebra's `Rotation3::from_euler_angles` (which is
//! `Rz(yaw)·Ry(pitch)·Rx(roll)` with its own names): use [`head_rotation`] and
//! [`yaw_pitch_roll`] to convert.
//!
//! # Projection
//! Orthographic part (what every fit has): a model point X lands on pixel
//!
//! ```text
//! pixel = scale · P · F · R_head · X + translation,   F = diag(1, −1, −1),  P = [I₂ 0]
//! ```
//!
//! so a mesh posed as `R_head · X` (glTF camera axes: +y up, +z toward the
//! camera) projects with `scale · diag(1, −1) · [x y] + translation`
//! ([`Camera::image_from_model`]).
//!
//! Perspective part ([`Perspective`], optional): the head origin sits at
//! camera-frame position `(x₀, y₀, −depth)` (glTF camera: looking down −z), with
//! `(x₀, −y₀) = (translation − principal_point) · depth / focal_px`, and a posed
//! point `P = R_head · X` lands on
//!
//! ```text
//! pixel = principal_point + focal_px · (x₀ + P_x, −(y₀ + P_y)) / (depth − P_z).
//! ```
//!
//! `scale = focal_px / depth` then is the weak-perspective limit: for
//! `|P_z| ≪ depth` both projections agree, and at `P = 0` both give `translation`.
//!
//! # The 4×4 model-to-camera matrix
//! [`Camera::model_to_camera`] is the rigid transform `[R_head | c; 0 0 0 1]`
//! taking a head-frame point to the camera frame (glTF camera axes: +x right,
//! +y up, looking down −z; metres), row-major in the report (`camera.matrix`):
//!
//! - with a perspective part, `c = (x₀, y₀, −depth)`: the camera at the
//!   origin, `pixel = principal_point + focal_px · (x, −y) / (−z)`;
//! - orthographic, `c = (t_x / s, −t_y / s, 0)`: the frame's origin is pixel
//!   (0, 0) and `pixel = s · (x, −y)` (no depth is known, so `c_z = 0`).
//!
//! Either way the matrix times `(X, 1)` projects onto the pixel the camera
//! gives X (the orthographic part exactly, the perspective part through the
//! pinhole above).

use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// `R_head = Rz(roll) · Rx(pitch) · Ry(yaw)`, angles in radians (see the module docs).
#[must_use]
pub fn head_rotation(yaw: f64, pitch: f64, roll: f64) -> Rotation3<f64> {
    let (sy, cy) = yaw.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sr, cr) = roll.sin_cos();
    let ry = Matrix3::new(cy, 0.0, sy, 0.0, 1.0, 0.0, -sy, 0.0, cy);
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cp, -sp, 0.0, sp, cp);
    let rz = Matrix3::new(cr, -sr, 0.0, sr, cr, 0.0, 0.0, 0.0, 1.0);
    Rotation3::from_matrix_unchecked(rz * (rx * ry))
}

/// The (yaw, pitch, roll) in radians of `R = Rz(roll) · Rx(pitch) · Ry(yaw)`.
///
/// Row 3 of R is `(−cos p sin y, sin p, cos p cos y)` and `R₀₁ = −sin r cos p`,
/// `R₁₁ = cos r cos p`; pitch is taken in [−90°, 90°].
#[must_use]
pub fn yaw_pitch_roll(r: &Rotation3<f64>) -> (f64, f64, f64) {
    let m = r.matrix();
    let pitch = m[(2, 1)].clamp(-1.0, 1.0).asin();
    let yaw = (-m[(2, 0)]).atan2(m[(2, 2)]);
    let roll = (-m[(0, 1)]).atan2(m[(1, 1)]);
    (yaw, pitch, roll)
}

/// The geodesic angle between two rotations, radians: `arccos((tr(A Bᵀ) − 1)/2)`,
/// computed as `2·asin(‖A − B‖_F / √8)` for precision near 0.
#[must_use]
pub fn rotation_angle_between(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    // ‖A − B‖_F² = 4 (1 − cos θ) = 8 sin²(θ/2).
    let d = (a.matrix() - b.matrix()).norm();
    2.0 * (d / 8f64.sqrt()).min(1.0).asin()
}

/// Head pose in degrees, `R_head = Rz(roll) · Rx(pitch) · Ry(yaw)` (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Rotation about the head's +y axis, degrees.
    pub yaw_deg: f64,
    /// Rotation about the head's +x axis, degrees.
    pub pitch_deg: f64,
    /// Rotation about the head's +z axis, degrees.
    pub roll_deg: f64,
}

impl Pose {
    /// The angles of a rotation ([`yaw_pitch_roll`], in degrees).
    #[must_use]
    pub fn of(rotation: &Rotation3<f64>) -> Self {
        let (y, p, r) = yaw_pitch_roll(rotation);
        Self {
            yaw_deg: y.to_degrees(),
            pitch_deg: p.to_degrees(),
            roll_deg: r.to_degrees(),
        }
    }

    /// The rotation of these angles ([`head_rotation`]).
    #[must_use]
    pub fn rotation(&self) -> Rotation3<f64> {
        head_rotation(
            self.yaw_deg.to_radians(),
            self.pitch_deg.to_radians(),
            self.roll_deg.to_radians(),
        )
    }
}

/// The perspective part of a [`Camera`] (see the module docs for the projection).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Perspective {
    /// Focal length, pixels.
    pub focal_px: f64,
    /// The principal point, pixels.
    pub principal_point: [f64; 2],
    /// Distance from the camera to the head origin along the optical axis, metres.
    pub depth: f64,
}

impl Perspective {
    /// Projects a posed point `P = R_head · X` (metres, glTF camera axes,
    /// about the head origin) when the head origin is seen at pixel
    /// `translation = (t_x, t_y)`: with `k = depth/f`, the origin sits at
    /// `C = ((t_x − c_x)·k, −(t_y − c_y)·k, −depth)` in the camera frame and
    /// `pixel = (c_x + f·(C_x + P_x)/z, c_y − f·(C_y + P_y)/z)`, `z = depth − P_z`.
    #[must_use]
    pub fn project_posed(&self, translation: [f64; 2], p: [f64; 3]) -> [f64; 2] {
        let [tx, ty] = translation;
        let [cx, cy] = self.principal_point;
        let k = self.depth / self.focal_px;
        let (x0, y0) = ((tx - cx) * k, -(ty - cy) * k);
        let z = self.depth - p[2];
        [
            cx + self.focal_px * (x0 + p[0]) / z,
            cy - self.focal_px * (y0 + p[1]) / z,
        ]
    }
}

/// The camera of a fit: head rotation, scaled orthographic projection and,
/// optionally, a perspective part (module docs).
///
/// Serialised as
/// `{"rotation": [[..], [..], [..]], "quaternion": [x, y, z, w], "scale": s,
/// "translation": [tx, ty], "perspective": null}`: `rotation` is `R_head`
/// row-major and authoritative; `quaternion` (glTF order) is the same
/// rotation, written for convenience and, when read, checked against the
/// matrix. Reading refuses a matrix that is not a rotation
/// (‖RᵀR − I‖ > 1e-6, det ≤ 0 or a non-finite entry).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// `R_head`: head frame → camera frame (glTF camera axes).
    pub rotation: Rotation3<f64>,
    /// Pixels per metre (the weak-perspective scale).
    pub scale: f64,
    /// Image position (pixels) of the head origin.
    pub translation: [f64; 2],
    /// The perspective part, when the method estimated one.
    pub perspective: Option<Perspective>,
}

impl Camera {
    /// A scaled orthographic camera.
    #[must_use]
    pub fn orthographic(rotation: Rotation3<f64>, scale: f64, translation: [f64; 2]) -> Self {
        Self {
            rotation,
            scale,
            translation,
            perspective: None,
        }
    }

    /// `R_head` as a row-major array.
    #[must_use]
    pub fn rotation_rows(&self) -> [[f64; 3]; 3] {
        let m = self.rotation.matrix();
        std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]))
    }

    /// The 2×4 affine camera `[scale · (F R_head)_{0..2} | translation]` (the
    /// orthographic part): `pixel = M · (X, 1)` for an unposed head-frame point X.
    #[must_use]
    pub fn image_from_head(&self) -> [[f64; 4]; 2] {
        let m = self.rotation.matrix();
        let s = self.scale;
        [
            [
                s * m[(0, 0)],
                s * m[(0, 1)],
                s * m[(0, 2)],
                self.translation[0],
            ],
            [
                s * -m[(1, 0)],
                s * -m[(1, 1)],
                s * -m[(1, 2)],
                self.translation[1],
            ],
        ]
    }

    /// The 2×4 camera of the posed mesh (orthographic part):
    /// `[[s, 0, 0, t_x], [0, −s, 0, t_y]]` takes `(R_head · X, 1)` to pixels.
    #[must_use]
    pub fn image_from_model(&self) -> [[f64; 4]; 2] {
        let s = self.scale;
        let [tx, ty] = self.translation;
        [[s, 0.0, 0.0, tx], [0.0, -s, 0.0, ty]]
    }

    /// The 4×4 model-to-camera matrix `[R_head | c; 0 0 0 1]`, row-major (see
    /// the module docs for `c` with and without a perspective part).
    #[must_use]
    pub fn model_to_camera(&self) -> [[f64; 4]; 4] {
        let r = self.rotation_rows();
        let [tx, ty] = self.translation;
        let c = match self.perspective {
            Some(q) => {
                let k = q.depth / q.focal_px;
                let [cx, cy] = q.principal_point;
                [(tx - cx) * k, -(ty - cy) * k, -q.depth]
            }
            None => [tx / self.scale, -ty / self.scale, 0.0],
        };
        [
            [r[0][0], r[0][1], r[0][2], c[0]],
            [r[1][0], r[1][1], r[1][2], c[1]],
            [r[2][0], r[2][1], r[2][2], c[2]],
            [0.0, 0.0, 0.0, 1.0],
        ]
    }

    /// Projects an unposed head-frame point (with the perspective part when there is one).
    #[must_use]
    pub fn project_head(&self, x: [f64; 3]) -> [f64; 2] {
        match self.perspective {
            None => {
                let m = self.image_from_head();
                [0, 1].map(|r| m[r][0] * x[0] + m[r][1] * x[1] + m[r][2] * x[2] + m[r][3])
            }
            Some(_) => {
                let p = self.rotation * nalgebra::Vector3::from(x);
                self.project_posed([p.x, p.y, p.z])
            }
        }
    }

    /// Projects a posed point `P = R_head · X` (module docs).
    #[must_use]
    pub fn project_posed(&self, p: [f64; 3]) -> [f64; 2] {
        let [tx, ty] = self.translation;
        match self.perspective {
            None => [self.scale * p[0] + tx, -self.scale * p[1] + ty],
            Some(q) => q.project_posed(self.translation, p),
        }
    }
}

#[derive(Serialize, Deserialize)]
struct CameraRepr {
    rotation: [[f64; 3]; 3],
    #[serde(default)]
    quaternion: Option<[f64; 4]>,
    scale: f64,
    translation: [f64; 2],
    #[serde(default)]
    perspective: Option<Perspective>,
    /// Written for convenience ([`Camera::model_to_camera`]); when read, checked.
    #[serde(default)]
    matrix: Option<[[f64; 4]; 4]>,
}

impl Serialize for Camera {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let q = UnitQuaternion::from_rotation_matrix(&self.rotation);
        CameraRepr {
            rotation: self.rotation_rows(),
            quaternion: Some([q.i, q.j, q.k, q.w]),
            scale: self.scale,
            translation: self.translation,
            perspective: self.perspective,
            matrix: Some(self.model_to_camera()),
        }
        .serialize(serializer)
    }
}

/// Why a row-major matrix is not a rotation (a non-finite entry,
/// ‖RᵀR − I‖ > 1e-6 or det < 0), if it is not: the check every reader of a
/// camera applies (deserialisation here, `regen` before posing a mesh).
#[must_use]
pub fn rotation_problem(r: &[[f64; 3]; 3]) -> Option<String> {
    if !r.iter().flatten().all(|c| c.is_finite()) {
        return Some(format!("rotation {r:?} has a non-finite entry"));
    }
    let m = Matrix3::from_fn(|i, j| r[i][j]);
    let err = (m.transpose() * m - Matrix3::identity()).amax();
    let det = m.determinant();
    (err > 1e-6 || det < 0.0).then(|| {
        format!("rotation {r:?} is not a rotation (‖RᵀR − I‖ = {err:.1e}, det = {det:.3})")
    })
}

impl<'de> Deserialize<'de> for Camera {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let c = CameraRepr::deserialize(deserializer)?;
        if let Some(problem) = rotation_problem(&c.rotation) {
            return Err(D::Error::custom(format!("camera: {problem}")));
        }
        let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_fn(|i, j| c.rotation[i][j]));
        if let Some([x, y, z, w]) = c.quaternion {
            let q = nalgebra::Quaternion::new(w, x, y, z);
            let n = q.norm();
            if !(n.is_finite() && (n - 1.0).abs() < 1e-6) {
                return Err(D::Error::custom(format!(
                    "camera: quaternion {:?} is not a unit quaternion",
                    [x, y, z, w]
                )));
            }
            let q = UnitQuaternion::new_unchecked(q / n);
            let apart = rotation_angle_between(&q.to_rotation_matrix(), &rotation);
            if !(apart < 1e-6) {
                return Err(D::Error::custom(format!(
                    "camera: the quaternion and the rotation matrix disagree (by {apart:.1e} rad): edit both"
                )));
            }
        }
        let camera = Self {
            rotation,
            scale: c.scale,
            translation: c.translation,
            perspective: c.perspective,
        };
        if let Some(m) = c.matrix {
            let expected = camera.model_to_camera();
            let apart = (0..4)
                .flat_map(|i| (0..4).map(move |j| (i, j)))
                .map(|(i, j)| (m[i][j] - expected[i][j]).abs() / expected[i][j].abs().max(1.0))
                .fold(0.0, f64::max);
            if !(apart < 1e-6) {
                return Err(D::Error::custom(format!(
                    "camera: the matrix and the rotation, scale and translation disagree \
                     (by {apart:.1e}): edit both, or leave the matrix out"
                )));
            }
        }
        Ok(camera)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The hand-written product the convention is defined by (a test oracle).
    fn reference(y: f64, p: f64, r: f64) -> [[f64; 3]; 3] {
        let mul = |a: [[f64; 3]; 3], b: [[f64; 3]; 3]| -> [[f64; 3]; 3] {
            std::array::from_fn(|i| {
                std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum())
            })
        };
        let (sy, cy) = y.sin_cos();
        let (sp, cp) = p.sin_cos();
        let (sr, cr) = r.sin_cos();
        let ry = [[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]];
        let rx = [[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]];
        let rz = [[cr, -sr, 0.0], [sr, cr, 0.0], [0.0, 0.0, 1.0]];
        mul(rz, mul(rx, ry))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]
        #[test]
        fn euler_round_trip(y in -3.0f64..3.0, p in -1.5f64..1.5, r in -3.0f64..3.0) {
            let m = head_rotation(y, p, r);
            let (y2, p2, r2) = yaw_pitch_roll(&m);
            prop_assert!((y - y2).abs() < 1e-9 && (p - p2).abs() < 1e-9 && (r - r2).abs() < 1e-9);
            let i = m.matrix() * m.matrix().transpose();
            prop_assert!((i - Matrix3::identity()).amax() < 1e-12);
            prop_assert!((m.matrix().determinant() - 1.0).abs() < 1e-12);
        }

        /// nalgebra's product is bit for bit the hand-written one (fits must not change).
        #[test]
        fn head_rotation_is_the_reference_product(y in -3.0f64..3.0, p in -1.5f64..1.5, r in -3.0f64..3.0) {
            let m = head_rotation(y, p, r);
            let expected = reference(y, p, r);
            for i in 0..3 { for j in 0..3 {
                prop_assert_eq!(m[(i, j)].to_bits(), expected[i][j].to_bits());
            }}
        }

        #[test]
        fn angle_between_matches_trace_form(y in -1.0f64..1.0, p in -1.0f64..1.0, r in -1.0f64..1.0) {
            let a = head_rotation(y, p, r);
            let b = head_rotation(0.2, -0.1, 0.05);
            let c = (((a.matrix() * b.matrix().transpose()).trace() - 1.0) / 2.0).clamp(-1.0, 1.0);
            prop_assert!((rotation_angle_between(&a, &b) - c.acos()).abs() < 1e-7);
        }

        #[test]
        fn camera_round_trips_through_json(y in -1.0f64..1.0, p in -1.0f64..1.0, r in -3.0f64..3.0) {
            let c = Camera::orthographic(head_rotation(y, p, r), 1234.5, [320.0, -12.5]);
            let json = serde_json::to_string(&c).unwrap();
            let back: Camera = serde_json::from_str(&json).unwrap();
            // serde_json's float parsing is not always correctly rounded: 1 ulp.
            prop_assert!((back.rotation.matrix() - c.rotation.matrix()).amax() < 1e-15);
            prop_assert_eq!((back.scale, back.translation, back.perspective), (c.scale, c.translation, c.perspective));
        }

        /// The perspective projection tends to the orthographic one far away,
        /// and both put the origin on the translation.
        #[test]
        fn weak_perspective_limit(x in -0.1f64..0.1, y in -0.1f64..0.1, z in -0.1f64..0.1) {
            let ortho = Camera::orthographic(head_rotation(0.3, -0.2, 0.1), 2000.0, [300.0, 200.0]);
            let depth = 1e4;
            let persp = Camera {
                perspective: Some(Perspective { focal_px: 2000.0 * depth, principal_point: [320.0, 240.0], depth }),
                ..ortho
            };
            let (a, b) = (ortho.project_head([x, y, z]), persp.project_head([x, y, z]));
            prop_assert!((a[0] - b[0]).abs() < 1e-2 && (a[1] - b[1]).abs() < 1e-2, "{a:?} {b:?}");
            let o = persp.project_head([0.0; 3]);
            prop_assert!((o[0] - 300.0).abs() < 1e-9 && (o[1] - 200.0).abs() < 1e-9);
        }
    }

    #[test]
    fn positive_yaw_turns_the_nose_to_the_image_right() {
        let c = Camera::orthographic(head_rotation(0.3, 0.0, 0.0), 1.0, [0.0, 0.0]);
        assert!(c.project_head([0.0, 0.0, 1.0])[0] > 0.0);
        // Posing first then the model camera is the head camera.
        let x = [0.01, -0.02, 0.03];
        let p = c.rotation * nalgebra::Vector3::from(x);
        let (a, b) = (c.project_head(x), c.project_posed([p.x, p.y, p.z]));
        assert!((a[0] - b[0]).abs() < 1e-15 && (a[1] - b[1]).abs() < 1e-15);
    }

    /// The matrix moves a head point to where the camera projects it.
    #[test]
    fn model_to_camera_agrees_with_the_projections() {
        let ortho = Camera::orthographic(head_rotation(0.3, -0.2, 0.1), 2000.0, [300.0, 200.0]);
        let persp = Camera {
            perspective: Some(Perspective {
                focal_px: 1500.0,
                principal_point: [320.0, 240.0],
                depth: 0.6,
            }),
            ..ortho
        };
        let x = [0.03, -0.02, 0.05];
        let apply = |m: [[f64; 4]; 4]| -> [f64; 3] {
            std::array::from_fn(|i| (0..3).map(|j| m[i][j] * x[j]).sum::<f64>() + m[i][3])
        };
        let c = apply(ortho.model_to_camera());
        let (a, b) = (ortho.project_head(x), [2000.0 * c[0], -2000.0 * c[1]]);
        assert!(
            (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9,
            "{a:?} {b:?}"
        );
        let c = apply(persp.model_to_camera());
        let b = [320.0 + 1500.0 * c[0] / -c[2], 240.0 - 1500.0 * c[1] / -c[2]];
        let a = persp.project_head(x);
        assert!(
            (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9,
            "{a:?} {b:?}"
        );
        assert_eq!(persp.model_to_camera()[3], [0.0, 0.0, 0.0, 1.0]);
        // Written, read back and checked.
        let mut json = serde_json::to_value(persp).unwrap();
        assert_eq!(
            serde_json::from_value::<Camera>(json.clone()).unwrap(),
            persp
        );
        json["matrix"][0][3] = serde_json::json!(5.0);
        let e = serde_json::from_value::<Camera>(json)
            .unwrap_err()
            .to_string();
        assert!(e.contains("matrix"), "{e}");
    }

    #[test]
    fn bad_cameras_are_refused_when_read() {
        let good = serde_json::to_value(Camera::orthographic(
            head_rotation(0.1, 0.2, 0.3),
            2.0,
            [1.0, 2.0],
        ))
        .unwrap();
        let mut reflection = good.clone();
        reflection["rotation"] =
            serde_json::json!([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        reflection["quaternion"] = serde_json::Value::Null;
        let e = serde_json::from_value::<Camera>(reflection)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a rotation"), "{e}");
        let mut disagree = good.clone();
        disagree["quaternion"] = serde_json::json!([0.0, 0.0, 0.0, 1.0]);
        let e = serde_json::from_value::<Camera>(disagree)
            .unwrap_err()
            .to_string();
        assert!(e.contains("disagree"), "{e}");
        // The quaternion may be left out.
        let mut bare = good;
        bare.as_object_mut().unwrap().remove("quaternion");
        assert!(serde_json::from_value::<Camera>(bare).is_ok());
    }
}
