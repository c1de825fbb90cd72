//! kfm-io: atomic writes, special files, commits, bounded reads, guards,
//! locks and stale temp cleanup.
#![allow(clippy::unwrap_used)]

use kfm_io::{
    Durability, IoError, LockFile, OutputGuard, Transaction, clean_stale_temps, file_key,
    read_bounded, read_exact_size, write_atomically, write_bytes_atomically,
};
use std::io::Read;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

fn names(dir: &Path) -> Vec<String> {
    let mut n: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    n.sort();
    n
}

fn mkfifo(path: &Path) {
    let status = Command::new("mkfifo")
        .arg(path)
        .status()
        .expect("run mkfifo");
    assert!(status.success(), "mkfifo {}", path.display());
}

#[test]
fn complete_files_or_nothing_and_no_temp_left() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.bin");
    for durability in [Durability::Sync, Durability::NoSync] {
        write_atomically(&path, durability, |w| {
            for _ in 0..1000 {
                w.write_all(b"0123456789")?;
            }
            Ok(())
        })
        .unwrap();
        assert_eq!(std::fs::read(&path).unwrap().len(), 10_000);
    }
    let e = write_atomically(&path, Durability::Sync, |w| {
        w.write_all(b"partial")?;
        Err(std::io::Error::other("the encoder failed"))
    })
    .unwrap_err();
    assert_eq!(std::fs::read(&path).unwrap().len(), 10_000, "old file kept");
    assert!(matches!(&e, IoError::Write { path: p, .. } if p == &path));
    // Messages name the output, never the temporary file.
    assert!(!e.to_string().contains(".kfm-"), "{e}");
    assert_eq!(names(dir.path()), ["out.bin"]);
    // Also when the temporary file cannot even be created.
    let missing = dir.path().join("missing/out.bin");
    let e = write_atomically(&missing, Durability::Sync, |w| w.write_all(b"x")).unwrap_err();
    assert!(!e.to_string().contains(".kfm-"), "{e}");
    assert!(e.to_string().contains("missing/out.bin"), "{e}");
    let e = kfm_io::PrivateDir::new_in(&dir.path().join("missing")).unwrap_err();
    assert!(!e.to_string().contains(".kfm-"), "{e}");
}

#[test]
fn names_up_to_the_file_system_limit_work() {
    // The temporary name is short, so a 255-byte name (ext4's limit) works;
    // it failed from 244 bytes on when the temp name added 12 bytes to it.
    let dir = tempfile::tempdir().unwrap();
    for len in [243, 244, 250, 255] {
        let name = format!("{}.glb", "n".repeat(len - 4));
        let path = dir.path().join(&name);
        write_bytes_atomically(&path, Durability::NoSync, b"ok").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"ok", "{len} bytes");
    }
}

#[cfg(unix)]
#[test]
fn a_replaced_file_keeps_its_permissions() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    for mode in [0o444, 0o600, 0o664, 0o755] {
        let path = dir.path().join(format!("f{mode:o}"));
        std::fs::write(&path, b"old").unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)).unwrap();
        write_bytes_atomically(&path, Durability::NoSync, b"new").unwrap();
        let got = std::fs::metadata(&path).unwrap().permissions().mode() & 0o7777;
        assert_eq!(got, mode, "mode {mode:o} came back {got:o}");
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
    }
    // A new file gets 0666 less the umask, not the temp file's 0600.
    let path = dir.path().join("fresh");
    write_bytes_atomically(&path, Durability::NoSync, b"x").unwrap();
    let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
    assert_ne!(mode, 0o600);
}

