//! The Euclidean distance field: for every voxel, the exact Euclidean distance (in voxels) to
//! the nearest obstacle. It feeds the observation (nearest-obstacle distance), the prior score ω,
//! the soft obstacle penalty ρ_o and the optional clearance cost of A*.
//!
//! Algorithm: the separable exact squared EDT, one 1D pass per axis (x, then y, then z). Along
//! x the occupancy is binary and two scans per row suffice. Along y and z, an axis of at most 64
//! voxels (every grid of the paper) takes a whole slab at once, minimising over nearby rows of
//! contiguous x-values with an exact early stop (vectorised; `slab_pass`); a longer axis takes
//! the lower envelope of parabolas of Felzenszwalb & Huttenlocher (2012) per line, O(len).
//!
//! Boundary handling: by default ([`DistanceField::new`]) the outside of the grid counts as
//! obstacle, because leaving the grid is a collision exactly like entering an obstacle. It is
//! modelled by one virtual obstacle layer just outside each face (coordinates `-1` and `n`): a
//! voxel on a face has distance 1, like a voxel next to an obstacle. Obstacle voxels have
//! distance 0. [`DistanceField::obstacles_only`] ignores the boundary; on a grid with no
//! obstacle it is `f32::INFINITY` everywhere.

use crate::grid::{Dims, Grid, Pos};

/// Per-voxel distance to the nearest obstacle, flat in [`Dims::index`] order.
#[derive(Clone, Debug, PartialEq)]
pub struct DistanceField {
    dims: Dims,
    dist: Vec<f32>,
}

impl DistanceField {
    /// The field with the grid boundary counted as obstacle (see the module doc).
    pub fn new(grid: &Grid) -> Self {
        Self::build(grid, true)
    }

    /// The field with obstacles only (the boundary is ignored).
    pub fn obstacles_only(grid: &Grid) -> Self {
        Self::build(grid, false)
    }

    fn build(grid: &Grid, boundary: bool) -> Self {
        let dims = grid.dims();
        let (nx, ny, nz) = (dims.nx, dims.ny, dims.nz);
        // Squared distances as exact integers; FAR = no obstacle on the lines seen so far.
        let mut sq = vec![FAR; dims.len()];
        // Pass 1 (x, contiguous rows): the occupancy is binary, so the 1D squared distance is
        // the square of the distance to the nearest obstacle in the row, found by two scans.
        let blocked = grid.blocked();
        for row in 0..ny * nz {
            let o = row * nx;
            let b = &blocked[o..o + nx];
            let out = &mut sq[o..o + nx];
            // Distance (in voxels) to the nearest obstacle on the left, then the right.
            let mut last: Option<usize> = None;
            for x in 0..nx {
                if b[x] {
                    last = Some(x);
                }
                let dl = match last {
                    Some(l) => (x - l) as i32,
                    None if boundary => (x + 1) as i32,
                    None => FAR,
                };
                out[x] = dl;
            }
            let mut next: Option<usize> = None;
            for x in (0..nx).rev() {
                if b[x] {
                    next = Some(x);
                }
                let dr = match next {
                    Some(r) => (r - x) as i32,
                    None if boundary => (nx - x) as i32,
                    None => FAR,
                };
                let d = out[x].min(dr);
                out[x] = if d < FAR { d * d } else { FAR };
            }
        }
        // Passes 2 and 3 (y, then z). Short axes (every grid of the paper) take whole slabs
        // at once along contiguous x-rows; long ones Felzenszwalb–Huttenlocher per line.
        let mut scratch = Scratch::new(nx.max(ny).max(nz) + 2);
        let mut rows = Vec::new();
        for z in 0..nz {
            if ny <= SHORT {
                slab_pass(&mut sq, &mut rows, nx * ny * z, nx, ny, nx, boundary);
            } else {
                for x in 0..nx {
                    scratch.line(&mut sq, x + nx * ny * z, nx, ny, boundary);
                }
            }
        }
        for y in 0..ny {
            if nz <= SHORT {
                slab_pass(&mut sq, &mut rows, nx * y, nx * ny, nz, nx, boundary);
            } else {
                for x in 0..nx {
                    scratch.line(&mut sq, x + nx * y, nx * ny, nz, boundary);
                }
            }
        }
        let dist = sq
            .into_iter()
            .map(|d| {
                if d >= FAR {
                    f32::INFINITY
                } else {
                    (d as f32).sqrt()
                }
            })
            .collect();
        Self { dims, dist }
    }

