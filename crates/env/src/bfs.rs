//! Geodesic (breadth-first) distance fields: the exact number of moves from every voxel to a
//! target, `u32::MAX` where unreachable. These are the instances' target fields
//! ([`crate::Instance::target_fields`]): the geodesic shaping distance, the descent
//! re-planner's table and the planners' goal-distance heuristic. An instance needs one per UAV,
//! so they are most of the cost of making one (and of loading a suite).
//!
//! Grids up to 64 voxels along x (every grid of the paper) take a bit-parallel BFS: the free
//! voxels as one 64-bit word per row along x, and the BFS advances a whole level at a time,
//! the next frontier of a row being its own frontier shifted by ±1 in x or'ed with the
//! frontiers of the four neighbouring rows (±y, ±z), masked by the voxels not reached yet. The
//! rows carry a zero border in y and z, so the sweep has no branch and vectorises; only the rows
//! a frontier can touch are swept. Wider grids take a queue BFS on flat indices. Both give the
//! distances of the reference BFS [`crate::astar::bfs_distances`] exactly (a BFS distance does
//! not depend on the visiting order; tested on random grids of many shapes).

use crate::grid::{Grid, Pos};

/// Builds the BFS fields of one grid: its free-voxel bits once, then any number of fields
/// with no allocation besides each returned field.
pub struct BfsFields<'g> {
    grid: &'g Grid,
    /// Bit rows, present when the grid is at most 64 voxels wide along x.
    bits: Option<BitRows>,
}

/// The free voxels of a grid as bit rows with a zero border, and the search's working rows.
/// Padded row `(y + 1) + (ny + 2) * (z + 1)` holds the voxels `(0..nx, y, z)`.
struct BitRows {
    /// Padded rows per z-plane (`ny + 2`).
    plane: usize,
    /// Free voxels; zero on the border.
    free: Vec<u64>,
    /// Free voxels not reached yet in the current search.
    open: Vec<u64>,
    /// The current frontier; zero outside the rows it occupies.
    front: Vec<u64>,
    /// The next frontier.
    next: Vec<u64>,
    /// Flat index of voxel `(0, y, z)` for each padded row (0 on the border, never read).
    base: Vec<u32>,
}

impl<'g> BfsFields<'g> {
    /// Prepares the free-voxel bits of `grid` (when it is at most 64 voxels wide).
    pub fn new(grid: &'g Grid) -> Self {
        let d = grid.dims();
        let bits = (d.nx <= 64).then(|| {
            let plane = d.ny + 2;
            let rows = plane * (d.nz + 2);
            let mut free = vec![0u64; rows];
            let blocked = grid.blocked();
            for z in 0..d.nz {
                for y in 0..d.ny {
                    let o = d.nx * (y + d.ny * z);
                    let mut word = 0u64;
                    for (x, &b) in blocked[o..o + d.nx].iter().enumerate() {
                        word |= u64::from(!b) << x;
                    }
                    free[(y + 1) + plane * (z + 1)] = word;
                }
            }
            let zeros = vec![0u64; rows];
            let mut base = vec![0u32; rows];
            for z in 0..d.nz {
                for y in 0..d.ny {
                    base[(y + 1) + plane * (z + 1)] = (d.nx * (y + d.ny * z)) as u32;
                }
            }
            BitRows {
                plane,
                free,
                open: zeros.clone(),
                front: zeros.clone(),
                next: zeros,
                base,
            }
        });
        Self { grid, bits }
    }

    /// The distances (in moves) from `start` to every voxel, flat in [`crate::Dims::index`]
    /// order; all `u32::MAX` when `start` is blocked or off the grid.
    pub fn field(&mut self, start: Pos) -> Vec<u32> {
        let d = self.grid.dims();
        let mut dist = vec![u32::MAX; d.len()];
        if !self.grid.is_free(start) {
            return dist;
        }
        match &mut self.bits {
            Some(b) => b.search(d.nx, d.ny, start, &mut dist),
            None => queue_search(self.grid, start, &mut dist),
        }
        dist
    }
}