#[cfg(unix)]
#[test]
fn a_fifo_is_written_in_place_never_replaced() {
    use std::os::unix::fs::FileTypeExt;
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("pipe");
    mkfifo(&fifo);
    let link = dir.path().join("stdout-like");
    std::os::unix::fs::symlink(&fifo, &link).unwrap();
    for (target, durability) in [(&fifo, Durability::Sync), (&link, Durability::NoSync)] {
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || {
                let mut s = String::new();
                std::fs::File::open(&fifo)
                    .unwrap()
                    .read_to_string(&mut s)
                    .unwrap();
                s
            })
        };
        write_bytes_atomically(target, durability, b"through the pipe").unwrap();
        assert_eq!(reader.join().unwrap(), "through the pipe");
    }
    assert!(
        std::fs::symlink_metadata(&fifo)
            .unwrap()
            .file_type()
            .is_fifo()
    );
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(names(dir.path()), ["pipe", "stdout-like"]);
}

#[cfg(unix)]
#[test]
fn a_character_device_is_written_in_place_never_replaced() {
    use std::os::unix::fs::FileTypeExt;
    let dir = tempfile::tempdir().unwrap();
    // A device node of our own (1, 3 is the null device) in the temp folder:
    // needs root and CAP_MKNOD. Never the system's /dev entries themselves.
    let node = dir.path().join("null");
    let made = Command::new("mknod")
        .arg(&node)
        .args(["c", "1", "3"])
        .output()
        .is_ok_and(|o| o.status.success());
    let mut targets = Vec::new();
    if made {
        targets.push(node.clone());
    } else {
        eprintln!(
            "WARNING: a_character_device_is_written_in_place_never_replaced: cannot mknod a \
             character device in a temp folder (not root or no CAP_MKNOD); checking only the \
             symlink to the null device"
        );
    }
    // A `/dev/stdout`-like symlink in the temp folder to the null device.
    let link = dir.path().join("devnull-link");
    std::os::unix::fs::symlink("/dev/null", &link).unwrap();
    targets.push(link.clone());
    for t in &targets {
        for durability in [Durability::Sync, Durability::NoSync] {
            write_bytes_atomically(t, durability, b"discarded").unwrap();
            let mut tx = Transaction::new(durability);
            tx.stage_bytes(t, b"also discarded").unwrap();
            tx.commit().unwrap();
        }
    }
    if made {
        assert!(
            std::fs::symlink_metadata(&node)
                .unwrap()
                .file_type()
                .is_char_device()
        );
    }
    let meta = std::fs::symlink_metadata(&link).unwrap();
    assert!(meta.file_type().is_symlink(), "the link was replaced");
    assert!(
        std::fs::metadata(&link)
            .unwrap()
            .file_type()
            .is_char_device()
    );
    assert!(names(dir.path()).iter().all(|n| !n.starts_with(".kfm-")));
}

#[test]
fn a_directory_at_the_path_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("face.obj");
    std::fs::create_dir(&sub).unwrap();
    let e = write_bytes_atomically(&sub, Durability::NoSync, b"x").unwrap_err();
    assert!(
        matches!(
            e,
            IoError::Unwritable {
                kind: "a directory",
                ..
            }
        ),
        "{e}"
    );
    assert!(sub.is_dir());
    assert_eq!(names(dir.path()), ["face.obj"]);
}

#[test]
fn a_symlink_to_a_regular_file_is_replaced_not_followed() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("target");
    std::fs::write(&target, b"target").unwrap();
    let link = dir.path().join("link");
    #[cfg(unix)]
    std::os::unix::fs::symlink(&target, &link).unwrap();
    #[cfg(unix)]
    {
        write_bytes_atomically(&link, Durability::NoSync, b"new").unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"target");
        assert!(!std::fs::symlink_metadata(&link).unwrap().is_symlink());
    }
}

