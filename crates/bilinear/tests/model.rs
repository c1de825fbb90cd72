//! The bilinear model: reproduction of the template, dense regeneration, the
//! jaw outline and the perspective camera.
#![allow(clippy::unwrap_used)]

use bilinear::{
    BasisOptions, BilinearModel, Camera, CameraModel, FitOptions, InitialState, InverseDepth,
    Projection,
};
use nalgebra::{Rotation3, Vector3};
use proptest::prelude::*;
use template::TemplateDb;
use template::synthetic::{SyntheticSpec, generate};

fn small() -> TemplateDb {
    generate(&SyntheticSpec::new(12, 20, 3).with_vertices(600))
}

fn full_rank(db: &TemplateDb) -> BilinearModel {
    with_rank(db, db.identity_count())
}

/// The model of `db` with `identity_rank` identity modes, other options default.
fn with_rank(db: &TemplateDb, identity_rank: usize) -> BilinearModel {
    BilinearModel::from_template(
        db,
        &BasisOptions {
            identity_rank,
            ..BasisOptions::default()
        },
    )
}

fn one_hot(n: usize, k: usize) -> Vec<f64> {
    (0..n).map(|i| f64::from(u8::from(i == k))).collect()
}

/// `Σ_i Σ_e α_i β_e V_{i,e}` and the morph targets `B_e − M`, in f64.
fn direct(db: &TemplateDb, alpha: &[f64], beta: &[f64]) -> (Vec<[f64; 3]>, Vec<Vec<[f64; 3]>>) {
    let nv = db.vertex_count();
    let blends: Vec<Vec<[f64; 3]>> = (0..db.expression_count())
        .map(|e| {
            let mut b = vec![[0.0; 3]; nv];
            for (i, &a) in alpha.iter().enumerate() {
                for (o, p) in b.iter_mut().zip(db.vertices(i, e)) {
                    for c in 0..3 {
                        o[c] += a * f64::from(p[c]);
                    }
                }
            }
            b
        })
        .collect();
    let mut m = vec![[0.0; 3]; nv];
    for (b, &w) in blends.iter().zip(beta) {
        for (o, p) in m.iter_mut().zip(b) {
            for c in 0..3 {
                o[c] += w * p[c];
            }
        }
    }
    let targets = blends
        .iter()
        .map(|b| {
            b.iter()
                .zip(&m)
                .map(|(p, q)| [p[0] - q[0], p[1] - q[1], p[2] - q[2]])
                .collect()
        })
        .collect();
    (m, targets)
}

