//! Scenarios: where the UAVs start and where they must go. Second step of the data flow
//! (grid + seed → [`Scenario`]); the reference paths are then planned on it (see `world.rs`).
//!
//! Guarantees of [`place_scenario`]: `n_uavs` starts and targets, all `2 n` points on distinct
//! free voxels and pairwise at least `d_min` apart (so no UAV starts on another's target); every
//! start–target distance at least `min_start_target_dist`; every target reachable from its
//! start (checked with the connected components of free space, then by A* in `world.rs`).
//! Retries are bounded by `max_attempts`; an unsatisfiable request is an [`EnvError`].

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::EnvError;
use crate::grid::{Grid, Pos};

/// Starts and targets, one per UAV.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Scenario {
    /// Start voxel per UAV.
    pub starts: Vec<Pos>,
    /// Target voxel per UAV.
    pub targets: Vec<Pos>,
}

impl Scenario {
    /// Number of UAVs.
    pub fn n_uavs(&self) -> usize {
        self.starts.len()
    }
}

/// How starts and targets are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Placement {
    /// Uniform over free voxels (the paper: "randomly generated").
    #[default]
    Uniform,
    /// Starts in the slab near the `x = 0` face, targets in the slab near the opposite face,
    /// with independent y and z: long, crossing routes. Slab depth: `max(1, nx / 5)` voxels.
    Cross,
}

impl std::str::FromStr for Placement {
    type Err = EnvError;

    /// Parses `uniform` or `cross`.
    fn from_str(s: &str) -> Result<Self, EnvError> {
        match s {
            "uniform" => Ok(Self::Uniform),
            "cross" => Ok(Self::Cross),
            _ => Err(EnvError::config(
                "world.scenario.placement",
                format!("unknown placement `{s}` (uniform, cross)"),
            )),
        }
    }
}

/// Scenario parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScenarioConfig {
    /// Number of UAVs (paper: 4).
    pub n_uavs: usize,
    /// How starts and targets are drawn (default uniform).
    pub placement: Placement,
    /// Minimum Euclidean start–target distance in voxels (default 6; not in the paper, it keeps
    /// trivial episodes out of the suites).
    pub min_start_target_dist: f32,
    /// Minimum safety distance between any two of the 2N points (paper: 1 voxel).
    pub d_min: f32,
    /// Bound on random draws before giving up (default 10 000).
    pub max_attempts: usize,
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        Self {
            n_uavs: 4,
            placement: Placement::Uniform,
            min_start_target_dist: 6.0,
            d_min: 1.0,
            max_attempts: 10_000,
        }
    }
}

impl ScenarioConfig {
    /// Checks every field; [`place_scenario`] calls it first.
    pub fn validate(&self) -> Result<(), EnvError> {
        if self.n_uavs == 0 {
            return Err(EnvError::config(
                "world.scenario.n_uavs",
                "must be >= 1, got 0",
            ));
        }
        if !(self.d_min > 0.0 && self.d_min.is_finite()) {
            return Err(EnvError::config(
                "world.scenario.d_min",
                format!("must be a positive number, got {}", self.d_min),
            ));
        }
        if !(self.min_start_target_dist >= 0.0 && self.min_start_target_dist.is_finite()) {
            return Err(EnvError::config(
                "world.scenario.min_start_target_dist",
                format!(
                    "must be a non-negative number, got {}",
                    self.min_start_target_dist
                ),
            ));
        }
        if self.max_attempts == 0 {
            return Err(EnvError::config(
                "world.scenario.max_attempts",
                "must be >= 1, got 0",
            ));
        }
        Ok(())
    }
}

