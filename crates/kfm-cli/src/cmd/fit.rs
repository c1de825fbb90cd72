//! `kfm fit`: one face, or a batch with `--out-dir`.

use crate::args::FitArgs;
use crate::error::{CliError, CliResult, EXIT_FAILURE};
use crate::progress::Bar;
use anyhow::{Context, anyhow};
use kfm::regen::Durability;
use kfm::template::TemplateDb;
use kfm::{FitOptions, FitOutputs, Fitter, MeshFormat, Method};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

pub fn run(args: &FitArgs) -> CliResult<ExitCode> {
    let options = fit_options(args)?;
    match (&args.out, &args.out_dir) {
        (Some(out), None) => single(args, out, &options),
        (None, Some(dir)) => batch(args, dir, &options),
        _ => Err(CliError::input(anyhow!(
            "give either --out FILE or --out-dir DIR"
        ))),
    }
}

fn single(args: &FitArgs, out: &Path, options: &FitOptions) -> CliResult<ExitCode> {
    if args.format.is_some() {
        return Err(CliError::input(anyhow!(
            "--format is for --out-dir batches: with --out the extension (.glb or .obj) says the format"
        )));
    }
    let [input] = args.landmarks.as_slice() else {
        return Err(CliError::input(anyhow!(
            "--out takes one landmark file ({} given): use --out-dir DIR for a batch",
            args.landmarks.len()
        )));
    };
    let format = MeshFormat::from_path(out).ok_or_else(|| {
        CliError::input(anyhow!(
            "{}: the output must end in .glb or .obj",
            out.display()
        ))
    })?;
    let report = args
        .report
        .clone()
        .unwrap_or_else(|| out.with_extension("json"));
    let mut inputs = vec![input.as_path()];
    inputs.extend(args.image.as_deref());
    let mut outputs = vec![out, report.as_path()];
    outputs.extend(args.preview.as_deref());
    refuse_overwriting(
        &inputs,
        &outputs,
        "give --out, --report and --preview other names",
    )?;
    // Read the inputs before the template, so a bad file fails fast.
    let points = kfm::dlm::read_landmarks(input).map_err(CliError::input)?;
    let photo = args
        .image
        .as_deref()
        .map(|p| kfm::regen::Photo::open(p).map_err(CliError::input))
        .transpose()?;
    if let (Some(photo), Some(size)) = (&photo, points.image_size()) {
        // The landmarks are pixels of one picture; texturing from another
        // would put the face in the wrong place.
        if (photo.width(), photo.height()) != (size.width, size.height) {
            return Err(CliError::input(anyhow!(
                "{}: the photo is {}×{} but {} gives landmarks on a {}×{} image",
                args.image.as_deref().unwrap_or(input).display(),
                photo.width(),
                photo.height(),
                input.display(),
                size.width,
                size.height
            )));
        }
    }
    let db = Arc::new(super::template::load(&args.template)?);
    let fit = new_fitter(&db, options)?
        .fit(&points)
        .map_err(|e| fit_error(input, e))?;
    let landmarks = points.to_arrays();
    let outputs = FitOutputs {
        input,
        mesh: out,
        format,
        report: &report,
        preview: args.preview.as_deref().map(|p| (p, &landmarks[..])),
        photo: photo.as_ref(),
        durability: Durability::Sync,
    };
    kfm::write_fit(&*db, &fit, &outputs).map_err(CliError::failure)?;
    println!(
        "{}: {}, {:.2} ms",
        out.display(),
        kfm::caption(&fit),
        fit.timings_ms.total
    );
    Ok(ExitCode::SUCCESS)
}

fn fit_options(args: &FitArgs) -> CliResult<FitOptions> {
    let mut method: Method = args
        .method
        .parse()
        .map_err(|e| CliError::input(anyhow!("--method {}: {e}", args.method)))?;
    if args.refine {
        // `--refine` is `--method psks-refine`, kept for old command lines.
        method = match method {
            Method::Psks(o) | Method::PsksRefine(o) => Method::PsksRefine(o),
        };
    }
    let psks = method.psks_options_mut();
    for (flag, value) in [("--search", &args.search), ("--dlm", &args.dlm)] {
        if value.is_some() && psks.is_none() {
            return Err(CliError::input(anyhow!(
                "{flag} is an option of the PSKS methods, not of --method {}",
                args.method
            )));
        }
    }
    if let Some(options) = psks {
        if let Some(search) = &args.search {
            options.search = search
                .parse()
                .map_err(|e| CliError::input(anyhow!("--search {search}: {e}")))?;
        }
        if let Some(dlm) = &args.dlm {
            options.dlm = dlm
                .parse()
                .map_err(|e| CliError::input(anyhow!("--dlm {dlm}: {e}")))?;
        }
    }
    Ok(FitOptions::from(method))
}

fn new_fitter(db: &Arc<TemplateDb>, options: &FitOptions) -> CliResult<Fitter> {
    Fitter::new(Arc::clone(db), options).map_err(CliError::failure)
}

fn fit_error(input: &Path, e: kfm::FitError) -> CliError {
    CliError::input(anyhow!("{}: {e}", input.display()))
}