fn max_diff(a: &[[f32; 3]], b: &[[f64; 3]]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(p, q)| (0..3).map(move |c| (f64::from(p[c]) - q[c]).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn full_rank_basis_reproduces_every_template_face() {
    let db = small();
    let model = full_rank(&db);
    assert_eq!(model.identity_rank(), db.identity_count() - 1);
    for i in 0..db.identity_count() {
        let a = model
            .identity_coefficients(&one_hot(db.identity_count(), i))
            .unwrap();
        let alpha = model.identity_weights(&a);
        for (k, w) in alpha.iter().enumerate() {
            assert!(
                (w - f64::from(u8::from(k == i))).abs() < 1e-12,
                "α[{k}] = {w}"
            );
        }
        for e in 0..db.expression_count() {
            let beta = one_hot(db.expression_count(), e);
            let x = model.landmarks(&a, &beta).unwrap();
            for (p, q) in x.iter().zip(db.landmarks(i, e)) {
                for c in 0..3 {
                    assert!((p[c] - q[c]).abs() < 1e-10, "({i}, {e}): {p:?} vs {q:?}");
                }
            }
            let mesh = model.blend_mesh(&db, &alpha, &beta).unwrap();
            assert!(
                mesh.through_basis,
                "a dense α of the model goes through its basis"
            );
            let truth: Vec<[f64; 3]> = db.vertices(i, e).iter().map(|p| p.map(f64::from)).collect();
            let d = max_diff(&mesh.base, &truth);
            assert!(d < 2e-6, "mesh ({i}, {e}) differs by {d}");
        }
    }
}

#[test]
fn dense_regeneration_equals_the_direct_blend() {
    // The synthetic template's expression deltas depend on the identity (ρ > 0).
    let db = generate(&SyntheticSpec::new(30, 20, 5).with_vertices(1500));
    let model = with_rank(&db, 10);
    let (rho, resid) = model.mesh_delta_rank().unwrap();
    assert!(rho > 0 && resid < 1e-10, "ρ = {rho}, residual {resid}");
    let mut s = 0x1234_5678u64;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let ne = db.expression_count();
    for case in 0..4 {
        let a: Vec<f64> = (0..model.identity_rank()).map(|_| 0.3 * next()).collect();
        let mut beta: Vec<f64> = (0..ne).map(|_| next().max(0.0)).collect();
        beta[0] = 1.0 - beta[1..].iter().sum::<f64>();
        // In the model's span (a fit's weights) and arbitrary dense weights.
        let alpha = if case % 2 == 0 {
            model.identity_weights(&a)
        } else {
            (0..db.identity_count()).map(|_| next()).collect()
        };
        let mesh = model.blend_mesh(&db, &alpha, &beta).unwrap();
        assert_eq!(mesh.through_basis, case % 2 == 0);
        let (base, targets) = direct(&db, &alpha, &beta);
        let gain =
            alpha.iter().map(|x| x.abs()).sum::<f64>() * beta.iter().map(|x| x.abs()).sum::<f64>();
        // f32 rounding of positions ~0.15 m, times the blend gain.
        let tol = 4.0 * f64::from(f32::EPSILON) * 0.2 * gain * 8.0;
        let d = max_diff(&mesh.base, &base);
        assert!(
            d < tol,
            "case {case}: base differs by {d} (tolerance {tol})"
        );
        for (e, (t, u)) in mesh.targets.iter().zip(&targets).enumerate() {
            let d = max_diff(t, u);
            assert!(d < tol, "case {case}: target {e} differs by {d}");
        }
    }
}

#[test]
fn regeneration_rejects_another_template_and_bad_weights() {
    let db = small();
    let model = full_rank(&db);
    let other = generate(&SyntheticSpec::new(12, 20, 4).with_vertices(600));
    let alpha = one_hot(12, 0);
    let beta = one_hot(20, 0);
    assert!(matches!(
        model.blend_mesh(&other, &alpha, &beta),
        Err(bilinear::BilinearError::TemplateMismatch { .. })
    ));
    assert!(matches!(
        model.blend_mesh(&db, &alpha[..5], &beta),
        Err(bilinear::BilinearError::InvalidWeights { .. })
    ));
    let mut nan = beta.clone();
    nan[3] = f64::NAN;
    assert!(model.blend_mesh(&db, &alpha, &nan).is_err());
}

fn ortho(yaw_deg: f64) -> Camera {
    Camera {
        rotation: Rotation3::from_axis_angle(&Vector3::y_axis(), yaw_deg.to_radians()),
        projection: Projection::ScaledOrthographic {
            scale: 2000.0,
            translation: [500.0, 500.0],
        },
    }
}

fn jaw_check(db: &TemplateDb) {
    let model = BilinearModel::from_template(db, &BasisOptions::default());
    assert!(model.has_jaw_outline());
    let a = vec![0.0; model.identity_rank()];
    let beta = one_hot(db.expression_count(), 0);
    let fixed: Vec<u32> = db.landmark_vertices()[..17].to_vec();
    assert_eq!(
        model
            .jaw_correspondences(&a, &beta, &ortho(0.0), 0.5)
            .unwrap(),
        fixed
    );
    let x = model.landmarks(&a, &beta).unwrap();
    let mut mesh = vec![[0.0f64; 3]; db.vertex_count()];
    for i in 0..db.identity_count() {
        for (m, p) in mesh.iter_mut().zip(db.vertices(i, 0)) {
            for c in 0..3 {
                m[c] += f64::from(p[c]) / db.identity_count() as f64;
            }
        }
    }
    for yaw in [40.0, -40.0] {
        let cam = ortho(yaw);
        let corr = model.jaw_correspondences(&a, &beta, &cam, 0.5).unwrap();
        // Positive yaw shows the subject's right (−x): the left (+x) is turned away.
        let away = if yaw > 0.0 { 1.0 } else { -1.0 };
        let mut moved = 0;
        for j in 0..17 {
            let side = x[j][0].signum();
            if corr[j] == fixed[j] {
                continue;
            }
            assert_eq!(
                side, away,
                "yaw {yaw}: jaw point {j} moved on the side turned towards the camera"
            );
            // Further out in the image along the head's outward axis.
            let (p, q) = (cam.project(x[j]), cam.project(mesh[corr[j] as usize]));
            let u = cam.project([x[j][0] + side * 0.01, x[j][1], x[j][2]]);
            let (ux, uy) = (u[0] - p[0], u[1] - p[1]);
            assert!(
                (q[0] - p[0]) * ux + (q[1] - p[1]) * uy > 0.0,
                "jaw point {j} moved inward"
            );
            moved += 1;
        }
        assert!(
            moved >= 3,
            "yaw {yaw}: only {moved} jaw points moved to the outline"
        );
    }
}

#[test]
fn jaw_correspondences_follow_the_outline_at_yaw_and_stay_fixed_at_yaw_0() {
    jaw_check(&generate(&SyntheticSpec::new(8, 4, 2).with_vertices(4000)));
}

#[test]
fn jaw_correspondences_on_the_default_template() {
    let Ok(db) = template::load(
        &template::TemplateSpec::Default,
        &template::LoadOptions::from_env(),
        &template::NoProgress,
    ) else {
        eprintln!("skipped: the default template cannot be built here");
        return;
    };
    jaw_check(&db);
}

#[test]
fn perspective_with_a_known_focal_length_recovers_the_true_pose() {
    let db = generate(&SyntheticSpec::new(16, 20, 9).with_vertices(800));
    let model = full_rank(&db);
    let (f, c) = (1400.0, [640.0, 360.0]);
    let options = noise_free(CameraModel::Perspective {
        focal_px: f,
        principal_point: c,
    });
    for (k, (yaw, pitch, roll, dist)) in [
        (25.0, -10.0, 5.0, 0.45),
        (-40.0, 15.0, -12.0, 0.6),
        (5.0, 20.0, 25.0, 0.35),
        (55.0, -5.0, 0.0, 0.9),
    ]
    .into_iter()
    .enumerate()
    {
        let (i, e) = (k * 3 % 16, (k * 7 + 2) % 20);
        let r = Rotation3::from_axis_angle(&Vector3::z_axis(), f64::to_radians(roll))
            * Rotation3::from_axis_angle(&Vector3::x_axis(), f64::to_radians(pitch))
            * Rotation3::from_axis_angle(&Vector3::y_axis(), f64::to_radians(yaw));
        let truth = Camera {
            rotation: r,
            projection: Projection::Perspective {
                focal_px: f,
                principal_point: c,
                translation: [0.03, -0.02, -dist],
            },
        };
        let points: [[f64; 2]; 68] = std::array::from_fn(|j| truth.project(db.landmarks(i, e)[j]));
        // Start from another face, 8° off.
        let start_rot = Rotation3::from_axis_angle(&Vector3::y_axis(), 0.14) * r;
        let start = InitialState::template_face(&model, (i + 5) % 16, 0, start_rot);
        let fit = model.fit(&points, &start, &options).unwrap();
        let err = model::rotation_angle_between(&fit.camera.rotation, &r).to_degrees();
        assert!(
            err < 0.1,
            "case {k}: pose error {err}° (rms {:?})",
            fit.rms_history
        );
    }
}

#[test]
fn bad_input_is_a_typed_error() {
    let db = small();
    let model = full_rank(&db);
    let start = InitialState::template_face(&model, 0, 0, Rotation3::identity());
    let mut points = [[0.0; 2]; 68];
    assert!(matches!(
        model.fit(&points, &start, &FitOptions::default()),
        Err(bilinear::BilinearError::DegenerateLandmarks(_))
    ));
    points[3][0] = f64::NAN;
    assert!(model.fit(&points, &start, &FitOptions::default()).is_err());
    let bad = FitOptions {
        camera: CameraModel::Perspective {
            focal_px: -1.0,
            principal_point: [0.0, 0.0],
        },
        ..FitOptions::default()
    };
    assert!(matches!(
        model.fit(&points, &start, &bad),
        Err(bilinear::BilinearError::InvalidFitOptions(_))
    ));
    for outline_weight in [-0.1, 1.5, f64::NAN] {
        let bad = FitOptions {
            outline_weight,
            ..FitOptions::default()
        };
        assert!(matches!(
            model.fit(&points, &start, &bad),
            Err(bilinear::BilinearError::InvalidFitOptions(m)) if m.contains("outline_weight")
        ));
    }
    assert!(matches!(
        BilinearModel::try_from_template(
            &db,
            &BasisOptions {
                identity_rank: 0,
                ..BasisOptions::default()
            }
        ),
        Err(bilinear::BilinearError::InvalidBasisOptions(_))
    ));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]
    /// `α(a)` sums to 1 and `a(α(a)) = a`.
    #[test]
    fn identity_weights_round_trip(seed in 0u64..1000) {
        let db = small();
        let model = BilinearModel::from_template(&db, &BasisOptions { identity_rank: 6, mesh: false, ..BasisOptions::default() });
        let a: Vec<f64> = (0..6).map(|k| ((seed * 31 + k * 17) % 101) as f64 / 50.0 - 1.0).collect();
        let alpha = model.identity_weights(&a);
        prop_assert!((alpha.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let back = model.identity_coefficients(&alpha).unwrap();
        for (x, y) in a.iter().zip(&back) {
            prop_assert!((x - y).abs() < 1e-12);
        }
    }
}

/// Fit options for noise-free synthetic faces: many iterations, a
/// negligible prior, the jaw on its fixed vertices.
fn noise_free(camera: CameraModel) -> FitOptions {
    FitOptions {
        iterations: 30,
        noise_iod: 1e-5,
        // Least squares: the robust jaw's scale is a multiple of the noise,
        // which these exact landmarks do not have.
        jaw_robust_scale: None,
        jaw_outline: false,
        expression_prior_initial: false,
        camera,
        ..FitOptions::default()
    }
}

/// A perspective camera (f = 1200 px, principal point (640, 360)) with the
/// head `depth` metres away.
fn close_camera(rotation: Rotation3<f64>, depth: f64) -> Camera {
    Camera {
        rotation,
        projection: Projection::Perspective {
            focal_px: 1200.0,
            principal_point: [640.0, 360.0],
            translation: [0.02, -0.01, -depth],
        },
    }
}

/// `CameraModel::InverseDepth` on noise-free faces: the true pose under
/// perspective (κ found from 0), and weak perspective kept (κ = 0) for a
/// face that was projected orthographically.
#[test]
fn the_inverse_depth_camera_recovers_perspective_and_keeps_weak_perspective() {
    let db = generate(&SyntheticSpec::new(16, 20, 9).with_vertices(800));
    let model = full_rank(&db);
    let c = [640.0, 360.0];
    let options = FitOptions {
        inverse_depth_prior: 0.0,
        ..noise_free(CameraModel::InverseDepth { principal_point: c })
    };
    let r = Rotation3::from_axis_angle(&Vector3::y_axis(), 0.45)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), -0.2);
    let (i, e) = (3, 5);
    let start_rot = Rotation3::from_axis_angle(&Vector3::y_axis(), 0.14) * r;
    let start = InitialState::template_face(&model, (i + 5) % 16, 0, start_rot);
    let perspective = close_camera(r, 0.4);
    let points: [[f64; 2]; 68] =
        std::array::from_fn(|j| perspective.project(db.landmarks(i, e)[j]));
    let fit = model.fit(&points, &start, &options).unwrap();
    let err = model::rotation_angle_between(&fit.camera.rotation, &r).to_degrees();
    assert!(err < 0.1, "pose error {err}° (rms {:?})", fit.rms_history);
    let Projection::Perspective { translation, .. } = fit.camera.projection else {
        panic!("a close face is fitted in perspective: {:?}", fit.camera);
    };
    // The depth trades against the identity's shape (a full-rank model and
    // no prior here): 0.35 m measured for the true 0.4 m.
    assert!(
        (-translation[2] / 0.4 - 1.0).abs() < 0.2,
        "depth {}",
        -translation[2]
    );

    let ortho = ortho(35.0);
    let points: [[f64; 2]; 68] = std::array::from_fn(|j| ortho.project(db.landmarks(i, e)[j]));
    let start = InitialState::template_face(&model, (i + 5) % 16, 0, ortho.rotation);
    let fit = model.fit(&points, &start, &options).unwrap();
    let kappa = match fit.camera.projection {
        Projection::ScaledOrthographic { .. } => 0.0,
        Projection::Perspective { translation, .. } => -1.0 / translation[2],
    };
    // The face's own depth is ≈ 0.1 m: κ = 0.01/m would be a 100 m distance.
    assert!(kappa < 0.01, "κ {kappa}/m for an orthographic face");
    let err = model::rotation_angle_between(&fit.camera.rotation, &ortho.rotation).to_degrees();
    assert!(err < 0.1, "pose error {err}°");
}

/// `BilinearFit::inverse_depth_descent`: a weak fit of a close face wants
/// perspective (> 0), a weak fit of an orthographic face is stationary at
/// κ = 0 (≈ 0 next to the close face's), and it matches the energy's
/// derivative along κ (central differences through `InverseDepth`).
#[test]
fn the_inverse_depth_descent_says_when_perspective_helps() {
    let db = generate(&SyntheticSpec::new(16, 20, 9).with_vertices(800));
    let model = full_rank(&db);
    let c = [640.0, 360.0];
    let options = noise_free(CameraModel::Orthographic);
    let r = Rotation3::from_axis_angle(&Vector3::y_axis(), 0.45);
    let (i, e) = (3, 5);
    let close = close_camera(r, 0.35);
    let start = InitialState::template_face(&model, i, e, r);
    let points: [[f64; 2]; 68] = std::array::from_fn(|j| close.project(db.landmarks(i, e)[j]));
    let weak = model.fit(&points, &start, &options).unwrap();
    let g = weak.inverse_depth_descent(&points, c);
    assert!(g > 0.0, "descent {g} for a face 0.35 m away");
    // −½ dE/dκ at κ = 0 by central differences (one-sided: κ ≥ 0).
    let energy = |kappa: f64| -> f64 {
        let p = InverseDepth {
            kappa,
            ..InverseDepth::of(&weak.camera, c)
        };
        let camera = p.camera(weak.camera.rotation).unwrap();
        weak.landmarks_3d
            .iter()
            .zip(&points)
            .map(|(x, b)| {
                let q = camera.project(*x);
                (q[0] - b[0]).powi(2) + (q[1] - b[1]).powi(2)
            })
            .sum()
    };
    let h = 1e-4;
    let fd = -(energy(2.0 * h) - energy(0.0)) / (4.0 * h);
    assert!((fd / g - 1.0).abs() < 1e-2, "descent {g} against {fd}");

    let far = ortho(25.0);
    let start = InitialState::template_face(&model, i, e, far.rotation);
    let points: [[f64; 2]; 68] = std::array::from_fn(|j| far.project(db.landmarks(i, e)[j]));
    let weak = model.fit(&points, &start, &options).unwrap();
    let g0 = weak.inverse_depth_descent(&points, c);
    assert!(
        g0.abs() < 1e-6 * g,
        "descent {g0} for an orthographic face ({g} close)"
    );
}

#[test]
fn an_estimated_focal_length_lands_near_the_true_one() {
    let db = generate(&SyntheticSpec::new(16, 20, 9).with_vertices(800));
    let model = full_rank(&db);
    let (f, c) = (1200.0, [640.0, 360.0]);
    let r = Rotation3::from_axis_angle(&Vector3::y_axis(), 0.5)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), 0.2);
    let truth = Camera {
        rotation: r,
        projection: Projection::Perspective {
            focal_px: f,
            principal_point: c,
            translation: [0.0, 0.0, -0.35],
        },
    };
    let points: [[f64; 2]; 68] = std::array::from_fn(|j| truth.project(db.landmarks(3, 5)[j]));
    let start = InitialState::template_face(&model, 3, 5, r);
    let options = FitOptions {
        iterations: 15,
        noise_iod: 1e-5,
        jaw_outline: false,
        camera: CameraModel::PerspectiveEstimated { principal_point: c },
        ..FitOptions::default()
    };
    let fit = model.fit(&points, &start, &options).unwrap();
    let Projection::Perspective { focal_px, .. } = fit.camera.projection else {
        panic!("an estimated perspective fit returns a perspective camera");
    };
    assert!(
        (focal_px / f - 1.0).abs() < 0.1,
        "focal {focal_px} px for {f}"
    );
    assert!(model::rotation_angle_between(&fit.camera.rotation, &r).to_degrees() < 0.5);
}

