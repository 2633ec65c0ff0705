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
        /// The file.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// A JSON file (summary, suite, trajectories) did not parse.
    #[error("{path}: invalid JSON: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        #[source]
        source: serde_json::Error,
    },
    /// A suite or trajectory file was rejected by the environment's format checks.
    #[error("{path}: {source}")]
    Env {
        /// The file.
        path: PathBuf,
        /// The environment crate's diagnosis.
        #[source]
        source: pgl_env::EnvError,
    },
    /// `metrics.csv` lacks a column the metric needs.
    #[error("{path}: missing column `{column}`")]
    MissingColumn {
        /// The CSV file.
        path: PathBuf,
        /// The header name looked for.
        column: String,
    },
    /// A CSV row is malformed (wrong number of fields, a non-numeric value).
    #[error("{path}: line {line}: {message}")]
    BadRow {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong with it.
        message: String,
    },
    /// A curve has too few finite points for the requested metric.
    #[error("curve `{column}` has {found} finite evaluation(s); {needed} needed")]
    TooShort {
        /// The curve's column.
        column: String,
        /// Finite evaluations present.
        found: usize,
        /// Evaluations the metric needs.
        needed: usize,
    },
    /// Evaluation steps must strictly increase along a run.
    #[error("curve `{column}`: env_steps not strictly increasing at evaluation {index}")]
    NonMonotoneSteps {
        /// The curve's column.
        column: String,
        /// Index (among finite evaluations) of the first offending step.
        index: usize,
    },
    /// A metric parameter is outside its domain (e.g. a steady fraction of 0).
    #[error("invalid parameter {name} = {value}: {why}")]
    BadParameter {
        /// The parameter's name (a [`crate::CurveSpec`] field).
        name: &'static str,
        /// The rejected value.
        value: f64,
        /// The domain it must lie in.
        why: &'static str,
    },
    /// A PNG figure could not be drawn or encoded.
    #[error("figure: {0}")]
    Figure(String),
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
