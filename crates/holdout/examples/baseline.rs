//! Scores fitting methods (every `fit::Method` by default) on the hold-out
//! benchmark: N test faces (both jaw variants) and a separate set of frontal
//! calibration faces for each method's frame offset (`holdout::run`).
//!
//! `cargo run --release -p kfm-holdout --example baseline -- [faces] [calibration faces] [--methods a,b] [--noise IOD] [--json OUT.json]`
//!
//! `--noise` replaces the landmark noise (share of the outer inter-ocular
//! distance, default 0.015): `--noise 0` separates what noise costs from what
//! one view of 68 points cannot tell.
//! (needs the default template and the anny wheel: `KFM_CACHE_DIR`, `KFM_ANNY_WHEEL`).
use holdout::{Generator, HoldoutConfig, Table};
use std::sync::Arc;
use template::{LoadOptions, NoProgress, TemplateSpec};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let json = args
        .iter()
        .position(|a| a == "--json")
        .and_then(|i| args.get(i + 1))
        .cloned();
    let noise: Option<f64> = args
        .iter()
        .position(|a| a == "--noise")
        .and_then(|i| args.get(i + 1))
        .map(|v| v.parse())
        .transpose()?;
    let numbers: Vec<usize> = args
        .iter()
        .enumerate()
        .filter(|&(i, _)| i == 0 || args[i - 1] != "--noise")
        .filter_map(|(_, a)| a.parse().ok())
        .collect();
    let methods: Vec<String> = args
        .iter()
        .position(|a| a == "--methods")
        .and_then(|i| args.get(i + 1))
        .map(|m| m.split(',').map(str::to_owned).collect())
        .unwrap_or_default();
    let n = numbers.first().copied().unwrap_or(300);
    let n_cal = numbers.get(1).copied().unwrap_or(40);

    let opts = LoadOptions::from_env();
    let db = template::load(&TemplateSpec::Default, &opts, &NoProgress)?;
    let anny = template::anny::AnnyOptions {
        cache_dir: opts.cache_dir.clone(),
        wheel: std::env::var_os("KFM_ANNY_WHEEL").map(Into::into),
    };
    let mut config = HoldoutConfig::default();
    if let Some(noise) = noise {
        config.noise_iod = noise;
    }
    let g = Generator::load(&anny, config.clone(), &NoProgress)?;
    let t = std::time::Instant::now();
    let faces = g.faces(n)?;
    let calibration = g.calibration_faces(n_cal)?;
    eprintln!(
        "{n} test + {n_cal} calibration faces (seed {}) in {:.2} s",
        config.seed,
        t.elapsed().as_secs_f64()
    );
    let moved: usize = faces
        .iter()
        .map(|f| f.jaw.moved.iter().filter(|&&m| m).count())
        .sum();
    eprintln!(
        "outline jaw: {:.1} moved points per face on average",
        moved as f64 / n as f64
    );

    let db = Arc::new(db);
    let mut table = Table::new();
    let methods: Vec<String> = if methods.is_empty() {
        fit::Method::ALL
            .iter()
            .map(|(n, _)| (*n).to_owned())
            .collect()
    } else {
        methods
    };
    for name in &methods {
        let method: fit::Method = name.parse()?;
        let fitter = fit::Fitter::new(Arc::clone(&db), &method.into())?;
        let t = std::time::Instant::now();
        holdout::run::evaluate(name, &fitter, &faces, &calibration, &mut table)?;
        eprintln!("{name}: {:.1} s", t.elapsed().as_secs_f64());
    }
    println!("{table}");
    if let Some(path) = json {
        std::fs::write(&path, table.to_json()?)?;
        eprintln!("wrote {path}");
    }
    Ok(())
}