    /// The grid size.
    pub fn dims(&self) -> Dims {
        self.dims
    }

    /// Distance at `p`; `0` outside the grid (outside is never safe).
    #[inline]
    pub fn get(&self, p: Pos) -> f32 {
        if self.dims.contains(p) {
            self.dist[self.dims.index(p)]
        } else {
            0.0
        }
    }

    /// Distance at the in-bounds flat index `i`.
    #[inline]
    pub fn at_index(&self, i: usize) -> f32 {
        self.dist[i]
    }

    /// The whole field, flat in [`Dims::index`] order.
    pub fn as_slice(&self) -> &[f32] {
        &self.dist
    }
}

/// "No obstacle on the lines seen so far" in the squared distances. Finite squared distances
/// are at most 3·1024² (the largest grid), far below it, and `FAR + 64²` cannot overflow.
const FAR: i32 = 1 << 28;

/// Axes at most this long take [`slab_pass`].
const SHORT: usize = 64;

/// The 1D transform along an axis of `n` voxels for a whole slab at once: the slab's lines are
/// the columns of `n` rows of `w` contiguous values (row `p` at `base + p * stride`), so every
/// operation runs along a row and vectorises. Output row `q` is the exact
/// `min_p f[p] + (q − p)²` (with `boundary`, also the virtual obstacles at `−1` and `n`),
/// scanning `p` outward from `q` and stopping once `(q − p)²` reaches the largest value in the
/// row so far: no farther candidate can lower any entry. `rows` is scratch.
fn slab_pass(
    sq: &mut [i32],
    rows: &mut Vec<i32>,
    base: usize,
    stride: usize,
    n: usize,
    w: usize,
    boundary: bool,
) {
    rows.clear();
    for p in 0..n {
        let o = base + p * stride;
        rows.extend_from_slice(&sq[o..o + w]);
    }
    for q in 0..n {
        let o = base + q * stride;
        let out = &mut sq[o..o + w];
        let own = &rows[q * w..(q + 1) * w];
        // Each pass over the row also takes its new largest value, the stopping test's.
        let mut top = if boundary {
            let b = (q + 1).min(n - q) as i32;
            min_into(out, own, b * b)
        } else {
            out.copy_from_slice(own);
            out.iter().copied().max().unwrap_or(0)
        };
        let mut d = 1;
        while d < n && ((d * d) as i32) < top {
            let dd = (d * d) as i32;
            let row = |p: usize| &rows[p * w..(p + 1) * w];
            top = match (q.checked_sub(d), (q + d < n).then_some(q + d)) {
                (Some(lo), Some(hi)) => lower_by_two(out, row(lo), row(hi), dd),
                // One side only: that row twice (the same minimum).
                (Some(p), None) | (None, Some(p)) => lower_by_two(out, row(p), row(p), dd),
                // No row at distance d or beyond on either side.
                (None, None) => break,
            };
            d += 1;
        }
    }
}

/// `out[i] = min(src[i], cap)`; returns the largest result (0 for an empty row).
#[inline]
fn min_into(out: &mut [i32], src: &[i32], cap: i32) -> i32 {
    let mut top = 0;
    for (v, &f) in out.iter_mut().zip(src) {
        *v = f.min(cap);
        top = top.max(*v);
    }
    top
}

/// `out[i] = min(out[i], a[i] + dd, b[i] + dd)`; returns the largest result.
#[inline]
fn lower_by_two(out: &mut [i32], a: &[i32], b: &[i32], dd: i32) -> i32 {
    let mut top = 0;
    for ((v, &x), &y) in out.iter_mut().zip(a).zip(b) {
        *v = (*v).min(x.min(y) + dd);
        top = top.max(*v);
    }
    top
}

