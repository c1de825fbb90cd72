//! OBJ folders, FaceWarehouse trees and landmark files built in a temp dir.
#![allow(clippy::unwrap_used)] // tests may unwrap

mod common;

use common::{grid_obj, landmark_indices, write, write_landmarks_json};
use std::path::Path;
use template::facewarehouse::read_blendshapes;
use template::landmark_file::read_landmark_indices;
use template::obj::{parse_obj, read_obj};
use template::{LoadOptions, NoProgress, TemplateError, TemplateSpec, load};

const ROWS: usize = 9;
const COLS: usize = 10;

fn opts(dir: &Path) -> LoadOptions {
    LoadOptions {
        cache_dir: dir.join("cache"),
        landmarks: None,
        anny_wheel: None,
    }
}

fn obj_tree(root: &Path, ids: &[&str], exprs: &[&str], scale: f32) {
    for (i, id) in ids.iter().enumerate() {
        for (e, ex) in exprs.iter().enumerate() {
            write(
                &root.join(id).join(format!("{ex}.obj")),
                &grid_obj(ROWS, COLS, 1.0 + 0.1 * i as f32 + 0.01 * e as f32, scale),
            );
        }
    }
}

#[test]
fn obj_reader_keeps_vertex_order_and_splits_quads() {
    let m = parse_obj(&grid_obj(3, 4, 1.0, 1.0), Path::new("g.obj")).unwrap();
    assert_eq!(m.positions.len(), 12);
    assert_eq!(m.triangles.len(), 2 * 2 * 3);
    assert_eq!(
        m.positions[5],
        [
            (1.0 / 3.0 - 0.5) * 0.2,
            0.0,
            0.1 * (1.0 - (1.0f32 / 3.0 - 0.5).powi(2))
        ]
    );
    assert_eq!(m.triangles[0], [0, 1, 5]);
    assert_eq!(m.triangles[1], [0, 5, 4]);
    assert_eq!(m.uvs.as_ref().unwrap()[5], [1.0 / 3.0, 0.5]);
    let neg = parse_obj(
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n",
        Path::new("n.obj"),
    )
    .unwrap();
    assert_eq!(neg.triangles, vec![[0, 1, 2]]);
    assert!(neg.uvs.is_none());
}

#[test]
fn obj_errors_name_the_file_and_line() {
    for (text, line) in [
        ("v 0 0 0\nv 1 0 0\nf 1 2 3\n", 3),
        ("v 0 0\n", 1),
        ("v 0 0 0\nf 1 1\n", 2),
        ("v 0 0 0\nv 1 1 1\nv 0 1 0\nf 1 2 x\n", 4),
        ("# empty\n", 0),
        ("v 0 0 0\nvt nan 0\n", 2),
        ("v 0 0 0\nvt 0 inf\n", 2),
    ] {
        match parse_obj(text, Path::new("/data/bad.obj")) {
            Err(e @ TemplateError::Obj { line: l, .. }) => {
                assert_eq!(l, line, "{text:?}");
                assert!(e.to_string().starts_with("/data/bad.obj:"), "{e}");
            }
            other => panic!("{text:?}: {other:?}"),
        }
    }
    let missing = Path::new("/nonexistent/kfm/x.obj");
    assert!(
        read_obj(missing)
            .unwrap_err()
            .to_string()
            .contains("/nonexistent/kfm/x.obj")
    );
}

