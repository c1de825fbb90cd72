//! `kfm eval compare`: every method on the same faces, as the paper's Tables
//! 2 and 3 — Kendall error (kfm's, full Procrustes in 2D, and the paper's
//! Eq. 15 on its nose-frame DLM) and NME per
//! expression group and pose group, and the time per fit beside the paper's
//! seconds.
//!
//! Faces: (a) synthetic ground truth from the template itself — the models
//! are built without identities `0..held_out`, the faces are those identities
//! wearing every kind of template expression (random, seeded), |yaw| ≤ 60°,
//! |pitch|, |roll| ≤ 30°, 1.5 % IOD noise, fixed jaw vertices (the baselines
//! were tuned on identities 130–149, see crate `kfm-baselines`: not these);
//! (b) with `--holdout N`, the first N faces of the hold-out benchmark
//! (`holdout::Generator`, seed `--seed`, fixed jaw: new anny identities and
//! ARKit-unit expressions outside the template, half in perspective) fitted
//! by models of the whole template, the pose error after each method's frame
//! offset (`holdout::metrics`, calibrated on 20 frontal faces);
//! (c) with `--real DIR`, every landmark file in DIR (no ground truth: the
//! pose group is the fitted |yaw|, the expression group `real`).
//!
//! Expression groups (the paper's JAFFE columns), by the default template's
//! expression names: Normal = neutral, eyes closed; Happy = smile, grin,
//! dimpler; Surprise = mouth stretch, brow raiser, lip funneler; Annoy =
//! anger, brow lower, sadness, chin raiser, lip puckerer; the rest `other`.
//! A hold-out face's group is that of its strongest face unit: Happy =
//! mouthSmile, cheekSquint, mouthDimple; Surprise = browInnerUp,
//! browOuterUp, eyeWide, jawOpen, mouthStretch, mouthFunnel; Annoy =
//! browDown, mouthFrown, noseSneer, mouthPress, mouthPucker, mouthShrug;
//! Normal = eyeBlink; the rest `other`.
//! Pose groups: |yaw| ≤ 20° and > 20° (the paper's LFW1/Helen1 and LFW2/Helen2).

use crate::args::CompareArgs;
use crate::error::{CliError, CliResult};
use anyhow::anyhow;
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Instant;

/// The paper's Table 2 (seconds per face: JAFFE, LFW, Helen) per method name.
fn paper_seconds(method: &str) -> Option<[f64; 3]> {
    match method {
        "3dmm" => Some([89.0, 85.0, 103.0]),
        "bilinear" => Some([45.0, 52.0, 72.0]),
        "psks" => Some([21.0, 27.0, 33.0]),
        _ => None,
    }
}

/// The paper's Table 3 (Annoy, Happy, Surprise, Normal, LFW1, LFW2, Helen1, Helen2).
fn paper_kendall(method: &str) -> Option<[f64; 8]> {
    match method {
        "3dmm" => Some([
            0.1581, 0.1421, 0.1682, 0.1365, 0.1456, 0.1521, 0.1418, 0.1513,
        ]),
        "bilinear" => Some([
            0.1311, 0.1315, 0.1365, 0.1228, 0.1387, 0.1408, 0.1350, 0.1377,
        ]),
        "psks" => Some([
            0.1205, 0.1218, 0.1266, 0.1160, 0.1269, 0.1218, 0.1193, 0.1188,
        ]),
        _ => None,
    }
}

/// The expression group of a template expression name (see the module docs).
fn expression_group(name: &str) -> &'static str {
    match name {
        "neutral" | "eyes closed" => "Normal",
        "smile" | "grin" | "dimpler" => "Happy",
        "mouth stretch" | "brow raiser" | "lip funneler" => "Surprise",
        "anger" | "brow lower" | "sadness" | "chin raiser" | "lip puckerer" => "Annoy",
        _ => "other",
    }
}

