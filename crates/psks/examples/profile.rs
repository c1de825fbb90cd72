//! Minimum-of-many timings of the stages at 150 × 20 (robust to a loaded machine):
//! `cargo run --release -p psks --example profile`.
#![allow(clippy::unwrap_used)]
use psks::eval::{SyntheticEvalOptions, ground_truth_faces};
use psks::{Fitter, PsksOptions, SearchKind};
use std::sync::Arc;
use std::time::Instant;
use template::synthetic::{SyntheticSpec, generate};

fn main() {
    let halvings: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    let db = Arc::new(generate(&SyntheticSpec::new(150, 20, 7).with_vertices(400)));
    let unseen = generate(&SyntheticSpec::new(5, 20, 8).with_vertices(400));
    let o = SyntheticEvalOptions {
        faces: 16,
        noise_iod: 0.005,
        ..SyntheticEvalOptions::default()
    };
    let faces = ground_truth_faces(&unseen, 1..5, &o);
    let only_factored = std::env::args().nth(2).is_some_and(|s| s == "factored");
    for search in [SearchKind::Factored, SearchKind::Paper] {
        if only_factored && search == SearchKind::Paper {
            continue;
        }
        let t = Instant::now();
        let fitter = Fitter::new(
            Arc::clone(&db),
            &PsksOptions {
                search,
                step_halvings: halvings,
                ..PsksOptions::default()
            },
        );
        println!(
            "{search}: prepare {:.1} ms",
            t.elapsed().as_secs_f64() * 1e3
        );
        let (mut init, mut path, mut steps) = (vec![], vec![], vec![]);
        for _ in 0..5 {
            for f in &faces {
                let t = Instant::now();
                let i = fitter.initial_search(&f.landmarks).unwrap();
                let t1 = Instant::now();
                let fit = fitter.path_search(&f.landmarks, &i).unwrap();
                init.push((t1 - t).as_secs_f64() * 1e3);
                path.push(t1.elapsed().as_secs_f64() * 1e3);
                steps.push(psks::PsksDetails::of(&fit).unwrap().path.len());
            }
        }
        let q = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            (v[0], v[v.len() / 2])
        };
        println!(
            "  initial min/median {:?} ms, path {:?} ms, steps {:?}",
            q(init),
            q(path),
            &steps[..16]
        );
    }
}
