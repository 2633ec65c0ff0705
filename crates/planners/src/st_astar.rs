//! Space-time A*: the single-UAV search under time-indexed constraints, the low level of both
//! prioritised planning and CBS.
//!
//! States are `(cell, t)`; each step a UAV moves to a free 6-neighbour or stays. The
//! heuristic is the exact goal distance (BFS), so it is admissible and consistent and A* is
//! optimal: the returned path minimises the arrival time at the target. Because a UAV that
//! enters its target is finished and never leaves (the environment's rule), the target may
//! only be entered at or after [`Constraints::earliest_finish`], and entering it ends the
//! search. Among paths with the minimal arrival time the search returns one with the fewest
//! soft conflicts from an optional [`ConflictTable`] (the lexicographic cost
//! `(arrival, conflicts)` is additive and the conflict heuristic 0 is admissible), ties broken
//! towards deeper states and then first-in.
//!
//! Once `t` passes every constraint's horizon the problem no longer depends on time, so
//! states `(c, t)` and `(c, t')` beyond it are merged: an unsolvable query ends after
//! O(cells) expansions instead of O(cells × step limit). The open list, node arena and state
//! table are kept across calls, so repeated searches (CBS) allocate nothing in steady state.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use crate::constraints::{ConflictTable, Constraints};
use crate::graph::{Cell, GoalDistances, Graph, NONE};
use crate::hash::{key, FastMap};

/// One single-UAV query.
#[derive(Clone, Copy)]
pub struct Query<'a> {
    /// Where the UAV is at `t = 0`.
    pub start: Cell,
    /// Its target (entered once, at the end).
    pub goal: Cell,
    /// Exact distances to `goal`.
    pub h: &'a GoalDistances,
    /// Hard constraints (reservations, CBS constraints).
    pub constraints: &'a Constraints,
    /// Other UAVs' paths, for tie-breaking towards fewer collisions.
    pub conflicts: Option<&'a ConflictTable>,
    /// Latest allowed arrival time (the episode step limit).
    pub max_t: u32,
}

#[derive(Clone, Copy, Debug)]
struct Node {
    cell: Cell,
    t: u32,
    conflicts: u32,
    parent: u32,
}

/// Reusable space-time A* buffers.
#[derive(Default)]
pub struct SpaceTimeAStar {
    nodes: Vec<Node>,
    open: BinaryHeap<Reverse<(u64, u32)>>,
    /// State key → index of the best node found for it.
    best: FastMap<u64, u32>,
    /// Expansions over the lifetime of this searcher.
    pub expanded: u64,
}

const T_BITS: u32 = 21;
const T_MASK: u64 = (1 << T_BITS) - 1;

/// Open-list priority: smaller f first, then fewer conflicts, then larger t.
#[inline]
fn priority(f: u32, conflicts: u32, t: u32) -> u64 {
    ((f as u64) << (2 * T_BITS)) | ((conflicts as u64).min(T_MASK) << T_BITS) | (T_MASK - t as u64)
}

impl SpaceTimeAStar {
    /// A searcher with empty buffers.
    pub fn new() -> Self {
        Self::default()
    }

    /// The minimum-arrival-time path `start ..= goal` (positions at `t = 0..=arrival`) that
    /// satisfies the constraints, or `None` when none arrives by `max_t`.
    pub fn search(&mut self, graph: &Graph, q: Query<'_>) -> Option<Vec<Cell>> {
        self.search_with_conflicts(graph, q).map(|(p, _)| p)
    }

    /// As [`SpaceTimeAStar::search`], also returning the path's soft-conflict count.
    pub fn search_with_conflicts(
        &mut self,
        graph: &Graph,
        q: Query<'_>,
    ) -> Option<(Vec<Cell>, u32)> {
        let earliest = q.constraints.earliest_finish(q.goal);
        if earliest == NONE || earliest > q.max_t {
            return None;
        }
        if q.start == q.goal {
            // Finished at t = 0 and never moves again.
            return (earliest == 0).then(|| (vec![q.start], 0));
        }
        let h0 = q.h.get(q.start);
        if h0 == NONE || h0 > q.max_t {
            return None;
        }
        let static_after = q
            .constraints
            .horizon()
            .max(q.conflicts.map_or(0, |c| c.horizon()))
            + 1;
        let state = |c: Cell, t: u32| key(c, t.min(static_after));

        self.nodes.clear();
        self.open.clear();
        self.best.clear();
        self.nodes.push(Node {
            cell: q.start,
            t: 0,
            conflicts: 0,
            parent: NONE,
        });
        self.best.insert(state(q.start, 0), 0);
        self.open.push(Reverse((priority(h0, 0, 0), 0)));

        while let Some(Reverse((_, idx))) = self.open.pop() {
            let node = self.nodes[idx as usize];
            if self.best.get(&state(node.cell, node.t)) != Some(&idx) {
                continue; // superseded by a better node for the same state
            }
            if node.cell == q.goal {
                return Some((self.path_to(idx), node.conflicts));
            }
            self.expanded += 1;
            let t1 = node.t + 1;
            if t1 > q.max_t {
                continue;
            }
            let stay = std::iter::once(node.cell);
            for next in graph.neighbours(node.cell).chain(stay) {
                let h = q.h.get(next);
                if h == NONE || t1 + h > q.max_t {
                    continue;
                }
                if next == q.goal && t1 < earliest {
                    continue;
                }
                if !q.constraints.vertex_ok(next, t1)
                    || (next != node.cell && !q.constraints.edge_ok(node.cell, next, node.t))
                {
                    continue;
                }
                let mut conflicts = node.conflicts;
                if let Some(cat) = q.conflicts {
                    conflicts += cat.count(node.cell, next, node.t);
                    if next == q.goal {
                        conflicts += cat.count_after(next, t1);
                    }
                }
                let s = state(next, t1);
                if let Some(&old) = self.best.get(&s) {
                    let o = self.nodes[old as usize];
                    if (o.t, o.conflicts) <= (t1, conflicts) {
                        continue;
                    }
                }
                let new = self.nodes.len() as u32;
                self.nodes.push(Node {
                    cell: next,
                    t: t1,
                    conflicts,
                    parent: idx,
                });
                self.best.insert(s, new);
                self.open
                    .push(Reverse((priority(t1 + h, conflicts, t1), new)));
            }
        }
        None
    }

