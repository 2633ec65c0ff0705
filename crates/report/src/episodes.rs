//! The report's view of a trajectory file: per episode (one scenario of a suite), whether it
//! succeeded and where every UAV was at every step. [`crate::traj`] fills these from the
//! environment's versioned trajectory format; keeping the metrics on this small type lets the
//! learners' evaluation output and the classical planners' solutions share one code path.

use pgl_env::{Dims, Grid, Pos};

use crate::error::{ReportError, Result};

/// One episode's routes.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeRoutes {
    /// Index of the scenario in its suite (maps and scenarios are matched by it).
    pub index: usize,
    /// All UAVs at their targets within the step limit, without collision (or, for a planner,
    /// a solution found within its budget).
    pub success: bool,
    /// `routes[i][t]`: UAV `i` at step `t`, starting at its start position.
    pub routes: Vec<Vec<Pos>>,
}

impl EpisodeRoutes {
    /// The routes cut before their first position outside `dims`. Only a failed episode can
    /// have one: a UAV that left the grid (an out-of-bounds collision) is recorded at its
    /// off-grid position, which has no obstacle distance.
    pub fn routes_on_map(&self, dims: Dims) -> Vec<Vec<Pos>> {
        self.routes
            .iter()
            .map(|r| {
                r.iter()
                    .copied()
                    .take_while(|&p| dims.contains(p))
                    .collect()
            })
            .collect()
    }
}

/// The episodes of one trajectory file, labelled by the algorithm that produced them.
#[derive(Clone, Debug, PartialEq)]
pub struct TrajectorySet {
    /// Algorithm key (e.g. `pgl-qmix`, `cbs`).
    pub label: String,
    /// The file's episodes, in file order.
    pub episodes: Vec<EpisodeRoutes>,
}

impl TrajectorySet {
    /// Fraction of successful episodes (NaN for an empty set).
    pub fn success_rate(&self) -> f64 {
        if self.episodes.is_empty() {
            return f64::NAN;
        }
        self.episodes.iter().filter(|e| e.success).count() as f64 / self.episodes.len() as f64
    }

    /// The episode with scenario index `index`.
    pub fn episode(&self, index: usize) -> Option<&EpisodeRoutes> {
        self.episodes.iter().find(|e| e.index == index)
    }

    /// Checks that every episode has a map among `maps` and that the routes of every
    /// successful episode lie on it (in bounds). A failed episode may end off the grid (an
    /// out-of-bounds collision); [`EpisodeRoutes::routes_on_map`] cuts that part.
    pub fn check_against(&self, maps: &[Grid]) -> Result<()> {
        for e in &self.episodes {
            let grid = maps.get(e.index).ok_or_else(|| {
                ReportError::Mismatch(format!(
                    "{}: episode {} has no map (the suite has {})",
                    self.label,
                    e.index,
                    maps.len()
                ))
            })?;
            if !e.success {
                continue;
            }
            for (i, r) in e.routes.iter().enumerate() {
                if let Some(p) = r.iter().find(|p| !grid.dims().contains(**p)) {
                    return Err(ReportError::Mismatch(format!(
                        "{}: episode {}, UAV {i}: {p} is outside the {} grid",
                        self.label,
                        e.index,
                        grid.dims()
                    )));
                }
            }
        }
        Ok(())
    }
}
