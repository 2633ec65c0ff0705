//! The search graph every planner in this crate walks: the free voxels of a `pgl_env::Grid` as
//! flat `u32` cell indices in a blocked-border padded box (neighbours by fixed offsets, no
//! bounds checks), and the exact goal-distance
//! tables (one BFS per target) that serve as the perfect heuristic of every low-level search.
//!
//! Sits between the environment's grid and the planners: built once per instance, shared
//! read-only by independent A*, space-time A*, prioritised planning, CBS and the brute-force
//! reference. Flat arrays indexed by cell keep the per-node work to a few loads.

use pgl_env::{Dims, Grid, Pos};

/// A flat cell index of the search graph (see [`Graph`]: the grid padded by one blocked voxel
/// on every side), the unit every search in this crate works in. Convert with [`Graph::cell`]
/// and [`Graph::pos`]; it is *not* `Dims::index`.
pub type Cell = u32;

/// Marks "unreachable" in [`GoalDistances`] and "none" elsewhere.
pub const NONE: u32 = u32::MAX;

/// The 6-connected free-space graph of a grid.
///
/// Layout: the grid is embedded in a box one voxel larger on every side whose border is
/// blocked, so the six neighbours of any free cell are always `cell ± 1`, `± px`, `± px·py`
/// (with `px = nx + 2`, `py = ny + 2`) and no move needs a bounds check. One byte per cell:
/// the whole graph of a 40³ map is 74 KB and stays in L2 during the searches.
#[derive(Clone, Debug)]
pub struct Graph {
    dims: Dims,
    /// `(nx + 2, ny + 2, nz + 2)`.
    padded: Dims,
    /// `free[c]`: cell `c` is inside the grid and not an obstacle.
    free: Vec<bool>,
    /// Neighbour offsets in `Action::MOVES` order: +x, -x, +y, -y, +z, -z.
    offsets: [i64; 6],
}

impl Graph {
    /// Builds the padded occupancy of `grid` (O(voxels)).
    pub fn new(grid: &Grid) -> Self {
        let dims = grid.dims();
        let padded = Dims::new(dims.nx + 2, dims.ny + 2, dims.nz + 2);
        let mut free = vec![false; padded.len()];
        let blocked = grid.blocked();
        // Rows of x are contiguous in both layouts: copy row by row.
        for z in 0..dims.nz {
            for y in 0..dims.ny {
                let src = dims.nx * (y + dims.ny * z);
                let dst = 1 + padded.nx * ((y + 1) + padded.ny * (z + 1));
                for (f, &b) in free[dst..dst + dims.nx]
                    .iter_mut()
                    .zip(&blocked[src..src + dims.nx])
                {
                    *f = !b;
                }
            }
        }
        let (px, pxy) = (padded.nx as i64, (padded.nx * padded.ny) as i64);
        Self {
            dims,
            padded,
            free,
            offsets: [1, -1, px, -px, pxy, -pxy],
        }
    }

    /// The dimensions of the (unpadded) grid.
    pub fn dims(&self) -> Dims {
        self.dims
    }

    /// Number of cells, padding included (the length of per-cell tables).
    pub fn len(&self) -> usize {
        self.free.len()
    }

    /// Whether the grid has no voxel.
    pub fn is_empty(&self) -> bool {
        self.dims.is_empty()
    }

    /// Whether `c` is a free voxel.
    #[inline]
    pub fn is_free(&self, c: Cell) -> bool {
        self.free[c as usize]
    }

