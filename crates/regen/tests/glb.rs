//! glb output: read back with the `gltf` crate, and checked by the Khronos
//! validator (`tools/gltf-validate`) when it is installed — required when `CI` is set.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests and examples may unwrap
mod common;

use regen::{
    FaceMesh, GlbLayout, GlbOptions, Photo, RegenError, RegenOptions, glb_bytes_with, glb_with,
    project, regenerate, regenerate_with, write_mesh_glb,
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
            std::env::var_os("CI").is_none()
                && std::env::var_os("KFM_REQUIRE_ALL_CHECKS").is_none(),
            "CI or KFM_REQUIRE_ALL_CHECKS is set but the glTF validator is not installed: run `npm ci --prefix tools/gltf-validate`"
        );
        // The real stderr: the harness captures eprintln! of passing tests.
        use std::io::Write;
        let _ = writeln!(
            std::io::stderr(),
            "kfm tests: SKIPPED: the glTF validator: it is not installed; run `npm ci --prefix tools/gltf-validate` (or .ci/run)"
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

/// The float32 layout. These tests read the glb back with the `gltf` crate,
/// which refuses `KHR_mesh_quantization`; the quantised default is validated
/// here (`quantized_glbs_validate`) and decoded and compared with this layout
/// vertex by vertex in the CLI's `glb_layout` tests.
fn plain() -> GlbOptions {
    GlbOptions {
        layout: GlbLayout::Plain,
        ..GlbOptions::default()
    }
}

fn glb_bytes(mesh: &FaceMesh, photo: Option<&Photo>) -> Result<Vec<u8>, RegenError> {
    glb_bytes_with(mesh, photo, &plain())
}

fn write_glb(path: &Path, mesh: &FaceMesh, photo: Option<&Photo>) -> Result<(), RegenError> {
    regen::write_glb_with(path, mesh, photo, &plain(), regen::Durability::Sync)
}

fn animated_glb_bytes(
    mesh: &FaceMesh,
    animation: &regen::Animation,
) -> Result<Vec<u8>, RegenError> {
    Ok(regen::animated_glb_with(mesh, animation, GlbLayout::Plain)?.into_vec())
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

/// The node's rotation as a matrix (identity when it has none).
fn node_rotation(doc: &gltf::Gltf) -> nalgebra::Matrix3<f64> {
    let node = doc.nodes().next().expect("a node");
    let (t, [x, y, z, w], s) = node.transform().decomposed();
    assert_eq!((t, s), ([0.0; 3], [1.0; 3]), "only a rotation on the node");
    let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        f64::from(w),
        f64::from(x),
        f64::from(y),
        f64::from(z),
    ));
    *q.to_rotation_matrix().matrix()
}

/// Vertex data through the node's transform: scene coordinates.
fn scene(doc: &gltf::Gltf, data: &[[f32; 3]]) -> Vec<[f64; 3]> {
    let r = node_rotation(doc);
    data.iter()
        .map(|p| (r * nalgebra::Vector3::from(p.map(f64::from))).into())
        .collect()
}

#[track_caller]
fn assert_close(a: &[[f64; 3]], b: &[[f32; 3]], tol: f64) {
    assert_eq!(a.len(), b.len());
    for (k, (p, q)) in a.iter().zip(b).enumerate() {
        for c in 0..3 {
            assert!(
                (p[c] - f64::from(q[c])).abs() <= tol,
                "vertex {k}: {p:?} vs {q:?}"
            );
        }
    }
}

/// The vertices an importer that makes one vertex per (primitive, used glTF
/// vertex) creates — Blender's glTF importer does this: it keeps each
/// primitive's used vertices in index order and splits those shared by
/// primitives. Returns the glTF vertex behind each imported vertex.
fn importer_vertices(doc: &gltf::Gltf) -> Vec<u32> {
    let blob = doc.blob.as_deref().unwrap();
    let mut out = Vec::new();
    for mesh in doc.meshes() {
        for p in mesh.primitives() {
            let mut used: Vec<u32> = p
                .reader(|_| Some(blob))
                .read_indices()
                .unwrap()
                .into_u32()
                .collect();
            used.sort_unstable();
            used.dedup();
            out.extend(used);
        }
    }
    out
}

