//! What a Gaussian shape prior can recover of the hold-out faces' 3D
//! landmarks from their noisy 2D landmarks: the linear minimum-mean-square
//! estimate under three priors and two cameras, against `psks-prior`'s fit.
//!
//! `cargo run --release -p kfm-holdout --example gaussian_bound -- [faces] [training faces] [seed]`
//! (defaults 300, 2000 and 2019; jaw on fixed vertices, the benchmark's
//! 1.5 % IOD noise; needs the default template and the anny wheel:
//! `KFM_CACHE_DIR`, `KFM_ANNY_WHEEL`). About 10 s.
//!
//! The unknown `x ∈ ℝ²⁰⁷` is the 68 head-frame landmarks and an offset `o`
//! of the head origin (σ = 5 cm per axis, independent of the shape): the
//! fitted camera's translation was estimated with `psks-prior`'s face, and
//! the offset lets the estimate move the face against it. The 2D landmarks
//! are `y = a(x) + n`, `a_k(x) = project(X_k + o)`, `n ~ N(0, σ²I)` with `σ`
//! the benchmark's noise (1.5 % of the face's outer inter-ocular distance).
//! With the prior `x ~ N(μ, Σ)` the estimate is, linearised at `x₀` (`A` the
//! Jacobian of `a` there; three rounds from `x₀ = μ`),
//!
//! ```text
//! x̂ = μ + Σ Aᵀ (A Σ Aᵀ + σ² I)⁻¹ (y − a(x₀) − A (μ − x₀)),
//! ```
//!
//! the posterior mean for weak perspective (where `a` is affine) and its
//! Gauss–Newton fixed point otherwise. Priors (mean and sample covariance of
//! the 204 landmark coordinates):
//! - **template**: the default template's 150 × 21 faces, everything a
//!   method fitted with this template knows;
//! - **new identities with the template's expressions**: `training faces`
//!   neutral faces of seed `seed + 1` (the template's identity sampler on
//!   the benchmark's streams), each with the expression deltas
//!   `T(i, e) − T(i, 0)` of template identity `i = k mod 150` added: how much
//!   more identities than the template's 150 would give;
//! - **benchmark**: `training faces` hold-out faces of seed `seed + 1` (other
//!   identities, expressions drawn from the benchmark's own distribution of
//!   face-unit mixes): a prior no method may have, as the hold-out keeps the
//!   face units out of the model.
//!
//! Cameras: the **true** one (rotation, projection, head centre), or the one
//! `psks-prior`'s fit estimated (**fitted**). Printed: medians of the 3D
//! landmark error ([`holdout::metrics::landmark_error_3d`]) of each estimate
//! and of `psks-prior`'s own face.
use holdout::{Face, Generator, HoldoutConfig, Jaw};
use nalgebra::{DMatrix, DVector, Vector3};
use std::sync::Arc;
use template::{LoadOptions, NoProgress, TemplateSpec};

type Landmarks = [[f64; 3]; 68];

/// Coordinates of the unknown: 68 landmarks and the head origin's offset.
const DIM: usize = 3 * 68 + 3;
/// Prior σ of the head origin's offset, metres.
const OFFSET_SIGMA: f64 = 0.05;

/// A Gaussian prior over [`DIM`] coordinates.
struct Prior {
    mean: DVector<f64>,
    covariance: DMatrix<f64>,
}

impl Prior {
    /// Mean and sample covariance of `samples`, with the offset's block.
    fn of(samples: &[Landmarks]) -> Self {
        let flat = |l: &Landmarks| DVector::from_iterator(204, l.iter().flatten().copied());
        #[allow(clippy::cast_precision_loss)]
        let n = samples.len() as f64;
        let mu = samples
            .iter()
            .map(flat)
            .fold(DVector::zeros(204), |a, x| a + x)
            / n;
        let mut c = DMatrix::zeros(204, 204);
        for s in samples {
            let d = flat(s) - &mu;
            c.ger(1.0 / (n - 1.0), &d, &d, 1.0);
        }
        let mut mean = DVector::zeros(DIM);
        mean.rows_mut(0, 204).copy_from(&mu);
        let mut covariance = DMatrix::zeros(DIM, DIM);
        covariance.view_mut((0, 0), (204, 204)).copy_from(&c);
        for k in 204..DIM {
            covariance[(k, k)] = OFFSET_SIGMA * OFFSET_SIGMA;
        }
        Self { mean, covariance }
    }

