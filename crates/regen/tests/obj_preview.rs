//! OBJ output (read back with `tobj`) and preview pictures.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests and examples may unwrap
mod common;

use regen::preview::PANEL;
use regen::{Photo, PreviewInput, RegenError, preview, regenerate, write_obj, write_preview};

fn load(path: &std::path::Path) -> (Vec<tobj::Model>, Vec<tobj::Material>) {
    let opts = tobj::LoadOptions {
        single_index: true,
        triangulate: false,
        ..Default::default()
    };
    let (models, materials) = tobj::load_obj(path, &opts).unwrap();
    (models, materials.unwrap())
}

#[test]
fn textured_obj_has_the_baked_texture_and_one_material() {
    let db = common::template();
    let fit = common::typical_fit(&db);
    let mesh = regenerate(&db, &fit).unwrap();
    let photo = Photo::from_rgb(common::photo_image(640, 480)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("face.obj");
    write_obj(&path, &mesh, Some(&photo)).unwrap();
    // The texture the glb embeds: the photo baked into the head's layout.
    let baked = regen::bake::bake_mesh(&mesh, &photo).unwrap();
    assert_eq!(
        std::fs::read(dir.path().join("face_texture.png")).unwrap(),
        baked.png
    );
    let (models, materials) = load(&path);
    let names: Vec<&str> = materials.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["face"]);
    assert_eq!(
        materials[0].diffuse_texture.as_deref(),
        Some("face_texture.png")
    );
    assert_eq!(models.len(), 1);
    assert_eq!(models[0].mesh.indices.len() / 3, mesh.triangles().len());
    // One `v` per mesh vertex (landmark indices hold), one `vt` per layout vertex.
    let text = std::fs::read_to_string(&path).unwrap();
    let rows = |tag: &str| -> Vec<Vec<f64>> {
        text.lines()
            .filter_map(|l| l.strip_prefix(tag))
            .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
            .collect()
    };
    let (v, vt) = (rows("v "), rows("vt "));
    let n = mesh.positions().len();
    assert_eq!(
        (v.len(), vt.len(), rows("vn ").len()),
        (n, baked.layout.uvs().len(), n)
    );
    assert!(vt.len() > n, "seam copies of texture coordinates");
    for (k, p) in mesh.positions().iter().enumerate() {
        for c in 0..3 {
            assert!((v[k][c] - f64::from(p[c])).abs() < 1e-6);
        }
    }
    // Faces: v/vt/vn with v the original vertex of the layout's vt.
    let faces: Vec<Vec<[usize; 3]>> = text
        .lines()
        .filter_map(|l| l.strip_prefix("f "))
        .map(|l| {
            l.split_whitespace()
                .map(|c| {
                    let i: Vec<usize> = c.split('/').map(|x| x.parse().unwrap()).collect();
                    [i[0] - 1, i[1] - 1, i[2] - 1]
                })
                .collect()
        })
        .collect();
    for (f, t) in faces.iter().zip(baked.layout.triangles()) {
        for (corner, &k) in f.iter().zip(t) {
            assert_eq!(corner[1], k as usize);
            let orig = if corner[1] < n {
                corner[1]
            } else {
                baked.layout.duplicates()[corner[1] - n] as usize
            };
            assert_eq!((corner[0], corner[2]), (orig, orig));
        }
    }
    // vt = (u, 1 − v) of the layout.
    for (t, uv) in vt.iter().zip(baked.layout.uvs()) {
        assert!((t[0] - f64::from(uv[0])).abs() < 1e-6);
        assert!((t[1] - (1.0 - f64::from(uv[1]))).abs() < 1e-6);
    }
}

#[test]
fn plain_obj_is_a_single_file() {
    let db = common::template();
    let mesh = regen::FaceMesh::from_template(&db, 0, 0);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.obj");
    write_obj(&path, &mesh, None).unwrap();
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    let opts = tobj::LoadOptions {
        single_index: true,
        ..Default::default()
    };
    let (models, _) = tobj::load_obj(&path, &opts).unwrap();
    assert_eq!(models[0].mesh.indices.len(), mesh.triangles().len() * 3);
    assert_eq!(models[0].mesh.normals.len(), mesh.positions().len() * 3);
}