#[test]
fn a_stored_model_reads_back_equal_and_only_for_its_template() {
    let db = generate(&SyntheticSpec::new(20, 20, 6).with_vertices(900));
    let model = BilinearModel::from_template(&db, &BasisOptions::default());
    let mut bytes = Vec::new();
    model.write_to(&db, &mut bytes).unwrap();
    let back = BilinearModel::read_from(&db, &mut bytes.as_slice()).unwrap();
    // Same fits and the same meshes.
    let a: Vec<f64> = (0..model.identity_rank())
        .map(|k| 0.05 * (k as f64).sin())
        .collect();
    let mut beta = one_hot(20, 0);
    beta[3] = 0.4;
    beta[0] = 0.6;
    assert_eq!(
        model.landmarks(&a, &beta).unwrap(),
        back.landmarks(&a, &beta).unwrap()
    );
    let alpha = model.identity_weights(&a);
    assert_eq!(
        model.blend_mesh(&db, &alpha, &beta).unwrap(),
        back.blend_mesh(&db, &alpha, &beta).unwrap()
    );
    let other = generate(&SyntheticSpec::new(20, 20, 7).with_vertices(900));
    assert!(matches!(
        BilinearModel::read_from(&other, &mut bytes.as_slice()),
        Err(bilinear::BilinearError::TemplateMismatch { .. })
    ));
    assert!(matches!(
        BilinearModel::read_from(&db, &mut &bytes[..bytes.len() / 2]),
        Err(bilinear::BilinearError::Io(_))
    ));
    let mut junk = bytes.clone();
    junk[0] = b'X';
    assert!(matches!(
        BilinearModel::read_from(&db, &mut junk.as_slice()),
        Err(bilinear::BilinearError::InvalidModelFile(_))
    ));
}

