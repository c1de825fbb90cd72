//! Getting the `anny==0.6.2` wheel: a given path, the cache, or `pip download`.
//!
//! The wheel is pinned by version and by sha256; nothing of it is committed.
//! A download goes into a private temporary directory under the cache and is
//! renamed into place, so two kfm processes fetching at once cannot leave a
//! half-written wheel where the other one looks.

use super::AnnyError;
use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The pip requirement of the wheel.
pub const REQUIREMENT: &str = "anny==0.6.2";
/// The file name pip saves it under.
pub const WHEEL_FILE: &str = "anny-0.6.2-py3-none-any.whl";
/// sha256 of the wheel (47 711 600 bytes), measured on the published file.
pub const WHEEL_SHA256: &str = "bad70bdc2be0dfa9880d60129c3a1339678f08f493184f637dc2825c3e27b8d2";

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
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .map_err(io)?;
    Ok(bytes)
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
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let tmp = dir.join(format!(".download-{}-{nanos}", std::process::id()));
    std::fs::create_dir_all(&tmp).map_err(io(&tmp))?;
    let result = run_pip(&tmp, dir).and_then(|()| {
        let got = tmp.join(WHEEL_FILE);
        std::fs::rename(&got, dir.join(WHEEL_FILE)).map_err(io(&got))
    });
    // Best effort: a leftover empty temporary directory is harmless.
    let _ = std::fs::remove_dir_all(&tmp);
    result
}

/// `python3 -m pip download … -d into`, falling back to `pip download …` when
/// python3 or its pip module is missing; errors name `dir`, the directory the
/// wheel was meant for (`into` is a temporary directory inside it).
fn run_pip(into: &Path, dir: &Path) -> Result<(), AnnyError> {
    let args = [
        "download",
        "--no-deps",
        "--disable-pip-version-check",
        REQUIREMENT,
        "-d",
    ];
    let attempts: [(&str, &[&str]); 2] = [("python3", &["-m", "pip"]), ("pip", &[])];
    let mut tried = Vec::new();
    for (program, prefix) in attempts {
        let out = Command::new(program)
            .args(prefix)
            .args(args)
            .arg(into)
            .output();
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
    fn a_missing_wheel_names_the_file() {
        let path = std::env::temp_dir().join("kfm-anny-no-such-dir/anny.whl");
        let err = obtain(Path::new("/nonexistent"), Some(&path)).unwrap_err();
        assert!(matches!(err, AnnyError::WheelUnreadable { .. }), "{err}");
        assert!(err.to_string().contains("kfm-anny-no-such-dir"));
    }
}
