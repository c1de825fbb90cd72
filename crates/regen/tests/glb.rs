//! glb output: read back with the `gltf` crate, and checked by the Khronos
//! validator (`tools/gltf-validate`) when it is installed — required when `CI` is set.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests and examples may unwrap
mod common;

use regen::{
    Photo, RegenOptions, glb_bytes, project, regenerate, regenerate_with, write_glb, write_mesh_glb,
};
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs the Khronos validator on `file`; skips (with a notice) when it is not
/// installed, unless `CI` is set, where a missing validator fails the test.
fn validate(file: &Path) {
    let tool = repo_root().join("tools/gltf-validate");
    if !tool.join("node_modules/gltf-validator").exists() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI is set but the glTF validator is not installed: run `npm ci --prefix tools/gltf-validate`"
        );
        eprintln!(
            "skipping the glTF validator (run `npm ci --prefix tools/gltf-validate` to enable it)"
        );
        return;
    }
    let out = Command::new("node")
        .arg(tool.join("validate.mjs"))
        .arg(file)
        .output()
        .expect("node runs");
    let report = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "validator failed on {}:\n{report}\n{}",
        file.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value =
        serde_json::from_str(report.trim()).expect("validator prints JSON");
    assert_eq!(json["errors"], 0, "{report}");
    // Warnings are not errors, but this writer should not produce any either.
    assert_eq!(json["warnings"], 0, "{report}");
}

fn read_back(bytes: &[u8]) -> gltf::Gltf {
    gltf::Gltf::from_slice(bytes).expect("parses as glTF")
}

fn positions(doc: &gltf::Gltf, prim: &gltf::Primitive<'_>) -> Vec<[f32; 3]> {
    let blob = doc.blob.as_deref().expect("has a BIN chunk");
    prim.reader(|_| Some(blob))
        .read_positions()
        .expect("has positions")
        .collect()
}

