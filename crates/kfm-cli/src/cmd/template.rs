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
    load_quietly(arg, false)
}

/// [`load`], with no progress output when `quiet`.
pub(crate) fn load_quietly(arg: &TemplateArg, quiet: bool) -> CliResult<TemplateDb> {
    let (spec, options) = spec_and_options(arg)?;
    let bar = Bar::template(quiet);
    let db = kfm::template::load(&spec, &options, &bar).map_err(|e| spec_error(arg, e));
    bar.finish();
    db
}

/// A guard (no hint yet) holding what no output may replace: every file the
/// template of `arg` is read from, and the directories of kfm's cache.
pub(crate) fn protected(arg: &TemplateArg) -> CliResult<kfm::io::OutputGuard> {
    let (spec, options) = spec_and_options(arg)?;
    let mut guard = kfm::io::OutputGuard::new("");
    kfm::template::protect(&spec, &options, &mut guard).map_err(|e| spec_error(arg, e))?;
    Ok(guard)
}

/// After a mesh regenerated from the template of `arg` came out non-finite:
/// verifies its cache and rebuilds an automatic one (an explicit cache file
/// is refused as corrupt instead).
pub(crate) fn repair(arg: &TemplateArg) -> CliResult<TemplateDb> {
    let (spec, options) = spec_and_options(arg)?;
    let bar = Bar::template(false);
    let db = kfm::template::repair(&spec, &options, &bar).map_err(|e| spec_error(arg, e));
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
        E::File(f) if f.is_bad_input() => CliError::input(e),
        E::File(kfm::io::IoError::Read { source, .. })
            if source.kind() == std::io::ErrorKind::NotFound =>
        {
            CliError::input(e)
        }
        E::Io { .. } | E::File(_) | E::DefaultModel(_) => CliError::failure(e),
        // Inconsistent is also a damaged-but-verifying template: the work failed.
        E::Inconsistent(_) => CliError::failure(e),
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
                crate::out::print(&super::to_json_line(&info)?)
            } else {
                crate::out::print(&format!(
                    "name         {}\nsource       {}\nidentities   {}\n\
                     expressions  {}: {}\nvertices     {}\ntriangles    {}\n\
                     landmarks    {}\n",
                    info.name,
                    info.source,
                    info.identities,
                    info.expressions,
                    info.expression_names.join(", "),
                    info.vertices,
                    info.triangles,
                    info.landmarks
                ))
            }
        }
        TemplateCommand::Prepare { template, force } => {
            let (spec, options) = spec_and_options(&template)?;
            let bar = Bar::template(false);
            let prepared = if force {
                kfm::template::prepare(&spec, &options, &bar)
                    .map(|_| kfm::template::Prepared::Built)
            } else {
                kfm::template::prepare_or_reuse(&spec, &options, &bar).map(|(_, done)| done)
            }
            .map_err(|e| spec_error(&template, e));
            bar.finish();
            let explicit = matches!(spec, kfm::template::TemplateSpec::Cache(_));
            let said = match prepared? {
                // A cache file given as the template is only ever verified.
                _ if explicit => "kfm: the prepared cache verifies",
                kfm::template::Prepared::Built => "kfm: built the prepared cache",
                kfm::template::Prepared::Reused => {
                    "kfm: reused the prepared cache: it is current and verifies (--force rebuilds it)"
                }
            };
            let path = kfm::template::cache_path(&spec, &options)
                .map_err(template_error)?
                .unwrap_or_else(|| std::path::PathBuf::from(&template.template));
            // The path first: a closed standard output ends kfm quietly, before
            // any message.
            crate::out::print(&format!("{}\n", path.display()))?;
            crate::out::eprint_line(said);
            Ok(())
        }
        TemplateCommand::Clean { dry_run } => clean(dry_run),
        TemplateCommand::Export {
            template,
            identity,
            expression,
            out,
            report,
        } => {
            let format = kfm::MeshFormat::from_path(&out).ok_or_else(|| {
                CliError::input(anyhow::anyhow!(
                    "{}: the output must end in .glb or .obj",
                    out.display()
                ))
            })?;
            let mut outputs = vec![out.clone()];
            if format == kfm::MeshFormat::Obj {
                // Without a photo an OBJ has no side files, but list them anyway
                // should that change.
                outputs.extend(kfm::regen::obj_side_files(&out, None));
            }
            outputs.extend(report.iter().cloned());
            let outputs: Vec<&std::path::Path> = outputs.iter().map(|p| p.as_path()).collect();
            super::guard_outputs(
                &[],
                &template,
                &outputs,
                "give --out and --report other names",
            )?;
            super::clean_output_dirs(outputs.iter().copied());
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
            let mesh = kfm::regen::FaceMesh::try_from_template(&db, identity, expression)
                .map_err(CliError::failure)?;
            let files = match format {
                kfm::MeshFormat::Glb => vec![(
                    out.clone(),
                    kfm::regen::glb_bytes(&mesh, None).map_err(CliError::failure)?,
                )],
                kfm::MeshFormat::Obj => {
                    kfm::regen::obj_files(&out, &mesh, None).map_err(CliError::failure)?
                }
            };
            // The mesh and its report are replaced together or not at all.
            let mut tx = kfm::io::Transaction::new(kfm::regen::Durability::Sync);
            for (path, bytes) in &files {
                tx.stage_bytes(path, bytes).map_err(CliError::failure)?;
            }
            if let Some(report) = report {
                let r = ExportReport {
                    template: db.name(),
                    identity,
                    identity_name: &db.identity_names()[identity],
                    expression,
                    expression_name: &db.expression_names()[expression],
                    landmark_vertices: db.landmark_vertices(),
                };
                tx.stage_bytes(&report, super::to_json_line(&r)?.as_bytes())
                    .map_err(CliError::failure)?;
            }
            tx.commit().map_err(CliError::failure)?;
            Ok(())
        }
    }
}

