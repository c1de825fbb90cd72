//! The ground-truth benchmark: fits of synthetic faces whose identity,
//! expression and pose are known.
//!
//! A synthetic database of `identities + held_out` identities is generated
//! (template::synthetic; identity streams are prefix-stable, so the first
//! `identities` form the template and the rest are faces the template has never
//! seen). Each test face is a held-out identity wearing a random expression,
//! posed at a random yaw ∈ ±`max_yaw_deg`, pitch ∈ ±`max_pitch_deg`, roll ∈
//! ±`max_roll_deg`, projected to pixels with a random scale (inter-ocular distance
//! 120–360 px) and translation, and perturbed by Gaussian noise of standard deviation
//! `noise_iod` × inter-ocular distance per coordinate. Every face is fitted once per
//! (search kind, DLM variant); the report gives pose error (the geodesic angle
//! between the true and the fitted head rotation, and per Euler angle), expression
//! top-1 (argmax β = the true expression), NME, Kendall error, and the mean 3D
//! vertex error of the regenerated mesh `Σ α_i β_e V_{i,e}` against the true mesh
//! (same head frame, no alignment) over the true outer inter-ocular distance.

use crate::details::PsksDetails;
use crate::fitter::Fitter;
use crate::options::{PsksOptions, SearchKind};
use dlm::DlmVariant;
use model::{FitError, head_rotation, rotation_angle_between, yaw_pitch_roll};
use nalgebra::Rotation3;
use std::fmt::Write as _;
use std::ops::Range;
use std::sync::Arc;
use template::TemplateDb;
use template::rng::SplitMix64;

/// The outer eye corners (the inter-ocular distance of the benchmark).
const R: usize = dlm::scheme::OUTER_EYE_RIGHT;
const L: usize = dlm::scheme::OUTER_EYE_LEFT;
use template::synthetic::SyntheticSpec;

/// The configuration of [`run_synthetic`]. The default is the paper's scale: a
/// 150 × 20 template, 20 held-out identities, 200 faces at 0.5 % IOD noise.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct SyntheticEvalOptions {
    /// Identities in the template.
    pub identities: usize,
    /// Further identities the test faces are made of (not in the template).
    pub held_out: usize,
    /// Expressions (the template's and the faces').
    pub expressions: usize,
    /// Approximate vertices per synthetic mesh (only the 68 landmarks matter here).
    pub vertices: usize,
    /// Number of test faces.
    pub faces: usize,
    /// Landmark noise, standard deviation per coordinate as a fraction of the
    /// inter-ocular distance (e.g. 0.005 = 0.5 %).
    pub noise_iod: f64,
    /// Seed of the database and of the faces.
    pub seed: u64,
    /// Largest |yaw| of a face, degrees.
    pub max_yaw_deg: f64,
    /// Largest |pitch|, degrees.
    pub max_pitch_deg: f64,
    /// Largest |roll|, degrees.
    pub max_roll_deg: f64,
    /// Search kinds to evaluate.
    pub searches: Vec<SearchKind>,
    /// DLM variants to evaluate.
    pub variants: Vec<DlmVariant>,
    /// The other fit options (search and dlm are set per row).
    pub fit: PsksOptions,
}

impl Default for SyntheticEvalOptions {
    fn default() -> Self {
        Self {
            identities: 150,
            held_out: 20,
            expressions: 20,
            vertices: 2000,
            faces: 200,
            noise_iod: 0.005,
            seed: 1,
            max_yaw_deg: 45.0,
            max_pitch_deg: 25.0,
            max_roll_deg: 30.0,
            searches: SearchKind::ALL.to_vec(),
            variants: DlmVariant::ALL.to_vec(),
            fit: PsksOptions::default(),
        }
    }
}

/// One synthetic face with its ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundTruthFace {
    /// Identity index in the full (generated) database.
    pub identity: usize,
    /// Expression index.
    pub expression: usize,
    /// True `R_head`.
    pub rotation: Rotation3<f64>,
    /// The 68 landmarks, pixels, with noise.
    pub landmarks: [[f64; 2]; 68],
    /// Inter-ocular distance of the clean projection, pixels.
    pub inter_ocular: f64,
}

