//! Batches: photos by stem, previews, `--jobs`, `--quiet`, the summary.

use crate::fit::{TEMPLATE, synthetic_faces};
use crate::util::{Dir, json_points, repo_root};
use serde_json::Value;

fn report(path: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("report")).expect("json")
}

#[test]
fn images_by_stem_and_a_preview_dir_texture_and_preview_each_face() {
    let dir = Dir::new();
    let landmarks = std::fs::read(repo_root().join("examples/astronaut.json")).expect("example");
    let photo = std::fs::read(repo_root().join("examples/astronaut.png")).expect("photo");
    for stem in ["a", "b"] {
        dir.write(&format!("lm/{stem}.json"), &landmarks);
        dir.write(&format!("photos/{stem}.png"), &photo);
    }
    let run = dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "lm",
        "--out-dir",
        "out",
        "--images",
        "photos",
        "--preview-dir",
        "prev",
    ]);
    run.ok();
    for stem in ["a", "b"] {
        let glb = crate::util::read_glb(&dir.join(&format!("out/{stem}.glb")));
        assert_eq!(glb.doc.images().count(), 1, "{stem}.glb is textured");
        assert!(dir.join(&format!("prev/{stem}.png")).exists());
    }
    // A landmark file without its photo fails alone; the rest are written.
    dir.write("lm/c.json", &landmarks);
    let run = dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "lm",
        "--out-dir",
        "out2",
        "--images",
        "photos",
    ]);
    assert_eq!(run.code(), 1, "{}", run.stderr());
    assert!(
        run.stderr().contains("no photo") && run.stderr().contains("c.png"),
        "{}",
        run.stderr()
    );
    assert!(dir.join("out2/a.glb").exists() && !dir.join("out2/c.glb").exists());
    // The preview folder may not be the photos' folder.
    dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "lm",
        "--out-dir",
        "o3",
        "--images",
        "photos",
        "--preview-dir",
        "photos",
    ])
    .bad_input(&["--preview-dir", "--images"]);
}

#[test]
fn jobs_do_not_change_the_fits_and_quiet_prints_nothing() {
    let dir = Dir::new();
    for (i, f) in synthetic_faces(6).iter().enumerate() {
        dir.write(&format!("in/f{i}.json"), json_points(f));
    }
    dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "in",
        "--out-dir",
        "one",
        "--jobs",
        "1",
    ])
    .ok();
    let run = dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "in",
        "--out-dir",
        "two",
        "--jobs",
        "2",
        "--quiet",
    ]);
    run.ok();
    assert!(run.stderr().is_empty(), "--quiet: {}", run.stderr());
    for i in 0..6 {
        let (a, b) = (
            report(&dir.join(&format!("one/f{i}.json"))),
            report(&dir.join(&format!("two/f{i}.json"))),
        );
        for key in ["pose", "identity_weights", "expression_weights", "camera"] {
            assert_eq!(a[key], b[key], "f{i} {key}");
        }
    }
    dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "in",
        "--out-dir",
        "z",
        "--jobs",
        "0",
    ])
    .bad_input(&["--jobs 0"]);
}

#[test]
fn the_summary_gives_counts_pose_percentiles_and_dominant_expressions() {
    let dir = Dir::new();
    for (i, f) in synthetic_faces(5).iter().enumerate() {
        dir.write(&format!("in/f{i}.json"), json_points(f));
    }
    dir.write("in/bad.json", "[[1, 2]]");
    let run = dir.kfm(&["fit", "-t", TEMPLATE, "-l", "in", "--out-dir", "out"]);
    assert_eq!(run.code(), 1);
    let err = run.stderr();
    assert!(
        err.contains("fitted 5 of 6 faces into out, 1 failed"),
        "{err}"
    );
    assert!(err.contains("bad.json"), "{err}");
    let pose = err
        .lines()
        .find(|l| l.contains("pose (median, p10 to p90)"))
        .expect("pose line");
    for axis in ["yaw", "pitch", "roll"] {
        assert!(pose.contains(axis), "{pose}");
    }
    let dominant = err
        .lines()
        .find(|l| l.contains("dominant expressions"))
        .expect("expression line");
    // The counts of the dominant expressions add up to the faces fitted.
    let total: usize = dominant
        .split(": ")
        .nth(2)
        .expect("list")
        .split(", ")
        .filter_map(|e| e.rsplit(' ').next()?.parse::<usize>().ok())
        .sum();
    assert_eq!(total, 5, "{dominant}");
    // No byte units, no ETA in a log.
    assert!(
        !err.contains("eta") && !err.contains("MiB") && !err.contains("KiB"),
        "{err}"
    );
}

/// `examples/` holds `astronaut.json` and `astronaut.pts`: both go through,
/// named after their whole file names, with their photo found by stem, and
/// the summary says so. Equal whole names still refuse to overwrite.
#[test]
fn files_that_share_a_stem_are_named_after_the_whole_name() {
    let dir = Dir::new();
    let examples = repo_root().join("examples");
    for name in ["astronaut.json", "astronaut.pts", "astronaut.png"] {
        dir.write(
            &format!("lm/{name}"),
            std::fs::read(examples.join(name)).expect("example"),
        );
    }
    dir.write(
        "photos/astronaut.png",
        std::fs::read(examples.join("astronaut.png")).unwrap(),
    );
    let run = dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "lm",
        "--out-dir",
        "out",
        "--images",
        "photos",
    ]);
    run.ok();
    let mut written: Vec<String> = std::fs::read_dir(dir.join("out"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    written.sort();
    assert_eq!(
        written,
        [
            "astronaut.json.glb",
            "astronaut.json.json",
            "astronaut.pts.glb",
            "astronaut.pts.json"
        ]
    );
    assert!(
        run.stderr().contains("2 files share a stem") && run.stderr().contains("astronaut.pts"),
        "{}",
        run.stderr()
    );
    for name in ["astronaut.json", "astronaut.pts"] {
        let glb = crate::util::read_glb(&dir.join(&format!("out/{name}.glb")));
        assert_eq!(
            glb.doc.images().count(),
            1,
            "{name}: textured from astronaut.png"
        );
    }
    // a/x.json and b/x.json cannot be told apart by name: one fails, loudly.
    let landmarks = std::fs::read(examples.join("astronaut.json")).unwrap();
    dir.write("a/x.json", &landmarks);
    dir.write("b/x.json", &landmarks);
    let run = dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "a/x.json",
        "b/x.json",
        "--out-dir",
        "o2",
    ]);
    assert_eq!(run.code(), 1, "{}", run.stderr());
    assert!(
        run.stderr().contains("would both write"),
        "{}",
        run.stderr()
    );
}
