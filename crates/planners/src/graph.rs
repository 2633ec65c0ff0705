//! The search graph every planner in this crate walks: the free voxels of a `pgl_env::Grid` as
//! flat `u32` cell indices with a precomputed 6-neighbour table, and the exact goal-distance
//! tables (one BFS per target) that serve as the perfect heuristic of every low-level search.
//!
//! Sits between the environment's grid and the planners: built once per instance, shared
//! read-only by independent A*, space-time A*, prioritised planning, CBS and the brute-force
//! reference. Flat arrays indexed by cell keep the per-node work to a few loads.

use pgl_env::{Dims, Grid, Pos};

/// A flat voxel index (`Dims::index`), the unit every search in this crate works in.
pub type Cell = u32;

/// Marks "no neighbour" in [`Graph::neighbours`] and "unreachable" in [`GoalDistances`].
pub const NONE: u32 = u32::MAX;

/// The 6-connected free-space graph of a grid.
#[derive(Clone, Debug)]
pub struct Graph {
    dims: Dims,
    free: Vec<bool>,
    /// For each cell, its free neighbours in `Action::MOVES` order, `NONE` where blocked or
    /// off the grid. Obstacle cells have no neighbours.
    nbrs: Vec<[Cell; 6]>,
}

impl Graph {
    /// Builds the neighbour table of `grid` (O(voxels), one pass in index order).
    pub fn new(grid: &Grid) -> Self {
        let dims = grid.dims();
        let blocked = grid.blocked();
        let free: Vec<bool> = blocked.iter().map(|&b| !b).collect();
        let mut nbrs = vec![[NONE; 6]; dims.len()];
        let (sx, sy) = (1usize, dims.nx);
        let sz = dims.nx * dims.ny;
        let mut i = 0usize;
        for z in 0..dims.nz {
            for y in 0..dims.ny {
                for x in 0..dims.nx {
                    if free[i] {
                        // Same order as `Action::MOVES`: +x, -x, +y, -y, +z, -z.
                        let cand = [
                            (x + 1 < dims.nx).then(|| i + sx),
                            (x > 0).then(|| i - sx),
                            (y + 1 < dims.ny).then(|| i + sy),
                            (y > 0).then(|| i - sy),
                            (z + 1 < dims.nz).then(|| i + sz),
                            (z > 0).then(|| i - sz),
                        ];
                        let slot = &mut nbrs[i];
                        for (k, c) in cand.into_iter().enumerate() {
                            if let Some(j) = c.filter(|&j| free[j]) {
                                slot[k] = j as Cell;
                            }
                        }
                    }
                    i += 1;
                }
            }
        }
        Self { dims, free, nbrs }
    }

    pub fn dims(&self) -> Dims {
        self.dims
    }

    /// Number of cells (free or not).
    pub fn len(&self) -> usize {
        self.free.len()
    }

    pub fn is_empty(&self) -> bool {
        self.free.is_empty()
    }

    /// Whether `c` is a free voxel.
    #[inline]
    pub fn is_free(&self, c: Cell) -> bool {
        self.free[c as usize]
    }

    /// The free 6-neighbours of `c` (moves only; `stay` is always available separately).
    #[inline]
    pub fn neighbours(&self, c: Cell) -> impl Iterator<Item = Cell> + '_ {
        self.nbrs[c as usize].iter().copied().filter(|&n| n != NONE)
    }

    /// The cell of an in-bounds position, `None` outside the grid.
    pub fn cell(&self, p: Pos) -> Option<Cell> {
        self.dims.contains(p).then(|| self.dims.index(p) as Cell)
    }

    /// The position of a cell.
    #[inline]
    pub fn pos(&self, c: Cell) -> Pos {
        self.dims.pos(c as usize)
    }
}

/// Exact shortest-path distances (in moves) from every cell to one target, by BFS over the
/// free graph. Because every move costs 1, this is the true cost-to-go of a UAV alone: an
/// admissible, consistent and *perfect* heuristic for every search with waits.
#[derive(Clone, Debug)]
pub struct GoalDistances {
    target: Cell,
    dist: Vec<u32>,
}

impl GoalDistances {
    /// BFS from `target` (which must be a free cell of `graph`).
    pub fn new(graph: &Graph, target: Cell) -> Self {
        let mut dist = vec![NONE; graph.len()];
        // The queue is a flat array: every cell enters at most once.
        let mut queue: Vec<Cell> = Vec::with_capacity(graph.len());
        dist[target as usize] = 0;
        queue.push(target);
        let mut head = 0;
        while head < queue.len() {
            let c = queue[head];
            head += 1;
            let d = dist[c as usize] + 1;
            for &n in &graph.nbrs[c as usize] {
                if n != NONE && dist[n as usize] == NONE {
                    dist[n as usize] = d;
                    queue.push(n);
                }
            }
        }
        Self { target, dist }
    }

    pub fn target(&self) -> Cell {
        self.target
    }

    /// Moves from `c` to the target, [`NONE`] when unreachable.
    #[inline]
    pub fn get(&self, c: Cell) -> u32 {
        self.dist[c as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neighbours_respect_bounds_and_obstacles() {
        let mut g = Grid::empty(Dims::cube(3));
        g.set_blocked(Pos::new(1, 0, 0), true);
        let graph = Graph::new(&g);
        let origin = graph.cell(Pos::new(0, 0, 0)).unwrap();
        let ns: Vec<Pos> = graph.neighbours(origin).map(|c| graph.pos(c)).collect();
        assert_eq!(ns, vec![Pos::new(0, 1, 0), Pos::new(0, 0, 1)]);
        let blocked = graph.cell(Pos::new(1, 0, 0)).unwrap();
        assert_eq!(graph.neighbours(blocked).count(), 0);
    }

    #[test]
    fn goal_distances_go_around_walls() {
        // A wall at x = 1 across the whole y range for z = 0 only: the way round is over it.
        let mut g = Grid::empty(Dims::new(3, 2, 2));
        g.set_blocked(Pos::new(1, 0, 0), true);
        g.set_blocked(Pos::new(1, 1, 0), true);
        let graph = Graph::new(&g);
        let t = graph.cell(Pos::new(2, 0, 0)).unwrap();
        let h = GoalDistances::new(&graph, t);
        assert_eq!(h.get(t), 0);
        assert_eq!(h.get(graph.cell(Pos::new(0, 0, 0)).unwrap()), 4);
        assert_eq!(h.get(graph.cell(Pos::new(1, 0, 0)).unwrap()), NONE);
    }
}
