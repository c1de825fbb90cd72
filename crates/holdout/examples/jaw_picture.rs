//! Draws hold-out faces at yaw 0°, 30° and 60° (weak perspective, no noise):
//! the mesh shaded in grey (front-facing triangles, painter's order), the other
//! landmarks in blue, the fixed jaw points in red, the outline jaw points
//! in green (both joined along the jaw; hidden outline points hollow).
//!
//! `YAWS="0 30 60" cargo run --release -p kfm-holdout --example jaw_picture -- OUT.png [face] [pitch] [roll] [px per m]`
//! (needs the anny wheel, as `kfm`: `KFM_CACHE_DIR`, `KFM_ANNY_WHEEL`).
use holdout::generator::{Projection, Scene};
use holdout::silhouette::PosedMesh;
use holdout::{Generator, HoldoutConfig, Pose};
use image::{Rgb, RgbImage};
use template::rng::SplitMix64;

fn dot(img: &mut RgbImage, x: f64, y: f64, r: i64, c: Rgb<u8>) {
    for dy in -r..=r {
        for dx in -r..=r {
            if dx * dx + dy * dy > r * r {
                continue;
            }
            let (px, py) = (x.round() as i64 + dx, y.round() as i64 + dy);
            if px >= 0 && py >= 0 && (px as u32) < img.width() && (py as u32) < img.height() {
                img.put_pixel(px as u32, py as u32, c);
            }
        }
    }
}

fn fill(img: &mut RgbImage, p: [[f64; 2]; 3], c: Rgb<u8>) {
    let (x0, x1) = (
        p.iter().map(|q| q[0]).fold(f64::MAX, f64::min),
        p.iter().map(|q| q[0]).fold(f64::MIN, f64::max),
    );
    let (y0, y1) = (
        p.iter().map(|q| q[1]).fold(f64::MAX, f64::min),
        p.iter().map(|q| q[1]).fold(f64::MIN, f64::max),
    );
    let edge = |a: [f64; 2], b: [f64; 2], x: f64, y: f64| {
        (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0])
    };
    let area = edge(p[0], p[1], p[2][0], p[2][1]);
    if area.abs() < 1e-12 {
        return;
    }
    for y in (y0.floor().max(0.0) as u32)..=(y1.ceil().max(0.0) as u32).min(img.height() - 1) {
        for x in (x0.floor().max(0.0) as u32)..=(x1.ceil().max(0.0) as u32).min(img.width() - 1) {
            let (fx, fy) = (f64::from(x), f64::from(y));
            let w = [
                edge(p[1], p[2], fx, fy),
                edge(p[2], p[0], fx, fy),
                edge(p[0], p[1], fx, fy),
            ];
            if w.iter().all(|&v| v * area >= 0.0) {
                img.put_pixel(x, y, c);
            }
        }
    }
}

fn line(img: &mut RgbImage, a: [f64; 2], b: [f64; 2], c: Rgb<u8>) {
    let n = ((b[0] - a[0]).hypot(b[1] - a[1]).ceil() as usize).max(1);
    for i in 0..=n {
        let t = i as f64 / n as f64;
        dot(
            img,
            a[0] + t * (b[0] - a[0]),
            a[1] + t * (b[1] - a[1]),
            0,
            c,
        );
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let out = args
        .get(1)
        .ok_or("usage: jaw_picture OUT.png [face] [pitch] [roll]")?;
    let arg = |i: usize| args.get(i).and_then(|s| s.parse::<f64>().ok());
    let k = arg(2).map_or(0, |v| v as usize);
    let (pitch, roll) = (arg(3).unwrap_or(0.0), arg(4).unwrap_or(0.0));
    let scale = arg(5).unwrap_or(1500.0);
    let yaws: Vec<f64> = std::env::var("YAWS").map_or_else(
        |_| vec![0.0, 30.0, 60.0],
        |v| {
            v.split_whitespace()
                .filter_map(|y| y.parse().ok())
                .collect()
        },
    );
    let panel_size = (scale * 0.35) as u32;
    let options = template::LoadOptions::from_env();
    let anny = template::anny::AnnyOptions {
        cache_dir: options.cache_dir,
        wheel: std::env::var_os("KFM_ANNY_WHEEL").map(Into::into),
    };
    let g = Generator::load(&anny, HoldoutConfig::default(), &template::NoProgress)?;
    let mut img = RgbImage::from_pixel(
        panel_size * yaws.len() as u32,
        panel_size,
        Rgb([255, 255, 255]),
    );
    for (panel, &yaw) in yaws.iter().enumerate() {
        let base = g.scene(k);
        // a centred weak-perspective camera that fills the panel
        let mut camera = base.camera;
        camera.projection = Projection::WeakPerspective { scale };
        camera.principal_point = [
            f64::from(panel_size) * (panel as f64 + 0.5),
            f64::from(panel_size) * 0.52,
        ];
        camera.head_centre = [0.0, 0.0, -0.7];
        let scene = Scene {
            recipe: base.recipe.clone(),
            pose: Pose {
                yaw_deg: yaw,
                pitch_deg: pitch,
                roll_deg: roll,
            },
            camera,
        };
        let face = g.realise(k, scene.clone(), &mut SplitMix64::new(1))?;
        let points = g.camera_mesh(&scene);
        let mesh = PosedMesh::new(points.clone(), g.sources().triangles(), &scene.camera);
        // painter's algorithm: triangles back to front, shaded by n·view
        let tris = g.sources().triangles();
        let mut order: Vec<usize> = (0..tris.len()).collect();
        let depth = |t: &[u32; 3]| t.iter().map(|&i| points[i as usize].z).sum::<f64>();
        order.sort_by(|&a, &b| depth(&tris[a]).total_cmp(&depth(&tris[b])));
        for &ti in &order {
            let t = tris[ti];
            let [a, b, c] = t.map(|i| points[i as usize]);
            let n = (b - a).cross(&(c - a));
            let shade = mesh.facing(&a, &n);
            if shade <= 0.0 {
                continue;
            }
            let grey = (255.0 - 120.0 * shade) as u8;
            fill(
                &mut img,
                t.map(|i| scene.camera.project(&points[i as usize])),
                Rgb([grey, grey, grey]),
            );
        }
        for (i, p) in face.clean_fixed.iter().enumerate().skip(17) {
            let _ = i;
            dot(&mut img, p[0], p[1], 2, Rgb([40, 80, 220]));
        }
        for j in 0..17 {
            let (f, o) = (face.clean_fixed[j], face.clean_outline[j]);
            if j > 0 {
                line(&mut img, face.clean_fixed[j - 1], f, Rgb([220, 40, 40]));
                line(&mut img, face.clean_outline[j - 1], o, Rgb([20, 160, 40]));
            }
            dot(&mut img, f[0], f[1], 3, Rgb([220, 40, 40]));
            dot(&mut img, o[0], o[1], 3, Rgb([20, 160, 40]));
            if !face.jaw.visible[j] {
                dot(&mut img, o[0], o[1], 1, Rgb([255, 255, 255]));
            }
        }
        let moved: Vec<usize> = (0..17).filter(|&j| face.jaw.moved[j]).collect();
        let hidden: Vec<usize> = (0..17).filter(|&j| !face.jaw.visible[j]).collect();
        println!("yaw {yaw}: outline points moved {moved:?}, hidden {hidden:?}");
    }
    img.save(out)?;
    Ok(())
}
