//! Reliability and security (issue 10): what a hostile or unlucky run found.
//! Each test names the item it reproduces; see docs/reliability.md.
#![allow(clippy::unwrap_used)]

use crate::fit::{TEMPLATE, synthetic_faces};
use crate::util::{Dir, json_points, repo_root};
use serde_json::Value;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn face(dir: &Dir, name: &str) -> PathBuf {
    dir.write(name, json_points(&synthetic_faces(1)[0]))
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

fn mkfifo(path: &Path) {
    assert!(
        Command::new("mkfifo")
            .arg(path)
            .status()
            .expect("mkfifo")
            .success()
    );
}

/// `kfm ARGS` in `dir` with a private cache, killed (and failed) after `limit`.
fn kfm_within(dir: &Dir, args: &[&str], limit: Duration) -> std::process::Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_kfm"))
        .args(args)
        .current_dir(dir.path())
        .env("KFM_CACHE_DIR", dir.join(".cache"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run kfm");
    let start = Instant::now();
    while child.try_wait().expect("wait").is_none() {
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("kfm {args:?} still running after {limit:?} (blocked?)");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

#[test]
fn d1_a_failed_refit_keeps_the_previous_output() {
    let dir = Dir::new();
    face(&dir, "face.json");
    dir.write("keep.glb", "OLD");
    std::fs::create_dir(dir.join("adir.json")).unwrap();
    for report in ["nodir/r.json", "adir.json"] {
        let run = dir.kfm(&[
            "fit",
            "-t",
            TEMPLATE,
            "-l",
            "face.json",
            "-o",
            "keep.glb",
            "--report",
            report,
        ]);
        assert_eq!(run.code(), 1, "{}", run.stderr());
        assert_eq!(std::fs::read(dir.join("keep.glb")).unwrap(), b"OLD");
    }
    assert_eq!(dir.files(), ["adir.json", "face.json", "keep.glb"]);
}

#[test]
fn d2_obj_side_files_are_guarded() {
    let dir = Dir::new();
    let examples = repo_root().join("examples");
    let image = examples.join("astronaut.png");
    std::fs::copy(&image, dir.join("face_texture.png")).unwrap();
    std::fs::copy(examples.join("astronaut.json"), dir.join("lm.json")).unwrap();
    std::fs::copy(examples.join("astronaut.json"), dir.join("face.mtl")).unwrap();
    let photo = std::fs::read(&image).unwrap();
    // The photo is the OBJ's own texture name (and `face.obj` is a directory,
    // so the OBJ write fails): the photo used to be deleted.
    std::fs::create_dir(dir.join("face.obj")).unwrap();
    let run = dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "lm.json",
        "--image",
        "face_texture.png",
        "-o",
        "face.obj",
    ]);
    run.bad_input(&["face_texture.png", "overwrite"]);
    assert_eq!(std::fs::read(dir.join("face_texture.png")).unwrap(), photo);
    // The landmarks are the OBJ's material file.
    let run = dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "face.mtl",
        "--image",
        s(&image),
        "-o",
        "face2.obj",
        "--report",
        "r.json",
    ]);
    assert_eq!(run.code(), 0, "{}", run.stderr());
    let run = dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "face.mtl",
        "--image",
        s(&image),
        "-o",
        "face.obj",
    ]);
    run.bad_input(&["face.mtl"]);
    // The preview is the texture.
    let run = dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "lm.json",
        "--image",
        s(&image),
        "-o",
        "f.obj",
        "--preview",
        "f_texture.png",
    ]);
    run.bad_input(&["f_texture.png", "two outputs"]);
    assert!(!dir.join("f.obj").exists());
}

/// Exports `synthetic:2x2:3` as an OBJ folder `T/<identity>/<expression>.obj`
/// with `T/landmarks.json` (the export report); returns T.
pub(crate) fn obj_folder(dir: &Dir) -> PathBuf {
    let root = dir.join("T");
    for (i, id) in ["a", "b"].iter().enumerate() {
        std::fs::create_dir_all(root.join(id)).unwrap();
        for (e, ex) in ["neutral", "smile"].iter().enumerate() {
            let out = root.join(id).join(format!("{ex}.obj"));
            let report = root.join("landmarks.json");
            dir.kfm(&[
                "template",
                "export",
                "-t",
                "synthetic:2x2:3",
                "--identity",
                &i.to_string(),
                "--expression",
                &e.to_string(),
                "-o",
                s(&out),
                "--report",
                s(&report),
            ])
            .ok();
            // `--out x.obj` writes OBJ, not glTF under that name.
            let text = std::fs::read_to_string(&out).unwrap();
            assert!(
                text.starts_with("# kfm-regen") && text.contains("\nf "),
                "{ex}"
            );
        }
    }
    root
}

