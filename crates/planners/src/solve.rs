//! From suites to trajectory files: runs one of the planners on suite instances and writes
//! the result in the environment's trajectory format (`pgl_env::TrajectoryFile`), the same one
//! the learners' evaluation writes, so one validator and one report serve both. This is what
//! `pglqmix plan` calls.
//!
//! Episode encoding: a solved instance becomes an episode with outcome `success` and, per UAV,
//! its positions `t = 0..=c_i` (it stops at its arrival; the format extends it at its target).
//! Independent A* paths that collide are written in full with outcome `collision`. A planner
//! that gives up (budget, no order found) and an instance that a UAV cannot finish within the
//! step limit even alone are written with outcome `unsolved` and no paths. Claimed
//! metrics are the planner's own: steps = makespan, flight distance = moves per UAV, and the
//! safety distances measured on its paths.

use std::time::Instant;

use pgl_env::{
    ClaimedMetrics, EpisodeTrajectory, Instance, Outcome, SuiteFile, SuiteRef, TrajectoryFile,
};
use serde::{Deserialize, Serialize};

use crate::cbs::{plan_cbs, CbsConfig};
use crate::error::PlanError;
use crate::independent::plan_independent;
use crate::prioritized::{plan_prioritized, PpConfig};
use crate::problem::{Algo, PlanOutcome, PlanStats, Problem, Status, D_MIN};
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

    /// The outcome of an instance that a UAV cannot finish within the step limit even alone.
    fn step_limit(&self, took: std::time::Duration) -> PlanOutcome {
        PlanOutcome {
            paths: None,
            stats: PlanStats {
                algo: match self {
                    Planner::Astar => Algo::Astar,
                    Planner::Pp(_) => Algo::Pp,
                    Planner::Cbs(_) => Algo::Cbs,
                },
                status: Status::StepLimit,
                optimal: false,
                soc: None,
                soc_lb: 0,
                lower_bound: 0,
                makespan: None,
                comp_time: took.as_secs_f64(),
                low_level_expanded: 0,
                high_level_generated: 0,
                colliding_pairs: 0,
            },
        }
    }

    /// Plans one instance. An instance that some UAV cannot finish within `max_steps` even
    /// alone is `StepLimit` (written as `unsolved`), not an error. The reported `comp_time` includes building the search tables
    /// (the padded graph, and the goal-distance tables copied from the instance's BFS target
    /// fields, which loading the instance computed), as a user running the planner pays it.
    pub fn plan(&self, inst: &Instance, max_steps: u32) -> Result<PlanOutcome, PlanError> {
        let clock = Instant::now();
        let pr = match Problem::from_instance(inst, max_steps) {
            Ok(pr) => pr,
            // Not a bad problem: no solution within this step limit.
            Err(PlanError::TooFar { .. }) => return Ok(self.step_limit(clock.elapsed())),
            Err(e) => return Err(e),
        };
        let mut out = match self {
            Planner::Astar => plan_independent(&pr),
            Planner::Pp(cfg) => plan_prioritized(&pr, cfg),
            Planner::Cbs(cfg) => plan_cbs(&pr, cfg),
        };
        out.stats.comp_time = clock.elapsed().as_secs_f64();
        Ok(out)
    }
}

/// The trajectory-file episode of one planner outcome.
pub fn episode(index: usize, inst: &Instance, out: &PlanOutcome) -> EpisodeTrajectory {
    let outcome = match out.stats.status {
        Status::Solved => Outcome::Success,
        Status::Collides => Outcome::Collision,
        Status::BudgetExhausted | Status::Failed | Status::StepLimit => Outcome::Unsolved,
    };
    let Some(paths) = out.paths.as_ref().filter(|_| outcome != Outcome::Unsolved) else {
        return EpisodeTrajectory {
            instance: index,
            paths: Vec::new(),
            outcome: Outcome::Unsolved,
            claimed: None,
        };
    };
    let m = episode_metrics(inst, index, paths, D_MIN);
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
    /// Index of the instance in the suite.
    pub instance: usize,
    /// The planner's statistics on it.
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

/// Aggregate MAPF statistics over planned instances (printed by `pglqmix plan`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlanSummary {
    /// The planner's name.
    pub algo: String,
    /// Instances planned.
    pub instances: usize,
    /// Instances with collision-free paths.
    pub solved: usize,
    /// Instances with proven optimal paths.
    pub optimal: usize,
    /// Instances where the node or time budget ran out.
    pub budget_exhausted: usize,
    /// Instances given up for another reason.
    pub failed: usize,
    /// Instances that a UAV cannot finish within the step limit even alone (unsolved).
    pub step_limit: usize,
    /// Independent A* only: instances whose shortest paths collide.
    pub colliding: usize,
    /// Sums over solved instances.
    pub soc: u64,
    /// Sum of `soc_lb` over solved instances.
    pub soc_lb: u64,
    /// Sum of the proven lower bounds over all instances.
    pub lower_bound: u64,
    /// Largest makespan over solved instances.
    pub max_makespan: u64,
    /// Total and worst wall-clock seconds.
    pub comp_time: f64,
    /// See `comp_time`.
    pub max_comp_time: f64,
}

