//! The MediaPipe 478 → 68 table: structure, symmetry, order along the
//! contours, and MediaPipe's own mesh of a real photo
//! (`tests/data/mediapipe_478.json`, see `tools/make_format_fixtures.py`).
#![allow(clippy::unwrap_used)]

use dlm::mediapipe::{
    FACE_OVAL, LEFT_BROW_UPPER, LEFT_EYE_LOWER, LEFT_EYE_UPPER, LIPS_INNER_LOWER, LIPS_INNER_UPPER,
    LIPS_OUTER_LOWER, LIPS_OUTER_UPPER, MESH_POINTS, MIDLINE, MIRROR_PAIRS, NOSE_MIDLINE,
    REFINED_MESH_POINTS, RIGHT_BROW_UPPER, RIGHT_EYE_LOWER, RIGHT_EYE_UPPER, TO_IBUG, is_mesh,
    mirror, to_ibug, try_to_ibug,
};
use dlm::scheme;
use nalgebra::{Matrix3, Vector3};
use std::collections::HashSet;

/// MediaPipe's mesh of examples/astronaut.png (415×415), in pixels (z scaled like x).
fn astronaut_mesh() -> Vec<Vector3<f64>> {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/mediapipe_478.json");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| {
            Vector3::new(
                p["x"].as_f64().unwrap(),
                p["y"].as_f64().unwrap(),
                p["z"].as_f64().unwrap(),
            ) * 415.0
        })
        .collect()
}

/// Position of each vertex in `contour`, which must hold them all.
fn positions(contour: &[usize], vertices: &[usize]) -> Vec<usize> {
    vertices
        .iter()
        .map(|v| {
            contour
                .iter()
                .position(|c| c == v)
                .unwrap_or_else(|| panic!("{v} not on {contour:?}"))
        })
        .collect()
}

fn increasing(p: &[usize]) -> bool {
    p.windows(2).all(|w| w[0] < w[1])
}

fn ibug(indices: &[usize]) -> Vec<usize> {
    indices.iter().map(|&i| TO_IBUG[i]).collect()
}

#[test]
fn the_table_is_68_distinct_mesh_vertices() {
    assert_eq!(TO_IBUG.len(), 68);
    assert_eq!(
        TO_IBUG.iter().collect::<HashSet<_>>().len(),
        68,
        "indices repeat"
    );
    // Below 468: the same table serves the 468-point mesh and the refined 478.
    assert!(TO_IBUG.iter().all(|&v| v < MESH_POINTS));
    assert!(is_mesh(468) && is_mesh(478) && !is_mesh(68) && !is_mesh(477));
    let mesh: Vec<usize> = (0..REFINED_MESH_POINTS).collect();
    assert_eq!(to_ibug(&mesh), TO_IBUG);
    assert_eq!(try_to_ibug(&mesh[..468]), Some(TO_IBUG));
    assert_eq!(try_to_ibug(&mesh[..467]), None);
    // The well-known anchors.
    for (i, v) in [
        (36, 33),
        (39, 133),
        (42, 362),
        (45, 263),
        (30, 4),
        (48, 61),
        (54, 291),
        (8, 152),
    ] {
        assert_eq!(TO_IBUG[i], v, "iBUG {i}");
    }
}

