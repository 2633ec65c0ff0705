//! The multi-UAV path-finding problem as the planners see it, and the shape of their answers.
//!
//! A [`Problem`] is one instance of a suite (grid, starts, targets) turned into search form: the
//! flat free-space [`Graph`], one exact [`GoalDistances`] table per UAV, and the step limit. It
//! is validated once here, so the planners never panic on bad input.
//!
//! **Cost convention** (MAPF "sum of costs"). Time is discrete, `t = 0, 1, …`; every UAV moves
//! or stays each step. As in the environment, a UAV that reaches its target is *finished*: it
//! stays there for the rest of the episode and still occupies that voxel. A UAV's cost is its
//! arrival time `c_i` at its target (moves plus the waits before arrival); its path is stored
//! as the `c_i + 1` positions `p_i(0) = start, …, p_i(c_i) = target`, and `p_i(t) = target`
//! for every later `t`. So `cost = path.len() - 1`, which is also the index of the last entry
//! of that UAV's path in the trajectory file. `soc = Σ c_i`, `makespan = max c_i`, and
//! `soc_lb = Σ` (independent shortest-path length), a lower bound on every planner's `soc`.

use pgl_env::{Grid, Instance, Pos};
use serde::{Deserialize, Serialize};

use crate::error::PlanError;
use crate::graph::{Cell, GoalDistances, Graph, NONE};

/// The minimum safety distance the planners plan for: the paper's `d_min = 1` voxel, under
/// which "closer than `d_min`" means "in the same voxel". The space-time reservations of
/// prioritised planning and CBS's vertex constraints are exact for this value only.
pub const D_MIN: f32 = 1.0;

/// The episode step limit of the environment (issue 2: episodes end after 200 steps); no
/// planned path may need more.
pub const DEFAULT_MAX_STEPS: u32 = 200;

/// One validated multi-UAV problem in search form.
#[derive(Clone, Debug)]
pub struct Problem {
    grid: Grid,
    graph: Graph,
    starts: Vec<Cell>,
    targets: Vec<Cell>,
    h: Vec<GoalDistances>,
    max_steps: u32,
}

impl Problem {
    /// Validates `starts`/`targets` on `grid` (same count, inside, free, pairwise distinct,
    /// every target reachable within `max_steps`) and precomputes the search tables.
    pub fn new(
        grid: &Grid,
        starts: &[Pos],
        targets: &[Pos],
        max_steps: u32,
    ) -> Result<Self, PlanError> {
        Self::build(grid, starts, targets, max_steps, None)
    }

    /// [`Problem::new`] for an environment instance, whose BFS target fields
    /// ([`Instance::target_fields`]) become the goal-distance tables without a second BFS per
    /// UAV (the same distances: tested).
    pub fn from_instance(inst: &Instance, max_steps: u32) -> Result<Self, PlanError> {
        let fields = (inst.target_fields.len() == inst.n_uavs()).then_some(&inst.target_fields[..]);
        Self::build(
            &inst.grid,
            &inst.scenario.starts,
            &inst.scenario.targets,
            max_steps,
            fields,
        )
    }