#[test]
fn a_failed_obj_write_leaves_no_file_behind() {
    let db = common::template();
    let mesh = regenerate(&db, &common::typical_fit(&db)).unwrap();
    let photo = Photo::from_rgb(common::photo_image(64, 48)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    // The OBJ's own name is taken by a non-empty directory: the texture and
    // the .mtl get written first, then the rename of the OBJ fails.
    let path = dir.path().join("face.obj");
    std::fs::create_dir(&path).unwrap();
    std::fs::write(path.join("x"), b"x").unwrap();
    let e = write_obj(&path, &mesh, Some(&photo)).unwrap_err();
    assert!(
        matches!(&e, RegenError::Write { path: p, .. } if p == &path),
        "{e}"
    );
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left, ["face.obj"], "only the blocking directory is left");
}

/// Pixels of the picture within `r` of a point, counted when `pred` holds.
fn count_near(img: &image::RgbImage, c: [f64; 2], r: f64, pred: impl Fn([u8; 3]) -> bool) -> usize {
    let mut n = 0;
    for y in (c[1] - r).max(0.0) as u32..((c[1] + r) as u32).min(img.height()) {
        for x in (c[0] - r).max(0.0) as u32..((c[0] + r) as u32).min(img.width()) {
            if pred(img.get_pixel(x, y).0) {
                n += 1;
            }
        }
    }
    n
}

#[test]
fn preview_shows_landmarks_and_a_shaded_mesh() {
    let db = common::template();
    let mesh = regenerate(&db, &common::typical_fit(&db)).unwrap();
    let fitted = mesh.projected_landmarks().unwrap();
    // Input landmarks shifted 30 px right of the fitted ones.
    let input: Vec<[f64; 2]> = fitted.iter().map(|p| [p[0] + 30.0, p[1]]).collect();
    let photo = Photo::from_rgb(image::RgbImage::from_pixel(
        640,
        480,
        image::Rgb([20, 20, 200]),
    ))
    .unwrap();
    for photo in [Some(&photo), None] {
        let pic = preview(&PreviewInput {
            mesh: &mesh,
            input_landmarks: &input,
            photo,
            caption: Some("nme 0.01"),
        })
        .unwrap();
        assert_eq!(pic.width(), 2 * PANEL);
        assert!(pic.height() > PANEL);
        let green = |p: [u8; 3]| p[1] > 180 && p[0] < 120 && p[2] < 150;
        let red = |p: [u8; 3]| p[0] > 200 && p[1] < 110 && p[2] < 130;
        let yellow = |p: [u8; 3]| p[0] > 200 && p[1] > 170 && p[2] < 110;
        let (g, r, y) = (
            count_near(
                &pic,
                [PANEL as f64 / 2.0, PANEL as f64 / 2.0],
                PANEL as f64 / 2.0,
                green,
            ),
            count_near(
                &pic,
                [PANEL as f64 / 2.0, PANEL as f64 / 2.0],
                PANEL as f64 / 2.0,
                red,
            ),
            count_near(
                &pic,
                [PANEL as f64 / 2.0, PANEL as f64 / 2.0],
                PANEL as f64 / 2.0,
                yellow,
            ),
        );
        assert!(
            g > 68 * 10 && r > 68 * 8 && y > 68 * 5,
            "green {g}, red {r}, yellow {y}"
        );
        // The right panel: the centre is shaded skin, lit more than ambient alone.
        let centre = pic.get_pixel(PANEL + PANEL / 2, PANEL / 2).0;
        assert!(
            centre[0] > 100 && centre[0] > centre[2],
            "centre {centre:?}"
        );
        // Its corners are background.
        let corner = pic.get_pixel(2 * PANEL - 3, PANEL - 3).0;
        assert!(corner[0] < 60, "corner {corner:?}");
    }
}

#[test]
fn preview_is_written_as_png_and_needs_a_camera() {
    let db = common::template();
    let mesh = regenerate(&db, &common::typical_fit(&db)).unwrap();
    let fitted = mesh.projected_landmarks().unwrap().to_vec();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("preview.png");
    write_preview(
        &path,
        &PreviewInput {
            mesh: &mesh,
            input_landmarks: &fitted,
            photo: None,
            caption: None,
        },
    )
    .unwrap();
    let img = image::open(&path).unwrap();
    assert_eq!(img.width(), 2 * PANEL);
    let unposed = regen::FaceMesh::from_template(&db, 0, 0);
    let e = preview(&PreviewInput {
        mesh: &unposed,
        input_landmarks: &fitted,
        photo: None,
        caption: None,
    })
    .unwrap_err();
    assert!(matches!(e, RegenError::NoCamera(_)));
}
