#![allow(clippy::unwrap_used)] // tests may unwrap

use super::*;
use crate::TemplateDb;
use proptest::prelude::*;
use std::collections::HashMap;

fn small(ids: usize, exprs: usize, seed: u64) -> TemplateDb {
    generate(&SyntheticSpec::new(ids, exprs, seed).with_vertices(1500))
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[test]
fn spec_parses_and_displays_back() {
    let s: SyntheticSpec = "150x20:7".parse().unwrap();
    assert_eq!(s, SyntheticSpec::new(150, 20, 7));
    assert_eq!(s.to_string(), "150x20:7");
    let s: SyntheticSpec = "3x4x900".parse().unwrap();
    assert_eq!(s, SyntheticSpec::new(3, 4, 0).with_vertices(900));
    assert_eq!(s.to_string().parse::<SyntheticSpec>().unwrap(), s);
    for bad in [
        "",
        "150",
        "150x",
        "x20",
        "150x20:",
        "150x20:-1",
        "1x2x3x4",
        "axb",
        "150x20:7:8",
    ] {
        assert!(
            matches!(
                bad.parse::<SyntheticSpec>(),
                Err(SyntheticSpecError::Syntax(_))
            ),
            "{bad}"
        );
    }
}

#[test]
fn zero_sizes_are_errors() {
    for s in [
        SyntheticSpec::new(0, 20, 1),
        SyntheticSpec::new(3, 0, 1),
        SyntheticSpec::new(3, 2, 1).with_vertices(0),
    ] {
        assert!(matches!(
            try_generate(&s),
            Err(TemplateError::Synthetic(
                SyntheticSpecError::ZeroSize { .. }
            ))
        ));
    }
    // Overflowing usize, over isize::MAX bytes (a Vec would panic), and a
    // vertex count whose grid overflows: all errors, not panics.
    for huge in [
        SyntheticSpec::new(usize::MAX / 4, 20, 1),
        SyntheticSpec::new(1 << 20, 1 << 20, 1).with_vertices(1 << 20),
        SyntheticSpec::new(1, 1, 1).with_vertices(usize::MAX),
    ] {
        assert!(
            matches!(
                try_generate(&huge),
                Err(TemplateError::Synthetic(
                    SyntheticSpecError::TooLarge { .. }
                ))
            ),
            "{huge}"
        );
    }
}

#[test]
fn generation_is_deterministic_and_seeded() {
    let (a, b, c) = (small(3, 22, 5), small(3, 22, 5), small(3, 22, 6));
    for i in 0..3 {
        for e in 0..22 {
            assert_eq!(a.vertices(i, e), b.vertices(i, e));
        }
    }
    assert_eq!(a.expression_names(), b.expression_names());
    // Identity 0 is the mean for every seed; other identities depend on it.
    assert_eq!(a.vertices(0, 3), c.vertices(0, 3));
    assert_ne!(a.vertices(1, 0), c.vertices(1, 0));
}

#[test]
fn identities_are_prefix_stable() {
    let (a, b) = (small(2, 3, 9), small(4, 21, 9));
    for i in 0..2 {
        for e in 0..3 {
            assert_eq!(a.vertices(i, e), b.vertices(i, e));
        }
    }
}

#[test]
fn expressions_follow_facewarehouse() {
    let db = small(1, 20, 0);
    assert_eq!(
        db.expression_names(),
        FACEWAREHOUSE_EXPRESSIONS.map(str::to_owned)
    );
    let more = small(1, 23, 0);
    assert_eq!(more.expression_names().len(), 23);
    assert!(
        more.expression_names()[20..]
            .iter()
            .all(|n| n.contains('+'))
    );
}

#[test]
fn mean_face_is_symmetric_and_face_like() {
    for (k, p) in mean_face::MEAN_FACE.iter().enumerate() {
        let q = mean_face::MEAN_FACE[MIRROR[k]];
        assert_eq!([p[0], p[1], p[2]], [-q[0], q[1], q[2]], "landmark {k}");
        assert_eq!(MIRROR[MIRROR[k]], k);
    }
    let f = &mean_face::MEAN_FACE;
    let nose_tip = f[30][2];
    assert!(
        f.iter().all(|p| p[2] <= nose_tip),
        "the nose tip is the most forward point"
    );
    assert!(
        f[0][2] < f[4][2] && f[4][2] < f[8][2],
        "the jaw recedes towards the ears"
    );
    assert!(
        f[19][1] > f[37][1] && f[37][1] > f[30][1] && f[30][1] > f[51][1] && f[51][1] > f[8][1]
    );
}

#[test]
fn mean_landmarks_sit_near_the_mean_face() {
    let db = generate(&SyntheticSpec::new(1, 1, 0));
    let worst = db
        .landmarks(0, 0)
        .iter()
        .zip(&mean_face::MEAN_FACE)
        .map(|(a, b)| dist(a, b))
        .fold(0.0, f64::max);
    assert!(worst < 0.004, "worst landmark {worst} m from the mean face");
    let v = db.vertex_count();
    assert!((10_000..13_000).contains(&v), "{v} vertices");
}

#[test]
fn the_head_is_a_closed_outward_surface() {
    let db = small(1, 1, 0);
    let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
    let p = db.vertices(0, 0);
    let mut volume = 0.0;
    for t in db.triangles() {
        for k in 0..3 {
            *edges.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
        }
        let [a, b, c] = t.map(|v| p[v as usize].map(f64::from));
        volume += (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
            + a[2] * (b[0] * c[1] - b[1] * c[0]))
            / 6.0;
    }
    // Every directed edge once, and its reverse once: closed and oriented.
    assert!(
        edges
            .iter()
            .all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1))
    );
    // Outward normals: positive volume, about that of a head (3–6 litres).
    assert!((0.003..0.006).contains(&volume), "volume {volume} m³");
}

