//! The glb as importers see it: one primitive, so an importer makes exactly
//! the vertices written and `landmarkVertices` index them; the pose on the
//! node; no all-zero morph target. Checked by Blender's own glTF importer when
//! `blender` is on PATH (a loud skip otherwise, and a failure under
//! `KFM_REQUIRE_ALL_CHECKS` or CI: `.ci/run` installs Debian's Blender), and
//! always by a pure-Rust emulation of its vertex handling.

use crate::fit::{TEMPLATE, assert_positions_match_report};
use crate::util::{Dir, read_glb, repo_root, skipped, validate_glb};
use serde_json::Value;
use std::process::Command;

/// Fits `examples/camera.json` (yaw 30°) with its photo; returns the dir and the report.
fn textured_fit(extra: &[&str]) -> (Dir, Value) {
    let dir = Dir::new();
    let ex = repo_root().join("examples");
    let (lm, photo) = (ex.join("camera.json"), ex.join("camera.png"));
    let mut args = vec![
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        lm.to_str().expect("utf-8 path"),
        "--image",
        photo.to_str().expect("utf-8 path"),
        "-o",
        "face.glb",
    ];
    args.extend_from_slice(extra);
    dir.kfm(&args).ok();
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("face.json")).expect("report"))
            .expect("JSON report");
    (dir, report)
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// The vertices an importer that keeps each primitive's used vertices in
/// index order (splitting those shared by primitives: Blender's importer)
/// creates, as the glTF vertex behind each.
fn importer_vertices(glb: &crate::util::Glb) -> Vec<u32> {
    let mut out = Vec::new();
    // The face mesh (the extra parts, eyeballs and teeth, are a mesh of their own).
    for mesh in glb.doc.meshes().take(1) {
        for p in mesh.primitives() {
            let mut used: Vec<u32> = p
                .reader(|_| Some(&glb.blob[..]))
                .read_indices()
                .expect("indices")
                .into_u32()
                .collect();
            used.sort_unstable();
            used.dedup();
            out.extend(used);
        }
    }
    out
}

#[test]
fn textured_glb_is_one_primitive_an_importer_keeps_as_written() {
    let (dir, report) = textured_fit(&[]);
    let glb = read_glb(&dir.join("face.glb"));
    validate_glb(&dir.join("face.glb"));
    let prims = glb
        .doc
        .meshes()
        .next()
        .expect("a mesh")
        .primitives()
        .count();
    assert_eq!(prims, 1);
    let n = glb.raw_positions().len();
    let imported = importer_vertices(&glb);
    assert_eq!(imported, (0..n as u32).collect::<Vec<_>>());
    let scene: Vec<[f64; 3]> = glb.positions().iter().map(|p| p.map(f64::from)).collect();
    assert_positions_match_report(&scene, &report, "glb");
    // The node's rotation is the report's R_head (its scale the quantised
    // layout's, uniform); the vertices are unposed.
    let (m, rot) = (glb.node_matrix(), glb.node_rotation());
    let r = &report["camera"]["rotation"];
    for i in 0..3 {
        for j in 0..3 {
            let want = r[i][j].as_f64().expect("rotation entry");
            assert!((f64::from(rot[j][i]) - want).abs() < 1e-6, "R[{i}][{j}]");
        }
        assert_eq!(m[3][i], 0.0, "no translation");
    }
    // No all-zero target.
    for (k, d) in glb.morph_targets().iter().enumerate() {
        assert!(
            d.iter().flatten().any(|c| c.abs() > 1e-7),
            "target {k} is zero"
        );
    }
    // --bake-pose: posed vertices, no node transform, same scene.
    let (dir, _) = textured_fit(&["--bake-pose"]);
    let baked = read_glb(&dir.join("face.glb"));
    assert_eq!(baked.node_rotation()[0], [1.0, 0.0, 0.0]);
    let s = baked.node_scale();
    let unscaled: Vec<[f32; 3]> = baked
        .shown_positions()
        .iter()
        .map(|p| p.map(|c| c * s))
        .collect();
    assert_eq!(unscaled, baked.positions());
    // Two grids (posed and head-frame vectors): each within a few µm.
    for (a, b) in baked.positions().iter().zip(&scene) {
        for c in 0..3 {
            assert!((f64::from(a[c]) - b[c]).abs() < 1e-5);
        }
    }
}