impl PlanSummary {
    /// Aggregates the per-instance statistics of planner `algo`.
    pub fn new(algo: &str, stats: &[InstanceStats]) -> Self {
        let mut s = PlanSummary {
            algo: algo.to_string(),
            instances: stats.len(),
            ..PlanSummary::default()
        };
        for st in stats.iter().map(|i| &i.stats) {
            match st.status {
                Status::Solved => {
                    s.solved += 1;
                    s.soc += st.soc.unwrap_or(0);
                    s.soc_lb += st.soc_lb;
                    s.max_makespan = s.max_makespan.max(st.makespan.unwrap_or(0));
                }
                Status::Collides => s.colliding += 1,
                Status::BudgetExhausted => s.budget_exhausted += 1,
                Status::Failed => s.failed += 1,
                Status::StepLimit => s.step_limit += 1,
            }
            s.optimal += st.optimal as usize;
            s.lower_bound += st.lower_bound;
            s.comp_time += st.comp_time;
            s.max_comp_time = s.max_comp_time.max(st.comp_time);
        }
        s
    }
}

impl std::fmt::Display for PlanSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "algo              {}", self.algo)?;
        writeln!(f, "instances         {}", self.instances)?;
        writeln!(f, "solved            {}", self.solved)?;
        writeln!(f, "proven optimal    {}", self.optimal)?;
        if self.colliding > 0 {
            writeln!(f, "colliding         {}", self.colliding)?;
        }
        if self.budget_exhausted + self.failed > 0 {
            writeln!(f, "budget exhausted  {}", self.budget_exhausted)?;
            writeln!(f, "failed            {}", self.failed)?;
        }
        if self.step_limit > 0 {
            writeln!(f, "over --max-steps  {} (unsolved)", self.step_limit)?;
        }
        writeln!(f, "soc (solved)      {}", self.soc)?;
        writeln!(f, "soc_lb (solved)   {}", self.soc_lb)?;
        writeln!(f, "lower bound (all) {}", self.lower_bound)?;
        writeln!(f, "max makespan      {}", self.max_makespan)?;
        write!(
            f,
            "comp_time         {:.3} s total, {:.3} s worst",
            self.comp_time, self.max_comp_time
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pgl_env::{Suite, WorldConfig};

    #[test]
    fn planner_configs_round_trip_through_json() {
        for p in [
            Planner::Astar,
            Planner::Pp(PpConfig::default()),
            Planner::Cbs(CbsConfig::default()),
        ] {
            let s = serde_json::to_string(&p).unwrap();
            assert_eq!(serde_json::from_str::<Planner>(&s).unwrap(), p, "{s}");
        }
        let partial: Planner = serde_json::from_str(r#"{"algo":"cbs","max_nodes":5}"#).unwrap();
        assert_eq!(
            partial,
            Planner::Cbs(CbsConfig {
                max_nodes: 5,
                ..CbsConfig::default()
            })
        );
    }

    #[test]
    fn episodes_encode_outcomes_and_summary_counts_them() {
        let mut world = WorldConfig::cube(10);
        world.scenario.n_uavs = 16;
        let suite = Suite::with_world(10, 3, 4, world);
        let file = SuiteFile::generate(&suite).unwrap();
        let inst = file.to_instances().unwrap();
        // A budget of one node leaves every instance with a conflicting root unsolved.
        let tight = Planner::Cbs(CbsConfig {
            max_nodes: 1,
            ..CbsConfig::default()
        });
        let (traj, stats) = plan_suite(&file, &inst, None, &tight, 200).unwrap();
        for (ep, st) in traj.episodes.iter().zip(&stats) {
            match st.stats.status {
                Status::Solved => {
                    assert_eq!(ep.outcome, Outcome::Success);
                    let c = ep.claimed.as_ref().unwrap();
                    assert_eq!(c.steps as u64, st.stats.makespan.unwrap());
                    assert_eq!(ep.paths.len(), 16);
                }
                Status::BudgetExhausted => {
                    assert_eq!(ep.outcome, Outcome::Unsolved);
                    assert!(ep.paths.is_empty() && ep.claimed.is_none());
                }
                s => panic!("unexpected {s:?}"),
            }
        }
        let sum = PlanSummary::new("cbs", &stats);
        assert_eq!(sum.instances, 4);
        assert_eq!(sum.solved + sum.budget_exhausted, 4);
        assert!(sum.budget_exhausted > 0, "the suite should have conflicts");
        assert!(sum.lower_bound >= sum.soc_lb);
        assert!(sum.to_string().contains("proven optimal"));
    }

    #[test]
    fn instances_beyond_the_step_limit_are_unsolved_not_an_error() {
        let file = SuiteFile::generate(&Suite::new(10, 3, 3)).unwrap();
        let inst = file.to_instances().unwrap();
        for planner in [
            Planner::Astar,
            Planner::Pp(PpConfig::default()),
            Planner::Cbs(CbsConfig::default()),
        ] {
            let (traj, stats) = plan_suite(&file, &inst, None, &planner, 2).unwrap();
            assert_eq!(traj.episodes.len(), 3);
            assert!(traj
                .episodes
                .iter()
                .all(|e| e.outcome == Outcome::Unsolved && e.paths.is_empty()));
            assert!(stats.iter().all(|s| s.stats.status == Status::StepLimit));
            let sum = PlanSummary::new(planner.name(), &stats);
            assert_eq!(sum.step_limit, 3);
            assert!(sum.to_string().contains("over --max-steps  3 (unsolved)"));
        }
    }
}