/// The expression group of a hold-out face: that of its strongest face
/// unit (see the module docs).
fn unit_group(recipe: &holdout::Recipe) -> &'static str {
    let strongest = recipe
        .expression_names()
        .into_iter()
        .max_by(|a, b| a.1.total_cmp(&b.1));
    let Some((unit, _)) = strongest else {
        return "Normal";
    };
    let unit = unit.trim_end_matches("Left").trim_end_matches("Right");
    match unit {
        "mouthSmile" | "cheekSquint" | "mouthDimple" => "Happy",
        "browInnerUp" | "browOuterUp" | "eyeWide" | "jawOpen" | "mouthStretch" | "mouthFunnel" => {
            "Surprise"
        }
        "browDown" | "mouthFrown" | "noseSneer" | "mouthPress" | "mouthPucker"
        | "mouthShrugLower" | "mouthShrugUpper" => "Annoy",
        "eyeBlink" => "Normal",
        _ => "other",
    }
}

/// Frontal faces that calibrate each method's frame offset on the hold-out set.
const HOLDOUT_CALIBRATION: usize = 20;

fn pose_group(yaw_deg: f64) -> &'static str {
    if yaw_deg.abs() <= 20.0 {
        "|yaw| ≤ 20°"
    } else {
        "|yaw| > 20°"
    }
}

/// The mean Kendall error, mean NME and (synthetic) median pose error of a group.
#[derive(Debug, Clone, serde::Serialize)]
struct Cell {
    faces: usize,
    /// kfm's Kendall error (full Procrustes distance in 2D).
    kendall_error: f64,
    /// The paper's Eq. 15 on its own DLM (nose-frame, Eqs. 11–14).
    kendall_error_paper: f64,
    nme: f64,
    pose_error_deg: Option<f64>,
}

#[derive(Debug, Default)]
struct Acc {
    kendall: Vec<f64>,
    paper: Vec<f64>,
    nme: Vec<f64>,
    pose: Vec<f64>,
}

impl Acc {
    fn cell(&self) -> Cell {
        let n = self.kendall.len().max(1) as f64;
        let mut pose = self.pose.clone();
        pose.sort_by(f64::total_cmp);
        Cell {
            faces: self.kendall.len(),
            kendall_error: self.kendall.iter().sum::<f64>() / n,
            kendall_error_paper: self.paper.iter().sum::<f64>() / n,
            nme: self.nme.iter().sum::<f64>() / n,
            pose_error_deg: pose.get(pose.len() / 2).copied(),
        }
    }
}

/// One method's rows.
#[derive(Debug, serde::Serialize)]
struct MethodReport {
    method: String,
    /// Per data set (`synthetic`, `real`) and group.
    groups: BTreeMap<String, BTreeMap<String, Cell>>,
    /// Mean wall-clock time per fit on this machine, milliseconds.
    ms_per_fit: f64,
    /// The paper's Table 2, seconds per face (JAFFE, LFW, Helen).
    paper_seconds: Option<[f64; 3]>,
    /// The paper's Table 3 (Annoy, Happy, Surprise, Normal, LFW1, LFW2, Helen1, Helen2).
    paper_kendall: Option<[f64; 8]>,
}

#[derive(Debug, serde::Serialize)]
struct Report {
    template: String,
    synthetic_faces: usize,
    holdout_faces: usize,
    real_faces: usize,
    seed: u64,
    methods: Vec<MethodReport>,
}

/// Most synthetic faces per run.
const MAX_FACES: usize = 100_000;

