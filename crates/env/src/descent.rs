//! Shortest paths read off a BFS distance field: from any voxel, step to the neighbour one move
//! nearer the field's source until it is reached.
//!
//! This is what [`crate::astar`]'s search returns with the field itself as the heuristic (exact,
//! so only voxels of shortest paths are expanded) and the same tie rule: among the neighbours
//! one move nearer, the one with the smallest flat index ([`crate::Dims::index`] order: −z, −y,
//! −x, +x, +y, +z). With A*'s Manhattan heuristic the same tie rule can pick another of the
//! equally short paths; both have the length of the field (tested).
//!
//! Cost: one read per neighbour and move, O(path length), against A*'s expansion of every
//! voxel whose Manhattan bound ties with the path length. The instances hold the BFS field of
//! every target ([`crate::Instance::target_fields`]), so a re-planned reference path costs a
//! walk, not a search (docs/ENV.md, "Prior"); the environment's paths (`ref_path.rs`) walk only
//! until they meet the path they replace.

use crate::grid::{Dims, Pos};

/// Writes the path from `start` down `field` to the voxel where the field is 0 (start and end
/// included) into `out` and returns `true`; returns `false` with `out` empty when `start` is off
/// the grid or unreachable (`u32::MAX`). `field` must be a BFS field of 6-connected unit moves
/// on a grid of `dims` ([`crate::bfs::bfs_field`]).
pub fn descend(field: &[u32], dims: Dims, start: Pos, out: &mut Vec<Pos>) -> bool {
    out.clear();
    if !dims.contains(start) {
        return false;
    }
    debug_assert_eq!(field.len(), dims.len());
    let mut i = dims.index(start);
    let mut left = field[i];
    if left == u32::MAX {
        return false;
    }
    let mut p = start;
    out.reserve(left as usize + 1);
    out.push(p);
    while left > 0 {
        let Some((j, q)) = step_down(field, dims, i, p, left) else {
            // Not a BFS field: no neighbour one move nearer.
            debug_assert!(
                false,
                "descend: no neighbour at distance {} from {p:?}",
                left - 1
            );
            out.clear();
            return false;
        };
        i = j;
        p = q;
        left -= 1;
        out.push(p);
    }
    true
}