/// Whether `name` in the cache's `sub` folder is a file kfm made there.
fn is_kfm_cache_file(sub: &str, name: &str) -> bool {
    match sub {
        "templates" => std::path::Path::new(name)
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e == "kfmt" || e == "kfmb" || e == kfm::fit::model_cache::EXTENSION),
        "wheels" => name.starts_with("anny-") && name.ends_with(".whl"),
        "locks" => name.ends_with(".lock"),
        _ => false,
    }
}

/// `kfm template clean [--dry-run]`: removes kfm's prepared templates,
/// downloaded wheels and unused locks from the cache directory (and the
/// temporary files of killed builds), printing each with its size.
fn clean(dry_run: bool) -> CliResult<()> {
    let cache = LoadOptions::from_env().cache_dir;
    let mut text = String::new();
    let mut total = 0u64;
    let mut count = 0usize;
    for sub in ["templates", "wheels", "locks"] {
        let dir = cache.join(sub);
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        let mut files: Vec<(std::path::PathBuf, u64)> = entries
            .filter_map(Result::ok)
            .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
            .filter(|e| is_kfm_cache_file(sub, &e.file_name().to_string_lossy()))
            .map(|e| (e.path(), e.metadata().map_or(0, |m| m.len())))
            .collect();
        files.sort();
        for (path, size) in files {
            // A lock another kfm process holds stays: it is building that cache.
            let _held = if sub == "locks" {
                match kfm::io::LockFile::try_acquire(&path) {
                    Ok(Some(lock)) => Some(lock),
                    _ => {
                        text.push_str(&format!("in use, kept: {}\n", path.display()));
                        continue;
                    }
                }
            } else {
                None
            };
            if !dry_run {
                std::fs::remove_file(&path).map_err(|e| {
                    CliError::failure(anyhow::anyhow!("{}: cannot remove: {e}", path.display()))
                })?;
            }
            text.push_str(&format!(
                "{} {} ({})\n",
                if dry_run { "would remove" } else { "removed" },
                path.display(),
                megabytes(size)
            ));
            total += size;
            count += 1;
        }
        if !dry_run {
            // Temporary files of killed builds and downloads (never a live one).
            kfm::io::clean_stale_temps(&dir, std::time::Duration::ZERO);
        }
    }
    text.push_str(&format!(
        "{} {count} files, {} in {}\n",
        if dry_run { "would remove" } else { "removed" },
        megabytes(total),
        cache.display()
    ));
    crate::out::print(&text)
}

fn megabytes(bytes: u64) -> String {
    format!("{:.1} MB", bytes as f64 / 1e6)
}