/// Buffers of the 1D transform, reused across lines.
struct Scratch {
    /// Input samples `f[q]` (squared distances; `FAR_I` = none).
    f: Vec<i64>,
    d: Vec<i64>,
    /// Roots of the parabolas of the lower envelope.
    v: Vec<usize>,
    /// `g(v[i]) = f[v[i]] + v[i]²`, kept beside `v`.
    gv: Vec<i64>,
}

/// Integer stand-in for "no obstacle on this line" in [`Scratch`]'s 64-bit samples.
const FAR_I: i64 = i64::MAX / 4;

impl Scratch {
    fn new(n: usize) -> Self {
        Self {
            f: vec![0; n],
            d: vec![0; n],
            v: vec![0; n],
            gv: vec![0; n],
        }
    }

    /// Transforms one line of `n` samples `sq[start + k * stride]` in place. With `boundary`,
    /// two virtual obstacle samples (value 0) sit at positions `-1` and `n`.
    fn line(&mut self, sq: &mut [i32], start: usize, stride: usize, n: usize, boundary: bool) {
        let off = usize::from(boundary);
        let m = n + 2 * off;
        if boundary {
            self.f[0] = 0;
            self.f[m - 1] = 0;
        }
        let mut any = boundary;
        for k in 0..n {
            let v = sq[start + k * stride];
            any |= v < FAR;
            self.f[k + off] = if v < FAR { i64::from(v) } else { FAR_I };
        }
        if !any {
            return; // nothing finite on this line: it stays FAR
        }
        self.envelope(m);
        for k in 0..n {
            let d = self.d[k + off];
            // Finite results are true squared distances, far below FAR.
            sq[start + k * stride] = if d < FAR_I { d as i32 } else { FAR };
        }
    }