/// POSITION plus the morph targets at the mesh's default weights: what a
/// viewer shows (the rest positions when there are no targets).
fn shown(doc: &gltf::Gltf, mesh: &gltf::Mesh<'_>, prim: &gltf::Primitive<'_>) -> Vec<[f32; 3]> {
    let blob = doc.blob.as_deref().expect("has a BIN chunk");
    let mut out = positions(doc, prim);
    let weights = mesh.weights().unwrap_or(&[]);
    let targets: Vec<_> = prim.reader(|_| Some(blob)).read_morph_targets().collect();
    assert_eq!(targets.len(), weights.len());
    for ((pos, _, _), w) in targets.into_iter().zip(weights) {
        for (o, d) in out.iter_mut().zip(pos.expect("POSITION deltas")) {
            for c in 0..3 {
                o[c] += w * d[c];
            }
        }
    }
    out
}

fn extras(doc: &gltf::Gltf) -> serde_json::Value {
    let gmesh = doc.meshes().next().unwrap();
    serde_json::from_str(gmesh.extras().as_ref().unwrap().get()).unwrap()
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
    let written = positions(&doc, p);
    // min/max are the exact bounds of what is written.
    let min: Vec<f32> = serde_json::from_value(pos.min().unwrap()).unwrap();
    let max: Vec<f32> = serde_json::from_value(pos.max().unwrap()).unwrap();
    for c in 0..3 {
        let lo = written.iter().map(|q| q[c]).fold(f32::INFINITY, f32::min);
        let hi = written
            .iter()
            .map(|q| q[c])
            .fold(f32::NEG_INFINITY, f32::max);
        assert_eq!((min[c], max[c]), (lo, hi));
    }
    // The pose is on the node: the node's rotation is R_head, and the scene
    // shows the posed mesh.
    let r = node_rotation(&doc);
    assert!((r - fit.camera.rotation.matrix()).amax() < 1e-6);
    assert_close(&scene(&doc, &written), mesh.positions(), 1e-6);
    let blob = doc.blob.as_deref().unwrap();
    let indices: Vec<u32> = p
        .reader(|_| Some(blob))
        .read_indices()
        .unwrap()
        .into_u32()
        .collect();
    assert_eq!(indices, mesh.triangles().as_flattened());
    let normals: Vec<[f32; 3]> = p.reader(|_| Some(blob)).read_normals().unwrap().collect();
    assert_close(&scene(&doc, &normals), mesh.normals(), 1e-6);
    // The template's uvs are carried as TEXCOORD_0.
    assert!(p.get(&gltf::Semantic::TexCoords(0)).is_some());
    assert!(p.morph_targets().next().is_none());
    // The landmark vertices of the glb project to the fitted landmarks.
    let lv: Vec<u32> = serde_json::from_value(extras(&doc)["landmarkVertices"].clone()).unwrap();
    assert_eq!(lv, mesh.landmark_vertices());
    let glb_pos = scene(&doc, &written);
    let m = mesh.image_from_model().unwrap();
    for (k, &v) in lv.iter().enumerate() {
        let a = project(m, glb_pos[v as usize]);
        let b = project(m, mesh.landmarks()[k]);
        assert!((a[0] - b[0]).abs() < 0.01 && (a[1] - b[1]).abs() < 0.01);
    }
    validate(&path);

    // Baked pose: the posed vertices themselves, no node transform.
    let bytes = glb_bytes_with(
        &mesh,
        None,
        &GlbOptions {
            bake_pose: true,
            ..plain()
        },
    )
    .unwrap();
    let doc = read_back(&bytes);
    assert!(doc.nodes().next().unwrap().rotation().is_none_or_identity());
    let p = doc.meshes().next().unwrap().primitives().next().unwrap();
    assert_eq!(positions(&doc, &p), mesh.positions());
}

/// `Option<rotation>` of a node: absent or the identity.
trait NoRotation {
    fn is_none_or_identity(&self) -> bool;
}
impl NoRotation for Option<[f32; 4]> {
    fn is_none_or_identity(&self) -> bool {
        self.is_none_or(|q| q == [0.0, 0.0, 0.0, 1.0])
    }
}