#[test]
fn plain_glb_round_trips_and_validates() {
    let db = common::template();
    let fit = common::typical_fit(&db);
    let mesh = regenerate_with(
        &db,
        &fit,
        &RegenOptions {
            morph_targets: false,
        },
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("plain.glb");
    write_glb(&path, &mesh, None).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let doc = read_back(&bytes);
    assert_eq!(doc.meshes().len(), 1);
    assert_eq!(doc.nodes().len(), 1);
    let gmesh = doc.meshes().next().unwrap();
    let prims: Vec<_> = gmesh.primitives().collect();
    assert_eq!(prims.len(), 1);
    let p = &prims[0];
    let pos = p.get(&gltf::Semantic::Positions).unwrap();
    assert_eq!(pos.count(), mesh.positions().len());
    // min/max are the exact bounds.
    let min: Vec<f32> = serde_json::from_value(pos.min().unwrap()).unwrap();
    let max: Vec<f32> = serde_json::from_value(pos.max().unwrap()).unwrap();
    for c in 0..3 {
        let lo = mesh
            .positions()
            .iter()
            .map(|q| q[c])
            .fold(f32::INFINITY, f32::min);
        let hi = mesh
            .positions()
            .iter()
            .map(|q| q[c])
            .fold(f32::NEG_INFINITY, f32::max);
        assert_eq!((min[c], max[c]), (lo, hi));
    }
    assert_eq!(positions(&doc, p), mesh.positions());
    let blob = doc.blob.as_deref().unwrap();
    let indices: Vec<u32> = p
        .reader(|_| Some(blob))
        .read_indices()
        .unwrap()
        .into_u32()
        .collect();
    assert_eq!(indices, mesh.triangles().as_flattened());
    let normals: Vec<[f32; 3]> = p.reader(|_| Some(blob)).read_normals().unwrap().collect();
    assert_eq!(normals, mesh.normals());
    // The template's uvs are carried as TEXCOORD_0.
    assert!(p.get(&gltf::Semantic::TexCoords(0)).is_some());
    assert!(p.morph_targets().next().is_none());
    // The landmark vertices of the glb project to the fitted landmarks.
    let extras: serde_json::Value =
        serde_json::from_str(gmesh.extras().as_ref().unwrap().get()).unwrap();
    let lv: Vec<u32> = serde_json::from_value(extras["landmarkVertices"].clone()).unwrap();
    assert_eq!(lv, mesh.landmark_vertices());
    let glb_pos = positions(&doc, p);
    let m = mesh.image_from_model().unwrap();
    for (k, &v) in lv.iter().enumerate() {
        let a = project(m, glb_pos[v as usize].map(f64::from));
        let b = project(m, mesh.landmarks()[k]);
        assert!((a[0] - b[0]).abs() < 0.01 && (a[1] - b[1]).abs() < 0.01);
    }
    validate(&path);
}

#[test]
fn morph_targets_round_trip_and_validate() {
    let db = common::template();
    let fit = common::typical_fit(&db);
    let mesh = regenerate(&db, &fit).unwrap();
    let bytes = glb_bytes(&mesh, None).unwrap();
    let doc = read_back(&bytes);
    let gmesh = doc.meshes().next().unwrap();
    let extras: serde_json::Value =
        serde_json::from_str(gmesh.extras().as_ref().unwrap().get()).unwrap();
    assert_eq!(
        extras["targetNames"],
        serde_json::json!(db.expression_names())
    );
    let weights: Vec<f32> = gmesh.weights().unwrap().to_vec();
    assert_eq!(
        weights,
        fit.expression_weights
            .iter()
            .map(|&b| b as f32)
            .collect::<Vec<_>>()
    );
    let blob = doc.blob.as_deref().unwrap();
    let targets = mesh.morph_targets().unwrap();
    let mut sparse = 0;
    for p in gmesh.primitives() {
        let read: Vec<_> = p.reader(|_| Some(blob)).read_morph_targets().collect();
        assert_eq!(read.len(), db.expression_count());
        for (e, (pos, _, _)) in read.into_iter().enumerate() {
            let got: Vec<[f32; 3]> = pos.unwrap().collect();
            assert_eq!(got.len(), mesh.positions().len());
            for (g, want) in got.iter().zip(&targets.deltas()[e]) {
                for c in 0..3 {
                    assert!(
                        (g[c] - want[c]).abs() <= 1e-7,
                        "target {e}: {g:?} vs {want:?}"
                    );
                }
            }
        }
        sparse += p
            .morph_targets()
            .filter(|t| t.positions().unwrap().sparse().is_some())
            .count();
    }
    // Expressions move only the front of the test head: those targets are sparse.
    assert!(sparse > 0);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("morph.glb");
    kfm_io::write_bytes_atomically(&path, kfm_io::Durability::Sync, &bytes).unwrap();
    validate(&path);
}

#[test]
fn textured_glb_embeds_the_photo_and_validates() {
    let db = common::template();
    let fit = common::typical_fit(&db);
    let mesh = regenerate(&db, &fit).unwrap();
    let dir = tempfile::tempdir().unwrap();
    // PNG made in memory, JPEG read from a file.
    let png = Photo::from_rgb(common::photo_image(640, 480)).unwrap();
    let jpeg_path = dir.path().join("photo.jpg");
    common::photo_image(640, 480).save(&jpeg_path).unwrap();
    let jpeg = Photo::open(&jpeg_path).unwrap();
    for (name, photo) in [("png", png), ("jpeg", jpeg)] {
        let path = dir.path().join(format!("textured-{name}.glb"));
        write_glb(&path, &mesh, Some(&photo)).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let doc = read_back(&bytes);
        assert_eq!(doc.images().len(), 1);
        let image = doc.images().next().unwrap();
        let gltf::image::Source::View { view, mime_type } = image.source() else {
            panic!("image not embedded")
        };
        assert_eq!(mime_type, photo.format().mime_type());
        let blob = doc.blob.as_deref().unwrap();
        assert_eq!(
            &blob[view.offset()..view.offset() + view.length()],
            photo.encoded()
        );
        let prims: Vec<_> = doc.meshes().next().unwrap().primitives().collect();
        // Seen triangles with the photo, the back of the head in skin colour.
        assert_eq!(prims.len(), 2);
        assert!(
            prims[0]
                .material()
                .pbr_metallic_roughness()
                .base_color_texture()
                .is_some()
        );
        assert!(
            prims[1]
                .material()
                .pbr_metallic_roughness()
                .base_color_texture()
                .is_none()
        );
        let count = |p: &gltf::Primitive<'_>| p.indices().unwrap().count() / 3;
        assert_eq!(count(&prims[0]) + count(&prims[1]), mesh.triangles().len());
        assert!(
            count(&prims[0]) > mesh.triangles().len() / 4,
            "most of the front is textured"
        );
        assert!(
            count(&prims[1]) > mesh.triangles().len() / 4,
            "the back is not"
        );
        // Both primitives use the same vertices.
        assert_eq!(
            prims[0].get(&gltf::Semantic::Positions).unwrap().index(),
            prims[1].get(&gltf::Semantic::Positions).unwrap().index()
        );
        // Texture coordinates are each vertex's pixel.
        let uvs: Vec<[f32; 2]> = prims[0]
            .reader(|_| Some(blob))
            .read_tex_coords(0)
            .unwrap()
            .into_f32()
            .collect();
        let m = mesh.image_from_model().unwrap();
        for (uv, p) in uvs.iter().zip(mesh.positions()).step_by(11) {
            let px = project(m, p.map(f64::from));
            assert!((f64::from(uv[0]) - (px[0] + 0.5) / 640.0).abs() < 1e-6);
            assert!((f64::from(uv[1]) - (px[1] + 0.5) / 480.0).abs() < 1e-6);
        }
        validate(&path);
    }
}

#[test]
fn template_mesh_glb_validates() {
    let db = common::template();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("template.glb");
    write_mesh_glb(&path, &db, 2, 1).unwrap();
    let doc = read_back(&std::fs::read(&path).unwrap());
    let p = doc.meshes().next().unwrap().primitives().next().unwrap();
    assert_eq!(positions(&doc, &p), db.vertices(2, 1));
    validate(&path);
    // Out of range is an error, and no file appears.
    let bad = dir.path().join("bad.glb");
    for (i, e) in [(3, 0), (0, 7), (usize::MAX, usize::MAX)] {
        let err = write_mesh_glb(&bad, &db, i, e).unwrap_err();
        assert!(
            matches!(err, regen::RegenError::MeshOutOfRange { identity, expression, .. } if (identity, expression) == (i, e)),
            "{err}"
        );
    }
    assert!(!bad.exists());
}

#[test]
fn a_photo_needs_a_camera() {
    let db = common::template();
    let mesh = regen::FaceMesh::from_template(&db, 0, 0);
    let photo = Photo::from_rgb(common::photo_image(8, 8)).unwrap();
    assert!(matches!(
        glb_bytes(&mesh, Some(&photo)),
        Err(regen::RegenError::NoCamera(_))
    ));
}

/// At β = one expression, that expression's target moves nothing: the glb must
/// still be read by strict readers (the `gltf` crate) and the validator.
#[test]
fn an_all_zero_morph_target_is_readable() {
    let db = common::template();
    let one_hot = common::fit(
        &db,
        vec![1.0, 0.0, 0.0],
        vec![0.0, 1.0, 0.0, 0.0],
        [0.0; 3],
        1000.0,
        [0.0; 2],
    );
    let mesh = regenerate(&db, &one_hot).unwrap();
    let bytes = glb_bytes(&mesh, None).unwrap();
    let doc = read_back(&bytes);
    let blob = doc.blob.as_deref().unwrap();
    let prim = doc.meshes().next().unwrap().primitives().next().unwrap();
    let targets: Vec<_> = prim.reader(|_| Some(blob)).read_morph_targets().collect();
    let zero: Vec<[f32; 3]> = targets.into_iter().nth(1).unwrap().0.unwrap().collect();
    assert_eq!(zero.len(), mesh.positions().len());
    assert!(zero.iter().all(|d| *d == [0.0; 3]));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("zero.glb");
    kfm_io::write_bytes_atomically(&path, kfm_io::Durability::Sync, &bytes).unwrap();
    validate(&path);
}

/// A fit with a perspective part gets a glTF perspective camera node that
/// sees the head origin where the fit's camera projects it; a weak-perspective
/// fit gets none.
#[test]
fn perspective_fits_carry_a_gltf_camera() {
    let db = common::template();
    let mut fit = common::typical_fit(&db);
    let plain = glb_bytes(&regenerate(&db, &fit).unwrap(), None).unwrap();
    assert_eq!(gltf::Gltf::from_slice(&plain).unwrap().cameras().count(), 0);
    let (f, c, depth) = (1000.0, [640.0, 480.0], 0.8);
    fit.camera.scale = f / depth;
    fit.camera.perspective = Some(model::Perspective {
        focal_px: f,
        principal_point: c,
        depth,
    });
    let bytes = glb_bytes(&regenerate(&db, &fit).unwrap(), None).unwrap();
    let gltf = gltf::Gltf::from_slice(&bytes).unwrap();
    let camera = gltf.cameras().next().expect("a camera");
    let gltf::camera::Projection::Perspective(p) = camera.projection() else {
        panic!("not a perspective camera");
    };
    assert!((f64::from(p.yfov()) - 2.0 * (c[1] / f).atan()).abs() < 1e-6);
    assert!((f64::from(p.aspect_ratio().unwrap()) - c[0] / c[1]).abs() < 1e-6);
    let node = gltf
        .nodes()
        .find(|n| n.camera().is_some())
        .expect("a camera node");
    let t = node.transform().decomposed().0;
    // The head origin, seen from the camera node, projects to the fit's translation.
    let (x, y, z) = (-f64::from(t[0]), -f64::from(t[1]), -f64::from(t[2]));
    let pixel = [c[0] + f * x / -z, c[1] - f * y / -z];
    for k in 0..2 {
        assert!(
            (pixel[k] - fit.camera.translation[k]).abs() < 1e-3,
            "{pixel:?}"
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("persp.glb");
    std::fs::write(&path, &bytes).unwrap();
    validate(&path);
}
