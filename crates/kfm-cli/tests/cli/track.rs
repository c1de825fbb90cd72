//! `kfm track`.

use crate::util::{Dir, face_points, read_glb, repo_root, validate_glb};

const T: &str = "synthetic:12x20x400:3";

/// A take: `face_points(1)` turned in the image by a slow roll (±12°) and
/// moved sideways, with a little jitter, `n` frames; the frames in `missing`
/// have no landmarks.
pub(crate) fn take_lines(n: usize, missing: &[usize]) -> String {
    let base = face_points(1);
    let mut out = String::new();
    for k in 0..n {
        let t = k as f64 / 30.0;
        let line = if missing.contains(&k) {
            serde_json::json!({ "t": t, "landmarks": null })
        } else {
            let a = 12f64.to_radians() * (std::f64::consts::TAU * t / 2.0).sin();
            let dx = 20.0 * (std::f64::consts::TAU * t / 3.0).sin();
            let jitter = face_points(100 + k as u64);
            let pts: Vec<[f64; 2]> = base
                .iter()
                .zip(&jitter)
                .zip(&face_points(1))
                .map(|((p, j), q)| {
                    let (x, y) = (p[0] - 200.0, p[1] - 200.0);
                    [
                        200.0 + dx + a.cos() * x - a.sin() * y + (j[0] - q[0]) * 0.5,
                        200.0 + a.sin() * x + a.cos() * y + (j[1] - q[1]) * 0.5,
                    ]
                })
                .collect();
            serde_json::json!({ "t": t, "landmarks": pts })
        };
        out.push_str(&line.to_string());
        out.push('\n');
    }
    out
}

fn lines(text: &str) -> Vec<serde_json::Value> {
    text.lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}")))
        .collect()
}

#[test]
fn a_jsonl_take_becomes_an_animated_glb_and_a_per_frame_report() {
    let dir = Dir::new();
    dir.write("take.jsonl", take_lines(60, &[10, 11, 12, 40]));
    dir.kfm(&[
        "track",
        "-l",
        "take.jsonl",
        "-o",
        "take.glb",
        "--report",
        "take.jsonl.out",
        "-t",
        T,
    ])
    .ok();
    let glb = dir.join("take.glb");
    validate_glb(&glb);
    let glb_doc = read_glb(&glb);
    let doc = &glb_doc.doc;
    let anim = doc.animations().next().expect("an animation");
    let paths: Vec<_> = anim
        .channels()
        .map(|c| format!("{:?}", c.target().property()))
        .collect();
    for p in ["Rotation", "Translation", "MorphTargetWeights"] {
        assert!(paths.iter().any(|x| x == p), "{paths:?}");
    }
    for c in anim.channels() {
        assert_eq!(c.sampler().input().count(), 60, "one keyframe per frame");
    }
    let mesh = doc.meshes().next().unwrap();
    let prim = mesh.primitives().next().unwrap();
    assert!(prim.morph_targets().count() > 0);
    let report = lines(&std::fs::read_to_string(dir.join("take.jsonl.out")).unwrap());
    assert_eq!(report.len(), 61, "a take line and one line per frame");
    assert_eq!(report[0]["kind"], "take");
    assert_eq!(report[0]["frames"], 60);
    assert_eq!(report[0]["missing"], 4);
    for k in [10, 11, 12, 40] {
        assert_eq!(report[k + 1]["status"], "missing", "{}", report[k + 1]);
        assert!(report[k + 1]["pose"]["yaw_deg"].is_f64());
    }
    // The roll follows the image rotation (±12°), smoothly.
    let roll: Vec<f64> = report[1..]
        .iter()
        .map(|l| l["pose"]["roll_deg"].as_f64().unwrap())
        .collect();
    let span = roll.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - roll.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(span > 15.0 && span < 30.0, "roll span {span}");
}

