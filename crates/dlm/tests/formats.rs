//! Each detector format, from files written as the tools write them
//! (`tests/data/`, made by `tools/make_format_fixtures.py`), against dlib's
//! landmarks of the same photo (`examples/astronaut.json`).
#![allow(clippy::unwrap_used)]

mod common;

use common::{face, json_pairs};
use dlm::{
    Coordinates, Format, ImageSize, InputError, Landmarks, ReadOptions, parse_configuration,
    parse_faces, parse_landmarks, read_faces, read_landmarks,
};
use std::path::{Path, PathBuf};

const ASTRONAUT: ImageSize = ImageSize {
    width: 415,
    height: 415,
};

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn dlib() -> Landmarks {
    read_landmarks(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/astronaut.json"))
        .unwrap()
}

/// Mean point distance over the outer inter-ocular distance (the NME).
fn nme(a: &Landmarks, b: &Landmarks) -> f64 {
    let sum: f64 = a
        .points()
        .iter()
        .zip(b.points())
        .map(|(p, q)| (p - q).norm())
        .sum();
    sum / 68.0 / b.inter_ocular()
}

fn max_offset(a: &Landmarks, b: &Landmarks) -> f64 {
    a.points()
        .iter()
        .zip(b.points())
        .map(|(p, q)| (p - q).amax())
        .fold(0.0, f64::max)
}

/// Equal up to JSON's float parsing (serde_json's default is within 1 ulp or so).
fn close(a: &[[f64; 2]], b: &[[f64; 2]]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(p, q)| (p[0] - q[0]).abs() < 1e-9 && (p[1] - q[1]).abs() < 1e-9)
}

fn text(name: &str) -> String {
    std::fs::read_to_string(data(name)).unwrap()
}

fn pixels() -> ReadOptions {
    ReadOptions::default()
}

#[test]
fn face_alignment_one_face() {
    let faces = read_faces(&data("face_alignment_one.json"), &pixels()).unwrap();
    assert_eq!(
        (faces.format, faces.len(), faces.normalised),
        (Format::Json, 1, false)
    );
    let face = &faces.faces[0];
    assert_eq!((face.info.index, face.info.points_in_file), (0, 68));
    // The fixture is dlib's points plus < 0.4 px of jitter, rounded to float32.
    assert!(max_offset(&face.landmarks, &dlib()) < 0.41);
    // read_landmarks takes the first (here: only) face.
    assert_eq!(
        read_landmarks(&data("face_alignment_one.json")).unwrap(),
        face.landmarks
    );
}

#[test]
fn face_alignment_several_3d_faces_in_file_order() {
    let faces = read_faces(&data("face_alignment_two_3d.json"), &pixels()).unwrap();
    assert_eq!(faces.len(), 2);
    assert_eq!(faces.faces[0].info.index, 0);
    assert_eq!(faces.faces[1].info.index, 1);
    assert!(max_offset(&faces.faces[0].landmarks, &dlib()) < 0.41);
    // The second face is the first halved about (100, 300).
    let (a, b) = (&faces.faces[0].landmarks, &faces.faces[1].landmarks);
    for (p, q) in a.points().iter().zip(b.points()) {
        assert!((0.5 * (p.x - 100.0) + 100.0 - q.x).abs() < 1e-3);
        assert!((0.5 * (p.y - 300.0) + 300.0 - q.y).abs() < 1e-3);
    }
    assert_eq!(faces.get(1).unwrap().landmarks, *b);
    let e = faces.get(2).unwrap_err();
    assert!(
        matches!(e, InputError::NoSuchFace { index: 2, .. }),
        "{e:?}"
    );
    assert!(e.to_string().contains("2 faces, 0 to 1"), "{e}");
    // The first face is what read_landmarks gives.
    assert_eq!(
        read_landmarks(&data("face_alignment_two_3d.json")).unwrap(),
        *a
    );
    // A distance needs one point set.
    let e = parse_configuration(
        text("face_alignment_two_3d.json").as_bytes(),
        Path::new("t.json"),
    )
    .unwrap_err();
    assert!(
        matches!(e, InputError::SeveralFaces { count: 2, .. }),
        "{e:?}"
    );
}

