//! The preview of the example astronaut with the default template shows what
//! the glb shows: eyeballs in the eye openings (not the inside of the head),
//! the mouth's parts in the grin, the baked photo; and a second view at 45° yaw.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap
use kfm::regen::preview::{Crop, PANEL};
use kfm::regen::{Photo, PreviewInput, preview, regenerate};
use kfm::template::{LoadOptions, NoProgress, TemplateSpec};
use kfm::{FitOptions, Fitter, dlm, template};
use std::path::Path;
use std::sync::Arc;

/// The mean of some landmarks.
fn mean(points: &[[f64; 2]]) -> [f64; 2] {
    let n = points.len() as f64;
    let s = points
        .iter()
        .fold([0.0; 2], |a, p| [a[0] + p[0], a[1] + p[1]]);
    [s[0] / n, s[1] / n]
}

#[test]
fn the_astronauts_preview_shows_eyeballs_the_mouth_and_the_texture() {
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
            eprintln!("kfm tests: SKIPPED: preview_parts: no default template ({e})");
            return;
        }
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let landmarks = dlm::read_landmarks(&root.join("examples/astronaut.json")).unwrap();
    let photo = Photo::open(&root.join("examples/astronaut.png")).unwrap();
    let fit = Fitter::new(Arc::clone(&db), &FitOptions::default())
        .unwrap()
        .fit(&landmarks)
        .unwrap();
    let mesh = regenerate(&*db, &fit).unwrap();
    let fitted = mesh.projected_landmarks().unwrap();
    for photo in [None, Some(&photo)] {
        // No input landmarks: nothing drawn over the eyes but the fitted rings.
        let input = PreviewInput {
            mesh: &mesh,
            input_landmarks: &[],
            photo,
            texture: None,
            caption: None,
        };
        let pic = preview(&input).unwrap();
        let crop = Crop::of(&input).unwrap();
        let at = |p: [f64; 2]| {
            let q = crop.to_panel(p);
            pic.get_pixel(q[0] as u32, q[1] as u32).0
        };
        // The middle of each eye (between the upper and lower lids, away from
        // the landmark rings) is the iris or pupil: dark and not skin. The
        // hollow openings of a face without its parts show the lit inside
        // of the head there, skin-coloured.
        for (upper, lower) in [([37, 38], [40, 41]), ([43, 44], [46, 47])] {
            let centre = mean(&[
                fitted[upper[0]],
                fitted[upper[1]],
                fitted[lower[0]],
                fitted[lower[1]],
            ]);
            let c = at(centre);
            let sum: u32 = c.iter().map(|&v| u32::from(v)).sum();
            assert!(
                sum < 3 * 110,
                "photo {}: eye at {centre:?} is {c:?}",
                photo.is_some()
            );
        }
        // Between the inner lips of the grin: the mouth's parts (the
        // tongue), far redder than the skin a hollow mouth shows there.
        let mouth = at(mean(&[fitted[62], fitted[66]]));
        assert!(
            f64::from(mouth[0]) > 1.7 * f64::from(mouth[1]),
            "photo {}: mouth {mouth:?}",
            photo.is_some()
        );
        // The right panel holds a head.
        let head = (40..PANEL)
            .flat_map(|y| (PANEL + 1..2 * PANEL).map(move |x| (x, y)))
            .filter(|&(x, y)| pic.get_pixel(x, y).0[0] > 90)
            .count();
        assert!(head > 50_000, "{head} head pixels in the turned view");
        if photo.is_some() {
            // The cheeks take the photo's colour (the baked texture).
            let cheek = mean(&[fitted[3], fitted[31]]);
            let shown = at(cheek);
            let real = crop_photo(&photo_image(&root.join("examples/astronaut.png")), cheek);
            let diff: i32 = shown
                .iter()
                .zip(real)
                .map(|(&a, b)| (i32::from(a) - i32::from(b)).abs())
                .sum();
            assert!(diff < 3 * 40, "cheek {shown:?}, photo {real:?}");
        }
    }
}

fn photo_image(path: &Path) -> image::RgbImage {
    image::open(path).unwrap().to_rgb8()
}

fn crop_photo(img: &image::RgbImage, p: [f64; 2]) -> [u8; 3] {
    img.get_pixel(p[0].round() as u32, p[1].round() as u32).0
}