/// Connected components of the free space (6-connectivity): `label[i]` is the component of
/// free voxel `i`, `u32::MAX` for obstacles. Two free voxels are mutually reachable iff their
/// labels are equal. Components are numbered 0, 1, … in the order of their first voxel in
/// [`crate::Dims::index`] order.
///
/// Works on runs: the maximal stretches of free voxels along x of each row. Runs of rows next
/// to each other in y or z that overlap in x are joined (union–find over runs), then each run's
/// voxels take its component's label. A 40³ map has about a tenth as many runs as free voxels.
pub fn components(grid: &Grid) -> Vec<u32> {
    let d = grid.dims();
    let blocked = grid.blocked();
    let (nx, ny) = (d.nx, d.ny);
    let rows = d.ny * d.nz;
    // Runs as x-ranges `[x0, x1)`, row by row; `first[r]..first[r + 1]` are row r's runs.
    let mut runs: Vec<(u32, u32)> = Vec::new();
    let mut first: Vec<u32> = Vec::with_capacity(rows + 1);
    for r in 0..rows {
        first.push(runs.len() as u32);
        let row = &blocked[r * nx..(r + 1) * nx];
        let mut x = 0;
        while x < nx {
            if row[x] {
                x += 1;
                continue;
            }
            let x0 = x;
            while x < nx && !row[x] {
                x += 1;
            }
            runs.push((x0 as u32, x as u32));
        }
    }
    first.push(runs.len() as u32);
    let mut parent: Vec<u32> = (0..runs.len() as u32).collect();
    let find = |parent: &mut Vec<u32>, mut i: u32| -> u32 {
        while parent[i as usize] != i {
            let up = parent[parent[i as usize] as usize];
            parent[i as usize] = up;
            i = up;
        }
        i
    };
    for r in 0..rows {
        let (y, z) = (r % ny, r / ny);
        // The rows before this one in y and in z (both already scanned).
        for (has, q) in [(y > 0, r.wrapping_sub(1)), (z > 0, r.wrapping_sub(ny))] {
            if !has {
                continue;
            }
            let (mut i, i_end) = (first[r], first[r + 1]);
            let (mut j, j_end) = (first[q], first[q + 1]);
            while i < i_end && j < j_end {
                let (a, b) = (runs[i as usize], runs[j as usize]);
                if a.0 < b.1 && b.0 < a.1 {
                    let (ra, rb) = (find(&mut parent, i), find(&mut parent, j));
                    if ra != rb {
                        parent[ra.max(rb) as usize] = ra.min(rb);
                    }
                }
                // Advance the run that ends first; the other may overlap the next one.
                if a.1 <= b.1 {
                    i += 1;
                } else {
                    j += 1;
                }
            }
        }
    }
    // Runs are in index order, so a component's first run comes first: number it then.
    let mut comp = vec![u32::MAX; runs.len()];
    let mut next = 0u32;
    let mut label = vec![u32::MAX; d.len()];
    for r in 0..rows {
        for i in first[r]..first[r + 1] {
            let root = find(&mut parent, i) as usize;
            if comp[root] == u32::MAX {
                comp[root] = next;
                next += 1;
            }
            let (x0, x1) = runs[i as usize];
            label[r * nx + x0 as usize..r * nx + x1 as usize].fill(comp[root]);
        }
    }
    label
}

