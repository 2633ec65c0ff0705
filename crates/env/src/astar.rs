//! A* on the 6-connected voxel grid: the reference paths P_ref of the prior, computed once per
//! episode at reset, and the single-agent search used by the planners.
//!
//! Contract: moves cost 1, plus (optionally) a clearance cost `w * max(0, r - d_o(next)) / r`
//! on entering a voxel whose distance to the nearest obstacle `d_o` (from the
//! [`DistanceField`]) is below `r`. The heuristic is the Manhattan distance, which never
//! overestimates (every move changes one coordinate by one and costs at least 1) and is
//! consistent (it changes by at most 1 per move), so the first expansion of the goal is optimal.
//! Ties on `f` prefer the larger `g` (deeper, nearer the goal), then the smaller flat index,
//! so results do not depend on heap internals.
//!
//! Implementation: flat arrays indexed by voxel with a generation stamp (no clearing between
//! searches) and a binary heap. [`AstarSearcher`] keeps the buffers for repeated searches.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use serde::{Deserialize, Serialize};

use crate::distance::DistanceField;
use crate::grid::{Dims, Grid, Pos};

/// Optional cost terms of A*.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AstarOptions {
    /// Weight `w` of the clearance cost (default 0: plain shortest paths).
    pub clearance_weight: f32,
    /// Radius `r` below which the clearance cost applies, in voxels (default 3, = r_o).
    pub clearance_radius: f32,
}

impl Default for AstarOptions {
    fn default() -> Self {
        Self {
            clearance_weight: 0.0,
            clearance_radius: 3.0,
        }
    }
}

/// Shortest 6-connected path from `start` to `goal`, both included; `None` when either is not a
/// free voxel or no path exists. `start == goal` gives `[start]`.
pub fn astar(grid: &Grid, start: Pos, goal: Pos) -> Option<Vec<Pos>> {
    let mut s = AstarSearcher::new(grid.dims());
    let mut out = Vec::new();
    s.search(grid, None, start, goal, AstarOptions::default(), &mut out)
        .then_some(out)
}

/// [`astar`] with a clearance cost; `df` must be the field of `grid`.
pub fn astar_with(
    grid: &Grid,
    df: &DistanceField,
    start: Pos,
    goal: Pos,
    opts: AstarOptions,
) -> Option<Vec<Pos>> {
    let mut s = AstarSearcher::new(grid.dims());
    let mut out = Vec::new();
    s.search(grid, Some(df), start, goal, opts, &mut out)
        .then_some(out)
}

#[derive(Clone, Copy, Debug)]
struct Node {
    f: f32,
    g: f32,
    idx: u32,
}

impl PartialEq for Node {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Node {}
impl PartialOrd for Node {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Node {
    /// Max-heap order: the "greatest" node is popped first, i.e. smallest f, then largest g,
    /// then smallest index.
    fn cmp(&self, o: &Self) -> Ordering {
        o.f.total_cmp(&self.f)
            .then(self.g.total_cmp(&o.g))
            .then(o.idx.cmp(&self.idx))
    }
}

/// A* with reusable buffers: repeated searches on grids of the same size allocate nothing
/// beyond the output path.
#[derive(Clone, Debug)]
pub struct AstarSearcher {
    dims: Dims,
    g: Vec<f32>,
    parent: Vec<u32>,
    /// `stamp[i] == gen` ⇔ `g[i]`/`parent[i]` belong to the current search.
    stamp: Vec<u32>,
    closed: Vec<u32>,
    gen: u32,
    heap: BinaryHeap<Node>,
    expanded: usize,
}

impl AstarSearcher {
    /// Buffers for grids of `dims`.
    pub fn new(dims: Dims) -> Self {
        let n = dims.len();
        Self {
            dims,
            g: vec![0.0; n],
            parent: vec![0; n],
            stamp: vec![0; n],
            closed: vec![0; n],
            gen: 0,
            heap: BinaryHeap::new(),
            expanded: 0,
        }
    }

