//! The final refinement (psks::Refine) on the ground-truth benchmark, off vs on
//! for several relative ridges (factored search, Kendall DLM):
//! `RIDGES="0.01 0.1" cargo run --release -p psks --example eval_refine -- [faces] [noise] [identities] [rounds] [seed]`
//! (RIDGES: the relative ridges to try, default 0.001 … 10).
use psks::eval::{SyntheticEvalOptions, run_synthetic};
use psks::{Refine, SearchKind};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize| args.get(i).and_then(|s| s.parse::<f64>().ok());
    let mut o = SyntheticEvalOptions {
        searches: vec![SearchKind::Factored],
        variants: vec![dlm::DlmVariant::Kendall],
        ..SyntheticEvalOptions::default()
    };
    if let Some(f) = arg(1) {
        o.faces = f as usize;
    }
    if let Some(n) = arg(2) {
        o.noise_iod = n;
    }
    if let Some(i) = arg(3) {
        o.identities = i as usize;
    }
    let rounds = arg(4).map_or(2, |r| r as usize);
    if let Some(s) = arg(5) {
        o.seed = s as u64;
    }
    println!(
        "{:<12} {:>9} {:>9} {:>8} {:>7} {:>8} {:>7} {:>8}",
        "refine", "pose med", "pose p90", "expr@1", "NME", "Kendall", "vert3D", "ms/fit"
    );
    let mut configs = vec![None];
    configs.extend(
        std::env::var("RIDGES")
            .unwrap_or("0.001 0.01 0.03 0.1 0.3 1 3 10".into())
            .split_whitespace()
            .filter_map(|r| r.parse().ok())
            .map(Some),
    );
    for ridge in configs {
        o.fit.refine = Refine {
            enabled: ridge.is_some(),
            ridge: ridge.unwrap_or(0.1),
            rounds,
        };
        let r = run_synthetic(&o);
        let row = &r.rows[0];
        let name = ridge.map_or("off".to_owned(), |r| format!("ridge {r}"));
        println!(
            "{:<12} {:>8.2}° {:>8.2}° {:>7.1}% {:>7.4} {:>8.4} {:>7.4} {:>8.3}",
            name,
            row.pose_error_median_deg,
            row.pose_error_p90_deg,
            100.0 * row.expression_top1,
            row.nme_median,
            row.kendall_error_median,
            row.vertex_error_median,
            row.fit_ms_median
        );
    }
}
