//! Getting the `anny==0.6.2` wheel: a given path, the cache, or `pip download`.
//!
//! The wheel is pinned by version and by sha256; nothing of it is committed.
//! A download goes into a private temporary directory under the cache and is
//! renamed into place, so two kfm processes fetching at once cannot leave a
//! half-written wheel where the other one looks.
//!
//! pip runs isolated: `python3 -I -m pip` (no script directory or working
//! directory on `sys.path`, `PYTHON*` variables and the user site ignored), in
//! that private directory as its working directory, with `PYTHONPATH`,
//! `PYTHONHOME`, `PYTHONSTARTUP`, `PYTHONUSERBASE` and every `PIP_*` variable
//! removed except the network ones ([`PIP_NETWORK_VARIABLES`]: index, proxy,
//! certificates, timeouts — they only decide where the bytes come from, and
//! the sha256 pin checks those), and with `--only-binary :all:` so that no
//! package's build code can run. A `pip.py` or `pip/` in the user's folder is
//! never imported.

use super::AnnyError;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The pip requirement of the wheel.
pub const REQUIREMENT: &str = "anny==0.6.2";
/// The file name pip saves it under.
pub const WHEEL_FILE: &str = "anny-0.6.2-py3-none-any.whl";
/// sha256 of the wheel, measured on the published file.
pub const WHEEL_SHA256: &str = "bad70bdc2be0dfa9880d60129c3a1339678f08f493184f637dc2825c3e27b8d2";
/// Size of the wheel in bytes: no read of a wheel goes past it.
pub const WHEEL_BYTES: u64 = 47_711_600;

/// The `PIP_*` environment variables passed on to pip: network settings only.
pub const PIP_NETWORK_VARIABLES: &[&str] = &[
    "PIP_INDEX_URL",
    "PIP_EXTRA_INDEX_URL",
    "PIP_TRUSTED_HOST",
    "PIP_CERT",
    "PIP_CLIENT_CERT",
    "PIP_PROXY",
    "PIP_TIMEOUT",
    "PIP_DEFAULT_TIMEOUT",
    "PIP_RETRIES",
    "PIP_FIND_LINKS",
];

/// What to tell a user who has no wheel.
pub const HOW_TO_FETCH: &str = "fetch it by hand on a machine with network: \
`python3 -m pip download --no-deps anny==0.6.2 -d DIR`, then pass \
`--anny-wheel DIR/anny-0.6.2-py3-none-any.whl` (or set KFM_ANNY_WHEEL); \
or use another template: `--template synthetic:150x20` or a FaceWarehouse folder";

/// The wheel's bytes, checked: `wheel` if given, else the cached copy in
/// `cache_dir/wheels/`, else a fresh `pip download` into that directory.
///
/// Returns the path used and the bytes.
///
/// # Errors
/// [`AnnyError::WheelUnreadable`] when the wheel cannot be read,
/// [`AnnyError::Checksum`] when it is not the pinned wheel, and the errors of
/// the download ([`AnnyError::CacheIo`], [`AnnyError::DownloadFailed`],
/// [`AnnyError::PipUnavailable`]).
pub fn obtain(cache_dir: &Path, wheel: Option<&Path>) -> Result<(PathBuf, Vec<u8>), AnnyError> {
    if let Some(path) = wheel {
        let bytes = read(path)?;
        verify(path, &bytes)?;
        return Ok((path.to_path_buf(), bytes));
    }
    let dir = cache_dir.join("wheels");
    let cached = dir.join(WHEEL_FILE);
    if cached.is_file() {
        let bytes = read(&cached)?;
        // A bad cached copy (truncated, tampered) is replaced, not trusted.
        if sha256_hex(&bytes) == WHEEL_SHA256 {
            return Ok((cached, bytes));
        }
    }
    download(&dir)?;
    let bytes = read(&cached)?;
    verify(&cached, &bytes)?;
    Ok((cached, bytes))
}

/// Lower-case hex sha256 of `bytes`.
#[must_use]
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn read(path: &Path) -> Result<Vec<u8>, AnnyError> {
    let io = |source| AnnyError::WheelUnreadable {
        path: path.to_path_buf(),
        source,
    };
    // Bounded by the pinned size: `/dev/zero` or a huge file is refused
    // without reading it all; a smaller file fails the checksum.
    kfm_io::read_bounded(path, WHEEL_BYTES, "the anny wheel").map_err(|e| io(e.into_io()))
}

fn verify(path: &Path, bytes: &[u8]) -> Result<(), AnnyError> {
    let actual = sha256_hex(bytes);
    if actual == WHEEL_SHA256 {
        Ok(())
    } else {
        Err(AnnyError::Checksum {
            path: path.to_path_buf(),
            expected: WHEEL_SHA256,
            actual,
        })
    }
}

/// Runs `pip download` into a temporary directory inside `dir`, then renames
/// the wheel to `dir/WHEEL_FILE`.
fn download(dir: &Path) -> Result<(), AnnyError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| AnnyError::CacheIo { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    // Removed on drop (and by kfm's signal handler); a killed run's is removed
    // by the stale temp cleanup of the next one.
    let tmp = kfm_io::PrivateDir::new_in(dir).map_err(|e| AnnyError::CacheIo {
        path: dir.to_path_buf(),
        source: e.into_io(),
    })?;
    run_pip(tmp.path(), dir).and_then(|()| {
        let got = tmp.path().join(WHEEL_FILE);
        std::fs::rename(&got, dir.join(WHEEL_FILE)).map_err(|source| AnnyError::CacheIo {
            path: dir.join(WHEEL_FILE),
            source,
        })
    })
}

