//! The typed errors of `pgl-view`: which file, which instance, what was expected, so the CLI
//! prints one line a user can act on.

use std::path::PathBuf;

/// Everything that can go wrong while reading the inputs of a view page or writing it.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// A suite or trajectory file could not be read or was rejected by its format checks.
    #[error("{path}: {source}")]
    Env {
        /// The file.
        path: PathBuf,
        /// The environment crate's diagnosis.
        #[source]
        source: pgl_env::EnvError,
    },
    /// A file given as trajectories that is another kind of file (e.g. a suite).
    #[error(
        "{path} is not a trajectory file (its format is `{format}`; `pglqmix plan` and `pglqmix eval` write trajectory files)"
    )]
    NotTrajectories {
        /// The file.
        path: PathBuf,
        /// Its format tag.
        format: String,
    },
    /// A trajectory file made on another suite than the one given.
    #[error(
        "{path} was made on suite {claimed}, not on {suite} ({actual}): give the suite file it was planned or evaluated on"
    )]
    OtherSuite {
        /// The trajectory file.
        path: PathBuf,
        /// The suite its header names.
        claimed: String,
        /// The suite file (or run) given.
        suite: String,
        /// That suite, described the same way.
        actual: String,
    },
    /// `--instance` beyond the suite.
    #[error(
        "--instance {instance} is not an instance of {suite}, which has {count} (0 to {last})"
    )]
    NoSuchInstance {
        /// The requested instance.
        instance: usize,
        /// The suite file (or run).
        suite: String,
        /// Its number of instances.
        count: usize,
        /// Its last index.
        last: usize,
    },
    /// Nothing to show.
    #[error("{0}")]
    Empty(String),
    /// The page could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The output file.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
}

/// `Result` with [`ViewError`].
pub type Result<T> = std::result::Result<T, ViewError>;
