//! Conflict detection between planned paths, by the environment's own rules
//! (`pgl_env::rules::check_paths`, architecture invariant: one set of collision rules).
//!
//! CBS and the independent-A* report need, for each pair of UAVs whose paths collide, the first
//! time they do, turned into something a single-UAV search can be told to avoid: a vertex
//! conflict (each UAV's voxel at time `t`) or an edge conflict (each UAV's move between `t - 1`
//! and `t`, a swap). Paths are in [`Cell`]s and end at the target, where a finished UAV stays.

use pgl_env::{check_paths, CollisionKind, Pos};

use crate::graph::Cell;
use crate::problem::{Problem, D_MIN};

/// What two UAVs do wrong at one time step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConflictKind {
    /// Too close at time `t`: UAV `a` is at `cell_a`, UAV `b` at `cell_b` (the same voxel for
    /// `d_min = 1`).
    Vertex {
        /// Where UAV `a` is.
        cell_a: Cell,
        /// Where UAV `b` is.
        cell_b: Cell,
    },
    /// The UAVs swap voxels between `t - 1` and `t`: `a` moves `a_from → a_to`, `b` the reverse.
    Edge {
        /// UAV `a`'s voxel at `t - 1`.
        a_from: Cell,
        /// UAV `a`'s voxel at `t`.
        a_to: Cell,
        /// UAV `b`'s voxel at `t - 1`.
        b_from: Cell,
        /// UAV `b`'s voxel at `t`.
        b_to: Cell,
    },
}

/// The first conflict of one pair of UAVs (`a < b`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Conflict {
    /// The lower-numbered UAV.
    pub a: usize,
    /// The higher-numbered UAV.
    pub b: usize,
    /// Time index of the second configuration involved.
    pub t: u32,
    /// Vertex or edge conflict, with the voxels involved.
    pub kind: ConflictKind,
}

#[inline]
fn at(path: &[Cell], t: usize) -> Cell {
    path[t.min(path.len() - 1)]
}

/// The first conflict of every colliding pair, ordered by time then by pair.
pub fn first_conflicts(problem: &Problem, paths: &[Vec<Cell>]) -> Vec<Conflict> {
    let graph = problem.graph();
    let pos: Vec<Vec<Pos>> = paths
        .iter()
        .map(|p| p.iter().map(|&c| graph.pos(c)).collect())
        .collect();
    let mut out: Vec<Conflict> = Vec::new();
    for c in check_paths(problem.grid(), &pos, D_MIN) {
        let Some(b) = c.other else {
            // Planned paths never leave free space; nothing a pairwise split could fix.
            debug_assert!(false, "planned path violates a single-UAV rule: {c:?}");
            continue;
        };
        let (a, t) = (c.uav, c.t);
        if out.iter().any(|o| o.a == a && o.b == b) {
            continue; // only the first conflict of each pair
        }
        let kind = match c.kind {
            CollisionKind::SameVoxel => ConflictKind::Vertex {
                cell_a: at(&paths[a], t),
                cell_b: at(&paths[b], t),
            },
            CollisionKind::Swap => ConflictKind::Edge {
                a_from: at(&paths[a], t - 1),
                a_to: at(&paths[a], t),
                b_from: at(&paths[b], t - 1),
                b_to: at(&paths[b], t),
            },
            CollisionKind::OutOfBounds | CollisionKind::Obstacle => continue,
        };
        out.push(Conflict {
            a,
            b,
            t: t as u32,
            kind,
        });
    }
    out.sort_by_key(|c| (c.t, c.a, c.b));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use pgl_env::{Dims, Grid};

    #[test]
    fn finds_vertex_swap_and_finished_uav_conflicts() {
        let g = Grid::empty(Dims::new(4, 2, 1));
        let pr = Problem::new(
            &g,
            &[Pos::new(0, 0, 0), Pos::new(1, 0, 0), Pos::new(3, 1, 0)],
            &[Pos::new(2, 0, 0), Pos::new(0, 0, 0), Pos::new(1, 1, 0)],
            200,
        )
        .unwrap();
        let c = |x, y| pr.graph().cell(Pos::new(x, y, 0)).unwrap();
        // 0 and 1 swap at t = 1; 2 and 1 never meet; 0 later runs into nothing.
        let paths = vec![
            vec![c(0, 0), c(1, 0), c(2, 0)],
            vec![c(1, 0), c(0, 0)],
            vec![c(3, 1), c(2, 1), c(1, 1)],
        ];
        let cs = first_conflicts(&pr, &paths);
        assert_eq!(cs.len(), 1);
        assert_eq!((cs[0].a, cs[0].b, cs[0].t), (0, 1, 1));
        assert!(
            matches!(cs[0].kind, ConflictKind::Edge { a_from, a_to, .. } if a_from == c(0, 0) && a_to == c(1, 0))
        );
        // UAV 2 flies through the target of a finished UAV 1 at t = 3.
        let paths = vec![
            vec![c(0, 0), c(0, 1), c(1, 1), c(2, 1), c(2, 0)],
            vec![c(1, 0)],
            vec![c(3, 1), c(3, 0), c(2, 0), c(1, 0), c(1, 1)],
        ];
        let cs = first_conflicts(&pr, &paths);
        let pairs: Vec<_> = cs.iter().map(|k| (k.a, k.b, k.t)).collect();
        assert_eq!(pairs, vec![(1, 2, 3)]);
    }
}