#[test]
fn errors_in_a_list_of_faces_name_the_face() {
    let f = face();
    let broken = f.to_vec();
    let good = json_pairs(&f);
    let list = format!("[{good}, {}, {good}]", json_pairs(&broken[..67]));
    let e = parse_landmarks(list.as_bytes(), Path::new("many.json")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "many.json: face 1: expected 68 points, found 67"
    );
    assert_eq!(e.face_index(), Some(1));
    let list = format!("[{good}, [[1, 2], 3]]");
    let e = parse_landmarks(list.as_bytes(), Path::new("many.json")).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("many.json: face 1: point 1 is not"),
        "{e}"
    );
    assert_eq!((e.face_index(), e.point_index()), (Some(1), Some(1)));
    // A list holding a face and a point is not a face list: point 0 is too deep.
    let e = parse_landmarks(b"[[[1, 2]], [3, 4]]", Path::new("x.json")).unwrap_err();
    assert!(matches!(e, InputError::TooDeep { .. }), "{e:?}");
    // One face in a list reads as that face, with the single-face messages.
    let one = format!("[{}]", json_pairs(&f[..10]));
    let e = parse_landmarks(one.as_bytes(), Path::new("x.json")).unwrap_err();
    assert_eq!(e.to_string(), "x.json: expected 68 points, found 10");
}

#[test]
fn point_objects_in_a_list_or_under_landmarks() {
    let f = face();
    let objects: Vec<String> = f
        .iter()
        .map(|[x, y]| format!("{{\"x\": {x}, \"y\": {y}, \"visibility\": 0.9}}"))
        .collect();
    let list = format!("[{}]", objects.join(", "));
    let wrapped =
        format!("{{\"landmarks\": {list}, \"image\": {{\"width\": 400, \"height\": 400}}}}");
    let with_z: Vec<String> = f
        .iter()
        .map(|[x, y]| format!("{{\"z\": -3.5, \"y\": {y}, \"x\": {x}}}"))
        .collect();
    for json in [
        list.clone(),
        wrapped.clone(),
        format!("[{}]", with_z.join(",")),
    ] {
        let l = parse_landmarks(json.as_bytes(), Path::new("o.json")).unwrap();
        assert!(close(&l.to_arrays(), &f), "{json:.80}");
    }
    assert_eq!(
        parse_landmarks(wrapped.as_bytes(), Path::new("o.json"))
            .unwrap()
            .image_size(),
        Some(ImageSize {
            width: 400,
            height: 400
        })
    );
    // Faces of point objects.
    let two = format!("[{list}, {list}]");
    assert_eq!(
        parse_faces(two.as_bytes(), Path::new("o.json"), &pixels())
            .unwrap()
            .len(),
        2
    );
    for (bad, needle) in [
        (
            "[{\"x\": 1, \"y\": 2}, {\"x\": 1}]",
            "point 1 is not an array of 2 or 3 numbers: it is an object without \"x\" and \"y\"",
        ),
        (
            "[{\"x\": 1, \"y\": 2}, {\"x\": \"1\", \"y\": 2}]",
            "point 1",
        ),
        ("[{\"x\": 1, \"y\": 2}, [3, 4]]", "point 0 is an object"),
    ] {
        let e = parse_landmarks(bad.as_bytes(), Path::new("o.json")).unwrap_err();
        assert!(matches!(e, InputError::NotAPoint { index: 1, .. }), "{e:?}");
        assert!(e.to_string().contains(needle), "{e}");
    }
    let e = parse_landmarks(
        b"[{\"x\": 1, \"y\": 2}, {\"x\": 1, \"y\": 2, \"z\": 3}]",
        Path::new("o.json"),
    )
    .unwrap_err();
    assert!(
        matches!(e, InputError::MixedDimensions { index: 1, .. }),
        "{e:?}"
    );
}

