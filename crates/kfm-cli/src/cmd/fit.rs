//! `kfm fit`: every face of one file or of a batch, to meshes and reports,
//! or (without `--out`/`--out-dir`) to reports only.
//!
//! The faces are processed in input order, in chunks: the files of a chunk
//! are read (and their photos opened) in parallel, then its faces are fitted
//! and written in parallel, then their report lines and messages are emitted
//! in order. So memory stays bounded on any number of inputs, and JSON Lines
//! output follows the input order.

pub(crate) mod inputs;
mod summary;

use crate::args::FitArgs;
use crate::error::{CliError, CliResult, EXIT_FAILURE};
use crate::progress::Bar;
use anyhow::anyhow;
use inputs::{Doc, Inputs, StdinDocs};
use kfm::dlm::{Coordinates, FaceInfo, Faces, ReadOptions};
use kfm::regen::{Durability, Photo};
use kfm::template::TemplateDb;
use kfm::{FaceSource, FitOptions, FitOutputs, Fitter, MeshFormat, Method, OutputError};
use rayon::prelude::*;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use summary::Summary;

/// Faces fitted per chunk and thread.
const FACES_PER_THREAD: usize = 32;
/// Files read per chunk and thread (photos decoded at once: fewer).
const FILES_PER_THREAD: usize = 16;

pub fn run(args: &FitArgs) -> CliResult<ExitCode> {
    let options = fit_options(args)?;
    let plan = Plan::new(args)?;
    match args.jobs {
        Some(0) => Err(CliError::input(anyhow!("--jobs 0: give at least 1"))),
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(super::capped_jobs(n))
            .build()
            .map_err(|e| CliError::failure(anyhow!("--jobs {n}: cannot start the threads: {e}")))?
            .install(|| plan.run(&options)),
        None => plan.run(&options),
    }
}

/// Where the meshes go.
#[derive(Debug)]
enum Mode {
    /// `--out FILE` (`<stem>_<n>` beside it for face n of several).
    Single { out: PathBuf, format: MeshFormat },
    /// `--out-dir DIR`.
    Dir { dir: PathBuf, format: MeshFormat },
    /// No mesh: pose and weights only.
    Bare,
}

/// Where the reports go when they are lines.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Lines {
    Stdout,
    File(PathBuf),
}

/// Everything decided before the first face.
struct Plan<'a> {
    args: &'a FitArgs,
    mode: Mode,
    lines: Option<Lines>,
    inputs: Inputs,
    /// Per input file, what its outputs are named after ([`inputs::output_names`]).
    output_names: Vec<Option<String>>,
    read: ReadOptions,
    photo: Option<Arc<Photo>>,
    /// The template's files and kfm's cache, which no output may replace.
    protected: kfm::io::OutputGuard,
    durability: Durability,
    /// ARKit's units, when `--morph-targets arkit` asks for them.
    arkit: Option<kfm::arkit::ArkitUnits>,
}

/// One face to fit, or what a document gave instead.
enum Item {
    Face(Box<Task>),
    Skipped(Arc<DocInfo>, kfm::dlm::SkippedFace),
    Failed(Failed),
}

/// A face or document that could not be fitted.
struct Failed {
    /// The report's `input`.
    input: PathBuf,
    /// Its document in a stream.
    document: Option<usize>,
    /// The face, when the document was read.
    face: Option<(Arc<DocInfo>, FaceInfo)>,
    error: CliError,
}

/// What the faces of one document share.
struct DocInfo {
    input: PathBuf,
    origin: PathBuf,
    stem: String,
    document: Option<usize>,
    format: kfm::dlm::Format,
    normalised: bool,
    photo: Option<Arc<Photo>>,
    photo_path: Option<PathBuf>,
}

/// One face and where its outputs go.
struct Task {
    doc: Arc<DocInfo>,
    info: FaceInfo,
    landmarks: kfm::dlm::Landmarks,
    mesh: Option<PathBuf>,
    report: Option<PathBuf>,
    preview: Option<PathBuf>,
}

/// How one face ended.
enum Outcome {
    Done {
        fit: Box<kfm::Fit>,
        line: Option<String>,
    },
    Damaged,
    Failed(CliError),
    /// `--reject-non-faces` and a verdict that is not "face": nothing written.
    Rejected(CliError),
}

