//! The contract of a fit: regeneration, camera, path list, serde, determinism.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use dlm::DlmVariant;
use model::{FaceModel, Fit, FitError, head_rotation};
use psks::eval::{GroundTruthFace, SyntheticEvalOptions, ground_truth_faces, identity_subset};
use psks::{Direction, Fitter, PsksDetails, PsksOptions, SearchKind};
use std::sync::Arc;
use std::sync::OnceLock;
use template::TemplateDb;
use template::synthetic::{SyntheticSpec, generate};

/// 8 identities (the first 6 are the template) × 20 expressions, small meshes.
fn full_db() -> &'static TemplateDb {
    static DB: OnceLock<TemplateDb> = OnceLock::new();
    DB.get_or_init(|| generate(&SyntheticSpec::new(8, 20, 11).with_vertices(400)))
}

fn template_db() -> Arc<TemplateDb> {
    static DB: OnceLock<Arc<TemplateDb>> = OnceLock::new();
    Arc::clone(DB.get_or_init(|| Arc::new(identity_subset(full_db(), 0..6).unwrap())))
}

/// The PSKS record of a fit.
fn details(fit: &Fit) -> PsksDetails {
    PsksDetails::of(fit).unwrap()
}

fn faces(n: usize, noise: f64, seed: u64) -> Vec<GroundTruthFace> {
    let o = SyntheticEvalOptions {
        faces: n,
        noise_iod: noise,
        seed,
        ..SyntheticEvalOptions::default()
    };
    ground_truth_faces(full_db(), 6..8, &o)
}

/// The path search alone (the final refinement off: its contract is in tests/refine.rs).
fn options(search: SearchKind, dlm: DlmVariant) -> PsksOptions {
    let mut o = PsksOptions {
        search,
        dlm,
        ..PsksOptions::default()
    };
    o.refine.enabled = false;
    o
}

fn all_options() -> Vec<PsksOptions> {
    SearchKind::ALL
        .into_iter()
        .flat_map(|s| DlmVariant::ALL.into_iter().map(move |d| options(s, d)))
        .collect()
}

/// Blend the full meshes with α ⊗ β (as regeneration does, from the f32
/// positions), take the landmark vertices, pose and project them.
fn regenerated_landmarks(db: &TemplateDb, fit: &Fit) -> Vec<[f64; 2]> {
    let lv = db.landmark_vertices();
    let mut mesh = vec![[0.0f64; 3]; db.vertex_count()];
    for (i, a) in fit.identity_weights.iter().enumerate() {
        for (e, b) in fit.expression_weights.iter().enumerate() {
            for (m, p) in mesh.iter_mut().zip(db.vertices(i, e)) {
                for c in 0..3 {
                    m[c] += a * b * f64::from(p[c]);
                }
            }
        }
    }
    lv.iter().map(|&v| fit.project(mesh[v as usize])).collect()
}

#[test]
fn blend_of_wrong_length_weights_is_an_error() {
    let db = template_db();
    let (ni, ne) = (db.identity_count(), db.expression_count());
    let (mut alpha, mut beta) = (vec![0.0; ni], vec![0.0; ne]);
    alpha[1] = 1.0;
    beta[2] = 1.0;
    assert_eq!(
        db.try_landmarks(&alpha, &beta).unwrap(),
        *db.landmarks(1, 2)
    );
    for (a, b) in [(ni + 1, ne), (ni, ne - 1), (0, 0)] {
        let err = db.try_landmarks(&vec![0.1; a], &vec![0.1; b]).unwrap_err();
        assert_eq!(
            err,
            psks::FitError::WeightCount {
                identity_weights: a,
                expression_weights: b,
                identities: ni,
                expressions: ne
            }
        );
    }
}

