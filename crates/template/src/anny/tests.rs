//! Tests of the default model on the real wheel.
//!
//! They need `anny-0.6.2-py3-none-any.whl`: from env `KFM_ANNY_WHEEL`, else
//! the cache (`KFM_CACHE_DIR`, else the platform cache dir + `kfm`), else a
//! pip download into it. When no wheel can be had they print a skip message
//! and pass, unless env `CI` is set: then they fail.
#![allow(clippy::unwrap_used)]

use super::*;
use crate::NoProgress;
use std::sync::OnceLock;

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

/// The database, built once per test binary; `None` (skip) when no wheel can be had outside CI.
fn db() -> Option<&'static TemplateDb> {
    static DB: OnceLock<Option<TemplateDb>> = OnceLock::new();
    DB.get_or_init(|| match build(&options(), &NoProgress) {
        Ok(db) => Some(db),
        Err(e @ (AnnyError::PipUnavailable { .. } | AnnyError::DownloadFailed { .. }))
            if std::env::var_os("CI").is_none() =>
        {
            eprintln!("SKIPPED default-model test: no anny wheel available ({e})");
            None
        }
        Err(e) => panic!("building the default model failed: {e}"),
    })
    .as_ref()
}

fn wheel_bytes() -> Option<Vec<u8>> {
    db()?;
    let o = options();
    Some(wheel::obtain(&o.cache_dir, o.wheel.as_deref()).unwrap().1)
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn norm(a: [f64; 3]) -> f64 {
    a.iter().map(|x| x * x).sum::<f64>().sqrt()
}
fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    norm(sub(a, b))
}
fn mirror_x(a: [f64; 3]) -> [f64; 3] {
    [-a[0], a[1], a[2]]
}

/// (max pair error, max midline error), both relative to the jaw width |0 − 16|.
fn symmetry(l: &[[f64; 3]; LANDMARK_COUNT]) -> (f64, f64) {
    let jaw = dist(l[0], l[16]);
    let pair = landmarks::PAIRS
        .iter()
        .map(|&(a, b)| dist(mirror_x(l[a]), l[b]) / jaw)
        .fold(0.0, f64::max);
    let mid = landmarks::MIDLINE
        .iter()
        .map(|&m| l[m][0].abs() / jaw)
        .fold(0.0, f64::max);
    (pair, mid)
}

#[test]
fn builds_150_by_20_with_a_valid_head_mesh() {
    let Some(db) = db() else { return };
    assert_eq!((db.identity_count(), db.expression_count()), (150, 20));
    assert_eq!(db.name(), "default");
    assert_eq!(db.identity_names()[0], "id000-average");
    assert_eq!(db.identity_names()[149], "id149");
    assert_eq!(db.expression_names()[1], "mouth stretch");
    let v = db.vertex_count();
    assert!((3000..6000).contains(&v), "{v} vertices");
    for t in db.triangles() {
        assert!(t.iter().all(|&i| (i as usize) < v));
        assert!(
            t[0] != t[1] && t[1] != t[2] && t[0] != t[2],
            "degenerate triangle {t:?}"
        );
    }
    // every vertex is used by a triangle (compact numbering)
    let mut used = vec![false; v];
    db.triangles()
        .iter()
        .flatten()
        .for_each(|&i| used[i as usize] = true);
    assert!(used.iter().all(|&u| u));
    // So is every vertex of every part: an importer drops a vertex no
    // triangle uses and renumbers the rest (Blender's glTF importer).
    assert!(!db.parts().is_empty());
    for part in db.parts() {
        let mut used = vec![false; part.vertex_count()];
        part.triangles()
            .iter()
            .flatten()
            .for_each(|&i| used[i as usize] = true);
        assert!(used.iter().all(|&u| u), "part {}", part.name());
    }
    let uvs = db.uvs().expect("base.obj has texture coordinates");
    assert!(
        uvs.iter()
            .all(|t| t.iter().all(|c| (0.0..=1.0).contains(c)))
    );
    // a head, in metres, centred: about 20-30 cm tall, face towards +z
    let m = db.vertices(0, 0);
    let (lo, hi) = m
        .iter()
        .fold(([f32::MAX; 3], [f32::MIN; 3]), |(lo, hi), p| {
            (
                [0, 1, 2].map(|a| lo[a].min(p[a])),
                [0, 1, 2].map(|a| hi[a].max(p[a])),
            )
        });
    let height = hi[1] - lo[1];
    assert!((0.18..0.32).contains(&height), "head height {height} m");
    for a in 0..3 {
        assert!((lo[a] + hi[a]).abs() < 1e-4, "not centred on axis {a}");
    }
    let nose = db.landmarks(0, 0)[30];
    let back = f64::from(lo[2]);
    assert!(
        nose[2] > 0.5 * -back,
        "nose tip {nose:?} should be on the +z side"
    );
}