    /// Felzenszwalb–Huttenlocher: `d[q] = min_p (q - p)² + f[p]` over `p` in `0..m`, via the
    /// lower envelope of the parabolas rooted at the finite samples. All arithmetic is exact
    /// integer arithmetic: the intersection `s(p, q) = (g(q) − g(p)) / (2 (q − p))` with
    /// `g(p) = f[p] + p²` is never divided out, comparisons between intersections are made by
    /// cross-multiplication.
    fn envelope(&mut self, m: usize) {
        let (f, d, v, gv) = (&self.f, &mut self.d, &mut self.v, &mut self.gv);
        let Some(q0) = (0..m).find(|&q| f[q] < FAR_I) else {
            d[..m].fill(FAR_I);
            return;
        };
        // v[0..=k] are the envelope's parabolas, left to right (gv[i] = g(v[i])); parabola
        // v[i] is lowest between s(v[i-1], v[i]) and s(v[i], v[i+1]).
        let mut k = 0usize;
        v[0] = q0;
        gv[0] = f[q0] + (q0 * q0) as i64;
        for q in q0 + 1..m {
            if f[q] >= FAR_I {
                continue;
            }
            let gq = f[q] + (q * q) as i64;
            // Pop v[k] while s(v[k], q) <= s(v[k-1], v[k]).
            while k > 0 {
                let lhs = (gq - gv[k]) * (v[k] - v[k - 1]) as i64;
                let rhs = (gv[k] - gv[k - 1]) * (q - v[k]) as i64;
                if lhs <= rhs {
                    k -= 1;
                } else {
                    break;
                }
            }
            k += 1;
            v[k] = q;
            gv[k] = gq;
        }
        let mut j = 0usize;
        for q in 0..m {
            // Advance while s(v[j], v[j+1]) < q, i.e. g(b) − g(a) < 2 q (b − a).
            while j < k && gv[j + 1] - gv[j] < 2 * (q as i64) * (v[j + 1] - v[j]) as i64 {
                j += 1;
            }
            let dq = q as i64 - v[j] as i64;
            d[q] = dq * dq + f[v[j]];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gen::{generate_map, MapConfig, ObstacleKind};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Brute force: minimum over all obstacle voxels (and, with `boundary`, all virtual
    /// boundary voxels, whose nearest member is straight across the nearest face).
    fn brute(grid: &Grid, p: Pos, boundary: bool) -> f32 {
        let d = grid.dims();
        let mut best = i64::MAX;
        for i in 0..d.len() {
            if grid.is_blocked_index(i) {
                best = best.min(p.dist2(d.pos(i)));
            }
        }
        if boundary {
            let faces = [
                p.x + 1,
                d.nx as i32 - p.x,
                p.y + 1,
                d.ny as i32 - p.y,
                p.z + 1,
                d.nz as i32 - p.z,
            ];
            let f = *faces.iter().min().unwrap() as i64;
            best = best.min(f * f);
        }
        if best == i64::MAX {
            f32::INFINITY
        } else {
            (best as f32).sqrt()
        }
    }

    #[test]
    fn matches_brute_force_on_random_maps() {
        for (seed, kind, dims) in [
            (1, ObstacleKind::Clutter, Dims::new(9, 7, 5)),
            (2, ObstacleKind::Mixed, Dims::cube(10)),
            (3, ObstacleKind::Boxes, Dims::new(4, 11, 6)),
        ] {
            let cfg = MapConfig {
                dims,
                kind,
                density: 0.05,
                ..MapConfig::default()
            };
            let g = generate_map(&cfg, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
            assert_matches_brute(&g);
        }
    }

    /// Both fields of `g` (with and without the boundary) equal [`brute`] at every voxel.
    fn assert_matches_brute(g: &Grid) {
        let dims = g.dims();
        for boundary in [true, false] {
            let df = DistanceField::build(g, boundary);
            for i in 0..dims.len() {
                let p = dims.pos(i);
                assert_eq!(
                    df.get(p),
                    brute(g, p, boundary),
                    "{dims:?} {p:?} {boundary}"
                );
            }
        }
    }

    #[test]
    fn slab_and_line_transforms_agree_on_long_and_short_axes() {
        use rand::Rng;
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        // Axes above SHORT take the per-line transform, the others the slab pass.
        for dims in [
            Dims::new(3, 70, 5),
            Dims::new(4, 3, 67),
            Dims::new(66, 2, 3),
        ] {
            let mut g = Grid::empty(dims);
            for i in 0..dims.len() {
                if rng.gen_bool(0.02) {
                    g.set_blocked(dims.pos(i), true);
                }
            }
            assert_matches_brute(&g);
        }
        // The two 1D transforms directly, on random columns with FAR entries.
        let (n, w) = (23usize, 5usize);
        for boundary in [true, false] {
            let mut sq: Vec<i32> = (0..n * w)
                .map(|_| {
                    if rng.gen_bool(0.3) {
                        FAR
                    } else {
                        rng.gen_range(0..50)
                    }
                })
                .collect();
            let mut by_line = sq.clone();
            let mut scratch = Scratch::new(n + 2);
            for x in 0..w {
                scratch.line(&mut by_line, x, w, n, boundary);
            }
            slab_pass(&mut sq, &mut Vec::new(), 0, w, n, w, boundary);
            let norm = |v: &[i32]| v.iter().map(|&d| d.min(FAR)).collect::<Vec<_>>();
            assert_eq!(norm(&sq), norm(&by_line), "boundary {boundary}");
        }
    }

    #[test]
    fn empty_grid_boundary_and_infinity() {
        let g = Grid::empty(Dims::new(5, 5, 5));
        let df = DistanceField::new(&g);
        assert_eq!(df.get(Pos::new(0, 0, 0)), 1.0);
        assert_eq!(df.get(Pos::new(2, 2, 2)), 3.0);
        assert_eq!(df.get(Pos::new(-1, 0, 0)), 0.0);
        let free = DistanceField::obstacles_only(&g);
        assert!(free.get(Pos::new(2, 2, 2)).is_infinite());
    }

    #[test]
    fn single_obstacle_is_euclidean() {
        let mut g = Grid::empty(Dims::cube(7));
        g.set_blocked(Pos::new(3, 3, 3), true);
        let df = DistanceField::obstacles_only(&g);
        assert_eq!(df.get(Pos::new(3, 3, 3)), 0.0);
        assert_eq!(df.get(Pos::new(4, 4, 4)), 3f32.sqrt());
        assert_eq!(df.get(Pos::new(0, 3, 1)), 13f32.sqrt());
    }
}
