//! The obstacles of one map as few rectangles: every exposed voxel face (a blocked voxel next
//! to a free one or to the outside of the grid), merged greedily into maximal rectangles per
//! plane. A city block of `w × d × h` voxels becomes six quads instead of `w·d·h` cubes, so
//! the page draws a 40³ map with a few hundred quads and the routes stay visible through the
//! transparent walls (never one mesh per voxel).
//!
//! Output, flat integers grouped by plane: `face, plane, count`, then `count` rectangles of
//! four integers `u0, v0, w, h`, then the next plane. `face = 2·axis + side` (axis 0, 1, 2 =
//! x, y, z; side 1 = the face looks towards +axis), `plane` is the face's coordinate along its
//! axis (voxel `c` spans `[c, c + 1]`), and a rectangle covers `[u0, u0 + w) × [v0, v0 + h)` in
//! the two other axes in cyclic order (`u = (axis + 1) % 3`, `v = (axis + 2) % 3`). Grouping
//! and widths keep the page small: most rectangles of a cluttered map are unit squares.

use pgl_env::{Grid, Pos};

/// Integers per rectangle in [`exposed_quads`]'s output (after each plane's 3-integer header).
pub const RECT_LEN: usize = 4;

/// Whether voxel `p` is blocked (outside the grid counts as free).
fn blocked(grid: &Grid, p: [i32; 3]) -> bool {
    let p = Pos::new(p[0], p[1], p[2]);
    grid.dims().contains(p) && !grid.is_free(p)
}

/// The exposed faces of `grid`'s obstacles, merged into maximal rectangles plane by plane
/// (greedy meshing), grouped by plane as the module describes.
pub fn exposed_quads(grid: &Grid) -> Vec<u32> {
    let d = grid.dims();
    let n = [d.nx, d.ny, d.nz];
    let mut out = Vec::new();
    let mut mask = Vec::new();
    for axis in 0..3 {
        let (ua, va) = ((axis + 1) % 3, (axis + 2) % 3);
        let (nu, nv) = (n[ua], n[va]);
        for side in 0..2 {
            let step = if side == 1 { 1 } else { -1 };
            for c in 0..n[axis] {
                // mask[u + nu * v]: the face of voxel (c, u, v) on this side is exposed.
                mask.clear();
                mask.resize(nu * nv, false);
                for v in 0..nv {
                    for u in 0..nu {
                        let mut p = [0i32; 3];
                        p[axis] = c as i32;
                        p[ua] = u as i32;
                        p[va] = v as i32;
                        let mut q = p;
                        q[axis] += step;
                        mask[u + nu * v] = blocked(grid, p) && !blocked(grid, q);
                    }
                }
                let head = out.len();
                out.extend_from_slice(&[(2 * axis + side) as u32, (c + side) as u32, 0]);
                let mut count = 0;
                merge(&mut mask, nu, nv, |u0, v0, u1, v1| {
                    out.extend_from_slice(&[u0, v0, u1 - u0, v1 - v0]);
                    count += 1;
                });
                if count == 0 {
                    out.truncate(head);
                } else {
                    out[head + 2] = count;
                }
            }
        }
    }
    out
}

