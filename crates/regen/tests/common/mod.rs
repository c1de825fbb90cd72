//! A small head-like template database and hand-made fits for the tests.
//!
//! The head is an ellipsoid (UV sphere) with a nose; identities vary the
//! proportions, expressions open the jaw, widen the mouth or raise the brows.
//! Expressions move only the front of the face, so the back keeps exactly the
//! same positions (the sparse morph-target path gets exercised). The 68
//! landmarks sit on a face-like layout on the front.
#![allow(dead_code, clippy::unwrap_used)]

use model::{Camera, Fit, Pose, Timings};
use template::TemplateDb;

pub const RINGS: usize = 24;
pub const SEGMENTS: usize = 32;

/// Unit-sphere direction of ring r (0 = top), segment s (0 = front, +z).
fn direction(r: usize, s: usize) -> [f64; 3] {
    let theta = std::f64::consts::PI * r as f64 / RINGS as f64;
    let phi = 2.0 * std::f64::consts::PI * s as f64 / SEGMENTS as f64;
    [
        theta.sin() * phi.sin(),
        theta.cos(),
        theta.sin() * phi.cos(),
    ]
}

fn vertex_index(r: usize, s: usize) -> u32 {
    // Ring 0 and RINGS are single poles: index 0 and the last.
    if r == 0 {
        0
    } else if r == RINGS {
        ((RINGS - 1) * SEGMENTS + 1) as u32
    } else {
        (1 + (r - 1) * SEGMENTS + s % SEGMENTS) as u32
    }
}

pub fn vertex_count() -> usize {
    (RINGS - 1) * SEGMENTS + 2
}

fn triangles() -> Vec<[u32; 3]> {
    let mut t = Vec::new();
    for r in 0..RINGS {
        for s in 0..SEGMENTS {
            let (a, b) = (vertex_index(r, s), vertex_index(r, s + 1));
            let (c, d) = (vertex_index(r + 1, s), vertex_index(r + 1, s + 1));
            // Counter-clockwise seen from outside (+z front: s grows towards +x).
            if r != 0 {
                t.push([a, c, b]);
            }
            if r != RINGS - 1 {
                t.push([b, c, d]);
            }
        }
    }
    t
}

fn all_directions() -> Vec<[f64; 3]> {
    let mut d = vec![[0.0, 1.0, 0.0]];
    for r in 1..RINGS {
        for s in 0..SEGMENTS {
            d.push(direction(r, s));
        }
    }
    d.push([0.0, -1.0, 0.0]);
    d
}

/// The head of identity `i` (of `n`) with expression `e`.
fn head(i: usize, e: usize) -> Vec<[f32; 3]> {
    let fi = i as f64;
    let radii = [
        0.075 + 0.004 * fi,
        0.105 + 0.003 * (fi * 1.7).sin(),
        0.09 + 0.002 * fi,
    ];
    all_directions()
        .into_iter()
        .map(|d| {
            let mut p = [d[0] * radii[0], d[1] * radii[1], d[2] * radii[2]];
            if d[2] > 0.0 {
                // Nose: a bump around the front direction, slightly below the middle.
                let g = (-((d[0] / 0.18).powi(2) + ((d[1] + 0.1) / 0.25).powi(2))).exp();
                p[2] += (0.025 + 0.002 * fi) * g;
                let mouth = (-((d[0] / 0.35).powi(2) + ((d[1] + 0.45) / 0.12).powi(2))).exp();
                let brow =
                    (-((d[0].abs() - 0.3) / 0.2).powi(2) - ((d[1] - 0.3) / 0.1).powi(2)).exp();
                match e {
                    1 => p[1] -= 0.02 * mouth * (d[1] < -0.45) as i32 as f64, // jaw open
                    2 => p[0] *= 1.0 + 0.15 * mouth,                          // smile: wider mouth
                    3 => p[1] += 0.008 * brow,                                // brow raiser
                    _ => {}
                }
            }
            p.map(|c| c as f32)
        })
        .collect()
}

/// 68 distinct front vertices in a face-like layout (jaw, brows, nose, eyes, lips).
fn landmark_vertices() -> [u32; 68] {
    let mut out = Vec::new();
    // Jaw 0–16: around the lower face, from the right cheek to the left.
    for k in 0..17 {
        let s = (SEGMENTS as i64 - 5 + k as i64 * 10 / 16) as usize;
        let r = 12 + (8 - (k as i64 - 8).abs()) as usize / 2 + 2;
        out.push(vertex_index(r, s));
    }
    // Brows 17–26.
    for k in 0..10 {
        let s = (SEGMENTS as i64 - 5 + k as i64 + (k >= 5) as i64) as usize;
        out.push(vertex_index(8, s));
    }
    // Nose bridge 27–30 and lower nose 31–35.
    for r in [9, 10, 11, 12] {
        out.push(vertex_index(r, 0));
    }
    for s in [SEGMENTS - 2, SEGMENTS - 1, 0, 1, 2] {
        out.push(vertex_index(13, s));
    }
    // Eyes 36–47.
    for (s0, r0) in [(SEGMENTS - 4, 10), (2, 10)] {
        for (ds, dr) in [(0, 0), (1, -1), (2, -1), (3, 0), (2, 1), (1, 1)] {
            out.push(vertex_index((r0 as i64 + dr) as usize, s0 + ds));
        }
    }
    // Outer lips 48–59 and inner lips 60–67.
    for (ds, r) in [
        (-3, 16),
        (-2, 15),
        (-1, 15),
        (0, 15),
        (1, 15),
        (2, 15),
        (3, 16),
        (2, 17),
        (1, 17),
        (0, 17),
        (-1, 17),
        (-2, 17),
    ] {
        out.push(vertex_index(r, (SEGMENTS as i64 + ds) as usize));
    }
    for (ds, r) in [
        (-3, 19),
        (-2, 18),
        (0, 18),
        (2, 18),
        (3, 19),
        (2, 20),
        (0, 20),
        (-2, 20),
    ] {
        out.push(vertex_index(r, (SEGMENTS as i64 + ds) as usize));
    }
    let mut seen = std::collections::HashSet::new();
    let out: Vec<u32> = out
        .into_iter()
        .map(|v| {
            // Keep them distinct (a few layout cells coincide): step to the next free vertex.
            let mut v = v;
            while !seen.insert(v) {
                v += 1;
            }
            v
        })
        .collect();
    out.try_into().unwrap()
}