/// Draws a scenario on `grid`. Deterministic in `(grid, cfg, rng state)`.
pub fn place_scenario(
    grid: &Grid,
    cfg: &ScenarioConfig,
    rng: &mut ChaCha8Rng,
) -> Result<Scenario, EnvError> {
    cfg.validate()?;
    let d = grid.dims();
    let n = cfg.n_uavs;
    let slab = (d.nx / 5).max(1);
    // The free voxels of each region, as flat indices.
    let pool = |xs: std::ops::Range<usize>| {
        let mut out = Vec::new();
        for z in 0..d.nz {
            for y in 0..d.ny {
                let row = d.nx * (y + d.ny * z);
                for i in row + xs.start..row + xs.end {
                    if !grid.is_blocked_index(i) {
                        out.push(i as u32);
                    }
                }
            }
        }
        out
    };
    // Uniform placement draws starts and targets from the same pool (no copy).
    let (start_pool, cross_targets) = match cfg.placement {
        Placement::Uniform => (pool(0..d.nx), None),
        Placement::Cross => (pool(0..slab), Some(pool(d.nx - slab..d.nx))),
    };
    let target_pool: &[u32] = cross_targets.as_deref().unwrap_or(&start_pool);
    let free = grid.dims().len() - grid.obstacle_count();
    match cfg.placement {
        Placement::Uniform if free < 2 * n => {
            return Err(EnvError::TooManyUavs {
                n_uavs: n,
                needed: 2 * n,
                available: free,
            });
        }
        Placement::Cross if start_pool.len().min(target_pool.len()) < n => {
            return Err(EnvError::TooManyUavs {
                n_uavs: n,
                needed: n,
                available: start_pool.len().min(target_pool.len()),
            });
        }
        _ => {}
    }
    // No two voxels are farther apart than the grid diagonal (for both placements the two
    // regions reach opposite corners), so an impossible distance fails at once.
    let max_dist =
        Pos::new(0, 0, 0).dist(Pos::new(d.nx as i32 - 1, d.ny as i32 - 1, d.nz as i32 - 1));
    if cfg.min_start_target_dist > max_dist {
        return Err(EnvError::ImpossibleDistance {
            requested: cfg.min_start_target_dist,
            max: max_dist,
        });
    }
    let label = components(grid);
    let d2_min = cfg.d_min * cfg.d_min;
    let mut taken: Vec<Pos> = Vec::with_capacity(2 * n);
    let ok_spacing =
        |taken: &[Pos], p: Pos| taken.iter().all(|&q| q != p && q.dist2(p) as f32 >= d2_min);
    let mut starts = Vec::with_capacity(n);
    let mut targets = Vec::with_capacity(n);
    let mut attempts = 0usize;
    let min_d2 = cfg.min_start_target_dist * cfg.min_start_target_dist;
    'uav: while starts.len() < n {
        // Draw a start, then up to a few targets for it, before spending another start.
        attempts += 1;
        if attempts > cfg.max_attempts {
            break;
        }
        let s = d.pos(start_pool[rng.gen_range(0..start_pool.len())] as usize);
        if !ok_spacing(&taken, s) {
            continue;
        }
        for _ in 0..16 {
            attempts += 1;
            if attempts > cfg.max_attempts {
                break 'uav;
            }
            let t = d.pos(target_pool[rng.gen_range(0..target_pool.len())] as usize);
            if label[d.index(t)] == label[d.index(s)]
                && (s.dist2(t) as f32) >= min_d2
                && t != s
                && ok_spacing(&taken, t)
                && (t.dist2(s) as f32) >= d2_min
            {
                taken.push(s);
                taken.push(t);
                starts.push(s);
                targets.push(t);
                continue 'uav;
            }
        }
    }
    if starts.len() < n {
        return Err(EnvError::PlacementFailed {
            attempts: cfg.max_attempts,
            reason: format!(
                "placed {} of {n} UAVs with d_min {} and min start-target distance {} on a map with {free} free voxels",
                starts.len(),
                cfg.d_min,
                cfg.min_start_target_dist
            ),
        });
    }
    Ok(Scenario { starts, targets })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gen::{generate_map, MapConfig};
    use crate::grid::Dims;
    use rand::SeedableRng;

    fn map(seed: u64) -> Grid {
        generate_map(&MapConfig::default(), &mut ChaCha8Rng::seed_from_u64(seed)).unwrap()
    }

    #[test]
    fn scenario_invariants_hold() {
        for seed in 0..20 {
            let g = map(seed);
            let label = components(&g);
            for placement in [Placement::Uniform, Placement::Cross] {
                let cfg = ScenarioConfig {
                    placement,
                    ..ScenarioConfig::default()
                };
                let sc = place_scenario(&g, &cfg, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
                assert_eq!(sc.n_uavs(), 4);
                let all: Vec<Pos> = sc.starts.iter().chain(&sc.targets).copied().collect();
                for (a, &p) in all.iter().enumerate() {
                    assert!(g.is_free(p));
                    for &q in &all[a + 1..] {
                        assert!(p.dist(q) >= cfg.d_min);
                    }
                }
                for (s, t) in sc.starts.iter().zip(&sc.targets) {
                    assert!(s.dist(*t) >= cfg.min_start_target_dist);
                    let d = g.dims();
                    assert_eq!(label[d.index(*s)], label[d.index(*t)]);
                    if placement == Placement::Cross {
                        assert!(s.x < 4 && t.x >= 16);
                    }
                }
            }
        }
    }

    #[test]
    fn unsatisfiable_requests_are_errors_not_hangs() {
        let g = map(1);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let too_many = ScenarioConfig {
            n_uavs: 5000,
            ..ScenarioConfig::default()
        };
        assert!(matches!(
            place_scenario(&g, &too_many, &mut rng),
            Err(EnvError::TooManyUavs { .. })
        ));
        let far = ScenarioConfig {
            min_start_target_dist: 100.0,
            ..ScenarioConfig::default()
        };
        assert!(matches!(
            place_scenario(&g, &far, &mut rng),
            Err(EnvError::ImpossibleDistance { .. })
        ));
        let zero = ScenarioConfig {
            n_uavs: 0,
            ..ScenarioConfig::default()
        };
        assert!(matches!(
            place_scenario(&g, &zero, &mut rng),
            Err(EnvError::InvalidConfig { .. })
        ));
        // Two free voxels in separate pockets: both exist but no pair is connected.
        let mut tiny = Grid::empty(Dims::new(3, 1, 1));
        tiny.set_blocked(Pos::new(1, 0, 0), true);
        let one = ScenarioConfig {
            n_uavs: 1,
            min_start_target_dist: 0.0,
            max_attempts: 500,
            ..ScenarioConfig::default()
        };
        assert!(matches!(
            place_scenario(&tiny, &one, &mut rng),
            Err(EnvError::PlacementFailed { .. })
        ));
    }

    /// The flood fill `components` replaced: a stack over voxels, components numbered in the
    /// order of their first voxel.
    fn components_by_flood_fill(grid: &Grid) -> Vec<u32> {
        let d = grid.dims();
        let mut label = vec![u32::MAX; d.len()];
        let mut next = 0;
        for s in 0..d.len() {
            if grid.blocked()[s] || label[s] != u32::MAX {
                continue;
            }
            label[s] = next;
            let mut stack = vec![d.pos(s)];
            while let Some(p) = stack.pop() {
                for m in crate::grid::Action::MOVES {
                    let q = p.step(m);
                    if grid.is_free(q) && label[d.index(q)] == u32::MAX {
                        label[d.index(q)] = next;
                        stack.push(q);
                    }
                }
            }
            next += 1;
        }
        label
    }

    #[test]
    fn components_equal_a_flood_fill_on_random_grids() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for (nx, ny, nz) in [
            (1, 1, 1),
            (3, 1, 1),
            (1, 7, 3),
            (5, 4, 3),
            (9, 2, 8),
            (20, 20, 20),
        ] {
            for density in [0.0, 0.2, 0.4, 0.6, 0.9] {
                let d = Dims::new(nx, ny, nz);
                let mut g = Grid::empty(d);
                for i in 0..d.len() {
                    if rng.gen_bool(density) {
                        g.set_blocked(d.pos(i), true);
                    }
                }
                assert_eq!(
                    components(&g),
                    components_by_flood_fill(&g),
                    "{nx}x{ny}x{nz} at {density}"
                );
            }
        }
        for seed in 0..3 {
            let g = map(seed);
            assert_eq!(components(&g), components_by_flood_fill(&g));
        }
    }

    #[test]
    fn components_split_pockets() {
        let mut g = Grid::empty(Dims::new(3, 1, 1));
        g.set_blocked(Pos::new(1, 0, 0), true);
        let l = components(&g);
        assert_ne!(l[0], l[2]);
        assert_eq!(l[1], u32::MAX);
    }
}