#[test]
fn landmark_files_in_every_form() {
    let dir = tempfile::tempdir().unwrap();
    let idx: Vec<u32> = (0..68).map(|k| 3 * k).collect();
    let json = dir.path().join("l.json");
    write_landmarks_json(&json, &idx);
    assert_eq!(read_landmark_indices(&json, 300).unwrap().to_vec(), idx);
    let obj = dir.path().join("o.json");
    write(
        &obj,
        &format!("{{\"landmark_vertices\": {:?}, \"other\": 1}}", idx),
    );
    assert_eq!(read_landmark_indices(&obj, 300).unwrap().to_vec(), idx);
    let txt = dir.path().join("l.txt");
    let text: String = idx.iter().map(|i| format!("{i} # landmark\n\n")).collect();
    write(&txt, &format!("# 68 vertices\n{text}"));
    assert_eq!(read_landmark_indices(&txt, 300).unwrap().to_vec(), idx);

    let bad = |content: &str, vertices: usize, needle: &str| {
        let p = dir.path().join("bad.txt");
        write(&p, content);
        let e = read_landmark_indices(&p, vertices).unwrap_err();
        assert!(matches!(e, TemplateError::LandmarkFile { .. }), "{e:?}");
        let m = e.to_string();
        assert!(m.contains("bad.txt") && m.contains(needle), "{m}");
    };
    bad("1 2 3", 300, "3 indices");
    bad(&format!("{:?}", idx), 200, "landmark 67 is vertex 201");
    bad("[1, -2]", 300, "entry 1");
    bad("{\"x\": 1}", 300, "JSON array");
    bad("1\ntwo\n", 300, "line 2");
}

#[test]
fn obj_folder_loads_in_natural_order_with_neutral_first() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("faces");
    obj_tree(
        &root,
        &["id10", "id2", "id1"],
        &["smile", "neutral", "pose_10", "pose_2"],
        1.0,
    );
    write_landmarks_json(&root.join("landmarks.json"), &landmark_indices(ROWS, COLS));
    write(&root.join("README.txt"), "not a mesh");
    let spec = TemplateSpec::parse(root.to_str().unwrap()).unwrap();
    assert!(matches!(spec, TemplateSpec::ObjFolder { .. }));
    let db = load(&spec, &opts(dir.path()), &NoProgress).unwrap();
    assert_eq!(db.identity_names(), ["id1", "id2", "id10"]);
    assert_eq!(
        db.expression_names(),
        ["neutral", "pose_2", "pose_10", "smile"]
    );
    assert_eq!(
        (db.vertex_count(), db.triangles().len()),
        (ROWS * COLS, 2 * (ROWS - 1) * (COLS - 1))
    );
    assert!(db.uvs().is_some());
    // Mesh (i, e) is the file identity i / expression e, centred on mesh (0, 0)'s box.
    let raw = read_obj(&root.join("id2/pose_10.obj")).unwrap();
    let first = read_obj(&root.join("id1/neutral.obj")).unwrap();
    let zc = 0.5
        * (first
            .positions
            .iter()
            .map(|p| p[2])
            .fold(f32::MAX, f32::min)
            + first
                .positions
                .iter()
                .map(|p| p[2])
                .fold(f32::MIN, f32::max));
    let got = db.vertices(1, 2);
    for (g, r) in got.iter().zip(&raw.positions) {
        assert!(
            (g[0] - r[0]).abs() < 1e-6
                && (g[1] - r[1]).abs() < 1e-6
                && (g[2] - (r[2] - zc)).abs() < 1e-6
        );
    }
    for (k, &v) in db.landmark_vertices().iter().enumerate() {
        assert_eq!(db.landmarks(1, 2)[k], got[v as usize].map(f64::from));
    }
}

#[test]
fn millimetre_data_is_scaled_to_metres() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("mm");
    obj_tree(&root, &["a"], &["neutral"], 1000.0);
    let lm = dir.path().join("lm.txt");
    write(
        &lm,
        &landmark_indices(ROWS, COLS)
            .iter()
            .map(|i| format!("{i}\n"))
            .collect::<String>(),
    );
    let mut o = opts(dir.path());
    o.landmarks = Some(lm);
    let db = load(
        &TemplateSpec::parse(root.to_str().unwrap()).unwrap(),
        &o,
        &NoProgress,
    )
    .unwrap();
    let xs: Vec<f32> = db.vertices(0, 0).iter().map(|p| p[0]).collect();
    let width =
        xs.iter().copied().fold(f32::MIN, f32::max) - xs.iter().copied().fold(f32::MAX, f32::min);
    assert!((width - 0.2).abs() < 1e-4, "width {width}");
    assert!(db.source().contains("scaled"));
}

