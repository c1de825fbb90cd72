//! The classification benchmark: labelled hold-out faces (new identities from
//! `holdout::Generator`, expressions made of the 52 ARKit face units as the
//! labels suggest, poses |yaw| ≤ 45°, pitch and roll ±30°, half perspective,
//! detector-like jaw outline, 1.5 % IOD noise), fitted with the default
//! method and classified with the built-in reference group; a confusion
//! matrix per pose band (|yaw| ≤ 30°, > 30°) beside the paper's Table 1.
//!
//! `cargo run --release -p kfm-classify --example classify_benchmark -- [faces per label] [--seed S] [--metric pooled|kendall] [--json OUT] [--png OUT.png]`
//!
//! The PNG's labels need a TrueType font: `KFM_PLOT_FONT` or DejaVu Sans at
//! its Debian path.
//!
//! The benchmark seed is 2019 (the hold-out default); the built-in group's
//! intensities were chosen on seed 7 and never on 2019.
//!
//! Label recipes (weights uniform in the ranges, left/right drawn ±0.1 apart):
//! - neutral: no unit;
//! - happy: mouthSmile 0.4–1, with cheekSquint, eyeSquint, mouthDimple,
//!   a little jawOpen each with probability ½;
//! - negative: one of frown (mouthFrown 0.5–1, browDown 0–0.6), lowered brows
//!   (browDown 0.5–1, eyeSquint, mouthPress), sneer (noseSneer 0.5–1,
//!   mouthUpperUp, browDown), sad (mouthFrown 0.4–0.9, browInnerUp 0.4–0.9,
//!   mouthShrugLower);
//! - exaggerated: jawOpen 0.5–1, browInnerUp 0.5–1, browOuterUp 0.4–1,
//!   eyeWide 0.3–1, mouthStretch with probability ⅓.
#![allow(
    clippy::unwrap_used,
    clippy::cast_precision_loss,
    clippy::type_complexity,
    clippy::needless_range_loop
)]

use classify::{BuiltinOptions, Metric, References};
use holdout::{Generator, HoldoutConfig, Jaw};
use rayon::prelude::*;
use std::sync::Arc;
use template::anny::expression::FACE_UNITS;
use template::rng::SplitMix64;
use template::{LoadOptions, NoProgress, TemplateSpec};

const LABELS: [&str; 4] = ["neutral", "happy", "negative", "exaggerated"];
/// Table 1 of the paper (RAF-DB); no neutral class there.
const PAPER: [Option<f64>; 4] = [None, Some(0.91), Some(0.85), Some(0.93)];

fn unit(name: &str) -> usize {
    FACE_UNITS.iter().position(|u| *u == name).unwrap()
}

fn both(out: &mut Vec<(usize, f64)>, rng: &mut SplitMix64, name: &str, lo: f64, hi: f64) {
    let w = rng.range(lo, hi);
    for side in ["Left", "Right"] {
        let d = rng.range(-0.1, 0.1);
        out.push((unit(&format!("{name}{side}")), (w + d).clamp(0.0, 1.0)));
    }
}

fn maybe(rng: &mut SplitMix64, p: f64) -> bool {
    rng.uniform() < p
}

