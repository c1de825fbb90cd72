//! `kfm track`: one face through the frames of a video (landmarks per
//! frame) into an animated glb and a per-frame JSONL report.
//!
//! Inputs: a JSONL file (`kfm::track::input`: one landmark set per line in
//! any JSON form kfm reads, with an optional `"t"` (seconds) or `"frame"`
//! (index); a line with no landmarks, e.g. `{"t": 1.2, "landmarks": null}`,
//! is a frame without a face; a key twice is an input error), a directory of landmark files (one frame each, in name order), or an
//! OpenFace 2.0 CSV (its `timestamp`, else `frame`; rows with `success` 0 and
//! missing frame numbers are frames without a face). Frames without a face
//! are bridged, never fatal. The times are checked before anything is
//! fitted; the glb's keyframes are seconds after the first frame (the
//! report's `time_origin`), the report's `t` the input's times.

use crate::args::TrackArgs;
use crate::error::{CliError, CliResult};
use crate::progress::Bar;
use anyhow::anyhow;
use kfm::dlm::{Coordinates, ReadOptions};
use kfm::track::input::frame_time;
use kfm::track::{Frame, Smoother, TrackOptions, Tracker};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The frames of the input and the number of entries that had no usable face.
struct Input {
    frames: Vec<Frame>,
    files: Vec<PathBuf>,
    skipped: Vec<String>,
}

fn read_options(args: &TrackArgs) -> ReadOptions {
    ReadOptions {
        coordinates: if args.pixels {
            Coordinates::Pixels
        } else {
            Coordinates::Auto
        },
        image_size: args.image_size,
    }
}

fn read_jsonl(path: &Path, args: &TrackArgs) -> CliResult<Input> {
    let text =
        kfm::io::read_to_string_bounded(path, kfm::track::input::MAX_TAKE_BYTES, "a JSONL take")
            .map_err(|e| match &e {
                kfm::io::IoError::Read { source, .. }
                    if source.kind() != std::io::ErrorKind::NotFound =>
                {
                    CliError::failure(e)
                }
                _ => CliError::input(e),
            })?;
    let take = kfm::track::input::parse_jsonl(&text, path, &read_options(args), args.fps)
        .map_err(CliError::input)?;
    Ok(Input {
        frames: take.frames,
        files: vec![path.to_path_buf()],
        skipped: take.skipped,
    })
}

fn read_dir(dir: &Path, args: &TrackArgs) -> CliResult<Input> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| CliError::input(anyhow!("{}: {e}", dir.display())))?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.is_file())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| !n.starts_with('.'))
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(CliError::input(anyhow!(
            "{}: the directory holds no landmark files",
            dir.display()
        )));
    }
    let options = read_options(args);
    let mut skipped = Vec::new();
    let frames = files
        .iter()
        .enumerate()
        .map(|(k, file)| {
            let landmarks = match kfm::dlm::read_faces(file, &options) {
                Ok(f) => f.faces.into_iter().next().map(|f| f.landmarks),
                Err(e) => {
                    skipped.push(e.to_string());
                    None
                }
            };
            Frame {
                time: k as f64 / args.fps,
                landmarks,
            }
        })
        .collect();
    Ok(Input {
        frames,
        files,
        skipped,
    })
}

/// A listed row of a file: position, time hint, frame hint, landmarks.
type Row = (usize, Option<f64>, Option<u64>, Option<kfm::dlm::Landmarks>);