    fn build(
        grid: &Grid,
        starts: &[Pos],
        targets: &[Pos],
        max_steps: u32,
        fields: Option<&[Vec<u32>]>,
    ) -> Result<Self, PlanError> {
        if starts.len() != targets.len() {
            return Err(PlanError::AgentCount {
                starts: starts.len(),
                targets: targets.len(),
            });
        }
        let graph = Graph::new(grid);
        let cells = |ps: &[Pos], what: &'static str| -> Result<Vec<Cell>, PlanError> {
            let mut out = Vec::with_capacity(ps.len());
            for (agent, &pos) in ps.iter().enumerate() {
                let c = graph
                    .cell(pos)
                    .ok_or(PlanError::OutOfBounds { agent, what, pos })?;
                if !graph.is_free(c) {
                    return Err(PlanError::Blocked { agent, what, pos });
                }
                if let Some(a) = out.iter().position(|&o| o == c) {
                    return Err(PlanError::Shared {
                        a,
                        b: agent,
                        what,
                        pos,
                    });
                }
                out.push(c);
            }
            Ok(out)
        };
        let start_cells = cells(starts, "start")?;
        let target_cells = cells(targets, "target")?;
        let mut h = Vec::with_capacity(targets.len());
        for (agent, (&s, &t)) in start_cells.iter().zip(&target_cells).enumerate() {
            // A field that is not this target's (a hand-edited instance) is recomputed.
            let dims = grid.dims();
            let d = match fields.map(|f| &f[agent]) {
                Some(f) if f.len() == dims.len() && f[dims.index(targets[agent])] == 0 => {
                    GoalDistances::from_field(&graph, t, f)
                }
                _ => GoalDistances::new(&graph, t),
            };
            let needed = d.get(s);
            if needed == NONE {
                return Err(PlanError::Unreachable {
                    agent,
                    start: starts[agent],
                    target: targets[agent],
                });
            }
            if needed > max_steps {
                return Err(PlanError::TooFar {
                    agent,
                    target: targets[agent],
                    needed,
                    limit: max_steps,
                });
            }
            h.push(d);
        }
        Ok(Self {
            grid: grid.clone(),
            graph,
            starts: start_cells,
            targets: target_cells,
            h,
            max_steps,
        })
    }

    /// Number of UAVs.
    pub fn agents(&self) -> usize {
        self.starts.len()
    }

    /// The voxel grid (for the environment's collision rules).
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The search graph.
    pub fn graph(&self) -> &Graph {
        &self.graph
    }

    /// The start cell of `agent`.
    pub fn start(&self, agent: usize) -> Cell {
        self.starts[agent]
    }

    /// The target cell of `agent`.
    pub fn target(&self, agent: usize) -> Cell {
        self.targets[agent]
    }

    /// The exact goal-distance table of `agent` (its perfect single-UAV heuristic).
    pub fn h(&self, agent: usize) -> &GoalDistances {
        &self.h[agent]
    }

    /// The last time step a path may reach (the episode step limit).
    pub fn max_steps(&self) -> u32 {
        self.max_steps
    }

    /// `soc_lb`: the sum of the UAVs' independent shortest-path lengths.
    pub fn soc_lb(&self) -> u64 {
        (0..self.agents())
            .map(|a| self.h[a].get(self.starts[a]) as u64)
            .sum()
    }

    /// Converts cell paths to positions.
    pub fn to_positions(&self, paths: &[Vec<Cell>]) -> Vec<Vec<Pos>> {
        paths
            .iter()
            .map(|p| p.iter().map(|&c| self.graph.pos(c)).collect())
            .collect()
    }
}

/// Which planner produced a result.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algo {
    /// Independent A*: each UAV alone, collisions ignored.
    Astar,
    /// Prioritised planning with space-time A*.
    Pp,
    /// Conflict-based search.
    Cbs,
    /// Brute-force joint-state search (tests only; tiny maps).
    Joint,
}

impl Algo {
    /// The lowercase name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Algo::Astar => "astar",
            Algo::Pp => "pp",
            Algo::Cbs => "cbs",
            Algo::Joint => "joint",
        }
    }
}

/// How a planner's run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Collision-free paths found; `optimal` says whether their `soc` is proven minimal.
    Solved,
    /// Paths found but they collide (independent A* only).
    Collides,
    /// The node or time budget ran out before a solution was proven (CBS); `lower_bound` holds
    /// the best bound proven so far.
    BudgetExhausted,
    /// The planner gave up without a budget reason (e.g. prioritised planning found no
    /// collision-free order within its restarts).
    Failed,
    /// A UAV alone needs more moves than the step limit (`--max-steps`): no solution within
    /// it, nothing searched.
    StepLimit,
}

/// MAPF-style statistics of one planner run on one instance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanStats {
    /// The planner.
    pub algo: Algo,
    /// How the run ended.
    pub status: Status,
    /// Whether `soc` is proven optimal.
    pub optimal: bool,
    /// Sum of arrival times (present when paths were produced).
    pub soc: Option<u64>,
    /// Sum of independent shortest-path lengths.
    pub soc_lb: u64,
    /// Best proven lower bound on the optimal collision-free `soc` (≥ `soc_lb`; equal to `soc`
    /// when optimal).
    pub lower_bound: u64,
    /// Latest arrival time (present when paths were produced).
    pub makespan: Option<u64>,
    /// Wall-clock seconds of the search on a built [`Problem`]; [`crate::Planner::plan`] (and
    /// so `pglqmix plan`) also counts building the problem's tables.
    pub comp_time: f64,
    /// Low-level (single-UAV) search expansions.
    pub low_level_expanded: u64,
    /// High-level nodes generated (CBS), restarts tried (PP), 0 otherwise.
    pub high_level_generated: u64,
    /// Pairs of UAVs whose paths collide (only non-zero for `Collides`).
    pub colliding_pairs: usize,
}

