//! Accuracy of the bilinear fit against PSKS (default and `--refine`) on faces
//! of identities held out of the template, at random poses with landmark noise:
//!
//! `cargo run --release -p kfm-bilinear --example eval_holdout -- (synthetic | CACHE.kfmt) [faces] [noise] [held_out] [seed]`
//!
//! The template is built without the last `held_out` identities; every face is
//! a held-out identity wearing a random template expression (`psks::eval`),
//! |yaw| ≤ 60°, |pitch| ≤ 30°, |roll| ≤ 30°. Jaw variants: `fixed` (the jaw
//! landmarks are the template's jaw vertices) and `outline` (on the side
//! turned away they are moved to the silhouette of the true mesh: per jaw
//! point the outermost projected vertex of a horizontal band towards the
//! cheek, every mesh vertex a candidate). Metrics: 2D NME (against the input),
//! 3D landmark error after similarity alignment / 3D IOD, pose error (angle
//! between the fitted and the true head rotation; same head frame), ms per fit.
//! Options of the bilinear fit from the environment: RANK, NOISE_IOD, ITERS,
//! ID_PRIOR, EX_PRIOR, NONNEG (0/1), INIT (initial | psks), JAW (0/1), METHODS.
use bilinear::{BasisOptions, BilinearModel, FitOptions, InitialState};
use kendall_core::{PreShape3, optimal_rotation};
use model::FaceModel;
use nalgebra::Vector3;
use psks::eval::{SyntheticEvalOptions, ground_truth_faces, identity_subset};
use std::sync::Arc;
use std::time::Instant;

fn env<T: std::str::FromStr>(k: &str, d: T) -> T {
    std::env::var(k)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(d)
}

fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let pos = q * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

/// Mean landmark distance after similarity alignment, over the true 3D IOD.
fn error_3d(fit: &[[f64; 3]], truth: &[[f64; 3]]) -> f64 {
    let pts = |v: &[[f64; 3]]| v.iter().map(|p| Vector3::from(*p)).collect::<Vec<_>>();
    let (f, t) = (pts(fit), pts(truth));
    let (zf, zt) = (PreShape3::new(&f), PreShape3::new(&t));
    // zt ≈ zf·R (row vectors).
    let r = optimal_rotation(&zt, &zf);
    let cf = f.iter().sum::<Vector3<f64>>() / f.len() as f64;
    let ct = t.iter().sum::<Vector3<f64>>() / t.len() as f64;
    // Rotate with the same convention as the pre-shapes: row · R.
    let rf: Vec<Vector3<f64>> = f
        .iter()
        .map(|p| ((p - cf).transpose() * r).transpose())
        .collect();
    let tc: Vec<Vector3<f64>> = t.iter().map(|p| p - ct).collect();
    let num: f64 = rf.iter().zip(&tc).map(|(a, b)| a.dot(b)).sum();
    let den: f64 = rf.iter().map(|a| a.norm_squared()).sum();
    let s = num / den;
    let mean = rf
        .iter()
        .zip(&tc)
        .map(|(a, b)| (a * s - b).norm())
        .sum::<f64>()
        / f.len() as f64;
    mean / (truth[36]
        .iter()
        .zip(&truth[45])
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>())
    .sqrt()
}