#[test]
fn d3_the_cache_and_other_names_of_an_input_are_protected() {
    let dir = Dir::new();
    face(&dir, "in.json");
    let prepared = dir.kfm(&["template", "prepare", "-t", TEMPLATE]).ok();
    let prepared = prepared.trim();
    let before = std::fs::read(prepared).unwrap();
    // The prepared template, and anything else in the cache's folders.
    for target in [
        prepared,
        ".cache/templates/new.json",
        ".cache/wheels/x.json",
    ] {
        let run = dir.kfm(&[
            "fit", "-t", TEMPLATE, "-l", "in.json", "-o", "o.glb", "--report", target,
        ]);
        run.bad_input(&["cache"]);
        let run = dir.kfm(&["fit", "-t", TEMPLATE, "-l", "in.json", "--jsonl", target]);
        run.bad_input(&["cache"]);
    }
    assert_eq!(std::fs::read(prepared).unwrap(), before);
    assert!(!dir.join(".cache/templates/new.json").exists());
    assert!(!dir.join("o.glb").exists());
    // A hard link is the input under another name: device and inode tell.
    let input = std::fs::read(dir.join("in.json")).unwrap();
    std::fs::hard_link(dir.join("in.json"), dir.join("link.json")).unwrap();
    let run = dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "in.json",
        "-o",
        "o.glb",
        "--report",
        "link.json",
    ]);
    run.bad_input(&["overwrite the input"]);
    assert_eq!(std::fs::read(dir.join("in.json")).unwrap(), input);
}

#[test]
fn d3_template_inputs_are_protected() {
    let dir = Dir::new();
    face(&dir, "in.json");
    let root = obj_folder(&dir);
    let landmarks = std::fs::read(root.join("landmarks.json")).unwrap();
    // The default report of T/landmarks.glb is T/landmarks.json, an input.
    let run = dir.kfm(&["fit", "-t", "T", "-l", "in.json", "-o", "T/landmarks.glb"]);
    run.bad_input(&["landmarks.json", "overwrite"]);
    assert_eq!(
        std::fs::read(root.join("landmarks.json")).unwrap(),
        landmarks
    );
    let run = dir.kfm(&["fit", "-t", "T", "-l", "in.json", "-o", "T/a/smile.obj"]);
    run.bad_input(&["smile.obj"]);
    // A prepared cache named as the report.
    let cache = dir.kfm(&["template", "prepare", "-t", TEMPLATE]).ok();
    std::fs::copy(cache.trim(), dir.join("my.kfmt")).unwrap();
    let before = std::fs::read(dir.join("my.kfmt")).unwrap();
    let run = dir.kfm(&[
        "fit", "-t", "my.kfmt", "-l", "in.json", "-o", "o.glb", "--report", "my.kfmt",
    ]);
    run.bad_input(&["my.kfmt"]);
    assert_eq!(std::fs::read(dir.join("my.kfmt")).unwrap(), before);
    // Batches too: a face named like the template's landmark file.
    std::fs::create_dir(dir.join("x")).unwrap();
    std::fs::copy(dir.join("in.json"), dir.join("x/landmarks.json")).unwrap();
    let run = dir.kfm(&["fit", "-t", "T", "-l", "x/landmarks.json", "--out-dir", "T"]);
    assert_eq!(run.code(), 1, "{}", run.stderr());
    assert!(run.stderr().contains("overwrite"), "{}", run.stderr());
    assert_eq!(
        std::fs::read(root.join("landmarks.json")).unwrap(),
        landmarks
    );
}