/// Blender 3.x's importer, run headless: its vertex count, where the 68
/// landmark vertices of the mesh it shows (shape keys at the glb's default
/// weights) land, the shape keys and the object's rotation.
#[test]
fn blender_imports_the_textured_glb_as_written() {
    if !blender_available("blender_imports_the_textured_glb_as_written") {
        return;
    }
    let (dir, report) = textured_fit(&[]);
    let glb = read_glb(&dir.join("face.glb"));
    let script = format!(
        r#"
import bpy, json
try:
    import numpy
    # Blender 3.4's importer uses np.bool, gone since numpy 1.24 (Debian 12 ships 1.24).
    if not hasattr(numpy, "bool"):
        numpy.bool = bool
except ImportError:
    pass
for o in list(bpy.data.objects):
    bpy.data.objects.remove(o)
bpy.ops.import_scene.gltf(filepath={path:?})
obj = bpy.data.objects['face']
me = obj.data
mw = obj.matrix_world
# The evaluated mesh: the Basis (glTF POSITION) plus the shape keys at the
# values the importer set from the glb's default weights, what Blender shows.
shown = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh()
# Blender is +z up: glTF (x, y, z) is Blender (x, -z, y).
world = [tuple(mw @ v.co) for v in shown.vertices]
out = {{
    "vertices": len(me.vertices),
    "positions": [[p[0], p[2], -p[1]] for p in world],
    "keys": [k.name for k in me.shape_keys.key_blocks] if me.shape_keys else [],
    # The rotation alone (the quantised layout's uniform scale is on the node too).
    "rotation": [list(r) for r in mw.to_quaternion().to_matrix()],
    "materials": len(me.materials),
}}
print("KFM:" + json.dumps(out))
"#,
        path = dir.join("face.glb").display().to_string(),
    );
    let Some(got) = run_blender(&script, "blender_imports_the_textured_glb_as_written") else {
        return;
    };
    // Exactly the vertices written: no split.
    assert_eq!(
        got["vertices"].as_u64(),
        Some(glb.raw_positions().len() as u64)
    );
    assert_eq!(got["materials"].as_u64(), Some(1));
    // Every vertex, in Blender's world, is the glb's vertex of the same index
    // in the scene: an importer that dropped or reordered vertices would move
    // the indices of `landmarkVertices` (and the report's) to other vertices.
    let scene: Vec<[f64; 3]> = got["positions"]
        .as_array()
        .expect("positions")
        .iter()
        .map(|p| {
            let p = numbers(p);
            [p[0], p[1], p[2]]
        })
        .collect();
    let want = glb.positions();
    assert_eq!(scene.len(), want.len());
    for (v, (a, b)) in scene.iter().zip(&want).enumerate() {
        let d = (0..3)
            .map(|c| (a[c] - f64::from(b[c])).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(d < 1e-5, "vertex {v}: Blender's {a:?}, the glb's {b:?}");
    }
    // The landmark vertices (the jaw's outline vertices included), in
    // Blender's world, land on the fitted landmarks.
    assert_positions_match_report(&scene, &report, "blender");
    // Shape keys: Blender's Basis, then the targets as named in the glb.
    let mut keys = vec![Value::from("Basis")];
    keys.extend(
        glb.extras()["targetNames"]
            .as_array()
            .expect("targetNames")
            .iter()
            .cloned(),
    );
    assert_eq!(got["keys"], Value::Array(keys));
    // The object carries the head pose (in Blender's axes: C · R · Cᵀ, C: glTF → Blender).
    let r = &report["camera"]["rotation"];
    let c = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]];
    for i in 0..3 {
        for j in 0..3 {
            let want: f64 = (0..3)
                .flat_map(|a| (0..3).map(move |b| (a, b)))
                .map(|(a, b)| c[i][a] * r[a][b].as_f64().unwrap_or(f64::NAN) * c[j][b])
                .sum();
            let have = got["rotation"][i][j].as_f64().expect("number");
            assert!(
                (have - want).abs() < 1e-5,
                "rotation[{i}][{j}] {have} vs {want}"
            );
        }
    }
}

