//! How the baselines' defaults were chosen: synthetic faces of template
//! identities held out of the model (not the hold-out benchmark).
//!
//! `cargo run --release -p kfm-baselines --example tune -- CACHE.kfmt METHOD [faces]`
//!
//! The model is built from the first 130 identities of the template; the
//! faces are identities 130–149 wearing random template expressions at
//! |yaw| ≤ 60°, |pitch|, |roll| ≤ 30°, with 1.5 % IOD landmark noise (fixed
//! jaw vertices), seed 3. Options from the environment (unset: the
//! library's defaults): `COMPONENTS` (3dmm) or `RID`/`REXP` (bilinear),
//! `W_SHAPE`/`W_EXPR` (prior weights), `ITER`, `NOISE` (the prior's σ, IOD),
//! `JAW=1` (fit the jaw outline; off by default here, the faces' jaw points
//! are fixed vertices). Prints the median 2D NME, the median
//! 3D landmark error / IOD (the regenerated template blend against the true
//! landmarks, head frame), the median pose error and the mean time per fit.
#![allow(clippy::unwrap_used, clippy::print_stdout)]

use baselines::{threedmm, tucker};
use model::{FaceModel, rotation_angle_between};
use std::time::Instant;

fn env<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let db = template::cache::open_cache(std::path::Path::new(&args[1]))?;
    let method = args.get(2).map_or("3dmm", String::as_str);
    let faces: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(200);
    let train = psks::eval::identity_subset(&db, 0..130)?;
    let o = psks::eval::SyntheticEvalOptions {
        faces,
        noise_iod: 0.015,
        max_yaw_deg: 60.0,
        max_pitch_deg: 30.0,
        max_roll_deg: 30.0,
        seed: 3,
        ..Default::default()
    };
    let truth = psks::eval::ground_truth_faces(&db, 130..150, &o);
    let iter = env("ITER", 6usize);
    let noise = env("NOISE", 0.01f64);
    // Unset options are the library's defaults.
    let (ws, we) = if method == "3dmm" {
        let d = threedmm::FitOptions::default();
        (
            env("W_SHAPE", d.shape_prior),
            env("W_EXPR", d.expression_prior),
        )
    } else {
        let d = tucker::FitOptions::default();
        (
            env("W_SHAPE", d.identity_prior),
            env("W_EXPR", d.expression_prior),
        )
    };
    type FitFn<'a> =
        Box<dyn Fn(&[[f64; 2]; 68]) -> (Vec<f64>, Vec<f64>, bilinear::Camera, Vec<[f64; 2]>) + 'a>;
    let fit: FitFn<'_> = match method {
        "3dmm" => {
            let m = threedmm::MorphableModel::try_from_template(
                &train,
                &threedmm::ModelOptions {
                    components: env("COMPONENTS", threedmm::ModelOptions::default().components),
                    jaw_outline: true,
                },
            )?;
            let fo = threedmm::FitOptions {
                iterations: iter,
                noise_iod: noise,
                shape_prior: ws,
                expression_prior: we,
                jaw_outline: std::env::var("JAW").is_ok(),
                ..Default::default()
            };
            Box::new(move |p| {
                let f = m.fit(p, &fo).unwrap();
                (
                    f.identity_weights,
                    f.expression_weights,
                    f.camera,
                    f.fitted_landmarks,
                )
            })
        }
        _ => {
            let m = tucker::TuckerModel::try_from_template(
                &train,
                &tucker::ModelOptions {
                    identity_rank: env("RID", tucker::ModelOptions::default().identity_rank),
                    expression_rank: env("REXP", tucker::ModelOptions::default().expression_rank),
                    jaw_outline: true,
                },
            )?;
            let fo = tucker::FitOptions {
                iterations: iter,
                noise_iod: noise,
                identity_prior: ws,
                expression_prior: we,
                jaw_outline: std::env::var("JAW").is_ok(),
                ..Default::default()
            };
            Box::new(move |p| {
                let f = m.fit(p, &fo).unwrap();
                (
                    f.identity_weights,
                    f.expression_weights,
                    f.camera,
                    f.fitted_landmarks,
                )
            })
        }
    };
    let (mut nme, mut e3, mut pose) = (vec![], vec![], vec![]);
    let mut seconds = 0.0;
    for face in &truth {
        let t0 = Instant::now();
        let (a, b, cam, fitted) = fit(&face.landmarks);
        seconds += t0.elapsed().as_secs_f64();
        let err: f64 = fitted
            .iter()
            .zip(&face.landmarks)
            .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
            .sum::<f64>()
            / 68.0
            / face.inter_ocular;
        nme.push(err);
        let x = train.try_landmarks(&a, &b)?;
        let t = db.landmarks(face.identity, face.expression);
        let iod3 = (0..3)
            .map(|c| (t[36][c] - t[45][c]).powi(2))
            .sum::<f64>()
            .sqrt();
        let d: f64 = x
            .iter()
            .zip(t)
            .map(|(p, q)| (0..3).map(|c| (p[c] - q[c]).powi(2)).sum::<f64>().sqrt())
            .sum::<f64>()
            / 68.0;
        e3.push(d / iod3);
        pose.push(rotation_angle_between(&cam.rotation, &face.rotation).to_degrees());
    }
    let ms = seconds * 1e3 / truth.len() as f64;
    println!(
        "{method} iter {iter} noise {noise} w {ws}/{we}: NME {:.4}  3D {:.4}  pose {:.2}°  {ms:.2} ms/fit",
        median(nme),
        median(e3),
        median(pose)
    );
    Ok(())
}