#[test]
fn d4_two_outputs_resolving_to_one_file_are_refused() {
    let dir = Dir::new();
    face(&dir, "in.json");
    std::fs::create_dir(dir.join("sub")).unwrap();
    std::os::unix::fs::symlink(dir.path(), dir.join("sub/up")).unwrap();
    for report in ["sub/../z.glb", "sub/up/z.glb", "./z.glb"] {
        let run = dir.kfm(&[
            "fit", "-t", TEMPLATE, "-l", "in.json", "-o", "z.glb", "--report", report,
        ]);
        run.bad_input(&["two outputs"]);
    }
    let run = dir.kfm(&[
        "template", "export", "-t", TEMPLATE, "--out", "e.glb", "--report", "e.glb",
    ]);
    run.bad_input(&["e.glb", "two outputs"]);
    let run = dir.kfm(&[
        "template",
        "export",
        "-t",
        TEMPLATE,
        "--out",
        "e.glb",
        "--report",
        "sub/up/e.glb",
    ]);
    run.bad_input(&["two outputs"]);
    assert_eq!(dir.files(), ["in.json", "sub"]);
}

#[test]
fn s2_special_files_at_an_output_are_written_never_replaced() {
    use std::os::unix::fs::FileTypeExt;
    let dir = Dir::new();
    face(&dir, "in.json");
    // A FIFO (a reader collects what kfm writes into it).
    let fifo = dir.join("report.fifo");
    mkfifo(&fifo);
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || {
            let mut text = String::new();
            std::fs::File::open(fifo)
                .unwrap()
                .read_to_string(&mut text)
                .unwrap();
            text
        })
    };
    let run = dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "in.json",
        "-o",
        "f.glb",
        "--report",
        "report.fifo",
    ]);
    assert_eq!(run.code(), 0, "{}", run.stderr());
    let report: Value = serde_json::from_str(&reader.join().unwrap()).unwrap();
    assert!(report["mesh_blake3"].is_string());
    assert!(
        std::fs::symlink_metadata(&fifo)
            .unwrap()
            .file_type()
            .is_fifo()
    );
    // A `/dev/null`-like symlink in the temp folder, and (as root with
    // CAP_MKNOD) a character device node of our own in the temp folder. The
    // system's real device entries are never the target.
    std::os::unix::fs::symlink("/dev/null", dir.join("null-link")).unwrap();
    let mut targets = vec!["null-link"];
    let made = Command::new("mknod")
        .arg(dir.join("null-node"))
        .args(["c", "1", "3"])
        .output()
        .is_ok_and(|o| o.status.success());
    if made {
        targets.push("null-node");
    } else {
        eprintln!(
            "WARNING: s2: cannot mknod a character device in a temp folder (not root or no \
             CAP_MKNOD): checked the FIFO and the symlink to the null device only"
        );
    }
    for t in targets {
        dir.kfm(&[
            "fit", "-t", TEMPLATE, "-l", "in.json", "-o", "f.glb", "--report", t,
        ])
        .ok();
        dir.kfm(&[
            "template", "export", "-t", TEMPLATE, "-o", "e.glb", "--report", t,
        ])
        .ok();
    }
    let link = std::fs::symlink_metadata(dir.join("null-link")).unwrap();
    assert!(link.file_type().is_symlink(), "the symlink was replaced");
    if made {
        let node = std::fs::symlink_metadata(dir.join("null-node")).unwrap();
        assert!(node.file_type().is_char_device(), "the device was replaced");
    }
}

#[test]
fn r2_fifos_and_devices_as_inputs_are_refused_without_blocking() {
    let dir = Dir::new();
    face(&dir, "in.json");
    mkfifo(&dir.join("fifo.png"));
    std::os::unix::fs::symlink("/dev/zero", dir.join("zero.png")).unwrap();
    let limit = Duration::from_secs(120);
    for image in ["fifo.png", "zero.png"] {
        let out = kfm_within(
            &dir,
            &[
                "fit", "-t", TEMPLATE, "-l", "in.json", "--image", image, "-o", "o.glb",
            ],
            limit,
        );
        assert_eq!(out.status.code(), Some(2), "{image}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(image) && err.contains("not a regular file"),
            "{err}"
        );
    }
    let root = obj_folder(&dir);
    mkfifo(&dir.join("lm.fifo"));
    for landmarks in ["lm.fifo", "zero.png"] {
        let out = kfm_within(
            &dir,
            &[
                "template",
                "info",
                "-t",
                s(&root),
                "--template-landmarks",
                landmarks,
            ],
            limit,
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains("not a regular file"), "{err}");
    }
}