/// Any other file: every face of it (e.g. an OpenFace CSV, one row per frame).
fn read_file(path: &Path, args: &TrackArgs) -> CliResult<Input> {
    let faces = kfm::dlm::read_faces(path, &read_options(args)).map_err(CliError::input)?;
    // (position, time hint, frame hint, landmarks) of every listed row.
    // One face: OpenFace's first face_id (files without ids: every row).
    let first_id = faces
        .faces
        .iter()
        .map(|f| &f.info)
        .chain(faces.skipped.iter().map(|s| &s.info))
        .min_by_key(|i| i.index)
        .and_then(|i| i.face_id);
    let mut rows: Vec<Row> = faces
        .faces
        .into_iter()
        .map(|f| (f.info, Some(f.landmarks)))
        .chain(faces.skipped.into_iter().map(|s| (s.info, None)))
        .filter(|(info, _)| info.face_id == first_id)
        .map(|(i, l)| (i.index, i.timestamp, i.frame, l))
        .collect();
    rows.sort_by_key(|r| r.0);
    // One row per frame: a repeated frame number keeps its first row.
    rows.dedup_by(|b, a| a.2.is_some() && a.2 == b.2);
    let mut frames: Vec<Frame> = Vec::with_capacity(rows.len());
    let mut last_frame: Option<u64> = None;
    for (pos, t, frame, landmarks) in rows {
        // Frame numbers that the file skips are frames without a face.
        if let (Some(prev), Some(f)) = (last_frame, frame) {
            for missing in prev + 1..f {
                frames.push(Frame {
                    time: frame_time(None, Some((missing - 1) as f64), frames.len(), args.fps),
                    landmarks: None,
                });
            }
        }
        last_frame = frame.or(last_frame);
        let time = frame_time(t, frame.map(|f| f.saturating_sub(1) as f64), pos, args.fps);
        frames.push(Frame { time, landmarks });
    }
    Ok(Input {
        frames,
        files: vec![path.to_path_buf()],
        skipped: Vec::new(),
    })
}

fn read_input(args: &TrackArgs) -> CliResult<Input> {
    let path = &args.landmarks;
    if path.is_dir() {
        return read_dir(path, args);
    }
    let jsonl = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("jsonl") || e.eq_ignore_ascii_case("ndjson"));
    let mut input = if jsonl {
        read_jsonl(path, args)?
    } else {
        read_file(path, args)?
    };
    // Times must increase: equal or falling times (a file without hints
    // mixing both) are an input error naming the entry.
    if let Some(k) = (1..input.frames.len()).find(|&k| {
        input.frames[k].time <= input.frames[k - 1].time || !input.frames[k].time.is_finite()
    }) {
        return Err(CliError::input(anyhow!(
            "{}: frame {k} is at {} s, not after frame {} ({} s): give increasing \"t\" or \"frame\" values",
            path.display(),
            input.frames[k].time,
            k - 1,
            input.frames[k - 1].time
        )));
    }
    if input.frames.is_empty() {
        return Err(CliError::input(anyhow!("{}: no frames", path.display())));
    }
    // The glb's keyframes are f32 seconds after the first frame: checked
    // here, before the fitting, not when the glb is written.
    let times: Vec<f64> = input.frames.iter().map(|f| f.time).collect();
    kfm::track::animation::keyframe_times(&times)
        .map_err(|e| CliError::input(anyhow!("{}: {e}", path.display())))?;
    input.files.dedup();
    Ok(input)
}

fn tracker(args: &TrackArgs, db: Arc<kfm::template::TemplateDb>) -> CliResult<Tracker> {
    let mut method = kfm::track::fit_method();
    if let (Some(jaw), Some(o)) = (&args.jaw, method.psks_prior_options_mut()) {
        o.jaw = jaw
            .parse()
            .map_err(|e| CliError::input(anyhow!("--jaw {jaw}: {e}")))?;
    }
    let fitter = kfm::Fitter::new(db, &kfm::FitOptions::from(method)).map_err(CliError::failure)?;
    let smoother: Smoother = args
        .smoother
        .parse()
        .map_err(|e: String| CliError::input(anyhow!("--smoother: {e}")))?;
    if args.identity_frames == 0 || args.identity_candidates == 0 {
        return Err(CliError::input(anyhow!(
            "--identity-frames {} --identity-candidates {}: give at least 1 of each",
            args.identity_frames,
            args.identity_candidates
        )));
    }
    let options = TrackOptions {
        smoother,
        smoothing: args.smoothing,
        identity_frames: args.identity_frames,
        identity_candidates: args.identity_candidates,
        ..TrackOptions::default()
    };
    Tracker::new(fitter, &options).map_err(|e| match e {
        kfm::track::TrackError::InvalidOptions(_) => CliError::input(anyhow!("--smoothing: {e}")),
        other => CliError::failure(other),
    })
}

