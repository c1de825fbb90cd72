//! `kfm template info | prepare | export`.

use crate::args::{TemplateArg, TemplateCommand};
use crate::error::{CliError, CliResult};
use crate::progress::Bar;
use kfm::template::{LoadOptions, TemplateDb, TemplateSpec};
use serde::Serialize;

/// Parses the spec and the load options of a `--template` argument.
fn spec_and_options(arg: &TemplateArg) -> CliResult<(TemplateSpec, LoadOptions)> {
    let spec: TemplateSpec = arg.template.parse().map_err(|e| spec_error(arg, e))?;
    let mut options = LoadOptions::from_env();
    options.landmarks.clone_from(&arg.template_landmarks);
    options.anny_wheel.clone_from(&arg.anny_wheel);
    Ok((spec, options))
}

/// Loads (preparing on first use, with a progress bar) the template of `arg`.
pub(crate) fn load(arg: &TemplateArg) -> CliResult<TemplateDb> {
    let (spec, options) = spec_and_options(arg)?;
    let bar = Bar::new();
    let db = kfm::template::load(&spec, &options, &bar).map_err(|e| spec_error(arg, e));
    bar.finish();
    db
}

/// A template error, prefixed with the spec unless the message already names it.
fn spec_error(arg: &TemplateArg, e: kfm::template::TemplateError) -> CliError {
    let named = e.to_string().contains(&arg.template);
    match template_error(e) {
        CliError::Input(e) if !named => {
            CliError::Input(e.context(format!("--template {}", arg.template)))
        }
        CliError::Failure(e) if !named => {
            CliError::Failure(e.context(format!("--template {}", arg.template)))
        }
        other => other,
    }
}

/// Template errors: a spec that names nothing usable is the user's input; the
/// rest (a failed download, an unwritable cache) is a failure of the work.
fn template_error(e: kfm::template::TemplateError) -> CliError {
    use kfm::template::TemplateError as E;
    match &e {
        E::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => CliError::input(e),
        E::Io { .. } | E::DefaultModel(_) => CliError::failure(e),
        _ => CliError::input(e),
    }
}

/// What `kfm template info --json` prints.
#[derive(Debug, Serialize)]
struct Info<'a> {
    name: &'a str,
    identities: usize,
    expressions: usize,
    expression_names: &'a [String],
    vertices: usize,
    triangles: usize,
    landmarks: usize,
    source: &'a str,
}

/// What `kfm template export --report` writes.
#[derive(Debug, Serialize)]
struct ExportReport<'a> {
    template: &'a str,
    identity: usize,
    identity_name: &'a str,
    expression: usize,
    expression_name: &'a str,
    /// 68 indices into the POSITION accessor of the glb's mesh.
    landmark_vertices: &'a [u32],
}

pub fn run(command: TemplateCommand) -> CliResult<()> {
    match command {
        TemplateCommand::Info { template, json } => {
            let db = load(&template)?;
            let info = Info {
                name: db.name(),
                identities: db.identity_count(),
                expressions: db.expression_count(),
                expression_names: db.expression_names(),
                vertices: db.vertex_count(),
                triangles: db.triangles().len(),
                landmarks: db.landmark_vertices().len(),
                source: db.source(),
            };
            if json {
                print!("{}", super::to_json_line(&info)?);
            } else {
                println!("name         {}", info.name);
                println!("source       {}", info.source);
                println!("identities   {}", info.identities);
                println!(
                    "expressions  {}: {}",
                    info.expressions,
                    info.expression_names.join(", ")
                );
                println!("vertices     {}", info.vertices);
                println!("triangles    {}", info.triangles);
                println!("landmarks    {}", info.landmarks);
            }
            Ok(())
        }
        TemplateCommand::Prepare { template } => {
            let (spec, options) = spec_and_options(&template)?;
            let bar = Bar::new();
            let prepared =
                kfm::template::prepare(&spec, &options, &bar).map_err(|e| spec_error(&template, e));
            bar.finish();
            prepared?;
            let path = kfm::template::cache_path(&spec, &options)
                .map_err(template_error)?
                .unwrap_or_else(|| std::path::PathBuf::from(&template.template));
            println!("{}", path.display());
            Ok(())
        }
        TemplateCommand::Export {
            template,
            identity,
            expression,
            out,
            report,
        } => {
            let db = load(&template)?;
            if identity >= db.identity_count() {
                return Err(CliError::input(anyhow::anyhow!(
                    "--identity {identity}: the template has identities 0..{}",
                    db.identity_count()
                )));
            }
            if expression >= db.expression_count() {
                return Err(CliError::input(anyhow::anyhow!(
                    "--expression {expression}: the template has expressions 0..{}",
                    db.expression_count()
                )));
            }
            kfm::regen::write_mesh_glb(&out, &db, identity, expression)
                .map_err(CliError::failure)?;
            if let Some(report) = report {
                let r = ExportReport {
                    template: db.name(),
                    identity,
                    identity_name: &db.identity_names()[identity],
                    expression,
                    expression_name: &db.expression_names()[expression],
                    landmark_vertices: db.landmark_vertices(),
                };
                super::write_text(&report, &super::to_json_line(&r)?)?;
            }
            Ok(())
        }
    }
}
