//! The typed errors of `pgl-learn`, returned at every public boundary (configuration, run
//! directories, checkpoints, evaluation). The binary turns them into `anyhow` messages.

use std::path::PathBuf;

/// Everything that can go wrong in training, evaluation or checkpoint I/O.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error("I/O error on {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("shape mismatch: {0}")]
    Shape(String),
    #[error("checkpoint error: {0}")]
    Checkpoint(String),
    #[error("environment error: {0}")]
    Env(String),
    #[error("network error: {0}")]
    Nn(#[from] pgl_nn::NnError),
}

impl LearnError {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        LearnError::Io {
            path: path.into(),
            source,
        }
    }
}
