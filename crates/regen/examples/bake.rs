//! Fits an example photo's landmarks with the default template and writes the
//! baked texture (`bake.png`): `cargo run --release -p kfm-regen --example bake -- OUT.png [NAME]`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // examples may unwrap
use psks::{FitOptions, Fitter};
use regen::bake::{BakeInput, UvLayout, bake};
use regen::{Photo, regenerate};
use std::path::{Path, PathBuf};
use template::{LoadOptions, NoProgress, TemplateSpec};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "bake.png".into()));
    let name = std::env::args()
        .nth(2)
        .unwrap_or_else(|| "astronaut".into());
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let landmarks = dlm::read_landmarks(&root.join(format!("examples/{name}.json")))?;
    let photo = Photo::open(&root.join(format!("examples/{name}.png")))?;
    let db = template::load(
        &TemplateSpec::Default,
        &LoadOptions::from_env(),
        &NoProgress,
    )?;
    let fit = Fitter::new(&db, &FitOptions::default()).fit(&landmarks)?;
    let mesh = regenerate(&db, &fit)?;
    let layout = UvLayout::cylindrical(db.vertices(0, 0), db.triangles());
    let lm: [[f64; 2]; 68] = fit.fitted_landmarks.clone().try_into().unwrap();
    let t = std::time::Instant::now();
    let tex = bake(&BakeInput {
        positions: mesh.positions(),
        normals: mesh.normals(),
        layout: &layout,
        image_from_model: mesh.image_from_model().unwrap(),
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