#[test]
fn mirror_pairs_map_to_mirrored_vertices() {
    // The pair list is a partial involution off the midline.
    let mut seen = HashSet::new();
    for &(r, l) in &MIRROR_PAIRS {
        assert!(r < MESH_POINTS && l < MESH_POINTS && r != l);
        assert!(seen.insert(r) && seen.insert(l), "{r} or {l} listed twice");
        assert!(!MIDLINE.contains(&r) && !MIDLINE.contains(&l));
        assert_eq!((mirror(r), mirror(l)), (Some(l), Some(r)));
    }
    for &m in &MIDLINE {
        assert_eq!(mirror(m), Some(m));
    }
    // The table commutes with the mirror maps: iBUG's pair (i, MIRROR[i])
    // goes to a MediaPipe pair, the iBUG midline to MediaPipe's.
    for i in 0..68 {
        assert_eq!(
            mirror(TO_IBUG[i]),
            Some(TO_IBUG[scheme::MIRROR[i]]),
            "iBUG {i}"
        );
    }
    for &i in scheme::MIDLINE {
        assert!(MIDLINE.contains(&TO_IBUG[i]), "iBUG {i} → {}", TO_IBUG[i]);
    }
    // The contours are mirror images of each other, position by position.
    for (right, left) in [
        (&RIGHT_BROW_UPPER[..], &LEFT_BROW_UPPER[..]),
        (&RIGHT_EYE_UPPER[..], &LEFT_EYE_UPPER[..]),
        (&RIGHT_EYE_LOWER[..], &LEFT_EYE_LOWER[..]),
    ] {
        for (&r, &l) in right.iter().zip(left) {
            assert_eq!(mirror(r), Some(l));
        }
    }
    for lip in [
        LIPS_OUTER_UPPER,
        LIPS_OUTER_LOWER,
        LIPS_INNER_UPPER,
        LIPS_INNER_LOWER,
    ] {
        for k in 0..lip.len() {
            assert_eq!(mirror(lip[k]), Some(lip[lip.len() - 1 - k]));
        }
    }
    for k in 1..FACE_OVAL.len() {
        assert_eq!(mirror(FACE_OVAL[k]), Some(FACE_OVAL[FACE_OVAL.len() - k]));
    }
    assert!(NOSE_MIDLINE.iter().all(|v| MIDLINE.contains(v)));
}

#[test]
fn points_follow_their_contours_in_ibug_order() {
    // Jaw 0 → 16: the oval from the right temple down over the chin and up
    // the left, i.e. backwards along FACE_OVAL (which runs left side first).
    let jaw = positions(&FACE_OVAL, &ibug(&(0..17).collect::<Vec<_>>()));
    assert!(jaw.windows(2).all(|w| w[0] > w[1]), "{jaw:?}");
    assert_eq!(TO_IBUG[8], 152);
    // Brows: right outer → inner, left inner → outer.
    assert!(increasing(&positions(
        &RIGHT_BROW_UPPER,
        &ibug(&[17, 18, 19, 20, 21])
    )));
    assert!(increasing(&positions(
        &LEFT_BROW_UPPER,
        &ibug(&[26, 25, 24, 23, 22])
    )));
    // Nose bridge top → tip, then the subnasale at the end of the midline.
    assert!(increasing(&positions(
        &NOSE_MIDLINE,
        &ibug(&[27, 28, 29, 30, 33])
    )));
    assert_eq!(TO_IBUG[33], NOSE_MIDLINE[NOSE_MIDLINE.len() - 1]);
    // Eyes: corners at the ends of both lids, lid points between, in order.
    for (upper, lower, outer, up, inner, low) in [
        (RIGHT_EYE_UPPER, RIGHT_EYE_LOWER, 36, [37, 38], 39, [41, 40]),
        (LEFT_EYE_UPPER, LEFT_EYE_LOWER, 45, [44, 43], 42, [46, 47]),
    ] {
        let u = positions(&upper, &ibug(&[outer, up[0], up[1], inner]));
        let l = positions(&lower, &ibug(&[outer, low[0], low[1], inner]));
        assert!(increasing(&u) && increasing(&l), "{u:?} {l:?}");
        assert_eq!((u[0], u[3], l[0], l[3]), (0, 8, 0, 8));
    }
    // Lips: corners at the ends, in order around.
    for (contour, points) in [
        (LIPS_OUTER_UPPER, vec![48, 49, 50, 51, 52, 53, 54]),
        (LIPS_OUTER_LOWER, vec![48, 59, 58, 57, 56, 55, 54]),
        (LIPS_INNER_UPPER, vec![60, 61, 62, 63, 64]),
        (LIPS_INNER_LOWER, vec![60, 67, 66, 65, 64]),
    ] {
        let p = positions(&contour, &ibug(&points));
        assert!(increasing(&p), "{points:?}: {p:?}");
        assert_eq!((p[0], p[p.len() - 1]), (0, 10));
    }
}

