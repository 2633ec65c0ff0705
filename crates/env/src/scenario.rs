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
/// labels are equal.
pub fn components(grid: &Grid) -> Vec<u32> {
    const BLOCKED: u32 = u32::MAX;
    const UNSEEN: u32 = u32::MAX - 1;
    let d = grid.dims();
    // Flood fill on a copy padded with one blocked layer on every side: neighbours are then
    // plain index offsets with no bounds checks.
    let (px, py) = (d.nx + 2, d.ny + 2);
    let pad = |x: usize, y: usize, z: usize| (x + 1) + px * ((y + 1) + py * (z + 1));
    let mut lab = vec![BLOCKED; px * py * (d.nz + 2)];
    let blocked = grid.blocked();
    for z in 0..d.nz {
        for y in 0..d.ny {
            let row = d.nx * (y + d.ny * z);
            let prow = pad(0, y, z);
            for x in 0..d.nx {
                if !blocked[row + x] {
                    lab[prow + x] = UNSEEN;
                }
            }
        }
    }
    let offsets = [1, px, px * py];
    let mut stack = Vec::new();
    let mut next = 0u32;
    for s in 0..lab.len() {
        if lab[s] != UNSEEN {
            continue;
        }
        lab[s] = next;
        stack.push(s);
        while let Some(i) = stack.pop() {
            for o in offsets {
                for j in [i - o, i + o] {
                    if lab[j] == UNSEEN {
                        lab[j] = next;
                        stack.push(j);
                    }
                }
            }
        }
        next += 1;
    }
    let mut label = vec![BLOCKED; d.len()];
    for z in 0..d.nz {
        for y in 0..d.ny {
            let row = d.nx * (y + d.ny * z);
            let prow = pad(0, y, z);
            label[row..row + d.nx].copy_from_slice(&lab[prow..prow + d.nx]);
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

    #[test]
    fn components_split_pockets() {
        let mut g = Grid::empty(Dims::new(3, 1, 1));
        g.set_blocked(Pos::new(1, 0, 0), true);
        let l = components(&g);
        assert_ne!(l[0], l[2]);
        assert_eq!(l[1], u32::MAX);
    }
}