pub fn run(args: &CompareArgs) -> CliResult<()> {
    if args.faces == 0 || args.faces > MAX_FACES {
        return Err(CliError::input(anyhow!(
            "--faces {}: give 1 to {MAX_FACES}",
            args.faces
        )));
    }
    let methods = parse_methods(&args.methods)?;
    let real = match &args.real {
        None => Vec::new(),
        Some(dir) => read_folder(dir)?,
    };
    if args.holdout > super::eval::MAX_HOLDOUT_FACES {
        return Err(CliError::input(anyhow!(
            "--holdout {}: give 0 to {}",
            args.holdout,
            super::eval::MAX_HOLDOUT_FACES
        )));
    }
    let db = Arc::new(super::template::load(&args.template)?);
    let (holdout_faces, calibration) = if args.holdout > 0 {
        let generator = super::eval::holdout_generator(&args.template, args.seed)?;
        (
            generator.faces(args.holdout).map_err(CliError::failure)?,
            generator
                .calibration_faces(HOLDOUT_CALIBRATION)
                .map_err(CliError::failure)?,
        )
    } else {
        (Vec::new(), Vec::new())
    };
    let held = args.held_out;
    if held == 0 || held >= db.identity_count() {
        return Err(CliError::input(anyhow!(
            "--held-out {held}: give 1 to {} for a template of {} identities",
            db.identity_count().saturating_sub(1),
            db.identity_count()
        )));
    }
    let options = kfm::psks::eval::SyntheticEvalOptions {
        faces: args.faces,
        noise_iod: 0.015,
        max_yaw_deg: 60.0,
        max_pitch_deg: 30.0,
        max_roll_deg: 30.0,
        seed: args.seed,
        ..Default::default()
    };
    let truth = kfm::psks::eval::ground_truth_faces(&db, 0..held, &options);
    let train = Arc::new(
        kfm::psks::eval::identity_subset(&db, held..db.identity_count())
            .map_err(CliError::failure)?,
    );
    let names = db.expression_names().to_vec();
    let bar = crate::progress::Bar::new();
    let mut reports = Vec::new();
    for method in methods {
        let name = method.name().to_owned();
        let fitter = kfm::Fitter::new(Arc::clone(&train), &method.clone().into())
            .map_err(CliError::failure)?;
        let n_fits = truth.len() + real.len() + holdout_faces.len();
        bar.start(&format!("fitting with {name}"), n_fits as u64);
        let mut groups: BTreeMap<String, BTreeMap<String, Acc>> = BTreeMap::new();
        let mut seconds = 0.0;
        let mut add = |set: &str, group: &str, k: [f64; 2], n: f64, p: Option<f64>| {
            let acc = groups
                .entry(set.to_owned())
                .or_default()
                .entry(group.to_owned())
                .or_default();
            acc.kendall.push(k[0]);
            acc.paper.push(k[1]);
            acc.nme.push(n);
            acc.pose.extend(p);
        };
        for face in &truth {
            let landmarks =
                kfm::dlm::Landmarks::try_from_points(&face.landmarks).map_err(CliError::failure)?;
            let t = Instant::now();
            let fit = fitter
                .fit(&landmarks)
                .map_err(|e| CliError::failure(anyhow!("{name}: synthetic face: {e}")))?;
            seconds += t.elapsed().as_secs_f64();
            let err = kfm::model::rotation_angle_between(&fit.camera.rotation, &face.rotation)
                .to_degrees();
            let (yaw, _, _) = kfm::model::yaw_pitch_roll(&face.rotation);
            let paper = paper_kendall_error(&landmarks, &fit.fitted_landmarks)
                .map_err(|e| CliError::failure(anyhow!("{name}: synthetic face: {e}")))?;
            for group in [
                "all",
                expression_group(&names[face.expression]),
                pose_group(yaw.to_degrees()),
            ] {
                add(
                    "synthetic",
                    group,
                    [fit.kendall_error, paper],
                    fit.nme,
                    Some(err),
                );
            }
            bar.inc(1);
        }
        if !holdout_faces.is_empty() {
            use holdout::{Jaw, metrics, run};
            let whole = kfm::Fitter::new(Arc::clone(&db), &method.clone().into())
                .map_err(CliError::failure)?;
            let failed =
                |e: holdout::HoldoutError| CliError::failure(anyhow!("{name}: hold-out {e}"));
            let cal = calibration
                .iter()
                .map(|f| run::estimate(&whole, f, Jaw::Fixed))
                .collect::<Result<Vec<_>, _>>()
                .map_err(failed)?;
            let offset =
                metrics::FrameOffset::calibrate(calibration.iter().zip(&cal)).map_err(failed)?;
            for face in &holdout_faces {
                let input = face.landmarks(Jaw::Fixed);
                let t = Instant::now();
                let (fit, estimate) =
                    run::fit_and_estimate(&whole, face.index, input, None).map_err(failed)?;
                seconds += t.elapsed().as_secs_f64();
                let score = metrics::score(face, Jaw::Fixed, &estimate, &offset).map_err(failed)?;
                let paper = paper_kendall_error(input, &fit.fitted_landmarks)
                    .map_err(|e| CliError::failure(anyhow!("{name}: hold-out face: {e}")))?;
                for group in [
                    "all",
                    unit_group(&face.scene.recipe),
                    pose_group(face.yaw_deg()),
                ] {
                    add(
                        "holdout",
                        group,
                        [fit.kendall_error, paper],
                        fit.nme,
                        Some(score.pose_deg),
                    );
                }
                bar.inc(1);
            }
        }
        for (path, landmarks) in &real {
            let t = Instant::now();
            let fit = fitter
                .fit(landmarks)
                .map_err(|e| CliError::input(anyhow!("{}: {name}: {e}", path.display())))?;
            seconds += t.elapsed().as_secs_f64();
            let paper = paper_kendall_error(landmarks, &fit.fitted_landmarks)
                .map_err(|e| CliError::input(anyhow!("{}: {name}: {e}", path.display())))?;
            for group in ["all", pose_group(fit.pose.yaw_deg)] {
                add("real", group, [fit.kendall_error, paper], fit.nme, None);
            }
            bar.inc(1);
        }
        reports.push(MethodReport {
            paper_seconds: paper_seconds(&name),
            paper_kendall: paper_kendall(&name),
            method: name,
            groups: groups
                .into_iter()
                .map(|(set, g)| (set, g.into_iter().map(|(k, a)| (k, a.cell())).collect()))
                .collect(),
            ms_per_fit: seconds * 1e3 / n_fits.max(1) as f64,
        });
    }
    bar.finish();
    let report = Report {
        template: db.name().to_owned(),
        synthetic_faces: truth.len(),
        holdout_faces: holdout_faces.len(),
        real_faces: real.len(),
        seed: args.seed,
        methods: reports,
    };
    if args.json {
        crate::out::print(&super::to_json_line(&report)?)
    } else {
        crate::out::print(&markdown(&report))
    }
}