#[test]
fn triangles_face_outwards() {
    let Some(db) = db() else { return };
    // Area-weighted share of triangles whose normal points away from the head's
    // centre: near 1 for counter-clockwise-from-outside winding (the mouth
    // cavity and nostrils face inwards), near 0 for the opposite winding.
    let m = db.vertices(0, 0);
    let (mut out, mut total) = (0.0, 0.0);
    for t in db.triangles() {
        let [a, b, c] = t.map(|i| m[i as usize].map(f64::from));
        let (u, w) = (sub(b, a), sub(c, a));
        let n = [
            u[1] * w[2] - u[2] * w[1],
            u[2] * w[0] - u[0] * w[2],
            u[0] * w[1] - u[1] * w[0],
        ];
        let centroid = [0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0);
        let area = norm(n);
        total += area;
        if n.iter().zip(&centroid).map(|(x, y)| x * y).sum::<f64>() > 0.0 {
            out += area;
        }
    }
    assert!(
        out / total > 0.8,
        "only {:.3} of the surface faces outwards",
        out / total
    );
}

#[test]
fn landmarks_are_mirror_symmetric_on_the_average_face() {
    let Some(db) = db() else { return };
    let l = db.landmarks(0, 0);
    let (pair, mid) = symmetry(l);
    eprintln!(
        "identity 0 / expression 0: jaw width {:.4} m, max pair error {pair:.5}, max midline {mid:.5} (× jaw width)",
        dist(l[0], l[16])
    );
    assert!(pair <= 0.03, "pair error {pair}");
    assert!(mid <= 0.02, "midline error {mid}");
    // subject's right (landmark 0, 36, 48) at −x
    assert!(l[0][0] < 0.0 && l[36][0] < 0.0 && l[48][0] < 0.0);
    // a human face: outer inter-ocular 8-12 cm, eyes above nose above mouth above chin
    let iod = dist(l[36], l[45]);
    assert!((0.08..0.12).contains(&iod), "inter-ocular {iod}");
    assert!(
        l[27][1] > l[30][1] && l[30][1] > l[51][1] && l[51][1] > l[57][1] && l[57][1] > l[8][1]
    );
    assert!(
        l[19][1] > l[37][1] && l[24][1] > l[44][1],
        "brows above eyes"
    );
}

#[test]
fn sampled_identities_stay_symmetric() {
    let Some(db) = db() else { return };
    let worst = (0..db.identity_count())
        .map(|i| symmetry(db.landmarks(i, 0)))
        .fold((0.0, 0.0), |a: (f64, f64), b| (a.0.max(b.0), a.1.max(b.1)));
    eprintln!(
        "all identities, neutral: max pair error {:.5}, max midline {:.5}",
        worst.0, worst.1
    );
    assert!(worst.0 <= 0.03 && worst.1 <= 0.02, "{worst:?}");
}

#[test]
fn committed_landmarks_agree_with_the_mirror_map() {
    let Some(bytes) = wheel_bytes() else { return };
    let mut zip = Wheel::open(&bytes, "wheel".into()).unwrap();
    let text = zip.text(assets::MIRROR).unwrap();
    let mirror = assets::parse_mirror(&zip, &text).unwrap();
    let (_, v) = landmarks::original().unwrap();
    for &(r, l) in &landmarks::PAIRS {
        assert_eq!(
            mirror[&v[r]],
            (v[l], assets::Side::Right),
            "landmarks {r}/{l}"
        );
        assert_eq!(
            mirror[&v[l]],
            (v[r], assets::Side::Left),
            "landmarks {l}/{r}"
        );
    }
    for &m in &landmarks::MIDLINE {
        assert_eq!(mirror[&v[m]], (v[m], assets::Side::Middle), "landmark {m}");
    }
}

fn expr(db: &TemplateDb, name: &str) -> usize {
    db.expression_names()
        .iter()
        .position(|n| n == name)
        .unwrap()
}

