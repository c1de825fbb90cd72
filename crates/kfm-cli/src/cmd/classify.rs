//! `kfm classify`: the expression label of each face (Lv et al. 2019, §6.4).

use crate::args::ClassifyArgs;
use crate::error::{CliError, CliResult};
use anyhow::anyhow;
use kfm::dlm::{Coordinates, Landmarks, ReadOptions};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// One face to classify: where it came from and its landmarks.
struct Item {
    input: PathBuf,
    face: usize,
    landmarks: Landmarks,
}

fn read(paths: &[PathBuf], pixels: bool) -> CliResult<Vec<Item>> {
    let files = match super::fit::inputs::Inputs::collect(paths)? {
        super::fit::inputs::Inputs::Files(f) => f,
        super::fit::inputs::Inputs::Stdin => {
            return Err(CliError::input(anyhow!(
                "kfm classify reads files and directories, not standard input"
            )));
        }
    };
    let options = ReadOptions {
        coordinates: if pixels {
            Coordinates::Pixels
        } else {
            Coordinates::Auto
        },
        ..ReadOptions::default()
    };
    let mut items = Vec::new();
    for file in files {
        let faces = kfm::dlm::read_faces(&file, &options).map_err(CliError::input)?;
        for (face, f) in faces.faces.into_iter().enumerate() {
            items.push(Item {
                input: file.clone(),
                face,
                landmarks: f.landmarks,
            });
        }
    }
    Ok(items)
}

/// The user's reference group: one subfolder per label.
fn reference_group(
    dir: &Path,
    fitter: &kfm::Fitter,
    pixels: bool,
) -> CliResult<classify::References> {
    let mut labels: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| CliError::input(anyhow!("--reference {}: {e}", dir.display())))?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.is_dir())
        .collect();
    labels.sort();
    if labels.is_empty() {
        return Err(CliError::input(anyhow!(
            "--reference {}: no label folders (give DIR/<label>/*.json)",
            dir.display()
        )));
    }
    let mut groups = Vec::new();
    for folder in labels {
        let label = folder
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let items = read(std::slice::from_ref(&folder), pixels)?;
        let fits = items
            .par_iter()
            .map(|it| {
                fitter.fit(&it.landmarks).map_err(|e| {
                    CliError::input(anyhow!(
                        "reference {} (face {}): {e}",
                        it.input.display(),
                        it.face
                    ))
                })
            })
            .collect::<CliResult<Vec<_>>>()?;
        groups.push((label, fits));
    }
    classify::References::try_from_fits(
        &**fitter.template(),
        classify::CommonIdentity::Mean,
        groups,
    )
    .map_err(|e| CliError::input(anyhow!("--reference {}: {e}", dir.display())))
}

pub fn run(args: &ClassifyArgs) -> CliResult<std::process::ExitCode> {
    let metric = match args.metric.trim().to_ascii_lowercase().as_str() {
        "pooled" => classify::Metric::Pooled,
        "kendall" => classify::Metric::Kendall,
        m => {
            return Err(CliError::input(anyhow!(
                "--metric {m}: give \"pooled\" or \"kendall\""
            )));
        }
    };
    let items = read(&args.landmarks, args.pixels)?;
    let method: kfm::Method = match &args.method {
        Some(m) => m
            .parse()
            .map_err(|e| CliError::input(anyhow!("--method {m}: {e}")))?,
        None => kfm::Method::default(),
    };
    let db = Arc::new(super::template::load_quietly(&args.template, true)?);
    let fitter = kfm::Fitter::new(Arc::clone(&db), &kfm::FitOptions::from(method))
        .map_err(CliError::failure)?;
    let references = match &args.reference {
        Some(dir) => reference_group(dir, &fitter, args.pixels)?,
        None => classify::References::builtin(&*db, &classify::BuiltinOptions::default())
            .map_err(CliError::input)?,
    };
    let classifier = classify::Classifier::new(fitter, references.with_metric(metric));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs.map_or(0, super::capped_jobs))
        .build()
        .map_err(CliError::failure)?;
    let results: Vec<_> = pool.install(|| {
        items
            .par_iter()
            .map(|it| classifier.try_classify(&it.landmarks))
            .collect()
    });
    let mut out = crate::out::Stdout::lock();
    let mut failed = 0usize;
    for (it, r) in items.iter().zip(results) {
        let line = match r {
            Ok((fit, c)) => {
                if args.json {
                    let distances: serde_json::Map<String, serde_json::Value> = c
                        .distances
                        .iter()
                        .map(|d| (d.label.clone(), d.distance.into()))
                        .collect();
                    serde_json::json!({
                        "input": it.input, "face": it.face, "label": c.label,
                        "distances": distances, "pose": fit.pose, "method": fit.method,
                    })
                    .to_string()
                } else {
                    let d: Vec<String> = c
                        .distances
                        .iter()
                        .map(|d| format!("{} {:.4}", d.label, d.distance))
                        .collect();
                    format!(
                        "{}#{}: {} ({})",
                        it.input.display(),
                        it.face,
                        c.label,
                        d.join(", ")
                    )
                }
            }
            Err(e) => {
                failed += 1;
                if args.json {
                    serde_json::json!({"input": it.input, "face": it.face, "error": e.to_string()})
                        .to_string()
                } else {
                    crate::out::eprint_line(&format!(
                        "{}#{}: error: {e}",
                        it.input.display(),
                        it.face
                    ));
                    continue;
                }
            }
        };
        out.line(&line)?;
    }
    out.flush()?;
    Ok(if failed > 0 {
        std::process::ExitCode::from(2)
    } else {
        std::process::ExitCode::SUCCESS
    })
}
