//! A UAV's reference path as the environment keeps it between steps: the nodes, and what its
//! target's BFS field ([`crate::Instance::target_fields`]) says about them.
//!
//! - **Shortest paths** (length = the field at the first node; every re-plan with
//!   `replan_by = "field"`, and A* paths without a clearance cost) hold node `j` at field value
//!   `len − 1 − j`. Whether a voxel is on the path, and where, is then one field read and one
//!   comparison instead of a scan. Paths are simple, so that index is the only one.
//! - **Descended paths** ([`crate::descent::descend`]) go one step further: every suffix is
//!   itself the descent from its first node. A re-plan from a voxel off the path walks down the
//!   field only until it meets the old path and keeps the old path's tail: the same nodes as a
//!   full descent, for the few moves to the merge point.
//!
//! The nodes live at the end of a buffer with free room in front, so a re-plan writes only its
//! new head. Nothing here allocates once the buffers have grown to the longest path.

use crate::descent::step_down;
use crate::grid::{Dims, Pos};
use crate::prior::node_index;

/// Free nodes left in front of a rebuilt path, for the heads of later re-plans.
const HEAD_ROOM: usize = 32;

/// A reference path: start to target, 6-connected, simple.
#[derive(Clone, Debug, Default)]
pub(crate) struct RefPath {
    /// The nodes are `buf[start..]`.
    buf: Vec<Pos>,
    start: usize,
    /// Node `j` has field value `len − 1 − j`.
    shortest: bool,
    /// Every suffix is the field's descent from its first node (implies `shortest`).
    descended: bool,
    /// Room for the next buffer and for a re-plan's walk.
    spare: Vec<Pos>,
    walk: Vec<Pos>,
}

impl RefPath {
    /// The nodes, start to target.
    #[inline]
    pub fn nodes(&self) -> &[Pos] {
        &self.buf[self.start..]
    }

    /// Replaces the path by `nodes`, a path to the target of `field` (not a descent of it).
    pub fn set(&mut self, nodes: &[Pos], field: &[u32], dims: Dims) {
        self.buf.clear();
        self.buf.extend_from_slice(nodes);
        self.start = 0;
        self.descended = false;
        self.shortest = is_shortest(nodes, field, dims);
    }

    /// Replaces the path by what `fill` writes into an empty buffer when it returns `true` (a
    /// search; not a descent); leaves it unchanged and returns `false` otherwise.
    pub fn replace_with(
        &mut self,
        field: &[u32],
        dims: Dims,
        fill: impl FnOnce(&mut Vec<Pos>) -> bool,
    ) -> bool {
        self.spare.clear();
        if !fill(&mut self.spare) {
            return false;
        }
        std::mem::swap(&mut self.buf, &mut self.spare);
        self.start = 0;
        self.descended = false;
        self.shortest = is_shortest(&self.buf, field, dims);
        true
    }

    /// The index of `p` on the path, if it is a node of it.
    #[inline]
    pub fn index_of(&self, p: Pos, field: &[u32], dims: Dims) -> Option<usize> {
        let nodes = self.nodes();
        if !self.shortest {
            return node_index(nodes, p);
        }
        if !dims.contains(p) {
            return None;
        }
        let f = field[dims.index(p)] as usize;
        let j = nodes.len().checked_sub(1)?.checked_sub(f)?;
        (nodes[j] == p).then_some(j)
    }

    /// [`crate::prior::first_ahead`] of `p`: the index after `p`'s when it is a node (unless
    /// it is the last), else the nearest node's (ties: the later one).
    #[inline]
    pub fn first_ahead(&self, p: Pos, field: &[u32], dims: Dims) -> usize {
        let nodes = self.nodes();
        match self.index_of(p, field, dims) {
            Some(j) if j + 1 < nodes.len() => j + 1,
            Some(j) => j,
            None => crate::prior::first_ahead(nodes, p),
        }
    }

    /// Re-plans the path as the descent of `field` from `p`
    /// ([`crate::descent::descend`]: the same nodes); returns `false` and leaves the path
    /// unchanged when `p` is off the grid or cut off from the target.
    pub fn descend_from(&mut self, field: &[u32], dims: Dims, p: Pos) -> bool {
        if !dims.contains(p) {
            return false;
        }
        let mut i = dims.index(p);
        let mut left = field[i];
        if left == u32::MAX {
            return false;
        }
        let len = self.buf.len() - self.start;
        let merges = self.descended;
        // Walk down until a node of the old path (whose tail is the rest of this descent) or
        // the target.
        self.walk.clear();
        let mut q = p;
        let merge = loop {
            if merges && (left as usize) < len {
                let m = self.start + len - 1 - left as usize;
                if self.buf[m] == q {
                    break m;
                }
            }
            self.walk.push(q);
            if left == 0 {
                break self.buf.len();
            }
            let Some((j, next)) = step_down(field, dims, i, q, left) else {
                debug_assert!(
                    false,
                    "descend_from: no neighbour nearer than {left} at {q:?}"
                );
                return false;
            };
            (i, q, left) = (j, next, left - 1);
        };
        let k = self.walk.len();
        if merge >= k {
            self.start = merge - k;
            self.buf[self.start..merge].copy_from_slice(&self.walk);
        } else {
            self.spare.clear();
            self.spare.resize(HEAD_ROOM, Pos::default());
            self.spare.extend_from_slice(&self.walk);
            self.spare.extend_from_slice(&self.buf[merge..]);
            std::mem::swap(&mut self.buf, &mut self.spare);
            self.start = HEAD_ROOM;
        }
        self.shortest = true;
        self.descended = true;
        true
    }
}