#[derive(Default)]
struct Acc {
    nme: Vec<f64>,
    e3: Vec<f64>,
    pose_lo: Vec<f64>,
    pose_hi: Vec<f64>,
    ms: Vec<f64>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map_or("synthetic", String::as_str);
    let arg = |i: usize| args.get(i).and_then(|s| s.parse::<f64>().ok());
    let faces_n = arg(2).map_or(200, |f| f as usize);
    let noise = arg(3).unwrap_or(0.015);
    let full = if which == "synthetic" {
        template::synthetic::generate(
            &template::synthetic::SyntheticSpec::new(170, 20, 7).with_vertices(4000),
        )
    } else {
        template::cache::open_cache(std::path::Path::new(which))?
    };
    let ni = full.identity_count();
    let held = arg(4).map_or(if which == "synthetic" { 20 } else { 15 }, |h| h as usize);
    let seed = arg(5).map_or(1, |s| s as u64);
    let db = identity_subset(&full, 0..ni - held)?;
    // EXPR_HOLD=k: the template also loses its last k expressions (the faces
    // keep wearing all of them, so some expressions are new to the model).
    let expr_hold: usize = env("EXPR_HOLD", 0);
    let db = if expr_hold > 0 {
        let keep = db.expression_count() - expr_hold;
        let mut positions = Vec::new();
        for i in 0..db.identity_count() {
            for e in 0..keep {
                positions.extend_from_slice(db.vertices(i, e));
            }
        }
        template::TemplateDb::from_parts(
            format!("{}-e{keep}", db.name()),
            db.source().to_owned(),
            db.identity_names().to_vec(),
            db.expression_names()[..keep].to_vec(),
            db.triangles().to_vec(),
            db.uvs().map(<[_]>::to_vec),
            db.vertex_count(),
            positions,
            *db.landmark_vertices(),
        )?
    } else {
        db
    };
    let o = SyntheticEvalOptions {
        faces: faces_n,
        noise_iod: noise,
        expressions: full.expression_count(),
        max_yaw_deg: 60.0,
        max_pitch_deg: 30.0,
        max_roll_deg: 30.0,
        seed,
        ..SyntheticEvalOptions::default()
    };
    let faces = ground_truth_faces(&full, ni - held..ni, &o);
    let basis = BasisOptions {
        identity_rank: env("RANK", BasisOptions::default().identity_rank),
        jaw_outline: true,
        mesh: false,
        ..BasisOptions::default()
    };
    let t = Instant::now();
    let model = BilinearModel::try_from_template(&db, &basis)?;
    let build_ms = t.elapsed().as_secs_f64() * 1e3;
    let d = FitOptions::default();
    let fo = FitOptions {
        iterations: env("ITERS", d.iterations),
        noise_iod: env("NOISE_IOD", d.noise_iod),
        identity_prior: env("ID_PRIOR", d.identity_prior),
        expression_prior: env("EX_PRIOR", d.expression_prior),
        expression_nonnegative: env("NONNEG", u8::from(d.expression_nonnegative)) == 1,
        jaw_outline: env("JAW", 1) == 1,
        expression_prior_initial: env("EX_INIT", u8::from(d.expression_prior_initial)) == 1,
        ..FitOptions::default()
    };
    let init: String = env("INIT", "initial".to_string());
    println!(
        "{}: template {}×{} ({} held out), {} faces, noise {:.1}% IOD, rank {} (ρ {}), model built in {build_ms:.0} ms; {fo:?}, init {init}",
        full.name(),
        ni - held,
        full.expression_count(),
        held,
        faces.len(),
        100.0 * noise,
        model.identity_rank(),
        model.expression_coupling_rank()
    );
    let db = Arc::new(db);
    let psks_default = psks::Fitter::try_new(Arc::clone(&db), &psks::PsksOptions::default())?;
    let mut refine_options = psks::PsksOptions::default();
    refine_options.refine.enabled = true;
    let psks_refine = psks::Fitter::try_new(Arc::clone(&db), &refine_options)?;
    let methods: String = env("METHODS", "psks refine bilinear".to_string());
    println!(
        "{:<8} {:<9} {:>8} {:>8} {:>9} {:>9} {:>9} {:>9} {:>8}",
        "jaw", "method", "NME", "3D err", "pose≤30", "p90≤30", "pose>30", "p90>30", "ms/fit"
    );
    let (focal, centre) = (1000.0, [500.0, 500.0]);
    for variant in ["fixed", "outline", "persp"] {
        if variant == "outline" && (which == "synthetic" || env("OUTLINE", 1) == 0) {
            continue;
        }
        if variant == "persp" && env("PERSP", 1) == 0 {
            continue;
        }
        let inputs: Vec<[[f64; 2]; 68]> = faces
            .iter()
            .enumerate()
            .map(|(k, f)| match variant {
                "fixed" => f.landmarks,
                "outline" => outline(&full, f, &model),
                _ => perspective(&full, f, k, noise, focal, centre),
            })
            .collect();
        let mut list: Vec<&str> = methods.split_whitespace().collect();
        if variant == "outline" && list.contains(&"bilinear") {
            list.push("bilinear_nojaw");
        }
        if variant == "persp" && list.contains(&"bilinear") {
            list.push("bilinear_persp");
        }
        for &method in &list {
            let fo = FitOptions {
                jaw_outline: match method {
                    "bilinear_nojaw" => false,
                    _ => variant == "outline" && fo.jaw_outline,
                },
                camera: if method == "bilinear_persp" {
                    bilinear::CameraModel::Perspective {
                        focal_px: focal,
                        principal_point: centre,
                    }
                } else {
                    bilinear::CameraModel::Orthographic
                },
                ..fo.clone()
            };
            let mut acc = Acc::default();
            for (f, input) in faces.iter().zip(&inputs) {
                let truth = full.landmarks(f.identity, f.expression);
                let (yaw, _, _) = model::yaw_pitch_roll(&f.rotation);
                let t = Instant::now();
                let (r, x3, nme) = match method {
                    "psks" | "refine" => {
                        let fitter = if method == "psks" {
                            &psks_default
                        } else {
                            &psks_refine
                        };
                        let Ok(fit) = fitter.fit_points(input) else {
                            continue;
                        };
                        let x = FaceModel::landmarks(
                            &*db,
                            &fit.identity_weights,
                            &fit.expression_weights,
                        );
                        (fit.camera.rotation, x.to_vec(), fit.nme)
                    }
                    "none" => continue,
                    _ => {
                        let start = if init == "psks" {
                            let fit = psks_default.fit_points(input)?;
                            InitialState {
                                identity_weights: fit.identity_weights.clone(),
                                expression_weights: fit.expression_weights.clone(),
                                rotation: fit.camera.rotation,
                                scale_translation: Some((fit.camera.scale, fit.camera.translation)),
                            }
                        } else {
                            let i = psks_default.initial_search(input)?;
                            InitialState::template_face(
                                &model,
                                i.identity,
                                i.expression,
                                i.rotation,
                            )
                        };
                        let Ok(fit) = model.fit(input, &start, &fo) else {
                            continue;
                        };
                        let x =
                            model.landmarks(&fit.identity_coefficients, &fit.expression_weights)?;
                        (fit.camera.rotation, x.to_vec(), fit.nme)
                    }
                };
                acc.ms.push(t.elapsed().as_secs_f64() * 1e3);
                let pose = r.angle_to(&f.rotation).to_degrees();
                if yaw.to_degrees().abs() <= 30.0 {
                    acc.pose_lo.push(pose);
                } else {
                    acc.pose_hi.push(pose);
                }
                acc.nme.push(nme);
                acc.e3.push(error_3d(&x3, truth));
            }
            println!(
                "{:<8} {:<9} {:>8.4} {:>8.4} {:>8.2}° {:>8.2}° {:>8.2}° {:>8.2}° {:>8.3}",
                variant,
                method,
                quantile(acc.nme, 0.5),
                quantile(acc.e3, 0.5),
                quantile(acc.pose_lo.clone(), 0.5),
                quantile(acc.pose_lo, 0.9),
                quantile(acc.pose_hi.clone(), 0.5),
                quantile(acc.pose_hi, 0.9),
                quantile(acc.ms, 0.5)
            );
        }
    }
    Ok(())
}