/// `--morph-targets arkit`: the 52 units (those that move the head) named as
/// ARKit names them, at the report's coefficients, reproduce the fitted face.
#[test]
fn arkit_morph_targets_reproduce_the_fitted_face() {
    // Another template has no ARKit decomposition: refused before any work.
    let dir = Dir::new();
    let lm = repo_root().join("examples/astronaut.json");
    let lm = lm.to_str().expect("utf-8 path");
    dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        lm,
        "-o",
        "f.glb",
        "--morph-targets",
        "arkit",
    ])
    .bad_input(&["--morph-targets arkit", "default template"]);
    assert!(dir.files().is_empty());
    if !crate::util::default_template_available() {
        return;
    }
    let cache = crate::util::shared_cache();
    dir.kfm_with_cache(&["fit", "-l", lm, "-o", "expr.glb"], &cache)
        .ok();
    dir.kfm_with_cache(
        &[
            "fit",
            "-l",
            lm,
            "-o",
            "arkit.glb",
            "--morph-targets",
            "arkit",
        ],
        &cache,
    )
    .ok();
    validate_glb(&dir.join("arkit.glb"));
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("arkit.json")).expect("report"))
            .expect("JSON");
    let arkit = report["arkit"].as_object().expect("arkit coefficients");
    assert_eq!(arkit.len(), 52);
    assert!(arkit.contains_key("jawOpen") && arkit.contains_key("mouthSmileLeft"));
    // The matrix is [R | c] with R the rotation.
    let m = &report["camera"]["matrix"];
    for i in 0..3 {
        for j in 0..3 {
            assert_eq!(m[i][j], report["camera"]["rotation"][i][j]);
        }
    }
    let glb = read_glb(&dir.join("arkit.glb"));
    let extras = glb.extras();
    let names: Vec<&str> = extras["targetNames"]
        .as_array()
        .expect("names")
        .iter()
        .map(|v| v.as_str().expect("name"))
        .collect();
    let dropped = extras["droppedTargets"].as_array().map_or(0, Vec::len);
    assert_eq!(names.len() + dropped, 52);
    let weights = glb
        .doc
        .meshes()
        .next()
        .expect("mesh")
        .weights()
        .expect("weights")
        .to_vec();
    for (name, w) in names.iter().zip(&weights) {
        let c = arkit[*name].as_f64().expect("coefficient");
        assert!((f64::from(*w) - c).abs() < 1e-6, "{name}: {w} vs {c}");
    }
    // rest + Σ c_u Δ_u (head frame, through the node) is the fitted mesh.
    let rest = glb.raw_positions();
    let targets = glb.morph_targets();
    let rot = glb.node_matrix();
    let fitted = read_glb(&dir.join("expr.glb")).positions();
    let mut worst = 0.0f64;
    for (v, p) in rest.iter().enumerate() {
        let mut q = p.map(f64::from);
        for (d, w) in targets.iter().zip(&weights) {
            for c in 0..3 {
                q[c] += f64::from(*w) * f64::from(d[v][c]);
            }
        }
        for r in 0..3 {
            let s: f64 = (0..3).map(|c| f64::from(rot[c][r]) * q[c]).sum();
            worst = worst.max((s - f64::from(fitted[v][r])).abs());
        }
    }
    assert!(
        worst < 1e-5,
        "the ARKit blend is {worst:.1e} m from the fitted mesh"
    );
}

/// Whether `blender` runs; when not, a loud skip naming `test` (a failure
/// under `KFM_REQUIRE_ALL_CHECKS` or CI).
#[track_caller]
fn blender_available(test: &str) -> bool {
    if Command::new("blender").arg("--version").output().is_ok() {
        return true;
    }
    skipped(
        test,
        "`blender` is not on PATH; install it (Debian: apt-get install blender python3-numpy), \
         or run .ci/run, which does",
    );
    false
}