fn expect_err(root: &Path, o: &LoadOptions) -> TemplateError {
    load(
        &TemplateSpec::parse(root.to_str().unwrap()).unwrap(),
        o,
        &NoProgress,
    )
    .unwrap_err()
}

#[test]
fn obj_folder_errors_name_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let o = opts(dir.path());
    // Missing expression file in the second identity.
    let root = dir.path().join("missing");
    obj_tree(&root, &["a", "b"], &["neutral", "smile"], 1.0);
    std::fs::remove_file(root.join("b/smile.obj")).unwrap();
    write_landmarks_json(&root.join("landmarks.json"), &landmark_indices(ROWS, COLS));
    let e = expect_err(&root, &o);
    assert!(
        matches!(e, TemplateError::Missing { .. }) && e.to_string().contains("b/smile.obj"),
        "{e}"
    );
    // Finite in the files, not finite once scaled to metres: the error names the folder.
    let root = dir.path().join("overflow");
    for id in ["a", "b"] {
        // On the last vertex (a corner, no landmark): a vertex no triangle
        // uses would be dropped before scaling.
        let text = grid_obj(ROWS, COLS, 1.0, 1e-30);
        let last = text.rfind("\nv ").unwrap() + 1;
        let end = last + text[last..].find('\n').unwrap();
        let text = format!("{}v 3e38 0 0{}", &text[..last], &text[end..]);
        write(&root.join(id).join("neutral.obj"), &text);
    }
    write_landmarks_json(&root.join("landmarks.json"), &landmark_indices(ROWS, COLS));
    let e = expect_err(&root, &o);
    assert!(
        matches!(e, TemplateError::Inconsistent(_))
            && e.to_string().contains(&root.display().to_string())
            && e.to_string().contains("not finite"),
        "{e}"
    );
    // Mismatched topology.
    let root = dir.path().join("topology");
    obj_tree(&root, &["a", "b"], &["neutral"], 1.0);
    write(
        &root.join("b/neutral.obj"),
        &grid_obj(ROWS, COLS + 1, 1.0, 1.0),
    );
    write_landmarks_json(&root.join("landmarks.json"), &landmark_indices(ROWS, COLS));
    let e = expect_err(&root, &o);
    assert!(
        matches!(e, TemplateError::Topology { .. }) && e.to_string().contains("b/neutral.obj"),
        "{e}"
    );
    // Same vertex count, different triangles.
    let mut flipped = grid_obj(ROWS, COLS, 1.0, 1.0);
    flipped = flipped.replacen("f 1/1/1 2/2/1", "f 2/2/1 1/1/1", 1);
    write(&root.join("b/neutral.obj"), &flipped);
    let e = expect_err(&root, &o);
    assert!(
        e.to_string().contains("first difference at triangle 0"),
        "{e}"
    );
    // Out-of-range landmark index.
    let root = dir.path().join("range");
    obj_tree(&root, &["a"], &["neutral"], 1.0);
    let mut idx = landmark_indices(ROWS, COLS);
    idx[10] = (ROWS * COLS) as u32;
    write_landmarks_json(&root.join("landmarks.json"), &idx);
    let e = expect_err(&root, &o);
    assert!(
        matches!(e, TemplateError::LandmarkFile { .. })
            && e.to_string().contains("range/landmarks.json"),
        "{e}"
    );
    // No landmark file at all.
    let root = dir.path().join("nolandmarks");
    obj_tree(&root, &["a"], &["neutral"], 1.0);
    let e = expect_err(&root, &o);
    assert!(
        matches!(e, TemplateError::MissingLandmarks { .. })
            && e.to_string().contains("nolandmarks"),
        "{e}"
    );
    // A malformed OBJ.
    let root = dir.path().join("malformed");
    obj_tree(&root, &["a", "b"], &["neutral"], 1.0);
    write(&root.join("b/neutral.obj"), "v 0 0 zero\n");
    write_landmarks_json(&root.join("landmarks.json"), &landmark_indices(ROWS, COLS));
    let e = expect_err(&root, &o);
    assert!(e.to_string().contains("b/neutral.obj:1"), "{e}");
    // An empty folder.
    let root = dir.path().join("empty");
    std::fs::create_dir_all(&root).unwrap();
    assert!(expect_err(&root, &o).to_string().contains("empty"));
}