#[test]
fn expressions_move_the_right_landmarks() {
    let db = small(1, 20, 0);
    let n = db.landmarks(0, 0);
    let moved = |e: usize, k: usize| -> [f64; 3] {
        let l = db.landmarks(0, e)[k];
        [l[0] - n[k][0], l[1] - n[k][1], l[2] - n[k][2]]
    };
    assert!(
        moved(1, 57)[1] < -0.02,
        "mouth stretch opens ≥ 2 cm: {:?}",
        moved(1, 57)
    );
    assert!(moved(1, 51)[1].abs() < 0.003, "the upper lip stays");
    assert!(
        moved(2, 48)[1] > 0.004 && moved(2, 54)[1] > 0.004,
        "smile lifts the corners"
    );
    assert!(
        moved(2, 48)[0] < 0.0 && moved(2, 54)[0] > 0.0,
        "smile widens the mouth"
    );
    assert!(
        moved(4, 19)[1] > 0.005 && moved(4, 24)[1] > 0.005,
        "brow raiser"
    );
    assert!(moved(3, 19)[1] < -0.002, "brow lower");
    assert!(
        moved(6, 8)[0] > 0.01 && moved(7, 8)[0] < -0.01,
        "jaw left / right move the chin"
    );
    assert!(moved(8, 8)[2] > 0.006, "jaw forward");
    assert!(
        moved(13, 51)[2] > 0.006,
        "lip pucker pushes the lips forward"
    );
    assert!(
        moved(19, 37)[1] < -0.006 && moved(19, 44)[1] < -0.006,
        "eyes closed lowers the lids"
    );
    assert!(moved(19, 41)[1].abs() < 0.002, "the lower lids stay");
    // Every expression is distinguishable from neutral on the landmarks.
    for e in 1..20 {
        let largest = (0..68)
            .map(|k| dist(&db.landmarks(0, e)[k], &n[k]))
            .fold(0.0, f64::max);
        assert!(
            largest > 0.003,
            "expression {e} moves its landmarks at most {largest} m"
        );
    }
}