#[test]
fn a_directory_of_frames_is_read_in_name_order_and_unreadable_files_are_bridged() {
    let dir = Dir::new();
    let text = take_lines(20, &[]);
    for (k, line) in text.lines().enumerate() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        dir.write(&format!("frames/f{k:03}.json"), v["landmarks"].to_string());
    }
    dir.write("frames/f005.json", "[[1, 2]]");
    let run = dir.kfm(&[
        "track", "-l", "frames", "-o", "take.glb", "--report", "r.jsonl", "--fps", "25", "-t", T,
    ]);
    assert_eq!(run.code(), 0, "{}", run.stderr());
    assert!(
        run.stderr().contains("skipped (bridged)"),
        "{}",
        run.stderr()
    );
    let report = lines(&std::fs::read_to_string(dir.join("r.jsonl")).unwrap());
    assert_eq!(report.len(), 21);
    assert_eq!(report[6]["status"], "missing");
    assert!((report[2]["t"].as_f64().unwrap() - 1.0 / 25.0).abs() < 1e-12);
}

#[test]
fn bad_takes_are_input_errors_and_write_nothing() {
    let dir = Dir::new();
    dir.write("take.jsonl", take_lines(10, &[]));
    dir.kfm(&["track", "-l", "take.jsonl", "-o", "take.obj", "-t", T])
        .bad_input(&["take.obj", ".glb"]);
    dir.write("none.jsonl", take_lines(5, &[0, 1, 2, 3, 4]));
    dir.kfm(&["track", "-l", "none.jsonl", "-o", "x.glb", "-t", T])
        .bad_input(&["none.jsonl", "no frame"]);
    dir.write("broken.jsonl", "[[1, 2]\n");
    dir.kfm(&["track", "-l", "broken.jsonl", "-o", "x.glb", "-t", T])
        .bad_input(&["broken.jsonl", "line 1"]);
    let mut back = take_lines(3, &[]);
    back.push_str(&take_lines(1, &[]));
    dir.write("back.jsonl", back);
    dir.kfm(&["track", "-l", "back.jsonl", "-o", "x.glb", "-t", T])
        .bad_input(&["back.jsonl", "frame 3"]);
    dir.kfm(&["track", "-l", "take.jsonl", "-o", "take.jsonl", "-t", T])
        .bad_input(&["take.jsonl"]);
    dir.kfm(&[
        "track",
        "-l",
        "take.jsonl",
        "-o",
        "x.glb",
        "-t",
        T,
        "--identity-frames",
        "0",
    ])
    .bad_input(&["--identity-frames 0", "at least 1"]);
    dir.kfm(&[
        "track",
        "-l",
        "take.jsonl",
        "-o",
        "x.glb",
        "-t",
        T,
        "--smoothing=-1",
    ])
    .bad_input(&["--smoothing", "positive"]);
    assert!(!dir.join("x.glb").exists() && !dir.join("take.obj").exists());
}

#[test]
fn an_openface_csv_tracks_its_first_face_and_bridges_rows_without_success() {
    let dir = Dir::new();
    let csv = crate::util::repo_root().join("crates/dlm/tests/data/openface.csv");
    dir.kfm(&[
        "track",
        "-l",
        csv.to_str().unwrap(),
        "-o",
        "take.glb",
        "--report",
        "r.jsonl",
        "-t",
        T,
    ])
    .ok();
    // Face 0 is in frame 1; its frame-2 row has success 0: a frame without a
    // face (face 1, the other face id, is not tracked).
    let report = lines(&std::fs::read_to_string(dir.join("r.jsonl")).unwrap());
    assert_eq!(report[0]["frames"], 2, "{}", report[0]);
    assert_eq!(report[1]["status"], "tracked");
    assert_eq!(report[2]["status"], "missing");
    assert!((report[2]["t"].as_f64().unwrap() - 0.033).abs() < 1e-12);
    validate_glb(&dir.join("take.glb"));
}

/// A take of the astronaut example's landmarks, turned in the image by a
/// slow roll (±8°), `n` frames.
fn astronaut_take(n: usize) -> String {
    let file: serde_json::Value = serde_json::from_slice(
        &std::fs::read(repo_root().join("examples/astronaut.json")).expect("example"),
    )
    .expect("JSON");
    let base: Vec<[f64; 2]> = serde_json::from_value(file["landmarks"].clone()).expect("points");
    let mut out = String::new();
    for k in 0..n {
        let t = k as f64 / 30.0;
        let a = 8f64.to_radians() * (std::f64::consts::TAU * t).sin();
        let pts: Vec<[f64; 2]> = base
            .iter()
            .map(|p| {
                let (x, y) = (p[0] - 190.0, p[1] - 110.0);
                [
                    190.0 + a.cos() * x - a.sin() * y,
                    110.0 + a.sin() * x + a.cos() * y,
                ]
            })
            .collect();
        out.push_str(&serde_json::json!({ "t": t, "landmarks": pts }).to_string());
        out.push('\n');
    }
    out
}

