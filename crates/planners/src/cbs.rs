//! Conflict-based search (CBS, Sharon et al., AIJ 2015) for the minimum sum of costs, with the
//! improvements that make it practical on 3D voxel maps:
//!
//! - **Conflict prioritisation** (ICBS, Boyarski et al. 2015): among a node's conflicts it
//!   splits on a *cardinal* one if there is one (both children get costlier), else a
//!   *semi-cardinal* one, else the earliest; cardinality comes from the UAVs' MDDs
//!   ([`crate::mdd::Mdd`]), cached per node and inherited by children for unchanged UAVs.
//! - **Bypass** (Boyarski et al., ICAPS 2015): if a child's new path keeps the parent's cost
//!   and has fewer conflicts, the parent adopts it instead of branching.
//! - **Conflict-avoidance tie-breaking** in the low level: among a UAV's shortest paths under
//!   its constraints the one with the fewest conflicts with the other UAVs' current paths
//!   ([`crate::constraints::ConflictTable`]); high-level ties go to fewer conflicting pairs.
//! - The exact BFS goal distance as the low-level heuristic, and space-time state merging past
//!   the constraint horizon ([`crate::st_astar`]).
//!
//! The high level is best-first on the node cost (sum of costs), so the cost of the first
//! conflict-free node popped is optimal (for paths within the step limit). Under a node or
//! time budget the search stops with [`Status::BudgetExhausted`] and reports the smallest open
//! node cost as the proven lower bound. Conflicts are found by the environment's rules
//! ([`crate::conflicts`]); constraints are the standard vertex and edge constraints, and a
//! vertex constraint on a finished UAV's target at `t` forces it to arrive after `t`.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::rc::Rc;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::conflicts::{first_conflicts, update_conflicts, Conflict, ConflictKind};
use crate::constraints::{ConflictTable, Constraints};
use crate::graph::Cell;
use crate::mdd::Mdd;
use crate::problem::{soc_makespan, Algo, PlanOutcome, PlanStats, Problem, Status};
use crate::st_astar::{Query, SpaceTimeAStar};

/// CBS budget and switches.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CbsConfig {
    /// Maximum high-level nodes generated before giving up.
    pub max_nodes: u64,
    /// Wall-clock budget in seconds (`None`: unlimited).
    pub time_limit_s: Option<f64>,
    /// Split on cardinal / semi-cardinal conflicts first (MDD-based).
    pub prioritize_conflicts: bool,
    /// Adopt equal-cost, fewer-conflict child paths instead of branching.
    pub bypass: bool,
}

impl Default for CbsConfig {
    fn default() -> Self {
        Self {
            max_nodes: 200_000,
            time_limit_s: Some(60.0),
            prioritize_conflicts: true,
            bypass: true,
        }
    }
}

/// One constraint of one UAV on a branch of the CBS tree.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Constraint {
    /// Not at `cell` at time `t`.
    Vertex { cell: Cell, t: u32 },
    /// Not `from → to` between `t` and `t + 1`.
    Edge { from: Cell, to: Cell, t: u32 },
}

/// A node of the constraint tree.
#[derive(Clone)]
struct Node {
    /// All constraints on this branch, `(uav, constraint)`.
    constraints: Vec<(usize, Constraint)>,
    paths: Vec<Rc<Vec<Cell>>>,
    /// MDD of each UAV's current path cost under its constraints, built on demand.
    mdds: Vec<Option<Rc<Mdd>>>,
    /// First conflict of each colliding pair.
    conflicts: Vec<Conflict>,
    cost: u64,
}

/// How a conflict's split affects the two UAVs' costs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Cardinality {
    Cardinal,
    SemiCardinal,
    NonCardinal,
}

/// Counters of one CBS run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CbsCounters {
    /// High-level nodes generated (the root included).
    pub generated: u64,
    /// High-level nodes expanded (split or bypassed).
    pub expanded: u64,
    /// Times a node adopted a child's path instead of branching.
    pub bypasses: u64,
    /// Single-UAV space-time searches run.
    pub low_level_searches: u64,
}

