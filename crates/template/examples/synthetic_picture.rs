//! Renders a synthetic template mesh frontally and from the side, with its 68
//! landmarks in red, as a binary PPM picture (no image dependency needed).
//!
//! `cargo run -p kfm-template --example synthetic_picture -- OUT.ppm [SPEC] [IDENTITY] [EXPRESSION]`

use std::io::Write;
use template::synthetic::{SyntheticSpec, generate};

const SIZE: usize = 400;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let out = args.get(1).map_or("synthetic.ppm", String::as_str);
    let spec: SyntheticSpec = args.get(2).map_or("3x20:1", String::as_str).parse()?;
    let identity: usize = args.get(3).map_or(Ok(0), |s| s.parse())?;
    let expression: usize = args.get(4).map_or(Ok(0), |s| s.parse())?;
    let db = generate(&spec);
    let vertices = db.vertices(identity, expression);
    let mut image = vec![[255u8; 3]; 2 * SIZE * SIZE];
    for (panel, view) in [(0, false), (1, true)] {
        // Frontal: screen (x, y) = (x, y), depth z; side: seen from the
        // subject's left (+x), screen x = −z.
        let project = |p: [f32; 3]| -> [f64; 3] {
            let (x, y, z) = (f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            let (sx, sz) = if view { (-z, x) } else { (x, z) };
            [
                (sx / 0.28 + 0.5) * SIZE as f64,
                (0.5 - y / 0.28) * SIZE as f64,
                sz,
            ]
        };
        let mut depth = vec![f64::NEG_INFINITY; SIZE * SIZE];
        for t in db.triangles() {
            let [a, b, c] = t.map(|v| project(vertices[v as usize]));
            let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
            if area >= 0.0 {
                continue; // back-facing (screen y points down)
            }
            let p = t.map(|v| vertices[v as usize]);
            let u = [p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]];
            let w = [p[2][0] - p[0][0], p[2][1] - p[0][1], p[2][2] - p[0][2]];
            let n = [
                u[1] * w[2] - u[2] * w[1],
                u[2] * w[0] - u[0] * w[2],
                u[0] * w[1] - u[1] * w[0],
            ];
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt().max(1e-12);
            let toward = if view { n[0] } else { n[2] };
            let shade = (40.0 + 200.0 * (toward / len).max(0.0)) as u8;
            let (x0, x1) = (
                a[0].min(b[0]).min(c[0]).floor().max(0.0) as usize,
                a[0].max(b[0]).max(c[0]).ceil().min(SIZE as f64 - 1.0) as usize,
            );
            let (y0, y1) = (
                a[1].min(b[1]).min(c[1]).floor().max(0.0) as usize,
                a[1].max(b[1]).max(c[1]).ceil().min(SIZE as f64 - 1.0) as usize,
            );
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                    let l1 = ((b[0] - px) * (c[1] - py) - (b[1] - py) * (c[0] - px)) / area;
                    let l2 = ((c[0] - px) * (a[1] - py) - (c[1] - py) * (a[0] - px)) / area;
                    let l3 = 1.0 - l1 - l2;
                    if l1 < 0.0 || l2 < 0.0 || l3 < 0.0 {
                        continue;
                    }
                    let z = l1 * a[2] + l2 * b[2] + l3 * c[2];
                    if z > depth[y * SIZE + x] {
                        depth[y * SIZE + x] = z;
                        image[y * 2 * SIZE + panel * SIZE + x] = [shade; 3];
                    }
                }
            }
        }
        for l in db.landmarks(identity, expression) {
            let s = project([l[0] as f32, l[1] as f32, l[2] as f32]);
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    let (x, y) = (s[0] as i64 + dx, s[1] as i64 + dy);
                    if (0..SIZE as i64).contains(&x) && (0..SIZE as i64).contains(&y) {
                        image[y as usize * 2 * SIZE + panel * SIZE + x as usize] = [230, 20, 20];
                    }
                }
            }
        }
    }
    let mut f = std::io::BufWriter::new(std::fs::File::create(out)?);
    write!(f, "P6\n{} {}\n255\n", 2 * SIZE, SIZE)?;
    f.write_all(&image.concat())?;
    Ok(())
}
