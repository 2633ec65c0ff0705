//! The typed errors of `pgl-report`. Every reader and writer of the crate returns
//! [`ReportError`], so the CLI at the end of the data flow can say which file, which column and
//! which row went wrong instead of panicking on a half-written `metrics.csv`.

use std::path::PathBuf;

/// Everything that can go wrong while reading runs and trajectories or writing reports.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A JSON file (summary, suite, trajectories) did not parse.
    #[error("{path}: invalid JSON: {source}")]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    /// A suite or trajectory file was rejected by the environment's format checks.
    #[error("{path}: {source}")]
    Env {
        path: PathBuf,
        #[source]
        source: pgl_env::EnvError,
    },
    /// `metrics.csv` lacks a column the metric needs.
    #[error("{path}: missing column `{column}`")]
    MissingColumn { path: PathBuf, column: String },
    /// A CSV row is malformed (wrong number of fields, a non-numeric value).
    #[error("{path}: line {line}: {message}")]
    BadRow {
        path: PathBuf,
        line: usize,
        message: String,
    },
    /// A curve has too few finite points for the requested metric.
    #[error("curve `{column}` has {found} finite evaluation(s); {needed} needed")]
    TooShort {
        column: String,
        found: usize,
        needed: usize,
    },
    /// Evaluation steps must strictly increase along a run.
    #[error("curve `{column}`: env_steps not strictly increasing at evaluation {index}")]
    NonMonotoneSteps { column: String, index: usize },
    /// A metric parameter is outside its domain (e.g. a steady fraction of 0).
    #[error("invalid parameter {name} = {value}: {why}")]
    BadParameter {
        name: &'static str,
        value: f64,
        why: &'static str,
    },
    /// Trajectories and suite disagree (episode count, UAV count, map size, off-grid points).
    #[error("{0}")]
    Mismatch(String),
    /// Nothing to report (no run directories, no episodes).
    #[error("{0}")]
    Empty(String),
}

impl ReportError {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        ReportError::Io {
            path: path.into(),
            source,
        }
    }
}

/// Shorthand used throughout the crate.
pub type Result<T> = std::result::Result<T, ReportError>;
