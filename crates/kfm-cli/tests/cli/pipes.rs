//! Pipes: `--landmarks -`, `--report -`, `--jsonl`, and a closed or full
//! standard output for every subcommand (a quiet non-zero exit, never a panic).

use crate::fit::{TEMPLATE, synthetic_faces};
use crate::util::{Dir, Run, json_points};
use serde_json::Value;

fn lines(out: &str) -> Vec<Value> {
    out.lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not a JSON line: {e}: {l}")))
        .collect()
}

#[test]
fn landmarks_from_stdin_give_one_report_line_without_a_mesh() {
    let dir = Dir::new();
    let face = json_points(&synthetic_faces(1)[0]);
    let run = dir.kfm_stdin(&["fit", "-t", TEMPLATE, "-l", "-"], face.as_bytes());
    let reports = lines(&run.ok());
    assert_eq!(reports.len(), 1);
    assert_eq!(reports[0]["input"], "-");
    assert!(reports[0]["pose"]["yaw_deg"].is_number());
    assert!(reports[0].get("mesh").is_none(), "no mesh without --out");
    assert!(dir.files().is_empty(), "{:?}", dir.files());
    // With --out, stdin is named by it.
    dir.kfm_stdin(
        &["fit", "-t", TEMPLATE, "-l", "-", "--out", "f.glb"],
        face.as_bytes(),
    )
    .ok();
    assert_eq!(dir.files(), ["f.glb", "f.json"]);
    // Bad input on stdin: exit 2, named <stdin>, nothing on stdout.
    dir.kfm_stdin(&["fit", "-t", TEMPLATE, "-l", "-"], b"[[1, 2], [3, 4]]")
        .bad_input(&["<stdin>", "68"]);
}

#[test]
fn a_stream_of_documents_gives_one_line_each_in_order_errors_included() {
    let dir = Dir::new();
    let faces = synthetic_faces(3);
    let mut stream = String::new();
    for f in &faces {
        stream.push_str(&json_points(f));
        stream.push('\n');
    }
    stream.push_str("[[1, 2]]\n");
    // A pretty-printed document in the stream too.
    stream.push_str(&serde_json::to_string_pretty(&faces[0].to_vec()).expect("json"));
    let run = dir.kfm_stdin(
        &["fit", "-t", TEMPLATE, "-l", "-", "--jsonl"],
        stream.as_bytes(),
    );
    assert_eq!(run.code(), 1, "{}", run.stderr());
    let reports = lines(&run.stdout());
    assert_eq!(reports.len(), 5, "{}", run.stdout());
    for (i, r) in reports.iter().enumerate() {
        assert_eq!(r["source"]["document"], i, "{r}");
    }
    assert!(
        reports[3]["error"]
            .as_str()
            .is_some_and(|e| e.contains("<stdin>:4")),
        "{}",
        reports[3]
    );
    assert_eq!(reports[4]["pose"], reports[0]["pose"]);
    assert!(
        run.stderr().contains("fitted 4 of 5 faces, 1 failed"),
        "{}",
        run.stderr()
    );
    // --out needs one document.
    let run = dir.kfm_stdin(
        &["fit", "-t", TEMPLATE, "-l", "-", "--out", "x.glb"],
        stream.as_bytes(),
    );
    assert!(
        run.stderr().contains("several documents"),
        "{}",
        run.stderr()
    );
}

#[test]
fn report_dash_writes_the_report_to_stdout_and_the_mesh_to_its_file() {
    let dir = Dir::new();
    dir.write("in.json", json_points(&synthetic_faces(1)[0]));
    let run = dir.kfm(&[
        "fit", "-t", TEMPLATE, "-l", "in.json", "--out", "f.glb", "--report", "-",
    ]);
    let reports = lines(&run.ok());
    assert_eq!(reports.len(), 1, "stdout holds the report only");
    assert_eq!(reports[0]["mesh"], "f.glb");
    assert_eq!(dir.files(), ["f.glb", "in.json"]);
    // The caption went to stderr.
    assert!(
        run.stderr().contains("f.glb: Kendall error"),
        "{}",
        run.stderr()
    );
}

#[test]
fn jsonl_to_a_file_for_a_batch_parses_line_by_line() {
    let dir = Dir::new();
    for (i, f) in synthetic_faces(4).iter().enumerate() {
        dir.write(&format!("in/f{i}.json"), json_points(f));
    }
    dir.write("in/bad.json", "[1, 2, 3]");
    let run = dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "in",
        "--jsonl",
        "all.jsonl",
        "-q",
    ]);
    assert_eq!(run.code(), 1, "{}", run.stderr());
    assert!(run.stdout().is_empty());
    let text = std::fs::read_to_string(dir.join("all.jsonl")).expect("all.jsonl");
    let reports = lines(&text);
    assert_eq!(reports.len(), 5);
    // Sorted input order: bad.json first, then f0..f3.
    assert!(reports[0]["error"].is_string(), "{}", reports[0]);
    for (i, r) in reports[1..].iter().enumerate() {
        assert_eq!(r["input"], format!("in/f{i}.json"));
        assert!(r["identity_weights"].is_array());
    }
    // With --out-dir, the meshes go there and the reports to the lines.
    let run = dir.kfm(&[
        "fit",
        "-t",
        TEMPLATE,
        "-l",
        "in/f0.json",
        "in/f1.json",
        "--out-dir",
        "out",
        "--jsonl",
    ]);
    let reports = lines(&run.ok());
    assert_eq!(reports.len(), 2);
    assert_eq!(reports[1]["mesh"], "out/f1.glb");
    assert!(dir.join("out/f1.glb").exists() && !dir.join("out/f1.json").exists());
}