/// `--morph-targets arkit`: ARKit's units, named as ARKit names them, keyed
/// per frame so that every frame's blend is the tracked face of the
/// expression glb.
#[test]
fn arkit_morph_targets_of_a_take_blend_to_the_tracked_face() {
    let dir = Dir::new();
    dir.write("take.jsonl", take_lines(20, &[]));
    dir.kfm(&[
        "track",
        "-l",
        "take.jsonl",
        "-o",
        "a.glb",
        "-t",
        T,
        "--morph-targets",
        "arkit",
    ])
    .bad_input(&["--morph-targets arkit", "default template"]);
    assert_eq!(dir.files(), ["take.jsonl"]);
    if !crate::util::default_template_available() {
        return;
    }
    let cache = crate::util::shared_cache();
    dir.write("astronaut.jsonl", astronaut_take(24));
    for (out, set) in [("expr.glb", "expressions"), ("arkit.glb", "arkit")] {
        dir.kfm_with_cache(
            &[
                "track",
                "-l",
                "astronaut.jsonl",
                "-o",
                out,
                "--morph-targets",
                set,
                // The decomposition to 1e-5 m: float32 (the quantised
                // layout's grid differs per file, tens of µm with 52 units).
                "--glb-layout",
                "plain",
            ],
            &cache,
        )
        .ok();
        validate_glb(&dir.join(out));
    }
    let blend = |glb: &crate::util::Glb, k: usize| -> Vec<[f64; 3]> {
        let targets = glb.morph_targets();
        let keys = glb.morph_weight_keys(targets.len());
        assert_eq!(keys.len(), 24, "one keyframe per frame");
        glb.raw_positions()
            .iter()
            .enumerate()
            .map(|(v, p)| {
                std::array::from_fn(|c| {
                    f64::from(p[c])
                        + targets
                            .iter()
                            .zip(&keys[k])
                            .map(|(d, w)| f64::from(*w) * f64::from(d[v][c]))
                            .sum::<f64>()
                })
            })
            .collect()
    };
    let (expr, arkit) = (
        read_glb(&dir.join("expr.glb")),
        read_glb(&dir.join("arkit.glb")),
    );
    let names = arkit.extras()["targetNames"].clone();
    let names: Vec<String> = serde_json::from_value(names).expect("target names");
    assert!(
        names.len() > 20 && names.len() <= 52,
        "{} ARKit targets",
        names.len()
    );
    assert!(names.iter().any(|n| n == "jawOpen"), "{names:?}");
    for k in [0, 11, 23] {
        let (a, b) = (blend(&expr, k), blend(&arkit, k));
        assert_eq!(a.len(), b.len());
        let worst = a
            .iter()
            .zip(&b)
            .flat_map(|(p, q)| (0..3).map(move |c| (p[c] - q[c]).abs()))
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-5,
            "frame {k}: the ARKit blend is {worst:.1e} m off"
        );
    }
}

