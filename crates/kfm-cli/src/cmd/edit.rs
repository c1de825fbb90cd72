//! `kfm edit`: a fitted face with a new expression (the paper's Section
//! 6.5): the regenerated mesh, its report, and the photo re-rendered. The
//! work is `kfm::edit`'s; this module parses, guards the outputs and reports.

use crate::error::{CliError, CliResult};
use anyhow::anyhow;
use clap::Args;
use kfm::edit::{Base, EditError, EditOutputs, ExpressionEdit, Setting};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// `kfm edit`.
#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
    kfm fit -l face.json --image photo.jpg --out face.glb --report face.fit.json\n  \
    kfm edit --fit face.fit.json --set smile=0.8 --out smiling.glb\n  \
    kfm edit --fit face.fit.json --set smile=0.8 --set neutral=0.2 --image photo.jpg --out-image smiling.png\n  \
    kfm edit --fit face.fit.json --keep --set 4=0.5 --out brows.glb\n  \
    kfm edit --fit face.fit.json --expression-of other.fit.json --out copy.glb\n  \
    kfm edit --fit face.fit.json --neutral --out neutral.glb\n\n\
The expression weights always keep the fit's sum (1 for every method but bilinear): the neutral \
weight makes up the difference unless it is set too. Names as `kfm template info` lists them \
(case, `_`, `-` and spaces alike), or 0-based indices.")]
pub struct EditArgs {
    /// The fit report to edit (`kfm fit --report`, or an earlier edit's --report).
    #[arg(long, value_name = "FILE")]
    pub fit: PathBuf,
    /// An expression weight, NAME=WEIGHT or INDEX=WEIGHT (0 ≤ WEIGHT ≤ 10),
    /// repeatable. The weights set are the new expression (the rest 0,
    /// neutral the remainder) unless --keep or --expression-of gives another base.
    #[arg(long = "set", value_name = "NAME=WEIGHT")]
    pub set: Vec<String>,
    /// Start from the fit's own expression weights: --set changes only the weights it names.
    #[arg(long, conflicts_with_all = ["neutral", "expression_of"])]
    pub keep: bool,
    /// The neutral expression (alone: the face with no expression).
    #[arg(long, conflicts_with = "expression_of")]
    pub neutral: bool,
    /// Take another face's expression weights from its fit report (same template expressions).
    #[arg(long, value_name = "FILE")]
    pub expression_of: Option<PathBuf>,
    /// The edited mesh (.glb).
    #[arg(long, short = 'o', value_name = "FILE.glb")]
    pub out: Option<PathBuf>,
    /// The edit's report: the edited fit (usable as --fit again) and the
    /// weights that changed, old → new [default: --out with .json].
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
    /// The photo the face was fitted to: textures the glb, and is
    /// re-rendered with the new expression into --out-image.
    #[arg(long, value_name = "FILE")]
    pub image: Option<PathBuf>,
    /// The photo with the new expression (.png or .jpg; needs --image).
    #[arg(long, value_name = "FILE")]
    pub out_image: Option<PathBuf>,
    /// The compositing mask of --out-image as a grey PNG (0: the photo's pixel, unchanged).
    #[arg(long, value_name = "FILE.png")]
    pub out_mask: Option<PathBuf>,
    /// Write posed vertices, with no pose on the glb's node.
    #[arg(long)]
    pub bake_pose: bool,
    /// How the glb stores its vertices: `quantized` (KHR_mesh_quantization:
    /// a third of the size, the same picture to micrometres; three.js, Blender
    /// 2.9+ and the Khronos validator read it) or `plain` (f32, for readers
    /// without the extension).
    #[arg(long, value_name = "LAYOUT", default_value = "quantized", value_parser = crate::args::parse_glb_layout)]
    pub glb_layout: kfm::regen::GlbLayout,
    /// Print nothing but errors.
    #[arg(long, short = 'q')]
    pub quiet: bool,
    #[command(flatten)]
    pub template: crate::args::TemplateArg,
}

fn edit_error(e: EditError) -> CliError {
    if e.is_bad_input() {
        CliError::input(e)
    } else {
        CliError::failure(e)
    }
}

