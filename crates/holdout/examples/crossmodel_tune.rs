//! Scores psks-prior option sets on both sources a default is chosen on: a
//! cross-model set (`holdout::crossmodel`, e.g. the shared Surrey Face Model
//! set) and the anny hold-out (`kfm eval holdout`'s faces), one line each.
//!
//! ```text
//! cargo run --release -p kfm-holdout --example crossmodel_tune -- DIR SEEDS OPTIONS...
//! ```
//!
//! `SEEDS` is a comma-separated list of hold-out seeds (e.g. `7,11`);
//! each `OPTIONS` is a JSON object of `fit::method::psks_prior::PsksPriorOptions`
//! fields (`{}` is the default), e.g. `'{"fit":{"expression_prior":10}}'`.
#![allow(clippy::unwrap_used, clippy::cast_precision_loss)]

use holdout::crossmodel::{CrossSet, evaluate};
use std::sync::Arc;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [dir, seeds, configs @ ..] = args.as_slice() else {
        return Err("usage: crossmodel_tune DIR SEEDS OPTIONS...".into());
    };
    let set = CrossSet::load(std::path::Path::new(dir))?;
    let db = Arc::new(template::load(
        &template::TemplateSpec::Default,
        &template::LoadOptions::from_env(),
        &template::NoProgress,
    )?);
    let seeds: Vec<u64> = seeds.split(',').map(str::parse).collect::<Result<_, _>>()?;
    let mut generated = Vec::new();
    for &seed in &seeds {
        let config = holdout::HoldoutConfig {
            seed,
            ..holdout::HoldoutConfig::default()
        };
        let anny = template::anny::AnnyOptions {
            cache_dir: template::LoadOptions::from_env().cache_dir,
            wheel: None,
        };
        let g = holdout::Generator::load(&anny, config, &template::NoProgress)?;
        generated.push((g.faces(300)?, g.calibration_faces(40)?));
    }
    println!(
        "options | cross pose f≤30 f>30 s≤30 s>30 | gap | turn | spread | 3D | NME | holdout pose f≤ f> o≤ o> | 3D | jumps > 0.3° (max) | time"
    );
    for c in configs {
        let options: fit::method::psks_prior::PsksPriorOptions = serde_json::from_str(c)?;
        let fitter = fit::Fitter::new(
            Arc::clone(&db),
            &fit::FitOptions::from(fit::Method::PsksPrior(options)),
        )?;
        let t = std::time::Instant::now();
        let r = evaluate(&set, &fitter, &|| {})?;
        let secs = t.elapsed().as_secs_f64();
        let cells = |f: fn(&holdout::crossmodel::Cell) -> f64| {
            r.cells
                .iter()
                .map(|c| format!("{:.2}", f(c)))
                .collect::<Vec<_>>()
                .join(" ")
        };
        // Stability: the pose change when every point moves by (0.5, 0.5) px.
        let change = |l: &dlm::Landmarks| {
            let shifted: Vec<[f64; 2]> = l
                .to_arrays()
                .iter()
                .map(|p| [p[0] + 0.5, p[1] + 0.5])
                .collect();
            let moved = dlm::Landmarks::try_from_points(&shifted)
                .unwrap()
                .try_with_image_size(l.image_size())
                .unwrap();
            let a = fitter.fit(l).unwrap().camera.rotation;
            let b = fitter.fit(&moved).unwrap().camera.rotation;
            model::rotation_angle_between(&a, &b).to_degrees()
        };
        let hold_changes: Vec<f64> = generated[0]
            .0
            .iter()
            .map(|f| change(f.landmarks(holdout::Jaw::Outline)))
            .collect();
        let hold_jumps = hold_changes.iter().filter(|c| **c > 0.3).count();
        let changes: Vec<f64> = set.fixed.iter().map(|f| change(&f.landmarks)).collect();
        let jumps = changes.iter().filter(|c| **c > 0.3).count();
        let max_jump = changes.iter().copied().fold(0.0, f64::max);
        let mut hold = [0.0; 4];
        let mut hold3 = 0.0;
        for (faces, cal) in &generated {
            let mut table = holdout::Table::new();
            let scores = holdout::run::evaluate("x", &fitter, faces, cal, &mut table)?;
            for (k, (jaw, wide)) in [
                (holdout::Jaw::Fixed, false),
                (holdout::Jaw::Fixed, true),
                (holdout::Jaw::Outline, false),
                (holdout::Jaw::Outline, true),
            ]
            .into_iter()
            .enumerate()
            {
                let sel: Vec<&holdout::Score> = scores
                    .iter()
                    .filter(|s| s.jaw == jaw && (s.yaw_deg.abs() > 30.0) == wide)
                    .collect();
                let med = |v: Vec<f64>| holdout::Summary::of(&v).unwrap().median;
                hold[k] += med(sel.iter().map(|s| s.pose_deg).collect()) / seeds.len() as f64;
                hold3 +=
                    med(sel.iter().map(|s| s.landmark_3d).collect()) / (4 * seeds.len()) as f64;
            }
        }
        println!(
            "{c} | {} | {} | {} | {:.2} | {:.2} % | {:.2} % | {} | {:.2} % | {jumps} ({max_jump:.2}°), hold-out {hold_jumps} | {secs:.2} s",
            cells(|c| c.pose_deg),
            cells(|c| c.gap_deg),
            cells(|c| c.model_rotation_deg),
            r.calibration_spread_deg,
            100.0 * r.mean_error_3d,
            100.0 * r.mean_nme,
            hold.iter()
                .map(|x| format!("{x:.2}"))
                .collect::<Vec<_>>()
                .join(" "),
            100.0 * hold3
        );
    }
    Ok(())
}
