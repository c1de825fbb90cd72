//! `kfm eval distortion`: the paper's Fig. 7 on hold-out faces
//! (`holdout::distortion`), figures through `holdout::plot`, all files of a
//! run written together (`kfm_io::Transaction`).

use crate::args::DistortionArgs;
use crate::error::{CliError, CliResult};
use anyhow::anyhow;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The default font of the figures' labels.
const DEFAULT_FONT: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
/// Largest font file read, bytes: TrueType fonts are a few MB (Noto CJK, among
/// the largest, is about 20 MB); `/dev/zero` or a FIFO must not be read at all.
const MAX_FONT_BYTES: u64 = 64 << 20;

/// A comma-separated list of numbers.
fn list<T: std::str::FromStr>(flag: &str, s: &str) -> CliResult<Vec<T>>
where
    T::Err: std::fmt::Display,
{
    s.split(',')
        .map(str::trim)
        .filter(|x| !x.is_empty())
        .map(|x| {
            x.parse()
                .map_err(|e| CliError::input(anyhow!("{flag} {s}: {x:?}: {e}")))
        })
        .collect()
}

/// Reads and registers the figures' font (before any fit, so a missing font
/// fails fast).
fn load_font() -> CliResult<()> {
    let path = std::env::var_os("KFM_PLOT_FONT")
        .map_or_else(|| PathBuf::from(DEFAULT_FONT), PathBuf::from);
    let bytes = kfm::io::read_bounded(&path, MAX_FONT_BYTES, "a font").map_err(|e| {
        CliError::input(anyhow!(
            "{e}; set KFM_PLOT_FONT to a TrueType font (the figures' labels use it)"
        ))
    })?;
    holdout::plot::use_font(bytes).map_err(|e| CliError::input(anyhow!("{}: {e}", path.display())))
}

pub fn run(args: &DistortionArgs) -> CliResult<()> {
    let max = super::eval::MAX_HOLDOUT_FACES;
    for (flag, n) in [("--faces", args.faces), ("--calibration", args.calibration)] {
        if n == 0 || n > max {
            return Err(CliError::input(anyhow!("{flag} {n}: give 1 to {max}")));
        }
    }
    let methods = super::compare::parse_methods(&args.methods)?;
    let config = holdout::distortion::DistortionConfig {
        faces: args.faces,
        calibration: args.calibration,
        counts: list("--counts", &args.counts)?,
        sizes_mm: list("--sizes", &args.sizes)?,
        size_mm: args.size,
        seed: args.seed,
    };
    config.validate().map_err(|e| {
        CliError::input(anyhow!(
            "--counts {} --sizes {} --size {}: {e}",
            args.counts,
            args.sizes,
            args.size
        ))
    })?;
    if let Some(dir) = &args.out_dir {
        if dir.exists() && !dir.is_dir() {
            return Err(CliError::input(anyhow!(
                "--out-dir {}: not a directory",
                dir.display()
            )));
        }
    }
    let files = args.out_dir.as_ref().map(|dir| output_files(dir));
    if let Some(files) = &files {
        let outputs: Vec<&Path> = files.iter().map(PathBuf::as_path).collect();
        super::guard_outputs(&[], &args.template, &outputs, "choose another --out-dir")?;
        load_font()?;
    }
    let db = Arc::new(super::template::load(&args.template)?);
    let generator = super::eval::holdout_generator(&args.template, args.seed)?;
    let bar = crate::progress::Bar::new();
    bar.start("making the hold-out faces", 0);
    let faces = generator.faces(config.faces).map_err(CliError::failure)?;
    let calibration = generator
        .calibration_faces(config.calibration)
        .map_err(CliError::failure)?;
    let per_method = config.calibration + config.faces * config.settings().len();
    let mut results = Vec::new();
    for method in methods {
        let name = method.name().to_owned();
        let fitter =
            kfm::Fitter::new(Arc::clone(&db), &method.into()).map_err(CliError::failure)?;
        bar.start(
            &format!("displacing landmarks for {name}"),
            per_method as u64,
        );
        let r =
            holdout::distortion::evaluate(&name, &fitter, &faces, &calibration, &config, &|| {
                bar.inc(1)
            })
            .map_err(CliError::failure)?;
        results.push(r);
    }
    bar.finish();
    let report = holdout::distortion::DistortionReport {
        config,
        holdout_seed: args.seed,
        methods: results,
    };
    let json = super::to_json_line(&report)?;
    let table = report.to_markdown();
    if let (Some(dir), Some(files)) = (&args.out_dir, &files) {
        write_outputs(dir, files, &report, &json, &table)?;
    }
    if args.json {
        crate::out::print(&json)
    } else {
        crate::out::print(&table)
    }
}

/// The files a run writes into `dir`: each figure as PNG and SVG, then
/// `distortion.json` and `distortion.md`.
fn output_files(dir: &Path) -> Vec<PathBuf> {
    let empty = holdout::distortion::DistortionReport {
        config: holdout::distortion::DistortionConfig::default(),
        holdout_seed: 0,
        methods: Vec::new(),
    };
    let mut out: Vec<PathBuf> = holdout::plot::distortion_figures(&empty)
        .into_iter()
        .flat_map(|(stem, _)| ["png", "svg"].map(|x| dir.join(format!("{stem}.{x}"))))
        .collect();
    out.push(dir.join("distortion.json"));
    out.push(dir.join("distortion.md"));
    out
}

fn write_outputs(
    dir: &Path,
    files: &[PathBuf],
    report: &holdout::distortion::DistortionReport,
    json: &str,
    table: &str,
) -> CliResult<()> {
    std::fs::create_dir_all(dir)
        .map_err(|e| CliError::input(anyhow!("--out-dir {}: {e}", dir.display())))?;
    let mut staged: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    for (stem, chart) in holdout::plot::distortion_figures(report) {
        let png = holdout::plot::png(&chart).map_err(CliError::failure)?;
        let svg = holdout::plot::svg(&chart).map_err(CliError::failure)?;
        staged.push((dir.join(format!("{stem}.png")), png));
        staged.push((dir.join(format!("{stem}.svg")), svg.into_bytes()));
    }
    staged.push((dir.join("distortion.json"), json.as_bytes().to_vec()));
    staged.push((dir.join("distortion.md"), table.as_bytes().to_vec()));
    debug_assert!(staged.iter().map(|s| &s.0).eq(files.iter()));
    super::clean_output_dirs(files.iter().map(PathBuf::as_path));
    let mut tx = kfm::io::Transaction::new(kfm::io::Durability::Sync);
    for (path, bytes) in &staged {
        tx.stage_bytes(path, bytes)
            .map_err(|e| CliError::failure(anyhow!("{}: {e}", path.display())))?;
    }
    tx.commit().map_err(CliError::failure)?;
    Ok(())
}