#[test]
fn openface_csv_rows_are_faces_with_their_metadata() {
    let faces = read_faces(&data("openface.csv"), &pixels()).unwrap();
    assert_eq!(faces.format, Format::OpenFaceCsv);
    assert_eq!(faces.len(), 3);
    let meta: Vec<_> = faces
        .faces
        .iter()
        .map(|f| {
            (
                f.info.index,
                f.info.line,
                f.info.frame,
                f.info.face_id,
                f.info.success,
            )
        })
        .collect();
    assert_eq!(
        meta,
        [
            (0, Some(2), Some(1), Some(0), Some(true)),
            (1, Some(3), Some(1), Some(1), Some(true)),
            (3, Some(5), Some(2), Some(1), Some(true)),
        ]
    );
    assert_eq!(faces.faces[0].info.confidence, Some(0.98));
    assert_eq!(faces.faces[2].info.timestamp, Some(0.033));
    // The lost face is reported, not an error.
    assert_eq!(faces.skipped.len(), 1);
    let lost = &faces.skipped[0];
    assert_eq!(
        (lost.info.index, lost.info.frame, lost.info.face_id),
        (2, Some(2), Some(0))
    );
    assert!(lost.reason.contains("success is 0"), "{}", lost.reason);
    let e = faces.get(2).unwrap_err();
    assert!(e.to_string().contains("skipped"), "{e}");
    // Row 1 is dlib's face (OpenFace writes one decimal).
    assert!(max_offset(&faces.faces[0].landmarks, &dlib()) < 0.46);
    // Written without the spaces (OpenFace 2.2), or with CRLF, it reads the same.
    let csv = text("openface.csv");
    for variant in [csv.replace(", ", ","), csv.replace('\n', "\r\n")] {
        let again = parse_faces(variant.as_bytes(), Path::new("of"), &pixels()).unwrap();
        assert_eq!(again.faces, faces.faces);
    }
    // FaceLandmarkImg's header: face, confidence, …; no success column.
    let header = csv.lines().next().unwrap();
    let row = csv.lines().nth(1).unwrap();
    let img = format!(
        "{}\n{}\n",
        header.replacen(
            "frame, face_id, timestamp, confidence, success",
            "face, confidence",
            1
        ),
        row.replacen("1, 0, 0, 0.98, 1, ", "0, 0.98, ", 1),
    );
    let image = parse_faces(img.as_bytes(), Path::new("img.csv"), &pixels()).unwrap();
    assert_eq!(image.faces[0].info.face_id, Some(0));
    assert_eq!(image.faces[0].info.frame, None);
    assert_eq!(image.faces[0].landmarks, faces.faces[0].landmarks);
}

#[test]
fn openface_csv_errors_name_the_line_and_column() {
    let csv = text("openface.csv");
    let mut lines: Vec<String> = csv.lines().map(str::to_owned).collect();
    let header = lines[0].clone();
    let x3 = header.split(", ").position(|n| n == "x_3").unwrap();
    let mut row: Vec<String> = lines[2].split(", ").map(str::to_owned).collect();
    row[x3] = "abc".to_owned();
    lines[2] = row.join(", ");
    let e = parse_landmarks(lines.join("\n").as_bytes(), Path::new("of.csv")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "of.csv: line 3: x_3: \"abc\" is not a number"
    );
    let short = format!("{header}\n1, 0, 0\n");
    let e = parse_landmarks(short.as_bytes(), Path::new("of.csv")).unwrap_err();
    assert!(matches!(e, InputError::Csv { line: 2, .. }), "{e:?}");
    assert!(e.to_string().contains("3 fields"), "{e}");
    // A collinear face in row 2 is an error about that face and line.
    let mut rows: Vec<String> = csv.lines().map(str::to_owned).collect();
    let names: Vec<&str> = header.split(", ").collect();
    let mut fields: Vec<String> = rows[1].split(", ").map(str::to_owned).collect();
    for (i, n) in names.iter().enumerate() {
        if let Some(k) = n.strip_prefix("y_") {
            fields[i] = k.to_owned();
        } else if let Some(k) = n.strip_prefix("x_") {
            fields[i] = k.to_owned();
        }
    }
    rows[1] = fields.join(", ");
    let e = parse_faces(rows.join("\n").as_bytes(), Path::new("of.csv"), &pixels()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "of.csv: face 0 (line 2): all 68 points lie on one line"
    );
    // Only lost faces: nothing to fit, said so.
    let lost = format!("{header}\n{}\n", csv.lines().nth(3).unwrap());
    let e = parse_landmarks(lost.as_bytes(), Path::new("of.csv")).unwrap_err();
    assert!(matches!(e, InputError::NoFaces { skipped: 1, .. }), "{e:?}");
    assert!(
        e.to_string()
            .starts_with("of.csv: no face in the file (1 skipped: OpenFace"),
        "{e}"
    );
    // A .csv without landmark columns.
    let e = parse_landmarks(b"a,b\n1,2\n", Path::new("of.csv")).unwrap_err();
    assert!(matches!(e, InputError::Csv { line: 1, .. }), "{e:?}");
    assert!(e.to_string().contains("x_0"), "{e}");
}

