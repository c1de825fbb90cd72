//! The atomic writer: complete files or nothing, errors that name the path.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests and examples may unwrap
use regen::{Durability, RegenError, write_atomically, write_atomically_with};
use std::io;

fn entries(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn writes_the_whole_file_and_replaces_an_old_one() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.txt");
    std::fs::write(&path, b"old contents that are longer").unwrap();
    for durability in [Durability::Sync, Durability::NoSync] {
        write_atomically_with(&path, durability, |w| {
            for k in 0..10_000 {
                write!(w, "{k} ")?;
            }
            Ok(())
        })
        .unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("0 1 2 ") && text.ends_with("9999 "));
        assert_eq!(
            entries(dir.path()),
            ["out.txt"],
            "no temporary file is left"
        );
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&path).unwrap().permissions().mode();
        assert_ne!(
            mode & 0o044,
            0,
            "outputs are readable by others like any created file (umask allowing)"
        );
    }
}

#[test]
fn a_failing_writer_leaves_nothing_and_keeps_the_old_file() {
    let dir = tempfile::tempdir().unwrap();
    let fresh = dir.path().join("fresh.glb");
    let e = write_atomically(&fresh, |w| {
        w.write_all(&[7; 100_000])?;
        Err(io::Error::other("disk on fire"))
    })
    .unwrap_err();
    assert!(matches!(&e, RegenError::Write { path, .. } if path == &fresh));
    assert!(
        e.to_string().contains("fresh.glb") && e.to_string().contains("disk on fire"),
        "{e}"
    );
    assert!(entries(dir.path()).is_empty(), "{:?}", entries(dir.path()));

    let old = dir.path().join("old.json");
    std::fs::write(&old, b"{}").unwrap();
    assert!(
        write_atomically(&old, |w| {
            w.write_all(b"{\"partial\": ")?;
            Err(io::Error::other("stop"))
        })
        .is_err()
    );
    assert_eq!(std::fs::read(&old).unwrap(), b"{}");
    assert_eq!(entries(dir.path()), ["old.json"]);
}

#[test]
fn unwritable_destinations_are_errors_naming_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no/such/dir/face.glb");
    let e = write_atomically(&missing, |w| w.write_all(b"x")).unwrap_err();
    assert!(e.to_string().contains("no/such/dir/face.glb"), "{e}");
    // A directory in the way of the rename.
    let blocker = dir.path().join("taken");
    std::fs::create_dir(&blocker).unwrap();
    std::fs::write(blocker.join("inside"), b"x").unwrap();
    let e = write_atomically(&blocker, |w| w.write_all(b"x")).unwrap_err();
    assert!(e.to_string().contains("taken"), "{e}");
    assert_eq!(entries(dir.path()), ["taken"]);
    // A path without a file name.
    assert!(write_atomically(std::path::Path::new("/"), |w| w.write_all(b"x")).is_err());
}
