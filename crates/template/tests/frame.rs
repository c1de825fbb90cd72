//! The canonical head frame (`template::frame`): what `template::load`
//! builds has identities that neither turn nor shift against one another,
//! and keeps every expression's offsets.
#![allow(clippy::unwrap_used)]

use nalgebra::Vector3;
use template::frame::{ALIGNMENT_LANDMARKS, kabsch};
use template::synthetic::{SyntheticSpec, generate};
use template::{LoadOptions, NoProgress, TemplateDb, TemplateSpec, load};

/// A rotation's angle, degrees (exact near 0, where `angle()` can be NaN).
fn angle_deg(r: &nalgebra::Rotation3<f64>) -> f64 {
    model::rotation_angle_between(r, &nalgebra::Rotation3::identity()).to_degrees()
}

fn inner(db: &TemplateDb, i: usize) -> Vec<Vector3<f64>> {
    let p: Vec<Vector3<f64>> = db.landmarks(i, 0)[ALIGNMENT_LANDMARKS]
        .iter()
        .map(|q| Vector3::from(*q))
        .collect();
    let c = p.iter().sum::<Vector3<f64>>() / p.len() as f64;
    p.into_iter().map(|q| q - c).collect()
}

fn mean_inner(db: &TemplateDb) -> Vec<Vector3<f64>> {
    let n = db.identity_count();
    let all: Vec<Vec<Vector3<f64>>> = (0..n).map(|i| inner(db, i)).collect();
    (0..all[0].len())
        .map(|j| all.iter().map(|s| s[j]).sum::<Vector3<f64>>() / n as f64)
        .collect()
}

/// The largest angle (degrees) between an identity's inner landmarks and
/// the mean's.
fn largest_turn(db: &TemplateDb) -> f64 {
    let mean = mean_inner(db);
    (0..db.identity_count())
        .map(|i| angle_deg(&kabsch(&inner(db, i), &mean)))
        .fold(0.0, f64::max)
}

#[test]
fn a_loaded_template_has_identities_that_do_not_turn_and_keeps_its_expressions() {
    let spec = SyntheticSpec::new(20, 6, 5).with_vertices(600);
    let raw = generate(&spec);
    let dir = tempfile::tempdir().unwrap();
    let db = load(
        &TemplateSpec::Synthetic(spec),
        &LoadOptions::from_env().with_cache_dir(dir.path()),
        &NoProgress,
    )
    .unwrap();
    let (before, after) = (largest_turn(&raw), largest_turn(&db));
    assert!(before > 0.05, "the raw identities turn by up to {before}°");
    assert!(after < 1e-4, "aligned identities still turn by {after}°");
    // Each identity's centroid of inner landmarks is the mean one.
    let centroid = |db: &TemplateDb, i: usize| {
        db.landmarks(i, 0)[ALIGNMENT_LANDMARKS]
            .iter()
            .map(|q| Vector3::from(*q))
            .sum::<Vector3<f64>>()
            / 51.0
    };
    for i in 1..db.identity_count() {
        assert!((centroid(&db, i) - centroid(&db, 0)).norm() < 1e-6);
    }
    // The frame keeps the average orientation: the aligned mean is not
    // turned against the raw one.
    let turn = angle_deg(&kabsch(&mean_inner(&db), &mean_inner(&raw)));
    assert!(turn < 1e-3, "the mean turned by {turn}°");
    // Expression offsets from each identity's neutral are kept (f32).
    for i in [0, 7, 19] {
        for e in 1..db.expression_count() {
            for (v, (a, b)) in db.vertices(i, e).iter().zip(raw.vertices(i, e)).enumerate() {
                let (a0, b0) = (db.vertices(i, 0)[v], raw.vertices(i, 0)[v]);
                for c in 0..3 {
                    let d = (a[c] - a0[c]) - (b[c] - b0[c]);
                    assert!(
                        d.abs() < 1e-6,
                        "identity {i} expression {e} vertex {v}: {d}"
                    );
                }
            }
        }
    }
}

#[test]
fn aligning_twice_changes_nothing() {
    let (once, _) = generate(&SyntheticSpec::new(10, 4, 1).with_vertices(400))
        .into_canonical_frame()
        .unwrap();
    let (twice, motions) = once.clone().into_canonical_frame().unwrap();
    for m in motions {
        let a = angle_deg(&m.rotation);
        assert!(a < 1e-4, "{a}°");
        assert!((m.from - m.to).norm() < 1e-6);
    }
    for (a, b) in once.positions().iter().zip(twice.positions()) {
        for c in 0..3 {
            assert!((a[c] - b[c]).abs() < 1e-6);
        }
    }
}
