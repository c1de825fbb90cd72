//! The whole PSKS fit at the paper's scale: a synthetic 150 × 20 template
//! (~11.5k vertices per mesh, generated once), faces of unseen identities at
//! random poses with 0.5 % IOD landmark noise; the `Fitter` is built once,
//! outside the timed loops.
//!
//! * `path_search`: Algorithms 1 and 3 from a precomputed initial DLM.
//! * `fit`: initial (factored) search + path search + the fit result.
//!
//! The default method (`psks-prior`: PSKS's initial search + the bilinear
//! prior fit, through `kfm::Fitter`, the whole `model::Fit`):
//!
//! * `default_fit/synthetic_150x20`: on the same faces (jaw outline on, the
//!   default options);
//! * `default_fit/default`: on the default template (when it can be built
//!   here: `KFM_ANNY_WHEEL` or the cache), faces of its last identities at
//!   yaw ±60°, pitch and roll ±30°, 1.5 % IOD noise.
//!
//! The paper's competitors (crate `kfm-baselines`, default options), on the
//! same default-template faces: `baseline_fit/3dmm` (linear morphable model,
//! eos-style fit) and `baseline_fit/bilinear` (FaceWarehouse Tucker model,
//! ALS); target ≤ 5 ms each. `cargo bench --bench fit -- baseline_fit`.

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use kfm::psks::eval::{SyntheticEvalOptions, ground_truth_faces};
use kfm::psks::{Fitter, PsksOptions};
use kfm::template::synthetic::{SyntheticSpec, generate};
use std::sync::Arc;

fn bench(c: &mut Criterion) {
    let db = Arc::new(generate(&SyntheticSpec::new(150, 20, 7)));
    let unseen = generate(&SyntheticSpec::new(5, 20, 8).with_vertices(400));
    let o = SyntheticEvalOptions {
        faces: 16,
        noise_iod: 0.005,
        ..SyntheticEvalOptions::default()
    };
    let faces = ground_truth_faces(&unseen, 1..5, &o);
    let fitter = Fitter::new(Arc::clone(&db), &PsksOptions::default());
    let initial: Vec<_> = faces
        .iter()
        .map(|f| {
            fitter
                .initial_search(&f.landmarks)
                .expect("valid landmarks")
        })
        .collect();
    let mut g = c.benchmark_group("psks_fit_150x20");
    let mut k = 0;
    g.bench_function("path_search", |b| {
        b.iter(|| {
            k = (k + 1) % faces.len();
            black_box(
                fitter
                    .path_search(black_box(&faces[k].landmarks), &initial[k])
                    .expect("fit"),
            )
        });
    });
    g.bench_function("fit", |b| {
        b.iter(|| {
            k = (k + 1) % faces.len();
            black_box(
                fitter
                    .fit_points(black_box(&faces[k].landmarks))
                    .expect("fit"),
            )
        });
    });
    g.finish();

    let mut g = c.benchmark_group("default_fit");
    default_fit(
        &mut g,
        "synthetic_150x20",
        &db,
        &faces,
        &kfm::FitOptions::default(),
    );
    match kfm::template::load(
        &kfm::template::TemplateSpec::Default,
        &kfm::template::LoadOptions::from_env(),
        &kfm::template::NoProgress,
    ) {
        Ok(default) => {
            let o = SyntheticEvalOptions {
                faces: 16,
                noise_iod: 0.015,
                max_yaw_deg: 60.0,
                max_pitch_deg: 30.0,
                max_roll_deg: 30.0,
                ..SyntheticEvalOptions::default()
            };
            let faces = ground_truth_faces(&default, 140..150, &o);
            let default = Arc::new(default);
            default_fit(
                &mut g,
                "default",
                &default,
                &faces,
                &kfm::FitOptions::default(),
            );
            g.finish();
            let mut g = c.benchmark_group("baseline_fit");
            for name in ["3dmm", "bilinear"] {
                let method: kfm::Method = name.parse().expect("a listed method");
                default_fit(&mut g, name, &default, &faces, &method.into());
            }
            g.finish();
        }
        Err(e) => {
            eprintln!("skipping default_fit/default and baseline_fit: {e}");
            g.finish();
        }
    }
}

fn default_fit(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    db: &Arc<kfm::template::TemplateDb>,
    faces: &[kfm::psks::eval::GroundTruthFace],
    options: &kfm::FitOptions,
) {
    let fitter = kfm::Fitter::new(Arc::clone(db), options).expect("a fitter");
    let landmarks: Vec<kfm::dlm::Landmarks> = faces
        .iter()
        .map(|f| kfm::dlm::Landmarks::try_from_points(&f.landmarks).expect("landmarks"))
        .collect();
    let mut k = 0;
    g.bench_function(name, |b| {
        b.iter(|| {
            k = (k + 1) % landmarks.len();
            black_box(fitter.fit(black_box(&landmarks[k])).expect("fit"))
        });
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
