//! The re-rendered photo on a synthetic template and the example photo.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::sync::Arc;

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples")
        .join(name)
}

fn setup() -> (Arc<dyn model::FaceModel>, model::Fit, regen::Photo) {
    let spec: template::synthetic::SyntheticSpec = "12x20:5".parse().unwrap();
    let db = Arc::new(template::synthetic::generate(&spec));
    let landmarks = dlm::read_landmarks(&example("astronaut.json")).unwrap();
    let fit = fit::fit(&db, &landmarks, &fit::FitOptions::default()).unwrap();
    let model = edit::face_model_for(&db, &fit).unwrap();
    let photo = regen::Photo::open(&example("astronaut.png")).unwrap();
    (model, fit, photo)
}

fn render(settings: &[&str], base: edit::Base) -> (regen::Photo, edit::PhotoEdit) {
    let (model, fit, photo) = setup();
    let change = edit::ExpressionEdit {
        base,
        settings: settings.iter().map(|s| s.parse().unwrap()).collect(),
    };
    let e = edit::edit_fit(&*model, &fit, Path::new("face.json"), &change).unwrap();
    let original = regen::regenerate(&*model, &e.original).unwrap();
    let edited = regen::regenerate(&*model, &e.edited).unwrap();
    let out = edit::render_edit(&original, &edited, &photo, Path::new("photo.png")).unwrap();
    (photo, out)
}

#[test]
fn an_edit_changes_the_photo_only_where_the_mask_is_not_zero() {
    let (photo, out) = render(&["mouth_stretch=1", "brow_raiser=1"], edit::Base::Neutral);
    let (w, _) = photo.image().dimensions();
    let mut changed = 0;
    for (x, y, p) in out.image.enumerate_pixels() {
        let m = out.mask[(y * w + x) as usize];
        if m == 0.0 {
            assert_eq!(p, photo.image().get_pixel(x, y), "({x}, {y})");
        } else if p != photo.image().get_pixel(x, y) {
            changed += 1;
        }
    }
    assert!(changed > 500, "{changed}");
    assert!(out.stats.mouth_pixels > 0, "{:?}", out.stats);
}

#[test]
fn an_unchanged_edit_reproduces_the_photo_inside_the_mask() {
    let (photo, out) = render(&[], edit::Base::Fitted);
    let (w, _) = photo.image().dimensions();
    let (mut sum, mut n) = (0.0, 0usize);
    for (x, y, p) in out.image.enumerate_pixels() {
        if out.mask[(y * w + x) as usize] > 0.99 {
            let q = photo.image().get_pixel(x, y);
            sum += (0..3)
                .map(|k| (f64::from(p[k]) - f64::from(q[k])).abs())
                .sum::<f64>()
                / 3.0;
            n += 1;
        }
    }
    let mean = sum / n as f64;
    eprintln!("unchanged edit: mean |Δ| {mean:.2} / 255 over {n} pixels inside the mask");
    assert!(n > 1000 && mean < 4.0, "mean |Δ| {mean} over {n} pixels");
}
