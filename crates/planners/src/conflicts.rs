//! Conflict detection between planned paths, by the environment's own rules
//! (`pgl_env::rules::check_positions` / `check_transition`, applied pair by pair; architecture
//! invariant: one set of collision rules).
//!
//! CBS and the independent-A* report need, for each pair of UAVs whose paths collide, the first
//! time they do, turned into something a single-UAV search can be told to avoid: a vertex
//! conflict (each UAV's voxel at time `t`) or an edge conflict (each UAV's move between `t - 1`
//! and `t`, a swap). Paths are in [`Cell`]s and end at the target, where a finished UAV stays.

use std::borrow::Borrow;

use pgl_env::{check_positions, check_transition, Collision, CollisionKind};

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

/// The first conflict between UAV `a`'s path `pa` and UAV `b`'s path `pb` (`a < b`), by the
/// environment's rules applied to the pair alone (`check_positions` at `t = 0`, then
/// `check_transition` step by step; the shorter path stays at its end). `scratch` is reused.
pub fn pair_first_conflict(
    problem: &Problem,
    (a, pa): (usize, &[Cell]),
    (b, pb): (usize, &[Cell]),
    scratch: &mut Vec<Collision>,
) -> Option<Conflict> {
    debug_assert!(a < b);
    let graph = problem.graph();
    let grid = problem.grid();
    let horizon = pa.len().max(pb.len());
    let pos = |t: usize| [graph.pos(at(pa, t)), graph.pos(at(pb, t))];
    let mut prev = pos(0);
    scratch.clear();
    check_positions(grid, &prev, D_MIN, 0, scratch);
    let mut t = 0;
    loop {
        // Pairwise kinds only: planned paths never leave free space.
        if let Some(c) = scratch.iter().find(|c| c.other.is_some()) {
            let kind = match c.kind {
                CollisionKind::Swap => ConflictKind::Edge {
                    a_from: at(pa, t - 1),
                    a_to: at(pa, t),
                    b_from: at(pb, t - 1),
                    b_to: at(pb, t),
                },
                _ => ConflictKind::Vertex {
                    cell_a: at(pa, t),
                    cell_b: at(pb, t),
                },
            };
            return Some(Conflict {
                a,
                b,
                t: t as u32,
                kind,
            });
        }
        debug_assert!(scratch.is_empty(), "planned path breaks a single-UAV rule");
        t += 1;
        if t >= horizon {
            return None;
        }
        let next = pos(t);
        scratch.clear();
        check_transition(grid, &prev, &next, D_MIN, t, scratch);
        prev = next;
    }
}

fn sort(conflicts: &mut [Conflict]) {
    conflicts.sort_unstable_by_key(|c| (c.t, c.a, c.b));
}

/// The first conflict of every colliding pair, ordered by time then by pair.
pub fn first_conflicts<P: Borrow<Vec<Cell>>>(problem: &Problem, paths: &[P]) -> Vec<Conflict> {
    let mut out = Vec::new();
    let mut scratch = Vec::new();
    for a in 0..paths.len() {
        for b in a + 1..paths.len() {
            out.extend(pair_first_conflict(
                problem,
                (a, paths[a].borrow()),
                (b, paths[b].borrow()),
                &mut scratch,
            ));
        }
    }
    sort(&mut out);
    out
}

/// [`first_conflicts`] after only UAV `agent`'s path changed: the pairs without `agent` keep
/// their conflicts from `before`, the pairs with it are checked again. O(N·T) instead of
/// O(N²·T), which is what CBS pays per child.
pub fn update_conflicts<P: Borrow<Vec<Cell>>>(
    problem: &Problem,
    before: &[Conflict],
    paths: &[P],
    agent: usize,
) -> Vec<Conflict> {
    let mut out: Vec<Conflict> = before
        .iter()
        .filter(|c| c.a != agent && c.b != agent)
        .copied()
        .collect();
    let mut scratch = Vec::new();
    let mine = (agent, paths[agent].borrow().as_slice());
    for (other, p) in paths.iter().enumerate() {
        let theirs = (other, p.borrow().as_slice());
        let found = match other.cmp(&agent) {
            std::cmp::Ordering::Less => pair_first_conflict(problem, theirs, mine, &mut scratch),
            std::cmp::Ordering::Greater => pair_first_conflict(problem, mine, theirs, &mut scratch),
            std::cmp::Ordering::Equal => None,
        };
        out.extend(found);
    }
    sort(&mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use pgl_env::{check_paths, Dims, Grid, Pos};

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

    /// Random walks (moves and waits) of 5 UAVs on a 4 × 4 × 2 grid: the pairwise scan finds
    /// exactly the first pairwise collision `check_paths` reports for each pair, and the
    /// incremental update equals a full recomputation.
    #[test]
    fn pairwise_scan_agrees_with_check_paths_and_updates_incrementally() {
        use rand::{Rng, SeedableRng};
        let g = Grid::empty(Dims::new(4, 4, 2));
        let starts: Vec<Pos> = (0..5).map(|i| Pos::new(i % 4, i / 4, 0)).collect();
        let targets: Vec<Pos> = (0..5).map(|i| Pos::new(i % 4, 3 - i / 4, 1)).collect();
        let pr = Problem::new(&g, &starts, &targets, 200).unwrap();
        let graph = pr.graph();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let walk = |rng: &mut rand_chacha::ChaCha8Rng, a: usize| -> Vec<Cell> {
            let mut p = vec![pr.start(a)];
            for _ in 0..rng.gen_range(0..12) {
                let c = *p.last().unwrap();
                let ns: Vec<Cell> = graph.neighbours(c).chain([c]).collect();
                p.push(ns[rng.gen_range(0..ns.len())]);
            }
            p
        };
        let mut total = 0;
        for _ in 0..200 {
            let mut paths: Vec<Vec<Cell>> = (0..5).map(|a| walk(&mut rng, a)).collect();
            let found = first_conflicts(&pr, &paths);
            let pos: Vec<Vec<Pos>> = paths
                .iter()
                .map(|p| p.iter().map(|&c| graph.pos(c)).collect())
                .collect();
            let mut expect: Vec<(usize, usize, u32)> = Vec::new();
            for c in check_paths(&g, &pos, D_MIN) {
                let b = c.other.unwrap();
                if !expect.iter().any(|&(x, y, _)| (x, y) == (c.uav, b)) {
                    expect.push((c.uav, b, c.t as u32));
                }
            }
            expect.sort_by_key(|&(a, b, t)| (t, a, b));
            let got: Vec<_> = found.iter().map(|c| (c.a, c.b, c.t)).collect();
            assert_eq!(got, expect);
            total += got.len();
            let agent = rng.gen_range(0..5);
            paths[agent] = walk(&mut rng, agent);
            assert_eq!(
                update_conflicts(&pr, &found, &paths, agent),
                first_conflicts(&pr, &paths)
            );
        }
        assert!(total > 100, "the walks should collide often ({total})");
    }
}
