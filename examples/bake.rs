//! Fits an example photo's landmarks with the default template and writes the
//! photo baked into the head's own texture layout (`regen::bake`):
//! `cargo run --release --example bake -- OUT.png [NAME]`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // examples may unwrap
use kfm::regen::bake::{BakeInput, UvLayout, bake};
use kfm::regen::{Photo, regenerate};
use kfm::template::{LoadOptions, NoProgress, TemplateSpec};
use kfm::{FitOptions, Fitter, dlm, template};
use std::path::{Path, PathBuf};
use std::sync::Arc;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "bake.png".into()));
    let name = std::env::args()
        .nth(2)
        .unwrap_or_else(|| "astronaut".into());
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let landmarks = dlm::read_landmarks(&root.join(format!("examples/{name}.json")))?;
    let photo = Photo::open(&root.join(format!("examples/{name}.png")))?;
    let db = Arc::new(template::load(
        &TemplateSpec::Default,
        &LoadOptions::from_env(),
        &NoProgress,
    )?);
    let fit = Fitter::new(Arc::clone(&db), &FitOptions::default())?.fit(&landmarks)?;
    let mesh = regenerate(&*db, &fit)?;
    let layout = UvLayout::cylindrical(db.vertices(0, 0), db.triangles());
    let lm: [[f64; 2]; 68] = fit.fitted_landmarks.clone().try_into().unwrap();
    let t = std::time::Instant::now();
    let tex = bake(&BakeInput {
        positions: mesh.positions(),
        normals: mesh.normals(),
        layout: &layout,
        image_from_model: mesh.image_from_model().unwrap(),
        perspective: mesh.perspective(),
        landmarks: &lm,
        photo: photo.image(),
    });
    println!(
        "bake {:.1} ms, {} seam copies",
        t.elapsed().as_secs_f64() * 1e3,
        layout.duplicates().len()
    );
    tex.save(&out)?;
    Ok(())
}
