//! The texture baked from the camera example (`examples/camera.png`: a face
//! turned 34°, a camera held to its far side): the far cheek is not the
//! camera or the background behind it.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap
use kfm::regen::bake::{BAKE_HEIGHT, BAKE_WIDTH, bake_mesh};
use kfm::regen::{Photo, regenerate};
use kfm::template::{LoadOptions, NoProgress, TemplateSpec};
use kfm::{FitOptions, Fitter, dlm, template};
use std::path::Path;
use std::sync::Arc;

/// Mean absolute difference (8-bit levels, over channels) between the
/// texels of `u ∈ [u0, u1]`, `v ∈ [v0, v1]` and their mirror texels (`1 − u`).
fn mirror_difference(tex: &image::RgbImage, [u0, u1, v0, v1]: [f64; 4]) -> f64 {
    let (w, h) = (f64::from(BAKE_WIDTH), f64::from(BAKE_HEIGHT));
    let (mut sum, mut n) = (0.0, 0.0);
    for y in (v0 * h) as u32..(v1 * h) as u32 {
        for x in (u0 * w) as u32..(u1 * w) as u32 {
            let (a, b) = (
                tex.get_pixel(x, y).0,
                tex.get_pixel(BAKE_WIDTH - 1 - x, y).0,
            );
            sum += a
                .iter()
                .zip(b)
                .map(|(p, q)| f64::from(p.abs_diff(q)))
                .sum::<f64>()
                / 3.0;
            n += 1.0;
        }
    }
    sum / n
}

#[test]
fn the_camera_examples_far_cheek_is_skin_not_the_camera() {
    let db = match template::load(
        &TemplateSpec::Default,
        &LoadOptions::from_env(),
        &NoProgress,
    ) {
        Ok(db) => Arc::new(db),
        Err(e) => {
            assert!(
                std::env::var_os("CI").is_none()
                    && std::env::var_os("KFM_REQUIRE_ALL_CHECKS").is_none(),
                "the default template is missing: {e}"
            );
            eprintln!("kfm tests: SKIPPED: bake_examples: no default template ({e})");
            return;
        }
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let landmarks = dlm::read_landmarks(&root.join("examples/camera.json")).unwrap();
    let photo = Photo::open(&root.join("examples/camera.png")).unwrap();
    let fit = Fitter::new(Arc::clone(&db), &FitOptions::default())
        .unwrap()
        .fit(&landmarks)
        .unwrap();
    let mesh = regenerate(&*db, &fit).unwrap();
    let tex = bake_mesh(&mesh, &photo).unwrap().image;
    // The face turns its +x side (u > ½) away from the camera. Its cheek
    // (beside the nose, down to the jaw) shows the camera body and the
    // bright background between it and the nose in the photo; baked from
    // there (the bake before the mirror of the turned side, with the skin
    // test alone) it differed from the near cheek by 17.5 levels on average
    // over u ∈ [0.54, 0.64] in `kfm fit`'s glb; taken from the mirror, 6.8
    // to 9.5 as the default fit changed. Since the canonical head frame and
    // the robust jaw the fit turns the face further (yaw 35.5° against
    // 32.4°; the photo's is larger still) and its far outline lies nearer
    // the nose, so u > 0.60 is the fill beyond the outline (16.9 levels
    // over the old box, most of it there). Over the cheek inside the
    // outline, u ∈ [0.54, 0.60], the difference is 11.0 (6.1 with the
    // earlier fit): the far cheek's own photo skin is lighter; the three.js
    // renders at 0°, 45° and 90° show no camera or background on it.
    assert!(fit.pose.yaw_deg > 20.0, "yaw {}", fit.pose.yaw_deg);
    let far_cheek = [0.54, 0.60, 0.45, 0.8];
    let d = mirror_difference(&tex, far_cheek);
    eprintln!("far cheek vs mirror: {d:.1} levels");
    assert!(
        d < 12.5,
        "the far cheek differs from the near one by {d:.1} levels"
    );
}