/// One move of [`descend`]: from voxel `p` (flat index `i`, field value `left > 0`) to the
/// neighbour at `left − 1` with the smallest flat index, as `(index, voxel)`; `None` when no
/// neighbour is one move nearer (`field` is not a BFS field).
#[inline]
pub(crate) fn step_down(
    field: &[u32],
    dims: Dims,
    i: usize,
    p: Pos,
    left: u32,
) -> Option<(usize, Pos)> {
    let want = left - 1;
    let (sx, sy) = (1usize, dims.nx);
    let sz = dims.nx * dims.ny;
    // Neighbours in increasing flat index; a step leaves the grid only where the coordinate is
    // at its bound.
    Some(if p.z > 0 && field[i - sz] == want {
        (i - sz, Pos::new(p.x, p.y, p.z - 1))
    } else if p.y > 0 && field[i - sy] == want {
        (i - sy, Pos::new(p.x, p.y - 1, p.z))
    } else if p.x > 0 && field[i - sx] == want {
        (i - sx, Pos::new(p.x - 1, p.y, p.z))
    } else if (p.x as usize) + 1 < dims.nx && field[i + sx] == want {
        (i + sx, Pos::new(p.x + 1, p.y, p.z))
    } else if (p.y as usize) + 1 < dims.ny && field[i + sy] == want {
        (i + sy, Pos::new(p.x, p.y + 1, p.z))
    } else if (p.z as usize) + 1 < dims.nz && field[i + sz] == want {
        (i + sz, Pos::new(p.x, p.y, p.z + 1))
    } else {
        return None;
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::astar::astar;
    use crate::bfs::bfs_field;
    use crate::gen::{generate_map, MapConfig, ObstacleKind};
    use crate::grid::Grid;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::cmp::Ordering;
    use std::collections::BinaryHeap;

    /// A* with an arbitrary consistent heuristic and the tie rule of [`crate::astar`]: smallest
    /// f, then largest g, then smallest flat index.
    fn astar_with_heuristic(grid: &Grid, start: Pos, goal: Pos, h: &[u32]) -> Option<Vec<Pos>> {
        #[derive(PartialEq, Eq)]
        struct Node(u32, u32, usize); // f, g, index
        impl Ord for Node {
            fn cmp(&self, o: &Self) -> Ordering {
                o.0.cmp(&self.0)
                    .then(self.1.cmp(&o.1))
                    .then(o.2.cmp(&self.2))
            }
        }
        impl PartialOrd for Node {
            fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
                Some(self.cmp(o))
            }
        }
        let d = grid.dims();
        let n = d.len();
        let (mut g, mut parent, mut closed) = (vec![u32::MAX; n], vec![0usize; n], vec![false; n]);
        let s = d.index(start);
        g[s] = 0;
        parent[s] = s;
        let mut heap = BinaryHeap::from([Node(h[s], 0, s)]);
        while let Some(Node(_, gi, i)) = heap.pop() {
            if closed[i] {
                continue;
            }
            closed[i] = true;
            if i == d.index(goal) {
                let mut path = vec![d.pos(i)];
                let mut c = i;
                while c != s {
                    c = parent[c];
                    path.push(d.pos(c));
                }
                path.reverse();
                return Some(path);
            }
            for q in grid.free_neighbours(d.pos(i)) {
                let j = d.index(q);
                if !closed[j] && gi + 1 < g[j] {
                    g[j] = gi + 1;
                    parent[j] = i;
                    heap.push(Node(gi + 1 + h[j], gi + 1, j));
                }
            }
        }
        None
    }

    /// One map of each obstacle kind (mixed, clutter, urban), `size`³, seeds `seed..seed + 3`.
    pub(crate) fn three_kinds(size: usize, seed: u64) -> impl Iterator<Item = Grid> {
        [
            ObstacleKind::Mixed,
            ObstacleKind::Clutter,
            ObstacleKind::Urban,
        ]
        .into_iter()
        .zip(seed..)
        .map(move |(kind, s)| {
            let cfg = MapConfig {
                kind,
                ..MapConfig::cube(size)
            };
            generate_map(&cfg, &mut ChaCha8Rng::seed_from_u64(s)).unwrap()
        })
    }

    /// A uniformly drawn free voxel of `grid` (which must have one).
    pub(crate) fn random_free(grid: &Grid, rng: &mut ChaCha8Rng) -> Pos {
        let d = grid.dims();
        loop {
            let p = Pos::new(
                rng.gen_range(0..d.nx as i32),
                rng.gen_range(0..d.ny as i32),
                rng.gen_range(0..d.nz as i32),
            );
            if grid.is_free(p) {
                return p;
            }
        }
    }

    #[test]
    fn descent_is_astar_with_the_exact_heuristic_and_as_short_as_manhattan_astar() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut checked = 0;
        for grid in three_kinds(16, 100) {
            for _ in 0..40 {
                let (a, b) = (random_free(&grid, &mut rng), random_free(&grid, &mut rng));
                let field = bfs_field(&grid, b);
                let mut walk = Vec::new();
                let found = descend(&field, grid.dims(), a, &mut walk);
                let reference = astar_with_heuristic(&grid, a, b, &field);
                assert_eq!(found, reference.is_some());
                let Some(reference) = reference else { continue };
                assert_eq!(walk, reference, "{a:?} -> {b:?}");
                let manhattan = astar(&grid, a, b).unwrap();
                assert_eq!(walk.len(), manhattan.len());
                assert_eq!(walk.len() as u32, field[grid.dims().index(a)] + 1);
                for w in walk.windows(2) {
                    assert_eq!(w[0].manhattan(w[1]), 1);
                    assert!(grid.is_free(w[1]));
                }
                checked += 1;
            }
        }
        assert!(checked > 100, "only {checked} reachable pairs");
    }

    #[test]
    fn unreachable_and_off_grid_starts_give_no_path() {
        let mut grid = Grid::empty(Dims::new(5, 1, 1));
        grid.set_blocked(Pos::new(2, 0, 0), true);
        let field = bfs_field(&grid, Pos::new(0, 0, 0));
        let mut out = vec![Pos::new(9, 9, 9)];
        assert!(!descend(&field, grid.dims(), Pos::new(4, 0, 0), &mut out));
        assert!(out.is_empty());
        assert!(!descend(&field, grid.dims(), Pos::new(-1, 0, 0), &mut out));
        assert!(descend(&field, grid.dims(), Pos::new(1, 0, 0), &mut out));
        assert_eq!(out, vec![Pos::new(1, 0, 0), Pos::new(0, 0, 0)]);
        assert!(descend(&field, grid.dims(), Pos::new(0, 0, 0), &mut out));
        assert_eq!(out, vec![Pos::new(0, 0, 0)]);
    }
}
