//! The floor of the hold-out benchmark's 3D landmark error: how close the
//! default method's model can come to each face's true 3D landmarks when it
//! is given them (no image, no noise, no depth ambiguity), against the error
//! the fit from the 2D landmarks reaches.
//!
//! `cargo run --release -p kfm-holdout --example oracle -- [faces]` (default 100;
//! needs the default template and the anny wheel: `KFM_CACHE_DIR`, `KFM_ANNY_WHEEL`).
//!
//! Per face, Gauss–Newton (finite-difference Jacobian: the landmarks are
//! linear in each weight set) alternating with a similarity alignment of the
//! truth onto the model, 12 rounds, over
//! - the reduced basis: `r` identity coefficients and the expression weights
//!   `β_{1..}` (β₀ = 1 − Σ, any sign), as `psks-prior` fits them;
//! - the whole template span: every identity and expression weight (each set
//!   summing to 1, any sign).
//!
//! Printed: medians of the 3D landmark error (`holdout::metrics`) of the
//! template's mean face, the two floors, and `psks-prior`'s fit with the jaw
//! on fixed vertices. About 2 s per face (the template span has 168 weights).
use holdout::{Generator, HoldoutConfig};
use model::FaceModel;
use nalgebra::{DMatrix, DVector, Vector3};
use std::sync::Arc;
use template::{LoadOptions, NoProgress, TemplateSpec};

type Landmarks = [[f64; 3]; 68];

/// `truth` moved onto `model` by the best similarity transform: the
/// rotation of [`holdout::metrics::kabsch`], then the least-squares scale.
fn align(truth: &Landmarks, model: &Landmarks) -> Landmarks {
    let Ok(e) = holdout::metrics::kabsch(truth, model) else {
        return *truth;
    };
    let centroid = |p: &Landmarks| p.iter().map(|q| Vector3::from(*q)).sum::<Vector3<f64>>() / 68.0;
    let (ct, cm) = (centroid(truth), centroid(model));
    let turned: Vec<Vector3<f64>> = truth.iter().map(|t| e * (Vector3::from(*t) - ct)).collect();
    let s = turned
        .iter()
        .zip(model)
        .map(|(t, m)| t.dot(&(Vector3::from(*m) - cm)))
        .sum::<f64>()
        / turned.iter().map(Vector3::norm_squared).sum::<f64>();
    std::array::from_fn(|j| (s * turned[j] + cm).into())
}

/// The landmarks of `f` at the parameters that best match `truth` up to a
/// similarity (module docs), from `p`.
fn floor(f: &dyn Fn(&[f64]) -> Landmarks, mut p: Vec<f64>, truth: &Landmarks) -> Landmarks {
    const STEP: f64 = 1e-3;
    for _ in 0..12 {
        let m = f(&p);
        let t = align(truth, &m);
        let n = p.len();
        let mut j = DMatrix::zeros(204, n);
        for k in 0..n {
            let mut q = p.clone();
            q[k] += STEP;
            let mk = f(&q);
            for (r, (a, b)) in mk.iter().zip(&m).enumerate() {
                for c in 0..3 {
                    j[(3 * r + c, k)] = (a[c] - b[c]) / STEP;
                }
            }
        }
        let res = DVector::from_fn(204, |i, _| t[i / 3][i % 3] - m[i / 3][i % 3]);
        // A vanishing ridge keeps directions the landmarks do not see solvable.
        let mut normal = j.transpose() * &j;
        let ridge = 1e-9 * normal.diagonal().max();
        for k in 0..n {
            normal[(k, k)] += ridge;
        }
        let Some(chol) = normal.cholesky() else { break };
        let delta = chol.solve(&(j.transpose() * res));
        p.iter_mut().zip(delta.iter()).for_each(|(x, d)| *x += d);
    }
    f(&p)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse())
        .transpose()?
        .unwrap_or(100);
    let opts = LoadOptions::from_env();
    let db = Arc::new(template::load(&TemplateSpec::Default, &opts, &NoProgress)?);
    let anny = template::anny::AnnyOptions {
        cache_dir: opts.cache_dir.clone(),
        wheel: std::env::var_os("KFM_ANNY_WHEEL").map(Into::into),
    };
    let g = Generator::load(&anny, HoldoutConfig::default(), &NoProgress)?;
    let faces = g.faces(n.max(1))?;
    let fitter = fit::Fitter::new(Arc::clone(&db), &fit::Method::default().into())?;
    let model = fitter
        .method()
        .bilinear_model()
        .ok_or("the default method has no bilinear model")?;
    let (r, ne, ni) = (
        model.identity_rank(),
        db.expression_count(),
        db.identity_count(),
    );
    let weights = |w: &[f64]| {
        let mut all = vec![1.0 - w.iter().sum::<f64>()];
        all.extend_from_slice(w);
        all
    };
    let mut errors: [Vec<f64>; 4] = Default::default();
    for face in &faces {
        let truth = face.head_landmarks;
        let error = |l: &Landmarks| holdout::metrics::landmark_error_3d(l, &truth);
        let reduced = |p: &[f64]| -> Landmarks {
            db.try_landmarks(&model.identity_weights(&p[..r]), &weights(&p[r..]))
                .unwrap_or([[f64::NAN; 3]; 68])
        };
        let span = |p: &[f64]| -> Landmarks {
            db.try_landmarks(&weights(&p[..ni - 1]), &weights(&p[ni - 1..]))
                .unwrap_or([[f64::NAN; 3]; 68])
        };
        let zero = vec![0.0; r + ne - 1];
        let mut uniform = vec![1.0 / ni as f64; ni - 1];
        uniform.extend(vec![0.0; ne - 1]);
        let fitted = holdout::run::estimate(&fitter, face, holdout::Jaw::Fixed)?;
        for (k, l) in [
            reduced(&zero),
            floor(&reduced, zero.clone(), &truth),
            floor(&span, uniform, &truth),
            fitted.landmarks_3d,
        ]
        .iter()
        .enumerate()
        {
            errors[k].push(100.0 * error(l)?);
        }
    }
    let [mean, reduced, span, fitted] = errors.map(median);
    println!(
        "3D landmark error, medians over {n} hold-out faces (seed {}): template mean face {mean:.2} %, \
         best reduced-basis face (r = {r}) {reduced:.2} %, best face of the template span {span:.2} %, \
         psks-prior's fit (fixed jaw) {fitted:.2} %",
        HoldoutConfig::default().seed
    );
    Ok(())
}
