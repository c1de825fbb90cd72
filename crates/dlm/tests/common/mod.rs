//! A synthetic, mirror-symmetric frontal face in image pixels, and helpers.
#![allow(dead_code, clippy::unwrap_used)]

use dlm::scheme::MIRROR;
use std::fmt::Write as _;

/// The subject's right half and the midline (image left, x < 200), in pixels;
/// the left half is their mirror image about x = 200.
const HALF: &[(usize, [f64; 2])] = &[
    (27, [200.0, 150.0]),
    (28, [200.0, 165.0]),
    (29, [200.0, 180.0]),
    (30, [200.0, 195.0]),
    (31, [185.0, 205.0]),
    (32, [192.0, 208.0]),
    (33, [200.0, 210.0]),
    (17, [130.0, 140.0]),
    (18, [145.0, 132.0]),
    (19, [160.0, 130.0]),
    (20, [173.0, 132.0]),
    (21, [186.0, 138.0]),
    (36, [145.0, 160.0]),
    (37, [152.0, 155.0]),
    (38, [168.0, 155.0]),
    (39, [175.0, 160.0]),
    (40, [168.0, 165.0]),
    (41, [152.0, 165.0]),
    (48, [170.0, 240.0]),
    (49, [180.0, 233.0]),
    (50, [192.0, 230.0]),
    (51, [200.0, 232.0]),
    (57, [200.0, 258.0]),
    (58, [190.0, 256.0]),
    (59, [180.0, 250.0]),
    (60, [175.0, 241.0]),
    (61, [190.0, 238.0]),
    (62, [200.0, 239.0]),
    (66, [200.0, 245.0]),
    (67, [190.0, 244.0]),
];

/// 68 points of an upright frontal face, x right, y down, 0-based pixels.
pub fn face() -> [[f64; 2]; 68] {
    let mut p = [[f64::NAN; 2]; 68];
    for (i, q) in p.iter_mut().enumerate().take(9) {
        let t = std::f64::consts::PI * i as f64 / 16.0;
        *q = [200.0 - 100.0 * t.cos(), 180.0 + 120.0 * t.sin()];
    }
    for &(i, q) in HALF {
        p[i] = q;
    }
    for i in 0..68 {
        if p[i][0].is_nan() {
            let [x, y] = p[MIRROR[i]];
            p[i] = [400.0 - x, y];
        }
    }
    p
}

/// The face lifted to 3D in the template frame (+x subject's left = image
/// right, +y up, +z out of the face), with the nose tip forward. Points 27,
/// 30, 31 and 35 share one depth, so the nose frame lies in the image plane.
pub fn face3d() -> [[f64; 3]; 68] {
    face()
        .map(|[x, y]| {
            let (u, v) = (x - 200.0, 200.0 - y);
            [u, v, 40.0 - 0.004 * u * u - 0.001 * v * v]
        })
        .into_iter()
        .enumerate()
        .map(|(i, [x, y, z])| match i {
            27 | 30 | 31 | 35 => [x, y, 45.0],
            28 | 29 => [x, y, 50.0],
            _ => [x, y, z],
        })
        .collect::<Vec<_>>()
        .try_into()
        .unwrap()
}

/// `[[x, y], …]` as JSON.
pub fn json_pairs(points: &[[f64; 2]]) -> String {
    let items: Vec<String> = points.iter().map(|[x, y]| format!("[{x}, {y}]")).collect();
    format!("[{}]", items.join(", "))
}

/// `[[x, y, z], …]` as JSON.
pub fn json_triples(points: &[[f64; 3]]) -> String {
    let items: Vec<String> = points
        .iter()
        .map(|[x, y, z]| format!("[{x}, {y}, {z}]"))
        .collect();
    format!("[{}]", items.join(", "))
}

/// `[x0, y0, x1, …]` as JSON.
pub fn json_flat(points: &[[f64; 2]]) -> String {
    let items: Vec<String> = points
        .iter()
        .flat_map(|[x, y]| [x.to_string(), y.to_string()])
        .collect();
    format!("[{}]", items.join(", "))
}

/// An iBUG .pts file of 0-based points (written 1-based).
pub fn pts(points: &[[f64; 2]]) -> String {
    let mut s = format!("version: 1\nn_points: {}\n{{\n", points.len());
    for [x, y] in points {
        writeln!(s, "{} {}", x + 1.0, y + 1.0).unwrap();
    }
    s.push_str("}\n");
    s
}