#[test]
fn r3_sizes_over_the_sanity_caps_exit_2_naming_the_limit() {
    let dir = Dir::new();
    face(&dir, "in.json");
    for spec in [
        "synthetic:4000x20",
        "synthetic:150x1000",
        "synthetic:150x20x100000000",
    ] {
        dir.kfm(&["template", "info", "-t", spec])
            .bad_input(&["at most"]);
        dir.kfm(&["fit", "-t", spec, "-l", "in.json", "-o", "o.glb"])
            .bad_input(&["at most"]);
    }
    dir.kfm(&["eval", "synthetic", "--faces", "1000000000"])
        .bad_input(&["--faces", "at most"]);
    dir.kfm(&["eval", "synthetic", "--identities", "1000000"])
        .bad_input(&["--identities", "at most"]);
    dir.kfm(&["eval", "synthetic", "--vertices", "100000000"])
        .bad_input(&["at most"]);
}

/// Starts `kfm template prepare -t SPEC`, waits until its temporary cache file
/// appears, sends `signal` and returns the exit code and what is left.
fn prepare_interrupted(signal: &str) -> (Option<i32>, Vec<String>) {
    let dir = Dir::new();
    let templates = dir.join(".cache/templates");
    let mut child = Command::new(env!("CARGO_BIN_EXE_kfm"))
        .args(["template", "prepare", "-t", "synthetic:150x20:3"])
        .current_dir(dir.path())
        .env("KFM_CACHE_DIR", dir.join(".cache"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run kfm");
    let start = Instant::now();
    let temp_seen = loop {
        let seen = std::fs::read_dir(&templates).ok().is_some_and(|entries| {
            entries
                .filter_map(Result::ok)
                .any(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        });
        if seen || start.elapsed() > Duration::from_secs(120) {
            break seen;
        }
        if child.try_wait().expect("wait").is_some() {
            break false;
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    assert!(temp_seen, "the prepare never wrote its temporary file");
    let status = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(status.success());
    let code = child.wait().expect("wait").code();
    let left = std::fs::read_dir(&templates)
        .map(|e| {
            e.filter_map(Result::ok)
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.ends_with(".tmp"))
                .collect()
        })
        .unwrap_or_default();
    (code, left)
}

#[test]
fn r1_sigint_and_sigterm_remove_temp_files_and_exit_130_143() {
    for (signal, code) in [("-TERM", 143), ("-INT", 130)] {
        let (got, left) = prepare_interrupted(signal);
        assert_eq!(got, Some(code), "{signal}");
        assert!(left.is_empty(), "{signal} left {left:?}");
    }
}

#[test]
fn i1_a_bit_rotted_cache_is_rebuilt_or_refused_never_written_as_nan() {
    let dir = Dir::new();
    face(&dir, "in.json");
    let cache = PathBuf::from(
        dir.kfm(&["template", "prepare", "-t", TEMPLATE])
            .ok()
            .trim(),
    );
    let report = dir.join("lm.json");
    dir.kfm(&[
        "template",
        "export",
        "-t",
        TEMPLATE,
        "-o",
        "e.glb",
        "--report",
        s(&report),
    ])
    .ok();
    let lm: Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    let landmarks: Vec<u64> = lm["landmark_vertices"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    // A NaN at one non-landmark vertex of every mesh (the positions are the
    // last section: 12 × 20 meshes × V vertices × 12 bytes).
    let mut bytes = std::fs::read(&cache).unwrap();
    let word = |k: usize| u64::from_ne_bytes(bytes[8 * k..8 * k + 8].try_into().unwrap()) as usize;
    let (meshes, v) = (word(3) * word(4), word(5));
    let start = bytes.len() - meshes * v * 12;
    let vertex = (0..v).find(|k| !landmarks.contains(&(*k as u64))).unwrap();
    for m in 0..meshes {
        let at = start + (m * v + vertex) * 12;
        bytes[at..at + 4].copy_from_slice(&f32::NAN.to_ne_bytes());
    }
    std::fs::write(dir.join("explicit.kfmt"), &bytes).unwrap();
    std::fs::write(&cache, &bytes).unwrap();
    // The automatic cache: verified, rebuilt, and the fit written finite.
    let run = dir.kfm(&["fit", "-t", TEMPLATE, "-l", "in.json", "-o", "ok.glb"]);
    assert_eq!(run.code(), 0, "{}", run.stderr());
    assert!(run.stderr().contains("rebuilding"), "{}", run.stderr());
    crate::util::validate_glb(&dir.join("ok.glb"));
    let run = dir.kfm(&["fit", "-t", TEMPLATE, "-l", "in.json", "--out-dir", "batch"]);
    assert_eq!(run.code(), 0, "{}", run.stderr());
    // An explicit cache is refused, and nothing is written. (psks regenerates
    // from the template's vertices; the default psks-prior blends through its
    // stored, healthy model of this template and writes a correct mesh.)
    let run = dir.kfm(&[
        "fit",
        "-t",
        "explicit.kfmt",
        "-l",
        "in.json",
        "-o",
        "bad.glb",
        "--method",
        "psks",
    ]);
    run.bad_input(&["explicit.kfmt", "corrupt"]);
    assert!(!dir.join("bad.glb").exists());
}

#[test]
fn i2_the_report_records_the_blake3_of_its_mesh() {
    let dir = Dir::new();
    face(&dir, "in.json");
    for out in ["f.glb", "f.obj"] {
        dir.kfm(&[
            "fit", "-t", TEMPLATE, "-l", "in.json", "-o", out, "--report", "r.json",
        ])
        .ok();
        let report: Value =
            serde_json::from_slice(&std::fs::read(dir.join("r.json")).unwrap()).unwrap();
        let digest = blake3::hash(&std::fs::read(dir.join(out)).unwrap()).to_hex();
        assert_eq!(
            report["mesh_blake3"],
            Value::String(digest.to_string()),
            "{out}"
        );
    }
}

#[test]
fn minor_long_names_exit_codes_messages_and_warnings() {
    let dir = Dir::new();
    face(&dir, "in.json");
    // Names of 244–250 bytes failed: the temp name added 12 bytes.
    let long = format!("{}.glb", "n".repeat(246));
    dir.kfm(&[
        "fit", "-t", TEMPLATE, "-l", "in.json", "-o", &long, "--report", "r.json",
    ])
    .ok();
    assert!(dir.join(&long).is_file());
    // Duplicate JSON keys are refused.
    let points = json_points(&synthetic_faces(1)[0]);
    dir.write(
        "dup.json",
        format!(r#"{{"points": {points}, "points": {points}}}"#),
    );
    dir.kfm(&["fit", "-t", TEMPLATE, "-l", "dup.json", "-o", "d.glb"])
        .bad_input(&["dup.json", "duplicate key"]);
    // A template that cannot be cached says so (KFM_CACHE_DIR is a file).
    dir.write("not-a-dir", "x");
    let run = dir.kfm_with_cache(
        &["template", "info", "-t", TEMPLATE],
        &dir.join("not-a-dir"),
    );
    assert_eq!(run.code(), 0, "{}", run.stderr());
    assert!(
        run.stderr()
            .contains("warning: could not write the prepared cache"),
        "{}",
        run.stderr()
    );
    let root = obj_folder(&dir);
    // A degenerate template landmark set: exit 2, naming the file.
    let same: Vec<u32> = vec![5; 68];
    dir.write("same.json", serde_json::to_string(&same).unwrap());
    dir.kfm(&[
        "template",
        "info",
        "-t",
        s(&root),
        "--template-landmarks",
        "same.json",
    ])
    .bad_input(&["same.json", "degenerate"]);
    // A non-UTF-8 template OBJ: exit 2, naming the file and line.
    let smile = root.join("b/smile.obj");
    let good = std::fs::read(&smile).unwrap();
    let mut bad = b"# comment\n".to_vec();
    bad.extend_from_slice(b"v 0 0 \xff\n");
    bad.extend_from_slice(&good);
    std::fs::write(&smile, &bad).unwrap();
    dir.kfm(&["template", "info", "-t", s(&root)])
        .bad_input(&["smile.obj:2:", "UTF-8"]);
    // Triangles that differ in order, not count: the message says so.
    let text = String::from_utf8(good.clone()).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    let first_face = lines.iter().position(|l| l.starts_with("f ")).unwrap();
    lines.swap(first_face, first_face + 1);
    std::fs::write(&smile, lines.join("\n")).unwrap();
    let run = dir.kfm(&["template", "info", "-t", s(&root)]);
    run.bad_input(&["smile.obj", "first difference at triangle 0:", "both have"]);
    assert!(!run.stderr().contains("triangles, not"), "{}", run.stderr());
    // A file that is not a mesh: no `:0:` line number.
    std::fs::write(&smile, "# nothing\n").unwrap();
    let run = dir.kfm(&["template", "info", "-t", s(&root)]);
    run.bad_input(&["smile.obj: 0 vertices"]);
}
