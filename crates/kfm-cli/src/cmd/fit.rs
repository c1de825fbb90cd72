//! `kfm fit`: one face, or a batch with `--out-dir`.

use crate::args::{FitArgs, MeshFormat};
use crate::error::{CliError, CliResult, EXIT_FAILURE};
use crate::progress::Bar;
use anyhow::{Context, anyhow};
use kfm::psks::{Fit, FitOptions, Fitter};
use kfm::regen::Durability;
use kfm::template::TemplateDb;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The fit report: the fit result of the path search plus what ties it to the
/// written mesh.
#[derive(Debug, Serialize)]
struct Report<'a> {
    #[serde(flatten)]
    fit: &'a Fit,
    /// The landmark file that was fitted.
    input: &'a Path,
    /// The mesh written.
    mesh: &'a Path,
    /// 68 indices into the POSITION accessor of the first primitive of the
    /// first mesh in the output.
    landmark_vertices: &'a [u32],
    /// Maps an output-mesh vertex (x, y, z, 1) to image pixels: a scaled
    /// orthographic projection (orthogonal rows of equal norm).
    image_from_model: [[f64; 4]; 2],
}

pub fn run(args: &FitArgs) -> CliResult<ExitCode> {
    let options = fit_options(args)?;
    match (&args.out, &args.out_dir) {
        (Some(out), None) => {
            let [landmarks] = args.landmarks.as_slice() else {
                return Err(CliError::input(anyhow!(
                    "--out takes one landmark file ({} given): use --out-dir DIR for a batch",
                    args.landmarks.len()
                )));
            };
            let format = format_of(out)?;
            // Read the input before the template, so a bad landmark file fails fast.
            let points = kfm::dlm::read_landmarks(landmarks).map_err(CliError::input)?;
            let photo = args.image.as_deref().map(read_photo).transpose()?;
            let db = super::template::load(&args.template)?;
            let fitter = new_fitter(&db, &options)?;
            let fit = fitter.fit(&points).map_err(|e| fit_error(landmarks, e))?;
            let report = args
                .report
                .clone()
                .unwrap_or_else(|| out.with_extension("json"));
            refuse_overwriting_input(landmarks, &[out, &report])?;
            let job = Job {
                input: landmarks,
                landmarks: &points,
                mesh: out,
                report: &report,
                preview: args.preview.as_deref(),
                format,
                durability: Durability::Sync,
            };
            write_outputs(&db, &fit, &job, photo.as_ref())?;
            println!("{}: {}", out.display(), summary(&fit));
            Ok(ExitCode::SUCCESS)
        }
        (None, Some(dir)) => batch(args, dir, &options),
        _ => Err(CliError::input(anyhow!(
            "give either --out FILE or --out-dir DIR"
        ))),
    }
}

/// Where one fit's outputs go.
struct Job<'a> {
    input: &'a Path,
    landmarks: &'a kfm::dlm::Landmarks,
    mesh: &'a Path,
    report: &'a Path,
    preview: Option<&'a Path>,
    format: MeshFormat,
    /// A batch skips fsync: at ~11 ms a file it would dominate the per-face
    /// cost, and the rename still guarantees that no reader sees a partial file.
    durability: Durability,
}

fn fit_options(args: &FitArgs) -> CliResult<FitOptions> {
    let mut options = FitOptions::default();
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
    Ok(options)
}

fn new_fitter<'a>(db: &'a TemplateDb, options: &FitOptions) -> CliResult<Fitter<'a>> {
    Fitter::try_new(db, options).map_err(CliError::failure)
}

/// One line on what was fitted: errors, pose, the strongest expression, time.
fn summary(fit: &Fit) -> String {
    format!("{}, {:.2} ms", caption(fit), fit.timings_ms.total)
}

/// [`summary`] without the time, for the preview picture.
fn caption(fit: &Fit) -> String {
    let (expression, weight) = fit
        .beta
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(&a.0)))
        .map_or(("?", 0.0), |(e, &w)| (fit.expression_names[e].as_str(), w));
    format!(
        "Kendall error {:.4}, NME {:.4}, yaw {:.1}° pitch {:.1}° roll {:.1}°, {expression} {:.0}%",
        fit.kendall_error,
        fit.nme,
        fit.pose.yaw_deg,
        fit.pose.pitch_deg,
        fit.pose.roll_deg,
        100.0 * weight
    )
}

fn fit_error(input: &Path, e: kfm::psks::FitError) -> CliError {
    CliError::input(anyhow!("{}: {e}", input.display()))
}

fn format_of(out: &Path) -> CliResult<MeshFormat> {
    match out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("glb") => Ok(MeshFormat::Glb),
        Some("obj") => Ok(MeshFormat::Obj),
        _ => Err(CliError::input(anyhow!(
            "{}: the output must end in .glb or .obj",
            out.display()
        ))),
    }
}

fn read_photo(path: &Path) -> CliResult<kfm::regen::Photo> {
    kfm::regen::Photo::open(path).map_err(CliError::input)
}