impl<'a> Plan<'a> {
    fn new(args: &'a FitArgs) -> CliResult<Self> {
        let input_err = |m: String| Err(CliError::input(anyhow!(m)));
        let inputs = Inputs::collect(&args.landmarks)?;
        let output_names = match &inputs {
            Inputs::Files(files) => inputs::output_names(files),
            Inputs::Stdin => Vec::new(),
        };
        let files = match &inputs {
            Inputs::Files(f) => f.len(),
            Inputs::Stdin => 1,
        };
        let stdin = matches!(inputs, Inputs::Stdin);
        let mode = match (&args.out, &args.out_dir) {
            (Some(out), _) => {
                if args.format.is_some() {
                    return input_err(
                        "--format is for --out-dir batches: with --out the extension (.glb or .obj) says the format".into(),
                    );
                }
                if files != 1 {
                    return input_err(format!(
                        "--out takes one landmark file ({files} given): use --out-dir DIR for a batch, or --jsonl for reports only"
                    ));
                }
                let format = MeshFormat::from_path(out).ok_or_else(|| {
                    CliError::input(anyhow!(
                        "{}: the output must end in .glb or .obj",
                        out.display()
                    ))
                })?;
                Mode::Single {
                    out: out.clone(),
                    format,
                }
            }
            (None, Some(dir)) => {
                if stdin {
                    return input_err(
                        "--landmarks - with --out-dir: outputs are named after input files; give --out FILE, or --jsonl for reports".into(),
                    );
                }
                Mode::Dir {
                    dir: dir.clone(),
                    format: args.format.unwrap_or(MeshFormat::Glb),
                }
            }
            (None, None) => {
                if args.format.is_some() {
                    return input_err(
                        "--format needs --out-dir (no mesh is written without --out or --out-dir)"
                            .into(),
                    );
                }
                Mode::Bare
            }
        };
        let report_is_stdout = args.report.as_deref() == Some(Path::new("-"));
        if args.jsonl.is_some() && args.report.is_some() {
            return input_err("give --jsonl or --report, not both".into());
        }
        let lines = match (&args.jsonl, &args.report, &mode) {
            (Some(p), _, _) if p.as_os_str() == "-" => Some(Lines::Stdout),
            (Some(p), _, _) => Some(Lines::File(p.clone())),
            (None, _, _) if report_is_stdout => Some(Lines::Stdout),
            (None, None, Mode::Bare) => Some(Lines::Stdout),
            _ => None,
        };
        for (flag, given) in [
            ("--report FILE", args.report.is_some() && !report_is_stdout),
            ("--preview", args.preview.is_some()),
            ("--image", args.image.is_some()),
        ] {
            if given && files != 1 {
                return input_err(format!(
                    "{flag} takes one landmark file ({files} given): use --jsonl, --preview-dir or --images for a batch"
                ));
            }
        }
        if args.image_size.is_some() && (args.image.is_some() || args.images.is_some()) {
            return input_err(
                "--image-size: the photo (--image, --images) gives the size already".into(),
            );
        }
        // An output folder that is an input folder would mix outputs with
        // inputs (a second run would fit its own reports): refused once.
        let folders = Inputs::folders(&args.landmarks);
        let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
            (Ok(a), Ok(b)) => a == b,
            _ => false,
        };
        for (flag, dir) in [
            ("--out-dir", args.out_dir.as_deref()),
            ("--preview-dir", args.preview_dir.as_deref()),
        ] {
            let Some(dir) = dir else { continue };
            if let Some(folder) = folders.iter().find(|f| same(f, dir)) {
                return input_err(format!(
                    "{flag} {}: that is the folder of the landmark files ({}); its outputs would mix with the inputs: give another folder",
                    dir.display(),
                    folder.display()
                ));
            }
            if let Some(images) = args.images.as_deref().filter(|i| same(i, dir)) {
                return input_err(format!(
                    "{flag} {}: that is the --images folder ({}): give another folder",
                    dir.display(),
                    images.display()
                ));
            }
        }
        if let Some(images) = &args.images {
            if !images.is_dir() {
                return input_err(format!("--images {}: not a directory", images.display()));
            }
        }
        let photo = args
            .image
            .as_deref()
            .map(|p| Photo::open(p).map(Arc::new).map_err(CliError::input))
            .transpose()?;
        let read = ReadOptions::default()
            .with_image_size(args.image_size)
            .with_coordinates(if args.pixels {
                Coordinates::Pixels
            } else {
                Coordinates::Auto
            });
        let protected = super::template::protected(&args.template)?;
        let durability = if files == 1 && !stdin && !matches!(mode, Mode::Dir { .. }) {
            Durability::Sync
        } else {
            // A batch skips fsync: at ~11 ms a file it would dominate the
            // per-face cost, and the rename still guarantees that no reader
            // ever sees a partial file.
            Durability::NoSync
        };
        Ok(Self {
            args,
            mode,
            lines,
            inputs,
            output_names,
            read,
            photo,
            protected,
            durability,
            arkit: super::arkit_units(&args.template, &args.morph_targets)?,
        })
    }

    /// Fits every face; the exit code says whether some failed.
    fn run(&self, options: &FitOptions) -> CliResult<ExitCode> {
        for dir in [self.mode_dir(), self.args.preview_dir.as_deref()]
            .into_iter()
            .flatten()
        {
            std::fs::create_dir_all(dir).map_err(|e| {
                CliError::failure(anyhow!(
                    "{}: cannot create the output directory: {e}",
                    dir.display()
                ))
            })?;
            kfm::io::clean_stale_temps(dir, kfm::io::STALE_AGE);
        }
        super::clean_output_dirs(self.single_outputs());
        match &self.lines {
            Some(Lines::File(path)) => {
                self.guard(&[path.as_path()], None)?;
                let mut result = None;
                let written = kfm::io::write_atomically(path, Durability::Sync, |w| {
                    let r = self.faces(
                        options,
                        &mut |line: &str| {
                            w.write_all(line.as_bytes())
                                .and_then(|()| w.write_all(b"\n"))
                                .map_err(|e| CliError::failure(anyhow!("{}: {e}", path.display())))
                        },
                        &mut || Ok(()),
                    );
                    let ok = r.is_ok();
                    result = Some(r);
                    if ok {
                        Ok(())
                    } else {
                        Err(std::io::Error::other("the run failed; nothing written"))
                    }
                });
                match (result, written) {
                    // The run's own error first: it is why nothing was written.
                    (Some(Err(e)), _) => Err(e),
                    (Some(Ok(_)), Err(e)) | (None, Err(e)) => Err(CliError::failure(e)),
                    (Some(Ok(code)), Ok(())) => Ok(code),
                    (None, Ok(())) => Err(CliError::failure(anyhow!(
                        "{}: not written",
                        path.display()
                    ))),
                }
            }
            Some(Lines::Stdout) => {
                let mut out = crate::out::Stdout::lock();
                let out = std::cell::RefCell::new(&mut out);
                self.faces(
                    options,
                    &mut |line| out.borrow_mut().line(line),
                    &mut || out.borrow_mut().flush(),
                )
            }
            None => self.faces(options, &mut |_| Ok(()), &mut || Ok(())),
        }
    }

    /// The outputs named as files (`--out`, `--report`, `--preview`,
    /// `--jsonl`): a run killed while writing one leaves its temporary file
    /// beside it, so their folders are cleaned of stale ones, as the
    /// `--out-dir` and `--preview-dir` folders are.
    fn single_outputs(&self) -> impl Iterator<Item = &Path> {
        let out = match &self.mode {
            Mode::Single { out, .. } => Some(out.as_path()),
            _ => None,
        };
        let jsonl = match &self.lines {
            Some(Lines::File(path)) => Some(path.as_path()),
            _ => None,
        };
        [
            out,
            self.args.report.as_deref(),
            self.args.preview.as_deref(),
            jsonl,
        ]
        .into_iter()
        .flatten()
    }

    /// The files whose outputs are named after their whole file name, since
    /// another file of the batch has the same stem.
    fn renamed(&self) -> Vec<String> {
        let Inputs::Files(files) = &self.inputs else {
            return Vec::new();
        };
        files
            .iter()
            .zip(&self.output_names)
            .filter(|(p, name)| name.as_deref() != p.file_stem().and_then(|s| s.to_str()))
            .filter_map(|(_, name)| name.clone())
            .collect()
    }

    fn mode_dir(&self) -> Option<&Path> {
        match &self.mode {
            Mode::Dir { dir, .. } => Some(dir),
            _ => None,
        }
    }

    /// Refuses `outputs` when one is an input (landmark file, photo, template) or another output.
    fn guard(&self, outputs: &[&Path], doc: Option<&DocInfo>) -> CliResult<()> {
        let mut guard = self.protected.clone().with_hint(match self.mode {
            Mode::Dir { .. } => "use another --out-dir",
            _ => "give --out, --report, --jsonl and --preview other names",
        });
        if let Inputs::Files(files) = &self.inputs {
            if files.len() == 1 {
                guard.inputs(files.iter().map(PathBuf::as_path));
            }
        }
        guard.inputs(self.args.image.as_deref());
        if let Some(doc) = doc {
            if doc.document.is_none() && doc.input.as_os_str() != "-" {
                guard.input(&doc.input);
            }
            guard.inputs(doc.photo_path.as_deref());
        }
        guard
            .outputs(outputs.iter().copied())
            .map_err(CliError::input)?;
        Ok(())
    }

    /// Reads, fits and writes every face, in chunks; `line` takes each report
    /// line (when reports are lines), `flush` ends each chunk.
    fn faces(
        &self,
        options: &FitOptions,
        line: &mut dyn FnMut(&str) -> CliResult<()>,
        flush: &mut dyn FnMut() -> CliResult<()>,
    ) -> CliResult<ExitCode> {
        let threads = rayon::current_num_threads().max(1);
        let files_per_chunk = threads
            * if self.args.images.is_some() {
                2
            } else {
                FILES_PER_THREAD
            };
        let faces_per_chunk = threads * FACES_PER_THREAD;
        let mut docs: Box<dyn Iterator<Item = CliResult<Doc>>> = match &self.inputs {
            Inputs::Files(files) => Box::new(
                files
                    .iter()
                    .zip(&self.output_names)
                    .map(|(p, name)| Doc::file(p, name.as_deref())),
            ),
            Inputs::Stdin => {
                let mut stdin = StdinDocs::new();
                Box::new(std::iter::from_fn(move || stdin.next_doc().transpose()))
            }
        };
        let file_count = match &self.inputs {
            Inputs::Files(f) => f.len(),
            Inputs::Stdin => 0,
        };
        let bar = Bar::faces(self.args.quiet, file_count as u64);
        let mut summary = Summary::default();
        summary.renamed = self.renamed();
        let mut claimed: HashMap<PathBuf, String> = HashMap::new();
        let mut fitter: Option<(Arc<TemplateDb>, Fitter)> = None;
        let mut repaired = false;
        let mut first = true;
        let mut files_seen = 0usize;
        let mut faces_seen = 0usize;
        loop {
            let chunk: Vec<CliResult<Doc>> = docs.by_ref().take(files_per_chunk).collect();
            if chunk.is_empty() {
                break;
            }
            let complete = first && chunk.len() < files_per_chunk;
            files_seen += chunk.len();
            let items: Vec<Item> = chunk
                .into_par_iter()
                .map(|doc| self.read(doc))
                .collect::<Vec<_>>()
                .into_iter()
                .flatten()
                .collect();
            let mut items = self.claim(items, &mut claimed)?;
            // One face of one file, not a batch: its failure is the command's.
            let alone =
                complete && file_count <= 1 && items.len() == 1 && self.mode_dir().is_none();
            first = false;
            faces_seen += items.iter().filter(|i| matches!(i, Item::Face(_))).count();
            bar.set_length((faces_seen + file_count.saturating_sub(files_seen)) as u64);
            if alone {
                if let Some(Item::Failed(_)) = items.first() {
                    let Some(Item::Failed(f)) = items.pop() else {
                        unreachable!()
                    };
                    return Err(f.error);
                }
            }
            for part in items.chunks(faces_per_chunk) {
                let mut outcomes =
                    self.fit_part(part, options, &mut fitter, &mut repaired, &bar)?;
                if alone {
                    if let Some(Some(Outcome::Failed(_) | Outcome::Rejected(_))) = outcomes.first()
                    {
                        let Some(Some(Outcome::Failed(e) | Outcome::Rejected(e))) = outcomes.pop()
                        else {
                            unreachable!()
                        };
                        return Err(e);
                    }
                }
                let mut captions = Vec::new();
                for (item, outcome) in part.iter().zip(outcomes) {
                    self.emit(item, outcome, &bar, &mut summary, line, &mut captions)?;
                }
                flush()?;
                for caption in &captions {
                    bar.println(caption);
                }
            }
        }
        bar.finish();
        let batch = self.mode_dir().is_some()
            || summary.fitted + summary.failed + summary.skipped > 1
            || summary.failed > 0;
        if batch && !self.args.quiet {
            let into = match &self.mode {
                Mode::Dir { dir, .. } => format!(" into {}", dir.display()),
                _ => String::new(),
            };
            for l in summary.lines(&into) {
                crate::out::eprint_line(&l);
            }
        }
        Ok(if summary.failed > 0 {
            ExitCode::from(EXIT_FAILURE)
        } else {
            ExitCode::SUCCESS
        })
    }

    /// Fits and writes the faces of `part` in parallel (loading the template
    /// before the first face; on a damaged one, repairing it once and fitting
    /// the spoiled faces again).
    fn fit_part(
        &self,
        part: &[Item],
        options: &FitOptions,
        fitter: &mut Option<(Arc<TemplateDb>, Fitter)>,
        repaired: &mut bool,
        bar: &Bar,
    ) -> CliResult<Vec<Option<Outcome>>> {
        let has_faces = part.iter().any(|i| matches!(i, Item::Face(_)));
        if has_faces && fitter.is_none() {
            let db = Arc::new(super::template::load_quietly(
                &self.args.template,
                self.args.quiet,
            )?);
            let f = new_fitter(&db, options)?;
            *fitter = Some((db, f));
        }
        let mut outcomes: Vec<Option<Outcome>> = {
            let (db, f) = match &*fitter {
                Some((db, f)) => (Some(db), Some(f)),
                None => (None, None),
            };
            part.par_iter()
                .map(|item| match (item, db, f) {
                    (Item::Face(task), Some(_), Some(f)) => {
                        let o = self.one(task, f);
                        bar.inc(1);
                        Some(o)
                    }
                    _ => None,
                })
                .collect()
        };
        if outcomes.iter().any(|o| matches!(o, Some(Outcome::Damaged))) {
            // A damaged template: verify it, rebuild an automatic cache,
            // and fit the faces it spoiled once more.
            if !*repaired {
                *repaired = true;
                drop(fitter.take());
                let db = Arc::new(super::template::repair(&self.args.template)?);
                let f = new_fitter(&db, options)?;
                *fitter = Some((db, f));
            }
            if let Some((_, f)) = &*fitter {
                for (item, o) in part.iter().zip(outcomes.iter_mut()) {
                    if let (Item::Face(task), Some(Outcome::Damaged)) = (item, &o) {
                        *o = Some(match self.one(task, f) {
                            Outcome::Damaged => Outcome::Failed(CliError::failure(anyhow!(
                                "{}: the regenerated mesh has non-finite vertex positions after the template was rebuilt",
                                task.doc.origin.display()
                            ))),
                            other => other,
                        });
                    }
                }
            }
        }
        Ok(outcomes)
    }

    /// Reads one document: its faces with their outputs named and guarded.
    fn read(&self, doc: CliResult<Doc>) -> Vec<Item> {
        let doc = match doc {
            Ok(d) => d,
            Err(error) => {
                return vec![Item::Failed(Failed {
                    input: PathBuf::from("-"),
                    document: None,
                    face: None,
                    error,
                })];
            }
        };
        match self.read_faces(&doc) {
            Ok(items) => items,
            Err(error) => vec![Item::Failed(Failed {
                input: doc.input.clone(),
                document: doc.document,
                face: None,
                error,
            })],
        }
    }

    fn read_faces(&self, doc: &Doc) -> CliResult<Vec<Item>> {
        let (photo, photo_path) = match (&self.photo, &self.args.images) {
            (Some(p), _) => (Some(Arc::clone(p)), self.args.image.clone()),
            (None, Some(dir)) => {
                let path = ["png", "jpg", "jpeg", "PNG", "JPG", "JPEG"]
                    .iter()
                    .map(|ext| dir.join(format!("{}.{ext}", doc.stem)))
                    .find(|p| p.is_file())
                    .ok_or_else(|| {
                        CliError::input(anyhow!(
                            "{}: no photo {}/{}.png, .jpg or .jpeg (--images)",
                            doc.origin.display(),
                            dir.display(),
                            doc.stem
                        ))
                    })?;
                (
                    Some(Arc::new(Photo::open(&path).map_err(CliError::input)?)),
                    Some(path),
                )
            }
            (None, None) => (None, None),
        };
        let read = match &photo {
            Some(p) => self.read.with_image_size(Some(kfm::dlm::ImageSize {
                width: p.width(),
                height: p.height(),
            })),
            None => self.read,
        };
        let faces: Faces = match &doc.bytes {
            Some(bytes) => kfm::dlm::parse_faces(bytes, &doc.origin, &read),
            None => kfm::dlm::read_faces(&doc.origin, &read),
        }
        .map_err(CliError::input)?;
        let listed = faces.faces.len() + faces.skipped.len();
        let numbered = listed > 1 && self.args.face.is_none();
        let info = Arc::new(DocInfo {
            input: doc.input.clone(),
            origin: doc.origin.clone(),
            stem: doc.name.clone(),
            document: doc.document,
            format: faces.format,
            normalised: faces.normalised,
            photo,
            photo_path,
        });
        let named = matches!(self.mode, Mode::Single { .. })
            || (self.args.report.is_some() && self.lines.is_none())
            || self.args.preview.is_some();
        if named && doc.document.is_some_and(|d| d > 0) {
            return Err(CliError::input(anyhow!(
                "{}: standard input holds several documents: outputs named by --out, --report or --preview need one; use --jsonl (or --report -)",
                doc.origin.display()
            )));
        }
        let chosen: Vec<kfm::dlm::Face> = match self.args.face {
            Some(n) => vec![faces.get(n).map_err(CliError::input)?.clone()],
            None => {
                if faces.is_empty() {
                    let Faces { path, skipped, .. } = faces;
                    return Err(CliError::input(kfm::dlm::InputError::NoFaces {
                        path,
                        skipped: skipped.len(),
                        reason: skipped.first().map(|s| s.reason.clone()),
                    }));
                }
                faces.faces.clone()
            }
        };
        let mut items: Vec<(usize, Item)> = Vec::new();
        if self.args.face.is_none() {
            for s in &faces.skipped {
                items.push((s.info.index, Item::Skipped(Arc::clone(&info), s.clone())));
            }
        }
        for face in chosen {
            let index = face.info.index;
            let face_info = face.info.clone();
            let item = match self.task(&info, face, numbered) {
                Ok(task) => Item::Face(Box::new(task)),
                Err(error) => Item::Failed(Failed {
                    input: info.input.clone(),
                    document: info.document,
                    face: Some((Arc::clone(&info), face_info)),
                    error,
                }),
            };
            items.push((index, item));
        }
        items.sort_by_key(|(i, _)| *i);
        Ok(items.into_iter().map(|(_, i)| i).collect())
    }

    /// Names and guards the outputs of one face.
    fn task(&self, doc: &Arc<DocInfo>, face: kfm::dlm::Face, numbered: bool) -> CliResult<Task> {
        let n = face.info.index;
        let name = |stem: &str| {
            if numbered {
                format!("{stem}_{n}")
            } else {
                stem.to_owned()
            }
        };
        let beside = |path: &Path| -> PathBuf {
            if !numbered {
                return path.to_path_buf();
            }
            let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("face");
            let file = match path.extension().and_then(|e| e.to_str()) {
                Some(ext) => format!("{stem}_{n}.{ext}"),
                None => format!("{stem}_{n}"),
            };
            path.with_file_name(file)
        };
        let (mesh, base) = match &self.mode {
            Mode::Single { out, .. } => {
                let mesh = beside(out);
                let base = mesh
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or("face")
                    .to_owned();
                (Some(mesh), base)
            }
            Mode::Dir { dir, format } => {
                let base = name(&doc.stem);
                (
                    Some(dir.join(format!("{base}.{}", format.extension()))),
                    base,
                )
            }
            Mode::Bare => (None, name(&doc.stem)),
        };
        let report = match (&self.lines, &self.args.report, &self.mode, &mesh) {
            (Some(_), _, _, _) => None,
            (None, Some(r), _, _) => Some(beside(r)),
            (None, None, Mode::Dir { dir, .. }, _) => Some(dir.join(format!("{base}.json"))),
            (None, None, _, Some(m)) => Some(m.with_extension("json")),
            (None, None, _, None) => None,
        };
        let preview = match (&self.args.preview, &self.args.preview_dir) {
            (Some(p), _) => Some(beside(p)),
            (None, Some(d)) => Some(d.join(format!("{base}.png"))),
            (None, None) => None,
        };
        if let (Some(photo), Some(size)) = (&doc.photo, face.landmarks.image_size()) {
            // The landmarks are pixels of one picture; texturing from another
            // would put the face in the wrong place.
            if (photo.width(), photo.height()) != (size.width, size.height) {
                return Err(CliError::input(anyhow!(
                    "{}: the photo is {}×{} but {} gives landmarks on a {}×{} image",
                    doc.photo_path.as_deref().unwrap_or(&doc.origin).display(),
                    photo.width(),
                    photo.height(),
                    doc.origin.display(),
                    size.width,
                    size.height
                )));
            }
        }
        let mut outputs: Vec<PathBuf> = Vec::new();
        if let Some(m) = &mesh {
            outputs.push(m.clone());
            if self.format() == MeshFormat::Obj {
                outputs.extend(kfm::regen::obj_side_files(
                    m,
                    doc.photo.as_deref().map(Photo::format),
                ));
            }
        }
        outputs.extend(report.iter().cloned());
        outputs.extend(preview.iter().cloned());
        let refs: Vec<&Path> = outputs.iter().map(PathBuf::as_path).collect();
        self.guard(&refs, Some(doc))?;
        Ok(Task {
            doc: Arc::clone(doc),
            info: face.info,
            landmarks: face.landmarks,
            mesh,
            report,
            preview,
        })
    }

    fn format(&self) -> MeshFormat {
        match &self.mode {
            Mode::Single { format, .. } | Mode::Dir { format, .. } => *format,
            Mode::Bare => MeshFormat::Glb,
        }
    }

    /// Claims every output of the chunk's faces, in input order: a second
    /// face writing a file already claimed fails (it would overwrite it).
    fn claim(
        &self,
        items: Vec<Item>,
        claimed: &mut HashMap<PathBuf, String>,
    ) -> CliResult<Vec<Item>> {
        let mut out = Vec::with_capacity(items.len());
        for item in items {
            let Item::Face(task) = item else {
                out.push(item);
                continue;
            };
            let who = format!("{} face {}", task.doc.origin.display(), task.info.index);
            let mut files: Vec<&PathBuf> = task
                .mesh
                .iter()
                .chain(&task.report)
                .chain(&task.preview)
                .collect();
            files.dedup();
            let clash = files.iter().find_map(|f| {
                claimed
                    .get(&kfm::io::file_key(f))
                    .map(|other| (f.to_path_buf(), other.clone()))
            });
            if let Some((file, other)) = clash {
                out.push(Item::Failed(Failed {
                    input: task.doc.input.clone(),
                    document: task.doc.document,
                    face: Some((Arc::clone(&task.doc), task.info.clone())),
                    error: CliError::input(anyhow!(
                        "{other} and {who} would both write {}: rename one",
                        file.display()
                    )),
                }));
                continue;
            }
            for f in files {
                claimed.insert(kfm::io::file_key(f), who.clone());
            }
            out.push(Item::Face(task));
        }
        Ok(out)
    }

    /// Fits and writes one face.
    fn one(&self, task: &Task, fitter: &Fitter) -> Outcome {
        let mut fit = match fitter.fit(&task.landmarks) {
            Ok(f) => f,
            Err(e) => return Outcome::Failed(fit_error(&task.doc.origin, e)),
        };
        if let Some(photo) = task.doc.photo.as_deref() {
            kfm::verdict::check_photo(&mut fit, &task.landmarks, photo);
        }
        if self.args.reject_non_faces {
            if let Some(verdict) = kfm::fit::verdict::face_likeness(&fit).filter(|v| !v.is_face()) {
                let why = kfm::fit::warnings(&fit)
                    .into_iter()
                    .find(|w| {
                        w.starts_with(kfm::fit::verdict::NOT_A_FACE_WARNING)
                            || w.starts_with(kfm::fit::verdict::NOT_THIS_PHOTO_WARNING)
                    })
                    .unwrap_or(&verdict.verdict)
                    .to_owned();
                return Outcome::Rejected(CliError::failure(anyhow!(
                    "{}: face {}: {}, rejected (--reject-non-faces): {why}",
                    task.doc.origin.display(),
                    task.info.index,
                    verdict.verdict
                )));
            }
        }
        let landmarks = task.landmarks.to_arrays();
        let outputs = FitOutputs {
            input: &task.doc.input,
            source: Some(FaceSource {
                format: task.doc.format,
                normalised: task.doc.normalised,
                document: task.doc.document,
                face: &task.info,
            }),
            mesh: task.mesh.as_deref(),
            format: self.format(),
            report: task.report.as_deref(),
            preview: task.preview.as_deref().map(|p| (p, &landmarks[..])),
            photo: task.doc.photo.as_deref(),
            durability: self.durability,
            morph_targets: morph_target_set(self.arkit.as_ref()),
            bake_pose: self.args.bake_pose,
            glb_layout: self.args.glb_layout,
            guard: Some(&self.protected),
        };
        match kfm::write_fit(&*fitter.face_model(), &fit, &outputs) {
            Ok(written) => Outcome::Done {
                fit: Box::new(fit),
                line: written.report,
            },
            Err(OutputError::NonFinite { .. }) => Outcome::Damaged,
            Err(e) => Outcome::Failed(CliError::failure(e)),
        }
    }

    /// Emits one item's line and messages, and counts it.
    fn emit(
        &self,
        item: &Item,
        outcome: Option<Outcome>,
        bar: &Bar,
        summary: &mut Summary,
        line: &mut dyn FnMut(&str) -> CliResult<()>,
        captions: &mut Vec<String>,
    ) -> CliResult<()> {
        let lines = self.lines.is_some();
        let error_line = |input: &Path,
                          document: Option<usize>,
                          face: Option<(&DocInfo, &FaceInfo)>,
                          key: &str,
                          message: &str| {
            let mut v = serde_json::json!({ "input": input });
            if let Some((doc, info)) = face {
                v["source"] = serde_json::to_value(FaceSource {
                    format: doc.format,
                    normalised: doc.normalised,
                    document: doc.document,
                    face: info,
                })
                .unwrap_or_default();
            } else if let Some(d) = document {
                v["source"] = serde_json::json!({ "document": d });
            }
            v[key] = serde_json::Value::from(message);
            v.to_string()
        };
        let rejected = matches!(outcome, Some(Outcome::Rejected(_)));
        match (item, outcome) {
            (Item::Face(task), Some(Outcome::Done { fit, line: report })) => {
                summary.add(&fit);
                // Printed even with --quiet, as every warning is.
                for w in kfm::fit::warnings(&fit) {
                    bar.println(&format!(
                        "kfm: warning: {}: face {}: {w}",
                        task.doc.origin.display(),
                        task.info.index
                    ));
                }
                if let Some(report) = report {
                    line(&report)?;
                }
                let shown = task.mesh.as_ref().or(task.report.as_ref());
                if let (Some(shown), false) = (shown, self.args.quiet || self.mode_dir().is_some())
                {
                    let text = format!(
                        "{}: {}, {:.2} ms",
                        shown.display(),
                        kfm::caption(&fit),
                        fit.timings_ms.total
                    );
                    if self.lines == Some(Lines::Stdout) {
                        // To stderr once the lines are flushed: a closed
                        // standard output then ends kfm before any caption.
                        captions.push(text);
                    } else {
                        crate::out::print(&format!("{text}\n"))?;
                    }
                }
            }
            (Item::Face(task), Some(Outcome::Failed(e) | Outcome::Rejected(e))) => {
                summary.failed += 1;
                if rejected {
                    summary.rejected.push(format!(
                        "{} face {}",
                        task.doc.origin.display(),
                        task.info.index
                    ));
                }
                bar.println(&format!("kfm: failed: {e}"));
                if lines {
                    line(&error_line(
                        &task.doc.input,
                        task.doc.document,
                        Some((&task.doc, &task.info)),
                        "error",
                        &e.to_string(),
                    ))?;
                }
            }
            (Item::Face(_), _) => {}
            (Item::Skipped(doc, s), _) => {
                summary.skipped += 1;
                if !self.args.quiet {
                    bar.println(&format!(
                        "kfm: skipped: {}: face {}{}: {}",
                        doc.origin.display(),
                        s.info.index,
                        s.info
                            .line
                            .map(|l| format!(" (line {l})"))
                            .unwrap_or_default(),
                        s.reason
                    ));
                }
                if lines {
                    line(&error_line(
                        &doc.input,
                        doc.document,
                        Some((doc, &s.info)),
                        "skipped",
                        &s.reason,
                    ))?;
                }
            }
            (Item::Failed(f), _) => {
                summary.failed += 1;
                bar.println(&format!("kfm: failed: {}", f.error));
                if lines {
                    let face = f.face.as_ref().map(|(d, i)| (&**d, i));
                    line(&error_line(
                        &f.input,
                        f.document,
                        face,
                        "error",
                        &f.error.to_string(),
                    ))?;
                }
            }
        }
        Ok(())
    }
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
            Method::PsksPrior(o) => Method::PsksRefine(o.psks),
            Method::ThreeDmm(_) | Method::Bilinear(_) => {
                return Err(CliError::input(anyhow!(
                    "--refine is the PSKS refinement (--method psks-refine), not an option of --method {}",
                    args.method
                )));
            }
        };
    }
    prior_options(args, &mut method)?;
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