/// `FitOptions::outline_weight`: a jaw point fitted off its fixed vertex (on
/// the outline) weighs `w_o²` in the energy. Lowering the weight is a trade
/// along the fit's Pareto front: the outline points' residual grows and the
/// rest of the energy (the other points' residual; the priors are negligible
/// here) does not, as long as the fits pick the same strip candidates (a
/// neighbouring candidate can win instead at another weight: those yaws are
/// skipped, and at least three must agree). Without strip picks (yaw 0) the
/// weight changes nothing.
#[test]
fn an_outline_point_weighs_less_than_a_skin_point() {
    let db = generate(&SyntheticSpec::new(8, 4, 2).with_vertices(4000));
    // Three identity modes of eight identities: the model cannot follow
    // every point exactly.
    let model = with_rank(&db, 3);
    let (i, e) = (5, 2);
    let options = |outline_weight: f64| FitOptions {
        iterations: 30,
        noise_iod: 1e-4,
        outline_weight,
        // The outline weight alone: the robust jaw would scale the jaw
        // residuals by the tiny noise too.
        jaw_robust_scale: None,
        ..FitOptions::default()
    };
    let fixed: Vec<u32> = db.landmark_vertices()[..17].to_vec();
    let mesh = db.vertices(i, e);
    let mut compared = 0;
    for yaw in [
        0.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0, -30.0, -35.0, -40.0, -45.0, -50.0, -55.0,
    ] {
        let cam = ortho(yaw);
        // The outline a detector reports: the true face's own silhouette
        // vertices (picked on the mean face), then projected.
        let a0 = vec![0.0; model.identity_rank()];
        let outline = model
            .jaw_correspondences(&a0, &one_hot(db.expression_count(), 0), &cam, 0.5)
            .unwrap();
        let points: [[f64; 2]; 68] = std::array::from_fn(|j| {
            let v = if j < 17 {
                outline[j]
            } else {
                db.landmark_vertices()[j]
            };
            let p = mesh[v as usize];
            cam.project([f64::from(p[0]), f64::from(p[1]), f64::from(p[2])])
        });
        let start = InitialState::template_face(&model, 0, 0, cam.rotation);
        let fits: Vec<_> = [1.0, 0.5, 0.1]
            .iter()
            .map(|&w| model.fit(&points, &start, &options(w)).unwrap())
            .collect();
        let split = |f: &bilinear::BilinearFit| {
            let (mut skin, mut out) = (0.0, 0.0);
            for (j, (p, q)) in f.fitted_landmarks.iter().zip(&points).enumerate() {
                let d = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
                if j < 17 && f.jaw_vertices[j] != fixed[j] {
                    out += d;
                } else {
                    skin += d;
                }
            }
            (skin, out)
        };
        if yaw == 0.0 {
            assert!(fits.iter().all(|f| f.jaw_vertices == fixed));
            assert_eq!(fits[0].fitted_landmarks, fits[1].fitted_landmarks);
            assert_eq!(fits[0].identity_coefficients, fits[2].identity_coefficients);
            continue;
        }
        let moved = fits[0]
            .jaw_vertices
            .iter()
            .zip(&fixed)
            .filter(|(a, b)| a != b)
            .count();
        assert!(moved >= 3, "only {moved} jaw points on the outline");
        if fits[1..]
            .iter()
            .any(|f| f.jaw_vertices != fits[0].jaw_vertices)
        {
            continue;
        }
        compared += 1;
        let s: Vec<(f64, f64)> = fits.iter().map(split).collect();
        for k in 1..s.len() {
            assert!(
                s[k].0 <= s[k - 1].0 * (1.0 + 1e-6) && s[k].1 > s[k - 1].1,
                "yaw {yaw}, weights 1, 0.5, 0.1: (skin, outline) squared residuals {s:?}"
            );
        }
    }
    assert!(compared >= 3, "only {compared} yaws picked alike");
}

