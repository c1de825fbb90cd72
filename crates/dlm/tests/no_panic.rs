//! No input panics: random bytes and mutated valid files through both parsers.
#![allow(clippy::unwrap_used)]

mod common;

use common::{face, face3d, json_flat, json_pairs, json_triples, pts};
use dlm::{Coordinates, ImageSize, ReadOptions, parse_configuration, parse_faces, parse_landmarks};
use proptest::prelude::*;
use std::fmt::Write as _;
use std::path::Path;

/// Every reader option a caller can pass.
fn options() -> [ReadOptions; 4] {
    let size = Some(ImageSize {
        width: 640,
        height: 480,
    });
    [
        ReadOptions::default(),
        ReadOptions::default().with_image_size(size),
        ReadOptions::default().with_coordinates(Coordinates::Pixels),
        ReadOptions::default()
            .with_coordinates(Coordinates::Normalised)
            .with_image_size(size),
    ]
}

/// Every parser on the bytes, under every name that picks a format; Ok or
/// Err, never a panic, and every error names the file.
fn parse_all(bytes: &[u8]) {
    for origin in ["in.json", "in.pts", "in", "in.csv", "in.txt"] {
        let origin = Path::new(origin);
        for o in options() {
            match parse_faces(bytes, origin, &o) {
                Ok(faces) => {
                    let _ = faces.get(1);
                    let _ = faces.into_first();
                }
                Err(e) => {
                    assert_eq!(e.path(), origin);
                    assert!(
                        e.to_string().starts_with(&origin.display().to_string()),
                        "{e}"
                    );
                }
            }
        }
    }
    for origin in ["in.json", "in.pts", "in"] {
        let origin = Path::new(origin);
        if let Err(e) = parse_landmarks(bytes, origin) {
            assert_eq!(e.path(), origin);
            assert!(
                e.to_string().starts_with(&origin.display().to_string()),
                "{e}"
            );
        }
        if let Err(e) = parse_configuration(bytes, origin) {
            assert_eq!(e.path(), origin);
        }
    }
}

fn seeds() -> Vec<Vec<u8>> {
    let f = face();
    vec![
        json_pairs(&f).into_bytes(),
        format!(
            "{{\"image\": {{\"width\": 640, \"height\": 480}}, \"landmarks\": {}}}",
            json_pairs(&f)
        )
        .into_bytes(),
        json_flat(&f).into_bytes(),
        json_triples(&face3d()).into_bytes(),
        pts(&f).into_bytes(),
    ]
}

/// Seeds of the formats read by `parse_faces` (valid under the name "in",
/// with an image size for the normalised ones).
fn face_seeds() -> Vec<Vec<u8>> {
    let f = face();
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let objects: Vec<String> = f
        .iter()
        .map(|[x, y]| format!("{{\"x\": {x}, \"y\": {y}}}"))
        .collect();
    let objects = format!("[{}]", objects.join(", "));
    let mut csv = String::from("frame, face_id, timestamp, confidence, success");
    for axis in ["x", "y"] {
        for i in 0..68 {
            write!(csv, ", {axis}_{i}").unwrap();
        }
    }
    for (frame, success) in [(1, 1), (2, 0), (3, 1)] {
        write!(csv, "\n{frame}, 0, 0.{frame}, 0.9, {success}").unwrap();
        for axis in 0..2 {
            for p in &f {
                write!(csv, ", {:.1}", p[axis]).unwrap();
            }
        }
    }
    csv.push('\n');
    let text: String = f.iter().map(|[x, y]| format!("{x:e} {y:e}\n")).collect();
    vec![
        csv.into_bytes(),
        format!("# x y\n{text}").into_bytes(),
        text.replace(' ', ",").into_bytes(),
        std::fs::read(data.join("mediapipe_478.json")).unwrap(),
        objects.clone().into_bytes(),
        format!("[{}, {}]", json_pairs(&f), json_triples(&face3d())).into_bytes(),
        format!("{{\"faceLandmarks\": [{objects}, {objects}]}}").into_bytes(),
    ]
}

#[derive(Debug, Clone)]
enum Mutation {
    Flip { at: usize, mask: u8 },
    Set { at: usize, byte: u8 },
    Truncate { at: usize },
    Insert { at: usize, bytes: Vec<u8> },
    Duplicate { at: usize, len: usize, to: usize },
    Delete { at: usize, len: usize },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let at = any::<usize>();
    // Bytes that matter to the grammars, plus anything.
    let special = prop::sample::select(b"[]{},:.-+eE0123456789 \n\"\\nai\xff\xc3".to_vec());
    prop_oneof![
        (at, 1u8..).prop_map(|(at, mask)| Mutation::Flip { at, mask }),
        (at, special.clone()).prop_map(|(at, byte)| Mutation::Set { at, byte }),
        at.prop_map(|at| Mutation::Truncate { at }),
        (
            at,
            prop::collection::vec(prop_oneof![special, any::<u8>()], 1..40)
        )
            .prop_map(|(at, bytes)| Mutation::Insert { at, bytes }),
        (at, 1usize..400, any::<usize>()).prop_map(|(at, len, to)| Mutation::Duplicate {
            at,
            len,
            to
        }),
        (at, 1usize..50).prop_map(|(at, len)| Mutation::Delete { at, len }),
    ]
}