/// `--jaw` (psks-prior, 3dmm, bilinear), `--focal-length` and
/// `--principal-point` (psks-prior).
fn prior_options(args: &FitArgs, method: &mut Method) -> CliResult<()> {
    if let Some(jaw) = &args.jaw {
        let Some(slot) = method.jaw_mut() else {
            return Err(CliError::input(anyhow!(
                "--jaw is an option of --method psks-prior, 3dmm and bilinear, not of --method {}",
                args.method
            )));
        };
        *slot = jaw
            .parse()
            .map_err(|e| CliError::input(anyhow!("--jaw {jaw}: {e}")))?;
    }
    if let Some(f) = &args.focal_length {
        psks_prior_options(args, method, "--focal-length")?.focal_length = f
            .parse()
            .map_err(|e| CliError::input(anyhow!("--focal-length {f}: {e}")))?;
    }
    if let Some(p) = &args.principal_point {
        psks_prior_options(args, method, "--principal-point")?.principal_point = p
            .parse()
            .map_err(|e| CliError::input(anyhow!("--principal-point {p}: {e}")))?;
    }
    Ok(())
}

/// The psks-prior options that `flag` sets, or the error that `flag` is not
/// an option of the method asked for.
fn psks_prior_options<'m>(
    args: &FitArgs,
    method: &'m mut Method,
    flag: &str,
) -> CliResult<&'m mut kfm::fit::method::psks_prior::PsksPriorOptions> {
    method.psks_prior_options_mut().ok_or_else(|| {
        CliError::input(anyhow!(
            "{flag} is an option of --method psks-prior, not of --method {}",
            args.method
        ))
    })
}