#[test]
fn regenerated_mesh_reproduces_the_fitted_landmarks() {
    let db = template_db();
    for o in all_options().into_iter().chain([PsksOptions::default()]) {
        let fitter = Fitter::new(Arc::clone(&db), &o);
        for f in faces(4, 0.01, 5) {
            let fit = fitter.fit_points(&f.landmarks).unwrap();
            let regen = regenerated_landmarks(&db, &fit);
            let blended =
                FaceModel::landmarks(&*db, &fit.identity_weights, &fit.expression_weights);
            for j in 0..68 {
                let p = fit.project(blended[j]);
                for c in 0..2 {
                    assert!(
                        (regen[j][c] - fit.fitted_landmarks[j][c]).abs() < 1e-8,
                        "{j} {c}"
                    );
                    assert!((p[c] - fit.fitted_landmarks[j][c]).abs() < 1e-9);
                }
            }
            // image_from_head is the scaled F·R_head plus translation.
            let m = fit.camera.image_from_head();
            assert!(
                (m[0][3] - fit.camera.translation[0]).abs() == 0.0
                    && (m[1][3] - fit.camera.translation[1]).abs() == 0.0
            );
        }
    }
}

#[test]
fn rotation_matches_pose_and_weights_are_convex() {
    let db = template_db();
    for o in all_options() {
        let fitter = Fitter::new(Arc::clone(&db), &o);
        for f in faces(4, 0.005, 6) {
            let fit = fitter.fit_points(&f.landmarks).unwrap();
            let p = fit.pose;
            let r = head_rotation(
                p.yaw_deg.to_radians(),
                p.pitch_deg.to_radians(),
                p.roll_deg.to_radians(),
            );
            for i in 0..3 {
                for j in 0..3 {
                    assert!((r[(i, j)] - fit.camera.rotation[(i, j)]).abs() < 1e-12);
                }
            }
            for w in [&fit.identity_weights, &fit.expression_weights] {
                assert!(w.iter().all(|&x| x >= 0.0));
                assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            }
            assert_eq!(fit.identity_weights.len(), fit.identity_names.len());
            assert_eq!(fit.expression_weights.len(), fit.expression_names.len());
            assert!(fit.camera.scale > 0.0);
            assert_eq!(fit.version, model::FIT_FORMAT_VERSION);
        }
    }
}

#[test]
fn path_list_is_a_chain_of_falling_energies() {
    let db = template_db();
    for o in all_options() {
        let fitter = Fitter::new(Arc::clone(&db), &o);
        for f in faces(3, 0.01, 7) {
            let fit = fitter.fit_points(&f.landmarks).unwrap();
            assert_eq!(
                details(&fit).energy_history.len(),
                details(&fit).path.len() + 1
            );
            for (k, s) in details(&fit).path.iter().enumerate() {
                assert_eq!(s.energy_before, details(&fit).energy_history[k]);
                assert_eq!(s.energy_after, details(&fit).energy_history[k + 1]);
                assert!(s.energy_after < s.energy_before);
                match s.direction {
                    Direction::Rotation => assert_eq!(s.k, 0.0),
                    Direction::Expression => {
                        assert!(s.candidate < 20 && s.k > 0.0 && s.k <= o.step)
                    }
                    Direction::Identity => assert!(s.candidate < 6 && s.k > 0.0 && s.k <= o.step),
                }
            }
            assert!(
                details(&fit)
                    .path
                    .iter()
                    .any(|s| s.direction == Direction::Expression)
            );
            // The Kendall variant's energy is the Kendall error of the placed landmarks.
            if o.dlm == DlmVariant::Kendall {
                let last = *details(&fit).energy_history.last().unwrap();
                assert!(
                    (last - fit.kendall_error).abs() < 1e-9,
                    "{last} vs {}",
                    fit.kendall_error
                );
            }
            let first = model::metrics::kendall_error(&f.landmarks, &fit.fitted_landmarks).unwrap();
            assert!((first - fit.kendall_error).abs() < 1e-15);
            assert!(fit.nme > 0.0 && fit.nme < 0.1);
        }
    }
}