/// The solver: configuration plus reusable low-level buffers.
pub struct Cbs<'p> {
    problem: &'p Problem,
    cfg: CbsConfig,
    search: SpaceTimeAStar,
    cons: Constraints,
    cat: ConflictTable,
    /// What the last [`Cbs::solve`] did.
    pub counters: CbsCounters,
}

impl<'p> Cbs<'p> {
    /// A solver for `problem` with budget and switches `cfg`.
    pub fn new(problem: &'p Problem, cfg: CbsConfig) -> Self {
        Self {
            problem,
            cfg,
            search: SpaceTimeAStar::new(),
            cons: Constraints::new(),
            cat: ConflictTable::new(),
            counters: CbsCounters::default(),
        }
    }

    /// Fills `self.cons` with UAV `agent`'s constraints on a branch.
    fn load_constraints(&mut self, agent: usize, constraints: &[(usize, Constraint)]) {
        self.cons.clear();
        for &(a, c) in constraints {
            if a != agent {
                continue;
            }
            match c {
                Constraint::Vertex { cell, t } => self.cons.forbid_vertex(cell, t),
                Constraint::Edge { from, to, t } => self.cons.forbid_edge(from, to, t),
            }
        }
    }

    /// Replans `agent` under `self.cons`, avoiding conflicts with `paths` of the others.
    fn replan(&mut self, agent: usize, paths: &[Rc<Vec<Cell>>]) -> Option<Vec<Cell>> {
        self.cat.clear();
        for (b, p) in paths.iter().enumerate() {
            if b != agent {
                self.cat.add_path(p);
            }
        }
        self.counters.low_level_searches += 1;
        let pr = self.problem;
        let q = Query {
            start: pr.start(agent),
            goal: pr.target(agent),
            h: pr.h(agent),
            constraints: &self.cons,
            conflicts: Some(&self.cat),
            max_t: pr.max_steps(),
        };
        self.search.search(pr.graph(), q)
    }

    fn mdd(&mut self, node: &mut Node, agent: usize) -> Rc<Mdd> {
        if let Some(m) = &node.mdds[agent] {
            return m.clone();
        }
        self.load_constraints(agent, &node.constraints);
        let pr = self.problem;
        let cost = (node.paths[agent].len() - 1) as u32;
        let m = Rc::new(Mdd::build(
            pr.graph(),
            pr.h(agent),
            pr.start(agent),
            pr.target(agent),
            &self.cons,
            cost,
        ));
        node.mdds[agent] = Some(m.clone());
        m
    }

    /// Whether forbidding `agent`'s side of `c` (the constraint [`Cbs::constraint_for`] adds)
    /// surely raises its cost: every path of the current cost passes through it.
    fn raises_cost(&mut self, node: &mut Node, agent: usize, c: &Conflict) -> bool {
        let cost = (node.paths[agent].len() - 1) as u32;
        match Self::constraint_for(agent, c) {
            Constraint::Vertex { cell, t } => {
                if t >= cost {
                    return true; // finished at its target: must now arrive after `t`
                }
                self.mdd(node, agent).singleton(t) == Some(cell)
            }
            Constraint::Edge { from, to, t } => {
                let m = self.mdd(node, agent);
                m.singleton(t) == Some(from) && m.singleton(t + 1) == Some(to)
            }
        }
    }

    /// The conflict to split on.
    fn choose(&mut self, node: &mut Node) -> Conflict {
        if !self.cfg.prioritize_conflicts {
            return node.conflicts[0];
        }
        let mut best: Option<(Cardinality, Conflict)> = None;
        let conflicts = node.conflicts.clone();
        for c in conflicts {
            let ra = self.raises_cost(node, c.a, &c);
            let rb = self.raises_cost(node, c.b, &c);
            let class = match (ra, rb) {
                (true, true) => Cardinality::Cardinal,
                (true, false) | (false, true) => Cardinality::SemiCardinal,
                (false, false) => Cardinality::NonCardinal,
            };
            if best.is_none_or(|(b, _)| class < b) {
                best = Some((class, c));
                if class == Cardinality::Cardinal {
                    break;
                }
            }
        }
        best.expect("a node to split has conflicts").1
    }