/// The face units of a face of `label`.
fn recipe(label: usize, rng: &mut SplitMix64) -> Vec<(usize, f64)> {
    let mut u = Vec::new();
    match label {
        0 => {}
        1 => {
            both(&mut u, rng, "mouthSmile", 0.4, 1.0);
            if maybe(rng, 0.5) {
                both(&mut u, rng, "cheekSquint", 0.2, 0.6);
            }
            if maybe(rng, 0.5) {
                both(&mut u, rng, "eyeSquint", 0.1, 0.4);
            }
            if maybe(rng, 0.5) {
                both(&mut u, rng, "mouthDimple", 0.2, 0.5);
            }
            if maybe(rng, 0.5) {
                u.push((unit("jawOpen"), rng.range(0.05, 0.25)));
            }
        }
        2 => match (rng.uniform() * 4.0) as usize {
            0 => {
                both(&mut u, rng, "mouthFrown", 0.5, 1.0);
                both(&mut u, rng, "browDown", 0.0, 0.6);
            }
            1 => {
                both(&mut u, rng, "browDown", 0.5, 1.0);
                both(&mut u, rng, "eyeSquint", 0.1, 0.5);
                both(&mut u, rng, "mouthPress", 0.0, 0.5);
            }
            2 => {
                both(&mut u, rng, "noseSneer", 0.5, 1.0);
                both(&mut u, rng, "mouthUpperUp", 0.1, 0.5);
                both(&mut u, rng, "browDown", 0.2, 0.6);
            }
            _ => {
                both(&mut u, rng, "mouthFrown", 0.4, 0.9);
                u.push((unit("browInnerUp"), rng.range(0.4, 0.9)));
                u.push((unit("mouthShrugLower"), rng.range(0.0, 0.4)));
            }
        },
        _ => {
            u.push((unit("jawOpen"), rng.range(0.5, 1.0)));
            u.push((unit("browInnerUp"), rng.range(0.5, 1.0)));
            both(&mut u, rng, "browOuterUp", 0.4, 1.0);
            both(&mut u, rng, "eyeWide", 0.3, 1.0);
            if maybe(rng, 1.0 / 3.0) {
                both(&mut u, rng, "mouthStretch", 0.1, 0.4);
            }
        }
    }
    u.sort_by_key(|x| x.0);
    u
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let flag = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let seed: u64 = flag("--seed").map_or(Ok(2019), |s| s.parse())?;
    let json = flag("--json");
    let intensities: Option<Vec<f64>> = flag("--intensities")
        .map(|s| s.split(',').map(str::parse).collect::<Result<_, _>>())
        .transpose()?;
    let per_label: usize = args.first().and_then(|a| a.parse().ok()).unwrap_or(100);

    let opts = LoadOptions::from_env();
    let db = Arc::new(template::load(&TemplateSpec::Default, &opts, &NoProgress)?);
    let anny = template::anny::AnnyOptions {
        cache_dir: opts.cache_dir.clone(),
        wheel: std::env::var_os("KFM_ANNY_WHEEL").map(Into::into),
    };
    let config = HoldoutConfig {
        seed,
        yaw_max_deg: 45.0,
        ..HoldoutConfig::default()
    };
    let g = Generator::load(&anny, config, &NoProgress)?;
    let mut builtin = BuiltinOptions::default();
    if let Some(t) = intensities {
        builtin.intensities = t;
    }
    let metric = match flag("--metric").as_deref() {
        None | Some("pooled") => Metric::Pooled,
        Some("kendall") => Metric::Kendall,
        Some(m) => return Err(format!("--metric {m}: give pooled or kendall").into()),
    };
    let refs = References::builtin(&*db, &builtin)?.with_metric(metric);
    let fitter = fit::Fitter::new(Arc::clone(&db), &fit::FitOptions::default())?;
    let n = per_label * LABELS.len();
    let t0 = std::time::Instant::now();
    // (true label, predicted label, |yaw|)
    let rows: Vec<(usize, Option<usize>, f64)> = (0..n)
        .into_par_iter()
        .map(|k| {
            let label = k % LABELS.len();
            let mut scene = g.scene(k);
            let mut rng =
                SplitMix64::new(seed.wrapping_mul(0x2545_f491_4f6c_dd1d) ^ (k as u64) ^ 0xc1a5);
            rng.next_u64();
            scene.recipe.expression = recipe(label, &mut rng);
            let yaw = scene.pose.yaw_deg.abs();
            let face = g.realise(k, scene, &mut rng).unwrap();
            let predicted = fitter
                .fit(face.landmarks(Jaw::Outline))
                .ok()
                .and_then(|f| refs.try_classify_fit(&*db, &f).ok())
                .and_then(|c| LABELS.iter().position(|l| *l == c.label));
            (label, predicted, yaw)
        })
        .collect();
    eprintln!(
        "{n} faces (seed {seed}) in {:.1} s",
        t0.elapsed().as_secs_f64()
    );

    let bands: [(&str, fn(f64) -> bool); 3] = [
        ("|yaw| ≤ 30°", |y| y <= 30.0),
        ("|yaw| > 30°", |y| y > 30.0),
        ("all", |_| true),
    ];
    let mut report = Vec::new();
    let mut matrices = Vec::new();
    for (band, inside) in bands {
        // confusion[true][predicted], last column: fit failed
        let mut m = [[0usize; 5]; 4];
        for &(t, p, y) in &rows {
            if inside(y) {
                m[t][p.unwrap_or(4)] += 1;
            }
        }
        let acc: Vec<f64> = (0..4)
            .map(|t| m[t][t] as f64 / m[t].iter().sum::<usize>().max(1) as f64)
            .collect();
        let mean = acc.iter().sum::<f64>() / 4.0;
        println!(
            "\n### {band} (seed {seed}): mean per-class accuracy {:.1} %\n",
            100.0 * mean
        );
        println!(
            "| true \\ predicted | neutral | happy | negative | exaggerated | fit failed | accuracy | paper (RAF-DB) |"
        );
        println!("|---|---|---|---|---|---|---|---|");
        for t in 0..4 {
            let paper = PAPER[t].map_or("—".to_owned(), |p| format!("{:.0} %", 100.0 * p));
            println!(
                "| {} | {} | {} | {} | {} | {} | {:.1} % | {paper} |",
                LABELS[t],
                m[t][0],
                m[t][1],
                m[t][2],
                m[t][3],
                m[t][4],
                100.0 * acc[t]
            );
        }
        matrices.push((band, m, mean));
        report.push(serde_json::json!({
            "band": band, "seed": seed, "confusion": m, "accuracy": acc, "mean_accuracy": mean,
        }));
    }
    if let Some(path) = flag("--png") {
        plot(&path, &matrices[..2], seed)?;
    }
    if let Some(path) = json {
        std::fs::write(path, serde_json::to_string_pretty(&report)? + "\n")?;
    }
    Ok(())
}