trait NodeRotation {
    fn rotation(&self) -> Option<[f32; 4]>;
}
impl NodeRotation for gltf::Node<'_> {
    fn rotation(&self) -> Option<[f32; 4]> {
        let (_, q, _) = self.transform().decomposed();
        (q != [0.0, 0.0, 0.0, 1.0]).then_some(q)
    }
}

#[test]
fn morph_targets_round_trip_and_validate() {
    let db = common::template();
    let fit = common::typical_fit(&db);
    let mesh = regenerate(&db, &fit).unwrap();
    let bytes = glb_bytes(&mesh, None).unwrap();
    let doc = read_back(&bytes);
    let gmesh = doc.meshes().next().unwrap();
    let targets = mesh.morph_targets().unwrap();
    // Every target the typical fit moves is written, with its name and weight.
    let moving: Vec<usize> = (0..targets.len())
        .filter(|&e| !targets.deltas()[e].is_zero())
        .collect();
    let names: Vec<&String> = moving.iter().map(|&e| &targets.names()[e]).collect();
    assert_eq!(extras(&doc)["targetNames"], serde_json::json!(names));
    let weights: Vec<f32> = gmesh.weights().unwrap().to_vec();
    let want: Vec<f32> = moving
        .iter()
        .map(|&e| fit.expression_weights[e] as f32)
        .collect();
    assert_eq!(weights, want);
    let blob = doc.blob.as_deref().unwrap();
    let mut sparse = 0;
    let p = gmesh.primitives().next().unwrap();
    let read: Vec<_> = p.reader(|_| Some(blob)).read_morph_targets().collect();
    assert_eq!(read.len(), moving.len());
    let dense = targets.dense_deltas();
    for (k, (pos, _, _)) in read.into_iter().enumerate() {
        let got: Vec<[f32; 3]> = pos.unwrap().collect();
        // Written in the head frame, the node's rotation poses them: every
        // vertex's decoded delta (sparse or dense) is the target's.
        assert_close(&scene(&doc, &got), &dense[moving[k]], 1e-7);
    }
    // The default weights show the regenerated mesh.
    assert_close(
        &scene(&doc, &shown(&doc, &gmesh, &p)),
        mesh.positions(),
        1e-6,
    );
    sparse += p
        .morph_targets()
        .filter(|t| t.positions().unwrap().sparse().is_some())
        .count();
    // Expressions move only the front of the test head: those targets are sparse.
    assert!(sparse > 0);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("morph.glb");
    kfm_io::write_bytes_atomically(&path, kfm_io::Durability::Sync, &bytes).unwrap();
    validate(&path);
}