/// The face under a perspective camera (focal length `f` px, principal point
/// `c`) at a seeded random distance of 0.4–1.0 m (the template frame is in
/// metres), its true rotation and a centred position, with Gaussian noise of
/// `noise` × the projected inter-ocular distance.
fn perspective(
    db: &template::TemplateDb,
    f: &psks::eval::GroundTruthFace,
    k: usize,
    noise: f64,
    focal: f64,
    c: [f64; 2],
) -> [[f64; 2]; 68] {
    let mut s = (k as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    let mut uniform = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let d = 0.4 + 0.6 * uniform();
    let cam = bilinear::Camera {
        rotation: f.rotation,
        projection: bilinear::Projection::Perspective {
            focal_px: focal,
            principal_point: c,
            translation: [0.02 * (uniform() - 0.5), 0.02 * (uniform() - 0.5), -d],
        },
    };
    let lm = db.landmarks(f.identity, f.expression);
    let mut p: [[f64; 2]; 68] = std::array::from_fn(|j| cam.project(lm[j]));
    let iod = (p[36][0] - p[45][0]).hypot(p[36][1] - p[45][1]);
    let mut normal = || {
        let (u1, u2) = (1.0 - uniform(), uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    };
    for q in &mut p {
        q[0] += noise * iod * normal();
        q[1] += noise * iod * normal();
    }
    p
}

/// The face's landmarks with jaw points 0–16 on the silhouette of the true
/// mesh on the side turned away (see the module docs); the noise of the input
/// is kept (added to the clean point's displacement).
fn outline(
    db: &template::TemplateDb,
    f: &psks::eval::GroundTruthFace,
    model: &BilinearModel,
) -> [[f64; 2]; 68] {
    let mut out = f.landmarks;
    let mesh = db.vertices(f.identity, f.expression);
    let lm = db.landmarks(f.identity, f.expression);
    let r = f.rotation;
    let view_x = (r.inverse() * Vector3::z()).x;
    let iod = model.mean_inter_ocular();
    // Pixels: the face's own similarity (scale from the clean IOD ratio).
    let proj = |p: [f64; 3]| {
        let y = r * Vector3::from(p);
        [y.x, -y.y]
    };
    let (p36, p45) = (proj(lm[36]), proj(lm[45]));
    let scale = f.inter_ocular / (p36[0] - p45[0]).hypot(p36[1] - p45[1]);
    for j in 0..17 {
        let p = lm[j];
        let side = p[0].signum();
        if j == 8 || side * view_x >= 0.0 || p[0].abs() < 0.15 * iod {
            continue;
        }
        let u = {
            let (a, b) = (proj(p), proj([p[0] + side * 0.01, p[1], p[2]]));
            let l = (b[0] - a[0]).hypot(b[1] - a[1]);
            [(b[0] - a[0]) / l, (b[1] - a[1]) / l]
        };
        let score = |q: [f64; 3]| {
            let x = proj(q);
            u[0] * x[0] + u[1] * x[1]
        };
        let base = score(p);
        let mut best = (base, p);
        for v in mesh {
            let q = v.map(f64::from);
            if (q[1] - p[1]).abs() > 0.05 * iod
                || q[0] * side < 0.5 * p[0].abs()
                || q[0] * side > p[0].abs()
                || q[2] < p[2] - 0.02 * iod
            {
                continue;
            }
            let s = score(q);
            if s > best.0 {
                best = (s, q);
            }
        }
        let (a, b) = (proj(p), proj(best.1));
        out[j][0] += scale * (b[0] - a[0]);
        out[j][1] += scale * (b[1] - a[1]);
    }
    out
}
