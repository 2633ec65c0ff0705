//! From suites to trajectory files: runs one of the planners on suite instances and writes
//! the result in the environment's trajectory format (`pgl_env::TrajectoryFile`), the same one
//! the learners' evaluation writes, so one validator and one report serve both. This is what
//! `pglqmix plan` calls.
//!
//! Episode encoding: a solved instance becomes an episode with outcome `success` and, per UAV,
//! its positions `t = 0..=c_i` (it stops at its arrival; the format extends it at its target).
//! Independent A* paths that collide are written in full with outcome `collision`. A planner
//! that gives up (budget, no order found) writes outcome `unsolved` with no paths. Claimed
//! metrics are the planner's own: steps = makespan, flight distance = moves per UAV, and the
//! safety distances measured on its paths.

use pgl_env::{
    ClaimedMetrics, EpisodeTrajectory, Instance, Outcome, SuiteFile, SuiteRef, TrajectoryFile,
};
use serde::{Deserialize, Serialize};

use crate::cbs::{plan_cbs, CbsConfig};
use crate::error::PlanError;
use crate::independent::plan_independent;
use crate::prioritized::{plan_prioritized, PpConfig};
use crate::problem::{PlanOutcome, PlanStats, Problem, Status};
use crate::validate::episode_metrics;

/// A planner and its configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "algo", rename_all = "lowercase")]
pub enum Planner {
    /// Independent A* (collisions ignored).
    Astar,
    /// Prioritised planning.
    Pp(PpConfig),
    /// Conflict-based search.
    Cbs(CbsConfig),
}

impl Planner {
    /// The name written to the trajectory file's `algo`.
    pub fn name(&self) -> &'static str {
        match self {
            Planner::Astar => "astar",
            Planner::Pp(_) => "pp",
            Planner::Cbs(_) => "cbs",
        }
    }

    /// Plans one instance.
    pub fn plan(&self, inst: &Instance, max_steps: u32) -> Result<PlanOutcome, PlanError> {
        let pr = Problem::new(
            &inst.grid,
            &inst.scenario.starts,
            &inst.scenario.targets,
            max_steps,
        )?;
        Ok(match self {
            Planner::Astar => plan_independent(&pr),
            Planner::Pp(cfg) => plan_prioritized(&pr, cfg),
            Planner::Cbs(cfg) => plan_cbs(&pr, cfg),
        })
    }
}

/// The trajectory-file episode of one planner outcome.
pub fn episode(index: usize, inst: &Instance, out: &PlanOutcome) -> EpisodeTrajectory {
    let outcome = match out.stats.status {
        Status::Solved => Outcome::Success,
        Status::Collides => Outcome::Collision,
        Status::BudgetExhausted | Status::Failed => Outcome::Unsolved,
    };
    let Some(paths) = out.paths.as_ref().filter(|_| outcome != Outcome::Unsolved) else {
        return EpisodeTrajectory {
            instance: index,
            paths: Vec::new(),
            outcome: Outcome::Unsolved,
            claimed: None,
        };
    };
    let m = episode_metrics(inst, index, paths);
    EpisodeTrajectory {
        instance: index,
        paths: paths
            .iter()
            .map(|p| p.iter().map(|q| q.to_array()).collect())
            .collect(),
        outcome,
        claimed: Some(ClaimedMetrics {
            steps: paths.iter().map(|p| p.len() - 1).max().unwrap_or(0),
            path_lengths: m.path_lengths,
            episode_return: None,
            min_obstacle_dist: m.min_obstacle_dist,
            min_uav_dist: m.min_uav_dist,
        }),
    }
}

/// Statistics of one planned instance (the `--stats` output of `pglqmix plan`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InstanceStats {
    pub instance: usize,
    #[serde(flatten)]
    pub stats: PlanStats,
}

/// Plans the instances of a suite (all, or only `only`), returning the trajectory file and
/// per-instance statistics.
pub fn plan_suite(
    suite: &SuiteFile,
    instances: &[Instance],
    only: Option<usize>,
    planner: &Planner,
    max_steps: u32,
) -> Result<(TrajectoryFile, Vec<InstanceStats>), PlanError> {
    let which: Vec<usize> = match only {
        Some(k) if k >= instances.len() => {
            return Err(PlanError::NoSuchInstance {
                instance: k,
                count: instances.len(),
            })
        }
        Some(k) => vec![k],
        None => (0..instances.len()).collect(),
    };
    let mut episodes = Vec::with_capacity(which.len());
    let mut stats = Vec::with_capacity(which.len());
    for k in which {
        let out = planner
            .plan(&instances[k], max_steps)
            .map_err(|e| PlanError::Instance {
                instance: k,
                source: Box::new(e),
            })?;
        episodes.push(episode(k, &instances[k], &out));
        stats.push(InstanceStats {
            instance: k,
            stats: out.stats,
        });
    }
    let suite_ref = SuiteRef {
        size: suite.size,
        seed: suite.seed,
        count: suite.count,
        fingerprint: suite.fingerprint.clone(),
    };
    Ok((
        TrajectoryFile::new(suite_ref, planner.name(), episodes),
        stats,
    ))
}