impl BitRows {
    /// The search; on CPUs with AVX2 compiled for it, so that the sweep handles four rows per
    /// instruction instead of two (the distances are the same on every path).
    fn search(&mut self, nx: usize, ny: usize, start: Pos, dist: &mut [u32]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 is available on this CPU (checked above).
            return unsafe { self.search_avx2(nx, ny, start, dist) };
        }
        self.search_rows(nx, ny, start, dist);
    }

    /// [`BitRows::search`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn search_avx2(&mut self, nx: usize, ny: usize, start: Pos, dist: &mut [u32]) {
        self.search_rows(nx, ny, start, dist);
    }

    /// The search compiled without target features, whatever the CPU (for the tests: on a CPU
    /// with AVX2, [`BitRows::search`] never takes it).
    #[cfg(test)]
    fn search_portable(&mut self, nx: usize, ny: usize, start: Pos, dist: &mut [u32]) {
        self.search_rows(nx, ny, start, dist);
    }

    /// The search itself (see the module documentation).
    #[inline(always)]
    fn search_rows(&mut self, nx: usize, ny: usize, start: Pos, dist: &mut [u32]) {
        let plane = self.plane;
        let row_of = |y: usize, z: usize| (y + 1) + plane * (z + 1);
        let (sx, sy, sz) = (start.x as usize, start.y as usize, start.z as usize);
        self.open.copy_from_slice(&self.free);
        let sr = row_of(sy, sz);
        self.open[sr] &= !(1u64 << sx);
        self.front[sr] = 1u64 << sx;
        dist[sx + nx * (sy + ny * sz)] = 0;
        // The frontier occupies padded rows lo..=hi. The next one lies within one plane of
        // it, clipped to the inner planes (the border planes are never reached), so every
        // neighbour slice below stays inside the padded rows.
        let rows = self.free.len();
        let (mut lo, mut hi) = (sr, sr);
        let mut level = 0u32;
        loop {
            level += 1;
            let (from, to) = ((lo - plane).max(plane), (hi + plane).min(rows - plane - 1));
            sweep_rows(&self.front, &mut self.open, &mut self.next, from, to, plane);
            let (mut nlo, mut nhi) = (usize::MAX, 0usize);
            // Blocks of 8 rows, skipped with one test when empty (most are: a frontier is a
            // thin shell), so the unpredictable per-row test runs only near the frontier.
            for b0 in (from..=to).step_by(8) {
                let b1 = (b0 + 8).min(to + 1);
                if self.next[b0..b1].iter().fold(0, |a, &w| a | w) == 0 {
                    continue;
                }
                for r in b0..b1 {
                    let bits = self.next[r];
                    if bits == 0 {
                        continue;
                    }
                    nlo = nlo.min(r);
                    nhi = r;
                    // Border rows are never reached; a reached bit is a free voxel, below nx.
                    let base = self.base[r] as usize;
                    let out = &mut dist[base..base + nx];
                    let mut bits = bits;
                    while bits != 0 {
                        out[bits.trailing_zeros() as usize] = level;
                        bits &= bits - 1;
                    }
                }
            }
            // The old frontier becomes zero; the new one (zero outside nlo..=nhi) replaces it.
            self.front[lo..=hi].fill(0);
            std::mem::swap(&mut self.front, &mut self.next);
            if nlo == usize::MAX {
                return;
            }
            (lo, hi) = (nlo, nhi);
        }
    }
}

/// One level of the bit-parallel search over padded rows `from..=to`: each row's next frontier
/// is its own frontier shifted by ±1 in x, or'ed with the frontiers of the rows ±1 in y (±1
/// row) and ±1 in z (± `plane` rows), masked by the voxels not reached yet, which it then
/// removes from them. One branch-free pass that vectorises (with the instruction set its
/// caller is compiled for).
#[inline(always)]
fn sweep_rows(
    front: &[u64],
    open: &mut [u64],
    next: &mut [u64],
    from: usize,
    to: usize,
    plane: usize,
) {
    let open = &mut open[from..=to];
    let next = &mut next[from..=to];
    let here = &front[from..=to];
    let (ym, yp) = (&front[from - 1..to], &front[from + 1..=to + 1]);
    let (zm, zp) = (
        &front[from - plane..=to - plane],
        &front[from + plane..=to + plane],
    );
    for i in 0..next.len() {
        let c = here[i];
        let n = (c | (c << 1) | (c >> 1) | ym[i] | yp[i] | zm[i] | zp[i]) & open[i];
        next[i] = n;
        open[i] &= !n;
    }
}