/// A planner's answer: paths (per UAV, positions at `t = 0..=c_i`) and statistics.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanOutcome {
    /// Per UAV, its positions at `t = 0..=c_i`; `None` when the planner gave up.
    pub paths: Option<Vec<Vec<Pos>>>,
    /// MAPF statistics of the run.
    pub stats: PlanStats,
}

/// Sum of costs and makespan of cell paths (cost = `len - 1`).
pub fn soc_makespan<T>(paths: &[Vec<T>]) -> (u64, u64) {
    let costs = paths.iter().map(|p| p.len().saturating_sub(1) as u64);
    (costs.clone().sum(), costs.max().unwrap_or(0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use pgl_env::Dims;

    #[test]
    fn an_instance_gives_the_same_tables_without_its_own_bfs() {
        let world = pgl_env::WorldConfig::cube(12);
        for seed in 0..5 {
            let inst = pgl_env::make_instance(&world, seed).unwrap();
            let (s, t) = (&inst.scenario.starts, &inst.scenario.targets);
            let fresh = Problem::new(&inst.grid, s, t, 200).unwrap();
            let reused = Problem::from_instance(&inst, 200).unwrap();
            for a in 0..inst.n_uavs() {
                assert_eq!(reused.h(a).target(), fresh.h(a).target());
                for c in 0..fresh.graph().len() as Cell {
                    assert_eq!(reused.h(a).get(c), fresh.h(a).get(c), "seed {seed} uav {a}");
                }
            }
            // A field that is not the target's own is not trusted.
            let mut wrong = inst.clone();
            wrong.target_fields.swap(0, 1);
            let p = Problem::from_instance(&wrong, 200).unwrap();
            assert_eq!(p.h(0).get(p.target(0)), 0);
            assert_eq!(p.soc_lb(), fresh.soc_lb());
        }
    }

    #[test]
    fn rejects_bad_problems() {
        let mut g = Grid::empty(Dims::cube(3));
        g.set_blocked(Pos::new(1, 1, 1), true);
        let p = |x, y, z| Pos::new(x, y, z);
        let e = Problem::new(&g, &[p(0, 0, 0)], &[], 200).unwrap_err();
        assert!(matches!(e, PlanError::AgentCount { .. }));
        let e = Problem::new(&g, &[p(3, 0, 0)], &[p(0, 0, 0)], 200).unwrap_err();
        assert!(matches!(e, PlanError::OutOfBounds { agent: 0, .. }));
        let e = Problem::new(&g, &[p(0, 0, 0)], &[p(1, 1, 1)], 200).unwrap_err();
        assert!(matches!(e, PlanError::Blocked { what: "target", .. }));
        let e = Problem::new(
            &g,
            &[p(0, 0, 0), p(0, 0, 0)],
            &[p(2, 2, 2), p(2, 2, 1)],
            200,
        )
        .unwrap_err();
        assert!(matches!(e, PlanError::Shared { a: 0, b: 1, .. }));
        let e = Problem::new(&g, &[p(0, 0, 0)], &[p(2, 2, 2)], 3).unwrap_err();
        assert!(matches!(e, PlanError::TooFar { needed: 6, .. }));
        // Enclose the corner voxel: unreachable.
        g.set_blocked(p(1, 0, 0), true);
        g.set_blocked(p(0, 1, 0), true);
        g.set_blocked(p(0, 0, 1), true);
        let e = Problem::new(&g, &[p(0, 0, 0)], &[p(2, 2, 2)], 200).unwrap_err();
        assert!(matches!(e, PlanError::Unreachable { agent: 0, .. }));
    }

    #[test]
    fn limits_agree_with_the_environment_config() {
        let env = pgl_env::EnvConfig::default();
        assert_eq!(DEFAULT_MAX_STEPS as usize, env.max_steps);
        assert_eq!(D_MIN, env.d_min);
    }

    #[test]
    fn lower_bound_is_sum_of_distances() {
        let g = Grid::empty(Dims::cube(4));
        let pr = Problem::new(
            &g,
            &[Pos::new(0, 0, 0), Pos::new(3, 3, 3)],
            &[Pos::new(3, 0, 0), Pos::new(3, 3, 0)],
            200,
        )
        .unwrap();
        assert_eq!(pr.soc_lb(), 6);
    }
}
