//! The hold-out faces: new identities, new expressions, poses, cameras, noise.
//!
//! Face `k` of a set with seed `s` is drawn as follows (all draws from
//! [`SplitMix64`] streams, so a set is the same bit for bit on every machine):
//!
//! - **identity**: `anny::identity::sample(plan, i)` with the stream index
//!   `i = IDENTITY_BASE + (s mod 2¹⁶)·2²⁴ + k` ([`identity_stream`]): the
//!   template's own sampler (the same macro-detail and local-target
//!   distributions), on streams the template's identities `1…149` never use;
//! - **expression**: `n` distinct face units (`n` uniform in
//!   [`HoldoutConfig::units`]) out of [`expression_units`] (the 52 ARKit
//!   units less `mouthClose`, which alone pushes the lips through each other,
//!   and `tongueOut`: no tongue in the head mesh), each with a weight uniform
//!   in [`HoldoutConfig::unit_weight`];
//! - **pose**: yaw, pitch, roll uniform in ±[`HoldoutConfig::yaw_max_deg`] etc.,
//!   `R = Rz(roll)·Rx(pitch)·Ry(yaw)` in the head frame (+x the subject's
//!   left, +y up, +z out of the face): positive yaw turns the face towards
//!   the image's right;
//! - **camera** ([`Camera`]): even `k` weak perspective, odd `k` perspective.
//!   Focal length `f = f_mm/36 · width` pixels, the head's centre (its
//!   neutral bounding-box centre, the template frame's origin) at depth `d`
//!   in front of the camera and shifted so that it lands within
//!   [`HoldoutConfig::centre_jitter`] of the image centre. Weak perspective
//!   uses the scale `f/d` pixels per metre at every depth;
//! - **landmarks**: the 68 landmark vertices in camera coordinates (metres,
//!   glTF camera axes: +x right, +y up, +z towards the viewer; the camera at
//!   the origin looking down −z) and projected to pixels (x right, y down,
//!   0-based, principal point at the image centre); the jaw points 0–16 in
//!   two variants, [`Jaw::Fixed`] (the landmark vertices) and [`Jaw::Outline`]
//!   (on the side turned away, the cheek's silhouette: see
//!   [`crate::silhouette`]); then both variants get the same Gaussian noise,
//!   standard deviation [`HoldoutConfig::noise_iod`] times the outer
//!   inter-ocular distance of the noise-free fixed landmarks, per axis.
//!
//! Test faces use indices `k < 2²³`; the frontal calibration faces
//! ([`Generator::calibration_face`]) are the faces `2²³ + k` of the same
//! seed with the pose set to zero: different identities, expressions,
//! cameras and noise.

use crate::silhouette::{self, JawOutline, PosedMesh};
use crate::{HoldoutConfig, HoldoutError};
use dlm::{ImageSize, LANDMARK_COUNT, Landmarks};
use kendall_core::Point;
use nalgebra::{Rotation3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use template::Progress;
use template::anny::AnnyOptions;
use template::anny::expression::FACE_UNITS;
use template::anny::identity::{self, Macro};
use template::anny::sources::{Sources, bbox_centre};
use template::rng::SplitMix64;

/// First identity stream index of the hold-out sets (far above the template's 0…149).
pub const IDENTITY_BASE: u64 = 1 << 40;
/// Identity streams per seed: faces `0…2²³` (test) and `2²³…2²⁴` (calibration).
pub const FACES_PER_SEED: u64 = 1 << 24;
/// Index of the first calibration face of a seed.
pub const CALIBRATION_OFFSET: usize = 1 << 23;
/// Face units left out of the hold-out expressions.
pub const EXCLUDED_UNITS: [&str; 2] = ["mouthClose", "tongueOut"];
/// Number of jaw points (0–16).
pub const JAW_POINTS: usize = 17;
/// Salt of the per-face stream (pose, camera, expression, noise).
const FACE_SALT: u64 = 0x686f_6c64_6f75_7421;
/// Sensor width the focal lengths are quoted for, millimetres.
const SENSOR_MM: f64 = 36.0;

/// The face units hold-out expressions draw from (indices into `FACE_UNITS`).
#[must_use]
pub fn expression_units() -> Vec<usize> {
    (0..FACE_UNITS.len())
        .filter(|&k| !EXCLUDED_UNITS.contains(&FACE_UNITS[k]))
        .collect()
}

/// The identity stream index of face `k` of seed `seed` (see the module docs).
///
/// # Panics
/// When `k ≥ 2²⁴` (no more streams in the seed's window).
#[must_use]
pub fn identity_stream(seed: u64, k: usize) -> u64 {
    let k = k as u64;
    assert!(k < FACES_PER_SEED, "face index {k} ≥ 2^24");
    IDENTITY_BASE + (seed & 0xffff) * FACES_PER_SEED + k
}

#[allow(
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss,
    clippy::cast_precision_loss
)]
fn below(rng: &mut SplitMix64, n: usize) -> usize {
    ((rng.uniform() * n as f64) as usize).min(n.saturating_sub(1))
}

