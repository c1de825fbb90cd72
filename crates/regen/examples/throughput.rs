//! Times regeneration and the writers at the paper's database scale
//! (150 identities × 20 expressions, ~11.5k vertices):
//! `cargo run --release -p kfm-regen --example throughput -- [DIR [IDS EXPRS]]`
//! (IDS EXPRS: time only that many used identities and expressions).
//! The fit is made by hand with as many used weights as a path search leaves
//! (a few identities, a few expressions); nothing here is asserted.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests and examples may unwrap
use regen::{Durability, RegenOptions, glb_bytes, regenerate_with, write_glb, write_glb_with};
use std::path::PathBuf;
use std::time::Instant;

fn time<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut out = f();
    let t = Instant::now();
    for _ in 0..reps {
        out = f();
    }
    (t.elapsed().as_secs_f64() * 1e3 / reps as f64, out)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| std::env::temp_dir().display().to_string()),
    );
    let db = template::synthetic::generate(&template::synthetic::SyntheticSpec::new(150, 20, 7));
    let arg = |k: usize| {
        std::env::args()
            .nth(k)
            .and_then(|a| a.parse::<usize>().ok())
    };
    let cases = match (arg(2), arg(3)) {
        (Some(na), Some(nb)) if (1..=150).contains(&na) && (1..=20).contains(&nb) => vec![(na, nb)],
        _ => vec![(1, 1), (4, 3), (10, 6), (150, 20)],
    };
    for (na, nb) in cases {
        let mut alpha = vec![0.0; 150];
        let mut beta = vec![0.0; 20];
        (0..na).for_each(|i| alpha[i * 150 / na] = 1.0 / na as f64);
        (0..nb).for_each(|e| beta[e] = 1.0 / nb as f64);
        let fit = model::Fit {
            version: model::FIT_FORMAT_VERSION,
            method: "hand-made".into(),
            template: db.name().into(),
            identity_weights: alpha,
            expression_weights: beta,
            identity_names: vec![],
            expression_names: vec![],
            camera: model::Camera::orthographic(
                nalgebra::Rotation3::identity(),
                1500.0,
                [200.0, 200.0],
            ),
            pose: model::Pose {
                yaw_deg: 0.0,
                pitch_deg: 0.0,
                roll_deg: 0.0,
            },
            fitted_landmarks: vec![],
            kendall_error: 0.0,
            nme: 0.0,
            timings_ms: model::Timings::default(),
            details: serde_json::Value::Null,
        };
        for morph in [false, true] {
            let opts = RegenOptions {
                morph_targets: morph,
            };
            let (t_regen, mesh) = time(50, || regenerate_with(&db, &fit, &opts));
            let mesh = mesh?;
            let (t_bytes, bytes) = time(50, || glb_bytes(&mesh, None));
            let size = bytes?.len();
            let path = dir.join("throughput.glb");
            let (t_write, r) = time(20, || write_glb(&path, &mesh, None));
            r?;
            let (t_nosync, r) = time(50, || {
                write_glb_with(&path, &mesh, None, &Default::default(), Durability::NoSync)
            });
            r?;
            println!(
                "{na:>3} ids × {nb:>2} exprs, morph {morph:5}: regenerate {t_regen:6.3} ms, glb bytes {t_bytes:6.3} ms ({:.2} MB), write_glb (fsync) {t_write:6.3} ms, write_glb_with NoSync {t_nosync:6.3} ms",
                size as f64 / 1e6
            );
        }
    }
    println!(
        "{} vertices, {} triangles",
        db.vertex_count(),
        db.triangles().len()
    );
    Ok(())
}