fn report_lines(take: &kfm::Take) -> CliResult<Vec<u8>> {
    let [tracked, missing, outlier, failed] = take.counts();
    let mut out = Vec::new();
    let mut line = |v: &Value| -> CliResult<()> {
        serde_json::to_writer(&mut out, v).map_err(CliError::failure)?;
        out.push(b'\n');
        Ok(())
    };
    line(&json!({
        "kind": "take",
        "template": take.template,
        "frames": take.frames.len(),
        "time_origin": take.time_origin(),
        "tracked": tracked,
        "missing": missing,
        "outliers": outlier,
        "failed": failed,
        "identity_frames": take.identity_frames,
        "best_frame": take.best_frame,
        "identity_weights": take.identity_weights,
        "expression_names": take.expression_names,
        "timings_ms": take.timings_ms,
    }))?;
    for f in &take.frames {
        line(&json!({
            "kind": "frame",
            "frame": f.index,
            "t": f.time,
            "status": f.status,
            "pose": f.pose,
            "camera": f.camera,
            "expression_weights": f.expression_weights,
            "nme": f.nme,
            "raw_pose": f.raw_pose,
            "raw_nme": f.raw_nme,
        }))?;
    }
    Ok(out)
}

pub fn run(args: &TrackArgs) -> CliResult<std::process::ExitCode> {
    if !(args.fps > 0.0 && args.fps.is_finite()) {
        return Err(CliError::input(anyhow!(
            "--fps {}: give a positive frame rate",
            args.fps
        )));
    }
    let is_glb = args
        .out
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("glb"));
    if !is_glb {
        return Err(CliError::input(anyhow!(
            "--out {}: the take is written as an animated glb: give a .glb path",
            args.out.display()
        )));
    }
    let input = read_input(args)?;
    let mut outputs: Vec<&Path> = vec![&args.out];
    if let Some(r) = &args.report {
        outputs.push(r);
    }
    let inputs: Vec<&Path> = input.files.iter().map(PathBuf::as_path).collect();
    super::guard_outputs(
        &inputs,
        &args.template,
        &outputs,
        "choose another --out or --report",
    )?;
    let arkit = super::arkit_units(&args.template, &args.morph_targets)?;
    let db = Arc::new(super::template::load_quietly(&args.template, args.quiet)?);
    let tracker = tracker(args, db)?;
    let bar = if args.quiet { None } else { Some(Bar::new()) };
    if let Some(b) = &bar {
        b.start(&format!("tracking {} frames", input.frames.len()), 0);
    }
    let take = tracker.track(&input.frames).map_err(|e| match e {
        kfm::track::TrackError::NoFace | kfm::track::TrackError::InvalidOptions(_) => {
            CliError::input(anyhow!("{}: {e}", args.landmarks.display()))
        }
        other => CliError::failure(anyhow!("{}: {other}", args.landmarks.display())),
    })?;
    if let Some(b) = &bar {
        b.finish();
    }
    let model = tracker.fitter().face_model();
    let (mesh, animation) = match &arkit {
        Some(units) => units.animate(&take, &*model, true),
        None => kfm::track::animation::to_gltf(&take, &*model, true),
    }
    .map_err(|e| CliError::failure(anyhow!("{}: {e}", args.out.display())))?;
    let glb = kfm::regen::animated_glb_with(&mesh, &animation, args.glb_layout)
        .map(kfm::regen::Glb::into_vec)
        .map_err(|e| CliError::failure(anyhow!("{}: {e}", args.out.display())))?;
    super::clean_output_dirs(outputs.iter().copied());
    let mut tx = kfm::io::Transaction::new(kfm::io::Durability::Sync);
    let stage = |tx: &mut kfm::io::Transaction, path: &Path, bytes: &[u8]| {
        tx.stage_bytes(path, bytes)
            .map_err(|e| CliError::failure(anyhow!("{}: {e}", path.display())))
    };
    stage(&mut tx, &args.out, &glb)?;
    if let Some(r) = &args.report {
        stage(&mut tx, r, &report_lines(&take)?)?;
    }
    tx.commit().map_err(CliError::failure)?;
    if !args.quiet {
        let [tracked, missing, outlier, failed] = take.counts();
        crate::out::eprint_line(&format!(
            "kfm: {} frames ({tracked} tracked, {missing} without a face, {outlier} outliers, {failed} failed; identity from frames {:?}) in {:.0} ms → {}",
            take.frames.len(),
            take.identity_frames,
            take.timings_ms.total,
            args.out.display()
        ));
        for s in input.skipped.iter().take(5) {
            crate::out::eprint_line(&format!("kfm: skipped (bridged): {s}"));
        }
        if input.skipped.len() > 5 {
            crate::out::eprint_line(&format!(
                "kfm: … and {} more skipped entries",
                input.skipped.len() - 5
            ));
        }
    }
    Ok(std::process::ExitCode::SUCCESS)
}
