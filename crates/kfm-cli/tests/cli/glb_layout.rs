//! `--glb-layout`: the quantised glb (the default, KHR_mesh_quantization)
//! decoded vertex by vertex and target by target against the plain f32 one
//! of the same fit. Everything a viewer shows is within 0.05 mm (the
//! quantisation step is a few micrometres), normals within a degree, uvs
//! within a texel of a 4096² texture; indices, extras, weights and the
//! pose are the same.

use crate::util::{Dir, Glb, read_glb, repo_root, validate_glb};

/// Every primitive of every mesh, as a viewer gets it: in the node's units
/// times the node's scale (metres), targets too.
struct Shown {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    uvs: Option<Vec<[f32; 2]>>,
    targets: Vec<Vec<[f32; 3]>>,
    /// POSITION plus the targets at the mesh's default weights.
    rest_plus_weighted: Vec<[f32; 3]>,
    indices: Vec<u32>,
}

fn shown(glb: &Glb) -> Vec<Shown> {
    let s = glb.node_scale();
    let metres =
        |v: Vec<[f32; 3]>| -> Vec<[f32; 3]> { v.into_iter().map(|p| p.map(|c| c * s)).collect() };
    let mut out = Vec::new();
    for mesh in glb.doc.meshes() {
        let weights = mesh.weights().unwrap_or(&[]).to_vec();
        for p in mesh.primitives() {
            let positions = metres(glb.vec3(&p.get(&gltf::Semantic::Positions).expect("POSITION")));
            let normals = glb.vec3(&p.get(&gltf::Semantic::Normals).expect("NORMAL"));
            let uvs = p
                .get(&gltf::Semantic::TexCoords(0))
                .map(|a| glb.values::<2>(&a));
            let targets: Vec<_> = p
                .morph_targets()
                .map(|t| metres(glb.vec3(&t.positions().expect("deltas"))))
                .collect();
            assert_eq!(targets.len(), weights.len());
            let mut rest_plus_weighted = positions.clone();
            for (d, w) in targets.iter().zip(&weights) {
                for (q, d) in rest_plus_weighted.iter_mut().zip(d) {
                    for c in 0..3 {
                        q[c] += w * d[c];
                    }
                }
            }
            let indices = p
                .reader(|_| Some(&glb.blob[..]))
                .read_indices()
                .expect("indices")
                .into_u32()
                .collect();
            out.push(Shown {
                positions,
                normals,
                uvs,
                targets,
                rest_plus_weighted,
                indices,
            });
        }
    }
    out
}

fn farthest(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(p, q)| {
            (0..3)
                .map(|c| f64::from(p[c] - q[c]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max)
}

/// Fits with `args` twice (quantised by default and plain) and compares the glbs.
fn compare(dir: &Dir, fit: impl Fn(&[&str], &str)) -> (usize, usize) {
    fit(&[], "q.glb");
    fit(&["--glb-layout", "plain"], "p.glb");
    validate_glb(&dir.join("q.glb"));
    let (q, p) = (read_glb(&dir.join("q.glb")), read_glb(&dir.join("p.glb")));
    assert!(q.quantized() && !p.quantized());
    assert!(
        (p.node_scale() - 1.0).abs() < 1e-6,
        "a plain glb's node has no scale"
    );
    assert_eq!(q.extras(), p.extras(), "landmarkVertices, target names");
    // The same pose and no translation.
    let (rq, rp) = (q.node_rotation(), p.node_rotation());
    for c in 0..3 {
        for r in 0..3 {
            assert!((rq[c][r] - rp[c][r]).abs() < 1e-6);
        }
    }
    assert_eq!(q.node_matrix()[3], [0.0, 0.0, 0.0, 1.0]);
    // What a viewer shows, in the scene: within 0.05 mm everywhere.
    assert!(farthest(&q.positions(), &p.positions()) < 5e-5);
    let (sq, sp) = (shown(&q), shown(&p));
    assert_eq!(sq.len(), sp.len(), "primitives");
    for (k, (a, b)) in sq.iter().zip(&sp).enumerate() {
        assert_eq!(a.indices, b.indices, "primitive {k}: indices");
        let d = farthest(&a.rest_plus_weighted, &b.rest_plus_weighted);
        assert!(d < 5e-5, "primitive {k}: the shown mesh is {d} m off");
        let d = farthest(&a.positions, &b.positions);
        assert!(d < 5e-5, "primitive {k}: POSITION is {d} m off");
        assert_eq!(a.targets.len(), b.targets.len());
        for (t, (x, y)) in a.targets.iter().zip(&b.targets).enumerate() {
            let d = farthest(x, y);
            assert!(d < 5e-5, "primitive {k}, target {t}: {d} m off");
        }
        for (v, (m, n)) in a.normals.iter().zip(&b.normals).enumerate() {
            let len = (0..3).map(|c| m[c] * m[c]).sum::<f32>().sqrt();
            let cos = (0..3).map(|c| m[c] * n[c]).sum::<f32>() / len;
            assert!(
                cos > 1f32.to_radians().cos(),
                "primitive {k}, normal {v}: {m:?} vs {n:?}"
            );
        }
        match (&a.uvs, &b.uvs) {
            (Some(x), Some(y)) => {
                for (s, t) in x.iter().zip(y) {
                    assert!(
                        (s[0] - t[0]).abs() < 1.0 / 4096.0 && (s[1] - t[1]).abs() < 1.0 / 4096.0
                    );
                }
            }
            (None, None) => {}
            _ => panic!("primitive {k}: uvs in one layout only"),
        }
    }
    let size = |f: &str| std::fs::metadata(dir.join(f)).expect("glb").len() as usize;
    (size("q.glb"), size("p.glb"))
}

#[test]
fn the_quantized_glb_shows_the_plain_one_within_50_micrometres() {
    // The test template with a photo: the baked layout's seam copies (u > 1) keep f32 uvs.
    let dir = Dir::new();
    let ex = repo_root().join("examples");
    let (lm, photo) = (ex.join("camera.json"), ex.join("camera.png"));
    let (lm, photo) = (lm.to_str().expect("utf-8"), photo.to_str().expect("utf-8"));
    let (q, p) = compare(&dir, |extra, out| {
        let mut args = vec![
            "fit",
            "-t",
            crate::fit::TEMPLATE,
            "-l",
            lm,
            "--image",
            photo,
            "-o",
            out,
        ];
        args.extend_from_slice(extra);
        dir.kfm(&args).ok();
    });
    assert!(q < p, "{q} vs {p} bytes");
    if !crate::util::default_template_available() {
        return;
    }
    // The default template: 19 targets on the face, the parts with theirs.
    let dir = Dir::new();
    let cache = crate::util::shared_cache();
    let lm = ex.join("astronaut.json");
    let lm = lm.to_str().expect("utf-8");
    let (q, p) = compare(&dir, |extra, out| {
        let mut args = vec!["fit", "-l", lm, "-o", out];
        args.extend_from_slice(extra);
        dir.kfm_with_cache(&args, &cache).ok();
    });
    // docs/glb-size.md quotes these sizes.
    assert!(q * 100 < p * 62, "{q} vs {p} bytes");
}