/// Regenerates the mesh and writes it and the report (and the preview), each
/// atomically. Everything that can fail is computed before the first write, and
/// a failed write removes what this fit already wrote: after an error, none of
/// its outputs exist.
fn write_outputs<'a>(
    db: &'a TemplateDb,
    fit: &Fit,
    job: &Job<'_>,
    photo: Option<&kfm::regen::Photo>,
) -> CliResult<kfm::regen::FaceMesh<'a>> {
    let mesh = kfm::regen::regenerate(db, fit).map_err(CliError::failure)?;
    let report = Report {
        fit,
        input: job.input,
        mesh: job.mesh,
        landmark_vertices: mesh.landmark_vertices(),
        image_from_model: kfm::regen::image_from_model(fit),
    };
    let report = super::to_json_line(&report)?;
    let preview = match job.preview {
        Some(path) => {
            let caption = caption(fit);
            let input = kfm::regen::PreviewInput {
                mesh: &mesh,
                input_landmarks: &job.landmarks.to_arrays(),
                photo,
                caption: Some(&caption),
            };
            let image = kfm::regen::preview(&input).map_err(CliError::failure)?;
            Some((path, png_bytes(&image, path)?))
        }
        None => None,
    };
    let mut written = Written::new(job.durability);
    match job.format {
        MeshFormat::Glb => {
            let bytes = kfm::regen::glb_bytes(&mesh, photo).map_err(CliError::failure)?;
            written.write(job.mesh, &bytes)?;
        }
        MeshFormat::Obj => {
            kfm::regen::write_obj(job.mesh, &mesh, photo).map_err(CliError::failure)?;
            written.obj(job.mesh);
        }
    }
    written.write(job.report, report.as_bytes())?;
    if let Some((path, bytes)) = preview {
        written.write(path, &bytes)?;
    }
    written.keep();
    Ok(mesh)
}

fn png_bytes(image: &image::RgbImage, path: &Path) -> CliResult<Vec<u8>> {
    let mut bytes = Vec::new();
    image
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .with_context(|| format!("{}: cannot encode the preview", path.display()))
        .map_err(CliError::failure)?;
    Ok(bytes)
}

/// The outputs of one fit written so far; removed on drop unless kept, so a
/// failure part-way leaves none of them behind.
struct Written {
    paths: Vec<PathBuf>,
    durability: Durability,
    kept: bool,
}

impl Written {
    fn new(durability: Durability) -> Self {
        Self {
            paths: Vec::new(),
            durability,
            kept: false,
        }
    }

    fn write(&mut self, path: &Path, bytes: &[u8]) -> CliResult<()> {
        kfm::regen::write_atomically_with(path, self.durability, |w| w.write_all(bytes))
            .map_err(CliError::failure)?;
        self.paths.push(path.to_path_buf());
        Ok(())
    }

    /// An OBJ with its material and texture siblings (see `regen::write_obj`).
    fn obj(&mut self, obj: &Path) {
        self.paths.push(obj.to_path_buf());
        for ext in ["mtl", "png", "jpg"] {
            let sibling = obj.with_extension(ext);
            if sibling.exists() {
                self.paths.push(sibling);
            }
        }
    }

    fn keep(mut self) {
        self.kept = true;
    }
}

impl Drop for Written {
    fn drop(&mut self) {
        if !self.kept {
            for path in &self.paths {
                let _ = std::fs::remove_file(path);
            }
        }
    }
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
    let db = super::template::load(&args.template)?;
    let fitter = new_fitter(&db, options)?;
    let extension = match args.format {
        MeshFormat::Glb => "glb",
        MeshFormat::Obj => "obj",
    };

    let bar = Bar::new();
    bar.start("fitting", inputs.len() as u64);
    let failed = AtomicUsize::new(0);
    inputs.par_iter().for_each(|input| {
        let result = (|| -> CliResult<()> {
            let stem = stem_of(input)?;
            let mesh = dir.join(format!("{stem}.{extension}"));
            let report = dir.join(format!("{stem}.json"));
            refuse_overwriting_input(input, &[&mesh, &report])?;
            let points = kfm::dlm::read_landmarks(input).map_err(CliError::input)?;
            let fit = fitter.fit(&points).map_err(|e| fit_error(input, e))?;
            let job = Job {
                input,
                landmarks: &points,
                mesh: &mesh,
                report: &report,
                preview: None,
                format: args.format,
                durability: Durability::NoSync,
            };
            write_outputs(&db, &fit, &job, None).map(drop)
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

/// An output that would replace the input file loses the user's data: refuse.
fn refuse_overwriting_input(input: &Path, outputs: &[&Path]) -> CliResult<()> {
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    for output in outputs {
        if same(input, output) {
            return Err(CliError::input(anyhow!(
                "{}: the output would overwrite this input file; pass --out and --report with other names",
                output.display()
            )));
        }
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
