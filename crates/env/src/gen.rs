//! Obstacle generators: the first step of the data flow (seed → [`Grid`]). Every generator is a
//! pure function of its [`MapConfig`] and a [`ChaCha8Rng`], so a seed gives the same map on every
//! machine. Four kinds exist: urban buildings (axis-aligned columns standing on the ground),
//! floating boxes, random voxel clutter, and the default `Mixed` low-altitude city, which spends
//! the obstacle budget on buildings first, then floating boxes, then clutter.
//!
//! Density is the fraction of voxels that are obstacles. Buildings and boxes are added until the
//! budget `round(density * len)` is reached; the last shape is clipped voxel by voxel so the
//! realised density equals the target (overlaps never count twice). A bounded number of shape
//! attempts guarantees termination; a budget they cannot fill (near a kind's capacity) is an
//! error, never a silently sparser map.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{check_dims, EnvError};
use crate::grid::{Dims, Grid, Pos};

/// The obstacle family of a map.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleKind {
    /// Buildings: columns from the ground (`z = 0`) with random footprints and heights.
    Urban,
    /// Floating axis-aligned boxes anywhere in the volume.
    Boxes,
    /// Independent random voxels.
    Clutter,
    /// Low-altitude city (default): 60% of the budget in buildings, 25% in floating boxes
    /// (e.g. bridges, signs), 15% in clutter (e.g. trees, wires).
    #[default]
    Mixed,
}

impl std::str::FromStr for ObstacleKind {
    type Err = EnvError;

    /// Parses the snake_case names used in TOML and JSON: `urban`, `boxes`, `clutter`, `mixed`.
    fn from_str(s: &str) -> Result<Self, EnvError> {
        match s {
            "urban" => Ok(Self::Urban),
            "boxes" => Ok(Self::Boxes),
            "clutter" => Ok(Self::Clutter),
            "mixed" => Ok(Self::Mixed),
            _ => Err(EnvError::config(
                "world.map.kind",
                format!("unknown obstacle kind `{s}` (urban, boxes, clutter, mixed)"),
            )),
        }
    }
}

/// Everything that determines a map apart from the random stream.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MapConfig {
    /// Grid size in voxels (default 20³, the paper's smallest environment).
    pub dims: Dims,
    /// Obstacle family (default `mixed`).
    pub kind: ObstacleKind,
    /// Target obstacle fraction in `[0, 1)` (default 0.12; the paper does not state one).
    pub density: f64,
    /// Building and box footprint side range in voxels, inclusive (default 2..=5).
    pub footprint_min: usize,
    /// See `footprint_min`.
    pub footprint_max: usize,
    /// Tallest building as a fraction of `nz` (default 0.8: a flight layer stays open above).
    pub max_height_frac: f64,
    /// Floating box side range in voxels along z, inclusive (default 1..=3).
    pub box_height_max: usize,
}

impl Default for MapConfig {
    fn default() -> Self {
        Self {
            dims: Dims::cube(20),
            kind: ObstacleKind::Mixed,
            density: 0.12,
            footprint_min: 2,
            footprint_max: 5,
            max_height_frac: 0.8,
            box_height_max: 3,
        }
    }
}

impl MapConfig {
    /// The default map config for a cube of side `n`.
    pub fn cube(n: usize) -> Self {
        Self {
            dims: Dims::cube(n),
            ..Self::default()
        }
    }

    /// Checks every field; [`generate_map`] calls it first.
    pub fn validate(&self) -> Result<(), EnvError> {
        check_dims(self.dims)?;
        if !(0.0..1.0).contains(&self.density) || self.density.is_nan() {
            return Err(EnvError::InvalidDensity(self.density));
        }
        if self.footprint_min == 0 || self.footprint_min > self.footprint_max {
            return Err(EnvError::config(
                "world.map.footprint_min",
                format!(
                    "need 1 <= footprint_min <= footprint_max, got {}..={}",
                    self.footprint_min, self.footprint_max
                ),
            ));
        }
        if !(self.max_height_frac > 0.0 && self.max_height_frac <= 1.0) {
            return Err(EnvError::config(
                "world.map.max_height_frac",
                format!("must be in (0, 1], got {}", self.max_height_frac),
            ));
        }
        if self.box_height_max == 0 {
            return Err(EnvError::config(
                "world.map.box_height_max",
                "must be >= 1, got 0",
            ));
        }
        // Buildings never rise above the height cap, so pure urban maps cannot be denser.
        let cap = self.max_height() as f64 / self.dims.nz as f64;
        if self.kind == ObstacleKind::Urban && self.density > cap {
            return Err(EnvError::config(
                "world.map.density",
                format!(
                    "urban maps hold at most {cap:.3} obstacles (buildings up to {} of {} layers), got {}",
                    self.max_height(),
                    self.dims.nz,
                    self.density
                ),
            ));
        }
        Ok(())
    }