pub const IDENTITIES: usize = 3;
pub const EXPRESSIONS: usize = 4;

/// The test database: 3 identities × 4 expressions (neutral, jaw open, smile, brow raiser).
pub fn template() -> TemplateDb {
    let mut positions = Vec::new();
    for i in 0..IDENTITIES {
        for e in 0..EXPRESSIONS {
            positions.extend(head(i, e));
        }
    }
    let uvs = all_directions()
        .iter()
        .map(|d| {
            [
                (0.5 + d[0].atan2(d[2]) / (2.0 * std::f64::consts::PI)) as f32,
                (d[1].acos() / std::f64::consts::PI) as f32,
            ]
        })
        .collect();
    TemplateDb::from_parts(
        "test-head".into(),
        "crates/regen/tests/common".into(),
        (0..IDENTITIES).map(|i| format!("id{i}")).collect(),
        ["neutral", "mouth stretch", "smile", "brow raiser"]
            .map(String::from)
            .to_vec(),
        triangles(),
        Some(uvs),
        vertex_count(),
        positions,
        landmark_vertices(),
    )
    .unwrap()
}

/// R_head = Rz(roll) · Rx(pitch) · Ry(yaw), the [`model::Camera`] convention.
pub fn rotation(yaw_deg: f64, pitch_deg: f64, roll_deg: f64) -> [[f64; 3]; 3] {
    let (y, p, r) = (
        yaw_deg.to_radians(),
        pitch_deg.to_radians(),
        roll_deg.to_radians(),
    );
    let ry = [
        [y.cos(), 0.0, y.sin()],
        [0.0, 1.0, 0.0],
        [-y.sin(), 0.0, y.cos()],
    ];
    let rx = [
        [1.0, 0.0, 0.0],
        [0.0, p.cos(), -p.sin()],
        [0.0, p.sin(), p.cos()],
    ];
    let rz = [
        [r.cos(), -r.sin(), 0.0],
        [r.sin(), r.cos(), 0.0],
        [0.0, 0.0, 1.0],
    ];
    mul(&rz, &mul(&rx, &ry))
}

pub fn mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

/// A fit made by hand: weights, pose, camera.
pub fn fit(
    db: &TemplateDb,
    alpha: Vec<f64>,
    beta: Vec<f64>,
    pose: [f64; 3],
    scale: f64,
    translation: [f64; 2],
) -> Fit {
    let r = rotation(pose[0], pose[1], pose[2]);
    Fit {
        version: model::FIT_FORMAT_VERSION,
        method: "hand-made".into(),
        template: db.name().to_owned(),
        identity_weights: alpha,
        expression_weights: beta,
        identity_names: db.identity_names().to_vec(),
        expression_names: db.expression_names().to_vec(),
        camera: Camera::orthographic(
            nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_fn(|i, j| r[i][j])),
            scale,
            translation,
        ),
        pose: Pose {
            yaw_deg: pose[0],
            pitch_deg: pose[1],
            roll_deg: pose[2],
        },
        fitted_landmarks: Vec::new(),
        kendall_error: 0.0,
        nme: 0.0,
        timings_ms: Timings::default(),
        details: serde_json::Value::Null,
    }
}

/// A face-ish photo: warm gradient with darker "eyes" and "mouth" areas.
pub fn photo_image(width: u32, height: u32) -> image::RgbImage {
    image::RgbImage::from_fn(width, height, |x, y| {
        let (u, v) = (x as f32 / width as f32, y as f32 / height as f32);
        image::Rgb([
            (120.0 + 100.0 * u) as u8,
            (90.0 + 80.0 * v) as u8,
            (70.0 + 40.0 * (1.0 - u)) as u8,
        ])
    })
}

/// A typical camera for a 640×480 photo: the face ~300 px tall, centred.
pub fn typical_fit(db: &TemplateDb) -> Fit {
    fit(
        db,
        vec![0.6, 0.4, 0.0],
        vec![0.5, 0.3, 0.2, 0.0],
        [20.0, -10.0, 5.0],
        1400.0,
        [320.0, 240.0],
    )
}
