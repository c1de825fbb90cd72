//! Rust errors → Python exceptions, with the Rust message.
//!
//! Bad input (points, options, a template spec or file that names nothing
//! usable) is `ValueError`; a file that cannot be read or written is
//! `OSError` (`FileNotFoundError`, `PermissionError` where Python would
//! raise those); anything else (a failed download, a damaged cache) is
//! `RuntimeError`.

use kfm::template::TemplateError;
use pyo3::PyErr;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};

/// A fit error: every variant is about the input or the options.
pub(crate) fn fit_error(e: kfm::FitError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A template error, naming the spec unless the message already does.
pub(crate) fn template_error(spec: &str, e: TemplateError) -> PyErr {
    let message = e.to_string();
    let message = if message.contains(spec) {
        message
    } else {
        format!("template {spec:?}: {message}")
    };
    match e {
        TemplateError::Spec { .. }
        | TemplateError::Missing { .. }
        | TemplateError::Synthetic(_)
        | TemplateError::LandmarkFile { .. }
        | TemplateError::MissingLandmarks { .. }
        | TemplateError::Obj { .. }
        | TemplateError::Topology { .. }
        | TemplateError::NotACache { .. } => PyValueError::new_err(message),
        TemplateError::File(ref io) if io.is_bad_input() => PyValueError::new_err(message),
        TemplateError::Io { .. } | TemplateError::File(_) => PyOSError::new_err(message),
        _ => PyRuntimeError::new_err(message),
    }
}

/// An error writing a fit's outputs: the file system's (`OSError`), or a
/// fit that cannot be regenerated (`ValueError`).
pub(crate) fn output_error(e: kfm::OutputError) -> PyErr {
    match e {
        kfm::OutputError::Regen(kfm::regen::RegenError::Write { .. }) => {
            PyOSError::new_err(e.to_string())
        }
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// An output the guard refused (it would replace an input, a file of the
/// template, a file in kfm's cache, or another output): `ValueError`, as
/// `kfm fit` exits 2 for it.
pub(crate) fn guard_error(e: kfm::io::IoError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// An error writing a mesh: the file system's (`OSError`), or a mesh that
/// cannot be encoded (`ValueError`).
pub(crate) fn write_error(e: kfm::regen::RegenError) -> PyErr {
    match e {
        kfm::regen::RegenError::Write { .. } => PyOSError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// A landmark file that cannot be read: `OSError` when the file system
/// failed, `ValueError` for its contents (or a path that is not a file).
pub(crate) fn input_error(e: kfm::dlm::InputError) -> PyErr {
    match &e {
        kfm::dlm::InputError::Io { source, .. } => os_error(source.kind(), e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// `OSError`, as the subclass Python raises for the same cause
/// (`FileNotFoundError`, `PermissionError`, `IsADirectoryError`).
pub(crate) fn os_error(kind: std::io::ErrorKind, message: String) -> PyErr {
    use pyo3::exceptions::{PyFileNotFoundError, PyIsADirectoryError, PyPermissionError};
    match kind {
        std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(message),
        std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(message),
        std::io::ErrorKind::IsADirectory => PyIsADirectoryError::new_err(message),
        _ => PyOSError::new_err(message),
    }
}

/// A photo that cannot be read (`Photo::open`): `OSError` (as the subclass
/// Python raises) when the file cannot be opened, `ValueError` when it is
/// not a regular file of at most the size limit, or not a PNG or JPEG that
/// decodes.
pub(crate) fn photo_error(path: &std::path::Path, e: kfm::regen::RegenError) -> PyErr {
    // `Photo::open` keeps the reason as text: the file system's error kind
    // comes from opening the file again.
    match std::fs::File::open(path) {
        Err(io) => os_error(io.kind(), e.to_string()),
        Ok(_) => PyValueError::new_err(e.to_string()),
    }
}
