//! Small OBJ trees for the loader tests.
#![allow(dead_code, clippy::unwrap_used)]

use std::fmt::Write as _;
use std::path::Path;

/// A (rows × cols) grid of quads, z = a smooth bump scaled by `k`, with uvs;
/// vertices numbered row-major (so the file's `v` order is known).
pub fn grid_obj(rows: usize, cols: usize, k: f32, scale: f32) -> String {
    let mut s = String::from("# test grid\nmtllib none.mtl\no grid\n");
    for r in 0..rows {
        for c in 0..cols {
            let (x, y) = (
                c as f32 / (cols - 1) as f32 - 0.5,
                r as f32 / (rows - 1) as f32 - 0.5,
            );
            let z = k * (1.0 - x * x - y * y);
            writeln!(
                s,
                "v {} {} {}",
                x * 0.2 * scale,
                y * 0.2 * scale,
                z * 0.1 * scale
            )
            .unwrap();
        }
    }
    for r in 0..rows {
        for c in 0..cols {
            writeln!(
                s,
                "vt {} {}",
                c as f32 / (cols - 1) as f32,
                r as f32 / (rows - 1) as f32
            )
            .unwrap();
        }
    }
    s.push_str("vn 0 0 1\ns off\ng face\n");
    for r in 0..rows - 1 {
        for c in 0..cols - 1 {
            let v = |r: usize, c: usize| r * cols + c + 1;
            let (a, b, cc, d) = (v(r, c), v(r, c + 1), v(r + 1, c + 1), v(r + 1, c));
            writeln!(s, "f {a}/{a}/1 {b}/{b}/1 {cc}/{cc}/1 {d}/{d}/1").unwrap();
        }
    }
    s
}

/// 68 vertex indices of a grid of at least 68 vertices, eye corners 36 and
/// 45 on the middle row near its ends (so their distance is face-like).
pub fn landmark_indices(rows: usize, cols: usize) -> Vec<u32> {
    let mut v: Vec<u32> = (0..68).collect();
    v[36] = (rows / 2 * cols + 1) as u32;
    v[45] = (rows / 2 * cols + cols - 2) as u32;
    v
}

pub fn write(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

pub fn write_landmarks_json(path: &Path, indices: &[u32]) {
    write(path, &serde_json::to_string(indices).unwrap());
}