/// `n` frames of `examples/camera.json` moved `dx` px per frame, no noise,
/// at `t0 + k/30` seconds.
fn camera_take(n: usize, dx: f64, t0: f64) -> String {
    let path = repo_root().join("examples/camera.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let points: Vec<[f64; 2]> = serde_json::from_str::<serde_json::Value>(&text)
        .and_then(|doc| serde_json::from_value(doc["landmarks"].clone()))
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut out = String::new();
    for k in 0..n {
        let moved: Vec<[f64; 2]> = points
            .iter()
            .map(|p| [p[0] + dx * k as f64, p[1]])
            .collect();
        let line = serde_json::json!({ "t": t0 + k as f64 / 30.0, "landmarks": moved });
        out.push_str(&line.to_string());
        out.push('\n');
    }
    out
}

#[test]
fn a_noise_free_pan_at_epoch_times_is_tracked_with_keyframes_from_the_first_frame() {
    let dir = Dir::new();
    for (name, t0) in [("pan", 0.0), ("epoch", 1_766_571_000.0)] {
        dir.write(&format!("{name}.jsonl"), camera_take(30, 1.0, t0));
        let (glb, report) = (format!("{name}.glb"), format!("{name}.out.jsonl"));
        let run = dir.kfm(&[
            "track",
            "-l",
            &format!("{name}.jsonl"),
            "-o",
            &glb,
            "--report",
            &report,
            "-t",
            T,
        ]);
        assert_eq!(run.code(), 0, "{name}: {}", run.stderr());
        assert!(
            run.stderr()
                .contains("(30 tracked, 0 without a face, 0 outliers"),
            "{name}: {}",
            run.stderr()
        );
        validate_glb(&dir.join(&glb));
        let doc = read_glb(&dir.join(&glb));
        let anim = doc.doc.animations().next().expect("an animation");
        let input = anim.channels().next().unwrap().sampler().input();
        let (min, max) = (input.min().unwrap(), input.max().unwrap());
        assert_eq!(
            min[0].as_f64(),
            Some(0.0),
            "{name}: keyframes from the first frame"
        );
        assert!(
            (max[0].as_f64().unwrap() - 29.0 / 30.0).abs() < 1e-6,
            "{name}: last keyframe {max}"
        );
        let lines = lines(&std::fs::read_to_string(dir.join(&report)).unwrap());
        assert_eq!(lines[0]["time_origin"].as_f64(), Some(t0), "{name}");
        // The input's times (serde_json parses decimals to within an ulp).
        for (k, l) in lines[1..].iter().enumerate() {
            let (t, want) = (l["t"].as_f64().unwrap(), t0 + k as f64 / 30.0);
            assert!(
                (t - want).abs() <= 4.0 * f64::EPSILON * want.abs(),
                "{name}: t {t} for {want}"
            );
        }
    }
}

#[test]
fn duplicate_keys_and_times_the_glb_cannot_hold_are_refused_before_fitting() {
    let dir = Dir::new();
    let mut text = take_lines(5, &[]);
    text.push_str("{\"t\": 1, \"landmarks\": null, \"t\": 2}\n");
    dir.write("dup.jsonl", &text);
    dir.kfm(&[
        "track",
        "-l",
        "dup.jsonl",
        "-o",
        "x.glb",
        "--report",
        "r.jsonl",
        "-t",
        T,
    ])
    .bad_input(&["dup.jsonl line 6", "duplicate key `t`"]);
    // 10 µs apart at 1000 s: distinct seconds, one f32 keyframe time.
    let lines: Vec<String> = take_lines(3, &[])
        .lines()
        .zip([0.0, 1000.0, 1000.00001])
        .map(|(l, t)| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            v["t"] = t.into();
            v.to_string() + "\n"
        })
        .collect();
    dir.write("close.jsonl", lines.concat());
    dir.kfm(&[
        "track",
        "-l",
        "close.jsonl",
        "-o",
        "x.glb",
        "--report",
        "r.jsonl",
        "-t",
        T,
    ])
    .bad_input(&["close.jsonl", "frame 2", "keyframes"]);
    assert!(!dir.join("x.glb").exists() && !dir.join("r.jsonl").exists());
    // A time that is not a number is refused, not replaced by the position.
    let mut text = take_lines(2, &[]);
    text.push_str("{\"t\": \"abc\", \"landmarks\": null}\n");
    dir.write("word.jsonl", &text);
    dir.kfm(&["track", "-l", "word.jsonl", "-o", "x.glb", "-t", T])
        .bad_input(&["word.jsonl line 3", "`t` must be a number"]);
    // A FIFO is refused at once (a plain read would block until a writer came).
    #[cfg(unix)]
    {
        let fifo = dir.join("fifo.jsonl");
        assert!(
            std::process::Command::new("mkfifo")
                .arg(&fifo)
                .status()
                .unwrap()
                .success()
        );
        dir.kfm(&["track", "-l", "fifo.jsonl", "-o", "x.glb", "-t", T])
            .bad_input(&["fifo.jsonl", "not a regular file"]);
    }
    assert!(!dir.join("x.glb").exists());
}