/// Runs `script` in headless Blender; returns the JSON it printed after
/// `KFM:`, or `None` (after a loud skip naming `test`, a failure under
/// `KFM_REQUIRE_ALL_CHECKS` or CI) when Blender's glTF importer lacks numpy.
#[track_caller]
fn run_blender(script: &str, test: &str) -> Option<Value> {
    let out = Command::new("blender")
        .args(["-b", "--factory-startup", "--python-expr", script])
        .output()
        .expect("run blender");
    let stdout = String::from_utf8_lossy(&out.stdout);
    if stdout.contains("No module named 'numpy'") {
        // Debian's blender package does not pull in its importer's numpy.
        skipped(
            test,
            "Blender's glTF importer needs numpy (Debian: apt-get install python3-numpy)",
        );
        return None;
    }
    let line = stdout
        .lines()
        .find_map(|l| l.strip_prefix("KFM:"))
        .unwrap_or_else(|| {
            panic!(
                "blender printed no result:\n{stdout}\n{}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    Some(serde_json::from_str(line).expect("JSON from blender"))
}

/// `kfm track`'s animated glb plays in Blender: imported by Blender's own
/// glTF importer, the head object has one keyframe per frame, and at each
/// keyframe its rotation (back in glTF axes) is the frame's reported
/// rotation and its shape keys are the frame's expression weights.
#[test]
fn blender_plays_a_tracked_take() {
    if !blender_available("blender_plays_a_tracked_take") {
        return;
    }
    let dir = Dir::new();
    let frames = 12;
    dir.write("take.jsonl", crate::track::take_lines(frames, &[4]));
    dir.kfm(&[
        "track",
        "-t",
        TEMPLATE,
        "-l",
        "take.jsonl",
        "-o",
        "take.glb",
        "--report",
        "take.out",
    ])
    .ok();
    let report: Vec<Value> = std::fs::read_to_string(dir.join("take.out"))
        .expect("report")
        .lines()
        .map(|l| serde_json::from_str(l).expect("JSON line"))
        .collect();
    let script = format!(
        r#"
import bpy, json
try:
    import numpy
    if not hasattr(numpy, "bool"):
        numpy.bool = bool
except ImportError:
    pass
for o in list(bpy.data.objects):
    bpy.data.objects.remove(o)
bpy.ops.import_scene.gltf(filepath={path:?})
objs = [o for o in bpy.data.objects if o.type == 'MESH' and o.data.shape_keys]
obj = next((o for o in objs if o.name == 'face'), objs[0])
keys = obj.data.shape_keys
rot = [c for c in obj.animation_data.action.fcurves if c.data_path == "rotation_quaternion"]
times = [p.co[0] for p in rot[0].keyframe_points]
frames = []
scene = bpy.context.scene
for t in times:
    scene.frame_set(int(t), subframe=t - int(t))
    m = obj.matrix_world.to_quaternion().to_matrix()
    # Blender (x, y, z) = glTF (x, -z, y): R_gltf = Cᵀ M C.
    c = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    r = [[sum(c[a][i] * m[a][b] * c[b][j] for a in range(3) for b in range(3)) for j in range(3)] for i in range(3)]
    frames.append({{
        "rotation": r,
        "weights": {{k.name: k.value for k in keys.key_blocks if k.name != "Basis"}},
    }})
print("KFM:" + json.dumps({{"keyframes": len(times), "frames": frames}}))
"#,
        path = dir.join("take.glb").display().to_string(),
    );
    let Some(got) = run_blender(&script, "blender_plays_a_tracked_take") else {
        return;
    };
    assert_eq!(got["keyframes"].as_u64(), Some(frames as u64));
    let names: Vec<String> =
        serde_json::from_value(report[0]["expression_names"].clone()).expect("names");
    for k in 0..frames {
        let want = &report[k + 1];
        let have = &got["frames"][k];
        for i in 0..3 {
            for j in 0..3 {
                let (h, w) = (
                    have["rotation"][i][j].as_f64().expect("number"),
                    want["camera"]["rotation"][i][j].as_f64().expect("number"),
                );
                assert!(
                    (h - w).abs() < 1e-4,
                    "frame {k} rotation[{i}][{j}]: {h} vs {w}"
                );
            }
        }
        let weights = have["weights"].as_object().expect("shape keys");
        assert!(!weights.is_empty());
        for (name, value) in weights {
            let e = names
                .iter()
                .position(|n| n == name)
                .expect("a template expression");
            let w = want["expression_weights"][e].as_f64().expect("weight");
            let h = value.as_f64().expect("number");
            assert!((h - w).abs() < 1e-4, "frame {k} {name}: {h} vs {w}");
        }
    }
}