/// The two pose bands' confusion matrices (row-normalised, cell colour the
/// share of the true class) side by side.
fn plot(
    path: &str,
    m: &[(&str, [[usize; 5]; 4], f64)],
    seed: u64,
) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let font = std::env::var("KFM_PLOT_FONT")
        .unwrap_or_else(|_| "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf".into());
    let bytes: &'static [u8] = Box::leak(std::fs::read(&font)?.into_boxed_slice());
    plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
        .map_err(|_| "cannot register the font")?;
    let root = BitMapBackend::new(path, (1400, 640)).into_drawing_area();
    root.fill(&WHITE)?;
    let (title, body) = root.split_vertically(60);
    title.draw(&Text::new(
        format!("kfm classify: built-in references, hold-out seed {seed} (rows: true label, share of row)"),
        (20, 18),
        ("sans-serif", 24).into_font(),
    ))?;
    let names = ["neutral", "happy", "negative", "exagg."];
    for (area, (band, mat, mean)) in body.split_evenly((1, 2)).iter().zip(m) {
        let (x0, y0) = (130i32, 60i32);
        let cell = 110i32;
        area.draw(&Text::new(
            format!("{band}: mean per-class accuracy {:.1} %", 100.0 * mean),
            (20, 10),
            ("sans-serif", 22).into_font(),
        ))?;
        for t in 0..4 {
            let total = mat[t].iter().sum::<usize>().max(1) as f64;
            area.draw(&Text::new(
                names[t],
                (20, y0 + cell * t as i32 + cell / 2 - 10),
                ("sans-serif", 20).into_font(),
            ))?;
            for p in 0..4 {
                let share = mat[t][p] as f64 / total;
                let shade = (255.0 * (1.0 - share)) as u8;
                let colour = if t == p {
                    RGBColor(shade, shade, 255)
                } else {
                    RGBColor(255, shade, shade)
                };
                let (x, y) = (x0 + cell * p as i32, y0 + cell * t as i32);
                area.draw(&Rectangle::new(
                    [(x, y), (x + cell - 4, y + cell - 4)],
                    colour.filled(),
                ))?;
                let ink = if share > 0.55 { WHITE } else { BLACK };
                area.draw(&Text::new(
                    format!("{:.0} %", 100.0 * share),
                    (x + 28, y + 36),
                    ("sans-serif", 22).into_font().color(&ink),
                ))?;
                area.draw(&Text::new(
                    format!("n={}", mat[t][p]),
                    (x + 34, y + 66),
                    ("sans-serif", 14).into_font().color(&ink),
                ))?;
            }
        }
        for p in 0..4 {
            area.draw(&Text::new(
                names[p],
                (x0 + cell * p as i32 + 20, y0 + cell * 4 + 6),
                ("sans-serif", 20).into_font(),
            ))?;
        }
        area.draw(&Text::new(
            "predicted ->",
            (x0 + 150, y0 + cell * 4 + 34),
            ("sans-serif", 16).into_font(),
        ))?;
    }
    root.present()?;
    Ok(())
}