/// Whether `nodes`, a 6-connected path, is as long as `field` says its first node is far from
/// the field's source and ends there; then node `j` is at `len − 1 − j` (each move must drop
/// the field by one).
fn is_shortest(nodes: &[Pos], field: &[u32], dims: Dims) -> bool {
    let (Some(&first), Some(&last)) = (nodes.first(), nodes.last()) else {
        return false;
    };
    if field.len() != dims.len() || !dims.contains(first) || !dims.contains(last) {
        return false;
    }
    let f = field[dims.index(first)];
    f != u32::MAX && f as usize + 1 == nodes.len() && field[dims.index(last)] == 0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::astar::astar;
    use crate::bfs::bfs_field;
    use crate::descent::descend;
    use crate::descent::tests::{random_free, three_kinds};
    use crate::grid::{Action, Grid};
    use crate::prior::{first_ahead, on_path};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random walks on cluttered maps, re-planning by descent whenever off the path, now and
    /// then by A* (a shortest path that is no descent) or from a detour (no shortest path):
    /// the path always equals the full descent / the set path, and every query answers what
    /// the scans over the plain nodes answer.
    #[test]
    fn replans_and_queries_match_the_plain_path() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut checked = 0usize;
        for grid in three_kinds(14, 40) {
            let dims = grid.dims();
            for _ in 0..6 {
                let target = random_free(&grid, &mut rng);
                let field = bfs_field(&grid, target);
                let mut p = random_free(&grid, &mut rng);
                while field[dims.index(p)] == u32::MAX {
                    p = random_free(&grid, &mut rng);
                }
                let mut rp = RefPath::default();
                let mut plain = astar(&grid, p, target).unwrap();
                rp.set(&plain, &field, dims);
                for step in 0..300 {
                    // The queries, against the scans.
                    for q in [p, p.step(Action::from_index(rng.gen_range(0..7)).unwrap())] {
                        let want = plain.iter().position(|&n| n == q);
                        assert_eq!(rp.index_of(q, &field, dims), want);
                        assert_eq!(rp.index_of(q, &field, dims).is_some(), on_path(&plain, q));
                        assert_eq!(rp.first_ahead(q, &field, dims), first_ahead(&plain, q));
                    }
                    let moved = p.step(Action::from_index(rng.gen_range(0..7)).unwrap());
                    if grid.is_free(moved) && field[dims.index(moved)] != u32::MAX {
                        p = moved;
                    }
                    match step % 50 {
                        17 => {
                            // An A* re-plan: shortest, not a descent.
                            let found = rp.replace_with(&field, dims, |out| {
                                out.extend(astar(&grid, p, target).unwrap());
                                true
                            });
                            assert!(found);
                            plain = astar(&grid, p, target).unwrap();
                            assert!(rp.shortest && !rp.descended);
                        }
                        33 => {
                            // A detour through a neighbour: no shortest path.
                            let via = grid.free_neighbours(p).next().unwrap();
                            let rest = astar(&grid, via, target).unwrap();
                            let mut detour = vec![p];
                            detour.extend(&rest);
                            // Paths are simple; a detour back through p is no test case.
                            if detour.len() == field[dims.index(p)] as usize + 1
                                || rest.contains(&p)
                            {
                                continue;
                            }
                            rp.set(&detour, &field, dims);
                            plain = detour;
                            assert!(!rp.shortest);
                        }
                        _ if !on_path(&plain, p) || step % 7 == 0 => {
                            assert!(rp.descend_from(&field, dims, p));
                            assert!(descend(&field, dims, p, &mut plain));
                            checked += 1;
                        }
                        _ => {}
                    }
                    assert_eq!(rp.nodes(), plain.as_slice());
                }
            }
        }
        assert!(checked > 1000, "only {checked} descents");
    }

    #[test]
    fn unreachable_and_off_grid_voxels_leave_the_path() {
        let mut grid = Grid::empty(Dims::new(5, 1, 1));
        grid.set_blocked(Pos::new(2, 0, 0), true);
        let dims = grid.dims();
        let field = bfs_field(&grid, Pos::new(0, 0, 0));
        let mut rp = RefPath::default();
        let path = [Pos::new(1, 0, 0), Pos::new(0, 0, 0)];
        rp.set(&path, &field, dims);
        assert!(!rp.descend_from(&field, dims, Pos::new(4, 0, 0)));
        assert!(!rp.descend_from(&field, dims, Pos::new(-1, 0, 0)));
        assert_eq!(rp.nodes(), &path);
        assert_eq!(rp.index_of(Pos::new(4, 0, 0), &field, dims), None);
        assert_eq!(rp.index_of(Pos::new(9, 0, 0), &field, dims), None);
        assert_eq!(rp.index_of(Pos::new(0, 0, 0), &field, dims), Some(1));
        // A search that finds nothing changes nothing.
        assert!(!rp.replace_with(&field, dims, |_| false));
        assert_eq!(rp.nodes(), &path);
    }
}
