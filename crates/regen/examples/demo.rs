//! Writes every output of this crate for a hand-made fit of the small test
//! head into a directory: `cargo run -p kfm-regen --example demo -- DIR`.
//! (Look at DIR/preview.png; validate the glbs with tools/gltf-validate.)
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests and examples may unwrap
#[path = "../tests/common/mod.rs"]
mod common;

use regen::{Photo, PreviewInput, regenerate, write_glb, write_obj, write_preview};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "regen-demo".into()),
    );
    std::fs::create_dir_all(&dir)?;
    let db = common::template();
    let fit = common::typical_fit(&db);
    let mesh = regenerate(&db, &fit)?;
    let photo = Photo::from_rgb(common::photo_image(640, 480))?;
    write_glb(&dir.join("face.glb"), &mesh, None)?;
    write_glb(&dir.join("face-textured.glb"), &mesh, Some(&photo))?;
    write_obj(&dir.join("face.obj"), &mesh, Some(&photo))?;
    // "Input" landmarks: the fitted ones, pushed about a little.
    let fitted = mesh.projected_landmarks().ok_or("no camera")?;
    let input: Vec<[f64; 2]> = fitted
        .iter()
        .enumerate()
        .map(|(k, p)| {
            [
                p[0] + 4.0 * (k as f64 * 1.3).sin(),
                p[1] + 4.0 * (k as f64 * 0.7).cos(),
            ]
        })
        .collect();
    let caption = format!(
        "yaw {:.1}  pitch {:.1}  roll {:.1}  scale {:.0} px/m",
        fit.pose.yaw_deg, fit.pose.pitch_deg, fit.pose.roll_deg, fit.camera.scale
    );
    for (name, photo) in [("preview.png", Some(&photo)), ("preview-canvas.png", None)] {
        let input = PreviewInput {
            mesh: &mesh,
            input_landmarks: &input,
            photo,
            texture: None,
            caption: Some(&caption),
        };
        write_preview(&dir.join(name), &input)?;
    }
    println!("wrote {}", dir.display());
    Ok(())
}