#[test]
fn facewarehouse_tree_loads_with_its_expression_names() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("FaceWarehouse");
    for t in [1, 2, 10] {
        for e in 0..20 {
            write(
                &root.join(format!("Tester_{t}/TrainingPose/pose_{e}.obj")),
                &grid_obj(ROWS, COLS, 1.0 + 0.1 * t as f32 + 0.01 * e as f32, 1.0),
            );
        }
    }
    let lm = dir.path().join("fw-landmarks.txt");
    write(
        &lm,
        &landmark_indices(ROWS, COLS)
            .iter()
            .map(|i| format!("{i}\n"))
            .collect::<String>(),
    );
    let spec = TemplateSpec::parse(root.to_str().unwrap()).unwrap();
    assert!(
        matches!(spec, TemplateSpec::FaceWarehouse { .. }),
        "{spec:?}"
    );
    let mut o = opts(dir.path());
    let e = load(&spec, &o, &NoProgress).unwrap_err();
    assert!(matches!(e, TemplateError::MissingLandmarks { .. }), "{e}");
    o.landmarks = Some(lm);
    let db = load(&spec, &o, &NoProgress).unwrap();
    assert_eq!(db.identity_names(), ["Tester_1", "Tester_2", "Tester_10"]);
    assert_eq!(db.expression_names()[0], "neutral");
    assert_eq!(db.expression_names()[19], "eyes_closed");
    assert_eq!(db.expression_count(), 20);
    // A missing pose names its file.
    std::fs::remove_file(root.join("Tester_2/TrainingPose/pose_7.obj")).unwrap();
    let e = load(&spec, &o, &NoProgress).unwrap_err();
    assert!(
        e.to_string().contains("Tester_2/TrainingPose/pose_7.obj"),
        "{e}"
    );
}

#[test]
fn blendshape_files() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("shape.bs");
    let (shapes, vertices) = (2i32, 4i32);
    let mut bytes: Vec<u8> = [shapes, vertices, 5]
        .iter()
        .flat_map(|i| i.to_le_bytes())
        .collect();
    for k in 0..(shapes + 1) * vertices * 3 {
        bytes.extend_from_slice(&(k as f32).to_le_bytes());
    }
    std::fs::write(&path, &bytes).unwrap();
    let bs = read_blendshapes(&path).unwrap();
    assert_eq!((bs.vertices, bs.faces, bs.shapes.len()), (4, 5, 3));
    assert_eq!(bs.shapes[1][2], [18.0, 19.0, 20.0]);
    std::fs::write(&path, &bytes[..bytes.len() - 4]).unwrap();
    let message = read_blendshapes(&path).unwrap_err().to_string();
    assert!(
        message.contains("shape.bs") && message.contains(&format!("need {} bytes", bytes.len())),
        "{message}"
    );
}

