//! No input panics: random bytes and mutated valid files through both parsers.
#![allow(clippy::unwrap_used)]

mod common;

use common::{face, face3d, json_flat, json_pairs, json_triples, pts};
use dlm::{parse_configuration, parse_landmarks};
use proptest::prelude::*;
use std::path::Path;

/// Both parsers on the bytes, under both a .json and a .pts name; Ok or Err, never a panic.
fn parse_all(bytes: &[u8]) {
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
    ];
    for c in &cases {
        parse_all(c);
    }
}