#[test]
fn textured_glb_is_one_primitive_with_the_baked_texture_and_validates() {
    let db = common::template();
    let fit = common::typical_fit(&db);
    let mesh = regenerate(&db, &fit).unwrap();
    let n = mesh.positions().len();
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
        // The baked texture, whatever the photo's format.
        assert_eq!(mime_type, "image/png");
        let blob = doc.blob.as_deref().unwrap();
        let embedded = &blob[view.offset()..view.offset() + view.length()];
        let baked = regen::bake::bake_mesh(&mesh, &photo).unwrap();
        assert_eq!(embedded, &baked.png[..]);
        let tex = image::load_from_memory(embedded).unwrap();
        assert_eq!(
            (tex.width(), tex.height()),
            (regen::bake::BAKE_WIDTH, regen::bake::BAKE_HEIGHT)
        );
        // One primitive, textured; the sampler repeats in u.
        let prims: Vec<_> = doc.meshes().next().unwrap().primitives().collect();
        assert_eq!(prims.len(), 1);
        let info = prims[0]
            .material()
            .pbr_metallic_roughness()
            .base_color_texture()
            .expect("textured");
        assert_eq!(
            info.texture().sampler().wrap_s(),
            gltf::texture::WrappingMode::Repeat
        );
        // Every triangle, the original vertices first, then the seam copies.
        assert_eq!(
            prims[0].indices().unwrap().count() / 3,
            mesh.triangles().len()
        );
        let written = positions(&doc, &prims[0]);
        let dups = baked.layout.duplicates();
        assert!(!dups.is_empty(), "the test head has a seam at the back");
        assert_eq!(written.len(), n + dups.len());
        let gmesh = doc.meshes().next().unwrap();
        let posed = scene(&doc, &shown(&doc, &gmesh, &prims[0]));
        assert_close(&posed[..n], mesh.positions(), 1e-6);
        for (k, &orig) in dups.iter().enumerate() {
            assert_eq!(written[n + k], written[orig as usize]);
        }
        // An importer makes exactly the vertices written, in order: the
        // landmark vertices are valid for the primitive as written.
        let imported = importer_vertices(&doc);
        assert_eq!(imported, (0..written.len() as u32).collect::<Vec<_>>());
        let lv: Vec<u32> =
            serde_json::from_value(extras(&doc)["landmarkVertices"].clone()).unwrap();
        let m = mesh.image_from_model().unwrap();
        for (k, &v) in lv.iter().enumerate() {
            let a = project(m, posed[imported[v as usize] as usize]);
            let b = project(m, mesh.landmarks()[k]);
            assert!((a[0] - b[0]).abs() < 0.01 && (a[1] - b[1]).abs() < 0.01);
        }
        // Morph targets cover the seam copies too.
        for t in prims[0].reader(|_| Some(blob)).read_morph_targets() {
            assert_eq!(t.0.unwrap().count(), written.len());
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
    assert!(doc.nodes().next().unwrap().rotation().is_none_or_identity());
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

/// The targets are relative to the template's first expression: its own
/// target moves nothing, so it is not written, and `extras.droppedTargets`
/// says so; at β = one expression the default weights are that one-hot vector.
#[test]
fn an_all_zero_morph_target_is_left_out_and_named() {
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
    let names = db.expression_names();
    let ex = extras(&doc);
    assert_eq!(ex["droppedTargets"], serde_json::json!([names[0]]));
    let written: Vec<String> = serde_json::from_value(ex["targetNames"].clone()).unwrap();
    assert_eq!(written, names[1..]);
    let gmesh = doc.meshes().next().unwrap();
    let prim = gmesh.primitives().next().unwrap();
    assert_eq!(prim.morph_targets().count(), written.len());
    let weights = gmesh.weights().unwrap().to_vec();
    assert_eq!(weights, [1.0, 0.0, 0.0]);
    // The rest is the identity's first expression, the default weights show the fit.
    assert_close(
        &scene(&doc, &positions(&doc, &prim)),
        db.vertices(0, 0),
        1e-6,
    );
    assert_close(
        &scene(&doc, &shown(&doc, &gmesh, &prim)),
        mesh.positions(),
        1e-6,
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("zero.glb");
    kfm_io::write_bytes_atomically(&path, kfm_io::Durability::Sync, &bytes).unwrap();
    validate(&path);
}

/// Hand-made targets: one moving three vertices (stored sparse), one moving
/// every vertex (dense), one below [`regen::ZERO_DELTA`] everywhere (left
/// out). Every vertex decodes to its dense delta (wrong sparse indices or
/// values would move the wrong vertices), the default weights show the mesh,
/// and the validator passes.
#[test]
fn sparse_and_dense_targets_decode_to_the_dense_deltas() {
    let db = common::template();
    let mesh = regen::FaceMesh::from_template(&db, 1, 2);
    let n = mesh.positions().len();
    let mut few = vec![[0.0f32; 3]; n];
    for (k, &v) in [2usize, n / 2, n - 1].iter().enumerate() {
        few[v] = [0.001 * (k as f32 + 1.0), -0.002, 0.003 * k as f32];
    }
    // A vertex within the threshold is stored as not moving.
    few[1] = [regen::ZERO_DELTA / 2.0, 0.0, 0.0];
    let all: Vec<[f32; 3]> = (0..n)
        .map(|v| [0.0, 0.0001 * (v % 7) as f32 + 1e-4, 0.0])
        .collect();
    let none = vec![[regen::ZERO_DELTA / 4.0; 3]; n];
    let targets = regen::MorphTargets::try_new(
        vec!["few".into(), "all".into(), "none".into()],
        vec![0.5, 0.25, 1.0],
        vec![few.clone(), all.clone(), none],
        None,
        n,
    )
    .unwrap();
    assert_eq!(
        targets.deltas()[0].indices(),
        [2, n as u32 / 2, n as u32 - 1]
    );
    let mesh = mesh.with_morph_targets(targets).unwrap();
    let bytes = glb_bytes(&mesh, None).unwrap();
    let doc = read_back(&bytes);
    let ex = extras(&doc);
    assert_eq!(ex["targetNames"], serde_json::json!(["few", "all"]));
    assert_eq!(ex["droppedTargets"], serde_json::json!(["none"]));
    let gmesh = doc.meshes().next().unwrap();
    let prim = gmesh.primitives().next().unwrap();
    let accessors: Vec<_> = prim
        .morph_targets()
        .map(|t| t.positions().unwrap())
        .collect();
    assert!(accessors[0].sparse().is_some() && accessors[0].view().is_none());
    assert!(accessors[1].sparse().is_none() && accessors[1].view().is_some());
    let blob = doc.blob.as_deref().unwrap();
    let read: Vec<Vec<[f32; 3]>> = prim
        .reader(|_| Some(blob))
        .read_morph_targets()
        .map(|(p, _, _)| p.unwrap().collect())
        .collect();
    few[1] = [0.0; 3];
    let want = |d: &[[f32; 3]]| d.iter().map(|p| p.map(f64::from)).collect::<Vec<_>>();
    assert_close(&want(&read[0]), &few, 0.0);
    assert_close(&want(&read[1]), &all, 0.0);
    // No pose: the rest is the mesh minus the weighted deltas.
    assert_close(&want(&shown(&doc, &gmesh, &prim)), mesh.positions(), 1e-6);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sparse.glb");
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

#[test]
fn an_animated_glb_has_one_keyframe_per_frame_on_the_kept_targets_and_validates() {
    use regen::Animation;
    let db = common::template();
    let fit = common::typical_fit(&db);
    let mesh = regenerate(&db, &fit).unwrap();
    let targets = mesh.morph_targets().unwrap();
    let kept: Vec<usize> = (0..targets.len())
        .filter(|&e| !targets.deltas()[e].is_zero())
        .collect();
    let n = 5;
    let animation = Animation {
        name: "take".into(),
        times: (0..n).map(|k| k as f32 / 30.0).collect(),
        rotations: (0..n)
            .map(|k| {
                let (s, c) = (0.05 * k as f32).sin_cos();
                [0.0, s, 0.0, c]
            })
            .collect(),
        translations: Some((0..n).map(|k| [0.01 * k as f32, 0.0, 0.0]).collect()),
        weights: (0..n)
            .map(|k| (0..targets.len()).map(|e| (k * 100 + e) as f32).collect())
            .collect(),
    };
    let bytes = animated_glb_bytes(&mesh, &animation).unwrap();
    let doc = read_back(&bytes);
    let blob = doc.blob.as_deref().unwrap();
    let anim = doc.animations().next().unwrap();
    assert_eq!(anim.channels().count(), 3);
    for ch in anim.channels() {
        let r = ch.reader(|_| Some(blob));
        let times: Vec<f32> = r.read_inputs().unwrap().collect();
        assert_eq!(times, animation.times);
        if let Some(gltf::animation::util::ReadOutputs::MorphTargetWeights(w)) = r.read_outputs() {
            let w: Vec<f32> = w.into_f32().collect();
            // The all-zero targets' columns are left out, the rest in order.
            let want: Vec<f32> = (0..n)
                .flat_map(|k| kept.iter().map(move |&e| (k * 100 + e) as f32))
                .collect();
            assert_eq!(w, want);
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("take.glb");
    kfm_io::write_bytes_atomically(&path, kfm_io::Durability::Sync, &bytes).unwrap();
    validate(&path);
    // An animation that does not fit the mesh is refused.
    let mut bad = animation.clone();
    bad.weights[2].pop();
    assert!(animated_glb_bytes(&mesh, &bad).is_err());
    let mut bad = animation;
    bad.times[3] = bad.times[2];
    let e = animated_glb_bytes(&mesh, &bad).unwrap_err().to_string();
    assert!(e.contains("keyframe 3"), "{e}");
}

/// The test template with two extra parts: a tetrahedron "eye" that moves
/// with expression 1 and a welded "cap" on face vertices 0 and 1.
fn template_with_parts() -> template::TemplateDb {
    use model::{FacePart, PartMaterial};
    let db = common::template();
    let (ni, ne) = (db.identity_count(), db.expression_count());
    let tetra = [
        [0.0, 0.0, 0.1],
        [0.01, 0.0, 0.09],
        [0.0, 0.01, 0.09],
        [-0.01, -0.01, 0.09],
    ];
    let ids: Vec<[f32; 3]> = (0..ni)
        .flat_map(|i| tetra.map(|p| [p[0] + 0.001 * i as f32, p[1], p[2]]))
        .collect();
    let exs: Vec<[f32; 3]> = (0..ne)
        .flat_map(|e| [[0.0, if e == 1 { -0.01 } else { 0.0 }, 0.0]; 4])
        .collect();
    let eye = FacePart::try_new(
        "eye".into(),
        PartMaterial::Iris,
        4,
        vec![[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]],
        ids,
        exs,
        vec![],
    )
    .unwrap();
    let cap = FacePart::try_new(
        "cap".into(),
        PartMaterial::Skin,
        3,
        vec![[0, 1, 2]],
        vec![[0.0; 3]; 3 * ni],
        vec![[0.0; 3]; 3 * ne],
        vec![(0, 0), (1, 1)],
    )
    .unwrap();
    db.with_parts(vec![eye, cap]).unwrap()
}

/// Extra parts are a mesh of their own under the face node: the face's
/// primitive, vertex count, landmark vertices and morph targets are those
/// of the same fit without parts; the parts carry the face's targets and
/// follow the expression; the glb validates; welded vertices sit on the face
/// with its normals.
#[test]
fn extra_parts_are_a_mesh_of_their_own_and_leave_the_face_alone() {
    let plain = common::template();
    let db = template_with_parts();
    let fit = common::typical_fit(&db);
    let mesh = regenerate(&db, &fit).unwrap();
    let without = regenerate(&plain, &fit).unwrap();
    assert_eq!(mesh.positions(), without.positions());
    assert_eq!(mesh.parts().len(), 2);
    let cap = &mesh.parts()[1];
    assert_eq!(cap.positions()[0], mesh.positions()[0]);
    assert_eq!(cap.positions()[1], mesh.positions()[1]);
    // and share the face's normals there (no shading crease), the rest
    // keeping their own (the cap's third vertex: its triangle's).
    assert_eq!(cap.normals()[0], mesh.normals()[0]);
    assert_eq!(cap.normals()[1], mesh.normals()[1]);
    assert_ne!(cap.normals()[0], cap.normals()[2]);
    // The eye: Σ α_i A_i + Σ β_e D_e (Σα = Σβ = 1), posed.
    let eye = &mesh.parts()[0];
    let deltas = eye.deltas().unwrap();
    assert_eq!(deltas.len(), db.expression_count());
    // Weight 1 on expression 1 moves the eye 1 cm down in the head frame.
    let r = fit.camera.rotation.matrix();
    let down: Vec<f64> = (0..3).map(|k| r[(k, 1)] * -0.01).collect();
    let want_shift = |e: usize| if e == 1 { 1.0 } else { 0.0 };
    for (e, de) in deltas.iter().enumerate() {
        let d = de.get(0);
        // B_e − B_0 = (Σα)(D_e − D_0): only expression 1 moves the eye.
        let expect: Vec<f64> = down.iter().map(|c| c * want_shift(e)).collect();
        for k in 0..3 {
            assert!(
                (f64::from(d[k]) - expect[k]).abs() < 1e-6,
                "e {e}: {d:?} {expect:?}"
            );
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let photo = Photo::from_rgb(common::photo_image(640, 480)).unwrap();
    for (name, photo) in [("plain.glb", None), ("textured.glb", Some(&photo))] {
        let path = dir.path().join(name);
        write_glb(&path, &mesh, photo).unwrap();
        validate(&path);
        let with = read_back(&std::fs::read(&path).unwrap());
        let alone = read_back(&glb_bytes(&without, photo).unwrap());
        let face = |d: &gltf::Gltf| {
            let m = d.meshes().next().unwrap();
            assert_eq!(m.name(), Some("face"));
            assert_eq!(m.primitives().count(), 1);
            let p = m.primitives().next().unwrap();
            (
                positions(d, &p),
                p.morph_targets().count(),
                extras(d)["landmarkVertices"].clone(),
            )
        };
        assert_eq!(face(&with), face(&alone));
        let parts = with.meshes().nth(1).unwrap();
        assert_eq!(parts.name(), Some("parts"));
        assert_eq!(parts.primitives().count(), 2);
        for p in parts.primitives() {
            assert_eq!(p.morph_targets().count(), face(&with).1);
            assert!(p.material().index().is_some());
        }
        let node = with.nodes().next().unwrap();
        assert_eq!(
            node.children()
                .map(|c| c.name().map(str::to_owned))
                .collect::<Vec<_>>(),
            vec![Some("parts".to_owned())]
        );
    }
}

#[test]
fn a_glb_in_pieces_is_the_glb_in_one_buffer() {
    let db = common::template();
    let fit = common::typical_fit(&db);
    let mesh = regenerate(&db, &fit).unwrap();
    let options = plain();
    let whole = glb_bytes_with(&mesh, None, &options).unwrap();
    let glb = glb_with(&mesh, None, &options).unwrap();
    assert_eq!(glb.len(), whole.len());
    // The head ends with the BIN chunk's header: its length and "BIN\0".
    let head = glb.head();
    assert_eq!(&head[..4], b"glTF");
    assert_eq!(&head[head.len() - 4..], b"BIN\0");
    let bin_len = u32::from_le_bytes(head[head.len() - 8..head.len() - 4].try_into().unwrap());
    assert_eq!(bin_len as usize, glb.bin().len());
    assert_eq!([head, glb.bin()].concat(), whole);
    let mut written = Vec::new();
    glb.write_to(&mut written).unwrap();
    assert_eq!(written, whole);
    assert_eq!(
        kfm_io::content_hash_of_parts(&[glb.head(), glb.bin()]),
        kfm_io::content_hash(&whole)
    );
    assert_eq!(glb.clone().into_parts().concat(), whole);
    assert_eq!(glb.into_vec(), whole);
}

/// The default layout (`KHR_mesh_quantization`): a fit with and without a
/// photo, one with a perspective camera, and an animated take all validate,
/// declare the extension as required, and are smaller than float32.
#[test]
fn quantized_glbs_validate() {
    let db = common::template();
    let mut fit = common::typical_fit(&db);
    let mesh = regenerate(&db, &fit).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let photo = Photo::from_rgb(common::photo_image(640, 480)).unwrap();
    let quantized = GlbOptions::default();
    assert_eq!(quantized.layout, GlbLayout::Quantized);
    let mut written = Vec::new();
    for (name, photo) in [("bare", None), ("photo", Some(&photo))] {
        let q = glb_bytes_with(&mesh, photo, &quantized).unwrap();
        let p = glb_bytes(&mesh, photo).unwrap();
        assert!(q.len() < p.len(), "{name}: {} ≥ {} bytes", q.len(), p.len());
        written.push((name.to_owned(), q));
    }
    fit.camera.scale = 1000.0 / 0.8;
    fit.camera.perspective = Some(model::Perspective {
        focal_px: 1000.0,
        principal_point: [640.0, 480.0],
        depth: 0.8,
    });
    let perspective = regenerate(&db, &fit).unwrap();
    written.push((
        "perspective".into(),
        glb_bytes_with(&perspective, None, &quantized).unwrap(),
    ));
    let targets = mesh.morph_targets().unwrap().len();
    let animation = regen::Animation {
        name: "take".into(),
        times: vec![0.0, 1.0 / 30.0],
        rotations: vec![[0.0, 0.0, 0.0, 1.0], [0.0, 0.05, 0.0, 0.99875]],
        translations: None,
        weights: vec![vec![0.0; targets], vec![0.5; targets]],
    };
    written.push((
        "take".into(),
        regen::animated_glb_with(&mesh, &animation, GlbLayout::Quantized)
            .unwrap()
            .into_vec(),
    ));
    for (name, bytes) in written {
        let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
        let json: serde_json::Value = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
        assert_eq!(
            json["extensionsRequired"],
            serde_json::json!(["KHR_mesh_quantization"]),
            "{name}"
        );
        let path = dir.path().join(format!("{name}.glb"));
        std::fs::write(&path, &bytes).unwrap();
        validate(&path);
    }
}
