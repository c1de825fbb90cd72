//! `kfm fit`: one face, or a batch with `--out-dir`.

use crate::args::FitArgs;
use crate::error::{CliError, CliResult, EXIT_FAILURE};
use crate::progress::Bar;
use anyhow::{Context, anyhow};
use kfm::regen::Durability;
use kfm::template::TemplateDb;
use kfm::{FitOptions, FitOutputs, Fitter, MeshFormat, Method, OutputError};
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
    // Read the inputs before the template, so a bad file fails fast.
    let points = kfm::dlm::read_landmarks(input).map_err(CliError::input)?;
    let photo = args
        .image
        .as_deref()
        .map(|p| kfm::regen::Photo::open(p).map_err(CliError::input))
        .transpose()?;
    // Every output, the OBJ's `.mtl` and texture included, against every
    // input (the template's files too) and each other — before any write.
    let side_files = match format {
        MeshFormat::Obj => {
            kfm::regen::obj_side_files(out, photo.as_ref().map(kfm::regen::Photo::format))
        }
        MeshFormat::Glb => Vec::new(),
    };
    let mut outputs = vec![out];
    outputs.extend(side_files.iter().map(PathBuf::as_path));
    outputs.push(report.as_path());
    outputs.extend(args.preview.as_deref());
    super::guard_outputs(
        &inputs,
        &args.template,
        &outputs,
        "give --out, --report and --preview other names",
    )?;
    super::clean_output_dirs(outputs.iter().copied());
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
    let landmarks = points.to_arrays();
    let arkit = arkit_units(args)?;
    let outputs = FitOutputs {
        input,
        mesh: out,
        format,
        report: &report,
        preview: args.preview.as_deref().map(|p| (p, &landmarks[..])),
        photo: photo.as_ref(),
        durability: Durability::Sync,
        morph_targets: morph_target_set(arkit.as_ref()),
        bake_pose: args.bake_pose,
    };
    let fit_and_write = |db: &Arc<TemplateDb>| -> CliResult<Result<kfm::Fit, OutputError>> {
        let fit = new_fitter(db, options)?
            .fit(&points)
            .map_err(|e| fit_error(input, e))?;
        Ok(kfm::write_fit(&**db, &fit, &outputs).map(|_| fit))
    };
    let db = Arc::new(super::template::load(&args.template)?);
    let fit = match fit_and_write(&db)? {
        // A damaged template: verify it, rebuild an automatic cache, once.
        Err(OutputError::NonFinite { .. }) => {
            drop(db);
            let db = Arc::new(super::template::repair(&args.template)?);
            fit_and_write(&db)?
        }
        other => other,
    }
    .map_err(CliError::failure)?;
    println!(
        "{}: {}, {:.2} ms",
        out.display(),
        kfm::caption(&fit),
        fit.timings_ms.total
    );
    Ok(ExitCode::SUCCESS)
}

/// The ARKit units when `--morph-targets arkit` asks for them: the default
/// template only (its expressions are made of them), read from the anny wheel.
fn arkit_units(args: &FitArgs) -> CliResult<Option<kfm::arkit::ArkitUnits>> {
    if args.morph_targets != "arkit" {
        return Ok(None);
    }
    let spec: Result<kfm::template::TemplateSpec, _> = args.template.template.parse();
    if !matches!(spec, Ok(kfm::template::TemplateSpec::Default)) {
        return Err(CliError::input(anyhow!(
            "--morph-targets arkit needs the default template (its expressions are made of \
             ARKit's 52 units); --template {} has no ARKit decomposition",
            args.template.template
        )));
    }
    let mut options = kfm::template::LoadOptions::from_env();
    options.anny_wheel.clone_from(&args.template.anny_wheel);
    kfm::arkit::ArkitUnits::load(&options, &kfm::template::NoProgress)
        .map(Some)
        .map_err(CliError::failure)
}