fn new_fitter(db: &Arc<TemplateDb>, options: &FitOptions) -> CliResult<Fitter> {
    Fitter::new(Arc::clone(db), options).map_err(CliError::failure)
}

fn fit_error(input: &Path, e: kfm::FitError) -> CliError {
    CliError::input(anyhow!("{}: {e}", input.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    fn plan_outputs(args: &[&str]) -> Vec<PathBuf> {
        let cli = crate::args::Cli::try_parse_from(args).unwrap();
        let crate::args::Command::Fit(args) = cli.command else {
            unreachable!("a fit command")
        };
        let plan = Plan::new(&args).unwrap();
        plan.single_outputs().map(Path::to_path_buf).collect()
    }

    #[test]
    fn the_folders_of_single_outputs_are_cleaned() {
        let face = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/astronaut.json");
        let outputs = plan_outputs(&[
            "kfm",
            "fit",
            "--landmarks",
            face,
            "--out",
            "a/face.glb",
            "--report",
            "b/r.json",
            "--preview",
            "c/p.png",
        ]);
        assert_eq!(
            outputs,
            [
                PathBuf::from("a/face.glb"),
                PathBuf::from("b/r.json"),
                PathBuf::from("c/p.png")
            ]
        );
        let outputs = plan_outputs(&["kfm", "fit", "--landmarks", face, "--jsonl", "d/p.jsonl"]);
        assert_eq!(outputs, [PathBuf::from("d/p.jsonl")]);
    }
}
