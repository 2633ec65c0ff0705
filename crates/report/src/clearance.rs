//! Exact Euclidean clearance of continuous points (samples of smoothed routes) to the nearest
//! obstacle, the "Min/Avg Obst distance" of Table 4 ([`crate::paths`]).
//!
//! Obstacles are the centres of obstacle voxels and, when [`Obstacles::boundary`] is set (the
//! default, matching `pgl_env::DistanceField::new`), one virtual obstacle layer just outside
//! each face of the grid (coordinates `−1` and `n` on that axis), because leaving the grid is a
//! collision like entering an obstacle. At voxel centres the value equals the environment's
//! distance field exactly; between centres it is the exact distance to the same point set, not
//! an interpolation of the field.
//!
//! Search: cubic shells of Chebyshev radius `r = 0, 1, 2, …` around the voxel `c` nearest to
//! the point `p`. Every voxel of shell `r` is at least `r − ½` from `p` along some axis, so the
//! search stops as soon as `r − ½` exceeds the best distance found; the cost is
//! `O((2d + 2)³)` voxel reads for clearance `d`.

use pgl_env::{Dims, Grid, Pos};

/// The obstacle point set the clearance is measured to.
#[derive(Clone, Copy, Debug)]
pub struct Obstacles<'a> {
    /// The voxel occupancy grid.
    pub grid: &'a Grid,
    /// Whether the outside of the grid counts as obstacle (default convention: yes).
    pub boundary: bool,
}

impl<'a> Obstacles<'a> {
    /// Obstacle voxels plus the grid boundary (the environment's default convention).
    pub fn with_boundary(grid: &'a Grid) -> Self {
        Self {
            grid,
            boundary: true,
        }
    }

    /// Exact Euclidean distance from `p` to the nearest obstacle (voxel units);
    /// `f64::INFINITY` when there is none (an empty grid without boundary).
    pub fn clearance(&self, p: [f64; 3]) -> f64 {
        let dims = self.grid.dims();
        let mut best2 = if self.boundary {
            boundary_dist2(dims, p)
        } else {
            f64::INFINITY
        };
        let c = [p[0].round(), p[1].round(), p[2].round()].map(|v| v as i64);
        let extent = [dims.nx, dims.ny, dims.nz].map(|n| n as i64);
        // Beyond this radius no shell voxel lies inside the grid.
        let r_max = (0..3)
            .map(|a| (c[a]).max(extent[a] - 1 - c[a]))
            .max()
            .unwrap_or(0);
        let mut r: i64 = 0;
        while r <= r_max {
            let lower = r as f64 - 0.5;
            if lower > 0.0 && lower * lower > best2 {
                break;
            }
            self.scan_shell(c, r, extent, p, &mut best2);
            r += 1;
        }
        best2.sqrt()
    }

