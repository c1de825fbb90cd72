//! Fuzz targets, one per parser of a file a user hands kfm: random bytes and
//! mutations of valid files must give `Ok` or a typed error naming the file —
//! never a panic, a hang or an allocation abort.
//!
//! Parsers: OBJ meshes (`template::obj`), landmark index files
//! (`template::landmark_file`), FaceWarehouse `shape.bs`, the prepared-cache
//! header and sections (`template::cache`), and landmark JSON/.pts
//! (`dlm`, which also has its own `no_panic` suite).
//!
//! `KFM_FUZZ_CASES` sets the cases per target (default 64, so that
//! `cargo test` stays quick); `.ci/run` runs them with many more.
#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use std::path::Path;
use template::TemplateError;

fn cases() -> u32 {
    std::env::var("KFM_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(64)
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: cases(),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// A small valid OBJ: a quad fan and texture coordinates.
const OBJ: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n\
f 1/1 2/2 3/3 4/4\nf -1/-1 -2/-2 -3/-3\n";

fn landmark_index_text() -> String {
    (0..68).map(|i| format!("{i}\n")).collect()
}

/// Applies byte edits (position, byte) and an optional truncation.
fn mutate(seed: &[u8], edits: &[(usize, u8)], cut: Option<usize>) -> Vec<u8> {
    let mut out = seed.to_vec();
    if !out.is_empty() {
        for &(at, b) in edits {
            let at = at % out.len();
            out[at] = b;
        }
    }
    if let Some(cut) = cut {
        out.truncate(cut % (out.len() + 1));
    }
    out
}

fn names_the_file(e: &TemplateError, file: &Path) {
    let text = e.to_string();
    assert!(
        text.contains(&file.display().to_string()),
        "error does not name {}: {text}",
        file.display()
    );
}

fn write_temp(bytes: &[u8]) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("input");
    std::fs::write(&path, bytes).unwrap();
    (dir, path)
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn obj_reader(
        random in prop::collection::vec(any::<u8>(), 0..400),
        edits in prop::collection::vec((any::<usize>(), any::<u8>()), 0..12),
        cut in prop::option::of(any::<usize>()),
    ) {
        for bytes in [random.clone(), mutate(OBJ.as_bytes(), &edits, cut)] {
            let (_dir, path) = write_temp(&bytes);
            match template::obj::read_obj(&path) {
                Ok(mesh) => {
                    let n = mesh.positions.len() as u32;
                    prop_assert!(mesh.triangles.iter().flatten().all(|&i| i < n));
                }
                Err(e) => names_the_file(&e, &path),
            }
        }
    }

    #[test]
    fn landmark_index_reader(
        random in prop::collection::vec(any::<u8>(), 0..600),
        edits in prop::collection::vec((any::<usize>(), any::<u8>()), 0..8),
        cut in prop::option::of(any::<usize>()),
        vertices in 1usize..200,
    ) {
        let json = serde_json::to_string(&(0..68).collect::<Vec<u32>>()).unwrap();
        for bytes in [
            random.clone(),
            mutate(landmark_index_text().as_bytes(), &edits, cut),
            mutate(json.as_bytes(), &edits, cut),
        ] {
            let (_dir, path) = write_temp(&bytes);
            match template::landmark_file::read_landmark_indices(&path, vertices) {
                Ok(indices) => prop_assert!(indices.iter().all(|&i| (i as usize) < vertices)),
                Err(e) => names_the_file(&e, &path),
            }
        }
    }

    #[test]
    fn shape_bs_reader(
        header in prop::array::uniform3(any::<i32>()),
        body in prop::collection::vec(any::<u8>(), 0..300),
    ) {
        let mut bytes: Vec<u8> = header.iter().flat_map(|h| h.to_le_bytes()).collect();
        bytes.extend_from_slice(&body);
        // Also a consistent header for the body's length.
        let floats = body.len() / 12;
        let mut exact: Vec<u8> = [0i32, floats as i32, 3].iter().flat_map(|h| h.to_le_bytes()).collect();
        exact.extend_from_slice(&body[..floats * 12]);
        for bytes in [bytes, exact] {
            let (_dir, path) = write_temp(&bytes);
            match template::facewarehouse::read_blendshapes(&path) {
                Ok(b) => prop_assert!(b.shapes.iter().all(|s| s.len() == b.vertices)),
                Err(e) => names_the_file(&e, &path),
            }
        }
    }

    #[test]
    fn landmark_file_parsers(
        random in prop::collection::vec(any::<u8>(), 0..800),
        edits in prop::collection::vec((any::<usize>(), any::<u8>()), 0..8),
    ) {
        let points: Vec<[f64; 2]> = (0..68).map(|i| [f64::from(i).sin() * 50.0 + 100.0, f64::from(i) * 3.0]).collect();
        let json = serde_json::to_string(&points).unwrap();
        let pts = format!(
            "version: 1\nn_points: 68\n{{\n{}}}\n",
            points.iter().map(|p| format!("{} {}\n", p[0], p[1])).collect::<String>()
        );
        for (bytes, name) in [
            (random.clone(), "in.json"),
            (mutate(json.as_bytes(), &edits, None), "in.json"),
            (mutate(pts.as_bytes(), &edits, None), "in.pts"),
        ] {
            let origin = Path::new(name);
            if let Err(e) = dlm::parse_landmarks(&bytes, origin) {
                prop_assert!(e.to_string().contains(name), "{e}");
            }
        }
    }
}

/// A valid cache file's bytes (small synthetic database).
fn cache_bytes() -> &'static [u8] {
    static BYTES: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    BYTES.get_or_init(|| {
        let db = template::synthetic::generate(
            &template::synthetic::SyntheticSpec::new(2, 3, 1).with_vertices(300),
        );
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.kfmt");
        template::cache::write_cache(&db, &path, "fuzz", &template::NoProgress).unwrap();
        std::fs::read(&path).unwrap()
    })
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn cache_header_and_sections(
        word in 0usize..16,
        value in prop_oneof![any::<u64>(), 0u64..10, Just(u64::MAX), Just(1 << 40)],
        edits in prop::collection::vec((any::<usize>(), any::<u8>()), 0..6),
        cut in prop::option::of(any::<usize>()),
    ) {
        let mut bytes = cache_bytes().to_vec();
        bytes[8 * word..8 * word + 8].copy_from_slice(&value.to_ne_bytes());
        let bytes = mutate(&bytes, &edits, cut);
        let (_dir, path) = write_temp(&bytes);
        for result in [
            template::cache::open_cache(&path).map(drop),
            template::cache::open_cache_copied(&path).map(drop),
            template::cache::verify_cache(&path),
        ] {
            if let Err(e) = result {
                names_the_file(&e, &path);
            }
        }
    }
}
