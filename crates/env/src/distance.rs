//! The Euclidean distance field: for every voxel, the exact Euclidean distance (in voxels) to
//! the nearest obstacle. It feeds the observation (nearest-obstacle distance), the prior score ω,
//! the soft obstacle penalty ρ_o and the optional clearance cost of A*.
//!
//! Algorithm: the separable exact squared EDT of Felzenszwalb & Huttenlocher (2012), one 1D
//! lower-envelope-of-parabolas pass per axis (x, then y, then z), O(len) in total.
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
        // Squared distances as exact integers; FAR_I = no obstacle on the lines seen so far.
        let mut sq = vec![FAR_I; dims.len()];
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
                    Some(l) => (x - l) as i64,
                    None if boundary => (x + 1) as i64,
                    None => FAR_I,
                };
                out[x] = dl;
            }
            let mut next: Option<usize> = None;
            for x in (0..nx).rev() {
                if b[x] {
                    next = Some(x);
                }
                let dr = match next {
                    Some(r) => (r - x) as i64,
                    None if boundary => (nx - x) as i64,
                    None => FAR_I,
                };
                let d = out[x].min(dr);
                out[x] = if d < FAR_I { d * d } else { FAR_I };
            }
        }
        // Passes 2 and 3 (y, then z): Felzenszwalb–Huttenlocher on gathered lines.
        let mut scratch = Scratch::new(nx.max(ny).max(nz) + 2);
        for z in 0..nz {
            for x in 0..nx {
                scratch.line(&mut sq, x + nx * ny * z, nx, ny, boundary);
            }
        }
        for y in 0..ny {
            for x in 0..nx {
                scratch.line(&mut sq, x + nx * y, nx * ny, nz, boundary);
            }
        }
        let dist = sq
            .into_iter()
            .map(|d| {
                if d >= FAR_I {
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

/// Integer stand-in for "no obstacle on this line" in [`Scratch`].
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
    fn line(&mut self, sq: &mut [i64], start: usize, stride: usize, n: usize, boundary: bool) {
        let off = usize::from(boundary);
        let m = n + 2 * off;
        if boundary {
            self.f[0] = 0;
            self.f[m - 1] = 0;
        }
        let mut any = boundary;
        for k in 0..n {
            let v = sq[start + k * stride];
            any |= v < FAR_I;
            self.f[k + off] = v;
        }
        if !any {
            return; // nothing finite on this line: it stays FAR
        }
        self.envelope(m);
        for k in 0..n {
            sq[start + k * stride] = self.d[k + off];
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
            for boundary in [true, false] {
                let df = DistanceField::build(&g, boundary);
                for i in 0..dims.len() {
                    let p = dims.pos(i);
                    assert_eq!(
                        df.get(p),
                        brute(&g, p, boundary),
                        "{p:?} boundary={boundary}"
                    );
                }
            }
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
