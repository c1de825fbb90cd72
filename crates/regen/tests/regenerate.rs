//! Regeneration: the landmark vertices reproduce the fitted landmarks, the
//! posed mesh is R_head · Σ α β V, normals, morph targets, fit validation.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::needless_range_loop)] // tests may unwrap; index loops mirror the math
mod common;

use proptest::prelude::*;
use regen::{RegenError, RegenOptions, image_from_model, project, regenerate, regenerate_with};

/// Weights with some exact zeros, normalised to sum 1.
fn weights(n: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(prop_oneof![Just(0.0), 0.0..1.0f64], n).prop_map(|mut w| {
        if w.iter().sum::<f64>() == 0.0 {
            w[0] = 1.0;
        }
        let s: f64 = w.iter().sum();
        w.iter_mut().for_each(|x| *x /= s);
        w
    })
}

fn pose() -> impl Strategy<Value = [f64; 3]> {
    [-60.0..60.0f64, -45.0..45.0f64, -40.0..40.0f64]
}

/// The Fit convention, written out independently: pixel = s · P · F · R · X + t.
fn fit_pixel(fit: &model::Fit, x: [f64; 3]) -> [f64; 2] {
    let f = [1.0, -1.0, -1.0];
    let rx: [f64; 3] = std::array::from_fn(|i| {
        (0..3)
            .map(|k| fit.camera.rotation[(i, k)] * x[k])
            .sum::<f64>()
            * f[i]
    });
    [
        fit.camera.scale * rx[0] + fit.camera.translation[0],
        fit.camera.scale * rx[1] + fit.camera.translation[1],
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn landmark_vertices_project_to_the_fitted_landmarks(
        alpha in weights(common::IDENTITIES),
        beta in weights(common::EXPRESSIONS),
        pose in pose(),
        scale in 200.0..5000.0f64,
        tx in -500.0..2000.0f64,
        ty in -500.0..2000.0f64,
        morph in any::<bool>(),
    ) {
        let db = common::template();
        let fit = common::fit(&db, alpha.clone(), beta.clone(), pose, scale, [tx, ty]);
        let mesh = regenerate_with(&db, &fit, &RegenOptions { morph_targets: morph }).unwrap();
        let m = image_from_model(&fit);
        prop_assert_eq!(mesh.image_from_model(), Some(&m));
        prop_assert_eq!(mesh.landmark_vertices(), db.landmark_vertices());
        for l in 0..68 {
            // Σ α_i β_e landmarks(i, e), straight from the database.
            let mut x = [0.0; 3];
            for (i, a) in alpha.iter().enumerate() {
                for (e, b) in beta.iter().enumerate() {
                    for c in 0..3 {
                        x[c] += a * b * db.landmarks(i, e)[l][c];
                    }
                }
            }
            let want = fit_pixel(&fit, x);
            let got = project(&m, mesh.landmarks()[l]);
            prop_assert!((got[0] - want[0]).abs() < 1e-6 && (got[1] - want[1]).abs() < 1e-6,
                "landmark {}: {:?} vs {:?}", l, got, want);
            // The f32 mesh vertex agrees to f32 rounding (~1e-7 relative of a 0.1 m head).
            let p = mesh.positions()[mesh.landmark_vertices()[l] as usize].map(f64::from);
            let got32 = project(&m, p);
            let tol = 2e-6 * scale;
            prop_assert!((got32[0] - want[0]).abs() < tol && (got32[1] - want[1]).abs() < tol,
                "landmark vertex {}: {:?} vs {:?}", l, got32, want);
        }
    }

    #[test]
    fn mesh_is_the_posed_bilinear_blend(
        alpha in weights(common::IDENTITIES),
        beta in weights(common::EXPRESSIONS),
        pose in pose(),
    ) {
        let db = common::template();
        let fit = common::fit(&db, alpha.clone(), beta.clone(), pose, 1000.0, [0.0, 0.0]);
        let mesh = regenerate(&db, &fit).unwrap();
        prop_assert_eq!(mesh.positions().len(), db.vertex_count());
        prop_assert_eq!(mesh.triangles(), db.triangles());
        for v in (0..db.vertex_count()).step_by(7) {
            let mut x = [0.0f64; 3];
            for (i, a) in alpha.iter().enumerate() {
                for (e, b) in beta.iter().enumerate() {
                    for c in 0..3 {
                        x[c] += a * b * f64::from(db.vertices(i, e)[v][c]);
                    }
                }
            }
            let r = fit.camera.rotation_rows();
            for c in 0..3 {
                let want: f64 = (0..3).map(|k| r[c][k] * x[k]).sum();
                prop_assert!((f64::from(mesh.positions()[v][c]) - want).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn morph_targets_reproduce_base_and_each_expression(
        alpha in weights(common::IDENTITIES),
        beta in weights(common::EXPRESSIONS),
        pose in pose(),
    ) {
        let db = common::template();
        let fit = common::fit(&db, alpha.clone(), beta.clone(), pose, 1000.0, [0.0, 0.0]);
        let mesh = regenerate(&db, &fit).unwrap();
        let targets = mesh.morph_targets().unwrap();
        prop_assert_eq!(targets.names(), db.expression_names());
        prop_assert_eq!(targets.len(), db.expression_count());
        for (w, b) in targets.weights().iter().zip(&beta) {
            prop_assert_eq!(*w, *b as f32);
        }
        let r = fit.camera.rotation_rows();
        let rest = targets.rest_positions(mesh.positions());
        let dense = targets.dense_deltas();
        // Expression 0 is the reference: its target is zero.
        prop_assert!(targets.deltas()[0].is_zero());
        for v in (0..db.vertex_count()).step_by(5) {
            // With the default weights β the rest shows the mesh ...
            let base = mesh.positions()[v];
            for c in 0..3 {
                let moved: f32 = rest[v][c] + dense.iter().zip(targets.weights()).map(|(d, w)| w * d[v][c]).sum::<f32>();
                prop_assert!((moved - base[c]).abs() < 1e-6);
            }
            // ... and weight 1 on expression e gives R · Σ_i α_i V_{i,e} (Σβ = 1).
            for e in 0..db.expression_count() {
                let mut x = [0.0f64; 3];
                for (i, a) in alpha.iter().enumerate() {
                    for c in 0..3 {
                        x[c] += a * f64::from(db.vertices(i, e)[v][c]);
                    }
                }
                for c in 0..3 {
                    let want: f64 = (0..3).map(|k| r[c][k] * x[k]).sum();
                    let got = f64::from(rest[v][c] + dense[e][v][c]);
                    prop_assert!((got - want).abs() < 1e-6);
                }
            }
        }
    }
}

#[test]
fn normals_are_unit_and_point_outwards() {
    let db = common::template();
    let fit = common::typical_fit(&db);
    let mesh = regenerate(&db, &fit).unwrap();
    let n_v = mesh.positions().len() as f64;
    let centre: [f64; 3] = std::array::from_fn(|c| {
        mesh.positions()
            .iter()
            .map(|p| f64::from(p[c]))
            .sum::<f64>()
            / n_v
    });
    for (p, n) in mesh.positions().iter().zip(mesh.normals()) {
        let len = n.iter().map(|c| c * c).sum::<f32>().sqrt();
        assert!((len - 1.0).abs() < 1e-5, "normal {n:?}");
        let out: f64 = (0..3)
            .map(|c| f64::from(n[c]) * (f64::from(p[c]) - centre[c]))
            .sum();
        assert!(out > 0.0, "normal {n:?} at {p:?} points inwards");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// With a perspective part, the mesh projects its landmarks (and
    /// vertices) as the fit's camera does: the preview, the photo texture and
    /// the bake see the face where the fit put it. (The orthographic part
    /// alone misses by ~10 % of the face's size at arm's length.)
    #[test]
    fn a_perspective_fit_projects_its_landmarks_through_its_perspective(
        alpha in weights(common::IDENTITIES),
        beta in weights(common::EXPRESSIONS),
        pose in pose(),
        depth in 0.3..3.0f64,
        focal_px in 300.0..3000.0f64,
        tx in 0.0..1000.0f64,
        ty in 0.0..1000.0f64,
    ) {
        let db = common::template();
        let mut fit = common::fit(&db, alpha.clone(), beta.clone(), pose, focal_px / depth, [tx, ty]);
        fit.camera.perspective = Some(model::Perspective {
            focal_px,
            principal_point: [500.0, 400.0],
            depth,
        });
        let mesh = regenerate(&db, &fit).unwrap();
        let head = model::FaceModel::try_landmarks(&db, &alpha, &beta).unwrap();
        let pixels = mesh.projected_landmarks().unwrap();
        let vertices = mesh.projected_vertices().unwrap();
        let mut moved = 0.0f64;
        for l in 0..68 {
            let want = fit.project(head[l]);
            let got = pixels[l];
            prop_assert!((got[0] - want[0]).abs() < 1e-6 && (got[1] - want[1]).abs() < 1e-6,
                "landmark {}: {:?} vs {:?}", l, got, want);
            let v = vertices[mesh.landmark_vertices()[l] as usize];
            let tol = 2e-6 * focal_px / depth;
            prop_assert!((v[0] - want[0]).abs() < tol && (v[1] - want[1]).abs() < tol,
                "landmark vertex {}: {:?} vs {:?}", l, v, want);
            let ortho = project(&image_from_model(&fit), mesh.landmarks()[l]);
            moved = moved.max((ortho[0] - want[0]).hypot(ortho[1] - want[1]));
        }
        // The perspective is not the orthographic part: a face ~0.1 m deep
        // moves by more than a pixel somewhere.
        prop_assert!(moved > 1e-3 * focal_px / depth, "{}", moved);
    }
}

#[test]
fn image_from_model_is_a_scaled_orthographic_projection() {
    let db = common::template();
    let fit = common::typical_fit(&db);
    let m = image_from_model(&fit);
    let dot: f64 = (0..3).map(|k| m[0][k] * m[1][k]).sum();
    let n0: f64 = (0..3).map(|k| m[0][k] * m[0][k]).sum::<f64>().sqrt();
    let n1: f64 = (0..3).map(|k| m[1][k] * m[1][k]).sum::<f64>().sqrt();
    assert!(dot.abs() < 1e-12);
    assert!((n0 - fit.camera.scale).abs() < 1e-9 && (n1 - fit.camera.scale).abs() < 1e-9);
    // The origin of the posed frame lands on the translation; +y up is image up.
    assert_eq!(project(&m, [0.0; 3]), fit.camera.translation);
    assert!(project(&m, [0.0, 0.1, 0.0])[1] < fit.camera.translation[1]);
}

#[test]
fn without_morph_targets_the_mesh_is_the_same() {
    let db = common::template();
    let fit = common::typical_fit(&db);
    let a = regenerate(&db, &fit).unwrap();
    let b = regenerate_with(
        &db,
        &fit,
        &RegenOptions {
            morph_targets: false,
        },
    )
    .unwrap();
    assert!(b.morph_targets().is_none());
    for (p, q) in a.positions().iter().zip(b.positions()) {
        for c in 0..3 {
            assert!((p[c] - q[c]).abs() < 1e-6);
        }
    }
}

#[test]
fn bad_fits_are_rejected_with_the_reason() {
    let db = common::template();
    let good = common::typical_fit(&db);

    let mut f = good.clone();
    f.identity_weights.push(0.0);
    assert!(matches!(
        regenerate(&db, &f),
        Err(RegenError::WeightCount {
            alpha: 4,
            identities: 3,
            ..
        })
    ));

    let mut f = good.clone();
    f.expression_names[2] = "grin".into();
    let e = regenerate(&db, &f).unwrap_err();
    assert!(
        matches!(
            e,
            RegenError::NameMismatch {
                kind: "expression",
                index: 2,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("grin") && e.to_string().contains("smile"));

    let mut f = good.clone();
    f.expression_weights[1] = f64::NAN;
    assert!(matches!(regenerate(&db, &f), Err(RegenError::InvalidFit(m)) if m.contains("β[1]")));

    for scale in [0.0, -3.0, f64::INFINITY] {
        let mut f = good.clone();
        f.camera.scale = scale;
        assert!(
            matches!(regenerate(&db, &f), Err(RegenError::InvalidFit(m)) if m.contains("scale"))
        );
    }

    let mut f = good.clone();
    f.camera.translation[0] = f64::NAN;
    assert!(matches!(
        regenerate(&db, &f),
        Err(RegenError::InvalidFit(_))
    ));

    // A reflection and a scaled rotation are not rotations.
    let mut f = good.clone();
    f.camera.rotation = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
        -1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0,
    ));
    assert!(
        matches!(regenerate(&db, &f), Err(RegenError::InvalidFit(m)) if m.contains("rotation"))
    );
    let mut f = good.clone();
    f.camera.rotation.matrix_mut_unchecked()[(0, 0)] *= 1.01;
    assert!(
        matches!(regenerate(&db, &f), Err(RegenError::InvalidFit(m)) if m.contains("rotation"))
    );

    // A pose edited without its matrix (or the reverse) is refused, not ignored.
    let mut f = good.clone();
    f.pose.yaw_deg += 10.0;
    assert!(
        matches!(regenerate(&db, &f), Err(RegenError::InvalidFit(m)) if m.contains("disagree"))
    );
    let mut f = good.clone();
    f.pose.roll_deg = f64::NAN;
    assert!(matches!(regenerate(&db, &f), Err(RegenError::InvalidFit(m)) if m.contains("pose")));

    // A non-finite entry is not a rotation (whatever the other entries).
    for bad in [f64::NAN, f64::INFINITY] {
        let mut f = good.clone();
        f.camera.rotation.matrix_mut_unchecked()[(2, 1)] = bad;
        assert!(
            matches!(regenerate(&db, &f), Err(RegenError::InvalidFit(m)) if m.contains("rotation"))
        );
    }

    // Finite weights whose products overflow (an edited report) are refused
    // before they reach the f32 mesh; a moderate extrapolation is kept.
    for big in [1e300, 1e7] {
        let mut f = good.clone();
        f.identity_weights[0] = big;
        f.expression_weights[0] = big;
        assert!(
            matches!(regenerate(&db, &f), Err(RegenError::InvalidFit(m)) if m.contains("gain")),
            "{big}"
        );
    }
    let mut f = good.clone();
    f.identity_weights[0] += 2.0;
    f.expression_weights[1] -= 1.5;
    assert!(regenerate(&db, &f).is_ok());

    // Empty name lists are "not recorded", not a mismatch.
    let mut f = good;
    f.identity_names.clear();
    f.expression_names.clear();
    assert!(regenerate(&db, &f).is_ok());
}

#[test]
fn template_mesh_is_unposed_and_has_no_camera() {
    let db = common::template();
    let mesh = regen::FaceMesh::from_template(&db, 1, 2);
    assert_eq!(mesh.positions(), db.vertices(1, 2));
    assert!(mesh.image_from_model().is_none());
    assert!(mesh.projected_landmarks().is_none());
    assert_eq!(mesh.landmarks(), db.landmarks(1, 2));
    assert_eq!(regen::FaceMesh::try_from_template(&db, 1, 2).unwrap(), mesh);
    let err = regen::FaceMesh::try_from_template(&db, db.identity_count(), 0).unwrap_err();
    assert!(matches!(err, RegenError::MeshOutOfRange { .. }), "{err}");
    assert!(regen::FaceMesh::try_from_template(&db, 0, db.expression_count()).is_err());
}
