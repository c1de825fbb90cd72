//! Tests of the sources: helpers on small data, and on the real wheel (skipped
//! like `anny::tests` when no wheel can be had outside CI).
#![allow(clippy::unwrap_used)]

use super::*;
use crate::NoProgress;
use std::path::PathBuf;

#[test]
fn mirror_map_pairs_mirrored_points_and_leaves_the_rest() {
    let base = [
        [0.01, 0.0, 0.0],
        [-0.01, 0.0, 0.0],
        [0.0, 0.02, 0.0],
        [0.03, 0.0, 0.0],
        [-0.030_05, 0.0, 0.0],
    ];
    // the last pair is 0.05 mm apart: within tolerance
    assert_eq!(mirror_map(&base), vec![1, 0, 2, 4, 3]);
    let lonely = [[0.01, 0.0, 0.0], [-0.02, 0.0, 0.0]];
    assert_eq!(mirror_map(&lonely), vec![NO_MIRROR, NO_MIRROR]);
}

#[test]
fn add_scales_the_target() {
    let mut m = vec![[0.0; 3]; 3];
    add(&mut m, &vec![(1, [1.0, 2.0, 3.0])], 0.5);
    assert_eq!(m, vec![[0.0; 3], [0.5, 1.0, 1.5], [0.0; 3]]);
    assert_eq!(bbox_centre(&m), [0.25, 0.5, 0.75]);
}

fn options() -> AnnyOptions {
    let cache_dir = std::env::var_os("KFM_CACHE_DIR")
        .map(PathBuf::from)
        .or_else(|| dirs::cache_dir().map(|d| d.join("kfm")))
        .unwrap_or_else(|| std::env::temp_dir().join("kfm-cache"));
    let wheel = std::env::var_os("KFM_ANNY_WHEEL")
        .filter(|w| !w.is_empty())
        .map(PathBuf::from);
    AnnyOptions { cache_dir, wheel }
}

fn sources() -> Option<Sources> {
    match Sources::load(&options(), &NoProgress) {
        Ok(s) => Some(s),
        Err(e @ (AnnyError::PipUnavailable { .. } | AnnyError::DownloadFailed { .. }))
            if std::env::var_os("CI").is_none() =>
        {
            eprintln!("SKIPPED default-model test: no anny wheel available ({e})");
            None
        }
        Err(e) => panic!("reading the default model's sources failed: {e}"),
    }
}

/// sha256 over positions, triangles, landmark vertices and uvs of the default
/// database as `build` made it before the sources were factored out (model
/// version 1, landmarks v1). Change it only together with `MODEL_VERSION`.
/// Model version 2 added the extra parts beside the head, version 3 made the
/// neck cap a planar cut: the head itself (what this hashes) is unchanged.
const DATABASE_SHA256: &str = "95300e039e00bf5eea9bd2820c5bed58c63d05f91b116c27ea5a557e3de2ed51";

