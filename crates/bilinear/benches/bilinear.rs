//! The whole default fit (PSKS's factored initial search + the bilinear fit)
//! and the dense-weight regeneration, on the synthetic 150 × 20 template
//! (~11.5k vertices) and on the default template (when it can be built here:
//! a wheel in `KFM_ANNY_WHEEL` or the cache). Models and fitters are built
//! outside the timed loops.
//!
//! * `fit/<template>`: initial search + [`bilinear::BilinearModel::fit`] with
//!   the default options (jaw outline on for the default template, off for the
//!   synthetic one whose jaw points are fixed vertices).
//! * `psks_reference/<template>`: today's default (PSKS) whole fit on the
//!   same faces, and `initial_search/<template>` its first stage alone, for
//!   reading the numbers on a busy machine.
//! * `regen/<template>/dense`: base mesh + 20 morph targets of a fit's dense
//!   identity weights (through the identity modes).
//! * `regen/<template>/sparse`: the same for PSKS's sparse weights (direct).
//! * `regen/<template>/naive_dense`: dense weights outside the model's span
//!   (every identity blended directly): the cost the basis avoids.
//!
//! `cargo bench -p kfm-bilinear --bench bilinear -- --warm-up-time 1 --measurement-time 3`

use bilinear::{BasisOptions, BilinearModel, FitOptions, InitialState};
use criterion::{Criterion, black_box, criterion_group, criterion_main};
use psks::eval::{SyntheticEvalOptions, ground_truth_faces};
use std::sync::Arc;
use template::TemplateDb;
use template::synthetic::{SyntheticSpec, generate};

fn run(c: &mut Criterion, name: &str, db: &Arc<TemplateDb>, faces_db: &TemplateDb, jaw: bool) {
    let o = SyntheticEvalOptions {
        faces: 16,
        noise_iod: 0.015,
        max_yaw_deg: 60.0,
        max_pitch_deg: 30.0,
        max_roll_deg: 30.0,
        expressions: db.expression_count(),
        ..SyntheticEvalOptions::default()
    };
    let faces = ground_truth_faces(faces_db, 0..faces_db.identity_count(), &o);
    let psks = psks::Fitter::new(Arc::clone(db), &psks::PsksOptions::default());
    let model = BilinearModel::from_template(db, &BasisOptions::default());
    let options = FitOptions {
        jaw_outline: jaw,
        ..FitOptions::default()
    };
    let mut g = c.benchmark_group("bilinear");
    let mut k = 0;
    g.bench_function(format!("fit/{name}"), |b| {
        b.iter(|| {
            k = (k + 1) % faces.len();
            let points = black_box(&faces[k].landmarks);
            let i = psks.initial_search(points).expect("initial search");
            let start = InitialState::template_face(&model, i.identity, i.expression, i.rotation);
            black_box(model.fit(points, &start, &options).expect("fit"))
        });
    });
    g.bench_function(format!("psks_reference/{name}"), |b| {
        b.iter(|| {
            k = (k + 1) % faces.len();
            black_box(
                psks.fit_points(black_box(&faces[k].landmarks))
                    .expect("psks fit"),
            )
        });
    });
    g.bench_function(format!("initial_search/{name}"), |b| {
        b.iter(|| {
            k = (k + 1) % faces.len();
            black_box(
                psks.initial_search(black_box(&faces[k].landmarks))
                    .expect("initial search"),
            )
        });
    });
    let fit = {
        let points = &faces[0].landmarks;
        let i = psks.initial_search(points).expect("initial search");
        let start = InitialState::template_face(&model, i.identity, i.expression, i.rotation);
        model.fit(points, &start, &options).expect("fit")
    };
    let sparse = psks.fit_points(&faces[0].landmarks).expect("psks fit");
    let naive: Vec<f64> = (0..db.identity_count())
        .map(|i| 1.0 / db.identity_count() as f64 + 1e-3 * ((i * 7919) % 13) as f64)
        .collect();
    for (kind, alpha, beta) in [
        ("dense", &fit.identity_weights, &fit.expression_weights),
        (
            "sparse",
            &sparse.identity_weights,
            &sparse.expression_weights,
        ),
        ("naive_dense", &naive, &fit.expression_weights),
    ] {
        g.bench_function(format!("regen/{name}/{kind}"), |b| {
            b.iter(|| black_box(model.blend_mesh(db, alpha, beta).expect("blend")));
        });
    }
    g.finish();
}

fn benches(c: &mut Criterion) {
    let unseen = generate(&SyntheticSpec::new(5, 20, 8).with_vertices(400));
    run(
        c,
        "synthetic_150x20",
        &Arc::new(generate(&SyntheticSpec::new(150, 20, 7))),
        &unseen,
        false,
    );
    match template::load(
        &template::TemplateSpec::Default,
        &template::LoadOptions::from_env(),
        &template::NoProgress,
    ) {
        Ok(db) => {
            let faces = psks::eval::identity_subset(&db, 140..150).expect("subset");
            run(c, "default", &Arc::new(db), &faces, true);
        }
        Err(e) => eprintln!("skipping the default template: {e}"),
    }
}

criterion_group!(bilinear_benches, benches);
criterion_main!(bilinear_benches);