#[test]
fn template_faces_are_recovered_exactly() {
    // A noise-free template face (identity 2, expression 7) at a pose off the grid.
    let db = template_db();
    let r = head_rotation(0.31, -0.17, 0.22);
    let x = db.landmarks(2, 7);
    let pts: [[f64; 2]; 68] = x.map(|p| {
        let q = [0, 1].map(|row| {
            let s = if row == 0 { 1.0 } else { -1.0 };
            s * (r[(row, 0)] * p[0] + r[(row, 1)] * p[1] + r[(row, 2)] * p[2])
        });
        [2500.0 * q[0] + 400.0, 2500.0 * q[1] + 300.0]
    });
    for dlm in DlmVariant::ALL {
        let fit = Fitter::new(Arc::clone(&db), &options(SearchKind::Factored, dlm))
            .fit_points(&pts)
            .unwrap();
        assert!(fit.kendall_error < 1e-6, "{dlm}: {}", fit.kendall_error);
        assert!(model::rotation_angle_between(&fit.camera.rotation, &r).to_degrees() < 1e-3);
        assert!((fit.camera.scale - 2500.0).abs() < 1e-3);
        assert!(
            fit.identity_weights[2] > 0.999 && fit.expression_weights[7] > 0.999,
            "{dlm}"
        );
    }
}

#[test]
fn the_tensor_finds_a_template_on_the_grid() {
    let db = template_db();
    let r = head_rotation(
        15f64.to_radians(),
        (-30f64).to_radians(),
        15f64.to_radians(),
    );
    let x = db.landmarks(4, 3);
    let pts: [[f64; 2]; 68] = x.map(|p| {
        [0, 1].map(|row| {
            (1.0 - 2.0 * row as f64)
                * (r[(row, 0)] * p[0] + r[(row, 1)] * p[1] + r[(row, 2)] * p[2])
                * 1000.0
        })
    });
    for dlm in DlmVariant::ALL {
        let init = Fitter::new(Arc::clone(&db), &options(SearchKind::Paper, dlm))
            .initial_search(&pts)
            .unwrap();
        assert_eq!((init.identity, init.expression), (4, 3), "{dlm}");
        assert!(init.energy < 1e-3, "{dlm}: {}", init.energy);
        // Roll drops out of the energy, so only the view must match.
        assert!(
            (init.rotation[(2, 0)] - r[(2, 0)]).abs() < 1e-9
                && (init.rotation[(2, 2)] - r[(2, 2)]).abs() < 1e-9
        );
    }
}

#[test]
fn fits_are_deterministic() {
    let db = template_db();
    for o in all_options().into_iter().chain([PsksOptions::default()]) {
        let (a, b) = (
            Fitter::new(Arc::clone(&db), &o),
            Fitter::new(Arc::clone(&db), &o),
        );
        for f in faces(3, 0.02, 8) {
            let mut x = a.fit_points(&f.landmarks).unwrap();
            let mut y = b.fit_points(&f.landmarks).unwrap();
            x.timings_ms = model::Timings::default();
            y.timings_ms = model::Timings::default();
            assert_eq!(
                serde_json::to_string(&x).unwrap(),
                serde_json::to_string(&y).unwrap()
            );
        }
    }
}

fn close(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value as V;
    match (a, b) {
        (V::Number(x), V::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            (x - y).abs() <= 1e-15 * x.abs().max(y.abs()).max(1e-300)
        }
        (V::Array(x), V::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(x, y)| close(x, y))
        }
        (V::Object(x), V::Object(y)) => {
            x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| close(v, w)))
        }
        _ => a == b,
    }
}

#[test]
fn fit_round_trips_through_json() {
    let db = template_db();
    let fit = Fitter::new(Arc::clone(&db), &PsksOptions::default())
        .fit_points(&faces(1, 0.01, 9)[0].landmarks)
        .unwrap();
    let json = serde_json::to_string_pretty(&fit).unwrap();
    let back: Fit = serde_json::from_str(&json).unwrap();
    assert!(close(
        &serde_json::to_value(&fit).unwrap(),
        &serde_json::to_value(&back).unwrap()
    ));
    assert_eq!(details(&back).path.len(), details(&fit).path.len());
    assert!(json.contains("\"direction\": \"expression\""));
}