/// Random ground-truth faces of identities `identities` of `db` (see the module docs).
///
/// # Panics
/// When `identities` is empty or outside the database.
#[must_use]
pub fn ground_truth_faces(
    db: &TemplateDb,
    identities: Range<usize>,
    options: &SyntheticEvalOptions,
) -> Vec<GroundTruthFace> {
    assert!(
        !identities.is_empty() && identities.end <= db.identity_count(),
        "bad identity range"
    );
    let mut rng = SplitMix64::new(options.seed ^ 0x005E_EDFA_CE0F_0001);
    (0..options.faces)
        .map(|_| {
            let identity = identities.start + rng.index(identities.len());
            let expression = rng.index(db.expression_count().min(options.expressions.max(1)));
            let yaw = rng
                .range(-options.max_yaw_deg, options.max_yaw_deg)
                .to_radians();
            let pitch = rng
                .range(-options.max_pitch_deg, options.max_pitch_deg)
                .to_radians();
            let roll = rng
                .range(-options.max_roll_deg, options.max_roll_deg)
                .to_radians();
            let rotation = head_rotation(yaw, pitch, roll);
            let x = db.landmarks(identity, expression);
            let r = rotation.matrix();
            let q = [
                [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
                [-r[(1, 0)], -r[(1, 1)], -r[(1, 2)]],
            ];
            let mut p = x.map(|x| [0, 1].map(|r| q[r][0] * x[0] + q[r][1] * x[1] + q[r][2] * x[2]));
            let iod3 = (0..3)
                .map(|c| (x[R][c] - x[L][c]).powi(2))
                .sum::<f64>()
                .sqrt();
            let scale = rng.range(120.0, 360.0) / iod3.max(1e-12);
            let t = [rng.range(200.0, 800.0), rng.range(200.0, 800.0)];
            for pt in &mut p {
                *pt = [scale * pt[0] + t[0], scale * pt[1] + t[1]];
            }
            let iod = (p[R][0] - p[L][0]).hypot(p[R][1] - p[L][1]);
            for pt in &mut p {
                pt[0] += options.noise_iod * iod * rng.normal();
                pt[1] += options.noise_iod * iod * rng.normal();
            }
            GroundTruthFace {
                identity,
                expression,
                rotation,
                landmarks: p,
                inter_ocular: iod,
            }
        })
        .collect()
}

/// The sub-database of identities `identities` (all expressions).
///
/// # Errors
/// [`FitError::InvalidOptions`] when the range is empty or outside `db`.
pub fn identity_subset(db: &TemplateDb, identities: Range<usize>) -> Result<TemplateDb, FitError> {
    if identities.is_empty() || identities.end > db.identity_count() {
        return Err(FitError::InvalidOptions(format!(
            "identities {identities:?} of a database of {}",
            db.identity_count()
        )));
    }
    let ne = db.expression_count();
    let mut positions = Vec::with_capacity(identities.len() * ne * db.vertex_count());
    for i in identities.clone() {
        for e in 0..ne {
            positions.extend_from_slice(db.vertices(i, e));
        }
    }
    TemplateDb::from_parts(
        format!("{}[{}..{}]", db.name(), identities.start, identities.end),
        db.source().to_owned(),
        db.identity_names()[identities].to_vec(),
        db.expression_names().to_vec(),
        db.triangles().to_vec(),
        db.uvs().map(<[_]>::to_vec),
        db.vertex_count(),
        positions,
        *db.landmark_vertices(),
    )
    .map_err(|e| FitError::InvalidOptions(format!("identity subset: {e}")))
}

/// The results of one (search kind, DLM variant).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EvalRow {
    /// Initial search.
    pub search: SearchKind,
    /// DLM variant.
    pub dlm: DlmVariant,
    /// Faces fitted.
    pub faces: usize,
    /// Faces whose fit returned an error.
    pub failures: usize,
    /// Median geodesic angle between true and fitted rotation, degrees.
    pub pose_error_median_deg: f64,
    /// 90th percentile of that angle, degrees.
    pub pose_error_p90_deg: f64,
    /// Median |yaw error|, degrees.
    pub yaw_error_median_deg: f64,
    /// Median |pitch error|, degrees.
    pub pitch_error_median_deg: f64,
    /// Median |roll error|, degrees.
    pub roll_error_median_deg: f64,
    /// Fraction of faces with argmax β = the true expression.
    pub expression_top1: f64,
    /// Median NME (outer inter-ocular).
    pub nme_median: f64,
    /// Median Kendall error, radians.
    pub kendall_error_median: f64,
    /// Median fit time, milliseconds.
    pub fit_ms_median: f64,
    /// Median number of accepted path steps.
    pub steps_median: f64,
    /// Median over faces of the mean 3D vertex error of the regenerated mesh,
    /// relative to the true inter-ocular distance.
    pub vertex_error_median: f64,
}

/// The report of [`run_synthetic`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EvalReport {
    /// The configuration.
    pub options: SyntheticEvalOptions,
    /// One row per (search kind, DLM variant).
    pub rows: Vec<EvalRow>,
}

fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let pos = q * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

fn angle_diff_deg(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d).to_degrees()
}

/// Runs the benchmark.
///
/// # Panics
/// When [`try_run_synthetic`] fails.
#[must_use]
pub fn run_synthetic(options: &SyntheticEvalOptions) -> EvalReport {
    match try_run_synthetic(options) {
        Ok(r) => r,
        Err(e) => panic!("run_synthetic: {e}"),
    }
}

/// Runs the benchmark.
///
/// # Errors
/// [`FitError::InvalidOptions`] for zero or too large sizes, a negative or
/// non-finite noise or pose range, or invalid fit options.
pub fn try_run_synthetic(options: &SyntheticEvalOptions) -> Result<EvalReport, FitError> {
    try_run_synthetic_with(options, &template::NoProgress)
}

/// [`try_run_synthetic`], reporting one progress stage per (search, DLM
/// variant) with one unit per face fitted.
///
/// # Errors
/// As [`try_run_synthetic`].
pub fn try_run_synthetic_with(
    options: &SyntheticEvalOptions,
    progress: &dyn template::Progress,
) -> Result<EvalReport, FitError> {
    let o = options;
    if o.identities == 0 || o.held_out == 0 || o.expressions == 0 || o.faces == 0 {
        return Err(FitError::InvalidOptions(
            "identities, held_out, expressions and faces must be ≥ 1".into(),
        ));
    }
    if !(o.noise_iod >= 0.0 && o.noise_iod.is_finite()) {
        return Err(FitError::InvalidOptions(
            "noise_iod must be finite and ≥ 0".into(),
        ));
    }
    for (name, max) in [
        ("max_yaw_deg", o.max_yaw_deg),
        ("max_pitch_deg", o.max_pitch_deg),
        ("max_roll_deg", o.max_roll_deg),
    ] {
        if !(max >= 0.0 && max.is_finite()) {
            return Err(FitError::InvalidOptions(format!(
                "{name} = {max} must be finite and ≥ 0"
            )));
        }
    }
    let total = o.identities.checked_add(o.held_out).ok_or_else(|| {
        FitError::InvalidOptions(format!(
            "{} + {} identities overflow",
            o.identities, o.held_out
        ))
    })?;
    progress.stage("generating the synthetic ground truth", 0);
    let spec = SyntheticSpec::new(total, o.expressions, o.seed).with_vertices(o.vertices);
    let full = template::synthetic::try_generate(&spec)
        .map_err(|e| FitError::InvalidOptions(format!("synthetic database: {e}")))?;
    let db = Arc::new(identity_subset(&full, 0..o.identities)?);
    let faces = ground_truth_faces(&full, o.identities..o.identities + o.held_out, o);
    let mut rows = Vec::new();
    for &search in &o.searches {
        for &variant in &o.variants {
            let fo = PsksOptions {
                search,
                dlm: variant,
                ..o.fit.clone()
            };
            let fitter = Fitter::try_new(Arc::clone(&db), &fo)?;
            progress.stage(
                &format!("fitting ({search}, {variant})"),
                faces.len() as u64,
            );
            rows.push(evaluate(&fitter, &full, &faces, search, variant, progress));
        }
    }
    Ok(EvalReport {
        options: o.clone(),
        rows,
    })
}