#[test]
fn the_pairs_are_reflections_on_a_real_mesh() {
    let mesh = astronaut_mesh();
    assert_eq!(mesh.len(), 478);
    // The symmetry plane: through the midline vertices' centroid, normal to
    // their least-spread direction.
    let mid: Vec<Vector3<f64>> = MIDLINE.iter().map(|&v| mesh[v]).collect();
    let c = mid.iter().sum::<Vector3<f64>>() / mid.len() as f64;
    let scatter: Matrix3<f64> = mid.iter().map(|p| (p - c) * (p - c).transpose()).sum();
    let eig = scatter.symmetric_eigen();
    let n = eig.eigenvectors.column(eig.eigenvalues.imin()).into_owned();
    let iod = (mesh[33] - mesh[263]).norm();
    let reflect = |p: &Vector3<f64>| p - 2.0 * (p - c).dot(&n) * n;
    for &v in &MIDLINE {
        let off = (mesh[v] - c).dot(&n).abs() / iod;
        assert!(off < 0.02, "midline vertex {v} is {off} IOD off the plane");
    }
    for &(r, l) in &MIRROR_PAIRS {
        let e = (reflect(&mesh[r]) - mesh[l]).norm() / iod;
        assert!(e < 0.05, "({r}, {l}): reflection off by {e} IOD");
        // The first of a pair is the subject's right: the image's left.
        assert!(mesh[r].x < mesh[l].x, "({r}, {l})");
    }
    // In the photo: the jaw goes down to the chin and back up, from the
    // image's left to its right (near the temples the outline is vertical).
    let jaw: Vec<Vector3<f64>> = (0..17).map(|i| mesh[TO_IBUG[i]]).collect();
    assert!(jaw[1..16].windows(2).all(|w| w[0].x < w[1].x));
    assert!(jaw[0].x < jaw[8].x && jaw[8].x < jaw[16].x);
    assert!(jaw[..9].windows(2).all(|w| w[0].y < w[1].y));
    assert!(jaw[8..].windows(2).all(|w| w[0].y > w[1].y));
}

/// Points in memory read as the file holding them is read.
#[test]
fn face_from_points_reads_as_parse_faces() {
    use dlm::{Coordinates, ImageSize, PointArray, ReadOptions, face_from_points, parse_faces};
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/mediapipe_478.json");
    let bytes = std::fs::read(&path).unwrap();
    let size = Some(ImageSize {
        width: 415,
        height: 415,
    });
    let options = ReadOptions::default().with_image_size(size);
    let from_file = parse_faces(&bytes, &path, &options)
        .unwrap()
        .into_first()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
    let mesh: Vec<[f64; 3]> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|p| ["x", "y", "z"].map(|k| p[k].as_f64().unwrap()))
        .collect();
    let spatial = face_from_points(PointArray::Spatial(&mesh), &options).unwrap();
    assert_eq!(spatial.landmarks, from_file.landmarks);
    assert_eq!(spatial.info.points_in_file, REFINED_MESH_POINTS);
    let planar: Vec<[f64; 2]> = mesh[..MESH_POINTS]
        .iter()
        .map(|&[x, y, _]| [x, y])
        .collect();
    let planar = face_from_points(PointArray::Planar(&planar), &options).unwrap();
    assert_eq!(planar.landmarks, from_file.landmarks);
    // Normalised without a size is refused, never taken as pixels.
    let e = face_from_points(PointArray::Spatial(&mesh), &ReadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("<points>"), "{e}");
    // Pixels stay pixels; a wrong count is named.
    let pixels = ReadOptions::default().with_coordinates(Coordinates::Pixels);
    let px = face_from_points(PointArray::Spatial(&mesh), &pixels).unwrap();
    assert_eq!(px.landmarks.to_arrays()[8][0], mesh[152][0]);
    let e = face_from_points(PointArray::Planar(&planar_of(&mesh[..10])), &options).unwrap_err();
    assert_eq!(e.to_string(), "<points>: expected 68 points, found 10");
}

fn planar_of(points: &[[f64; 3]]) -> Vec<[f64; 2]> {
    points.iter().map(|&[x, y, _]| [x, y]).collect()
}