/// The inner landmarks 17–67 of `x`, centred.
fn inner_centred(x: &[[f64; 3]; 68]) -> Vec<Vector3<f64>> {
    let p: Vec<Vector3<f64>> = x[template::frame::ALIGNMENT_LANDMARKS]
        .iter()
        .map(|q| Vector3::from(*q))
        .collect();
    let c = p.iter().sum::<Vector3<f64>>() / p.len() as f64;
    p.into_iter().map(|q| q - c).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// In the canonical head frame no identity of the reduced basis turns
    /// the face: the rotation from the mean neutral face's inner landmarks
    /// onto those of any identity coefficients (within ±4σ of the
    /// template's spread, neutral) is the identity; the raw synthetic
    /// template's identities do turn it.
    #[test]
    fn no_identity_of_a_canonical_template_turns_the_face(
        coefficients in proptest::collection::vec(-4.0f64..4.0, 11),
    ) {
        let raw = small();
        let (db, _) = raw.clone().into_canonical_frame().unwrap();
        let neutral = one_hot(db.expression_count(), 0);
        let turn = |model: &BilinearModel| {
            let r = model.identity_rank();
            // a has covariance I/n over the template: σ = 1/√n.
            let sd = 1.0 / (model.identity_count() as f64).sqrt();
            let a: Vec<f64> = coefficients[..r].iter().map(|c| c * sd).collect();
            let mean = model.landmarks(&vec![0.0; r], &neutral).unwrap();
            let x = model.landmarks(&a, &neutral).unwrap();
            let k = template::frame::kabsch(&inner_centred(&mean), &inner_centred(&x));
            model::rotation_angle_between(&k, &Rotation3::identity()).to_degrees()
        };
        let aligned = turn(&full_rank(&db));
        // The meshes are stored in f32: rounding turns them by ~1e-6°.
        prop_assert!(aligned < 1e-4, "a canonical identity turns the face by {aligned}°");
        prop_assume!(coefficients.iter().map(|c| c * c).sum::<f64>() > 4.0);
        let unaligned = turn(&full_rank(&raw));
        prop_assert!(unaligned > 1e-3, "the raw template's identities turn it by {unaligned}°");
    }
}
