//! The typed errors of `pgl-learn`, returned at every public boundary (configuration, run
//! directories, checkpoints, evaluation). The binary turns them into `anyhow` messages.

use std::path::PathBuf;

/// Everything that can go wrong in training, evaluation or checkpoint I/O. A variant that prints
/// its cause does not also return it from `source()` (and a transparent one forwards both), so
/// a chained report prints each cause once.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("shape mismatch: {0}")]
    Shape(String),
    #[error("checkpoint error: {0}")]
    Checkpoint(String),
    #[error("environment error: {0}")]
    Env(String),
    #[error(transparent)]
    Nn(#[from] pgl_nn::NnError),
    /// The run directory is in use by another live process (see `runlock.rs`).
    #[error("{path} is in use by process {pid} (remove {lock} only if that process is not training this run)")]
    Locked {
        path: PathBuf,
        pid: u32,
        lock: PathBuf,
    },
    /// The configuration needs more memory than the machine has (see `memory.rs`).
    #[error("{0}")]
    Memory(String),
}

impl LearnError {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, error: std::io::Error) -> Self {
        LearnError::Io {
            path: path.into(),
            error,
        }
    }
}
