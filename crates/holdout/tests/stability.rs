//! A fit that does not jump: moving every landmark of a hold-out face by at
//! most half a pixel (a translation, or the half-pixel convention of
//! normalised coordinates) barely moves the default fit's reported pose.
//! Needs the default template and the anny wheel; without them the test
//! prints a skip message and passes, unless env `CI` or
//! `KFM_REQUIRE_ALL_CHECKS` is set.
#![allow(clippy::unwrap_used)]

use holdout::{Generator, HoldoutConfig, Jaw};
use std::sync::Arc;

#[test]
fn half_a_pixel_moves_the_reported_pose_by_hundredths_of_a_degree() {
    let options = template::LoadOptions::from_env();
    let loaded = template::load(
        &template::TemplateSpec::Default,
        &options,
        &template::NoProgress,
    )
    .and_then(|db| {
        let anny = template::anny::AnnyOptions {
            cache_dir: options.cache_dir.clone(),
            wheel: options.anny_wheel.clone(),
        };
        let g = Generator::load(&anny, HoldoutConfig::default(), &template::NoProgress)
            .map_err(|e| template::TemplateError::Inconsistent(e.to_string()))?;
        Ok((db, g))
    });
    let (db, generator) = match loaded {
        Ok(x) => x,
        Err(e) => {
            assert!(
                std::env::var_os("CI").is_none()
                    && std::env::var_os("KFM_REQUIRE_ALL_CHECKS").is_none(),
                "the default template or its sources are missing: {e}"
            );
            eprintln!("kfm tests: SKIPPED: stability: no default template ({e})");
            return;
        }
    };
    let fitter = fit::Fitter::new(Arc::new(db), &fit::FitOptions::default()).unwrap();
    let faces = generator.faces(100).unwrap();
    let mut changes = Vec::new();
    for face in &faces {
        for jaw in Jaw::ALL {
            let input = face.landmarks(jaw);
            let at = fitter.fit(input).unwrap().camera.rotation;
            for (dx, dy) in [(0.5, 0.5), (-0.5, 0.0), (0.25, -0.25)] {
                let moved: Vec<[f64; 2]> = input
                    .to_arrays()
                    .iter()
                    .map(|p| [p[0] + dx, p[1] + dy])
                    .collect();
                let moved = dlm::Landmarks::try_from_points(&moved)
                    .unwrap()
                    .try_with_image_size(input.image_size())
                    .unwrap();
                let r = fitter.fit(&moved).unwrap().camera.rotation;
                changes.push(model::rotation_angle_between(&at, &r).to_degrees());
            }
        }
    }
    changes.sort_by(f64::total_cmp);
    let n = changes.len();
    let (median, p99, max) = (changes[n / 2], changes[n * 99 / 100], changes[n - 1]);
    let over = changes.iter().filter(|c| **c > 0.3).count();
    eprintln!(
        "pose change for ≤ 0.5 px: median {median:.4}°, p99 {p99:.3}°, max {max:.3}°, {over} of {n} above 0.3°"
    );
    assert!(median < 0.02, "median {median}°");
    assert!(p99 < 0.3, "p99 {p99}°");
    assert!(max < 0.5, "max {max}°");
}