#[test]
fn a_failed_commit_restores_every_replaced_file() {
    let dir = tempfile::tempdir().unwrap();
    let keep = dir.path().join("keep.glb");
    std::fs::write(&keep, b"OLD").unwrap();
    let other = dir.path().join("other.json");
    std::fs::write(&other, b"OLD REPORT").unwrap();
    let fresh = dir.path().join("fresh.png");
    // The last output's directory vanishes between staging and commit.
    let doomed_dir = dir.path().join("gone");
    std::fs::create_dir(&doomed_dir).unwrap();
    let doomed = doomed_dir.join("r.json");
    let mut tx = Transaction::new(Durability::Sync);
    tx.stage_bytes(&keep, b"NEW").unwrap();
    tx.stage_bytes(&other, b"NEW REPORT").unwrap();
    tx.stage_bytes(&fresh, b"NEW PNG").unwrap();
    tx.stage_bytes(&doomed, b"x").unwrap();
    // Staging changed nothing yet.
    assert_eq!(std::fs::read(&keep).unwrap(), b"OLD");
    std::fs::remove_dir_all(&doomed_dir).unwrap();
    let e = tx.commit().unwrap_err();
    assert_eq!(e.path(), doomed);
    assert_eq!(std::fs::read(&keep).unwrap(), b"OLD");
    assert_eq!(std::fs::read(&other).unwrap(), b"OLD REPORT");
    assert!(!fresh.exists());
    assert_eq!(names(dir.path()), ["keep.glb", "other.json"]);
}

#[test]
fn a_commit_puts_every_file_in_place_and_a_dropped_one_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    std::fs::write(&a, b"old").unwrap();
    let mut tx = Transaction::new(Durability::NoSync);
    tx.stage_bytes(&a, b"A").unwrap();
    tx.stage(&b, |w| w.write_all(b"B")).unwrap();
    assert!(tx.stage_bytes(&a, b"again").is_err(), "staged twice");
    assert_eq!(tx.commit().unwrap(), [a.clone(), b.clone()]);
    assert_eq!(std::fs::read(&a).unwrap(), b"A");
    assert_eq!(std::fs::read(&b).unwrap(), b"B");
    let mut tx = Transaction::new(Durability::NoSync);
    tx.stage_bytes(&a, b"never").unwrap();
    drop(tx);
    assert_eq!(std::fs::read(&a).unwrap(), b"A");
    assert_eq!(names(dir.path()), ["a", "b"]);
}

#[cfg(unix)]
#[test]
fn bounded_reads_refuse_fifos_devices_and_large_files_without_blocking() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("fifo");
    mkfifo(&fifo);
    // Would block forever if it were opened.
    let e = read_bounded(&fifo, 100, "a test file").unwrap_err();
    assert!(matches!(e, IoError::NotAFile { kind: "a FIFO", .. }), "{e}");
    let link = dir.path().join("zero");
    std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
    let e = read_bounded(&link, 100, "a test file").unwrap_err();
    assert!(matches!(e, IoError::NotAFile { .. }), "{e}");
    assert!(matches!(
        read_bounded(dir.path(), 100, "a test file").unwrap_err(),
        IoError::NotAFile {
            kind: "a directory",
            ..
        }
    ));
    let big = dir.path().join("big");
    std::fs::write(&big, vec![0u8; 101]).unwrap();
    let e = read_bounded(&big, 100, "a test file").unwrap_err();
    assert!(
        e.to_string().contains("101 bytes") && e.to_string().contains("100"),
        "{e}"
    );
    assert_eq!(read_bounded(&big, 101, "x").unwrap().len(), 101);
    assert!(matches!(
        read_exact_size(&big, 100, "x").unwrap_err(),
        IoError::WrongSize {
            size: 101,
            expected: 100,
            ..
        }
    ));
    assert_eq!(read_exact_size(&big, 101, "x").unwrap().len(), 101);
}

