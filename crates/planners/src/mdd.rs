//! Multi-valued decision diagrams (MDDs): for one UAV, its constraints and a cost `c`, the set
//! of voxels it can occupy at each time `t = 0..=c` on *some* path of arrival time exactly `c`.
//!
//! CBS uses them to classify conflicts (Boyarski et al., "ICBS", IJCAI 2015): if a UAV's MDD
//! has a single voxel at the conflict's time (and it is the conflicting one), every optimal
//! path of that UAV goes through the conflict, so forbidding it raises the UAV's cost. A
//! conflict that does this for both UAVs is *cardinal* and splitting on it raises the node's
//! cost in both children — the choice that closes the gap to the optimum fastest.

use crate::constraints::Constraints;
use crate::graph::{Cell, GoalDistances, Graph, NONE};

/// Layered reachable sets of one UAV's optimal paths.
#[derive(Clone, Debug)]
pub struct Mdd {
    /// `levels[t]`: sorted voxels occupied at time `t` by some path of the given cost.
    levels: Vec<Vec<Cell>>,
}

impl Mdd {
    /// Builds the MDD of paths `start → goal` arriving exactly at `cost`, entering `goal`
    /// only at `cost` (a UAV that enters its target stays) and satisfying `cons`. Empty
    /// levels mean no such path exists.
    pub fn build(
        graph: &Graph,
        h: &GoalDistances,
        start: Cell,
        goal: Cell,
        cons: &Constraints,
        cost: u32,
    ) -> Mdd {
        let c = cost as usize;
        let mut levels: Vec<Vec<Cell>> = Vec::with_capacity(c + 1);
        levels.push(vec![start]);
        let allowed = |u: Cell, n: Cell, t: u32| -> bool {
            let t1 = t + 1;
            let d = h.get(n);
            d != NONE
                && t1 + d <= cost
                && (n != goal || t1 == cost)
                && cons.vertex_ok(n, t1)
                && (n == u || cons.edge_ok(u, n, t))
        };
        // Forward: everything reachable that can still arrive in time.
        for t in 0..c {
            let mut next: Vec<Cell> = Vec::new();
            for &u in &levels[t] {
                for n in graph.neighbours(u).chain(std::iter::once(u)) {
                    if allowed(u, n, t as u32) {
                        next.push(n);
                    }
                }
            }
            next.sort_unstable();
            next.dedup();
            levels.push(next);
        }
        // Backward: keep only voxels with a successor on a complete path.
        // (At level `cost` only the target itself can have passed the distance test.)
        if !levels[c].contains(&goal) {
            levels.iter_mut().for_each(Vec::clear);
            return Mdd { levels };
        }
        for t in (0..c).rev() {
            let (lo, hi) = levels.split_at_mut(t + 1);
            let after = &hi[0];
            lo[t].retain(|&u| {
                graph
                    .neighbours(u)
                    .chain(std::iter::once(u))
                    .any(|n| after.binary_search(&n).is_ok() && allowed(u, n, t as u32))
            });
        }
        Mdd { levels }
    }

    /// The cost the MDD was built for.
    pub fn cost(&self) -> u32 {
        self.levels.len() as u32 - 1
    }

    /// Whether some path exists.
    pub fn is_empty(&self) -> bool {
        self.levels[0].is_empty()
    }

    /// The voxels at time `t` (the target for `t ≥ cost`).
    pub fn level(&self, t: u32) -> &[Cell] {
        let last = self.levels.len() - 1;
        &self.levels[(t as usize).min(last)]
    }

    /// The only voxel at time `t`, if the level has exactly one.
    pub fn singleton(&self, t: u32) -> Option<Cell> {
        match self.level(t) {
            [c] => Some(*c),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pgl_env::{Dims, Grid, Pos};

    #[test]
    fn open_square_has_wide_levels_and_a_corridor_has_narrow_ones() {
        let graph = Graph::new(&Grid::empty(Dims::new(3, 3, 1)));
        let at = |x, y| graph.cell(Pos::new(x, y, 0)).unwrap();
        let h = GoalDistances::new(&graph, at(2, 2));
        let cons = Constraints::new();
        let m = Mdd::build(&graph, &h, at(0, 0), at(2, 2), &cons, 4);
        let widths: Vec<usize> = (0..=4).map(|t| m.level(t).len()).collect();
        assert_eq!(widths, vec![1, 2, 3, 2, 1]);
        assert_eq!(m.singleton(4), Some(at(2, 2)));
        // With one spare step the UAV may also wait: level 1 holds the start too.
        let m5 = Mdd::build(&graph, &h, at(0, 0), at(2, 2), &cons, 5);
        assert!(m5.level(1).contains(&at(0, 0)));
        // Cost below the distance: empty.
        assert!(Mdd::build(&graph, &h, at(0, 0), at(2, 2), &cons, 3).is_empty());
    }

    #[test]
    fn constraints_prune_levels() {
        let graph = Graph::new(&Grid::empty(Dims::new(3, 2, 1)));
        let at = |x, y| graph.cell(Pos::new(x, y, 0)).unwrap();
        let h = GoalDistances::new(&graph, at(2, 1));
        let mut cons = Constraints::new();
        cons.forbid_vertex(at(1, 0), 1);
        let m = Mdd::build(&graph, &h, at(0, 0), at(2, 1), &cons, 3);
        assert_eq!(m.singleton(1), Some(at(0, 1)));
        assert_eq!(m.singleton(2), Some(at(1, 1)));
    }
}
