//! The final refinement (psks::Refine) on a prepared template cache (e.g. the
//! default template's `.kfmt`): the last `held_out` identities are removed from
//! the template and posed, projected and perturbed as in `psks::eval`; fits
//! with the refinement off and on at several relative ridges:
//! `RIDGES="0.01 0.03" cargo run --release -p psks --example eval_refine_template -- CACHE.kfmt [held_out] [faces] [noise] [rounds]`.
use model::rotation_angle_between;
use psks::eval::{SyntheticEvalOptions, ground_truth_faces, identity_subset};
use psks::{Fitter, PsksOptions, Refine};
use std::sync::Arc;

fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    let pos = q * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let path = args
        .get(1)
        .ok_or("usage: eval_refine_template CACHE.kfmt [held_out] [faces] [noise] [rounds]")?;
    let arg = |i: usize| args.get(i).and_then(|s| s.parse::<f64>().ok());
    let full = template::cache::open_cache(std::path::Path::new(path))?;
    let ni = full.identity_count();
    let held_out = arg(2).map_or(10, |h| h as usize).min(ni - 1);
    let o = SyntheticEvalOptions {
        faces: arg(3).map_or(200, |f| f as usize),
        noise_iod: arg(4).unwrap_or(0.005),
        expressions: full.expression_count(),
        ..SyntheticEvalOptions::default()
    };
    let rounds = arg(5).map_or(2, |r| r as usize);
    let db = Arc::new(identity_subset(&full, 0..ni - held_out)?);
    let faces = ground_truth_faces(&full, ni - held_out..ni, &o);
    println!(
        "{}: template {}×{}, {} faces of {held_out} held-out identities, noise {:.2}% IOD, rounds {rounds}",
        full.name(),
        ni - held_out,
        full.expression_count(),
        faces.len(),
        100.0 * o.noise_iod
    );
    println!(
        "{:<12} {:>9} {:>9} {:>8} {:>7} {:>10}",
        "refine", "pose med", "pose p90", "expr@1", "NME", "ms/refine"
    );
    let mut configs = vec![None];
    configs.extend(
        std::env::var("RIDGES")
            .unwrap_or_else(|_| "0.003 0.01 0.03 0.1 0.3 1".into())
            .split_whitespace()
            .filter_map(|r| r.parse().ok())
            .map(Some),
    );
    for ridge in configs {
        let fo = PsksOptions {
            refine: Refine {
                enabled: ridge.is_some(),
                ridge: ridge.unwrap_or(0.1),
                rounds,
            },
            ..PsksOptions::default()
        };
        let fitter = Fitter::try_new(Arc::clone(&db), &fo)?;
        let (mut pose, mut nme, mut ms, mut hits) = (vec![], vec![], vec![], 0usize);
        for f in &faces {
            let fit = fitter.fit_points(&f.landmarks)?;
            pose.push(rotation_angle_between(&fit.camera.rotation, &f.rotation).to_degrees());
            nme.push(fit.nme);
            ms.push(fit.timings_ms.stages["refine"]);
            let top = (0..fit.expression_weights.len()).fold(0, |b, e| {
                if fit.expression_weights[e] > fit.expression_weights[b] {
                    e
                } else {
                    b
                }
            });
            hits += usize::from(top == f.expression);
        }
        let name = ridge.map_or("off".to_owned(), |r| format!("ridge {r}"));
        println!(
            "{:<12} {:>8.2}° {:>8.2}° {:>7.1}% {:>7.4} {:>10.3}",
            name,
            quantile(pose.clone(), 0.5),
            quantile(pose, 0.9),
            100.0 * hits as f64 / faces.len() as f64,
            quantile(nme, 0.5),
            quantile(ms, 0.5)
        );
    }
    Ok(())
}