    /// The tallest building, in voxels: `round(max_height_frac · nz)`, at least 1.
    fn max_height(&self) -> usize {
        ((self.max_height_frac * self.dims.nz as f64).round() as usize).clamp(1, self.dims.nz)
    }
}

/// Generates a map. Deterministic in `(cfg, rng state)`.
///
/// Errors: invalid dimensions or density, or an invalid shape range.
pub fn generate_map(cfg: &MapConfig, rng: &mut ChaCha8Rng) -> Result<Grid, EnvError> {
    cfg.validate()?;
    let mut b = Builder {
        dims: cfg.dims,
        blocked: vec![false; cfg.dims.len()],
        count: 0,
    };
    let budget = (cfg.density * cfg.dims.len() as f64).round() as usize;
    match cfg.kind {
        ObstacleKind::Urban => buildings(&mut b, cfg, budget, rng),
        ObstacleKind::Boxes => boxes(&mut b, cfg, budget, rng),
        ObstacleKind::Clutter => clutter(&mut b, budget, rng),
        ObstacleKind::Mixed => {
            buildings(&mut b, cfg, budget * 60 / 100, rng);
            boxes(&mut b, cfg, budget * 85 / 100, rng);
            clutter(&mut b, budget, rng);
        }
    }
    if b.count < budget {
        // Only reachable near a kind's capacity, where random shapes rarely add new voxels.
        return Err(EnvError::config(
            "world.map.density",
            format!(
                "{} map reached only {} of {budget} obstacle voxels within the attempt bound",
                format!("{:?}", cfg.kind).to_lowercase(),
                b.count
            ),
        ));
    }
    Ok(Grid::from_blocked(cfg.dims, b.blocked).expect("builder keeps the length"))
}

/// Accumulates obstacle voxels and counts them (overlaps count once).
struct Builder {
    dims: Dims,
    blocked: Vec<bool>,
    count: usize,
}

impl Builder {
    /// Fills the box `[lo, hi)` voxel by voxel, stopping as soon as `count` reaches `budget`.
    fn fill(&mut self, lo: [usize; 3], hi: [usize; 3], budget: usize) {
        for z in lo[2]..hi[2] {
            for y in lo[1]..hi[1] {
                for x in lo[0]..hi[0] {
                    if self.count >= budget {
                        return;
                    }
                    let i = self.dims.index(Pos::new(x as i32, y as i32, z as i32));
                    if !self.blocked[i] {
                        self.blocked[i] = true;
                        self.count += 1;
                    }
                }
            }
        }
    }
}

/// Upper bound on shape attempts per voxel of budget: guarantees termination even when every
/// new shape lands on existing obstacles.
const ATTEMPTS_PER_VOXEL: usize = 4;

/// A random footprint `[x0, x1) × [y0, y1)` inside the grid.
fn footprint(cfg: &MapConfig, rng: &mut ChaCha8Rng) -> ([usize; 2], [usize; 2]) {
    let d = cfg.dims;
    let w = rng
        .gen_range(cfg.footprint_min..=cfg.footprint_max)
        .min(d.nx);
    let h = rng
        .gen_range(cfg.footprint_min..=cfg.footprint_max)
        .min(d.ny);
    let x0 = rng.gen_range(0..=d.nx - w);
    let y0 = rng.gen_range(0..=d.ny - h);
    ([x0, y0], [x0 + w, y0 + h])
}

fn buildings(b: &mut Builder, cfg: &MapConfig, budget: usize, rng: &mut ChaCha8Rng) {
    let max_h = cfg.max_height();
    let mut attempts = budget.saturating_mul(ATTEMPTS_PER_VOXEL);
    while b.count < budget && attempts > 0 {
        attempts -= 1;
        let (lo, hi) = footprint(cfg, rng);
        let height = rng.gen_range(1..=max_h);
        // Fill bottom-up so a clipped last building still stands on the ground.
        for z in 0..height {
            b.fill([lo[0], lo[1], z], [hi[0], hi[1], z + 1], budget);
        }
    }
}