/// Covers the set cells of `mask` (`nu × nv`, u fastest) with disjoint maximal rectangles,
/// clearing them: each rectangle grows along u first, then along v while whole rows fit.
fn merge(mask: &mut [bool], nu: usize, nv: usize, mut emit: impl FnMut(u32, u32, u32, u32)) {
    for v in 0..nv {
        let mut u = 0;
        while u < nu {
            if !mask[u + nu * v] {
                u += 1;
                continue;
            }
            let mut w = 1;
            while u + w < nu && mask[u + w + nu * v] {
                w += 1;
            }
            let mut h = 1;
            while v + h < nv && (u..u + w).all(|x| mask[x + nu * (v + h)]) {
                h += 1;
            }
            for y in v..v + h {
                mask[u + nu * y..u + w + nu * y].fill(false);
            }
            emit(u as u32, v as u32, (u + w) as u32, (v + h) as u32);
            u += w;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pgl_env::Dims;

    /// Exposed unit faces counted voxel by voxel.
    fn brute_faces(grid: &Grid) -> usize {
        let d = grid.dims();
        let mut count = 0;
        for i in (0..d.len()).filter(|&i| grid.is_blocked_index(i)) {
            let p = d.pos(i).to_array();
            for axis in 0..3 {
                for step in [-1, 1] {
                    let mut q = p;
                    q[axis] += step;
                    count += usize::from(!blocked(grid, q));
                }
            }
        }
        count
    }

    /// The quads as `[face, plane, u0, v0, u1, v1]`.
    fn quads(flat: &[u32]) -> Vec<[u32; 6]> {
        let mut out = Vec::new();
        let mut i = 0;
        while i < flat.len() {
            let (face, plane, count) = (flat[i], flat[i + 1], flat[i + 2] as usize);
            assert!(count > 0, "an empty plane group");
            for r in flat[i + 3..i + 3 + RECT_LEN * count].chunks(RECT_LEN) {
                out.push([face, plane, r[0], r[1], r[0] + r[2], r[1] + r[3]]);
            }
            i += 3 + RECT_LEN * count;
        }
        out
    }

    /// Every unit face covered by the quads, checked to be covered once.
    fn covered(quads: &[[u32; 6]]) -> std::collections::HashSet<[u32; 4]> {
        let mut set = std::collections::HashSet::new();
        for q in quads {
            for u in q[2]..q[4] {
                for v in q[3]..q[5] {
                    assert!(set.insert([q[0], q[1], u, v]), "overlap in {q:?}");
                }
            }
        }
        set
    }

    #[test]
    fn a_box_is_six_quads_and_a_single_voxel_too() {
        let mut g = Grid::empty(Dims::new(6, 5, 4));
        g.set_blocked(Pos::new(1, 1, 1), true);
        assert_eq!(quads(&exposed_quads(&g)).len(), 6);
        for x in 1..4 {
            for y in 1..3 {
                for z in 0..4 {
                    g.set_blocked(Pos::new(x, y, z), true);
                }
            }
        }
        let q = quads(&exposed_quads(&g));
        assert_eq!(q.len(), 6);
        // The top face: axis z, side +, plane 4 (the grid's top), x 1..4 by y 1..3.
        assert!(q.contains(&[5, 4, 1, 1, 4, 3]), "{q:?}");
    }

    #[test]
    fn quads_cover_exactly_the_exposed_faces_of_a_real_map() {
        let suite = pgl_env::Suite::new(12, 5, 3);
        for k in 0..3 {
            let g = suite.instance(k).unwrap().grid;
            let q = quads(&exposed_quads(&g));
            let faces = covered(&q);
            assert_eq!(faces.len(), brute_faces(&g));
            // Merging pays even on small mixed maps (half as many quads as faces here).
            assert!(
                q.len() * 2 <= faces.len(),
                "{} quads, {} faces",
                q.len(),
                faces.len()
            );
            // Every covered face belongs to a blocked voxel with a free neighbour.
            for [face, plane, u, v] in faces {
                let (axis, side) = ((face / 2) as usize, face % 2);
                let mut p = [0i32; 3];
                p[axis] = plane as i32 - side as i32;
                p[(axis + 1) % 3] = u as i32;
                p[(axis + 2) % 3] = v as i32;
                let mut q = p;
                q[axis] += if side == 1 { 1 } else { -1 };
                assert!(blocked(&g, p) && !blocked(&g, q));
            }
        }
    }

    #[test]
    fn an_empty_map_has_no_quads() {
        assert!(exposed_quads(&Grid::empty(Dims::new(3, 3, 3))).is_empty());
    }
}