/// Fits every face and summarises.
fn evaluate(
    fitter: &Fitter,
    truth: &TemplateDb,
    faces: &[GroundTruthFace],
    search: SearchKind,
    dlm: DlmVariant,
    progress: &dyn template::Progress,
) -> EvalRow {
    let db = fitter.template();
    let (mut pose, mut yaw, mut pitch, mut roll) = (vec![], vec![], vec![], vec![]);
    let (mut nme, mut ke, mut ms, mut steps, mut vert) = (vec![], vec![], vec![], vec![], vec![]);
    let (mut hits, mut failures) = (0usize, 0usize);
    for f in faces {
        progress.advance(1);
        let Ok(fit) = fitter.fit_points(&f.landmarks) else {
            failures += 1;
            continue;
        };
        let rotation = fit.camera.rotation;
        pose.push(rotation_angle_between(&rotation, &f.rotation).to_degrees());
        let (ty, tp, tr) = yaw_pitch_roll(&f.rotation);
        let (fy, fp, fr) = yaw_pitch_roll(&rotation);
        yaw.push(angle_diff_deg(ty, fy));
        pitch.push(angle_diff_deg(tp, fp));
        roll.push(angle_diff_deg(tr, fr));
        let top =
            fit.expression_weights
                .iter()
                .enumerate()
                .fold(
                    (0, f64::NEG_INFINITY),
                    |b, (i, &x)| if x > b.1 { (i, x) } else { b },
                );
        hits += usize::from(top.0 == f.expression);
        nme.push(fit.nme);
        ke.push(fit.kendall_error);
        ms.push(fit.timings_ms.total);
        steps.push(PsksDetails::of(&fit).map_or(f64::NAN, |d| d.path.len() as f64));
        vert.push(vertex_error(
            db,
            &fit.identity_weights,
            &fit.expression_weights,
            truth,
            f,
        ));
    }
    let fitted = faces.len() - failures;
    EvalRow {
        search,
        dlm,
        faces: faces.len(),
        failures,
        pose_error_median_deg: quantile(pose.clone(), 0.5),
        pose_error_p90_deg: quantile(pose, 0.9),
        yaw_error_median_deg: quantile(yaw, 0.5),
        pitch_error_median_deg: quantile(pitch, 0.5),
        roll_error_median_deg: quantile(roll, 0.5),
        expression_top1: if fitted == 0 {
            0.0
        } else {
            hits as f64 / fitted as f64
        },
        nme_median: quantile(nme, 0.5),
        kendall_error_median: quantile(ke, 0.5),
        fit_ms_median: quantile(ms, 0.5),
        steps_median: quantile(steps, 0.5),
        vertex_error_median: quantile(vert, 0.5),
    }
}

/// Mean distance between the vertices of `Σ α_i β_e V_{i,e}` and the true mesh, over
/// the true 3D outer inter-ocular distance.
fn vertex_error(
    db: &TemplateDb,
    alpha: &[f64],
    beta: &[f64],
    truth: &TemplateDb,
    f: &GroundTruthFace,
) -> f64 {
    let mut mesh = vec![[0.0f64; 3]; db.vertex_count()];
    for (i, &a) in alpha.iter().enumerate() {
        for (e, &b) in beta.iter().enumerate() {
            if a * b != 0.0 {
                for (m, p) in mesh.iter_mut().zip(db.vertices(i, e)) {
                    for c in 0..3 {
                        m[c] += a * b * f64::from(p[c]);
                    }
                }
            }
        }
    }
    let lm = truth.landmarks(f.identity, f.expression);
    let iod = (0..3)
        .map(|c| (lm[R][c] - lm[L][c]).powi(2))
        .sum::<f64>()
        .sqrt();
    let true_mesh = truth.vertices(f.identity, f.expression);
    let sum: f64 = mesh
        .iter()
        .zip(true_mesh)
        .map(|(m, t)| {
            (0..3)
                .map(|c| (m[c] - f64::from(t[c])).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .sum();
    sum / (mesh.len() as f64 * iod)
}

impl EvalReport {
    /// The report as a plain-text table.
    #[must_use]
    pub fn to_table(&self) -> String {
        let o = &self.options;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "synthetic ground truth: template {}×{} (seed {}), {} faces of {} held-out identities, noise {:.2}% IOD, |yaw| ≤ {}°, |pitch| ≤ {}°, |roll| ≤ {}°",
            o.identities,
            o.expressions,
            o.seed,
            o.faces,
            o.held_out,
            100.0 * o.noise_iod,
            o.max_yaw_deg,
            o.max_pitch_deg,
            o.max_roll_deg
        );
        let _ = writeln!(
            s,
            "{:<9} {:<8} {:>9} {:>9} {:>6} {:>6} {:>6} {:>8} {:>7} {:>8} {:>7} {:>6} {:>8} {:>5}",
            "search",
            "dlm",
            "pose med",
            "pose p90",
            "yaw",
            "pitch",
            "roll",
            "expr@1",
            "NME",
            "Kendall",
            "vert3D",
            "steps",
            "ms/fit",
            "fail"
        );
        for r in &self.rows {
            let _ = writeln!(
                s,
                "{:<9} {:<8} {:>8.2}° {:>8.2}° {:>5.2}° {:>5.2}° {:>5.2}° {:>7.1}% {:>7.4} {:>8.4} {:>7.4} {:>6.0} {:>8.3} {:>5}",
                r.search.to_string(),
                r.dlm.to_string(),
                r.pose_error_median_deg,
                r.pose_error_p90_deg,
                r.yaw_error_median_deg,
                r.pitch_error_median_deg,
                r.roll_error_median_deg,
                100.0 * r.expression_top1,
                r.nme_median,
                r.kendall_error_median,
                r.vertex_error_median,
                r.steps_median,
                r.fit_ms_median,
                r.failures
            );
        }
        s
    }
}
