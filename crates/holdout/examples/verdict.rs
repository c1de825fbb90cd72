//! Measures the face-likeness verdict (`fit::verdict`) of the default fit on
//! faces and on point sets that are not faces, and prints its false-alarm
//! rate (faces flagged) and miss rate (non-faces accepted) per set, with the
//! percentiles of each measure: what `docs/verdict.md` reports.
//!
//! `cargo run --release -p kfm-holdout --example verdict -- [faces]`
//!
//! Faces: the repository's real detector faces (`examples/*.json`, `*.pts`,
//! the detector-format fixtures of `crates/dlm/tests/data`) and `faces`
//! hold-out faces (default 300, both jaw variants; yaw ±60°, pitch and roll
//! ±30°, weak and perspective cameras, noise 1.5 % of the inter-ocular
//! distance; and the same at 3 % noise). Non-faces: random points (uniform in
//! the image, and Gaussian), faces with 1, 3 or 6 landmarks moved by 0.5 or
//! 1 inter-ocular distance, faces with their landmark order shuffled, and
//! shapes that are no face (a circle, a grid, a line with noise).
//! (needs the default template and the anny wheel: `KFM_CACHE_DIR`, `KFM_ANNY_WHEEL`).
use dlm::{ImageSize, Landmarks, ReadOptions};
use fit::verdict::FaceLikeness;
use holdout::{Generator, HoldoutConfig};
use std::path::Path;
use std::sync::Arc;
use template::rng::SplitMix64;
use template::{LoadOptions, NoProgress, TemplateSpec};