/// What a face is made of: identity and expression weights on the sources.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recipe {
    /// The stream index `identity::sample` drew the identity from.
    pub identity_stream: u64,
    /// Race shares (african, asian, caucasian; sum 1).
    pub race: [f64; 3],
    /// 0 female … 1 male.
    pub gender: f64,
    /// 0 young … 1 old.
    pub old: f64,
    /// −1 min … 1 max body weight.
    pub body_weight: f64,
    /// `(index into Sources::local_names, weight)`.
    pub local: Vec<(usize, f64)>,
    /// `(index into FACE_UNITS, weight)`; empty for neutral.
    pub expression: Vec<(usize, f64)>,
}

impl Recipe {
    /// The macro parameters.
    #[must_use]
    pub fn macro_model(&self) -> Macro {
        Macro {
            race: self.race,
            gender: self.gender,
            old: self.old,
            weight: self.body_weight,
        }
    }

    /// The expression as `(ARKit unit name, weight)`.
    #[must_use]
    pub fn expression_names(&self) -> Vec<(&'static str, f64)> {
        self.expression
            .iter()
            .map(|&(k, w)| (FACE_UNITS[k], w))
            .collect()
    }
}

/// Head pose in degrees; `R = Rz(roll)·Rx(pitch)·Ry(yaw)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// About the head's +y axis.
    pub yaw_deg: f64,
    /// About the head's +x axis.
    pub pitch_deg: f64,
    /// About the head's +z axis.
    pub roll_deg: f64,
}

impl Pose {
    /// Frontal.
    pub const FRONTAL: Self = Self {
        yaw_deg: 0.0,
        pitch_deg: 0.0,
        roll_deg: 0.0,
    };

    /// `R = Rz(roll)·Rx(pitch)·Ry(yaw)`: head frame → camera frame.
    #[must_use]
    pub fn rotation(&self) -> Rotation3<f64> {
        Rotation3::from_axis_angle(&Vector3::z_axis(), self.roll_deg.to_radians())
            * Rotation3::from_axis_angle(&Vector3::x_axis(), self.pitch_deg.to_radians())
            * Rotation3::from_axis_angle(&Vector3::y_axis(), self.yaw_deg.to_radians())
    }
}

/// How points in camera coordinates become pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Projection {
    /// Scaled orthographic: `u = c_x + s·x`, `v = c_y − s·y`.
    WeakPerspective {
        /// Pixels per metre, `s = f / d`.
        scale: f64,
    },
    /// Pinhole: `u = c_x + f·x/(−z)`, `v = c_y − f·y/(−z)`.
    Perspective {
        /// Focal length, pixels.
        focal: f64,
    },
}

/// The camera of one face. Camera coordinates: metres, +x right, +y up, +z
/// towards the viewer (glTF), the camera at the origin looking down −z.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// The projection.
    pub projection: Projection,
    /// Pixel of the optical axis (the image centre), x right, y down, 0-based.
    pub principal_point: [f64; 2],
    /// The head frame's origin in camera coordinates (`z = −depth`).
    pub head_centre: [f64; 3],
    /// The focal length drawn, millimetres on a 36 mm wide sensor (both
    /// projections: weak perspective uses `f/d`).
    pub focal_mm: f64,
    /// The focal length in pixels.
    pub focal_px: f64,
}

