//! Fits an example landmark file (`examples/NAME.json` with `examples/NAME.png`
//! at the repo root; NAME defaults to `astronaut`) with a synthetic template
//! database and writes the textured glb, the OBJ and the preview:
//! `cargo run --release --example regen_astronaut -- DIR [NAME]`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests and examples may unwrap
use kfm::regen::{Photo, PreviewInput, regenerate, write_glb, write_obj, write_preview};
use kfm::{FitOptions, Fitter, dlm, template};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "regen-astronaut".into()),
    );
    std::fs::create_dir_all(&dir)?;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let name = std::env::args()
        .nth(2)
        .unwrap_or_else(|| "astronaut".into());
    let landmarks = dlm::read_landmarks(&root.join(format!("examples/{name}.json")))?;
    let photo = Photo::open(&root.join(format!("examples/{name}.png")))?;
    let db = Arc::new(template::synthetic::generate(
        &template::synthetic::SyntheticSpec::new(20, 20, 7),
    ));
    let fitter = Fitter::new(Arc::clone(&db), &FitOptions::default())?;
    let fit = fitter.fit(&landmarks)?;
    let t = Instant::now();
    let mesh = regenerate(&*db, &fit)?;
    let regen_ms = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    write_glb(&dir.join(format!("{name}.glb")), &mesh, Some(&photo))?;
    let glb_ms = t.elapsed().as_secs_f64() * 1e3;
    write_obj(&dir.join(format!("{name}.obj")), &mesh, Some(&photo))?;
    let input: Vec<[f64; 2]> = landmarks.points().iter().map(|p| [p[0], p[1]]).collect();
    let caption = format!(
        "kendall error {:.4}  nme {:.3}  yaw {:.1}  pitch {:.1}  roll {:.1}",
        fit.kendall_error, fit.nme, fit.pose.yaw_deg, fit.pose.pitch_deg, fit.pose.roll_deg
    );
    let preview = PreviewInput {
        mesh: &mesh,
        input_landmarks: &input,
        photo: Some(&photo),
        texture: None,
        caption: Some(&caption),
    };
    write_preview(&dir.join(format!("{name}-preview.png")), &preview)?;
    println!(
        "{caption}\nregenerate {regen_ms:.2} ms, textured glb {glb_ms:.2} ms; wrote {}",
        dir.display()
    );
    Ok(())
}
