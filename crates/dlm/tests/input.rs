//! Landmark file formats: every accepted form, and every rejection with its message.
#![allow(clippy::unwrap_used)]

mod common;

use common::{face, face3d, json_flat, json_pairs, json_triples, pts};
use dlm::{
    Configuration, ImageSize, InputError, Landmarks, MAX_INPUT_BYTES, parse_configuration,
    parse_landmarks, read_configuration, read_landmarks,
};
use std::path::Path;

const ORIGIN: &str = "faces/photo_01.json";

fn landmarks(text: &str) -> Result<Landmarks, InputError> {
    parse_landmarks(text.as_bytes(), Path::new(ORIGIN))
}

fn configuration(text: &str) -> Result<Configuration, InputError> {
    parse_configuration(text.as_bytes(), Path::new(ORIGIN))
}

/// The error, after checking that its message names the file and contains `needles`.
fn rejected(result: Result<Landmarks, InputError>, needles: &[&str]) -> InputError {
    let e = result.expect_err("the input must be rejected");
    check_message(&e, needles);
    e
}

fn check_message(e: &InputError, needles: &[&str]) {
    let msg = e.to_string();
    assert!(
        msg.starts_with(ORIGIN) || e.path() != Path::new(ORIGIN),
        "{msg}"
    );
    assert!(msg.contains(&e.path().display().to_string()), "{msg}");
    for n in needles {
        assert!(msg.contains(n), "{msg:?} lacks {n:?}");
    }
}

fn close(a: &Landmarks, b: &[[f64; 2]; 68]) -> bool {
    a.to_arrays()
        .iter()
        .zip(b)
        .all(|(p, q)| (p[0] - q[0]).abs() < 1e-9 && (p[1] - q[1]).abs() < 1e-9)
}

#[test]
fn every_accepted_form_gives_the_same_landmarks() {
    let f = face();
    let triples = face3d()
        .iter()
        .zip(&f)
        .map(|(p, q)| [q[0], q[1], p[2]])
        .collect::<Vec<_>>();
    let forms = [
        json_pairs(&f),
        format!("{{\"landmarks\": {}}}", json_pairs(&f)),
        format!(
            "{{\"detector\": {{\"name\": \"x\", \"v\": [1, [2]]}}, \"landmarks\": {}}}",
            json_flat(&f)
        ),
        json_flat(&f),
        json_triples(&triples),
        format!("\u{feff}  \n{}", json_pairs(&f)),
        pts(&f),
        pts(&f).replace('\n', "\r\n"),
    ];
    for text in &forms {
        let l = landmarks(text).unwrap();
        assert!(close(&l, &f), "{text:.60}");
        assert_eq!(l.image_size(), None);
    }
    // A .pts without a version header is recognised by its extension.
    let body = pts(&f).replace("version: 1\n", "");
    let l = parse_landmarks(body.as_bytes(), Path::new("a/b.PTS")).unwrap();
    assert!(close(&l, &f));
}

#[test]
fn pts_coordinates_are_shifted_to_zero_based() {
    let mut text = String::from("version: 1\nn_points:  68\n{\n");
    for i in 0..68 {
        text.push_str(&format!("{} {}\n", 1 + i, 1 + (i * i) % 17));
    }
    text.push('}');
    let l = landmarks(&text).unwrap();
    assert_eq!(l.points()[0].x, 0.0);
    assert_eq!(l.points()[0].y, 0.0);
    assert_eq!(l.points()[5].x, 5.0);
    assert_eq!(l.points()[5].y, 8.0);
}

#[test]
fn image_size_is_read_and_inter_ocular_is_the_outer_eye_distance() {
    let f = face();
    let text = format!(
        "{{\"image\": {{\"width\": 640, \"height\": 480.0, \"channels\": 3}}, \"landmarks\": {}}}",
        json_pairs(&f)
    );
    let l = landmarks(&text).unwrap();
    assert_eq!(
        l.image_size(),
        Some(ImageSize {
            width: 640,
            height: 480
        })
    );
    assert!((l.inter_ocular() - (f[45][0] - f[36][0])).abs() < 1e-12);
    assert_eq!(
        landmarks(&format!(
            "{{\"image\": null, \"landmarks\": {}}}",
            json_pairs(&f)
        ))
        .unwrap()
        .image_size(),
        None
    );
}