    /// The estimate of the module docs for the pixels `y` of `project`ed
    /// head-frame points, or `None` when a solve fails.
    fn estimate(
        &self,
        project: &dyn Fn(Vector3<f64>) -> [f64; 2],
        y: &DVector<f64>,
        sigma: f64,
    ) -> Option<Landmarks> {
        const STEP: f64 = 1e-6;
        let mut x0 = self.mean.clone();
        for _ in 0..3 {
            let offset = Vector3::new(x0[204], x0[205], x0[206]);
            let mut a0 = DVector::zeros(136);
            let mut jac = DMatrix::zeros(136, DIM);
            for k in 0..68 {
                let p = Vector3::new(x0[3 * k], x0[3 * k + 1], x0[3 * k + 2]) + offset;
                let base = project(p);
                a0[2 * k] = base[0];
                a0[2 * k + 1] = base[1];
                for c in 0..3 {
                    let mut q = p;
                    q[c] += STEP;
                    let moved = project(q);
                    for r in 0..2 {
                        let d = (moved[r] - base[r]) / STEP;
                        jac[(2 * k + r, 3 * k + c)] = d;
                        jac[(2 * k + r, 204 + c)] = d;
                    }
                }
            }
            let sa = &self.covariance * jac.transpose();
            let s = &jac * &sa + DMatrix::identity(136, 136) * (sigma * sigma);
            let innovation = y - a0 - &jac * (&self.mean - &x0);
            x0 = &self.mean + sa * s.cholesky()?.solve(&innovation);
        }
        Some(std::array::from_fn(|k| {
            [x0[3 * k], x0[3 * k + 1], x0[3 * k + 2]]
        }))
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The noise σ of `face` in pixels.
fn sigma(face: &Face, noise_iod: f64) -> f64 {
    let (a, b) = (
        face.clean_fixed[dlm::scheme::OUTER_EYE_RIGHT],
        face.clean_fixed[dlm::scheme::OUTER_EYE_LEFT],
    );
    noise_iod * (a[0] - b[0]).hypot(a[1] - b[1])
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let arg = |k: usize, default: u64| -> Result<u64, std::num::ParseIntError> {
        std::env::args()
            .nth(k)
            .map(|a| a.parse())
            .transpose()
            .map(|v| v.unwrap_or(default))
    };
    let (n, training) = (
        usize::try_from(arg(1, 300)?)?.max(1),
        usize::try_from(arg(2, 2000)?)?.max(2),
    );
    let config = HoldoutConfig {
        seed: arg(3, HoldoutConfig::default().seed)?,
        ..HoldoutConfig::default()
    };
    let opts = LoadOptions::from_env();
    let db = Arc::new(template::load(&TemplateSpec::Default, &opts, &NoProgress)?);
    let anny = template::anny::AnnyOptions {
        cache_dir: opts.cache_dir.clone(),
        wheel: std::env::var_os("KFM_ANNY_WHEEL").map(Into::into),
    };
    let template_faces: Vec<Landmarks> = (0..db.identity_count())
        .flat_map(|i| (0..db.expression_count()).map(move |e| (i, e)))
        .map(|(i, e)| *db.landmarks(i, e))
        .collect();
    let trainer = Generator::load(
        &anny,
        HoldoutConfig {
            seed: config.seed + 1,
            ..config.clone()
        },
        &NoProgress,
    )?;
    let benchmark_faces: Vec<Landmarks> = trainer
        .faces(training)?
        .iter()
        .map(|f| f.head_landmarks)
        .collect();
    // New identities, the template's expressions: each neutral training face
    // plus the expression deltas `T(i, e) − T(i, 0)` of template identity
    // `k mod 150`.
    let neutral = Generator::load(
        &anny,
        HoldoutConfig {
            seed: config.seed + 1,
            units: [0, 0],
            ..config.clone()
        },
        &NoProgress,
    )?;
    let mut mixed_faces = Vec::new();
    for (k, face) in neutral.faces(training)?.iter().enumerate() {
        let i = k % db.identity_count();
        let rest = db.landmarks(i, 0);
        for e in 0..db.expression_count() {
            let moved = db.landmarks(i, e);
            mixed_faces.push(std::array::from_fn(|v| {
                std::array::from_fn(|c| face.head_landmarks[v][c] + moved[v][c] - rest[v][c])
            }));
        }
    }
    let priors = [
        ("the template's faces", Prior::of(&template_faces)),
        (
            "new identities with the template's expressions",
            Prior::of(&mixed_faces),
        ),
        ("the benchmark's faces", Prior::of(&benchmark_faces)),
    ];
    let g = Generator::load(&anny, config.clone(), &NoProgress)?;
    let faces = g.faces(n)?;
    let fitter = fit::Fitter::new(Arc::clone(&db), &fit::Method::default().into())?;
    // errors[prior][camera], camera 0 true, 1 fitted
    let mut errors: [[Vec<f64>; 2]; 3] = Default::default();
    let mut own = Vec::new();
    for face in &faces {
        let input = face.landmarks(Jaw::Fixed);
        let (fit, estimate) = holdout::run::fit_and_estimate(&fitter, face.index, input, None)?;
        let truth = &face.head_landmarks;
        own.push(100.0 * holdout::metrics::landmark_error_3d(&estimate.landmarks_3d, truth)?);
        let y = DVector::from_iterator(136, input.points().iter().flat_map(|p| [p[0], p[1]]));
        let centre = Vector3::from(face.scene.camera.head_centre);
        let true_camera =
            |p: Vector3<f64>| face.scene.camera.project(&(face.rotation * p + centre));
        let fitted_camera = |p: Vector3<f64>| fit.camera.project_head(p.into());
        let cameras: [&dyn Fn(Vector3<f64>) -> [f64; 2]; 2] = [&true_camera, &fitted_camera];
        for ((_, prior), row) in priors.iter().zip(&mut errors) {
            for (camera, cell) in cameras.iter().zip(row.iter_mut()) {
                let x = prior
                    .estimate(*camera, &y, sigma(face, config.noise_iod))
                    .ok_or("the prior's innovation covariance is not positive definite")?;
                cell.push(100.0 * holdout::metrics::landmark_error_3d(&x, truth)?);
            }
        }
    }
    println!(
        "3D landmark error, medians over {n} hold-out faces (seed {}, jaw fixed, noise {} % IOD)",
        config.seed,
        100.0 * config.noise_iod
    );
    println!("| estimate | true camera | fitted camera |\n|---|---|---|");
    for ((name, _), [t, f]) in priors.iter().zip(errors) {
        println!(
            "| Gaussian prior of {name} | {:.2} % | {:.2} % |",
            median(t),
            median(f)
        );
    }
    println!("| psks-prior's own fit | | {:.2} % |", median(own));
    Ok(())
}
