//! Errors of the sweep crate: each names the file, the field or run, the value and what is
//! allowed, in one line.

use std::path::{Path, PathBuf};

/// Everything that can go wrong while reading a sweep, preparing its directory or running it.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The sweep file is not valid TOML or has unknown keys.
    #[error("invalid sweep file {path}: {message}")]
    Parse {
        /// The sweep file.
        path: PathBuf,
        /// The parser's message (it names the key and line).
        message: String,
    },
    /// A field of the sweep file has a value that is not allowed.
    #[error("{path}: `{field}` = {value}: {allowed}")]
    Invalid {
        /// The sweep file.
        path: PathBuf,
        /// The field, e.g. `sweep.algos`.
        field: String,
        /// The value found.
        value: String,
        /// What is allowed instead.
        allowed: String,
    },
    /// The output directory holds another sweep (or files in the way) and `--force` was not
    /// given.
    #[error("{0}")]
    Conflict(String),
    /// A manifest, state or sweep record could not be decoded.
    #[error("{path}: {message}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A Slurm option is malformed.
    #[error("--{option} {value}: {allowed}")]
    Slurm {
        /// The option name without dashes.
        option: &'static str,
        /// The value given.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// A run's configuration does not validate.
    #[error("run {run}: {message}")]
    Config {
        /// The run's name.
        run: String,
        /// The configuration error.
        message: String,
    },
}

impl SweepError {
    /// An I/O error on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        SweepError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// The result type of this crate.
pub type Result<T> = std::result::Result<T, SweepError>;