#[test]
fn configurations_take_any_k_and_keep_z() {
    let c = configuration("[[0, 0], [1, 0], [0, 1], [2, 2]]").unwrap();
    assert_eq!((c.len(), c.dimension()), (4, 2));
    let c = configuration("[0, 0, 1, 0, 0, 1]").unwrap();
    assert_eq!((c.len(), c.dimension()), (3, 2));
    let c = configuration("{\"landmarks\": [[0, 0, 1], [1, 0, 2], [0, 1, 3]]}").unwrap();
    let Configuration::Spatial(p) = &c else {
        panic!("3D expected")
    };
    assert_eq!(p[2].z, 3.0);
    // Collinear configurations are valid shapes; collinear faces are not.
    assert_eq!(configuration("[[0, 0], [1, 1], [2, 2]]").unwrap().len(), 3);
    let c = parse_configuration(pts(&face()).as_bytes(), Path::new("x.pts")).unwrap();
    assert_eq!((c.len(), c.dimension()), (68, 2));
    let c = configuration(&json_pairs(&face())).unwrap();
    assert_eq!(
        Configuration::from(&landmarks(&json_pairs(&face())).unwrap()),
        c
    );
}

#[test]
fn files_are_read_and_io_errors_name_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("face.pts");
    std::fs::write(&good, pts(&face())).unwrap();
    assert!(close(&read_landmarks(&good).unwrap(), &face()));
    assert_eq!(read_configuration(&good).unwrap().len(), 68);

    let missing = dir.path().join("missing.json");
    let e = read_landmarks(&missing).unwrap_err();
    assert!(matches!(e, InputError::Io { .. }), "{e:?}");
    assert!(e.to_string().contains("missing.json"), "{e}");
    assert_eq!(e.path(), missing);

    let e = read_configuration(dir.path()).unwrap_err();
    assert!(matches!(e, InputError::NotAFile { .. }), "{e:?}");
    assert!(
        e.to_string().contains(&dir.path().display().to_string()),
        "{e}"
    );

    let big = dir.path().join("big.json");
    let file = std::fs::File::create(&big).unwrap();
    file.set_len(MAX_INPUT_BYTES + 1).unwrap();
    let e = read_landmarks(&big).unwrap_err();
    assert!(matches!(e, InputError::TooLarge { .. }), "{e:?}");
    assert!(e.to_string().contains("big.json"), "{e}");
}

#[test]
fn too_large_in_memory() {
    let bytes = vec![b' '; MAX_INPUT_BYTES as usize + 1];
    let e = rejected(
        parse_landmarks(&bytes, Path::new(ORIGIN)),
        &["bytes", "limit"],
    );
    assert!(matches!(e, InputError::TooLarge { .. }));
}

#[test]
fn empty_and_unknown_format() {
    assert!(matches!(
        rejected(landmarks(""), &["empty"]),
        InputError::Empty { .. }
    ));
    assert!(matches!(
        rejected(landmarks(" \n\t"), &["empty"]),
        InputError::Empty { .. }
    ));
    let e = parse_landmarks(b"1 2\n3 4\n", Path::new("a.txt")).unwrap_err();
    assert!(e.to_string().starts_with("a.txt: unknown format"), "{e}");
    assert!(matches!(e, InputError::UnknownFormat { .. }));
    // A file named .json is parsed as JSON whatever it starts with.
    assert!(matches!(
        landmarks("1 2\n3 4\n").unwrap_err(),
        InputError::Json { .. }
    ));
}

#[test]
fn invalid_utf8_reports_the_byte_offset() {
    let mut bytes = json_pairs(&face()).into_bytes();
    bytes[10] = 0xFF;
    let e = rejected(
        parse_landmarks(&bytes, Path::new(ORIGIN)),
        &["UTF-8", "offset 10"],
    );
    assert!(matches!(e, InputError::InvalidUtf8 { offset: 10, .. }));
}

#[test]
fn invalid_json_reports_line_and_column() {
    let e = rejected(
        landmarks("[[1, 2],\n [3, 4,, ]]"),
        &["invalid JSON", "line 2", "column"],
    );
    assert!(matches!(e, InputError::Json { line: 2, .. }), "{e:?}");
    let e = rejected(landmarks("[[1, 1e400]]"), &["invalid JSON"]);
    assert!(matches!(e, InputError::Json { .. }), "{e:?}");
}

#[test]
fn nesting_is_limited_in_the_points_and_in_the_document() {
    let e = rejected(
        landmarks("[[[1, 2]], [3, 4]]"),
        &["point 0", "nested deeper"],
    );
    assert!(matches!(e, InputError::TooDeep { .. }), "{e:?}");
    let deep = format!("{}1{}", "[".repeat(200), "]".repeat(200));
    let e = rejected(landmarks(&deep), &["nested deeper", "depth 200"]);
    assert!(matches!(e, InputError::TooDeep { .. }), "{e:?}");
    let deep_meta = format!(
        "{{\"meta\": {}0{}, \"landmarks\": {}}}",
        "[".repeat(20),
        "]".repeat(20),
        json_pairs(&face())
    );
    assert!(matches!(
        rejected(landmarks(&deep_meta), &["document"]),
        InputError::TooDeep { .. }
    ));
}

