//! The whole PSKS fit at the paper's scale: a synthetic 150 × 20 template
//! (~11.5k vertices per mesh, generated once), faces of unseen identities at
//! random poses with 0.5 % IOD landmark noise; the `Fitter` is built once,
//! outside the timed loops.
//!
//! * `path_search`: Algorithms 1 and 3 from a precomputed initial DLM.
//! * `fit`: initial (factored) search + path search + the fit result.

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
}

criterion_group!(benches, bench);
criterion_main!(benches);
