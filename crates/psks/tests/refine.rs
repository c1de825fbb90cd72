//! The optional final refinement (psks::Refine): affine weights with a ridge prior.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use model::{Fit, FitError, head_rotation};
use psks::eval::{SyntheticEvalOptions, ground_truth_faces, identity_subset};
use psks::{Fitter, PsksDetails, PsksOptions, Refine};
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

fn refine(ridge: f64, rounds: usize) -> PsksOptions {
    PsksOptions {
        refine: Refine {
            enabled: true,
            ridge,
            rounds,
        },
        ..PsksOptions::default()
    }
}

/// The path search alone.
fn path_only() -> PsksOptions {
    let mut o = PsksOptions::default();
    o.refine.enabled = false;
    o
}

fn held_out_faces(n: usize, noise: f64, seed: u64) -> Vec<[[f64; 2]; 68]> {
    let o = SyntheticEvalOptions {
        faces: n,
        noise_iod: noise,
        seed,
        ..SyntheticEvalOptions::default()
    };
    ground_truth_faces(full_db(), 6..8, &o)
        .into_iter()
        .map(|f| f.landmarks)
        .collect()
}

/// Head-frame landmarks posed by `r` and projected at 2500 px per unit.
fn project_points(x: &[[f64; 3]; 68], r: &nalgebra::Rotation3<f64>) -> [[f64; 2]; 68] {
    x.map(|p| {
        let q = [0, 1].map(|row| {
            let s = if row == 0 { 1.0 } else { -1.0 };
            s * (r[(row, 0)] * p[0] + r[(row, 1)] * p[1] + r[(row, 2)] * p[2])
        });
        [2500.0 * q[0] + 400.0, 2500.0 * q[1] + 300.0]
    })
}

/// Blend the full meshes with α ⊗ β (f32 positions, as regeneration does) and
/// project the landmark vertices.
fn regenerated_landmarks(db: &TemplateDb, fit: &Fit) -> Vec<[f64; 2]> {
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
    db.landmark_vertices()
        .iter()
        .map(|&v| fit.project(mesh[v as usize]))
        .collect()
}

/// An identity outside the template's convex hull: `2·X_a − X_b` (expression e).
fn extrapolated(a: usize, b: usize, e: usize) -> [[f64; 3]; 68] {
    let db = template_db();
    let (xa, xb) = (db.landmarks(a, e), db.landmarks(b, e));
    std::array::from_fn(|j| [0, 1, 2].map(|c| 2.0 * xa[j][c] - xb[j][c]))
}

#[test]
fn refinement_never_raises_the_nme() {
    let db = template_db();
    let off = Fitter::new(Arc::clone(&db), &path_only());
    for (ridge, rounds) in [(1e-3, 2), (0.1, 1), (10.0, 3)] {
        let on = Fitter::new(Arc::clone(&db), &refine(ridge, rounds));
        for (k, pts) in held_out_faces(6, 0.005, 21).iter().enumerate() {
            let a = off.fit_points(pts).unwrap();
            let b = on.fit_points(pts).unwrap();
            assert!(
                b.nme <= a.nme,
                "face {k}, ridge {ridge}: {} > {}",
                b.nme,
                a.nme
            );
            assert!(!details(&a).refined);
            // Kept only when lower; otherwise the path search's fit unchanged.
            if details(&b).refined {
                assert!(b.nme < a.nme);
                assert_eq!(details(&b).path, details(&a).path);
                assert_eq!(
                    details(&b).energy_history[..details(&a).energy_history.len()],
                    details(&a).energy_history[..]
                );
            } else {
                assert_eq!(
                    (&b.identity_weights, &b.expression_weights, b.nme),
                    (&a.identity_weights, &a.expression_weights, a.nme)
                );
            }
        }
    }
}

#[test]
fn held_out_faces_fit_closer() {
    // Held-out identities lie partly outside the convex hull of 6 template
    // identities: the affine weights must fit them markedly closer.
    let db = template_db();
    let (off, on) = (
        Fitter::new(Arc::clone(&db), &path_only()),
        Fitter::new(Arc::clone(&db), &refine(1e-3, 2)),
    );
    let (mut sum_off, mut sum_on) = (0.0, 0.0);
    for pts in held_out_faces(8, 0.0, 22) {
        sum_off += off.fit_points(&pts).unwrap().nme;
        sum_on += on.fit_points(&pts).unwrap().nme;
    }
    assert!(sum_on < 0.8 * sum_off, "{sum_on} vs {sum_off}");
}

#[test]
fn a_template_face_keeps_its_exact_fit() {
    let db = template_db();
    let r = head_rotation(0.31, -0.17, 0.22);
    let pts = project_points(db.landmarks(2, 7), &r);
    let a = Fitter::new(Arc::clone(&db), &path_only())
        .fit_points(&pts)
        .unwrap();
    let b = Fitter::new(Arc::clone(&db), &refine(0.1, 2))
        .fit_points(&pts)
        .unwrap();
    assert!(a.nme < 1e-6, "{}", a.nme);
    assert!(b.nme <= a.nme);
    assert!(model::rotation_angle_between(&b.camera.rotation, &r).to_degrees() < 1e-3);
    assert!((b.camera.scale - 2500.0).abs() < 1e-3);
    assert!(
        (b.identity_weights[2] - 1.0).abs() < 1e-3 && (b.expression_weights[7] - 1.0).abs() < 1e-3
    );
}