    /// Visits the voxels at Chebyshev distance exactly `r` from `c` that lie inside the grid.
    fn scan_shell(&self, c: [i64; 3], r: i64, ext: [i64; 3], p: [f64; 3], best2: &mut f64) {
        let lo = |a: usize| (c[a] - r).max(0);
        let hi = |a: usize| (c[a] + r).min(ext[a] - 1);
        let dims = self.grid.dims();
        for z in lo(2)..=hi(2) {
            let on_z = (z - c[2]).abs() == r;
            for y in lo(1)..=hi(1) {
                let on_yz = on_z || (y - c[1]).abs() == r;
                // Inside the shell's faces only the two x extremes belong to the shell.
                let xs: &mut dyn Iterator<Item = i64> = if on_yz {
                    &mut (lo(0)..=hi(0))
                } else {
                    &mut [c[0] - r, c[0] + r]
                        .into_iter()
                        .filter(|&x| x >= 0 && x < ext[0])
                };
                for x in xs {
                    let v = Pos::new(x as i32, y as i32, z as i32);
                    if self.grid.is_blocked_index(dims.index(v)) {
                        let d = [x as f64 - p[0], y as f64 - p[1], z as f64 - p[2]];
                        *best2 = best2.min(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
                    }
                }
            }
        }
    }
}

/// Squared distance from `p` to the virtual obstacle layer outside the grid: the nearest
/// lattice point with one coordinate at `−1` or `n` and the others rounded.
fn boundary_dist2(dims: Dims, p: [f64; 3]) -> f64 {
    let ext = [dims.nx, dims.ny, dims.nz].map(|n| n as f64);
    let frac2: [f64; 3] = p.map(|v| (v - v.round()).powi(2));
    let mut best = f64::INFINITY;
    for a in 0..3 {
        let others: f64 = (0..3).filter(|&b| b != a).map(|b| frac2[b]).sum();
        let to_low = p[a] + 1.0;
        let to_high = ext[a] - p[a];
        best = best.min(to_low.min(to_high).powi(2) + others);
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use pgl_env::Dims;
    use proptest::prelude::*;

    /// Brute force over every obstacle voxel and every virtual boundary voxel.
    fn brute(grid: &Grid, boundary: bool, p: [f64; 3]) -> f64 {
        let d = grid.dims();
        let (nx, ny, nz) = (d.nx as i64, d.ny as i64, d.nz as i64);
        let mut best = f64::INFINITY;
        for z in -1..=nz {
            for y in -1..=ny {
                for x in -1..=nx {
                    let inside = x >= 0 && y >= 0 && z >= 0 && x < nx && y < ny && z < nz;
                    let hit = if inside {
                        grid.is_blocked_index(d.index(Pos::new(x as i32, y as i32, z as i32)))
                    } else {
                        // Only the face layers (exactly one coordinate outside) are virtual
                        // obstacles; edges and corners are farther than a face point anyway.
                        boundary
                    };
                    if hit {
                        let e = [x as f64 - p[0], y as f64 - p[1], z as f64 - p[2]];
                        best = best.min((e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt());
                    }
                }
            }
        }
        best
    }

    #[test]
    fn hand_computed_cases_on_a_tiny_map() {
        let mut g = Grid::empty(Dims::cube(5));
        g.set_blocked(Pos::new(2, 2, 2), true);
        let obs = Obstacles {
            grid: &g,
            boundary: false,
        };
        assert_eq!(obs.clearance([2.0, 2.0, 0.0]), 2.0);
        assert!((obs.clearance([0.5, 2.0, 2.0]) - 1.5).abs() < 1e-12);
        assert!((obs.clearance([1.0, 1.0, 1.0]) - 3f64.sqrt()).abs() < 1e-12);
        // With the boundary: (2, 2, 0) is one voxel from the layer z = −1.
        assert_eq!(Obstacles::with_boundary(&g).clearance([2.0, 2.0, 0.0]), 1.0);
        // (0.5, 2, 2): 1.5 from the layer x = −1 and 1.5 from the obstacle.
        assert!((Obstacles::with_boundary(&g).clearance([0.5, 2.0, 2.0]) - 1.5).abs() < 1e-12);
        let empty = Grid::empty(Dims::cube(3));
        let none = Obstacles {
            grid: &empty,
            boundary: false,
        };
        assert!(none.clearance([1.0, 1.0, 1.0]).is_infinite());
    }

    #[test]
    fn equals_the_environment_distance_field_at_voxel_centres() {
        let d = Dims::new(7, 6, 5);
        let mut g = Grid::empty(d);
        for i in (0..d.len()).filter(|i| (i * 37) % 11 == 0) {
            g.set_blocked(d.pos(i), true);
        }
        for boundary in [true, false] {
            let field = if boundary {
                pgl_env::DistanceField::new(&g)
            } else {
                pgl_env::DistanceField::obstacles_only(&g)
            };
            let obs = Obstacles { grid: &g, boundary };
            for i in 0..d.len() {
                let p = d.pos(i);
                let got = obs.clearance([p.x as f64, p.y as f64, p.z as f64]);
                assert!((got - field.get(p) as f64).abs() < 1e-5, "{p:?}");
            }
        }
    }

    proptest! {
        #[test]
        fn matches_brute_force_between_centres(
            seed in proptest::collection::vec(0u8..10, 64),
            p in (0.0f64..3.0, 0.0f64..3.0, 0.0f64..3.0),
            boundary: bool,
        ) {
            let d = Dims::new(4, 4, 4);
            let blocked: Vec<bool> = seed.iter().map(|&s| s == 0).collect();
            let g = Grid::from_blocked(d, blocked).unwrap();
            let obs = Obstacles { grid: &g, boundary };
            let q = [p.0, p.1, p.2];
            let (a, b) = (obs.clearance(q), brute(&g, boundary, q));
            prop_assert!((a == b) || (a - b).abs() < 1e-9, "{} vs {}", a, b);
        }
    }
}