impl Camera {
    /// The pixel of a point in camera coordinates.
    #[must_use]
    pub fn project(&self, x: &Vector3<f64>) -> [f64; 2] {
        let [cx, cy] = self.principal_point;
        match self.projection {
            Projection::WeakPerspective { scale } => [cx + scale * x.x, cy - scale * x.y],
            Projection::Perspective { focal } => [cx + focal * x.x / -x.z, cy - focal * x.y / -x.z],
        }
    }

    /// The unit direction from `x` towards the camera (`+z` for weak perspective).
    #[must_use]
    pub fn towards_camera(&self, x: &Vector3<f64>) -> Vector3<f64> {
        match self.projection {
            Projection::WeakPerspective { .. } => Vector3::z(),
            Projection::Perspective { .. } => -x.normalize(),
        }
    }

    /// Distance from `x` to the camera along the viewing ray (for weak
    /// perspective the ray is parallel to +z and unbounded).
    #[must_use]
    pub fn ray_length(&self, x: &Vector3<f64>) -> f64 {
        match self.projection {
            Projection::WeakPerspective { .. } => f64::INFINITY,
            Projection::Perspective { .. } => x.norm(),
        }
    }

    /// True for the pinhole camera.
    #[must_use]
    pub fn is_perspective(&self) -> bool {
        matches!(self.projection, Projection::Perspective { .. })
    }
}

/// Everything a face is drawn from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// Identity and expression.
    pub recipe: Recipe,
    /// Head pose.
    pub pose: Pose,
    /// Camera.
    pub camera: Camera,
}

/// The two variants of the jaw points 0–16.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Jaw {
    /// The 17 jaw landmark vertices, projected (hidden or not).
    Fixed,
    /// What a detector reports: on the side turned away the cheek's silhouette.
    Outline,
}

impl Jaw {
    /// Both variants.
    pub const ALL: [Self; 2] = [Self::Fixed, Self::Outline];

    /// `"fixed"` or `"outline"`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Fixed => "fixed",
            Self::Outline => "outline",
        }
    }
}

/// One hold-out face with its ground truth.
#[derive(Debug, Clone)]
pub struct Face {
    /// Face index within its set (calibration faces: from [`CALIBRATION_OFFSET`]).
    pub index: usize,
    /// Identity, expression, pose, camera.
    pub scene: Scene,
    /// The true rotation, head frame → camera frame.
    pub rotation: Rotation3<f64>,
    /// The image size.
    pub image_size: ImageSize,
    /// The 68 landmark vertices in camera coordinates, metres.
    pub landmarks_3d: [[f64; 3]; LANDMARK_COUNT],
    /// The 68 landmark vertices in the head frame (centred), metres.
    pub head_landmarks: [[f64; 3]; LANDMARK_COUNT],
    /// Noise-free 2D landmarks, fixed jaw.
    pub clean_fixed: [[f64; 2]; LANDMARK_COUNT],
    /// Noise-free 2D landmarks, outline jaw.
    pub clean_outline: [[f64; 2]; LANDMARK_COUNT],
    /// The input of a fit, fixed jaw: noisy, with the image size.
    pub fixed: Landmarks,
    /// The input of a fit, outline jaw: the same noise on the outline points.
    pub outline: Landmarks,
    /// The jaw outline in 3D (camera coordinates) and which points moved.
    pub jaw: JawOutline,
}

impl Face {
    /// The fit input of a jaw variant.
    #[must_use]
    pub fn landmarks(&self, jaw: Jaw) -> &Landmarks {
        match jaw {
            Jaw::Fixed => &self.fixed,
            Jaw::Outline => &self.outline,
        }
    }

    /// The noise-free 2D landmarks of a jaw variant.
    #[must_use]
    pub fn clean(&self, jaw: Jaw) -> &[[f64; 2]; LANDMARK_COUNT] {
        match jaw {
            Jaw::Fixed => &self.clean_fixed,
            Jaw::Outline => &self.clean_outline,
        }
    }

    /// The true yaw, degrees.
    #[must_use]
    pub fn yaw_deg(&self) -> f64 {
        self.scene.pose.yaw_deg
    }
}

/// Makes hold-out faces from the default model's sources.
#[derive(Debug, Clone)]
pub struct Generator {
    sources: Sources,
    config: HoldoutConfig,
    units: Vec<usize>,
}

