//! The verdict (`fit::verdict`): faces are faces, random points are not.
//! The default-template test needs the anny wheel (env `KFM_ANNY_WHEEL`);
//! without it that test prints a skip message and passes, unless env `CI`
//! or `KFM_REQUIRE_ALL_CHECKS` is set.
#![allow(clippy::unwrap_used)]

use fit::verdict::{FaceLikeness, face_likeness, verdicts};
use fit::{FitOptions, Fitter};
use psks::eval::{SyntheticEvalOptions, ground_truth_faces, identity_subset};
use std::path::Path;
use std::sync::Arc;
use template::rng::SplitMix64;
use template::synthetic::{SyntheticSpec, generate};

/// `n` sets of 68 points uniform in a 640×480 image.
fn random_points(n: usize, seed: u64) -> Vec<dlm::Landmarks> {
    let mut rng = SplitMix64::new(seed);
    (0..n)
        .map(|_| {
            let p: Vec<[f64; 2]> = (0..68)
                .map(|_| [rng.range(0.0, 640.0), rng.range(0.0, 480.0)])
                .collect();
            dlm::Landmarks::try_from_points(&p).unwrap()
        })
        .collect()
}

fn verdict(fitter: &Fitter, l: &dlm::Landmarks) -> FaceLikeness {
    let fit = fitter.fit(l).unwrap();
    let v = face_likeness(&fit).expect("every fit has a verdict");
    let warned = fit::warnings(&fit)
        .iter()
        .any(|w| w.starts_with(fit::verdict::NOT_A_FACE_WARNING));
    assert_eq!(warned, !v.is_face(), "{v:?}");
    v
}

#[test]
fn random_points_are_not_a_face_and_synthetic_faces_are() {
    let full = generate(&SyntheticSpec::new(8, 20, 11).with_vertices(400));
    let db = Arc::new(identity_subset(&full, 0..6).unwrap());
    let fitter = Fitter::new(db, &FitOptions::default()).unwrap();
    let faces = ground_truth_faces(
        &full,
        6..8,
        &SyntheticEvalOptions {
            faces: 10,
            noise_iod: 0.01,
            ..SyntheticEvalOptions::default()
        },
    );
    for f in &faces {
        let l = dlm::Landmarks::try_from_points(&f.landmarks).unwrap();
        let v = verdict(&fitter, &l);
        assert_eq!(v.verdict, verdicts::FACE, "{v:?}");
    }
    for l in random_points(10, 1) {
        let v = verdict(&fitter, &l);
        assert_eq!(v.verdict, verdicts::NOT_A_FACE, "{v:?}");
        assert!(v.score > 1.0);
    }
}

#[test]
fn real_faces_are_faces_and_random_points_are_not_on_the_default_template() {
    let db = match template::load(
        &template::TemplateSpec::Default,
        &template::LoadOptions::from_env(),
        &template::NoProgress,
    ) {
        Ok(db) => Arc::new(db),
        Err(e) => {
            assert!(
                std::env::var_os("CI").is_none()
                    && std::env::var_os("KFM_REQUIRE_ALL_CHECKS").is_none(),
                "the default template is missing: {e}"
            );
            eprintln!("kfm tests: SKIPPED: verdict: no default template ({e})");
            return;
        }
    };
    let fitter = Fitter::new(db, &FitOptions::default()).unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for file in [
        "examples/astronaut.json",
        "examples/camera.json",
        "crates/dlm/tests/data/mediapipe_478.json",
        "crates/dlm/tests/data/openface.csv",
    ] {
        let options = dlm::ReadOptions::default().with_image_size(Some(dlm::ImageSize {
            width: 415,
            height: 415,
        }));
        for face in dlm::read_faces(&root.join(file), &options).unwrap().faces {
            let v = verdict(&fitter, &face.landmarks);
            assert_eq!(v.verdict, verdicts::FACE, "{file}: {v:?}");
        }
    }
    for l in random_points(20, 2) {
        let v = verdict(&fitter, &l);
        assert_eq!(v.verdict, verdicts::NOT_A_FACE, "{v:?}");
    }
}