/// `grid_obj`'s text with a vertex (and texture coordinate) no face uses
/// inserted before vertex `stray` (0-based), the faces renumbered to match.
fn with_stray_vertex(obj: &str, stray: usize) -> String {
    let shift = |i: usize| if i >= stray { i + 1 } else { i };
    let (mut v, mut vt, mut out) = (0, 0, String::new());
    for line in obj.lines() {
        if line.starts_with("v ") {
            if v == stray {
                out.push_str("v 0.3 0.4 -0.5\n");
            }
            v += 1;
        } else if line.starts_with("vt ") {
            if vt == stray {
                out.push_str("vt 0.25 0.75\n");
            }
            vt += 1;
        }
        if let Some(face) = line.strip_prefix("f ") {
            out.push('f');
            for corner in face.split_whitespace() {
                let ix: Vec<usize> = corner.split('/').map(|n| n.parse().unwrap()).collect();
                let (a, t) = (shift(ix[0] - 1) + 1, shift(ix[1] - 1) + 1);
                out.push_str(&format!(" {a}/{t}/{}", ix[2]));
            }
            out.push('\n');
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

/// Importers (Blender's glTF importer) drop a vertex no triangle uses and
/// renumber the rest, which would move the landmark indices: the loader
/// drops it itself, and the database is the one of the same files without it.
#[test]
fn vertices_no_triangle_uses_are_dropped() {
    let dir = tempfile::tempdir().unwrap();
    let (clean, stray) = (dir.path().join("clean"), dir.path().join("stray"));
    let at = ROWS * COLS / 2 + 3;
    let lm = landmark_indices(ROWS, COLS);
    for (i, id) in ["a", "b"].iter().enumerate() {
        for (e, ex) in ["neutral", "smile"].iter().enumerate() {
            let obj = grid_obj(ROWS, COLS, 1.0 + 0.1 * i as f32 + 0.01 * e as f32, 1.0);
            write(&clean.join(id).join(format!("{ex}.obj")), &obj);
            write(
                &stray.join(id).join(format!("{ex}.obj")),
                &with_stray_vertex(&obj, at),
            );
        }
    }
    write_landmarks_json(&clean.join("landmarks.json"), &lm);
    let shifted: Vec<u32> = lm
        .iter()
        .map(|&v| if v as usize >= at { v + 1 } else { v })
        .collect();
    write_landmarks_json(&stray.join("landmarks.json"), &shifted);
    assert_eq!(
        read_obj(&stray.join("a/neutral.obj"))
            .unwrap()
            .positions
            .len(),
        ROWS * COLS + 1
    );
    let o = opts(dir.path());
    let want = load(
        &TemplateSpec::parse(clean.to_str().unwrap()).unwrap(),
        &o,
        &NoProgress,
    )
    .unwrap();
    let spec = TemplateSpec::parse(stray.to_str().unwrap()).unwrap();
    // Built, then read back from its prepared cache.
    for _ in 0..2 {
        let got = load(&spec, &o, &NoProgress).unwrap();
        assert_eq!(got.vertex_count(), ROWS * COLS);
        assert_eq!(got.triangles(), want.triangles());
        assert_eq!(got.uvs(), want.uvs());
        assert_eq!(got.landmark_vertices(), want.landmark_vertices());
        let mut used = vec![false; got.vertex_count()];
        got.triangles()
            .iter()
            .flatten()
            .for_each(|&v| used[v as usize] = true);
        assert!(used.iter().all(|&u| u));
        for i in 0..2 {
            for e in 0..2 {
                assert_eq!(got.vertices(i, e), want.vertices(i, e));
                assert_eq!(got.landmarks(i, e), want.landmarks(i, e));
            }
        }
    }
    // A landmark on the unused vertex is refused, naming the landmark file.
    let mut on_stray = shifted.clone();
    on_stray[30] = at as u32;
    write_landmarks_json(&stray.join("landmarks.json"), &on_stray);
    match load(&spec, &o, &NoProgress).unwrap_err() {
        TemplateError::LandmarkFile { path, reason } => {
            assert_eq!(path, stray.join("landmarks.json").canonicalize().unwrap());
            assert!(
                reason.contains("landmark 30") && reason.contains("no triangle"),
                "{reason}"
            );
        }
        e => panic!("unexpected error: {e}"),
    }
}