#[test]
fn convenience_fit_equals_the_fitter() {
    let db = template_db();
    let f = &faces(1, 0.01, 10)[0];
    let lm = dlm::Landmarks::try_from_points(&f.landmarks).unwrap();
    let mut a = psks::fit(&db, &lm, &PsksOptions::default()).unwrap();
    let mut b = Fitter::new(Arc::clone(&db), &PsksOptions::default())
        .fit(&lm)
        .unwrap();
    a.timings_ms = model::Timings::default();
    b.timings_ms = model::Timings::default();
    assert_eq!(a, b);
}

#[test]
fn bad_inputs_are_errors() {
    let db = template_db();
    for step in [0.0, -0.1, 1.5, f64::NAN] {
        let o = PsksOptions {
            step,
            ..PsksOptions::default()
        };
        assert!(matches!(
            Fitter::try_new(Arc::clone(&db), &o),
            Err(FitError::InvalidOptions(_))
        ));
    }
    let o = PsksOptions {
        search: SearchKind::Paper,
        rotation_grid: psks::RotationGrid {
            yaw_deg: vec![],
            ..Default::default()
        },
        ..PsksOptions::default()
    };
    assert!(matches!(
        Fitter::try_new(Arc::clone(&db), &o),
        Err(FitError::InvalidOptions(_))
    ));
    let fitter = Fitter::new(Arc::clone(&db), &PsksOptions::default());
    assert!(matches!(
        fitter.fit_points(&[[3.0, 4.0]; 68]),
        Err(FitError::DegenerateLandmarks(_))
    ));
    let mut nose = faces(1, 0.0, 12)[0].landmarks;
    nose[27] = nose[30];
    let paper = Fitter::new(
        Arc::clone(&db),
        &options(SearchKind::Factored, DlmVariant::Paper),
    );
    assert!(matches!(
        paper.fit_points(&nose),
        Err(FitError::DegenerateLandmarks(_))
    ));
}

#[test]
fn search_kind_names_round_trip() {
    for k in SearchKind::ALL {
        assert_eq!(k.to_string().parse::<SearchKind>(), Ok(k));
        let json = serde_json::to_string(&k).unwrap();
        assert_eq!(json, format!("\"{k}\""));
        assert_eq!(serde_json::from_str::<SearchKind>(&json).unwrap(), k);
    }
    assert!(
        "exhaustive"
            .parse::<SearchKind>()
            .unwrap_err()
            .to_string()
            .contains("exhaustive")
    );
    assert_eq!(SearchKind::default(), SearchKind::Factored);
    assert_eq!(PsksOptions::default().dlm, DlmVariant::Kendall);
}

#[test]
fn options_round_trip_through_json() {
    let o = PsksOptions {
        search: SearchKind::Paper,
        dlm: DlmVariant::Paper,
        step: 0.05,
        ..PsksOptions::default()
    };
    let json = serde_json::to_string(&o).unwrap();
    assert!(json.contains("\"search\":\"paper\""), "{json}");
    assert_eq!(serde_json::from_str::<PsksOptions>(&json).unwrap(), o);
    // Missing fields take their defaults.
    let partial: PsksOptions = serde_json::from_str(r#"{"step": 0.2}"#).unwrap();
    assert_eq!(
        partial,
        PsksOptions {
            step: 0.2,
            ..PsksOptions::default()
        }
    );
}

#[test]
fn a_fitter_is_shared_across_threads() {
    fn shared<T: Sync + Send>() {}
    shared::<Fitter>();
    let db = template_db();
    let fitter = Fitter::new(Arc::clone(&db), &PsksOptions::default());
    let fs = faces(4, 0.01, 13);
    let serial: Vec<_> = fs
        .iter()
        .map(|f| fitter.fit_points(&f.landmarks).unwrap().identity_weights)
        .collect();
    let parallel: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = fs
            .iter()
            .map(|f| s.spawn(|| fitter.fit_points(&f.landmarks).unwrap().identity_weights))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(serial, parallel);
}