fn apply(bytes: &mut Vec<u8>, m: &Mutation) {
    let n = bytes.len().max(1);
    match m {
        Mutation::Flip { at, mask } => {
            if let Some(b) = bytes.get_mut(at % n) {
                *b ^= mask;
            }
        }
        Mutation::Set { at, byte } => {
            if let Some(b) = bytes.get_mut(at % n) {
                *b = *byte;
            }
        }
        Mutation::Truncate { at } => bytes.truncate(at % n),
        Mutation::Insert { at, bytes: new } => {
            let at = at % (bytes.len() + 1);
            bytes.splice(at..at, new.iter().copied());
        }
        Mutation::Duplicate { at, len, to } => {
            let start = at % n;
            let end = (start + len).min(bytes.len());
            let chunk = bytes.get(start..end).unwrap_or_default().to_vec();
            let to = to % (bytes.len() + 1);
            bytes.splice(to..to, chunk);
        }
        Mutation::Delete { at, len } => {
            let start = at % n;
            let end = (start + len).min(bytes.len());
            if start < end {
                bytes.drain(start..end);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        parse_all(&bytes);
    }

    #[test]
    fn random_grammar_soup_never_panics(
        bytes in prop::collection::vec(
            prop::sample::select(b"[]{},:.-e0123456789 \n\"landmarksimagewidthheightversionn_points".to_vec()),
            0..400,
        )
    ) {
        parse_all(&bytes);
    }

    #[test]
    fn mutated_valid_files_never_panic(
        seed in 0usize..5,
        mutations in prop::collection::vec(mutation(), 1..6),
    ) {
        let mut bytes = seeds().swap_remove(seed);
        for m in &mutations {
            apply(&mut bytes, m);
        }
        parse_all(&bytes);
    }

    #[test]
    fn mutated_files_of_every_format_never_panic(
        seed in 0usize..7,
        mutations in prop::collection::vec(mutation(), 1..6),
    ) {
        let mut bytes = face_seeds().swap_remove(seed);
        for m in &mutations {
            apply(&mut bytes, m);
        }
        parse_all(&bytes);
    }

    #[test]
    fn csv_and_text_soup_never_panics(
        bytes in prop::collection::vec(
            prop::sample::select(b"x_0y_1,, \n#\t.-e0123456789successframeface_id\"{[".to_vec()),
            0..400,
        )
    ) {
        parse_all(&bytes);
    }
}

#[test]
fn face_seeds_are_valid() {
    let size = ReadOptions::default().with_image_size(Some(ImageSize {
        width: 640,
        height: 480,
    }));
    let counts: Vec<usize> = face_seeds()
        .iter()
        .map(|s| parse_faces(s, Path::new("in"), &size).unwrap().len())
        .collect();
    assert_eq!(counts, [2, 1, 1, 1, 1, 2, 2]);
}

#[test]
fn seeds_are_valid() {
    for s in seeds() {
        parse_landmarks(&s, Path::new("in.json")).unwrap();
        parse_configuration(&s, Path::new("in")).unwrap();
    }
}

#[test]
fn pathological_inputs_do_not_panic() {
    let deep_object = format!("{}{}", "{\"a\":".repeat(100_000), "}".repeat(100_000));
    let cases: Vec<Vec<u8>> = vec![
        "[".repeat(1_000_000).into_bytes(),
        deep_object.into_bytes(),
        format!("[{}]", vec!["[1,2]"; 200_000].join(",")).into_bytes(),
        format!("version: 1\nn_points: {}\n{{\n}}\n", u64::MAX).into_bytes(),
        "version: 1\nn_points: 99999999999999999999999\n{\n}\n"
            .as_bytes()
            .to_vec(),
        b"\xEF\xBB\xBF".to_vec(),
        b"\xEF\xBB".to_vec(),
        "n_points:".as_bytes().to_vec(),
        "{\"landmarks\": [1e308, 1e308, -1e308, 5e-324]}"
            .as_bytes()
            .to_vec(),
        "[[\"é😀".as_bytes().to_vec(),
        format!("x_0,y_0\n{}", "1,2\n".repeat(50_000)).into_bytes(),
        format!("{}x_0, y_0\n1\n", ",".repeat(100_000)).into_bytes(),
        "1 2\n".repeat(100_000).into_bytes(),
        format!("[{}]", vec![json_pairs(&face()); 300].join(",")).into_bytes(),
        format!("[{}]", vec!["[{\"x\": 1}]"; 100_000].join(",")).into_bytes(),
    ];
    for c in &cases {
        parse_all(c);
    }
}