#[test]
fn expressions_move_what_they_should() {
    let Some(db) = db() else { return };
    for i in [0, 1, 77, 149] {
        let n = db.landmarks(i, 0);
        let at = |e: &str| db.landmarks(i, expr(db, e));
        let open = |l: &[[f64; 3]; 68]| dist(l[62], l[66]);
        assert!(
            open(at("mouth stretch")) > open(n) + 0.01,
            "identity {i}: mouth stretch opens the mouth"
        );
        let width = |l: &[[f64; 3]; 68]| dist(l[48], l[54]);
        assert!(
            width(at("smile")) > width(n) + 0.003,
            "identity {i}: smile widens the mouth"
        );
        assert!(
            width(at("lip puckerer")) < width(n) - 0.003,
            "identity {i}: pucker narrows the mouth"
        );
        let lids = |l: &[[f64; 3]; 68]| dist(l[37], l[41]) + dist(l[44], l[46]);
        assert!(
            lids(at("eyes closed")) < 0.8 * lids(n),
            "identity {i}: eyes close"
        );
        let upper = |l: &[[f64; 3]; 68]| l[37][1] + l[38][1] + l[43][1] + l[44][1];
        assert!(
            upper(at("eyes closed")) < upper(n) - 4.0 * 0.002,
            "identity {i}: upper lids come down"
        );
        let brow = |l: &[[f64; 3]; 68]| l[19][1] + l[24][1];
        assert!(
            brow(at("brow raiser")) > brow(n) + 0.002,
            "identity {i}: brows go up"
        );
        assert!(
            brow(at("brow lower")) < brow(n) - 0.002,
            "identity {i}: brows go down"
        );
        assert!(
            at("jaw left")[8][0] > n[8][0] + 0.003,
            "identity {i}: jaw left moves the chin to +x"
        );
        assert!(
            at("jaw right")[8][0] < n[8][0] - 0.003,
            "identity {i}: jaw right moves the chin to −x"
        );
        assert!(
            at("jaw forward")[8][2] > n[8][2] + 0.002,
            "identity {i}: jaw forward"
        );
        // every expression changes the mesh, and only a little away from the face
        for e in 1..db.expression_count() {
            let moved = db
                .vertices(i, e)
                .iter()
                .zip(db.vertices(i, 0))
                .map(|(a, b)| norm([0, 1, 2].map(|k| f64::from(a[k] - b[k]))))
                .fold(0.0, f64::max);
            assert!(
                moved > 0.002 && moved < 0.06,
                "identity {i}, expression {e}: max motion {moved} m"
            );
        }
    }
}

#[test]
fn identities_differ_and_stay_plausible() {
    let Some(db) = db() else { return };
    let rms = |a: &[[f32; 3]], b: &[[f32; 3]]| {
        let s: f64 = a
            .iter()
            .zip(b)
            .map(|(p, q)| norm([0, 1, 2].map(|k| f64::from(p[k] - q[k]))).powi(2))
            .sum();
        (s / a.len() as f64).sqrt()
    };
    for i in 1..db.identity_count() {
        let d = rms(db.vertices(i, 0), db.vertices(0, 0));
        assert!(
            d > 0.001 && d < 0.02,
            "identity {i}: rms {d} m from the average"
        );
        assert!(
            rms(db.vertices(i, 0), db.vertices(i - 1, 0)) > 0.001,
            "identities {i} and {}",
            i - 1
        );
        let l = db.landmarks(i, 0);
        let iod = dist(l[36], l[45]);
        assert!(
            (0.065..0.12).contains(&iod),
            "identity {i}: inter-ocular {iod}"
        );
    }
}

#[test]
fn build_is_deterministic() {
    let Some(db) = db() else { return };
    let t = std::time::Instant::now();
    let again = build(&options(), &NoProgress).unwrap();
    eprintln!("default model build: {:.2} s", t.elapsed().as_secs_f64());
    assert_eq!(again.triangles(), db.triangles());
    assert_eq!(again.landmark_vertices(), db.landmark_vertices());
    for (i, e) in [(0, 0), (5, 3), (149, 19)] {
        assert_eq!(again.vertices(i, e), db.vertices(i, e));
    }
}

/// Not a check: writes OBJ files of some meshes for `tools/anny/sheet.py`
/// (which made `docs/default-expressions.png`). Run with
/// `KFM_ANNY_DUMP=DIR cargo test -p kfm-template dump_meshes -- --ignored`.
#[test]
#[ignore = "a tool: writes files into $KFM_ANNY_DUMP"]
fn dump_meshes_for_the_preview_sheet() {
    use std::fmt::Write;
    let dir =
        PathBuf::from(std::env::var_os("KFM_ANNY_DUMP").expect("set KFM_ANNY_DUMP to a directory"));
    let db = db().expect("no anny wheel");
    std::fs::create_dir_all(&dir).unwrap();
    let mut meshes: Vec<(usize, usize)> = (0..20).map(|e| (0, e)).collect();
    meshes.extend((1..10).map(|i| (i, 0)));
    meshes.push((7, 17));
    for (i, e) in meshes {
        let mut s = String::new();
        for p in db.vertices(i, e) {
            writeln!(s, "v {} {} {}", p[0], p[1], p[2]).unwrap();
        }
        for t in db.triangles() {
            writeln!(s, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1).unwrap();
        }
        std::fs::write(dir.join(format!("m{i}_{e}.obj")), s).unwrap();
    }
    let lm: Vec<String> = db.landmark_vertices().iter().map(u32::to_string).collect();
    std::fs::write(dir.join("lm.txt"), lm.join(" ")).unwrap();
    std::fs::write(dir.join("names.txt"), db.expression_names().join("\n")).unwrap();
}