/// A closed stdout ends with 141 and nothing on stderr; a full one with 1
/// and a message naming standard output; never a panic (101).
#[track_caller]
fn assert_quiet_end(closed: &Run, full: &Run) {
    for run in [closed, full] {
        assert_ne!(run.code(), 101, "panicked: {}", run.stderr());
        assert!(!run.stderr().contains("panicked"), "{}", run.stderr());
    }
    assert_eq!(closed.code(), 141, "{}", closed.stderr());
    // Nothing but the plain progress lines a template build prints when it
    // takes over a second (a loaded machine): no message, no caption.
    let stderr = closed.stderr();
    let unexpected = stderr.lines().filter(|l| !is_progress_line(l)).count();
    assert_eq!(unexpected, 0, "{stderr}");
    assert_eq!(full.code(), 1, "{}", full.stderr());
    assert!(
        full.stderr().contains("standard output"),
        "{}",
        full.stderr()
    );
}

/// `kfm: <stage>: NN% (…)` or `kfm: <stage>: done (… s)` (crates/kfm-cli/src/progress.rs).
fn is_progress_line(line: &str) -> bool {
    let Some(rest) = line.strip_prefix("kfm: ") else {
        return false;
    };
    let Some((_, tail)) = rest.rsplit_once(": ") else {
        return false;
    };
    let percent = tail
        .split_once("% (")
        .is_some_and(|(n, _)| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()));
    percent || (tail.starts_with("done (") && tail.ends_with(" s)"))
}

fn both(dir: &Dir, args: &[&str]) -> (Run, Run) {
    (dir.kfm_closed_stdout(args), dir.kfm_full_stdout(args))
}

#[test]
fn a_closed_or_full_stdout_never_panics_fit() {
    let dir = Dir::new();
    dir.write("in.json", json_points(&synthetic_faces(1)[0]));
    for args in [
        &["fit", "-t", TEMPLATE, "-l", "in.json"][..],
        &["fit", "-t", TEMPLATE, "-l", "in.json", "--out", "f.glb"][..],
        &[
            "fit", "-t", TEMPLATE, "-l", "in.json", "--out", "g.glb", "--report", "-",
        ][..],
    ] {
        let (closed, full) = both(&dir, args);
        assert_quiet_end(&closed, &full);
    }
}

#[test]
fn a_closed_or_full_stdout_never_panics_distance() {
    let dir = Dir::new();
    dir.write("a.json", "[[0,0],[1,0],[0,1]]");
    dir.write("b.json", "[[0,0],[2,0],[0,1]]");
    let (closed, full) = both(&dir, &["distance", "a.json", "b.json"]);
    assert_quiet_end(&closed, &full);
}

#[test]
fn a_closed_or_full_stdout_never_panics_template_info_prepare_export() {
    let dir = Dir::new();
    for args in [
        &["template", "info", "-t", TEMPLATE][..],
        &["template", "info", "-t", TEMPLATE, "--json"][..],
        &["template", "prepare", "-t", TEMPLATE][..],
    ] {
        let (closed, full) = both(&dir, args);
        assert_quiet_end(&closed, &full);
    }
    // export prints nothing on stdout: it succeeds with any stdout.
    let (closed, full) = both(
        &dir,
        &["template", "export", "-t", TEMPLATE, "--out", "t.glb"],
    );
    for run in [closed, full] {
        assert_eq!(run.code(), 0, "{}", run.stderr());
    }
    assert!(dir.join("t.glb").exists());
}

#[test]
fn a_closed_or_full_stdout_never_panics_eval_synthetic() {
    let dir = Dir::new();
    let args = [
        "eval",
        "synthetic",
        "--faces",
        "2",
        "--identities",
        "6",
        "--held-out",
        "2",
        "--vertices",
        "200",
    ];
    let (closed, full) = both(&dir, &args);
    assert_quiet_end(&closed, &full);
    let mut json = args.to_vec();
    json.push("--json");
    let (closed, full) = both(&dir, &json);
    assert_quiet_end(&closed, &full);
}

#[test]
fn a_closed_or_full_stdout_never_panics_help_and_version() {
    let dir = Dir::new();
    for args in [&["--help"][..], &["--version"][..], &["fit", "--help"][..]] {
        let (closed, full) = both(&dir, args);
        assert_quiet_end(&closed, &full);
    }
}