    /// Number of nodes expanded by the last search (for benchmarks and tests).
    pub fn expanded(&self) -> usize {
        self.expanded
    }

    /// Searches `start → goal`; on success writes the path (start and goal included) to `out`
    /// and returns `true`. `df` is needed only when `opts.clearance_weight > 0`; without it the
    /// clearance cost is skipped.
    pub fn search(
        &mut self,
        grid: &Grid,
        df: Option<&DistanceField>,
        start: Pos,
        goal: Pos,
        opts: AstarOptions,
        out: &mut Vec<Pos>,
    ) -> bool {
        out.clear();
        self.expanded = 0;
        if grid.dims() != self.dims {
            *self = Self::new(grid.dims());
        }
        if !grid.is_free(start) || !grid.is_free(goal) {
            return false;
        }
        self.gen = self.gen.wrapping_add(1);
        if self.gen == 0 {
            // Stamps wrapped around: old stamps could alias the new generation.
            self.stamp.fill(0);
            self.closed.fill(0);
            self.gen = 1;
        }
        let gen = self.gen;
        let d = self.dims;
        let clear = match df {
            Some(df) if opts.clearance_weight > 0.0 && opts.clearance_radius > 0.0 => Some(df),
            _ => None,
        };
        let s = d.index(start);
        let goal_i = d.index(goal);
        self.heap.clear();
        self.g[s] = 0.0;
        self.stamp[s] = gen;
        self.parent[s] = s as u32;
        self.heap.push(Node {
            f: start.manhattan(goal) as f32,
            g: 0.0,
            idx: s as u32,
        });
        let (nx, ny, nz) = (d.nx as i32, d.ny as i32, d.nz as i32);
        let strides = [
            1isize,
            -1,
            d.nx as isize,
            -(d.nx as isize),
            (d.nx * d.ny) as isize,
            -((d.nx * d.ny) as isize),
        ];
        while let Some(Node { g, idx, .. }) = self.heap.pop() {
            let i = idx as usize;
            if self.closed[i] == gen {
                continue;
            }
            self.closed[i] = gen;
            self.expanded += 1;
            if i == goal_i {
                let mut cur = i;
                out.push(d.pos(cur));
                while cur != s {
                    cur = self.parent[cur] as usize;
                    out.push(d.pos(cur));
                }
                out.reverse();
                return true;
            }
            let p = d.pos(i);
            let inside = [
                p.x + 1 < nx,
                p.x > 0,
                p.y + 1 < ny,
                p.y > 0,
                p.z + 1 < nz,
                p.z > 0,
            ];
            for k in 0..6 {
                if !inside[k] {
                    continue;
                }
                let j = (i as isize + strides[k]) as usize;
                if grid.is_blocked_index(j) || self.closed[j] == gen {
                    continue;
                }
                let mut step = 1.0f32;
                if let Some(df) = clear {
                    let gap = opts.clearance_radius - df.at_index(j);
                    if gap > 0.0 {
                        step += opts.clearance_weight * gap / opts.clearance_radius;
                    }
                }
                let ng = g + step;
                if self.stamp[j] != gen || ng < self.g[j] {
                    self.stamp[j] = gen;
                    self.g[j] = ng;
                    self.parent[j] = i as u32;
                    let h = d.pos(j).manhattan(goal) as f32;
                    self.heap.push(Node {
                        f: ng + h,
                        g: ng,
                        idx: j as u32,
                    });
                }
            }
        }
        false
    }
}

/// Breadth-first distances (in moves) from `start` to every voxel; `u32::MAX` where unreachable.
/// The ground truth A* is tested against, and a cheap reachability oracle.
pub fn bfs_distances(grid: &Grid, start: Pos) -> Vec<u32> {
    let d = grid.dims();
    let mut dist = vec![u32::MAX; d.len()];
    if !grid.is_free(start) {
        return dist;
    }
    let mut queue = std::collections::VecDeque::new();
    dist[d.index(start)] = 0;
    queue.push_back(start);
    while let Some(p) = queue.pop_front() {
        let dp = dist[d.index(p)];
        for q in grid.free_neighbours(p) {
            let j = d.index(q);
            if dist[j] == u32::MAX {
                dist[j] = dp + 1;
                queue.push_back(q);
            }
        }
    }
    dist
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gen::{generate_map, MapConfig, ObstacleKind};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn valid_path(grid: &Grid, path: &[Pos], start: Pos, goal: Pos) {
        assert_eq!(path.first(), Some(&start));
        assert_eq!(path.last(), Some(&goal));
        for w in path.windows(2) {
            assert_eq!(w[0].manhattan(w[1]), 1, "non-adjacent step {w:?}");
        }
        assert!(path.iter().all(|&p| grid.is_free(p)));
    }

    #[test]
    fn lengths_equal_bfs_on_random_maps() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut searcher = AstarSearcher::new(Dims::cube(12));
        let mut out = Vec::new();
        for m in 0..6 {
            let cfg = MapConfig {
                dims: Dims::cube(12),
                kind: ObstacleKind::Clutter,
                density: 0.3,
                ..MapConfig::default()
            };
            let g = generate_map(&cfg, &mut ChaCha8Rng::seed_from_u64(m)).unwrap();
            let d = g.dims();
            for _ in 0..20 {
                let a = d.pos(rng.gen_range(0..d.len()));
                let b = d.pos(rng.gen_range(0..d.len()));
                let bfs = bfs_distances(&g, a);
                let found = searcher.search(&g, None, a, b, AstarOptions::default(), &mut out);
                let truth = if g.is_free(b) {
                    bfs[d.index(b)]
                } else {
                    u32::MAX
                };
                if truth == u32::MAX {
                    assert!(!found, "found a path to an unreachable goal");
                } else {
                    assert!(found);
                    valid_path(&g, &out, a, b);
                    assert_eq!(out.len() as u32 - 1, truth);
                }
            }
        }
    }