/// The methods of a `--methods A,B` list, with their default options.
pub(crate) fn parse_methods(list: &str) -> CliResult<Vec<kfm::Method>> {
    let mut methods = Vec::new();
    for name in list.split(',').map(str::trim).filter(|n| !n.is_empty()) {
        let method: kfm::Method = name
            .parse()
            .map_err(|e| CliError::input(anyhow!("--methods {list}: {e}")))?;
        methods.push(method);
    }
    if methods.is_empty() {
        return Err(CliError::input(anyhow!(
            "--methods: name at least one method"
        )));
    }
    Ok(methods)
}

/// The paper's Kendall error (Eq. 15 on its nose-frame DLMs, Eqs. 11–14)
/// between the input and the fitted landmarks.
fn paper_kendall_error(
    input: &kfm::dlm::Landmarks,
    fitted: &[[f64; 2]],
) -> Result<f64, kfm::dlm::DlmError> {
    use kfm::dlm::{Dlm2, DlmVariant};
    let points: Vec<_> = fitted
        .iter()
        .map(|p| kfm::kendall_core::Point::<2>::new(p[0], p[1]))
        .collect();
    let a = Dlm2::try_from_landmarks(input, DlmVariant::Paper)?;
    a.try_distance(&Dlm2::try_new(&points, DlmVariant::Paper)?)
}

