//! Photo decoding and the projection of a photo onto a mesh (visibility).
#![allow(clippy::unwrap_used, clippy::needless_range_loop)] // tests may unwrap; index loops mirror the math
mod common;

use regen::{Photo, PhotoFormat, RegenError, project, project_photo, regenerate};
use template::TemplateDb;

/// A UV sphere of `rings × segments` around `centre`.
fn sphere(
    centre: [f64; 3],
    radius: f64,
    offset: u32,
    positions: &mut Vec<[f32; 3]>,
    triangles: &mut Vec<[u32; 3]>,
) {
    let (rings, segments) = (24u32, 32u32);
    let idx = |r: u32, s: u32| offset + r * segments + s % segments;
    for r in 0..=rings {
        for s in 0..segments {
            let th = std::f64::consts::PI * f64::from(r) / f64::from(rings);
            let ph = 2.0 * std::f64::consts::PI * f64::from(s) / f64::from(segments);
            let d = [th.sin() * ph.sin(), th.cos(), th.sin() * ph.cos()];
            positions.push(std::array::from_fn(|c| (centre[c] + radius * d[c]) as f32));
        }
    }
    for r in 0..rings {
        for s in 0..segments {
            triangles.push([idx(r, s), idx(r + 1, s), idx(r, s + 1)]);
            triangles.push([idx(r, s + 1), idx(r + 1, s), idx(r + 1, s + 1)]);
        }
    }
}

/// A big ball with a small ball in front of it (+z, toward the camera at zero pose).
fn occluder_db() -> (TemplateDb, usize) {
    let (mut p, mut t) = (Vec::new(), Vec::new());
    sphere([0.0; 3], 0.1, 0, &mut p, &mut t);
    let big_triangles = t.len();
    let n = p.len() as u32;
    sphere([0.0, 0.0, 0.2], 0.03, n, &mut p, &mut t);
    let v = p.len();
    let landmarks: [u32; 68] = std::array::from_fn(|k| k as u32 * 3);
    let db = TemplateDb::from_parts(
        "balls".into(),
        "test".into(),
        vec!["a".into()],
        vec!["neutral".into()],
        t,
        None,
        v,
        p,
        landmarks,
    )
    .unwrap();
    (db, big_triangles)
}

#[test]
fn triangles_hidden_behind_the_small_ball_are_not_textured() {
    let (db, big) = occluder_db();
    let fit = common::fit(
        &db,
        vec![1.0],
        vec![1.0],
        [0.0, 0.0, 0.0],
        1000.0,
        [200.0, 200.0],
    );
    let mesh = regenerate(&db, &fit).unwrap();
    let photo = Photo::from_rgb(common::photo_image(400, 400)).unwrap();
    let proj = project_photo(&mesh, &photo).unwrap();
    let m = mesh.image_from_model().unwrap();
    let (mut hidden, mut open) = (0, 0);
    for (k, tri) in mesh.triangles()[..big].iter().enumerate() {
        let pts = tri.map(|i| mesh.positions()[i as usize].map(f64::from));
        let centre: [f64; 3] = std::array::from_fn(|c| pts.iter().map(|p| p[c]).sum::<f64>() / 3.0);
        let px = project(m, centre);
        let r = ((px[0] - 200.0).powi(2) + (px[1] - 200.0).powi(2)).sqrt();
        // The front of the big ball: z > 0.06 (normal z > 0.6, well above MIN_FACING).
        if centre[2] > 0.06 {
            if r < 20.0 {
                // Behind the small ball (radius 30 px in the image).
                assert!(
                    !proj.textured()[k],
                    "triangle {k} at {r:.1} px is behind the small ball"
                );
                hidden += 1;
            } else if r > 40.0 {
                assert!(
                    proj.textured()[k],
                    "triangle {k} at {r:.1} px is in plain view"
                );
                open += 1;
            }
        }
        // The back of the big ball faces away.
        if centre[2] < -0.02 {
            assert!(!proj.textured()[k]);
        }
    }
    assert!(hidden > 4 && open > 4, "hidden {hidden}, open {open}");
    // The small ball's front is textured.
    let small_front = mesh.triangles()[big..]
        .iter()
        .zip(&proj.textured()[big..])
        .filter(|(t, _)| t.iter().all(|&i| mesh.positions()[i as usize][2] > 0.225))
        .collect::<Vec<_>>();
    assert!(!small_front.is_empty() && small_front.iter().all(|(_, lit)| **lit));
}

#[test]
fn triangles_outside_the_photo_are_not_textured() {
    let (db, big) = occluder_db();
    // The balls' centre at the photo's right edge: its right half is outside.
    let fit = common::fit(
        &db,
        vec![1.0],
        vec![1.0],
        [0.0, 0.0, 0.0],
        1000.0,
        [399.0, 200.0],
    );
    let mesh = regenerate(&db, &fit).unwrap();
    let photo = Photo::from_rgb(common::photo_image(400, 400)).unwrap();
    let proj = project_photo(&mesh, &photo).unwrap();
    for (k, t) in mesh.triangles()[..big].iter().enumerate() {
        if t.iter().any(|&i| mesh.positions()[i as usize][0] > 0.001) {
            assert!(!proj.textured()[k], "triangle {k} is outside the photo");
        }
    }
}

#[test]
fn photos_decode_png_and_jpeg_and_name_the_file_otherwise() {
    let dir = tempfile::tempdir().unwrap();
    let img = common::photo_image(32, 16);
    for (name, format) in [("a.png", PhotoFormat::Png), ("a.jpg", PhotoFormat::Jpeg)] {
        let path = dir.path().join(name);
        img.save(&path).unwrap();
        let photo = Photo::open(&path).unwrap();
        assert_eq!(
            (photo.width(), photo.height(), photo.format()),
            (32, 16, format)
        );
        assert_eq!(photo.encoded(), std::fs::read(&path).unwrap());
    }
    let text = dir.path().join("notes.png");
    std::fs::write(&text, b"not an image at all").unwrap();
    let e = Photo::open(&text).unwrap_err();
    assert!(matches!(&e, RegenError::Photo { path, .. } if path == &text));
    assert!(e.to_string().contains("notes.png"), "{e}");
    // A truncated PNG: right magic, broken body.
    let png = dir.path().join("a.png");
    let bytes = std::fs::read(&png).unwrap();
    let cut = dir.path().join("cut.png");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    assert!(matches!(Photo::open(&cut), Err(RegenError::Photo { .. })));
    // Missing file.
    let e = Photo::open(&dir.path().join("missing.jpg")).unwrap_err();
    assert!(e.to_string().contains("missing.jpg"));
}

#[test]
fn skin_colour_comes_from_the_cheeks() {
    let db = common::template();
    let fit = common::typical_fit(&db);
    let mesh = regenerate(&db, &fit).unwrap();
    let photo = Photo::from_rgb(image::RgbImage::from_pixel(
        640,
        480,
        image::Rgb([180, 120, 90]),
    ))
    .unwrap();
    assert_eq!(project_photo(&mesh, &photo).unwrap().skin(), [180, 120, 90]);
    // Off the photo entirely: the default.
    let far = common::fit(
        &db,
        fit.identity_weights.clone(),
        fit.expression_weights.clone(),
        [0.0; 3],
        1000.0,
        [-5000.0, -5000.0],
    );
    let mesh = regenerate(&db, &far).unwrap();
    let proj = project_photo(&mesh, &photo).unwrap();
    assert_eq!(proj.skin(), regen::photo::DEFAULT_SKIN);
    assert!(proj.textured().iter().all(|t| !t));
}