fn morph_target_set(units: Option<&kfm::arkit::ArkitUnits>) -> kfm::MorphTargetSet<'_> {
    units.map_or(kfm::MorphTargetSet::Expressions, kfm::MorphTargetSet::Arkit)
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
    kfm::io::clean_stale_temps(dir, kfm::io::STALE_AGE);
    let template_files = super::template::input_files(&args.template)?;
    let format = args.format.unwrap_or(MeshFormat::Glb);
    let batch = Batch {
        dir,
        format,
        template_files: &template_files,
        arkit: arkit_units(args)?,
        bake_pose: args.bake_pose,
    };
    let db = Arc::new(super::template::load(&args.template)?);
    let bar = Bar::new();
    bar.start("fitting", inputs.len() as u64);
    let (mut failed, damaged) = batch.run(&inputs, &db, options, &bar)?;
    if !damaged.is_empty() {
        // A damaged template: verify it, rebuild an automatic cache, and fit
        // the faces it spoiled once more.
        drop(db);
        let db = Arc::new(super::template::repair(&args.template)?);
        let (again, still) = batch.run(&damaged, &db, options, &bar)?;
        failed += again + still.len();
    }
    bar.finish();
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

/// What every face of a batch shares.
struct Batch<'a> {
    dir: &'a Path,
    format: MeshFormat,
    template_files: &'a [PathBuf],
    arkit: Option<kfm::arkit::ArkitUnits>,
    bake_pose: bool,
}

impl Batch<'_> {
    /// Fits and writes `inputs` in parallel; returns the number that failed
    /// and those whose mesh came out non-finite (a damaged template).
    fn run(
        &self,
        inputs: &[PathBuf],
        db: &Arc<TemplateDb>,
        options: &FitOptions,
        bar: &Bar,
    ) -> CliResult<(usize, Vec<PathBuf>)> {
        let fitter = new_fitter(db, options)?;
        let failed = AtomicUsize::new(0);
        let damaged = std::sync::Mutex::new(Vec::new());
        inputs.par_iter().for_each(|input| {
            match self.one(input, db, &fitter) {
                Ok(()) => {}
                Err(Face::Damaged) => damaged
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner)
                    .push(input.clone()),
                Err(Face::Failed(e)) => {
                    failed.fetch_add(1, Ordering::Relaxed);
                    bar.println(&format!("kfm: skipped: {e}"));
                }
            }
            bar.inc(1);
        });
        let damaged = damaged
            .into_inner()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        Ok((failed.into_inner(), damaged))
    }

    fn one(&self, input: &Path, db: &TemplateDb, fitter: &Fitter) -> Result<(), Face> {
        let stem = stem_of(input)?;
        let mesh = self.dir.join(format!("{stem}.{}", self.format.extension()));
        let report = self.dir.join(format!("{stem}.json"));
        let mut guard = kfm::io::OutputGuard::new("use another --out-dir");
        guard
            .input(input)
            .inputs(self.template_files.iter().map(PathBuf::as_path));
        guard
            .outputs([mesh.as_path(), report.as_path()])
            .map_err(CliError::input)?;
        let points = kfm::dlm::read_landmarks(input).map_err(CliError::input)?;
        let fit = fitter.fit(&points).map_err(|e| fit_error(input, e))?;
        let outputs = FitOutputs {
            input,
            mesh: &mesh,
            format: self.format,
            report: &report,
            preview: None,
            photo: None,
            // A batch skips fsync: at ~11 ms a file it would dominate the
            // per-face cost, and the rename still guarantees that no reader
            // ever sees a partial file.
            durability: Durability::NoSync,
            morph_targets: morph_target_set(self.arkit.as_ref()),
            bake_pose: self.bake_pose,
        };
        match kfm::write_fit(db, &fit, &outputs) {
            Ok(_) => Ok(()),
            Err(OutputError::NonFinite { .. }) => Err(Face::Damaged),
            Err(e) => Err(CliError::failure(e).into()),
        }
    }
}

/// Why one face of a batch was not written.
enum Face {
    /// Its mesh came out non-finite: the template is damaged.
    Damaged,
    /// Any other error, reported and counted.
    Failed(CliError),
}

impl From<CliError> for Face {
    fn from(e: CliError) -> Self {
        Self::Failed(e)
    }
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