/// The BFS on flat indices with an index queue, for grids wider than 64 voxels.
fn queue_search(grid: &Grid, start: Pos, dist: &mut [u32]) {
    let d = grid.dims();
    let blocked = grid.blocked();
    let (nx, ny, nz) = (d.nx, d.ny, d.nz);
    let mut queue: Vec<u32> = Vec::with_capacity(d.len());
    dist[d.index(start)] = 0;
    queue.push(d.index(start) as u32);
    let mut head = 0;
    while head < queue.len() {
        let i = queue[head] as usize;
        head += 1;
        let (x, y, z) = (i % nx, (i / nx) % ny, i / (nx * ny));
        let next = dist[i] + 1;
        let mut visit = |j: usize| {
            if dist[j] == u32::MAX && !blocked[j] {
                dist[j] = next;
                queue.push(j as u32);
            }
        };
        if x + 1 < nx {
            visit(i + 1);
        }
        if x > 0 {
            visit(i - 1);
        }
        if y + 1 < ny {
            visit(i + nx);
        }
        if y > 0 {
            visit(i - nx);
        }
        if z + 1 < nz {
            visit(i + nx * ny);
        }
        if z > 0 {
            visit(i - nx * ny);
        }
    }
}

/// The BFS field of one start (see [`BfsFields`]); for several starts on one grid, build a
/// [`BfsFields`] once.
pub fn bfs_field(grid: &Grid, start: Pos) -> Vec<u32> {
    BfsFields::new(grid).field(start)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::astar::bfs_distances;
    use crate::grid::Dims;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_grid(rng: &mut ChaCha8Rng, d: Dims, density: f64) -> Grid {
        let mut g = Grid::empty(d);
        for i in 0..d.len() {
            if rng.gen_bool(density) {
                g.set_blocked(d.pos(i), true);
            }
        }
        g
    }

    #[test]
    fn equals_the_reference_bfs_on_random_grids_of_many_shapes() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        // Bit rows of every width up to a full word, and queue searches beyond.
        let shapes = [
            (1, 1, 1),
            (2, 3, 4),
            (5, 6, 7),
            (9, 1, 3),
            (1, 9, 2),
            (3, 2, 11),
            (63, 2, 3),
            (64, 3, 2),
            (65, 2, 2),
            (130, 3, 2),
            (20, 20, 20),
        ];
        for (nx, ny, nz) in shapes {
            for density in [0.0, 0.15, 0.3, 0.5] {
                let d = Dims::new(nx, ny, nz);
                let g = random_grid(&mut rng, d, density);
                let mut fields = BfsFields::new(&g);
                for _ in 0..4 {
                    let start = d.pos(rng.gen_range(0..d.len()));
                    let want = bfs_distances(&g, start);
                    assert_eq!(fields.field(start), want, "{nx}x{ny}x{nz} at {density}");
                    assert_eq!(bfs_field(&g, start), want);
                    // The portable search too, which a CPU with AVX2 never takes.
                    if let (Some(b), true) = (fields.bits.as_mut(), g.is_free(start)) {
                        let mut dist = vec![u32::MAX; d.len()];
                        b.search_portable(d.nx, d.ny, start, &mut dist);
                        assert_eq!(dist, want, "portable, {nx}x{ny}x{nz} at {density}");
                    }
                }
            }
        }
    }

    #[test]
    fn a_blocked_start_reaches_nothing() {
        let d = Dims::cube(4);
        let mut g = Grid::empty(d);
        g.set_blocked(Pos::new(1, 2, 3), true);
        assert!(bfs_field(&g, Pos::new(1, 2, 3))
            .iter()
            .all(|&v| v == u32::MAX));
    }

    #[test]
    fn straight_corridors_count_moves() {
        for nx in [64usize, 70] {
            let g = Grid::empty(Dims::new(nx, 1, 1));
            let f = bfs_field(&g, Pos::new(3, 0, 0));
            let want: Vec<u32> = (0..nx as i32).map(|x| (x - 3).unsigned_abs()).collect();
            assert_eq!(f, want);
        }
    }
}