/// One set of point sets and whether they are faces.
struct Set {
    name: String,
    face: bool,
    landmarks: Vec<Landmarks>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse())
        .transpose()?
        .unwrap_or(300);
    let opts = LoadOptions::from_env();
    let db = Arc::new(template::load(&TemplateSpec::Default, &opts, &NoProgress)?);
    let fitter = fit::Fitter::new(Arc::clone(&db), &fit::FitOptions::default())?;
    let anny = template::anny::AnnyOptions {
        cache_dir: opts.cache_dir.clone(),
        wheel: std::env::var_os("KFM_ANNY_WHEEL").map(Into::into),
    };

    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut real = Vec::new();
    for file in [
        "examples/astronaut.json",
        "examples/astronaut.pts",
        "examples/camera.json",
        "examples/camera.pts",
        "crates/dlm/tests/data/face_alignment_one.json",
        "crates/dlm/tests/data/face_alignment_two_3d.json",
        "crates/dlm/tests/data/mediapipe_478.json",
        "crates/dlm/tests/data/mediapipe_tasks.json",
        "crates/dlm/tests/data/openface.csv",
        "crates/dlm/tests/data/savetxt.txt",
        "crates/dlm/tests/data/savetxt_comma.csv",
    ] {
        let options = ReadOptions::default().with_image_size(Some(ImageSize {
            width: 415,
            height: 415,
        }));
        let faces = dlm::read_faces(&root.join(file), &options)?;
        real.extend(faces.faces.into_iter().map(|f| f.landmarks));
    }
    let mut sets = vec![Set {
        name: "real (detector output)".into(),
        face: true,
        landmarks: real.clone(),
    }];
    let mut synthetic = Vec::new();
    for noise in [0.015, 0.03] {
        let config = HoldoutConfig {
            noise_iod: noise,
            ..HoldoutConfig::default()
        };
        let g = Generator::load(&anny, config, &NoProgress)?;
        let faces = g.faces(n)?;
        let mut l = Vec::new();
        for f in &faces {
            l.push(f.fixed.clone());
            l.push(f.outline.clone());
        }
        if noise == 0.015 {
            synthetic = l.clone();
        }
        sets.push(Set {
            name: format!("hold-out, noise {noise} IOD, yaw ±60°"),
            face: true,
            landmarks: l,
        });
    }

    let mut rng = SplitMix64::new(27);
    let mut make = |f: &dyn Fn(&mut SplitMix64) -> Vec<[f64; 2]>| -> Vec<Landmarks> {
        (0..n)
            .filter_map(|_| Landmarks::try_from_points(&f(&mut rng)).ok())
            .collect()
    };
    sets.push(Set {
        name: "random, uniform in the image".into(),
        face: false,
        landmarks: make(&|r| {
            (0..68)
                .map(|_| [r.range(0.0, 1280.0), r.range(0.0, 960.0)])
                .collect()
        }),
    });
    sets.push(Set {
        name: "random, Gaussian".into(),
        face: false,
        landmarks: make(&|r| {
            (0..68)
                .map(|_| [640.0 + 80.0 * r.normal(), 480.0 + 80.0 * r.normal()])
                .collect()
        }),
    });
    let faces: Vec<[[f64; 2]; 68]> = real
        .iter()
        .chain(&synthetic)
        .map(Landmarks::to_arrays)
        .collect();
    let pick = |r: &mut SplitMix64| faces[r.index(faces.len())];
    sets.push(Set {
        name: "shuffled landmark order".into(),
        face: false,
        landmarks: make(&|r| {
            let mut p = pick(r).to_vec();
            for i in (1..p.len()).rev() {
                p.swap(i, r.index(i + 1));
            }
            p
        }),
    });
    for (moved, distance) in [(1, 0.5), (1, 1.0), (3, 0.5), (3, 1.0), (6, 0.5), (6, 1.0)] {
        sets.push(Set {
            name: format!("{moved} landmarks moved {distance} IOD"),
            face: false,
            landmarks: make(&|r| {
                let mut p = pick(r);
                let iod = (p[36][0] - p[45][0]).hypot(p[36][1] - p[45][1]);
                let mut chosen = Vec::new();
                while chosen.len() < moved {
                    let j = r.index(68);
                    if !chosen.contains(&j) {
                        chosen.push(j);
                    }
                }
                for j in chosen {
                    let a = r.range(0.0, std::f64::consts::TAU);
                    p[j][0] += distance * iod * a.cos();
                    p[j][1] += distance * iod * a.sin();
                }
                p.to_vec()
            }),
        });
    }
    sets.push(Set {
        name: "no face: circle, grid, noisy line".into(),
        face: false,
        landmarks: make(&|r| {
            let noise = 3.0;
            match r.index(3) {
                0 => (0..68)
                    .map(|i| {
                        let a = i as f64 / 68.0 * std::f64::consts::TAU;
                        [
                            640.0 + 100.0 * a.cos() + noise * r.normal(),
                            480.0 + 100.0 * a.sin() + noise * r.normal(),
                        ]
                    })
                    .collect(),
                1 => (0..68)
                    .map(|i| {
                        [
                            600.0 + 12.0 * (i % 8) as f64 + noise * r.normal(),
                            400.0 + 12.0 * (i / 8) as f64 + noise * r.normal(),
                        ]
                    })
                    .collect(),
                _ => (0..68)
                    .map(|i| [500.0 + 4.0 * i as f64, 480.0 + 10.0 * r.normal()])
                    .collect(),
            }
        }),
    });
    println!(
        "limits: Kendall error {}, largest residual {} (of the RMS radius), expression excess {}",
        fit::verdict::KENDALL_LIMIT,
        fit::verdict::RESIDUAL_LIMIT,
        fit::verdict::EXPRESSION_LIMIT
    );
    println!(
        "| set | faces? | n | flagged | Kendall p50 / p99 / max | residual p50 / p99 / max | expression p50 / p99 / max | score p50 / p99 / max |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let (mut faces_total, mut faces_flagged, mut other_total, mut other_missed) = (0, 0, 0, 0);
    for set in &sets {
        let verdicts: Vec<FaceLikeness> = set
            .landmarks
            .iter()
            .filter_map(|l| {
                let fit = fitter.fit(l).ok()?;
                fit::verdict::face_likeness(&fit)
            })
            .collect();
        let flagged = verdicts.iter().filter(|v| !v.is_face()).count();
        if set.face {
            faces_total += verdicts.len();
            faces_flagged += flagged;
        } else {
            other_total += verdicts.len();
            other_missed += verdicts.len() - flagged;
        }
        let stats = |f: &dyn Fn(&FaceLikeness) -> f64| {
            let mut v: Vec<f64> = verdicts.iter().map(f).collect();
            v.sort_by(f64::total_cmp);
            let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
            format!("{:.3} / {:.3} / {:.3}", q(0.5), q(0.99), q(1.0))
        };
        println!(
            "| {} | {} | {} | {} ({:.1} %) | {} | {} | {} | {} |",
            set.name,
            if set.face { "yes" } else { "no" },
            verdicts.len(),
            flagged,
            100.0 * flagged as f64 / verdicts.len().max(1) as f64,
            stats(&|v| v.kendall_error),
            stats(&|v| v.max_residual),
            stats(&|v| v.expression_excess),
            stats(&|v| v.score),
        );
    }
    println!(
        "false alarms (faces flagged): {faces_flagged} of {faces_total} ({:.2} %); misses (non-faces accepted): {other_missed} of {other_total} ({:.2} %)",
        100.0 * faces_flagged as f64 / faces_total.max(1) as f64,
        100.0 * other_missed as f64 / other_total.max(1) as f64
    );
    Ok(())
}