fn boxes(b: &mut Builder, cfg: &MapConfig, budget: usize, rng: &mut ChaCha8Rng) {
    let nz = cfg.dims.nz;
    let mut attempts = budget.saturating_mul(ATTEMPTS_PER_VOXEL);
    while b.count < budget && attempts > 0 {
        attempts -= 1;
        let (lo, hi) = footprint(cfg, rng);
        let h = rng.gen_range(1..=cfg.box_height_max).min(nz);
        let z0 = rng.gen_range(0..=nz - h);
        b.fill([lo[0], lo[1], z0], [hi[0], hi[1], z0 + h], budget);
    }
}

fn clutter(b: &mut Builder, budget: usize, rng: &mut ChaCha8Rng) {
    let free = b.blocked.len() - b.count;
    let want = budget.saturating_sub(b.count);
    if want == 0 || free == 0 {
        return;
    }
    // Exactly `want` uniformly chosen free voxels (one Bernoulli draw per voxel would miss the
    // budget). Sparse case: rejection sampling of random indices, O(want). Dense case:
    // selection sampling (Knuth's algorithm S), one pass.
    if want * 2 <= free {
        let mut placed = 0;
        while placed < want {
            let i = rng.gen_range(0..b.blocked.len());
            if !b.blocked[i] {
                b.blocked[i] = true;
                b.count += 1;
                placed += 1;
            }
        }
        return;
    }
    let mut need = want.min(free);
    let mut left = free;
    for i in 0..b.blocked.len() {
        if need == 0 {
            break;
        }
        if b.blocked[i] {
            continue;
        }
        if rng.gen_range(0..left) < need {
            b.blocked[i] = true;
            b.count += 1;
            need -= 1;
        }
        left -= 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn gen(kind: ObstacleKind, density: f64, seed: u64) -> Grid {
        let cfg = MapConfig {
            kind,
            density,
            ..MapConfig::default()
        };
        generate_map(&cfg, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap()
    }

    #[test]
    fn same_seed_same_map_other_seed_other_map() {
        for kind in [
            ObstacleKind::Urban,
            ObstacleKind::Boxes,
            ObstacleKind::Clutter,
            ObstacleKind::Mixed,
        ] {
            assert_eq!(gen(kind, 0.15, 3), gen(kind, 0.15, 3), "{kind:?}");
            assert_ne!(gen(kind, 0.15, 3), gen(kind, 0.15, 4), "{kind:?}");
        }
    }

    #[test]
    fn density_is_met_exactly() {
        for kind in [
            ObstacleKind::Urban,
            ObstacleKind::Boxes,
            ObstacleKind::Clutter,
            ObstacleKind::Mixed,
        ] {
            for density in [0.0, 0.05, 0.2, 0.4] {
                let g = gen(kind, density, 11);
                let want = (density * 8000.0).round() as usize;
                assert_eq!(g.obstacle_count(), want, "{kind:?} {density}");
            }
        }
    }

    #[test]
    fn buildings_stand_on_the_ground() {
        let g = gen(ObstacleKind::Urban, 0.2, 5);
        let d = g.dims();
        for i in 0..d.len() {
            let p = d.pos(i);
            if g.is_blocked_index(i) && p.z > 0 {
                assert!(
                    !g.is_free(Pos::new(p.x, p.y, p.z - 1)),
                    "floating voxel at {p:?}"
                );
            }
        }
    }

    #[test]
    fn bad_inputs_are_errors() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        for density in [1.0, 1.5, -0.1, f64::NAN] {
            let cfg = MapConfig {
                density,
                ..MapConfig::default()
            };
            assert!(matches!(
                generate_map(&cfg, &mut rng),
                Err(EnvError::InvalidDensity(_))
            ));
        }
        let cfg = MapConfig {
            dims: Dims::new(0, 5, 5),
            ..MapConfig::default()
        };
        assert!(matches!(
            generate_map(&cfg, &mut rng),
            Err(EnvError::InvalidDims(_))
        ));
        let cfg = MapConfig {
            footprint_min: 6,
            footprint_max: 2,
            ..MapConfig::default()
        };
        assert!(generate_map(&cfg, &mut rng).is_err());
        // Denser than the building height cap allows.
        let cfg = MapConfig {
            kind: ObstacleKind::Urban,
            density: 0.9,
            ..MapConfig::default()
        };
        assert!(matches!(
            generate_map(&cfg, &mut rng),
            Err(EnvError::InvalidConfig { .. })
        ));
    }

    #[test]
    fn tiny_grids_work() {
        let cfg = MapConfig {
            dims: Dims::new(1, 1, 3),
            density: 0.3,
            ..MapConfig::default()
        };
        let g = generate_map(&cfg, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        assert_eq!(g.obstacle_count(), 1);
    }
}