    #[test]
    fn trivial_and_blocked_cases() {
        let mut g = Grid::empty(Dims::cube(4));
        let p = Pos::new(1, 1, 1);
        assert_eq!(astar(&g, p, p), Some(vec![p]));
        let q = Pos::new(3, 3, 3);
        assert_eq!(astar(&g, p, q).unwrap().len(), 7);
        g.set_blocked(q, true);
        assert_eq!(astar(&g, p, q), None);
        assert_eq!(astar(&g, Pos::new(-1, 0, 0), p), None);
    }

    #[test]
    fn deterministic_ties() {
        let g = Grid::empty(Dims::cube(6));
        let a = astar(&g, Pos::new(0, 0, 0), Pos::new(5, 5, 5)).unwrap();
        for _ in 0..3 {
            assert_eq!(astar(&g, Pos::new(0, 0, 0), Pos::new(5, 5, 5)).unwrap(), a);
        }
    }

    #[test]
    fn clearance_cost_keeps_away_from_walls() {
        // The straight route along the y = 0 face hugs the boundary; with a clearance cost the
        // path should move inward.
        let g = Grid::empty(Dims::cube(9));
        let df = DistanceField::new(&g);
        let (s, t) = (Pos::new(0, 0, 4), Pos::new(8, 0, 4));
        let plain = astar_with(&g, &df, s, t, AstarOptions::default()).unwrap();
        assert!(plain.iter().all(|p| p.y == 0));
        let opts = AstarOptions {
            clearance_weight: 5.0,
            clearance_radius: 3.0,
        };
        let safe = astar_with(&g, &df, s, t, opts).unwrap();
        valid_path(&g, &safe, s, t);
        assert!(safe.iter().any(|p| p.y >= 2), "{safe:?}");
    }
}
