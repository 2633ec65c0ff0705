//! The trajectory file: what an algorithm did on a suite, one episode per instance. Written by
//! the learners' greedy evaluation and by the classical planners, read by the validator and the
//! report, and by anyone checking our numbers from Python. The JSON schema is documented in
//! docs/FORMATS.md (format `pgl-qmix-trajectories`, version [`TRAJECTORY_VERSION`]).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::EnvError;
use crate::format::{read_json, write_json_atomic};
use crate::grid::Pos;

/// The `format` tag of a trajectory file.
pub const TRAJECTORY_FORMAT: &str = "pgl-qmix-trajectories";
/// The version this build writes and reads.
pub const TRAJECTORY_VERSION: u32 = 1;

/// How an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Every UAV at its target, no collision.
    Success,
    /// A collision happened (mission failure).
    Collision,
    /// Step or flight-distance limit reached first.
    Timeout,
    /// A planner found no solution (no paths, or partial paths).
    Unsolved,
}

/// Which suite a trajectory file refers to; `fingerprint` pins the exact instances.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SuiteRef {
    /// Cube side.
    pub size: usize,
    /// Suite seed.
    pub seed: u64,
    /// Number of instances.
    pub count: usize,
    /// [`crate::format::fingerprint`] of the suite's instances, 16 hex digits.
    pub fingerprint: String,
}

/// Metrics the producer claims; the validator recomputes them from `paths` and compares.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(default)]
pub struct ClaimedMetrics {
    /// Episode length T (steps until the end).
    pub steps: usize,
    /// Flight distance per UAV (number of moves, in voxels).
    pub path_lengths: Vec<f64>,
    /// Undiscounted team return, for learners (absent for planners).
    pub episode_return: Option<f64>,
    /// Smallest distance to an obstacle over the episode (distance field, boundary counted).
    pub min_obstacle_dist: Option<f64>,
    /// Smallest distance between two UAVs over the episode.
    pub min_uav_dist: Option<f64>,
}

/// One episode on instance `instance` of the suite.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeTrajectory {
    /// Index of the instance in the suite.
    pub instance: usize,
    /// Per UAV, its position at t = 0..=T (`[x, y, z]`); a UAV that finished early may stop
    /// early (it stays at its last position).
    pub paths: Vec<Vec<[i32; 3]>>,
    /// How the episode ended.
    pub outcome: Outcome,
    /// The producer's own metrics, if any.
    pub claimed: Option<ClaimedMetrics>,
}

impl EpisodeTrajectory {
    /// The paths as [`Pos`] (for the collision rules).
    pub fn pos_paths(&self) -> Vec<Vec<Pos>> {
        self.paths
            .iter()
            .map(|p| p.iter().map(|&a| Pos::from(a)).collect())
            .collect()
    }
}

/// A whole trajectory file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryFile {
    /// [`TRAJECTORY_FORMAT`].
    pub format: String,
    /// [`TRAJECTORY_VERSION`].
    pub version: u32,
    /// The suite the episodes ran on.
    pub suite: SuiteRef,
    /// Producer, e.g. "pgl-qmix", "qmix", "cbs".
    pub algo: String,
    /// One episode per solved instance.
    pub episodes: Vec<EpisodeTrajectory>,
}

impl TrajectoryFile {
    /// A file of the current format and version.
    pub fn new(suite: SuiteRef, algo: impl Into<String>, episodes: Vec<EpisodeTrajectory>) -> Self {
        Self {
            format: TRAJECTORY_FORMAT.into(),
            version: TRAJECTORY_VERSION,
            suite,
            algo: algo.into(),
            episodes,
        }
    }

    /// Checks the format tag and version.
    pub fn check_format(&self) -> Result<(), EnvError> {
        if self.format != TRAJECTORY_FORMAT {
            return Err(EnvError::BadFormat {
                expected: TRAJECTORY_FORMAT,
                found: self.format.clone(),
            });
        }
        if self.version != TRAJECTORY_VERSION {
            return Err(EnvError::BadVersion {
                format: TRAJECTORY_FORMAT,
                found: self.version,
                supported: TRAJECTORY_VERSION,
            });
        }
        Ok(())
    }

    /// Checks the format tag, version and that every episode's instance is below the count
    /// the file's own header gives (a reader with the suite at hand checks against the suite's
    /// real instances instead: [`TrajectoryFile::read_unbounded`]).
    pub fn check(&self) -> Result<(), EnvError> {
        self.check_format()?;
        for e in &self.episodes {
            if e.instance >= self.suite.count {
                return Err(EnvError::BadFile {
                    format: TRAJECTORY_FORMAT,
                    reason: format!(
                        "episode for instance {} but the file's header gives the suite {} instances",
                        e.instance, self.suite.count
                    ),
                });
            }
        }
        Ok(())
    }

    /// Serialises to a JSON string.
    pub fn to_json(&self) -> Result<String, EnvError> {
        Ok(serde_json::to_string(self)?)
    }

    /// Parses and checks (format, version, instance indices).
    pub fn from_json(s: &str) -> Result<Self, EnvError> {
        let f: Self = serde_json::from_str(s)?;
        f.check()?;
        Ok(f)
    }

    /// Writes atomically (temporary file + rename).
    pub fn write(&self, path: &Path) -> Result<(), EnvError> {
        write_json_atomic(path, self)
    }

    /// Reads, parses and checks a file.
    pub fn read(path: &Path) -> Result<Self, EnvError> {
        let f: Self = read_json(path)?;
        f.check()?;
        Ok(f)
    }

    /// Reads, parses and checks format and version only, for a reader that checks instance
    /// indices against the suite itself (the validator names the suite's real count).
    pub fn read_unbounded(path: &Path) -> Result<Self, EnvError> {
        let f: Self = read_json(path)?;
        f.check_format()?;
        Ok(f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> TrajectoryFile {
        let ep = EpisodeTrajectory {
            instance: 1,
            paths: vec![vec![[0, 0, 0], [1, 0, 0]], vec![[3, 3, 3]]],
            outcome: Outcome::Success,
            claimed: Some(ClaimedMetrics {
                steps: 1,
                path_lengths: vec![1.0, 0.0],
                ..Default::default()
            }),
        };
        TrajectoryFile::new(
            SuiteRef {
                size: 20,
                seed: 7,
                count: 2,
                fingerprint: "00ff".into(),
            },
            "cbs",
            vec![ep],
        )
    }

    #[test]
    fn round_trip_and_checks() {
        let f = sample();
        let s = f.to_json().unwrap();
        assert!(s.contains("\"outcome\":\"success\""));
        assert_eq!(TrajectoryFile::from_json(&s).unwrap(), f);
        let mut bad = f.clone();
        bad.version = 9;
        assert!(matches!(
            TrajectoryFile::from_json(&bad.to_json().unwrap()),
            Err(EnvError::BadVersion { .. })
        ));
        let mut bad = f.clone();
        bad.format = "x".into();
        assert!(matches!(bad.check(), Err(EnvError::BadFormat { .. })));
        let mut bad = f;
        bad.episodes[0].instance = 2;
        assert!(matches!(bad.check(), Err(EnvError::BadFile { .. })));
        assert!(TrajectoryFile::from_json("{").is_err());
    }
}