    fn path_to(&self, mut idx: u32) -> Vec<Cell> {
        let mut path = Vec::with_capacity(self.nodes[idx as usize].t as usize + 1);
        while idx != NONE {
            let n = self.nodes[idx as usize];
            path.push(n.cell);
            idx = n.parent;
        }
        path.reverse();
        path
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pgl_env::{Dims, Grid, Pos};

    fn line(n: usize) -> (Graph, impl Fn(i32) -> Cell) {
        let graph = Graph::new(&Grid::empty(Dims::new(n, 1, 1)));
        let g2 = graph.clone();
        (graph, move |x| g2.cell(Pos::new(x, 0, 0)).unwrap())
    }

    #[test]
    fn unconstrained_is_shortest() {
        let graph = Graph::new(&Grid::empty(Dims::cube(4)));
        let s = graph.cell(Pos::new(0, 0, 0)).unwrap();
        let g = graph.cell(Pos::new(3, 2, 1)).unwrap();
        let h = GoalDistances::new(&graph, g);
        let c = Constraints::new();
        let mut a = SpaceTimeAStar::new();
        let q = Query {
            start: s,
            goal: g,
            h: &h,
            constraints: &c,
            conflicts: None,
            max_t: 200,
        };
        let p = a.search(&graph, q).unwrap();
        assert_eq!(p.len(), 7);
        assert_eq!((p[0], p[6]), (s, g));
    }

    fn query<'a>(
        s: Cell,
        g: Cell,
        h: &'a GoalDistances,
        c: &'a Constraints,
        max_t: u32,
    ) -> Query<'a> {
        Query {
            start: s,
            goal: g,
            h,
            constraints: c,
            conflicts: None,
            max_t,
        }
    }

    #[test]
    fn waits_for_a_vertex_constraint_and_respects_late_goal_constraints() {
        let (graph, c) = line(4);
        let h = GoalDistances::new(&graph, c(3));
        let mut cons = Constraints::new();
        cons.forbid_vertex(c(1), 1);
        let mut a = SpaceTimeAStar::new();
        let p = a.search(&graph, query(c(0), c(3), &h, &cons, 200)).unwrap();
        assert_eq!(p, vec![c(0), c(0), c(1), c(2), c(3)]);
        // Someone passes the target at t = 6: the UAV may only enter at t = 7.
        cons.forbid_vertex(c(3), 6);
        let p = a.search(&graph, query(c(0), c(3), &h, &cons, 200)).unwrap();
        assert_eq!(p.len(), 8);
        assert_eq!(p[7], c(3));
        assert!(p[..7].iter().all(|&x| x != c(3)));
        // Too late for the step limit.
        assert!(a.search(&graph, query(c(0), c(3), &h, &cons, 6)).is_none());
    }

    #[test]
    fn edge_constraint_and_permanent_block() {
        let (graph, c) = line(3);
        let h = GoalDistances::new(&graph, c(2));
        let mut cons = Constraints::new();
        cons.forbid_edge(c(0), c(1), 0);
        let mut a = SpaceTimeAStar::new();
        let p = a.search(&graph, query(c(0), c(2), &h, &cons, 200)).unwrap();
        assert_eq!(p, vec![c(0), c(0), c(1), c(2)]);
        // A finished UAV in the corridor: no path ever, found quickly thanks to state merging.
        cons.forbid_from(c(1), 3);
        cons.forbid_vertex(c(1), 1);
        cons.forbid_vertex(c(1), 2);
        let before = a.expanded;
        assert!(a
            .search(&graph, query(c(0), c(2), &h, &cons, 200))
            .is_none());
        assert!(a.expanded - before < 20);
    }

    #[test]
    fn prefers_the_path_with_fewer_soft_conflicts() {
        // 3 × 2 grid: two shortest routes from (0,0) to (2,1); another UAV sits on the lower one.
        let graph = Graph::new(&Grid::empty(Dims::new(3, 2, 1)));
        let at = |x, y| graph.cell(Pos::new(x, y, 0)).unwrap();
        let h = GoalDistances::new(&graph, at(2, 1));
        let cons = Constraints::new();
        let mut cat = ConflictTable::new();
        cat.add_path(&[at(1, 0), at(1, 0), at(2, 0)]);
        let mut a = SpaceTimeAStar::new();
        let q = Query {
            start: at(0, 0),
            goal: at(2, 1),
            h: &h,
            constraints: &cons,
            conflicts: Some(&cat),
            max_t: 200,
        };
        let (p, k) = a.search_with_conflicts(&graph, q).unwrap();
        assert_eq!(k, 0);
        assert_eq!(p.len(), 4);
        assert_eq!(p[1], at(0, 1));
    }
}
