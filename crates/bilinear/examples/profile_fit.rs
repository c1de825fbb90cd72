//! Repeated fits for profiling: `cargo run --release -p kfm-bilinear --example profile_fit -- [synthetic|CACHE] [reps]`.
use bilinear::{BasisOptions, BilinearModel, FitOptions, InitialState};
use std::sync::Arc;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map_or("synthetic", String::as_str);
    let reps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(200);
    let db = if which == "synthetic" {
        template::synthetic::generate(
            &template::synthetic::SyntheticSpec::new(150, 20, 7).with_vertices(2000),
        )
    } else {
        template::cache::open_cache(std::path::Path::new(which))?
    };
    let o = psks::eval::SyntheticEvalOptions {
        faces: 16,
        noise_iod: 0.015,
        ..Default::default()
    };
    let faces = psks::eval::ground_truth_faces(&db, 0..db.identity_count(), &o);
    let db = Arc::new(db);
    let psks = psks::Fitter::new(Arc::clone(&db), &psks::PsksOptions::default());
    let rank = std::env::var("RANK")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(BasisOptions::default().identity_rank);
    let model = BilinearModel::from_template(
        &db,
        &BasisOptions {
            mesh: false,
            identity_rank: rank,
            ..BasisOptions::default()
        },
    );
    let iterations = std::env::var("ITERS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(6);
    let options = FitOptions {
        jaw_outline: which != "synthetic",
        iterations,
        ..FitOptions::default()
    };
    let starts: Vec<InitialState> = faces
        .iter()
        .map(|f| {
            let i = psks.initial_search(&f.landmarks).expect("initial");
            InitialState::template_face(&model, i.identity, i.expression, i.rotation)
        })
        .collect();
    // MODE=bilinear | psks | initial: time one stage only (for `perf stat`).
    let mode = std::env::var("MODE").unwrap_or_else(|_| "bilinear".into());
    let t = Instant::now();
    for k in 0..reps {
        let f = &faces[k % 16].landmarks;
        match mode.as_str() {
            "psks" => drop(std::hint::black_box(psks.fit_points(f)?)),
            "initial" => drop(std::hint::black_box(psks.initial_search(f)?)),
            _ => drop(std::hint::black_box(model.fit(
                f,
                &starts[k % 16],
                &options,
            )?)),
        }
    }
    println!(
        "{mode}: {:.3} ms per call",
        t.elapsed().as_secs_f64() * 1e3 / reps as f64
    );
    Ok(())
}