#[test]
fn numpy_savetxt_text() {
    let reference = read_landmarks(&data("face_alignment_one.json")).unwrap();
    for name in ["savetxt.txt", "savetxt_3d.txt"] {
        let faces = read_faces(&data(name), &pixels()).unwrap();
        assert_eq!(faces.format, Format::Text);
        assert!(
            max_offset(&faces.faces[0].landmarks, &reference) < 1e-4,
            "{name}"
        );
    }
    // Commas, %.3f.
    assert!(
        max_offset(
            &read_landmarks(&data("savetxt_comma.csv")).unwrap(),
            &reference
        ) < 6e-4
    );
    // Under any name (content decides), with comments and blank lines.
    let t = format!("# header\n\n{}\n# footer\n", text("savetxt.txt"));
    let l = parse_landmarks(t.as_bytes(), Path::new("points")).unwrap();
    assert!(max_offset(&l, &reference) < 1e-4);
    // Errors name the line.
    let broken = text("savetxt.txt").replacen("e+02 ", "e+02 x", 1);
    let e = parse_landmarks(broken.as_bytes(), Path::new("p.txt")).unwrap_err();
    assert!(matches!(e, InputError::Text { line: 2, .. }), "{e:?}");
    let e = parse_landmarks(b"1 2\n3 4\n5 6 7\n", Path::new("p.txt")).unwrap_err();
    assert!(
        matches!(e, InputError::MixedDimensions { index: 2, .. }),
        "{e:?}"
    );
    let e = parse_landmarks(b"1 2\n3 4\n5 6\n", Path::new("p.txt")).unwrap_err();
    assert_eq!(e.to_string(), "p.txt: expected 68 points, found 3");
    let e = parse_landmarks(b"1,,2\n3,4\n5,6\n", Path::new("p.txt")).unwrap_err();
    assert!(e.to_string().contains("line 1: an empty field"), "{e}");
    let e = parse_landmarks(b"hello\n", Path::new("p.txt")).unwrap_err();
    assert!(matches!(e, InputError::Text { line: 1, .. }), "{e:?}");
}

#[test]
fn mediapipe_478_and_468_point_meshes_map_to_68() {
    let options = pixels().with_image_size(Some(ASTRONAUT));
    let faces = read_faces(&data("mediapipe_478.json"), &options).unwrap();
    assert!(faces.normalised);
    let face = &faces.faces[0];
    assert_eq!(face.info.points_in_file, 478);
    assert_eq!(face.landmarks.image_size(), Some(ASTRONAUT));
    // MediaPipe's face against dlib's, same photo: the table's picks land
    // near dlib's points (3.3 % measured; a mirrored or shifted table, or
    // unscaled coordinates, give tens of percent).
    let error = nme(&face.landmarks, &dlib());
    assert!(error < 0.05, "NME {error}");
    // The Tasks API's JavaScript result, the same mesh.
    let tasks = read_faces(&data("mediapipe_tasks.json"), &options).unwrap();
    assert_eq!(tasks.faces[0].landmarks, face.landmarks);
    // The 468-point mesh (no irises) is the same first 468 points.
    let mesh: serde_json::Value = serde_json::from_str(&text("mediapipe_478.json")).unwrap();
    let first468 = serde_json::Value::Array(mesh.as_array().unwrap()[..468].to_vec());
    let f468 = parse_faces(
        first468.to_string().as_bytes(),
        Path::new("m.json"),
        &options,
    )
    .unwrap();
    assert_eq!(f468.faces[0].landmarks, face.landmarks);
    assert_eq!(f468.faces[0].info.points_in_file, 468);
    // Converted to pixels by the user (x·W, y·H), a mesh is still mapped.
    let px: Vec<[f64; 2]> = mesh
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            [
                p["x"].as_f64().unwrap() * 415.0 - 0.5,
                p["y"].as_f64().unwrap() * 415.0 - 0.5,
            ]
        })
        .collect();
    let l = parse_landmarks(json_pairs(&px).as_bytes(), Path::new("px.json")).unwrap();
    assert!(max_offset(&l, &face.landmarks) < 1e-6);
}

