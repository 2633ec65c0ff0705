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

/// A squared distance standing for "no obstacle on this line".
const FAR: f64 = 1e20;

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
        let mut sq: Vec<f64> = grid
            .blocked()
            .iter()
            .map(|&b| if b { 0.0 } else { FAR })
            .collect();
        let n_max = dims.nx.max(dims.ny).max(dims.nz);
        let mut scratch = Scratch::new(n_max + 2);
        let strides = [1, dims.nx, dims.nx * dims.ny];
        let lens = [dims.nx, dims.ny, dims.nz];
        for axis in 0..3 {
            let (n, stride) = (lens[axis], strides[axis]);
            // Every line along `axis` starts at an index whose `axis` coordinate is 0.
            for start in 0..dims.len() {
                if (start / stride) % n != 0 {
                    continue;
                }
                scratch.line(&mut sq, start, stride, n, boundary);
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
    f: Vec<f64>,
    d: Vec<f64>,
    v: Vec<usize>,
    z: Vec<f64>,
}

impl Scratch {
    fn new(n: usize) -> Self {
        Self {
            f: vec![0.0; n],
            d: vec![0.0; n],
            v: vec![0; n],
            z: vec![0.0; n + 1],
        }
    }

    /// Transforms one line of `n` samples `sq[start + k * stride]` in place. With `boundary`,
    /// two virtual obstacle samples (value 0) sit at positions `-1` and `n`.
    fn line(&mut self, sq: &mut [f64], start: usize, stride: usize, n: usize, boundary: bool) {
        let off = usize::from(boundary);
        let m = n + 2 * off;
        if boundary {
            self.f[0] = 0.0;
            self.f[m - 1] = 0.0;
        }
        for k in 0..n {
            self.f[k + off] = sq[start + k * stride];
        }
        self.envelope(m);
        for k in 0..n {
            sq[start + k * stride] = self.d[k + off];
        }
    }

    /// Felzenszwalb–Huttenlocher: `d[q] = min_p (q - p)² + f[p]` over `p` in `0..m`, via the
    /// lower envelope of the parabolas rooted at the finite samples.
    fn envelope(&mut self, m: usize) {
        let (f, d, v, z) = (&self.f, &mut self.d, &mut self.v, &mut self.z);
        // Only finite samples root a parabola; if none exists the whole line stays FAR.
        let mut k: isize = -1;
        for q in 0..m {
            if f[q] >= FAR {
                continue;
            }
            if k < 0 {
                k = 0;
                v[0] = q;
                z[0] = f64::NEG_INFINITY;
                z[1] = f64::INFINITY;
                continue;
            }
            let fq = f[q] + (q * q) as f64;
            loop {
                let p = v[k as usize];
                let s = (fq - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
                if s <= z[k as usize] && k > 0 {
                    k -= 1;
                    continue;
                }
                if s <= z[k as usize] {
                    // k == 0 and the new parabola dominates everywhere.
                    v[0] = q;
                    z[0] = f64::NEG_INFINITY;
                    z[1] = f64::INFINITY;
                    break;
                }
                k += 1;
                v[k as usize] = q;
                z[k as usize] = s;
                z[k as usize + 1] = f64::INFINITY;
                break;
            }
        }
        if k < 0 {
            d[..m].fill(FAR);
            return;
        }
        let mut j = 0usize;
        for q in 0..m {
            while z[j + 1] < q as f64 {
                j += 1;
            }
            let p = v[j];
            let dq = q as f64 - p as f64;
            d[q] = dq * dq + f[p];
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
