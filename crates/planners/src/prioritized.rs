//! Prioritised planning (PP): UAVs plan one after another with space-time A*, each treating
//! the paths of the UAVs before it as moving obstacles (reserved voxels, no swaps, and a
//! finished UAV's target blocked from its arrival on), and never entering its own target while
//! a higher-priority UAV will still pass through it. Fast and usually good, but incomplete: an
//! order can fail where another succeeds, and it is not optimal. Restarts with random orders
//! (ChaCha8, seeded) recover many failures.

use std::time::Instant;

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::constraints::Constraints;
use crate::graph::Cell;
use crate::problem::{soc_makespan, Algo, PlanOutcome, PlanStats, Problem, Status};
use crate::st_astar::{Query, SpaceTimeAStar};

/// The first priority order tried.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PriorityOrder {
    /// UAV 0 first, then 1, …
    Index,
    /// Longest independent shortest path first (a common, robust default: long routes are
    /// the hardest to bend around others).
    #[default]
    LongestFirst,
    /// Shortest independent path first (finished UAVs then block early).
    ShortestFirst,
    /// An explicit permutation of `0..n`.
    Given(Vec<usize>),
}

/// Prioritised planning configuration.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpConfig {
    /// The first order tried.
    pub order: PriorityOrder,
    /// Random orders tried after the first one.
    pub restarts: u32,
    /// Seed of the ChaCha8 stream that shuffles restart orders.
    pub seed: u64,
    /// `false`: stop at the first order that succeeds; `true`: try every restart and keep
    /// the lowest sum of costs.
    pub keep_best: bool,
}

impl Default for PpConfig {
    fn default() -> Self {
        Self {
            order: PriorityOrder::LongestFirst,
            restarts: 10,
            seed: 0,
            keep_best: false,
        }
    }
}

/// Reusable buffers of prioritised planning.
#[derive(Default)]
pub struct PrioritizedPlanner {
    search: SpaceTimeAStar,
    reserved: Constraints,
}

impl PrioritizedPlanner {
    /// A planner with empty buffers.
    pub fn new() -> Self {
        Self::default()
    }

    /// Plans all UAVs in `order`; `None` when some UAV finds no path within the step limit.
    pub fn plan_order(&mut self, problem: &Problem, order: &[usize]) -> Option<Vec<Vec<Cell>>> {
        self.reserved.clear();
        let mut paths = vec![Vec::new(); problem.agents()];
        for &a in order {
            let q = Query {
                start: problem.start(a),
                goal: problem.target(a),
                h: problem.h(a),
                constraints: &self.reserved,
                conflicts: None,
                max_t: problem.max_steps(),
            };
            let path = self.search.search(problem.graph(), q)?;
            self.reserved.reserve_path(&path);
            paths[a] = path;
        }
        Some(paths)
    }

    /// Low-level expansions so far.
    pub fn expanded(&self) -> u64 {
        self.search.expanded
    }
}

/// The first order of `cfg` for `problem`; `None` when a given order is not a permutation.
fn first_order(problem: &Problem, order: &PriorityOrder) -> Option<Vec<usize>> {
    let n = problem.agents();
    let len = |a: usize| problem.h(a).get(problem.start(a));
    let mut idx: Vec<usize> = (0..n).collect();
    match order {
        PriorityOrder::Index => {}
        // Stable sorts: ties keep index order, so the result is deterministic.
        PriorityOrder::LongestFirst => idx.sort_by_key(|&a| std::cmp::Reverse(len(a))),
        PriorityOrder::ShortestFirst => idx.sort_by_key(|&a| len(a)),
        PriorityOrder::Given(v) => {
            let mut seen = vec![false; n];
            if v.len() != n
                || v.iter()
                    .any(|&a| a >= n || std::mem::replace(&mut seen[a], true))
            {
                return None;
            }
            idx.clone_from(v);
        }
    }
    Some(idx)
}