#[test]
fn identities_differ_by_a_few_percent() {
    let db = small(6, 1, 3);
    let mean = db.landmarks(0, 0);
    for i in 1..6 {
        let l = db.landmarks(i, 0);
        let rms = (mean
            .iter()
            .zip(l)
            .map(|(a, b)| dist(a, b).powi(2))
            .sum::<f64>()
            / 68.0)
            .sqrt();
        // Face size ≈ 0.14 m: identities differ by ≈ 1–10 % of it.
        assert!((0.0007..0.015).contains(&rms), "identity {i}: rms {rms} m");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn landmarks_are_the_landmark_vertices(ids in 1usize..4, exprs in 1usize..24, seed in any::<u64>(), vertices in 218usize..1200) {
        let db = generate(&SyntheticSpec::new(ids, exprs, seed).with_vertices(vertices));
        prop_assert_eq!(db.identity_count(), ids);
        prop_assert_eq!(db.expression_count(), exprs);
        let mut distinct = db.landmark_vertices().to_vec();
        distinct.sort_unstable();
        distinct.dedup();
        prop_assert_eq!(distinct.len(), 68);
        for i in 0..ids {
            for e in 0..exprs {
                let mesh = db.vertices(i, e);
                for (k, &v) in db.landmark_vertices().iter().enumerate() {
                    let p = mesh[v as usize].map(f64::from);
                    prop_assert_eq!(db.landmarks(i, e)[k], p);
                }
            }
        }
    }
}

/// Whether every one of `n` vertices is a corner of some triangle.
fn all_referenced(n: usize, triangles: &[[u32; 3]]) -> bool {
    let mut used = vec![false; n];
    for &v in triangles.iter().flatten() {
        used[v as usize] = true;
    }
    used.iter().all(|&u| u)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]
    // An importer drops a vertex no triangle uses and renumbers the rest
    // (Blender's glTF importer): none may exist, at any grid size.
    #[test]
    fn every_vertex_is_used_by_a_triangle(vertices in 1usize..20_000) {
        let db = generate(&SyntheticSpec::new(1, 1, 0).with_vertices(vertices));
        prop_assert!(all_referenced(db.vertex_count(), db.triangles()));
        for part in db.parts() {
            prop_assert!(all_referenced(part.vertex_count(), part.triangles()), "{}", part.name());
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]
    #[test]
    fn spec_text_round_trips(ids in 1usize..100_000, exprs in 1usize..1000, vertices in 1usize..1_000_000, seed in any::<u64>()) {
        let spec = SyntheticSpec::new(ids, exprs, seed).with_vertices(vertices);
        prop_assert_eq!(spec.to_string().parse::<SyntheticSpec>(), Ok(spec));
    }
}

#[test]
fn the_mean_face_mesh_is_mirror_symmetric() {
    let db = generate(&SyntheticSpec::new(1, 20, 0));
    for e in [0, 1, 2, 19] {
        let l = db.landmarks(0, e);
        let worst = (0..68)
            .map(|k| {
                let m = l[MIRROR[k]];
                dist(&l[k], &[-m[0], m[1], m[2]])
            })
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-6,
            "expression {e}: landmarks mirrored within {worst} m"
        );
    }
}

#[test]
fn specs_over_the_sanity_caps_are_refused_when_parsed_naming_the_limit() {
    // Each of these aborted with SIGABRT (allocation failure) or was accepted.
    for (text, limit) in [
        ("4000x20", "MiB of positions"),
        ("150x1000", "at most 100000 meshes"),
        ("150x20x100000000", "vertices per mesh"),
        ("1000x1000x300", "meshes"),
        ("300x300", "MiB of positions"),
    ] {
        let e = text.parse::<SyntheticSpec>().unwrap().check().unwrap_err();
        assert!(
            matches!(e, SyntheticSpecError::TooLarge { .. }) && e.to_string().contains(limit),
            "{text}: {e}"
        );
        // The template spec refuses it when parsed, before any work.
        let e = crate::TemplateSpec::parse(&format!("synthetic:{text}")).unwrap_err();
        assert!(e.to_string().contains(limit), "{text}: {e}");
    }
    // The paper's scale and the largest default-vertex spec under the cap pass.
    for ok in ["150x20", "150x20:7", "300x20", "20x20x20000"] {
        assert!(ok.parse::<SyntheticSpec>().unwrap().check().is_ok(), "{ok}");
    }
}