pub fn run(args: &EditArgs) -> CliResult<std::process::ExitCode> {
    let settings = args
        .set
        .iter()
        .map(|s| s.parse::<Setting>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(edit_error)?;
    if settings.is_empty() && !args.keep && !args.neutral && args.expression_of.is_none() {
        return Err(CliError::input(anyhow!(
            "{}: nothing to edit: give --set NAME=WEIGHT, --neutral, --expression-of FILE or --keep",
            args.fit.display()
        )));
    }
    if args.out.is_none()
        && args.out_image.is_none()
        && args.out_mask.is_none()
        && args.report.is_none()
    {
        return Err(CliError::input(anyhow!(
            "{}: no output: give --out FILE.glb, --out-image FILE.png or --report FILE",
            args.fit.display()
        )));
    }
    if (args.out_image.is_some() || args.out_mask.is_some()) && args.image.is_none() {
        return Err(CliError::input(anyhow!(
            "--out-image/--out-mask re-render the photo: give the photo the face was fitted to with --image"
        )));
    }
    let report = args
        .report
        .clone()
        .or_else(|| args.out.as_ref().map(|o| o.with_extension("json")));
    let outputs: Vec<&Path> = [&args.out, &report, &args.out_image, &args.out_mask]
        .into_iter()
        .flatten()
        .map(PathBuf::as_path)
        .collect();
    let inputs: Vec<&Path> = [
        Some(&args.fit),
        args.expression_of.as_ref(),
        args.image.as_ref(),
    ]
    .into_iter()
    .flatten()
    .map(PathBuf::as_path)
    .collect();
    super::guard_outputs(
        &inputs,
        &args.template,
        &outputs,
        "give --out, --report, --out-image and --out-mask other names",
    )?;

    let fit = kfm::edit::read_fit(&args.fit).map_err(edit_error)?;
    let base = match (&args.expression_of, args.keep, args.neutral) {
        (Some(other), _, _) => {
            kfm::edit::expression_of(other, &fit, &args.fit).map_err(edit_error)?
        }
        (None, true, _) => Base::Fitted,
        (None, false, _) => Base::Neutral,
    };
    let photo = args
        .image
        .as_deref()
        .map(|p| kfm::regen::Photo::open(p).map_err(CliError::input))
        .transpose()?;
    let db = Arc::new(super::template::load_quietly(&args.template, args.quiet)?);
    let model = kfm::edit::face_model_for(&db, &fit).map_err(edit_error)?;
    let change = ExpressionEdit { base, settings };
    let edit = kfm::edit::edit_fit(&*model, &fit, &args.fit, &change).map_err(edit_error)?;
    super::clean_output_dirs(outputs.iter().copied());
    let written = kfm::edit::write_edit(
        &*model,
        &edit,
        &EditOutputs {
            mesh: args.out.as_deref(),
            report: report.as_deref(),
            photo: args.image.as_deref().zip(photo.as_ref()),
            image: args.out_image.as_deref(),
            mask: args.out_mask.as_deref(),
            durability: kfm::regen::Durability::Sync,
            bake_pose: args.bake_pose,
            glb_layout: args.glb_layout,
        },
    )
    .map_err(edit_error)?;
    if !args.quiet {
        let changes: Vec<String> = edit
            .changes
            .iter()
            .filter(|c| (c.old - c.new).abs() >= 5e-4)
            .map(|c| {
                // Rounded to what is printed, so that no "-0.000" shows.
                let shown = |w: f64| {
                    let r = (w * 1000.0).round() / 1000.0;
                    if r == 0.0 { 0.0 } else { r }
                };
                let implied = if edit.changes.first().is_some_and(|f| f.name == c.name) {
                    " (the base face: 1 − the others)"
                } else {
                    ""
                };
                format!(
                    "{} {:.3} → {:.3}{implied}",
                    c.name,
                    shown(c.old),
                    shown(c.new)
                )
            })
            .collect();
        let mut line = format!(
            "kfm: {} edited (base: {}): {}",
            args.fit.display(),
            edit.base,
            if changes.is_empty() {
                "no weight changed".to_owned()
            } else {
                changes.join(", ")
            }
        );
        for p in &outputs {
            line.push_str(&format!(" → {}", p.display()));
        }
        if let Some(p) = &written.photo {
            line.push_str(&format!(
                " ({} pixels re-rendered, {} mouth interior, {} unseen)",
                p.stats.changed_pixels, p.stats.mouth_pixels, p.stats.unseen_pixels
            ));
        }
        crate::out::eprint_line(&line);
    }
    Ok(std::process::ExitCode::SUCCESS)
}