/// Landmark files named on the command line, directories expanded to the
/// `.json` and `.pts` files they hold (sorted, so batches are reproducible).
fn collect_inputs(paths: &[PathBuf]) -> CliResult<Vec<PathBuf>> {
    let mut files = Vec::new();
    for path in paths {
        if path.is_dir() {
            let entries = std::fs::read_dir(path)
                .with_context(|| format!("{}: cannot list the directory", path.display()))
                .map_err(CliError::input)?;
            let mut found: Vec<PathBuf> = entries
                .filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| {
                    p.is_file()
                        && matches!(
                            p.extension()
                                .and_then(|e| e.to_str())
                                .map(str::to_ascii_lowercase)
                                .as_deref(),
                            Some("json" | "pts")
                        )
                })
                .collect();
            found.sort();
            if found.is_empty() {
                return Err(CliError::input(anyhow!(
                    "{}: the directory holds no .json or .pts landmark files",
                    path.display()
                )));
            }
            files.extend(found);
        } else {
            files.push(path.clone());
        }
    }
    Ok(files)
}

fn batch(args: &FitArgs, dir: &Path, options: &FitOptions) -> CliResult<ExitCode> {
    let inputs = collect_inputs(&args.landmarks)?;
    // Two inputs with one stem would overwrite each other's outputs.
    let mut stems: BTreeMap<String, &Path> = BTreeMap::new();
    for input in &inputs {
        let stem = stem_of(input)?;
        if let Some(first) = stems.insert(stem.clone(), input) {
            return Err(CliError::input(anyhow!(
                "{} and {} would both write {stem}.*: rename one",
                first.display(),
                input.display()
            )));
        }
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("{}: cannot create the output directory", dir.display()))
        .map_err(CliError::failure)?;
    let db = Arc::new(super::template::load(&args.template)?);
    let fitter = new_fitter(&db, options)?;
    let format = args.format.unwrap_or(MeshFormat::Glb);

    let bar = Bar::new();
    bar.start("fitting", inputs.len() as u64);
    let failed = AtomicUsize::new(0);
    inputs.par_iter().for_each(|input| {
        let result = (|| -> CliResult<()> {
            let stem = stem_of(input)?;
            let mesh = dir.join(format!("{stem}.{}", format.extension()));
            let report = dir.join(format!("{stem}.json"));
            refuse_overwriting(&[input], &[&mesh, &report], "use another --out-dir")?;
            let points = kfm::dlm::read_landmarks(input).map_err(CliError::input)?;
            let fit = fitter.fit(&points).map_err(|e| fit_error(input, e))?;
            let outputs = FitOutputs {
                input,
                mesh: &mesh,
                format,
                report: &report,
                preview: None,
                photo: None,
                // A batch skips fsync: at ~11 ms a file it would dominate the
                // per-face cost, and the rename still guarantees that no reader
                // ever sees a partial file.
                durability: Durability::NoSync,
            };
            kfm::write_fit(&*db, &fit, &outputs)
                .map(drop)
                .map_err(CliError::failure)
        })();
        if let Err(e) = result {
            failed.fetch_add(1, Ordering::Relaxed);
            bar.println(&format!("kfm: skipped: {e}"));
        }
        bar.inc(1);
    });
    bar.finish();
    let failed = failed.into_inner();
    eprintln!(
        "kfm: fitted {} of {} faces into {}{}",
        inputs.len() - failed,
        inputs.len(),
        dir.display(),
        if failed > 0 {
            format!(", {failed} failed")
        } else {
            String::new()
        }
    );
    Ok(if failed > 0 {
        ExitCode::from(EXIT_FAILURE)
    } else {
        ExitCode::SUCCESS
    })
}

/// An output that would replace an input (the landmarks, the photo) or another
/// output loses data: refuse before anything is written. `face.json` is both
/// the default report of `face.glb` and a common name for landmark files.
fn refuse_overwriting(inputs: &[&Path], outputs: &[&Path], hint: &str) -> CliResult<()> {
    // Outputs need not exist yet: resolve what exists, make the rest absolute.
    let resolve = |p: &Path| {
        p.canonicalize()
            .or_else(|_| std::path::absolute(p))
            .unwrap_or_else(|_| p.to_path_buf())
    };
    let inputs: Vec<PathBuf> = inputs.iter().map(|p| resolve(p)).collect();
    let mut seen: Vec<PathBuf> = Vec::new();
    for output in outputs {
        let resolved = resolve(output);
        if inputs.contains(&resolved) {
            return Err(CliError::input(anyhow!(
                "{}: an output would overwrite this input file; {hint}",
                output.display()
            )));
        }
        if seen.contains(&resolved) {
            return Err(CliError::input(anyhow!(
                "{}: two outputs would be written to this one file; {hint}",
                output.display()
            )));
        }
        seen.push(resolved);
    }
    Ok(())
}

fn stem_of(input: &Path) -> CliResult<String> {
    input
        .file_stem()
        .and_then(|s| s.to_str())
        .map(str::to_owned)
        .ok_or_else(|| {
            CliError::input(anyhow!(
                "{}: not a file name kfm can name outputs after",
                input.display()
            ))
        })
}