fn database_hash(db: &TemplateDb) -> String {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    h.update(bytemuck::cast_slice::<[f32; 3], u8>(db.positions()));
    h.update(bytemuck::cast_slice::<[u32; 3], u8>(db.triangles()));
    h.update(bytemuck::cast_slice::<u32, u8>(db.landmark_vertices()));
    if let Some(uv) = db.uvs() {
        h.update(bytemuck::cast_slice::<[f32; 2], u8>(uv));
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

#[test]
fn the_default_database_is_bit_for_bit_what_it_was() {
    let Some(s) = sources() else { return };
    assert_eq!(
        super::super::MODEL_VERSION,
        3,
        "update DATABASE_SHA256 with the model version"
    );
    let db = s.database(&NoProgress).unwrap();
    assert_eq!(database_hash(&db), DATABASE_SHA256);
    // and the pieces agree with the database
    assert_eq!(db.vertex_count(), s.vertex_count());
    assert_eq!(db.triangles(), s.triangles());
    assert_eq!(db.landmark_vertices(), s.landmark_vertices());
    let id7 = s.template_identity(7);
    let c = bbox_centre(&id7);
    let smile = s.expression(&template_expression_units(&expression::EXPRESSIONS[2]));
    for (v, p) in db.vertices(7, 2).iter().enumerate() {
        #[allow(clippy::cast_possible_truncation)]
        let q = [0, 1, 2].map(|a| (id7[v][a] + smile[v][a] - c[a]) as f32);
        assert_eq!(*p, q, "vertex {v}");
    }
}

#[test]
fn the_mirror_map_agrees_with_the_wheels() {
    let Some(s) = sources() else { return };
    let o = options();
    let (_, bytes) = wheel::obtain(&o.cache_dir, o.wheel.as_deref()).unwrap();
    let mut zip = Wheel::open(&bytes, "wheel".into()).unwrap();
    let text = zip.text(assets::MIRROR).unwrap();
    let file = assets::parse_mirror(&zip, &text).unwrap();
    // head index → original index, and back
    let mut original = vec![0u32; s.vertex_count()];
    let mut compact = std::collections::HashMap::new();
    {
        let obj_text = zip.text(assets::BASE_OBJ).unwrap();
        let obj = assets::parse_obj(&zip, &obj_text).unwrap();
        let wt = zip.text(assets::WEIGHTS).unwrap();
        let w = assets::bone_weight(&zip, &wt, &head::HEAD_BONES, obj.positions.len()).unwrap();
        let h = head::select(&obj, &w);
        for (c, &v) in h.vertices.iter().enumerate() {
            original[c] = v;
            compact.insert(v, u32::try_from(c).unwrap());
        }
    }
    let (mut paired, mut unpaired) = (0, 0);
    for (v, &m) in s.mirror().iter().enumerate() {
        let (fm, _) = file[&original[v]];
        match compact.get(&fm) {
            Some(&c) => {
                assert_eq!(m, c, "head vertex {v}");
                paired += 1;
            }
            None => {
                assert_eq!(
                    m, NO_MIRROR,
                    "head vertex {v}: its mirror is not in the head"
                );
                unpaired += 1;
            }
        }
    }
    eprintln!("mirror map: {paired} paired, {unpaired} without a partner in the head");
    assert!(paired > 9 * s.vertex_count() / 10);
}

/// The extra parts: all there, the neck cap's rim on the head, the lower
/// teeth and the mouth cup following the jaw, the eyes in their sockets.
#[test]
fn the_default_parts_follow_the_head() {
    let Some(s) = sources() else { return };
    let db = s.database(&NoProgress).unwrap();
    let names: Vec<&str> = db.parts().iter().map(model::FacePart::name).collect();
    assert_eq!(
        names,
        [
            "left eye pupil",
            "left eye iris",
            "left eye sclera",
            "right eye pupil",
            "right eye iris",
            "right eye sclera",
            "upper teeth",
            "lower teeth",
            "tongue",
            "mouth interior",
            "neck cap"
        ]
    );
    let part = |n: &str| db.parts().iter().find(|p| p.name() == n).unwrap();
    let one = |k: usize, n: usize| {
        let mut v = vec![0.0; n];
        v[k] = 1.0;
        v
    };
    let (ni, ne) = (db.identity_count(), db.expression_count());
    let stretch = db
        .expression_names()
        .iter()
        .position(|n| n == "mouth stretch")
        .unwrap();
    // The neck cap closes the head with a planar cut in every identity's
    // every expression (parts::check_neck_cap).
    let cap = part("neck cap");
    let mut longest = 0.0f64;
    for i in 0..ni {
        for e in 0..ne {
            let p: Vec<nalgebra::Vector3<f64>> = cap
                .try_blend(&one(i, ni), &one(e, ne))
                .unwrap()
                .iter()
                .map(|q| nalgebra::Vector3::from(*q).cast())
                .collect();
            let head: Vec<nalgebra::Vector3<f64>> = db
                .vertices(i, e)
                .iter()
                .map(|q| nalgebra::Vector3::from(*q).cast())
                .collect();
            match parts::check_neck_cap(cap, &p, &head, db.triangles()) {
                Ok(l) => longest = longest.max(l),
                Err(m) => panic!("identity {i} expression {e}: {m}"),
            }
        }
    }
    eprintln!("neck cap: longest collar edge {:.1} mm", 1000.0 * longest);
    assert!(longest < 0.04, "collar {longest} m long");
    for i in [0, 7, 149] {
        // The cap's rim is the head's boundary, exactly, in every mesh.
        for e in [0, stretch] {
            let p = cap.try_blend(&one(i, ni), &one(e, ne)).unwrap();
            for &(k, v) in cap.welded() {
                let q = db.vertices(i, e)[v as usize];
                for a in 0..3 {
                    assert!(
                        (p[k as usize][a] - q[a]).abs() < 1e-5,
                        "rim {k}: {p:?} {q:?}"
                    );
                }
            }
        }
        // Opening the mouth lowers the lower teeth and the cup's floor, not the upper teeth.
        let mean_y = |n: &str, e: usize| {
            let p = part(n).try_blend(&one(i, ni), &one(e, ne)).unwrap();
            p.iter().map(|q| f64::from(q[1])).sum::<f64>() / p.len() as f64
        };
        let drop = |n: &str| mean_y(n, 0) - mean_y(n, stretch);
        assert!(
            drop("lower teeth") > 0.005,
            "lower teeth drop {}",
            drop("lower teeth")
        );
        assert!(
            drop("upper teeth").abs() < 0.002,
            "upper teeth drop {}",
            drop("upper teeth")
        );
        assert!(drop("mouth interior") > 0.002);
        // Each eye sits between its corners, behind them, and is hm08's 3 cm sphere.
        let l = db.landmarks(i, 0);
        for (side, (a, b)) in [("left", (42, 45)), ("right", (36, 39))] {
            let sclera = part(&format!("{side} eye sclera"))
                .try_blend(&one(i, ni), &one(0, ne))
                .unwrap();
            let c = sclera.iter().fold([0.0f64; 3], |acc, p| {
                [0, 1, 2].map(|k| acc[k] + f64::from(p[k]) / sclera.len() as f64)
            });
            let mid = [0, 1, 2].map(|k| 0.5 * (l[a][k] + l[b][k]));
            assert!(
                (c[0] - mid[0]).abs() < 0.006 && (c[1] - mid[1]).abs() < 0.008,
                "{side} eye at {c:?}, corners' mid {mid:?}"
            );
            assert!(c[2] < mid[2], "{side} eye centre is behind the lids");
            let width = sclera
                .iter()
                .map(|p| f64::from(p[0]))
                .fold(f64::MIN, f64::max)
                - sclera
                    .iter()
                    .map(|p| f64::from(p[0]))
                    .fold(f64::MAX, f64::min);
            assert!((0.025..0.036).contains(&width), "{side} eye {width} m wide");
        }
    }
}