#[test]
fn normalised_coordinates_are_never_taken_as_pixels() {
    let mesh = text("mediapipe_478.json");
    // No size anywhere: refused, with the way out in the message.
    for e in [
        read_landmarks(&data("mediapipe_478.json")).unwrap_err(),
        parse_faces(mesh.as_bytes(), Path::new("mediapipe_478.json"), &pixels()).unwrap_err(),
    ] {
        assert!(
            matches!(e, InputError::NormalisedWithoutSize { .. }),
            "{e:?}"
        );
        let msg = e.to_string();
        for needle in [
            "mediapipe_478.json: ",
            "normalised",
            "\"image\"",
            "--image-size",
            "--pixels",
        ] {
            assert!(msg.contains(needle), "{msg}");
        }
    }
    // The size from the file's image object, for any format that has one.
    let f = face();
    let unit: Vec<[f64; 2]> = f
        .iter()
        .map(|[x, y]| [(x + 0.5) / 400.0, (y + 0.5) / 500.0])
        .collect();
    let with_image = format!(
        "{{\"image\": {{\"width\": 400, \"height\": 500}}, \"landmarks\": {}}}",
        json_pairs(&unit)
    );
    let l = parse_landmarks(with_image.as_bytes(), Path::new("n.json")).unwrap();
    for (p, q) in l.to_arrays().iter().zip(&f) {
        assert!(
            (p[0] - q[0]).abs() < 1e-9 && (p[1] - q[1]).abs() < 1e-9,
            "{p:?} {q:?}"
        );
    }
    // The caller's size wins over the file's for normalised coordinates.
    let options = pixels().with_image_size(Some(ImageSize {
        width: 800,
        height: 1000,
    }));
    let faces = parse_faces(with_image.as_bytes(), Path::new("n.json"), &options).unwrap();
    let scaled = &faces.faces[0].landmarks;
    assert!((scaled.points()[0].x - (2.0 * f[0][0] + 0.5)).abs() < 1e-9);
    assert_eq!(
        scaled.image_size(),
        Some(ImageSize {
            width: 800,
            height: 1000
        })
    );
    // …while pixel files keep their own size (the caller compares).
    let px = format!(
        "{{\"image\": {{\"width\": 400, \"height\": 500}}, \"landmarks\": {}}}",
        json_pairs(&f)
    );
    let faces = parse_faces(px.as_bytes(), Path::new("p.json"), &options).unwrap();
    assert!(!faces.normalised);
    assert_eq!(
        faces.faces[0].landmarks.image_size(),
        Some(ImageSize {
            width: 400,
            height: 500
        })
    );
    // Without a size in the file the caller's is kept.
    let faces = parse_faces(json_pairs(&f).as_bytes(), Path::new("p.json"), &options).unwrap();
    assert_eq!(faces.faces[0].landmarks.image_size(), options.image_size);
    // A tiny synthetic face the caller declares as pixels stays as written.
    let tiny: Vec<[f64; 2]> = f.iter().map(|[x, y]| [x / 1000.0, y / 1000.0]).collect();
    let as_pixels = pixels().with_coordinates(Coordinates::Pixels);
    let l = &parse_faces(
        json_pairs(&tiny).as_bytes(),
        Path::new("t.json"),
        &as_pixels,
    )
    .unwrap()
    .faces[0]
        .landmarks;
    assert!(close(&l.to_arrays(), &tiny));
    // Declared normalised, scaled whatever the values (and refused without a size).
    let declared = pixels().with_coordinates(Coordinates::Normalised);
    let e = parse_faces(json_pairs(&f).as_bytes(), Path::new("d.json"), &declared).unwrap_err();
    assert!(e.to_string().contains("as the caller said"), "{e}");
    let ok = parse_faces(
        json_pairs(&tiny).as_bytes(),
        Path::new("d.json"),
        &declared.with_image_size(Some(ImageSize {
            width: 1000,
            height: 1000,
        })),
    )
    .unwrap();
    assert!((ok.faces[0].landmarks.points()[5].x - (f[5][0] - 0.5)).abs() < 1e-9);
    // A zero caller size is an error naming the file.
    let zero = pixels().with_image_size(Some(ImageSize {
        width: 0,
        height: 10,
    }));
    let e = parse_faces(json_pairs(&f).as_bytes(), Path::new("z.json"), &zero).unwrap_err();
    assert!(matches!(e, InputError::ImageSizeZero { .. }), "{e:?}");
    // Normalised text and CSV are caught the same way.
    let txt: String = unit.iter().map(|[x, y]| format!("{x} {y}\n")).collect();
    let e = parse_landmarks(txt.as_bytes(), Path::new("n.txt")).unwrap_err();
    assert!(
        matches!(e, InputError::NormalisedWithoutSize { .. }),
        "{e:?}"
    );
}
