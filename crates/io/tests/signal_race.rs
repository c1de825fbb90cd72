//! A signal's cleanup ([`kfm_io::remove_live_temps`]) against writers that
//! keep creating temporary files on other threads: nothing may be left.
//!
//! The cleanup closes the process's writing for good, so each round runs in a
//! child process: this test binary again, told by an environment variable
//! to be the child.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use kfm_io::{Durability, TEMP_PREFIX, TEMP_SUFFIX, remove_live_temps, write_atomically};
use std::path::Path;
use std::process::Command;
use std::time::Duration;

const CHILD: &str = "KFM_IO_SIGNAL_RACE_DIR";

/// The child: writers on 3 threads, then the cleanup a signal handler runs,
/// then, as the handler does, a short pause (printing its message) and exit.
fn child(dir: &Path) -> ! {
    for t in 0..3 {
        let dir = dir.to_path_buf();
        std::thread::spawn(move || {
            for k in 0.. {
                let _ =
                    write_atomically(&dir.join(format!("{t}-{k}.bin")), Durability::NoSync, |w| {
                        std::thread::sleep(Duration::from_micros(200));
                        w.write_all(b"data")
                    });
            }
        });
    }
    std::thread::sleep(Duration::from_millis(20));
    remove_live_temps();
    std::thread::sleep(Duration::from_millis(20));
    std::process::exit(0);
}

fn temps(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.unwrap().file_name().into_string().ok())
        .filter(|n| n.starts_with(TEMP_PREFIX) && n.ends_with(TEMP_SUFFIX))
        .collect()
}

#[test]
fn no_temporary_file_outlives_the_signal_cleanup() {
    if let Some(dir) = std::env::var_os(CHILD) {
        child(Path::new(&dir));
    }
    for round in 0..8 {
        let dir = tempfile::tempdir().unwrap();
        let status = Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "no_temporary_file_outlives_the_signal_cleanup",
                "--nocapture",
            ])
            .env(CHILD, dir.path())
            .status()
            .unwrap();
        assert!(
            status.success(),
            "round {round}: the child failed: {status}"
        );
        let left = temps(dir.path());
        assert!(left.is_empty(), "round {round}: left behind: {left:?}");
    }
}