#[test]
fn the_guard_compares_canonical_parents_and_names() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("sub")).unwrap();
    std::fs::write(d.join("in.json"), b"{}").unwrap();
    let mut g = OutputGuard::new("rename one");
    g.input(&d.join("in.json"));
    g.output(&d.join("z.glb")).unwrap();
    // `sub/../z.glb` is z.glb.
    let e = g.output(&d.join("sub/../z.glb")).unwrap_err();
    assert!(matches!(e, IoError::SameOutput { .. }), "{e}");
    assert!(e.to_string().contains("rename one"));
    assert!(g.output(&d.join("./sub/../in.json")).is_err());
    #[cfg(unix)]
    {
        // Through a directory symlink.
        std::os::unix::fs::symlink(d, d.join("sub/up")).unwrap();
        let e = g.output(&d.join("sub/up/z.glb")).unwrap_err();
        assert!(matches!(e, IoError::SameOutput { .. }), "{e}");
        let e = g.output(&d.join("sub/up/in.json")).unwrap_err();
        assert!(matches!(e, IoError::OverwritesInput { .. }), "{e}");
        // An input reached through a file symlink is protected under both names.
        std::os::unix::fs::symlink(d.join("in.json"), d.join("alias.json")).unwrap();
        let mut g = OutputGuard::new("x");
        g.input(&d.join("alias.json"));
        assert!(g.output(&d.join("in.json")).is_err());
        assert!(g.output(&d.join("alias.json")).is_err());
    }
    assert_eq!(file_key(&d.join("sub/../a")), file_key(&d.join("a")));
    assert_ne!(file_key(&d.join("a")), file_key(&d.join("b")));
}

#[cfg(unix)]
#[test]
fn the_guard_compares_devices_and_inodes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("in.json"), b"{}").unwrap();
    // A second name of the input that no path comparison can see through.
    std::fs::hard_link(d.join("in.json"), d.join("link.json")).unwrap();
    let mut g = OutputGuard::new("rename one");
    g.input(&d.join("in.json"));
    let e = g.output(&d.join("link.json")).unwrap_err();
    assert!(matches!(e, IoError::OverwritesInput { .. }), "{e}");
    // Two outputs that are one existing file.
    std::fs::write(d.join("out.glb"), b"old").unwrap();
    std::fs::hard_link(d.join("out.glb"), d.join("out2.glb")).unwrap();
    g.output(&d.join("out.glb")).unwrap();
    let e = g.output(&d.join("out2.glb")).unwrap_err();
    assert!(matches!(e, IoError::SameOutput { .. }), "{e}");
    // A symlink output is replaced, not written through: its target is safe.
    std::os::unix::fs::symlink(d.join("in.json"), d.join("alias.glb")).unwrap();
    let mut g = OutputGuard::new("x");
    g.input(&d.join("out.glb"));
    g.output(&d.join("alias.glb")).unwrap();
}

/// A bind mount shows one directory under two canonical paths; only the
/// device and inode say that `mnt/p.json` is `real/p.json`. Needs the right
/// to mount (root in a container); elsewhere it says so on the real stderr
/// (the hard-link test above checks the same comparison).
#[cfg(target_os = "linux")]
#[test]
fn the_guard_sees_through_a_bind_mount() {
    let dir = tempfile::tempdir().unwrap();
    let (real, mnt) = (dir.path().join("real"), dir.path().join("mnt"));
    std::fs::create_dir(&real).unwrap();
    std::fs::create_dir(&mnt).unwrap();
    std::fs::write(real.join("p.json"), b"{}").unwrap();
    let mounted = std::process::Command::new("mount")
        .arg("--bind")
        .arg(&real)
        .arg(&mnt)
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        use std::io::Write;
        let _ = writeln!(
            std::io::stderr(),
            "kfm tests: SKIPPED: the guard through a bind mount: `mount --bind` is not allowed here"
        );
        return;
    }
    let mut g = OutputGuard::new("rename one");
    g.input(&real.join("p.json"));
    let refused = g.output(&mnt.join("p.json"));
    let _ = std::process::Command::new("umount").arg(&mnt).status();
    let e = refused.unwrap_err();
    assert!(matches!(e, IoError::OverwritesInput { .. }), "{e}");
}