#[test]
fn an_extrapolated_identity_is_fitted_much_closer() {
    let db = template_db();
    let off = Fitter::new(Arc::clone(&db), &path_only());
    let on = Fitter::new(Arc::clone(&db), &refine(1e-3, 4));
    let frontal = head_rotation(0.0, 0.0, 0.0);
    for (a, b, e) in [(0, 1, 3), (2, 5, 0), (4, 3, 11)] {
        let pts = project_points(&extrapolated(a, b, e), &frontal);
        let x = off.fit_points(&pts).unwrap();
        let y = on.fit_points(&pts).unwrap();
        assert!(details(&y).refined);
        assert!(
            y.nme < 0.25 * x.nme,
            "2·X{a} − X{b}, expression {e}: NME {} refined vs {}",
            y.nme,
            x.nme
        );
        // The weights leave the convex hull (the 2D landmarks of 6 identities
        // need not determine the 3D combination uniquely, so not 2·δ_a − δ_b).
        assert!(
            y.identity_weights.iter().any(|&w| w < 0.0),
            "{:?}",
            y.identity_weights
        );
        assert!(model::rotation_angle_between(&y.camera.rotation, &frontal).to_degrees() < 3.0);
    }
}

#[test]
fn refined_fits_keep_the_contract() {
    let db = template_db();
    let fitter = Fitter::new(Arc::clone(&db), &refine(1e-3, 2));
    let mut refined = 0;
    for pts in held_out_faces(6, 0.01, 23) {
        let fit = fitter.fit_points(&pts).unwrap();
        for w in [&fit.identity_weights, &fit.expression_weights] {
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        }
        let regen = regenerated_landmarks(&db, &fit);
        for j in 0..68 {
            for c in 0..2 {
                assert!(
                    (regen[j][c] - fit.fitted_landmarks[j][c]).abs() < 1e-6,
                    "{j} {c}: {} vs {}",
                    regen[j][c],
                    fit.fitted_landmarks[j][c]
                );
            }
        }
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
        let iod = (pts[36][0] - pts[45][0]).hypot(pts[36][1] - pts[45][1]);
        let nme = model::metrics::normalised_mean_error(&fit.fitted_landmarks, &pts, iod);
        assert!((nme - fit.nme).abs() < 1e-15);
        let ke = model::metrics::kendall_error(&pts, &fit.fitted_landmarks).unwrap();
        assert!((ke - fit.kendall_error).abs() < 1e-15);
        if details(&fit).refined {
            refined += 1;
            assert_eq!(
                details(&fit).energy_history.len(),
                details(&fit).path.len() + 2
            );
            // The Kendall variant's energy is the Kendall error of the placed landmarks.
            let last = *details(&fit).energy_history.last().unwrap();
            assert!((last - fit.kendall_error).abs() < 1e-9);
            assert!(fit.timings_ms.stages["refine"] > 0.0);
        }
        // A JSON round trip keeps the flag.
        let back: Fit = serde_json::from_str(&serde_json::to_string(&fit).unwrap()).unwrap();
        assert_eq!(details(&back).refined, details(&fit).refined);
    }
    assert!(refined >= 4, "only {refined} of 6 fits refined");
}

#[test]
fn refined_fits_are_deterministic() {
    let db = template_db();
    let (a, b) = (
        Fitter::new(Arc::clone(&db), &PsksOptions::default()),
        Fitter::new(Arc::clone(&db), &PsksOptions::default()),
    );
    for pts in held_out_faces(3, 0.02, 24) {
        let mut x = a.fit_points(&pts).unwrap();
        let mut y = b.fit_points(&pts).unwrap();
        x.timings_ms = model::Timings::default();
        y.timings_ms = model::Timings::default();
        assert_eq!(
            serde_json::to_string(&x).unwrap(),
            serde_json::to_string(&y).unwrap()
        );
    }
}

#[test]
fn refine_options_are_checked_and_default_off() {
    let db = template_db();
    for (ridge, rounds) in [
        (0.0, 2),
        (-1.0, 2),
        (f64::NAN, 2),
        (f64::INFINITY, 2),
        (0.1, 0),
    ] {
        let err = Fitter::try_new(Arc::clone(&db), &refine(ridge, rounds)).unwrap_err();
        assert!(
            matches!(&err, FitError::InvalidOptions(m) if m.starts_with("refine.")),
            "{err}"
        );
    }
    // Disabled, the other fields are not checked.
    let mut o = refine(0.0, 0);
    o.refine.enabled = false;
    assert!(Fitter::try_new(Arc::clone(&db), &o).is_ok());
    assert!(
        !PsksOptions::default().refine.enabled,
        "opt-in: it costs more than the fit"
    );
    // Options and timings written before the refinement existed still load
    // (with today's default, the refinement off).
    let mut json = serde_json::to_value(PsksOptions::default()).unwrap();
    json.as_object_mut().unwrap().remove("refine");
    let back: PsksOptions = serde_json::from_value(json).unwrap();
    assert_eq!(back, PsksOptions::default());
    let t: model::Timings =
        serde_json::from_str(r#"{"initial_search": 1.0, "path_search": 2.0, "total": 3.0}"#)
            .unwrap();
    assert_eq!((t.total, t.stages["path_search"]), (3.0, 2.0));
    assert_eq!(t.stages.get("refine"), None);
}

#[test]
fn refine_checks_the_weight_counts() {
    let db = template_db();
    let fitter = Fitter::new(Arc::clone(&db), &refine(0.1, 1));
    let pts = held_out_faces(1, 0.01, 25)[0];
    let mut fit = fitter.fit_points(&pts).unwrap();
    fit.identity_weights.pop();
    assert!(matches!(
        fitter.refine(&pts, fit),
        Err(FitError::WeightCount { .. })
    ));
}
