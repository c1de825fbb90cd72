//! The repository's real landmark files (examples/, dlib detector output).
#![allow(clippy::unwrap_used)]

use dlm::scheme::{MIRROR, NOSE_BRIDGE_TOP, NOSE_TIP, OUTER_EYE_LEFT, OUTER_EYE_RIGHT};
use dlm::{Dlm, DlmVariant, ImageSize, read_configuration, read_landmarks};
use kendall_core::Point;
use std::path::PathBuf;

fn example(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples")
        .join(name)
}

#[test]
fn json_and_pts_examples_agree() {
    for face in ["astronaut", "camera"] {
        let (json, pts) = (
            example(&format!("{face}.json")),
            example(&format!("{face}.pts")),
        );
        if !json.exists() || !pts.exists() {
            continue;
        }
        let (a, b) = (
            read_landmarks(&json).unwrap(),
            read_landmarks(&pts).unwrap(),
        );
        for (p, q) in a.points().iter().zip(b.points()) {
            assert!((p - q).amax() < 1e-9, "{face}: {p:?} vs {q:?}");
        }
        let size = a.image_size().unwrap();
        assert!(size.width > 0 && size.height > 0);
        assert_eq!(b.image_size(), None);
        // In the picture: inside the image, subject's right eye on the image's left.
        for p in a.points() {
            assert!(
                p.x >= -1.0
                    && p.y >= -1.0
                    && p.x <= f64::from(size.width)
                    && p.y <= f64::from(size.height)
            );
        }
        assert!(
            a.points()[OUTER_EYE_RIGHT].x < a.points()[OUTER_EYE_LEFT].x,
            "{face}"
        );
        assert!(a.inter_ocular() > 10.0);
        assert_eq!(read_configuration(&json).unwrap().len(), 68);
    }
}

#[test]
fn the_frontal_example_is_upright_and_close_to_its_mirror_image() {
    let path = example("astronaut.json");
    if !path.exists() {
        return;
    }
    let l = read_landmarks(&path).unwrap();
    assert!(matches!(
        l.image_size(),
        Some(ImageSize {
            width: 415,
            height: 415
        })
    ));
    let p = l.points();
    // The nose points down the image: the paper frame is near the identity.
    let bridge = (p[NOSE_TIP] - p[NOSE_BRIDGE_TOP]).normalize();
    assert!(bridge.y > 0.9, "{bridge:?}");
    // A near-frontal face and its horizontal flip (relabelled with MIRROR) have
    // nearly the same shape; a wrong mirror pairing would not.
    let mirrored: Vec<Point<2>> = (0..68)
        .map(|i| Point::<2>::new(-p[MIRROR[i]].x, p[MIRROR[i]].y))
        .collect();
    let shifted: Vec<Point<2>> = (0..68)
        .map(|i| Point::<2>::new(-p[(i + 1) % 68].x, p[(i + 1) % 68].y))
        .collect();
    for v in DlmVariant::ALL {
        let a = Dlm::new(p, v);
        let d = a.distance(&Dlm::new(&mirrored, v));
        let wrong = a.distance(&Dlm::new(&shifted, v));
        assert!(d < 0.1, "{v}: {d}");
        assert!(wrong > 3.0 * d, "{v}: {wrong} vs {d}");
    }
}

#[test]
fn mirrored_points_are_told_from_rotated_ones() {
    for face in ["astronaut", "camera"] {
        let l = read_landmarks(&example(&format!("{face}.json"))).unwrap();
        assert!(!l.looks_mirrored(), "{face} as detected");
        let p = l.to_arrays();
        let (cx, cy) = (p[30][0], p[30][1]);
        for degrees in [0.0f64, 45.0, 90.0, 180.0, 270.0] {
            let (s, c) = degrees.to_radians().sin_cos();
            let turn = |q: &[f64; 2]| {
                let (x, y) = (q[0] - cx, q[1] - cy);
                [cx + c * x - s * y, cy + s * x + c * y]
            };
            let rotated: Vec<[f64; 2]> = p.iter().map(turn).collect();
            let mirrored: Vec<[f64; 2]> = rotated.iter().map(|q| [-q[0], q[1]]).collect();
            let rotated = dlm::Landmarks::try_from_points(&rotated).unwrap();
            let mirrored = dlm::Landmarks::try_from_points(&mirrored).unwrap();
            assert!(!rotated.looks_mirrored(), "{face} turned {degrees}°");
            assert!(
                mirrored.looks_mirrored(),
                "{face} turned {degrees}°, mirrored"
            );
        }
        // Flipped upside down (y → −y) is a mirror image too.
        let flipped: Vec<[f64; 2]> = p.iter().map(|q| [q[0], -q[1]]).collect();
        assert!(
            dlm::Landmarks::try_from_points(&flipped)
                .unwrap()
                .looks_mirrored()
        );
    }
}