/// `program prefix… args…` isolated as the module docs say, run in `cwd`.
fn pip_command(program: &str, prefix: &[&str], args: &[&str], cwd: &Path) -> Command {
    let mut cmd = Command::new(program);
    cmd.args(prefix).args(args).current_dir(cwd);
    for var in [
        "PYTHONPATH",
        "PYTHONHOME",
        "PYTHONSTARTUP",
        "PYTHONUSERBASE",
    ] {
        cmd.env_remove(var);
    }
    for (key, _) in std::env::vars_os() {
        let Some(key) = key.to_str() else { continue };
        if key.starts_with("PIP_") && !PIP_NETWORK_VARIABLES.contains(&key) {
            cmd.env_remove(key);
        }
    }
    cmd
}

/// `python3 -m pip download … -d into`, falling back to `pip download …` when
/// python3 or its pip module is missing; errors name `dir`, the directory the
/// wheel was meant for (`into` is a temporary directory inside it).
fn run_pip(into: &Path, dir: &Path) -> Result<(), AnnyError> {
    let args = [
        "download",
        "--no-deps",
        "--only-binary",
        ":all:",
        "--disable-pip-version-check",
        REQUIREMENT,
        "-d",
    ];
    let attempts: [(&str, &[&str]); 2] = [("python3", &["-I", "-m", "pip"]), ("pip", &[])];
    let mut tried = Vec::new();
    for (program, prefix) in attempts {
        let out = pip_command(program, prefix, &args, into).arg(into).output();
        let line = format!("{program} {}", prefix.join(" ")).trim().to_string();
        match out {
            Err(e) => tried.push(format!("`{line}`: {e}")),
            Ok(o) if o.status.success() => return Ok(()),
            Ok(o) => {
                let stderr = String::from_utf8_lossy(&o.stderr);
                if stderr.contains("No module named pip") {
                    tried.push(format!("`{line}`: no pip module"));
                    continue;
                }
                let tail: Vec<&str> = stderr.lines().rev().take(6).collect();
                let tail: Vec<&str> = tail.into_iter().rev().collect();
                return Err(AnnyError::DownloadFailed {
                    dir: dir.to_path_buf(),
                    command: format!("{line} {} {}", args.join(" "), dir.display()),
                    stderr: tail.join("\n"),
                });
            }
        }
    }
    Err(AnnyError::PipUnavailable {
        tried: tried.join("; "),
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn sha256_of_known_input() {
        // FIPS 180-2 test vector.
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn a_wrong_wheel_is_rejected_with_its_path() {
        let dir = std::env::temp_dir().join(format!("kfm-anny-badwheel-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(WHEEL_FILE);
        std::fs::write(&path, b"not a wheel").unwrap();
        let err = obtain(&dir, Some(&path)).unwrap_err();
        assert!(matches!(err, AnnyError::Checksum { .. }), "{err}");
        assert!(err.to_string().contains(&path.display().to_string()));
        assert!(err.to_string().contains("pip download"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn pip_never_imports_a_pip_module_from_the_working_directory() {
        // A hostile folder: a `pip.py` that leaves a marker when imported.
        let hostile = std::env::temp_dir().join(format!("kfm-hostile-pip-{}", std::process::id()));
        std::fs::create_dir_all(&hostile).unwrap();
        let marker = hostile.join("MARKER");
        std::fs::write(
            hostile.join("pip.py"),
            format!(
                "open({:?}, 'w').write('ran')\n",
                marker.display().to_string()
            ),
        )
        .unwrap();
        let private = std::env::temp_dir().join(format!("kfm-private-pip-{}", std::process::id()));
        std::fs::create_dir_all(&private).unwrap();
        let mut cmd = pip_command("python3", &["-I", "-m", "pip"], &["--version"], &private);
        // The download runs in its private folder, never the user's.
        assert_eq!(cmd.get_current_dir(), Some(private.as_path()));
        // Even run from the hostile folder with it on PYTHONPATH, `-I` keeps
        // the folder off sys.path.
        cmd.current_dir(&hostile).env("PYTHONPATH", &hostile);
        match cmd.output() {
            Ok(_) => assert!(!marker.exists(), "pip.py in the working directory ran"),
            Err(e) => eprintln!(
                "WARNING: python3 not runnable ({e}); only the working directory was checked"
            ),
        }
        // Hijacking variables are removed (checked on a fresh command).
        let cmd = pip_command("python3", &["-I", "-m", "pip"], &[], &private);
        let removed: Vec<_> = cmd
            .get_envs()
            .filter(|(_, v)| v.is_none())
            .map(|(k, _)| k.to_string_lossy().into_owned())
            .collect();
        for var in [
            "PYTHONPATH",
            "PYTHONHOME",
            "PYTHONSTARTUP",
            "PYTHONUSERBASE",
        ] {
            assert!(removed.iter().any(|r| r == var), "{var} is passed on");
        }
        std::fs::remove_dir_all(&hostile).unwrap();
        std::fs::remove_dir_all(&private).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn a_wheel_that_is_a_device_or_fifo_is_refused_without_reading() {
        let dir = std::env::temp_dir().join(format!("kfm-anny-devwheel-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let zero = dir.join("zero.whl");
        let _ = std::fs::remove_file(&zero);
        std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
        let err = obtain(&dir, Some(&zero)).unwrap_err();
        assert!(matches!(err, AnnyError::WheelUnreadable { .. }), "{err}");
        assert!(err.to_string().contains("not a regular file"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_missing_wheel_names_the_file() {
        let path = std::env::temp_dir().join("kfm-anny-no-such-dir/anny.whl");
        let err = obtain(Path::new("/nonexistent"), Some(&path)).unwrap_err();
        assert!(matches!(err, AnnyError::WheelUnreadable { .. }), "{err}");
        assert!(err.to_string().contains("kfm-anny-no-such-dir"));
    }
}
