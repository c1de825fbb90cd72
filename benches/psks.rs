//! The initial search of PSKS at the paper's scale: a synthetic 150 × 20
//! template (~11.5k vertices per mesh, generated once; only its landmarks are
//! searched), faces of unseen identities (another seed) at random poses.
//!
//! * `explicit_125`: the paper's DLM tensor, 125 rotations × 3000 templates, exhaustive.
//! * `factored`: closed-form view scores, coarse grid + Newton refinement.

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use kfm::psks::eval::{SyntheticEvalOptions, ground_truth_faces};
use kfm::psks::{Fitter, PsksOptions, SearchKind};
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
    let mut g = c.benchmark_group("psks_initial_search_150x20");
    for search in [SearchKind::Paper, SearchKind::Factored] {
        let fitter = Fitter::new(
            Arc::clone(&db),
            &PsksOptions {
                search,
                ..PsksOptions::default()
            },
        );
        let name = if search == SearchKind::Paper {
            "explicit_125"
        } else {
            "factored"
        };
        let mut k = 0;
        g.bench_function(name, |b| {
            b.iter(|| {
                k = (k + 1) % faces.len();
                black_box(
                    fitter
                        .initial_search(black_box(&faces[k].landmarks))
                        .expect("valid landmarks"),
                )
            });
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