    /// The new constraint for `agent`'s side of `c`.
    fn constraint_for(agent: usize, c: &Conflict) -> Constraint {
        let first = agent == c.a;
        match c.kind {
            ConflictKind::Vertex { cell_a, cell_b } => Constraint::Vertex {
                cell: if first { cell_a } else { cell_b },
                t: c.t,
            },
            ConflictKind::Edge {
                a_from,
                a_to,
                b_from,
                b_to,
            } => {
                let (from, to) = if first {
                    (a_from, a_to)
                } else {
                    (b_from, b_to)
                };
                Constraint::Edge {
                    from,
                    to,
                    t: c.t - 1,
                }
            }
        }
    }

    fn paths_of(paths: &[Rc<Vec<Cell>>]) -> Vec<Vec<Cell>> {
        paths.iter().map(|p| p.as_ref().clone()).collect()
    }

    /// The root: every UAV's shortest path, planned in index order, each avoiding conflicts
    /// with those already planned where that costs nothing.
    fn root(&mut self) -> Option<Node> {
        let n = self.problem.agents();
        let mut paths: Vec<Rc<Vec<Cell>>> = Vec::with_capacity(n);
        self.cons.clear();
        for a in 0..n {
            let p = self.replan(a, &paths)?;
            paths.push(Rc::new(p));
        }
        let conflicts = first_conflicts(self.problem, &paths);
        let cost = paths.iter().map(|p| p.len() as u64 - 1).sum();
        Some(Node {
            constraints: Vec::new(),
            mdds: vec![None; n],
            paths,
            conflicts,
            cost,
        })
    }

    /// Runs CBS. Returns the optimal collision-free paths (as cells) when found within the
    /// budget, and the run's status and proven lower bound.
    pub fn solve(&mut self) -> (Option<Vec<Vec<Cell>>>, Status, u64) {
        let clock = Instant::now();
        let deadline = self
            .cfg
            .time_limit_s
            .map(|s| clock + Duration::from_secs_f64(s.max(0.0)));
        let lb0 = self.problem.soc_lb();
        let Some(root) = self.root() else {
            // Some UAV cannot arrive within the step limit even alone (excluded by
            // `Problem::new`, kept for safety).
            return (None, Status::Failed, lb0);
        };
        let mut arena: Vec<Option<Node>> = vec![Some(root)];
        let mut open: BinaryHeap<Reverse<(u64, usize, usize)>> = BinaryHeap::new();
        let key = |n: &Node, id: usize| Reverse((n.cost, n.conflicts.len(), id));
        open.push(key(arena[0].as_ref().unwrap(), 0));
        self.counters.generated = 1;
        while let Some(Reverse((cost, _, id))) = open.pop() {
            let mut node = arena[id].take().expect("each node is popped once");
            if node.conflicts.is_empty() {
                return (Some(Self::paths_of(&node.paths)), Status::Solved, cost);
            }
            let out_of_time = deadline.is_some_and(|d| Instant::now() >= d);
            if self.counters.generated >= self.cfg.max_nodes || out_of_time {
                return (None, Status::BudgetExhausted, cost.max(lb0));
            }
            self.counters.expanded += 1;
            let conflict = self.choose(&mut node);
            let mut children: Vec<Node> = Vec::with_capacity(2);
            let mut bypassed = false;
            for agent in [conflict.a, conflict.b] {
                let mut constraints = node.constraints.clone();
                constraints.push((agent, Self::constraint_for(agent, &conflict)));
                self.load_constraints(agent, &constraints);
                let Some(path) = self.replan(agent, &node.paths) else {
                    continue; // no path under these constraints: the branch is closed
                };
                let mut paths = node.paths.clone();
                paths[agent] = Rc::new(path);
                let conflicts = update_conflicts(self.problem, &node.conflicts, &paths, agent);
                let child_cost = node.cost - (node.paths[agent].len() as u64 - 1)
                    + (paths[agent].len() as u64 - 1);
                if self.cfg.bypass
                    && child_cost == node.cost
                    && conflicts.len() < node.conflicts.len()
                {
                    // The new path also satisfies the parent's (fewer) constraints.
                    node.paths = paths;
                    node.conflicts = conflicts;
                    node.mdds[agent] = None;
                    self.counters.bypasses += 1;
                    bypassed = true;
                    break;
                }
                let mut mdds = node.mdds.clone();
                mdds[agent] = None;
                children.push(Node {
                    constraints,
                    paths,
                    mdds,
                    conflicts,
                    cost: child_cost,
                });
            }
            if bypassed {
                let id = arena.len();
                open.push(key(&node, id));
                arena.push(Some(node));
                continue;
            }
            for child in children {
                let id = arena.len();
                open.push(key(&child, id));
                arena.push(Some(child));
                self.counters.generated += 1;
            }
        }
        // Every branch closed: no collision-free solution within the step limit.
        (None, Status::Failed, lb0)
    }
}

