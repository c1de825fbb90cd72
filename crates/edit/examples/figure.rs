//! Side-by-side crops for the docs: the face region of each image, scaled
//! to the same height, in a row.
//!
//! `cargo run --release -p kfm-edit --example figure -- OUT.png REPORT.json IMAGE...`
//! (REPORT: a fit report whose `fitted_landmarks` frame the crop; the crop's
//! side is `FIGURE_MARGIN` (default 1.5) times theirs.)

use image::{RgbImage, imageops};
use std::error::Error;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let [out, report, images @ ..] = &args[..] else {
        return Err("usage: figure OUT.png REPORT.json IMAGE...".into());
    };
    let fit = edit::read_fit(report)?;
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in &fit.fitted_landmarks {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    // A square around the landmarks, with room for the forehead.
    let margin: f64 = std::env::var("FIGURE_MARGIN")
        .ok()
        .and_then(|m| m.parse().ok())
        .unwrap_or(1.5);
    let side = (hi[0] - lo[0]).max(hi[1] - lo[1]) * margin;
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0 - 0.08 * side];
    const PANEL: u32 = 384;
    const GAP: u32 = 6;
    let n = images.len() as u32;
    let mut sheet = RgbImage::from_pixel(
        n * PANEL + (n.saturating_sub(1)) * GAP,
        PANEL,
        image::Rgb([255, 255, 255]),
    );
    for (k, path) in images.iter().enumerate() {
        let img = image::open(path)?.to_rgb8();
        let x0 = (centre[0] - side / 2.0).max(0.0) as u32;
        let y0 = (centre[1] - side / 2.0).max(0.0) as u32;
        let s = (side as u32).min(img.width() - x0).min(img.height() - y0);
        let crop = imageops::crop_imm(&img, x0, y0, s, s).to_image();
        let panel = imageops::resize(&crop, PANEL, PANEL, imageops::FilterType::Lanczos3);
        imageops::replace(&mut sheet, &panel, i64::from(k as u32 * (PANEL + GAP)), 0);
    }
    sheet.save(out)?;
    Ok(())
}
