//! Scores today's default fit (`psks::Fitter`, `FitOptions::default()`) and
//! `--refine` on the hold-out benchmark: N test faces (both jaw variants)
//! and a separate set of frontal calibration faces for each method's frame
//! offset.
//!
//! `cargo run --release -p kfm-holdout --example baseline -- [faces] [calibration faces] [--json OUT.json]`
//! (needs the default template and the anny wheel: `KFM_CACHE_DIR`, `KFM_ANNY_WHEEL`).
//!
//! The psks-specific part is `fit_one` alone: a method adapts by returning
//! its fitted 3D landmarks in camera coordinates (glTF axes) and 2D landmarks.
use holdout::metrics::{self, Estimate, FrameOffset};
use holdout::{Face, Generator, HoldoutConfig, Jaw, Table};
use template::{LoadOptions, NoProgress, TemplateSpec};

/// One psks fit → an [`Estimate`]. psks's camera maps a head-frame point X to
/// pixels `scale·(r₁·X, −r₂·X) + t` (rows rᵢ of `fit.rotation`), so its camera
/// coordinates (x right, y up, z to the viewer) are `R·X`.
fn fit_one(
    fitter: &psks::Fitter<'_>,
    face: &Face,
    jaw: Jaw,
) -> Result<Estimate, Box<dyn std::error::Error>> {
    let t = std::time::Instant::now();
    let fit = fitter.fit(face.landmarks(jaw))?;
    let millis = t.elapsed().as_secs_f64() * 1e3;
    let head = psks::regenerate::try_blend_landmarks(fitter.template(), &fit.alpha, &fit.beta)?;
    let r = fit.rotation;
    let landmarks_3d =
        head.map(|x| [0, 1, 2].map(|i| r[i][0] * x[0] + r[i][1] * x[1] + r[i][2] * x[2]));
    let landmarks_2d: [[f64; 2]; 68] = fit
        .fitted_landmarks
        .as_slice()
        .try_into()
        .map_err(|_| "psks returned other than 68 landmarks")?;
    Ok(Estimate {
        landmarks_3d,
        landmarks_2d,
        millis: Some(millis),
    })
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let json = args
        .iter()
        .position(|a| a == "--json")
        .and_then(|i| args.get(i + 1))
        .cloned();
    let numbers: Vec<usize> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let n = numbers.first().copied().unwrap_or(300);
    let n_cal = numbers.get(1).copied().unwrap_or(40);

    let opts = LoadOptions::from_env();
    let db = template::load(&TemplateSpec::Default, &opts, &NoProgress)?;
    let anny = template::anny::AnnyOptions {
        cache_dir: opts.cache_dir.clone(),
        wheel: std::env::var_os("KFM_ANNY_WHEEL").map(Into::into),
    };
    let config = HoldoutConfig::default();
    let g = Generator::load(&anny, config.clone(), &NoProgress)?;
    let t = std::time::Instant::now();
    let faces = g.faces(n)?;
    let calibration = g.calibration_faces(n_cal)?;
    eprintln!(
        "{n} test + {n_cal} calibration faces (seed {}) in {:.2} s",
        config.seed,
        t.elapsed().as_secs_f64()
    );
    let moved: usize = faces
        .iter()
        .map(|f| f.jaw.moved.iter().filter(|&&m| m).count())
        .sum();
    eprintln!(
        "outline jaw: {:.1} moved points per face on average",
        moved as f64 / n as f64
    );

    let mut table = Table::new();
    for (name, refine) in [("psks default", false), ("psks --refine", true)] {
        let options = psks::FitOptions {
            refine: psks::Refine {
                enabled: refine,
                ..psks::Refine::default()
            },
            ..psks::FitOptions::default()
        };
        let fitter = psks::Fitter::try_new(&db, &options)?;
        let cal: Vec<Estimate> = calibration
            .iter()
            .map(|f| fit_one(&fitter, f, Jaw::Fixed))
            .collect::<Result<_, _>>()?;
        let offset = FrameOffset::calibrate(calibration.iter().zip(&cal))?;
        let mut scores = Vec::new();
        for face in &faces {
            for jaw in Jaw::ALL {
                let est = fit_one(&fitter, face, jaw)?;
                scores.push(metrics::score(face, jaw, &est, &offset)?);
            }
        }
        for jaw in Jaw::ALL {
            for persp in [false, true] {
                let mut v: Vec<f64> = scores
                    .iter()
                    .filter(|s| s.jaw == jaw && s.perspective == persp)
                    .map(|s| s.pose_deg)
                    .collect();
                v.sort_by(f64::total_cmp);
                let camera = if persp {
                    "perspective"
                } else {
                    "weak perspective"
                };
                eprintln!(
                    "{name}, jaw {}, {camera}: pose median {:.2}°",
                    jaw.name(),
                    v[v.len() / 2]
                );
            }
        }
        table.add(name, offset, &scores);
    }
    println!("{table}");
    if let Some(path) = json {
        std::fs::write(&path, table.to_json()?)?;
        eprintln!("wrote {path}");
    }
    Ok(())
}