/// Runs CBS on `problem` and packages the result with MAPF statistics.
pub fn plan_cbs(problem: &Problem, cfg: &CbsConfig) -> PlanOutcome {
    let clock = Instant::now();
    let mut cbs = Cbs::new(problem, cfg.clone());
    let (paths, status, lower_bound) = cbs.solve();
    let (soc, makespan) = match &paths {
        Some(p) => {
            let (s, m) = soc_makespan(p);
            (Some(s), Some(m))
        }
        None => (None, None),
    };
    PlanOutcome {
        paths: paths.map(|p| problem.to_positions(&p)),
        stats: PlanStats {
            algo: Algo::Cbs,
            status,
            optimal: status == Status::Solved,
            soc,
            soc_lb: problem.soc_lb(),
            lower_bound,
            makespan,
            comp_time: clock.elapsed().as_secs_f64(),
            low_level_expanded: cbs.search.expanded,
            high_level_generated: cbs.counters.generated,
            colliding_pairs: 0,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::joint::{joint_optimal, JointResult};
    use pgl_env::{Dims, Grid, Pos};

    fn corridor(bay: i32, len: i32) -> Problem {
        let mut g = Grid::empty(Dims::new(len as usize, 2, 1));
        for x in (0..len).filter(|&x| x != bay) {
            g.set_blocked(Pos::new(x, 1, 0), true);
        }
        Problem::new(
            &g,
            &[Pos::new(0, 0, 0), Pos::new(len - 1, 0, 0)],
            &[Pos::new(len - 1, 0, 0), Pos::new(0, 0, 0)],
            50,
        )
        .unwrap()
    }

    #[test]
    fn solves_what_prioritised_planning_cannot_and_matches_brute_force() {
        for cfg in [
            CbsConfig::default(),
            CbsConfig {
                prioritize_conflicts: false,
                bypass: false,
                ..CbsConfig::default()
            },
        ] {
            let pr = corridor(2, 5);
            let out = plan_cbs(&pr, &cfg);
            assert_eq!(out.stats.status, Status::Solved);
            assert!(out.stats.optimal);
            let JointResult::Optimal { soc, .. } = joint_optimal(&pr, 100_000) else {
                panic!("joint search failed");
            };
            assert_eq!(out.stats.soc, Some(soc));
            assert_eq!(out.stats.lower_bound, soc);
        }
    }

    #[test]
    fn proves_infeasibility_and_reports_budget_exhaustion() {
        // Head-on in a 1-wide corridor: every branch closes (within the step limit).
        let g = Grid::empty(Dims::new(3, 1, 1));
        let pr = Problem::new(
            &g,
            &[Pos::new(0, 0, 0), Pos::new(2, 0, 0)],
            &[Pos::new(2, 0, 0), Pos::new(0, 0, 0)],
            8,
        )
        .unwrap();
        let out = plan_cbs(&pr, &CbsConfig::default());
        assert_eq!(out.stats.status, Status::Failed);
        assert!(out.paths.is_none());
        // A budget of one node stops at the root with the root cost as the bound.
        let pr = corridor(2, 7);
        let cfg = CbsConfig {
            max_nodes: 1,
            ..CbsConfig::default()
        };
        let out = plan_cbs(&pr, &cfg);
        assert_eq!(out.stats.status, Status::BudgetExhausted);
        assert!(!out.stats.optimal && out.paths.is_none());
        assert_eq!(out.stats.lower_bound, out.stats.soc_lb);
    }
}
