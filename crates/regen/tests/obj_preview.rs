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
fn preview_shows_landmarks_over_the_mesh_and_a_turned_view() {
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
            texture: None,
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
        // The right panel, the head turned 45°: its centre is lit head, the
        // photo's blue baked into the texture, or the plain skin without a
        // photo, lit more than ambient alone.
        let centre = pic.get_pixel(PANEL + PANEL / 2, PANEL / 2).0;
        match photo {
            Some(_) => assert!(
                centre[2] > 120 && centre[2] > centre[0] + 60,
                "centre {centre:?}"
            ),
            None => assert!(
                centre[0] > 100 && centre[0] > centre[2],
                "centre {centre:?}"
            ),
        }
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
            texture: None,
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
        texture: None,
        caption: None,
    })
    .unwrap_err();
    assert!(matches!(e, RegenError::NoCamera(_)));
}

/// The test template with two flat parts: a pupil-coloured square in front
/// of the face and a tongue-coloured one deep inside the head.
fn template_with_parts() -> template::TemplateDb {
    let db = common::template();
    // Tilted to face a little downwards (normal (0, −0.6, 0.8)), so that the
    // eyes' highlight, which a flat square facing the light would show all
    // over, stays off it.
    let square = |centre: [f32; 3], half: f32| -> Vec<[f32; 3]> {
        let (e1, e2) = ([half, 0.0, 0.0], [0.0, 0.8 * half, 0.6 * half]);
        [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
            .map(|(a, b)| std::array::from_fn(|k| centre[k] + a * e1[k] + b * e2[k]))
            .to_vec()
    };
    let part = |name: &str, material, centre, half| {
        let one = square(centre, half);
        model::FacePart::try_new(
            name.to_owned(),
            material,
            4,
            vec![[0, 1, 2], [0, 2, 3]],
            one.iter()
                .copied()
                .cycle()
                .take(4 * common::IDENTITIES)
                .collect(),
            vec![[0.0; 3]; 4 * common::EXPRESSIONS],
            Vec::new(),
        )
        .unwrap()
    };
    db.with_parts(vec![
        part(
            "front",
            model::PartMaterial::Pupil,
            [0.035, 0.03, 0.13],
            0.012,
        ),
        part("inside", model::PartMaterial::Tongue, [0.0, 0.0, 0.0], 0.05),
    ])
    .unwrap()
}

/// Pixels of the panel starting at column `x0` for which `f` holds: their count and mean x.
fn where_(pic: &image::RgbImage, x0: u32, f: impl Fn([u8; 3]) -> bool) -> (usize, f64) {
    let (mut n, mut sx) = (0usize, 0.0);
    for y in 40..PANEL {
        for x in x0 + 1..x0 + PANEL {
            if f(pic.get_pixel(x, y).0) {
                n += 1;
                sx += f64::from(x - x0);
            }
        }
    }
    (n, if n > 0 { sx / n as f64 } else { f64::NAN })
}

#[test]
fn preview_shows_the_parts_depth_tested_in_both_panels() {
    let db = template_with_parts();
    let mesh = regenerate(&db, &common::typical_fit(&db)).unwrap();
    assert_eq!(mesh.parts().len(), 2);
    let fitted = mesh.projected_landmarks().unwrap().to_vec();
    let pic = preview(&PreviewInput {
        mesh: &mesh,
        input_landmarks: &fitted,
        photo: None,
        texture: None,
        caption: None,
    })
    .unwrap();
    // Near black and not the bluish grey of the right panel's background.
    let black = |p: [u8; 3]| p.iter().all(|&c| c < 40) && p[0] >= p[2];
    let tongue = |p: [u8; 3]| p[0] > 40 && f64::from(p[0]) > 1.7 * f64::from(p[1]);
    let background = |p: [u8; 3]| p[0] < 60 && p[2] < 70 && p[2] >= p[0];
    // The square in front of the face shows in both panels; the one inside
    // the head in neither (the z-buffer covers face and parts together).
    let (front_left, _) = where_(&pic, 0, black);
    let (front_right, front_x) = where_(&pic, PANEL, black);
    assert!(
        front_left > 300 && front_right > 300,
        "{front_left}, {front_right}"
    );
    assert_eq!(where_(&pic, PANEL, tongue).0, 0, "the inside part shows");
    // The right panel is the head turned 45° (the face to the viewer's
    // right): the square, 13 cm in front of the head's centre, lies right of
    // the head's middle, well beyond where a frontal view puts it.
    let (head, head_x) = where_(&pic, PANEL, |p| !background(p));
    assert!(head > 40_000, "{head} head pixels");
    assert!(
        front_x > head_x + 0.08 * f64::from(PANEL),
        "square at x {front_x}, head at {head_x}"
    );
    // The two panels show different views: the head's pixels differ.
    let differ = (40..PANEL)
        .flat_map(|y| (1..PANEL).map(move |x| (x, y)))
        .filter(|&(x, y)| pic.get_pixel(x, y) != pic.get_pixel(PANEL + x, y))
        .count();
    assert!(differ > 40_000, "{differ}");
}

#[test]
fn textured_preview_takes_the_photos_colours_and_the_given_texture() {
    let db = common::template();
    let mesh = regenerate(&db, &common::typical_fit(&db)).unwrap();
    // A blue photo: the baked head is blue, the untextured one skin-coloured.
    let photo = Photo::from_rgb(image::RgbImage::from_pixel(
        640,
        480,
        image::Rgb([40, 90, 210]),
    ))
    .unwrap();
    let bluish = |p: [u8; 3]| p[2] > p[0] + 40;
    let skin = |p: [u8; 3]| p[0] > p[2] + 30;
    let draw = |photo, texture| {
        preview(&PreviewInput {
            mesh: &mesh,
            input_landmarks: &[],
            photo,
            texture,
            caption: None,
        })
        .unwrap()
    };
    let textured = draw(Some(&photo), None);
    let plain = draw(None, None);
    for x0 in [0, PANEL] {
        let centre = textured.get_pixel(x0 + PANEL / 2, PANEL / 2).0;
        assert!(bluish(centre), "panel {x0}: {centre:?}");
        let centre = plain.get_pixel(x0 + PANEL / 2, PANEL / 2).0;
        assert!(skin(centre), "panel {x0}: {centre:?}");
    }
    // The right panel's head is blue throughout (its background is grey).
    let (blue, _) = where_(&textured, PANEL, bluish);
    assert!(blue > 40_000, "{blue}");
    // A texture baked beforehand is what the preview shows (the glb's own).
    let baked = regen::bake::bake_mesh(&mesh, &photo).unwrap();
    assert_eq!(draw(Some(&photo), Some(&baked)), textured);
    // One baked onto another mesh is refused.
    let wrong = regen::bake::BakedTexture {
        layout: regen::bake::UvLayout::cylindrical(&mesh.positions()[..3], &[[0, 1, 2]]),
        ..baked.clone()
    };
    let e = preview(&PreviewInput {
        mesh: &mesh,
        input_landmarks: &[],
        photo: Some(&photo),
        texture: Some(&wrong),
        caption: None,
    })
    .unwrap_err();
    assert!(matches!(e, RegenError::TextureMismatch(_)), "{e}");
}