impl Generator {
    /// A generator over `sources`.
    ///
    /// # Errors
    /// [`HoldoutError::InvalidConfig`].
    pub fn new(sources: Sources, config: HoldoutConfig) -> Result<Self, HoldoutError> {
        config.validate()?;
        Ok(Self {
            sources,
            config,
            units: expression_units(),
        })
    }

    /// Reads the sources from the anny wheel and makes a generator.
    ///
    /// # Errors
    /// [`HoldoutError::Sources`], [`HoldoutError::InvalidConfig`].
    pub fn load(
        options: &AnnyOptions,
        config: HoldoutConfig,
        progress: &dyn Progress,
    ) -> Result<Self, HoldoutError> {
        Self::new(Sources::load(options, progress)?, config)
    }

    /// The sources.
    #[must_use]
    pub fn sources(&self) -> &Sources {
        &self.sources
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &HoldoutConfig {
        &self.config
    }

    fn stream(&self, k: usize) -> SplitMix64 {
        let mut rng = SplitMix64::new(
            FACE_SALT ^ self.config.seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ k as u64,
        );
        rng.next_u64();
        rng
    }

    /// The recipe, pose and camera of face `k`, drawn from `rng`.
    fn draw(&self, k: usize, rng: &mut SplitMix64) -> Scene {
        let c = &self.config;
        let stream = identity_stream(c.seed, k);
        let i = usize::try_from(stream).unwrap_or(usize::MAX);
        let (m, local) = identity::sample(self.sources.plan(), i);
        let sym = |rng: &mut SplitMix64, a: f64| a * (2.0 * rng.uniform() - 1.0);
        let pose = Pose {
            yaw_deg: sym(rng, c.yaw_max_deg),
            pitch_deg: sym(rng, c.pitch_max_deg),
            roll_deg: sym(rng, c.roll_max_deg),
        };
        let focal_mm = rng.range(c.focal_mm[0], c.focal_mm[1]);
        let (w, h) = (f64::from(c.image.width), f64::from(c.image.height));
        let focal_px = focal_mm / SENSOR_MM * w;
        let depth = rng.range(c.depth_m[0], c.depth_m[1]);
        let jx = sym(rng, c.centre_jitter) * w;
        let jy = sym(rng, c.centre_jitter) * h;
        let n = c.units[0] + below(rng, c.units[1] - c.units[0] + 1);
        let mut pool = self.units.clone();
        let mut expression = Vec::with_capacity(n);
        for j in 0..n {
            let pick = j + below(rng, pool.len() - j);
            pool.swap(j, pick);
            expression.push((pool[j], rng.range(c.unit_weight[0], c.unit_weight[1])));
        }
        expression.sort_by_key(|u| u.0);
        let projection = if k % 2 == 0 {
            Projection::WeakPerspective {
                scale: focal_px / depth,
            }
        } else {
            Projection::Perspective { focal: focal_px }
        };
        let camera = Camera {
            projection,
            principal_point: [(w - 1.0) / 2.0, (h - 1.0) / 2.0],
            // image offset (jx, jy) of the head centre at depth d: x = jx·d/f, y = −jy·d/f
            head_centre: [jx * depth / focal_px, -jy * depth / focal_px, -depth],
            focal_mm,
            focal_px,
        };
        Scene {
            recipe: Recipe {
                identity_stream: stream,
                race: m.race,
                gender: m.gender,
                old: m.old,
                body_weight: m.weight,
                local,
                expression,
            },
            pose,
            camera,
        }
    }

    /// The scene of test face `k` (without noise or landmarks).
    #[must_use]
    pub fn scene(&self, k: usize) -> Scene {
        self.draw(k, &mut self.stream(k))
    }

    /// Test face `k` (`k < 2²³`).
    ///
    /// # Errors
    /// [`HoldoutError::Landmarks`] when the landmarks come out degenerate
    /// (not for valid configurations).
    ///
    /// # Panics
    /// When `k ≥ 2²³`.
    pub fn face(&self, k: usize) -> Result<Face, HoldoutError> {
        assert!(k < CALIBRATION_OFFSET, "test face index {k} ≥ 2^23");
        self.face_at(k, None)
    }

    /// Frontal calibration face `k` (pose zero; otherwise drawn like a test
    /// face, from its own streams).
    ///
    /// # Errors
    /// As [`Generator::face`].
    ///
    /// # Panics
    /// When `k ≥ 2²³`.
    pub fn calibration_face(&self, k: usize) -> Result<Face, HoldoutError> {
        assert!(k < CALIBRATION_OFFSET, "calibration face index {k} ≥ 2^23");
        self.face_at(CALIBRATION_OFFSET + k, Some(Pose::FRONTAL))
    }

    fn face_at(&self, k: usize, pose: Option<Pose>) -> Result<Face, HoldoutError> {
        let mut rng = self.stream(k);
        let mut scene = self.draw(k, &mut rng);
        if let Some(p) = pose {
            scene.pose = p;
        }
        self.realise(k, scene, &mut rng)
    }

    /// Test faces `0…n`, in parallel.
    ///
    /// # Errors
    /// As [`Generator::face`].
    pub fn faces(&self, n: usize) -> Result<Vec<Face>, HoldoutError> {
        (0..n).into_par_iter().map(|k| self.face(k)).collect()
    }

    /// Calibration faces `0…n`, in parallel.
    ///
    /// # Errors
    /// As [`Generator::face`].
    pub fn calibration_faces(&self, n: usize) -> Result<Vec<Face>, HoldoutError> {
        (0..n)
            .into_par_iter()
            .map(|k| self.calibration_face(k))
            .collect()
    }

    /// The mesh of a recipe in the head frame (centred on the neutral
    /// identity's bounding box, as the template's meshes), metres.
    ///
    /// # Panics
    /// When the recipe's indices are out of range of the sources.
    #[must_use]
    pub fn head_mesh(&self, recipe: &Recipe) -> Vec<[f64; 3]> {
        let mut mesh = self.sources.identity(&recipe.macro_model(), &recipe.local);
        let c = bbox_centre(&mesh);
        let d = self.sources.expression(&recipe.expression);
        for (p, q) in mesh.iter_mut().zip(&d) {
            for a in 0..3 {
                p[a] += q[a] - c[a];
            }
        }
        mesh
    }

    /// The mesh of a scene in camera coordinates.
    #[must_use]
    pub fn camera_mesh(&self, scene: &Scene) -> Vec<Vector3<f64>> {
        let r = scene.pose.rotation();
        let t = Vector3::from(scene.camera.head_centre);
        self.head_mesh(&scene.recipe)
            .iter()
            .map(|p| r * Vector3::from(*p) + t)
            .collect()
    }

    /// Renders a scene: landmarks in 3D and 2D, the jaw outline, noise from `rng`.
    ///
    /// # Errors
    /// [`HoldoutError::Landmarks`] when the projected landmarks are degenerate
    /// (a scene with the face behind the camera).
    pub fn realise(
        &self,
        index: usize,
        scene: Scene,
        rng: &mut SplitMix64,
    ) -> Result<Face, HoldoutError> {
        let head = self.head_mesh(&scene.recipe);
        self.realise_head(index, scene, &head, rng)
    }

    /// [`Generator::realise`] with the scene's head mesh given (the
    /// recipe's [`Generator::head_mesh`], e.g. an identity built once and
    /// expression deltas added per video frame).
    ///
    /// # Errors
    /// As [`Generator::realise`].
    pub fn realise_head(
        &self,
        index: usize,
        scene: Scene,
        head: &[[f64; 3]],
        rng: &mut SplitMix64,
    ) -> Result<Face, HoldoutError> {
        let rotation = scene.pose.rotation();
        let t = Vector3::from(scene.camera.head_centre);
        let points: Vec<Vector3<f64>> = head
            .iter()
            .map(|p| rotation * Vector3::from(*p) + t)
            .collect();
        let lv = self.sources.landmark_vertices();
        let head_landmarks = lv.map(|v| head[v as usize]);
        let landmarks_3d = lv.map(|v| {
            let p = points[v as usize];
            [p.x, p.y, p.z]
        });
        let cam = &scene.camera;
        let clean_fixed = lv.map(|v| cam.project(&points[v as usize]));
        let mesh = PosedMesh::new(points, self.sources.triangles(), cam);
        let jaw = silhouette::outline_jaw(&mesh, &rotation, lv);
        let mut clean_outline = clean_fixed;
        for (k, p) in jaw.points_3d.iter().enumerate() {
            clean_outline[k] = cam.project(&Vector3::from(*p));
        }
        let iod = {
            let (a, b) = (
                clean_fixed[dlm::scheme::OUTER_EYE_RIGHT],
                clean_fixed[dlm::scheme::OUTER_EYE_LEFT],
            );
            (a[0] - b[0]).hypot(a[1] - b[1])
        };
        let sigma = self.config.noise_iod * iod;
        let noise: Vec<[f64; 2]> = (0..LANDMARK_COUNT)
            .map(|_| [sigma * rng.normal(), sigma * rng.normal()])
            .collect();
        let noisy = |clean: &[[f64; 2]; LANDMARK_COUNT]| -> Result<Landmarks, HoldoutError> {
            let mut pts = [Point::<2>::zeros(); LANDMARK_COUNT];
            for ((p, c), n) in pts.iter_mut().zip(clean).zip(&noise) {
                *p = Point::<2>::new(c[0] + n[0], c[1] + n[1]);
            }
            Landmarks::try_new(pts, Some(self.config.image)).map_err(|source| {
                HoldoutError::Landmarks {
                    face: index,
                    source,
                }
            })
        };
        Ok(Face {
            index,
            fixed: noisy(&clean_fixed)?,
            outline: noisy(&clean_outline)?,
            rotation,
            image_size: self.config.image,
            landmarks_3d,
            head_landmarks,
            clean_fixed,
            clean_outline,
            jaw,
            scene,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_streams_never_meet_the_templates() {
        // SplitMix64 stream i visits the states SEED + i + n·γ (n = 1, 2, …),
        // so streams i and j share a state within d draws only when
        // i − j ≡ m·γ (mod 2⁶⁴) for some |m| < d. Every hold-out stream lies
        // in [BASE, BASE + 2¹⁶·2²⁴) and every template stream in [0, 150):
        // no multiple m·γ with |m| ≤ 10⁵ falls into the difference window.
        const GAMMA: u64 = 0x9e37_79b9_7f4a_7c15;
        let lo = IDENTITY_BASE - 150;
        let hi = IDENTITY_BASE + (1 << 16) * FACES_PER_SEED;
        for m in 1..=100_000u64 {
            for d in [GAMMA.wrapping_mul(m), GAMMA.wrapping_mul(m).wrapping_neg()] {
                assert!(!(lo..=hi).contains(&d), "m = {m}");
            }
        }
        assert_eq!(identity_stream(0, 0), IDENTITY_BASE);
        assert_eq!(
            identity_stream(0x1_0001, 5),
            IDENTITY_BASE + FACES_PER_SEED + 5
        );
    }

    #[test]
    fn expression_units_leave_out_two() {
        let u = expression_units();
        assert_eq!(u.len(), 50);
        assert!(u.iter().all(|&k| !EXCLUDED_UNITS.contains(&FACE_UNITS[k])));
    }

    #[test]
    fn the_pose_convention_turns_the_face_to_the_image_right_at_positive_yaw() {
        let r = Pose {
            yaw_deg: 30.0,
            pitch_deg: 0.0,
            roll_deg: 0.0,
        }
        .rotation();
        let front = r * Vector3::z();
        assert!(front.x > 0.4 && front.z > 0.8);
        let r = Pose {
            yaw_deg: 0.0,
            pitch_deg: 0.0,
            roll_deg: 90.0,
        }
        .rotation();
        assert!((r * Vector3::x() - Vector3::y()).norm() < 1e-12);
        // Rz·Rx·Ry order
        let p = Pose {
            yaw_deg: 10.0,
            pitch_deg: 20.0,
            roll_deg: 30.0,
        };
        let expect = Rotation3::from_axis_angle(&Vector3::z_axis(), 30f64.to_radians())
            * Rotation3::from_axis_angle(&Vector3::x_axis(), 20f64.to_radians())
            * Rotation3::from_axis_angle(&Vector3::y_axis(), 10f64.to_radians());
        assert!((p.rotation().matrix() - expect.matrix()).norm() < 1e-15);
    }

    #[test]
    fn normal_draws_are_standard() {
        let mut rng = SplitMix64::new(11);
        let v: Vec<f64> = (0..20_000).map(|_| rng.normal()).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
    }
}
