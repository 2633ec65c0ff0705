//! From files to a page: reading a suite file and trajectory files with messages that name the
//! file, checking every trajectory file against the suite before any work, and writing the
//! page atomically. `pglqmix view --suite S --trajectories A.json …` is [`page_from_files`];
//! the run-directory form builds its [`Layer`] by evaluating a checkpoint and then shares
//! [`crate::scene::build_scene`] and [`crate::page::render`].

use std::path::{Path, PathBuf};

use pgl_env::{EnvError, SuiteFile, TrajectoryFile};

use crate::error::{Result, ViewError};
use crate::page::render;
use crate::scene::{build_scene, check_suite, Layer, SuiteInput, ViewOptions};

/// Inputs of [`page_from_files`].
#[derive(Clone, Debug)]
pub struct ViewRequest {
    /// The suite file.
    pub suite: PathBuf,
    /// Trajectory files made on it (at least one).
    pub trajectories: Vec<PathBuf>,
    /// What to show.
    pub options: ViewOptions,
}

/// An environment error on `path`, with the path once.
pub fn env_error(path: &Path, e: EnvError) -> ViewError {
    match e {
        EnvError::Io { source, .. } => ViewError::Io {
            path: path.to_path_buf(),
            source,
        },
        source => ViewError::Env {
            path: path.to_path_buf(),
            source,
        },
    }
}

/// The `format` tag of a JSON file, when it has one (to name a file given in the wrong place).
fn format_of(path: &Path) -> Option<String> {
    let text = std::fs::read(path).ok()?;
    let v: serde_json::Value = serde_json::from_slice(&text).ok()?;
    v.get("format")?.as_str().map(str::to_string)
}

/// Reads a trajectory file and checks it was made on `suite`.
pub fn load_layer(path: &Path, suite: &SuiteInput) -> Result<Layer> {
    // Instance indices are the validator's to check against the suite's real count.
    let file = TrajectoryFile::read_unbounded(path).map_err(|e| match format_of(path) {
        Some(f) if f != pgl_env::TRAJECTORY_FORMAT => ViewError::NotTrajectories {
            path: path.to_path_buf(),
            format: f,
        },
        _ => env_error(path, e),
    })?;
    check_suite(path, &file, suite)?;
    Ok(Layer {
        name: path.display().to_string(),
        file,
    })
}

/// The page for a suite file and trajectory files.
pub fn page_from_files(req: &ViewRequest) -> Result<String> {
    if req.trajectories.is_empty() {
        return Err(ViewError::Empty("no trajectory files given".into()));
    }
    let file = SuiteFile::read(&req.suite).map_err(|e| env_error(&req.suite, e))?;
    let instances = file.to_instances().map_err(|e| env_error(&req.suite, e))?;
    let suite = SuiteInput {
        name: req.suite.display().to_string(),
        file: &file,
        instances: &instances,
    };
    let layers = req
        .trajectories
        .iter()
        .map(|t| load_layer(t, &suite))
        .collect::<Result<Vec<_>>>()?;
    let scene = build_scene(&suite, &layers, &req.options)?;
    Ok(render(&scene))
}

/// Writes the page atomically (temporary file, then rename).
pub fn write_page(path: &Path, html: &str) -> Result<()> {
    pgl_env::write_atomic(path, html.as_bytes()).map_err(|source| ViewError::Io {
        path: path.to_path_buf(),
        source,
    })
}
