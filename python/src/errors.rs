//! Rust errors as Python exceptions: a file that cannot be read is an `OSError`
//! (`FileNotFoundError` when it is missing), everything else a `ValueError` with the library's
//! own message (which names the field, the value and what is allowed).

use pgl_env::EnvError;
use pgl_planners::PlanError;
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};
use pyo3::PyErr;

/// An environment or file error.
pub fn env_err(e: &EnvError) -> PyErr {
    match e {
        EnvError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(e.to_string())
        }
        EnvError::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// A planner error.
pub fn plan_err(e: &PlanError) -> PyErr {
    PyValueError::new_err(e.to_string())
}