#[test]
fn unexpected_json_shapes() {
    for (text, needle) in [
        ("42", "a number"),
        ("\"x\"", "a string"),
        ("{\"points\": []}", "no \"landmarks\""),
        ("{\"landmarks\": {\"a\": 1}}", "\"landmarks\" is an object"),
    ] {
        let e = rejected(landmarks(text), &[needle]);
        assert!(matches!(e, InputError::UnexpectedJson { .. }), "{e:?}");
    }
}

#[test]
fn points_that_are_not_arrays_of_numbers_are_named() {
    for (text, index, needle) in [
        ("[[1, 2], \"a\"]", 1, "a string"),
        ("[[1, 2], [3, 4], {\"x\": 1, \"y\": 2}]", 2, "an object"),
        ("[[1, 2], 3]", 1, "bare number"),
        ("[[1, 2], [3, null]]", 1, "element 1 is null"),
        ("[[1, 2], [3, 4], [5]]", 2, "1 numbers"),
        ("[[1, 2], [3, 4, 5, 6]]", 1, "4 numbers"),
    ] {
        let e = rejected(landmarks(text), &[needle, &format!("point {index}")]);
        assert!(matches!(e, InputError::NotAPoint { .. }), "{e:?}");
        assert_eq!(e.point_index(), Some(index));
    }
    let e = rejected(
        landmarks("[1, 2, 3, \"4\"]"),
        &["value 3", "point 1", "a string"],
    );
    assert!(
        matches!(
            e,
            InputError::NotANumber {
                position: 3,
                index: 1,
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn mixed_dimensions_name_the_point() {
    let e = rejected(
        landmarks("[[1, 2], [3, 4], [5, 6, 7]]"),
        &["point 2", "3 coordinates", "mixed"],
    );
    assert!(matches!(
        e,
        InputError::MixedDimensions {
            index: 2,
            expected: 2,
            found: 3,
            ..
        }
    ));
    let text = "version: 1\nn_points: 3\n{\n1 2 3\n4 5 6\n7 8\n}\n";
    let e = rejected(landmarks(text), &["point 2", "mixed"]);
    assert!(matches!(e, InputError::MixedDimensions { index: 2, .. }));
}

#[test]
fn wrong_point_counts_say_found_and_expected() {
    let f = face();
    let e = rejected(
        landmarks(&json_pairs(&f[..67])),
        &["expected 68 points, found 67"],
    );
    assert!(matches!(
        e,
        InputError::WrongPointCount {
            found: 67,
            expected: 68,
            ..
        }
    ));
    let e = rejected(landmarks(&json_triples(&face3d()[..60])), &["found 60"]);
    assert!(matches!(e, InputError::WrongPointCount { .. }));
    let e = rejected(landmarks(&pts(&f[..66])), &["found 66"]);
    assert!(matches!(e, InputError::WrongPointCount { .. }));
    let e = rejected(landmarks("[]"), &["found 0"]);
    assert!(matches!(e, InputError::WrongPointCount { .. }));
    let e = rejected(landmarks("[1, 2, 3]"), &["even number", "3"]);
    assert!(matches!(e, InputError::OddFlatLength { len: 3, .. }));
    let e = configuration("[[1, 2], [3, 4]]").unwrap_err();
    check_message(&e, &["at least 3 points, found 2"]);
    assert!(matches!(
        e,
        InputError::TooFewPoints {
            found: 2,
            needed: 3,
            ..
        }
    ));
}

#[test]
fn non_finite_and_absurd_coordinates_name_the_point() {
    let mut text = pts(&face());
    text = text.replacen("201 ", "nan ", 1);
    let line = text.lines().position(|l| l.starts_with("nan")).unwrap();
    let e = rejected(
        landmarks(&text),
        &[&format!("point {}", line - 3), "non-finite x"],
    );
    assert!(
        matches!(e, InputError::NonFinite { axis: 'x', .. }),
        "{e:?}"
    );

    let mut f = face();
    f[12][1] = 2e7;
    let e = rejected(landmarks(&json_pairs(&f)), &["point 12", "absurd y", "2e7"]);
    assert!(
        matches!(
            e,
            InputError::OutOfRange {
                index: 12,
                axis: 'y',
                ..
            }
        ),
        "{e:?}"
    );
    let mut t = face3d().to_vec();
    t[3][2] = -1e8;
    let e = rejected(landmarks(&json_triples(&t)), &["point 3", "absurd z"]);
    assert!(
        matches!(
            e,
            InputError::OutOfRange {
                index: 3,
                axis: 'z',
                ..
            }
        ),
        "{e:?}"
    );

    let e = Landmarks::try_from_points(&[[f64::INFINITY, 0.0]; 68]).unwrap_err();
    check_message(&e, &["<points>", "point 0", "non-finite"]);
    let e = configuration("[[0, 0], [1, 0], [0, 1e9]]").unwrap_err();
    check_message(&e, &["point 2"]);
}

#[test]
fn coincident_and_collinear_points() {
    let e = rejected(
        landmarks(&json_pairs(&[[3.5, 7.0]; 68])),
        &["all 68 points coincide"],
    );
    assert!(matches!(e, InputError::Coincident { count: 68, .. }));
    let e = configuration("[[1, 2, 3], [1, 2, 3], [1, 2, 3]]").unwrap_err();
    check_message(&e, &["coincide"]);
    let line: Vec<[f64; 2]> = (0..68)
        .map(|i| [10.0 + i as f64, 5.0 + 2.0 * i as f64])
        .collect();
    let e = rejected(landmarks(&json_pairs(&line)), &["one line"]);
    assert!(matches!(e, InputError::Collinear { .. }));
    // 3D triples that are collinear once z is dropped are not a face either.
    let t: Vec<[f64; 3]> = line
        .iter()
        .enumerate()
        .map(|(i, p)| [p[0], p[1], i as f64])
        .collect();
    assert!(matches!(
        landmarks(&json_triples(&t)).unwrap_err(),
        InputError::Collinear { .. }
    ));
}

#[test]
fn image_size_errors() {
    let l = json_pairs(&face());
    for (image, needle) in [
        ("{\"width\": 0, \"height\": 480}", "0×480 is zero"),
        ("{\"width\": 640, \"height\": 0}", "640×0 is zero"),
    ] {
        let e = rejected(
            landmarks(&format!("{{\"image\": {image}, \"landmarks\": {l}}}")),
            &[needle],
        );
        assert!(matches!(e, InputError::ImageSizeZero { .. }), "{e:?}");
    }
    for (image, needle) in [
        ("[640, 480]", "is an array"),
        ("{\"height\": 480}", "no \"width\""),
        ("{\"width\": -1, \"height\": 480}", "\"width\" is -1"),
        ("{\"width\": 640.5, \"height\": 480}", "640.5"),
        (
            "{\"width\": 640, \"height\": \"480\"}",
            "\"height\" is a string",
        ),
        ("{\"width\": 640, \"height\": 1e12}", "whole number"),
    ] {
        let e = rejected(
            landmarks(&format!("{{\"image\": {image}, \"landmarks\": {l}}}")),
            &[needle],
        );
        assert!(matches!(e, InputError::InvalidImage { .. }), "{e:?}");
    }
    let good = landmarks(&l).unwrap();
    let e = good
        .try_with_image_size(Some(ImageSize {
            width: 0,
            height: 1,
        }))
        .unwrap_err();
    assert!(matches!(e, InputError::ImageSizeZero { .. }));
}

#[test]
fn pts_syntax_errors_name_the_line() {
    let f = face();
    let good = pts(&f);
    for (text, needle) in [
        (
            good.replace("n_points: 68\n", ""),
            "no \"n_points:\" header",
        ),
        (
            good.replace("n_points: 68", "n_points: many"),
            "line 2: n_points must be a whole number",
        ),
        (good.replace("{\n", ""), "line 3: expected a \"key: value\""),
        (good.replace("}\n", ""), "no \"}\" closes"),
        (format!("{good}trailing"), "line 73: text after the closing"),
        (good.replacen("201 ", "20x ", 1), "\"20x\" is not a number"),
        (
            good.replacen("201 ", "201 1 2 ", 1),
            "2 or 3 numbers, found more",
        ),
        ("version: 1\nn_points: 1\n".to_owned(), "no \"{\" opens"),
        (
            "version: 1\nn_points: 1\n{\n5\n}\n".to_owned(),
            "line 4: a point line holds 2 or 3 numbers, found 1",
        ),
    ] {
        let e = rejected(landmarks(&text), &[needle]);
        assert!(matches!(e, InputError::Pts { .. }), "{e:?}");
    }
    let e = rejected(
        landmarks(&good.replace("n_points: 68", "n_points: 67")),
        &["n_points: 67", "68 points are listed"],
    );
    assert!(matches!(
        e,
        InputError::PtsCount {
            header: 67,
            listed: 68,
            ..
        }
    ));
    let e = rejected(landmarks(&pts(&f[..67])), &["expected 68 points, found 67"]);
    assert!(matches!(e, InputError::WrongPointCount { .. }));
}