/// The landmark files of a folder (`.json`, `.pts`), sorted by name.
fn read_folder(dir: &std::path::Path) -> CliResult<Vec<(std::path::PathBuf, kfm::dlm::Landmarks)>> {
    let entries = std::fs::read_dir(dir)
        .map_err(|e| CliError::input(anyhow!("--real {}: {e}", dir.display())))?;
    let mut paths: Vec<std::path::PathBuf> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            p.extension()
                .and_then(|x| x.to_str())
                .is_some_and(|x| x.eq_ignore_ascii_case("json") || x.eq_ignore_ascii_case("pts"))
        })
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(CliError::input(anyhow!(
            "--real {}: no .json or .pts landmark files",
            dir.display()
        )));
    }
    paths
        .into_iter()
        .map(|p| {
            kfm::dlm::read_landmarks(&p)
                .map(|l| (p.clone(), l))
                .map_err(|e| CliError::input(anyhow!("{}: {e}", p.display())))
        })
        .collect()
}

/// The group columns of the markdown tables.
const COLUMNS: [&str; 8] = [
    "Annoy",
    "Happy",
    "Surprise",
    "Normal",
    "other",
    "|yaw| ≤ 20°",
    "|yaw| > 20°",
    "all",
];

/// One markdown table: a row per method and data set, a cell per group
/// (`–` where the group is empty), `paper` an extra row per method.
fn group_table(
    s: &mut String,
    title: &str,
    r: &Report,
    cell: &dyn Fn(&Cell) -> String,
    paper: &dyn Fn(&MethodReport) -> Option<String>,
) {
    use std::fmt::Write as _;
    let _ = writeln!(s, "{title}\n");
    let header: Vec<_> = COLUMNS.iter().map(|c| holdout::markdown_cell(c)).collect();
    let _ = writeln!(s, "| method | data | {} |", header.join(" | "));
    let _ = writeln!(s, "|---|---|{}", "---|".repeat(COLUMNS.len()));
    for m in &r.methods {
        for (set, groups) in &m.groups {
            let cells: Vec<String> = COLUMNS
                .iter()
                .map(|c| groups.get(*c).map_or("–".to_owned(), cell))
                .collect();
            let _ = writeln!(s, "| {} | {set} | {} |", m.method, cells.join(" | "));
        }
        if let Some(row) = paper(m) {
            let _ = writeln!(s, "{row}");
        }
    }
    let _ = writeln!(s);
}

fn markdown(r: &Report) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let title = format!(
        "Kendall error (mean) per group — {} synthetic faces of {} (seed {}), {} hold-out, {} real",
        r.synthetic_faces, r.template, r.seed, r.holdout_faces, r.real_faces
    );
    let paper_row = |m: &MethodReport| {
        m.paper_kendall.map(|p| {
            let v: Vec<String> = p.iter().map(|x| format!("{x:.4}")).collect();
            format!(
                "| {} | paper (JAFFE A/H/S/N; LFW1/2; Helen1/2) | {} | {} | {} | {} | – | {} / {} | {} / {} | – |",
                m.method, v[0], v[1], v[2], v[3], v[4], v[6], v[5], v[7]
            )
        })
    };
    let none = |_: &MethodReport| None;
    group_table(
        &mut s,
        &title,
        r,
        &|g| format!("{:.4} ({})", g.kendall_error, g.faces),
        &paper_row,
    );
    group_table(
        &mut s,
        "The paper's Kendall error (Eq. 15 on its nose-frame DLM, mean) per group",
        r,
        &|g| format!("{:.4}", g.kendall_error_paper),
        &none,
    );
    group_table(
        &mut s,
        "NME (mean) and pose error (median; synthetic and hold-out) per group",
        r,
        &|g| match g.pose_error_deg {
            Some(p) => format!("{:.4} / {p:.2}°", g.nme),
            None => format!("{:.4}", g.nme),
        },
        &none,
    );
    let _ = writeln!(s, "Time per fit (Table 2)\n");
    let _ = writeln!(
        s,
        "| method | this machine, ms per fit | paper, s per face (JAFFE / LFW / Helen) |"
    );
    let _ = writeln!(s, "|---|---|---|");
    for m in &r.methods {
        let paper = m.paper_seconds.map_or("–".to_owned(), |p| {
            format!("{} / {} / {}", p[0], p[1], p[2])
        });
        let _ = writeln!(s, "| {} | {:.2} | {paper} |", m.method, m.ms_per_fit);
    }
    s
}