    /// The free 6-neighbours of the free cell `c`, in action order (moves only; `stay` is
    /// always available separately). `c` must be free: only a free cell's neighbours are
    /// guaranteed to lie inside the padded box.
    #[inline]
    pub fn neighbours(&self, c: Cell) -> impl Iterator<Item = Cell> + '_ {
        debug_assert!(self.is_free(c));
        self.offsets.iter().filter_map(move |&o| {
            let n = (c as i64 + o) as Cell;
            self.free[n as usize].then_some(n)
        })
    }

    /// The cell of an in-bounds position, `None` outside the grid.
    pub fn cell(&self, p: Pos) -> Option<Cell> {
        self.dims.contains(p).then(|| {
            let q = Pos::new(p.x + 1, p.y + 1, p.z + 1);
            self.padded.index(q) as Cell
        })
    }

    /// The position of a cell inside the grid.
    #[inline]
    pub fn pos(&self, c: Cell) -> Pos {
        let q = self.padded.pos(c as usize);
        Pos::new(q.x - 1, q.y - 1, q.z - 1)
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
        let mut queue: Vec<Cell> = Vec::with_capacity(graph.len() / 2);
        dist[target as usize] = 0;
        queue.push(target);
        let mut head = 0;
        let free = &graph.free;
        while head < queue.len() {
            let c = queue[head];
            head += 1;
            let d = dist[c as usize] + 1;
            for &o in &graph.offsets {
                // Padding keeps `n` inside the box for every free `c`.
                let n = (c as i64 + o) as usize;
                if free[n] && dist[n] == NONE {
                    dist[n] = d;
                    queue.push(n as Cell);
                }
            }
        }
        Self { target, dist }
    }

    /// The same table from a BFS field the environment already computed for `target`
    /// (`pgl_env::Instance::target_fields`, in [`Dims::index`] order, `u32::MAX` where
    /// unreachable): a row-by-row copy into the padded layout instead of a second BFS.
    /// `field` must have `graph.dims().len()` entries.
    pub fn from_field(graph: &Graph, target: Cell, field: &[u32]) -> Self {
        let (dims, padded) = (graph.dims, graph.padded);
        assert_eq!(field.len(), dims.len(), "field of another grid size");
        let mut dist = vec![NONE; graph.len()];
        for z in 0..dims.nz {
            for y in 0..dims.ny {
                let src = dims.nx * (y + dims.ny * z);
                let dst = 1 + padded.nx * ((y + 1) + padded.ny * (z + 1));
                dist[dst..dst + dims.nx].copy_from_slice(&field[src..src + dims.nx]);
            }
        }
        debug_assert_eq!(dist[target as usize], 0);
        Self { target, dist }
    }

    /// The cell the distances lead to.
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
        assert!(!graph.is_free(blocked));
        // Round trip of positions and cells, padding excluded.
        for i in 0..g.dims().len() {
            let p = g.dims().pos(i);
            assert_eq!(graph.pos(graph.cell(p).unwrap()), p);
        }
        assert_eq!(graph.cell(Pos::new(3, 0, 0)), None);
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

    /// Against the environment's own BFS (`pgl_env::bfs_distances`) on random grids of odd
    /// shapes: same distances for every voxel, same unreachable set.
    #[test]
    fn goal_distances_equal_the_environment_bfs() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for case in 0..40 {
            let dims = Dims::new(
                rng.gen_range(1..13),
                rng.gen_range(1..9),
                rng.gen_range(1..9),
            );
            let density = [0.0, 0.2, 0.45][case % 3];
            let blocked = (0..dims.len()).map(|_| rng.gen_bool(density)).collect();
            let g = Grid::from_blocked(dims, blocked).unwrap();
            let graph = Graph::new(&g);
            let free: Vec<usize> = (0..dims.len())
                .filter(|&i| !g.is_blocked_index(i))
                .collect();
            if free.is_empty() {
                continue;
            }
            let target = dims.pos(free[rng.gen_range(0..free.len())]);
            let cell = graph.cell(target).unwrap();
            let h = GoalDistances::new(&graph, cell);
            let reference = pgl_env::bfs_distances(&g, target);
            let copied = GoalDistances::from_field(&graph, cell, &reference);
            assert_eq!(copied.dist, h.dist, "case {case}: padding included");
            for (i, &d) in reference.iter().enumerate() {
                let c = graph.cell(dims.pos(i)).unwrap();
                assert_eq!(h.get(c), d, "case {case}, voxel {:?}", dims.pos(i));
            }
        }
    }
}
