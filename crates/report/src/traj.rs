//! Reading the environment's versioned files (`pgl_env::SuiteFile`, `pgl_env::TrajectoryFile`,
//! docs/FORMATS.md) into the report's own types: the suite's maps, indexed by instance, and a
//! [`TrajectorySet`] per trajectory file. A trajectory file must name the suite it is checked
//! against (same fingerprint), so metrics are never computed on the wrong maps.

use std::path::{Path, PathBuf};

use pgl_env::{Grid, Outcome, Pos, SuiteFile, TrajectoryFile};

use crate::episodes::{EpisodeRoutes, TrajectorySet};
use crate::error::{ReportError, Result};

/// A decoded suite: one map per instance.
#[derive(Clone, Debug)]
pub struct LoadedSuite {
    /// The suite file.
    pub path: PathBuf,
    /// Grid side of the suite (its `size`).
    pub size: usize,
    /// Fingerprint of the instances (trajectory files refer to it).
    pub fingerprint: String,
    /// `maps[k]`: the occupancy grid of instance `k`.
    pub maps: Vec<Grid>,
    /// `targets[k][i]`: the target of UAV `i` in instance `k`.
    pub targets: Vec<Vec<Pos>>,
}

/// Reads and fully checks a suite file (format, version, runs, fingerprint).
pub fn load_suite(path: &Path) -> Result<LoadedSuite> {
    let env = |source| ReportError::Env {
        path: path.to_path_buf(),
        source,
    };
    let file = SuiteFile::read(path).map_err(env)?;
    let instances = file.to_instances().map_err(env)?;
    Ok(LoadedSuite {
        path: path.to_path_buf(),
        size: file.size,
        fingerprint: file.fingerprint.clone(),
        targets: instances
            .iter()
            .map(|i| i.scenario.targets.clone())
            .collect(),
        maps: instances.into_iter().map(|i| i.grid).collect(),
    })
}

/// The report's view of a trajectory file: label = the file's `algo` (or the file stem when
/// empty), success = outcome `success`.
pub fn trajectory_set(file: &TrajectoryFile, fallback_label: &str) -> TrajectorySet {
    let label = if file.algo.trim().is_empty() {
        fallback_label.to_string()
    } else {
        file.algo.clone()
    };
    TrajectorySet {
        label,
        episodes: file
            .episodes
            .iter()
            .map(|e| EpisodeRoutes {
                index: e.instance,
                success: e.outcome == Outcome::Success,
                routes: e.pos_paths(),
            })
            .collect(),
    }
}

/// Reads a trajectory file and checks it refers to `suite` (same fingerprint) and stays on
/// its maps.
pub fn load_trajectories(path: &Path, suite: &LoadedSuite) -> Result<TrajectorySet> {
    let file = TrajectoryFile::read(path).map_err(|source| ReportError::Env {
        path: path.to_path_buf(),
        source,
    })?;
    if file.suite.fingerprint != suite.fingerprint {
        return Err(ReportError::Mismatch(format!(
            "{} was made on suite {} (size {}, seed {}), not on {} ({})",
            path.display(),
            file.suite.fingerprint,
            file.suite.size,
            file.suite.seed,
            suite.path.display(),
            suite.fingerprint
        )));
    }
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let set = trajectory_set(&file, &stem);
    set.check_against(&suite.maps)?;
    Ok(set)
}