/// Prioritised planning with restarts. A [`PriorityOrder::Given`] that is not a permutation of
/// the UAVs falls back to index order.
pub fn plan_prioritized(problem: &Problem, cfg: &PpConfig) -> PlanOutcome {
    let clock = Instant::now();
    let mut planner = PrioritizedPlanner::new();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut order =
        first_order(problem, &cfg.order).unwrap_or_else(|| (0..problem.agents()).collect());
    let mut best: Option<(u64, Vec<Vec<Cell>>)> = None;
    let mut tried = 0u64;
    for attempt in 0..=cfg.restarts {
        if attempt > 0 {
            order.shuffle(&mut rng);
        }
        tried += 1;
        if let Some(paths) = planner.plan_order(problem, &order) {
            let (soc, _) = soc_makespan(&paths);
            if best.as_ref().is_none_or(|(b, _)| soc < *b) {
                best = Some((soc, paths));
            }
            if !cfg.keep_best || soc == problem.soc_lb() {
                break;
            }
        }
    }
    let soc_lb = problem.soc_lb();
    let (status, optimal, soc, makespan, paths) = match best {
        Some((soc, paths)) => {
            let (_, mk) = soc_makespan(&paths);
            // Reaching the lower bound proves optimality even for PP.
            let optimal = soc == soc_lb;
            (
                Status::Solved,
                optimal,
                Some(soc),
                Some(mk),
                Some(problem.to_positions(&paths)),
            )
        }
        None => (Status::Failed, false, None, None, None),
    };
    PlanOutcome {
        paths,
        stats: PlanStats {
            algo: Algo::Pp,
            status,
            optimal,
            soc,
            soc_lb,
            lower_bound: soc_lb,
            makespan,
            comp_time: clock.elapsed().as_secs_f64(),
            low_level_expanded: planner.expanded(),
            high_level_generated: tried,
            colliding_pairs: 0,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conflicts::first_conflicts;
    use pgl_env::{Dims, Grid, Pos};

    fn cells(pr: &Problem, paths: &[Vec<Pos>]) -> Vec<Vec<Cell>> {
        paths
            .iter()
            .map(|p| p.iter().map(|&q| pr.graph().cell(q).unwrap()).collect())
            .collect()
    }

    /// A 5-long corridor along x with one side bay at `x = bay`, two UAVs head-on, each
    /// targeting the other's start.
    fn corridor(bay: i32) -> Problem {
        let mut g = Grid::empty(Dims::new(5, 2, 1));
        for x in (0..5).filter(|&x| x != bay) {
            g.set_blocked(Pos::new(x, 1, 0), true);
        }
        Problem::new(
            &g,
            &[Pos::new(0, 0, 0), Pos::new(4, 0, 0)],
            &[Pos::new(4, 0, 0), Pos::new(0, 0, 0)],
            50,
        )
        .unwrap()
    }

    #[test]
    fn head_on_in_a_corridor_one_steps_aside() {
        // UAV 0 goes first and straight (4 steps); UAV 1 ducks into the bay next to its start
        // at t = 2, lets 0 pass, and arrives at t = 7.
        let pr = corridor(3);
        let out = plan_prioritized(&pr, &PpConfig::default());
        assert_eq!(out.stats.status, Status::Solved);
        let paths = cells(&pr, out.paths.as_ref().unwrap());
        assert!(first_conflicts(&pr, &paths).is_empty());
        assert_eq!((out.stats.soc, out.stats.makespan), (Some(11), Some(7)));
        assert_eq!(out.stats.soc_lb, 8);
        assert!(!out.stats.optimal);
    }

    #[test]
    fn incomplete_when_the_bay_is_in_the_middle() {
        // With the bay at x = 2 whichever UAV goes first reaches x = 2 at t = 2 and the other
        // cannot get into the bay in time: PP fails under every order, although waiting would
        // solve it (CBS does; see tests/).
        let out = plan_prioritized(&corridor(2), &PpConfig::default());
        assert_eq!(out.stats.status, Status::Failed);
    }

    #[test]
    fn bad_given_order_falls_back_and_infeasible_order_fails() {
        // 1-wide corridor, two UAVs head-on: no solution at all.
        let g = Grid::empty(Dims::new(4, 1, 1));
        let pr = Problem::new(
            &g,
            &[Pos::new(0, 0, 0), Pos::new(3, 0, 0)],
            &[Pos::new(3, 0, 0), Pos::new(0, 0, 0)],
            30,
        )
        .unwrap();
        let cfg = PpConfig {
            order: PriorityOrder::Given(vec![0, 0]),
            restarts: 3,
            ..PpConfig::default()
        };
        let out = plan_prioritized(&pr, &cfg);
        assert_eq!(out.stats.status, Status::Failed);
        assert_eq!(out.stats.high_level_generated, 4);
        assert!(out.paths.is_none());
    }

    #[test]
    fn the_order_decides_who_waits() {
        // Head-on in the corridor with a bay next to UAV 1's start. UAV 0 first: it flies
        // straight and UAV 1 ducks into the bay. UAV 1 first: UAV 0 has no bay on its side and
        // cannot get past, so that order fails.
        let pr = corridor(3);
        let given = |order: Vec<usize>| PpConfig {
            order: PriorityOrder::Given(order),
            restarts: 0,
            ..PpConfig::default()
        };
        let out = plan_prioritized(&pr, &given(vec![0, 1]));
        assert_eq!(out.paths.unwrap()[0].len() - 1, 4);
        let out = plan_prioritized(&pr, &given(vec![1, 0]));
        assert_eq!(out.stats.status, Status::Failed);
        // Restarts find an order that works, and keeping the best never does worse.
        let first = plan_prioritized(
            &pr,
            &PpConfig {
                order: PriorityOrder::Given(vec![1, 0]),
                ..PpConfig::default()
            },
        );
        assert_eq!(first.stats.status, Status::Solved);
        let best = plan_prioritized(
            &pr,
            &PpConfig {
                keep_best: true,
                ..PpConfig::default()
            },
        );
        assert!(best.stats.soc.unwrap() <= first.stats.soc.unwrap());
        assert_eq!(best.stats.high_level_generated, 11);
    }
}