#[test]
fn the_guard_keeps_outputs_out_of_protected_directories() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cache = d.join("cache");
    std::fs::create_dir_all(cache.join("templates")).unwrap();
    let mut g = OutputGuard::new("write elsewhere");
    g.protect_dir(&cache.join("templates"))
        .protect_dir(&cache.join("wheels"));
    for refused in [
        cache.join("templates/default-0123.kfmt"),
        cache.join("templates/bilinear-0123.kfmb"),
        d.join("cache/templates/../templates/new.glb"),
        // Not there yet: protected by its lexical path.
        cache.join("wheels/anny.whl"),
    ] {
        let e = g.output(&refused).unwrap_err();
        assert!(matches!(e, IoError::InProtectedDir { .. }), "{e}");
        assert!(e.is_bad_input());
        assert!(e.to_string().contains("write elsewhere"), "{e}");
    }
    g.output(&cache.join("beside-templates.glb")).unwrap();
    g.output(&d.join("templates.glb")).unwrap();
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(cache.join("templates"), d.join("t")).unwrap();
        assert!(g.output(&d.join("t/x.glb")).is_err());
    }
}

#[test]
fn stale_temps_are_removed_unless_young_locked_or_not_ours() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join(".kfm-abc123.tmp"), b"stale").unwrap();
    std::fs::write(d.join(".kfm-template-XyZ.tmp"), b"stale old name").unwrap();
    std::fs::create_dir(d.join(".download-77-123")).unwrap();
    std::fs::write(d.join(".kfm-notes.txt"), b"the user's").unwrap();
    std::fs::write(d.join("face.glb.tmp"), b"the user's").unwrap();
    // A live writer's temp file: locked.
    let mut tx = Transaction::new(Durability::NoSync);
    tx.stage_bytes(&d.join("live.glb"), b"in progress").unwrap();
    // Young files are kept whatever their lock says.
    assert_eq!(clean_stale_temps(d, Duration::from_secs(3600)), 0);
    assert_eq!(clean_stale_temps(d, Duration::ZERO), 3);
    let left = names(d);
    assert_eq!(left.len(), 3, "{left:?}");
    assert!(left.contains(&".kfm-notes.txt".to_owned()));
    assert!(left.contains(&"face.glb.tmp".to_owned()));
    tx.commit().unwrap();
    assert_eq!(std::fs::read(d.join("live.glb")).unwrap(), b"in progress");
}

/// A lock file replaced by a symlink (planted in a cache directory another
/// user can write) is refused, and what it points to is neither created nor
/// touched; a FIFO in its place is refused without blocking.
#[cfg(unix)]
#[test]
fn a_lock_file_is_never_followed_through_a_symlink() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::os::unix::fs::symlink(d.join("elsewhere"), d.join("x.lock")).unwrap();
    let e = LockFile::acquire(&d.join("x.lock")).unwrap_err();
    assert!(matches!(e, IoError::Lock { .. }), "{e}");
    assert!(e.to_string().contains("symbolic link"), "{e}");
    assert!(!d.join("elsewhere").exists());
    std::fs::write(d.join("precious"), b"keep").unwrap();
    std::os::unix::fs::symlink(d.join("precious"), d.join("y.lock")).unwrap();
    assert!(LockFile::try_acquire(&d.join("y.lock")).is_err());
    assert_eq!(std::fs::read(d.join("precious")).unwrap(), b"keep");
    let fifo = d.join("z.lock");
    assert!(
        std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let e = LockFile::acquire(&fifo).unwrap_err();
    assert!(matches!(e, IoError::Lock { .. }), "{e}");
}

#[test]
fn a_lock_file_excludes_a_second_holder_until_dropped() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.lock");
    let held = LockFile::acquire(&path).unwrap();
    // flock locks are per open file: a second open in this process conflicts too.
    assert!(LockFile::try_acquire(&path).unwrap().is_none());
    drop(held);
    assert!(LockFile::try_acquire(&path).unwrap().is_some());
    assert!(LockFile::acquire(&dir.path().join("no/such/dir.lock")).is_err());
}
