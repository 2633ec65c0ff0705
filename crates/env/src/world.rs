//! Instances, evaluation suites and the training stream: the seed → world stage of the data
//! flow. An [`Instance`] is everything an episode needs that does not change during it: the
//! grid, its distance field, the scenario and the A* reference paths (the paper's P_ref).
//!
//! Seeds: instance `k` of `Suite { seed }` is generated from `instance_seed(Stream::Suite, seed,
//! k)`, training instance `k` of a `TrainStream { seed }` from `instance_seed(Stream::Train,
//! seed, k)`. The top bit of the 64-bit instance seed is 0 for suites and 1 for training, so the
//! two sets of seeds (and hence of ChaCha8 streams) are disjoint by construction: no evaluation
//! map is ever trained on.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::astar::{AstarOptions, AstarSearcher};
use crate::distance::DistanceField;
use crate::error::EnvError;
use crate::gen::{generate_map, MapConfig, ObstacleKind};
use crate::grid::{Dims, Grid, Pos};
use crate::scenario::{place_scenario, Placement, Scenario, ScenarioConfig};

/// Everything that makes an instance, apart from its seed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct WorldConfig {
    /// The obstacle generator.
    pub map: MapConfig,
    /// Starts and targets.
    pub scenario: ScenarioConfig,
    /// Cost terms of the reference-path A* (default: plain shortest paths).
    pub astar: AstarOptions,
}

impl WorldConfig {
    /// The default world on a cube of side `n` (the paper's 20, 30, 40).
    pub fn cube(n: usize) -> Self {
        Self {
            map: MapConfig::cube(n),
            ..Self::default()
        }
    }
}

/// One world: map, distance field, scenario and reference paths.
#[derive(Clone, Debug, PartialEq)]
pub struct Instance {
    /// The voxel grid.
    pub grid: Grid,
    /// Distance to the nearest obstacle, boundary counted as obstacle.
    pub distance: DistanceField,
    /// Starts and targets.
    pub scenario: Scenario,
    /// A* path per UAV, start and target included.
    pub ref_paths: Vec<Vec<Pos>>,
    /// Geodesic distance field per UAV: the number of 6-connected moves through free voxels
    /// from every voxel to UAV i's target (`u32::MAX` where unreachable; [`Grid::index`]
    /// order). Read by the `geodesic` shaping potential (docs/ENV.md, "Reward").
    pub target_fields: Vec<Vec<u32>>,
    /// The seed it was generated from (`None` for imported or hand-made instances).
    pub seed: Option<u64>,
}

impl Instance {
    /// Builds an instance from a grid and a scenario: computes the distance field and the
    /// reference paths, checking that every position is free and every target reachable.
    pub fn from_parts(
        grid: Grid,
        scenario: Scenario,
        astar: AstarOptions,
    ) -> Result<Self, EnvError> {
        if scenario.starts.len() != scenario.targets.len() {
            return Err(EnvError::LengthMismatch {
                what: "scenario targets",
                expected: scenario.starts.len(),
                got: scenario.targets.len(),
            });
        }
        for &p in &scenario.starts {
            if !grid.is_free(p) {
                return Err(EnvError::NotFree {
                    what: "start",
                    pos: p,
                });
            }
        }
        for &p in &scenario.targets {
            if !grid.is_free(p) {
                return Err(EnvError::NotFree {
                    what: "target",
                    pos: p,
                });
            }
        }
        let distance = DistanceField::new(&grid);
        let mut searcher = AstarSearcher::new(grid.dims());
        let mut ref_paths = Vec::with_capacity(scenario.n_uavs());
        for (uav, (&s, &t)) in scenario.starts.iter().zip(&scenario.targets).enumerate() {
            let mut path = Vec::new();
            if !searcher.search(&grid, Some(&distance), s, t, astar, &mut path) {
                return Err(EnvError::Unreachable {
                    uav,
                    start: s,
                    target: t,
                });
            }
            ref_paths.push(path);
        }
        let target_fields = target_fields(&grid, &scenario);
        Ok(Self {
            grid,
            distance,
            scenario,
            ref_paths,
            target_fields,
            seed: None,
        })
    }

    /// The grid size.
    pub fn dims(&self) -> Dims {
        self.grid.dims()
    }

    /// Number of UAVs.
    pub fn n_uavs(&self) -> usize {
        self.scenario.n_uavs()
    }

    /// UAV `uav`'s geodesic field ([`Instance::target_fields`]; empty where an instance was
    /// built without them).
    #[inline]
    pub fn target_field(&self, uav: usize) -> &[u32] {
        self.target_fields.get(uav).map_or(&[], Vec::as_slice)
    }

    /// Geodesic moves from `p` to UAV `uav`'s target, or `None` when `p` is off the grid, in an
    /// obstacle or cut off from the target.
    #[inline]
    pub fn geodesic_to_target(&self, uav: usize, p: Pos) -> Option<u32> {
        let d = self.grid.dims();
        if !d.contains(p) {
            return None;
        }
        let v = self.target_fields[uav][d.index(p)];
        (v != u32::MAX).then_some(v)
    }
}

/// One BFS distance field per target (see [`Instance::target_fields`]).
pub fn target_fields(grid: &Grid, scenario: &Scenario) -> Vec<Vec<u32>> {
    let mut fields = crate::bfs::BfsFields::new(grid);
    scenario.targets.iter().map(|&t| fields.field(t)).collect()
}

/// Maps tried per instance before giving up (a map whose free space cannot host the scenario
/// is replaced by the next map of the same stream).
const MAPS_PER_INSTANCE: usize = 8;

/// Generates the instance of `seed`: map, scenario, distance field, reference paths.
/// Deterministic in `(world, seed)`.
pub fn make_instance(world: &WorldConfig, seed: u64) -> Result<Instance, EnvError> {
    world.map.validate()?;
    world.scenario.validate()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut last = None;
    for _ in 0..MAPS_PER_INSTANCE {
        let grid = generate_map(&world.map, &mut rng)?;
        match place_scenario(&grid, &world.scenario, &mut rng) {
            Ok(sc) => {
                let mut inst = Instance::from_parts(grid, sc, world.astar)?;
                inst.seed = Some(seed);
                return Ok(inst);
            }
            // Impossible whatever the map: no point in retrying.
            Err(e @ (EnvError::ImpossibleDistance { .. } | EnvError::InvalidConfig { .. })) => {
                return Err(e)
            }
            Err(e) => last = Some(e),
        }
    }
    Err(last.expect("at least one map was tried"))
}

/// Which seed stream an instance comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stream {
    /// Evaluation suites (top seed bit 0).
    Suite,
    /// Training instances (top seed bit 1).
    Train,
}

/// The 64-bit seed of instance `k` of the stream with base seed `base`. SplitMix64 mixing of
/// `(base, k)`, then the top bit is forced to 0 (suites) or 1 (training).
pub fn instance_seed(stream: Stream, base: u64, k: u64) -> u64 {
    let mut z = base
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(k.wrapping_add(1).wrapping_mul(0xD1B5_4A32_D192_ED03));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    match stream {
        Stream::Suite => z & !(1 << 63),
        Stream::Train => z | (1 << 63),
    }
}

/// A fixed evaluation suite: `count` instances that are the same forever for the same
/// `(size, seed, count, world)` and generator version ([`crate::format::SUITE_VERSION`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Suite {
    /// Cube side (20, 30, 40 in the paper).
    pub size: usize,
    /// Suite seed.
    pub seed: u64,
    /// Number of instances (paper: 128 evaluation maps).
    pub count: usize,
    /// The world config; its `map.dims` is the `size`³ cube.
    pub world: WorldConfig,
}

impl Suite {
    /// The default suite world on a `size`³ cube.
    pub fn new(size: usize, seed: u64, count: usize) -> Self {
        Self {
            size,
            seed,
            count,
            world: WorldConfig::cube(size),
        }
    }

    /// A suite with a custom world; `world.map.dims` is overwritten with the `size`³ cube.
    pub fn with_world(size: usize, seed: u64, count: usize, mut world: WorldConfig) -> Self {
        world.map.dims = Dims::cube(size);
        Self {
            size,
            seed,
            count,
            world,
        }
    }

    /// Seed of instance `k`.
    pub fn instance_seed(&self, k: usize) -> u64 {
        instance_seed(Stream::Suite, self.seed, k as u64)
    }

    /// Instance `k` alone.
    pub fn instance(&self, k: usize) -> Result<Instance, EnvError> {
        make_instance(&self.world, self.instance_seed(k))
    }

    /// The reference a trajectory file records for this suite and its generated `instances`.
    pub fn suite_ref(&self, instances: &[Instance]) -> crate::trajectory::SuiteRef {
        crate::trajectory::SuiteRef {
            size: self.size,
            seed: self.seed,
            count: self.count,
            fingerprint: crate::format::fingerprint(instances),
        }
    }

    /// All `count` instances, in order.
    pub fn instances(&self) -> Result<Vec<Instance>, EnvError> {
        if self.world.map.dims != Dims::cube(self.size) {
            return Err(EnvError::config(
                "suite.size",
                format!(
                    "size {} disagrees with world.map.dims {}",
                    self.size, self.world.map.dims
                ),
            ));
        }
        if self.count == 0 {
            return Err(EnvError::config(
                "suite.count",
                "0 instances: a suite needs at least one, or no rate over it is defined",
            ));
        }
        (0..self.count).map(|k| self.instance(k)).collect()
    }
}

/// Families of training worlds: each training instance draws its placement, obstacle density
/// and obstacle kind uniformly from these lists, from its own seed (so the same seed gives the
/// same instance). An empty list keeps the world's own value; all empty (the default) trains on
/// the world alone, as the paper does. Evaluation suites are not affected: they keep the
/// world's one family.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct WorldMix {
    /// Start and target placements to draw from.
    pub placements: Vec<Placement>,
    /// Obstacle densities to draw from, each in `[0, 1)`.
    pub densities: Vec<f64>,
    /// Obstacle kinds to draw from.
    pub kinds: Vec<ObstacleKind>,
}

impl WorldMix {
    /// Whether the mix is the world alone (every list empty).
    pub fn is_empty(&self) -> bool {
        self.placements.is_empty() && self.densities.is_empty() && self.kinds.is_empty()
    }

    /// Number of families (the product of the non-empty list lengths).
    pub fn families(&self) -> usize {
        self.placements.len().max(1) * self.densities.len().max(1) * self.kinds.len().max(1)
    }

    /// Family `i` of `base` (`i < self.families()`; placements vary slowest, kinds fastest).
    pub fn family(&self, base: &WorldConfig, i: usize) -> WorldConfig {
        let (nd, nk) = (self.densities.len().max(1), self.kinds.len().max(1));
        let mut w = base.clone();
        if let Some(&p) = self.placements.get(i / (nd * nk)) {
            w.scenario.placement = p;
        }
        if let Some(&d) = self.densities.get((i / nk) % nd) {
            w.map.density = d;
        }
        if let Some(&k) = self.kinds.get(i % nk) {
            w.map.kind = k;
        }
        w
    }

    /// The family of the instance with seed `seed`: a SplitMix64 hash of the seed, so it is
    /// independent of the instance's own random stream.
    pub fn family_of_seed(&self, seed: u64) -> usize {
        let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z % self.families() as u64) as usize
    }

    /// Checks every family of `base`; errors name the field `train_mix`, where the
    /// environment configuration holds the mix.
    pub fn validate(&self, base: &WorldConfig) -> Result<(), EnvError> {
        for &d in &self.densities {
            if !(0.0..1.0).contains(&d) {
                return Err(EnvError::config(
                    "train_mix.densities",
                    format!("each density must be in [0, 1), got {d}"),
                ));
            }
        }
        for i in 0..self.families() {
            let w = self.family(base, i);
            w.map.validate().map_err(|e| {
                EnvError::config(
                    "train_mix",
                    format!(
                        "family (placement {:?}, density {}, kind {:?}) is invalid: {e}",
                        w.scenario.placement, w.map.density, w.map.kind
                    ),
                )
            })?;
        }
        Ok(())
    }
}

/// Training instances from the training seed stream (disjoint from every suite's).
#[derive(Clone, Debug)]
pub struct TrainStream {
    world: WorldConfig,
    mix: WorldMix,
    seed: u64,
    next: u64,
}

impl TrainStream {
    /// The stream of training instances for `seed`; validates the world config.
    pub fn new(world: WorldConfig, seed: u64) -> Result<Self, EnvError> {
        Self::with_mix(world, WorldMix::default(), seed)
    }

    /// The stream of training instances for `seed`, each from a family of `mix` (see
    /// [`WorldMix`]); validates the world and every family.
    pub fn with_mix(world: WorldConfig, mix: WorldMix, seed: u64) -> Result<Self, EnvError> {
        world.map.validate()?;
        world.scenario.validate()?;
        mix.validate(&world)?;
        Ok(Self {
            world,
            mix,
            seed,
            next: 0,
        })
    }

    /// The world config instances are drawn from.
    pub fn world(&self) -> &WorldConfig {
        &self.world
    }

    /// How many instances have been drawn.
    pub fn drawn(&self) -> u64 {
        self.next
    }

    /// The next training instance.
    pub fn next_instance(&mut self) -> Result<Instance, EnvError> {
        let inst = self.instance(self.next);
        self.next += 1;
        inst
    }

    /// Training instance `i` of the stream (what the `i`-th [`Self::next_instance`] returns): a
    /// pure function of the seed and `i`, so instances can be made ahead, in any order.
    pub fn instance(&self, i: u64) -> Result<Instance, EnvError> {
        let s = instance_seed(Stream::Train, self.seed, i);
        if self.mix.is_empty() {
            make_instance(&self.world, s)
        } else {
            let family = self.mix.family(&self.world, self.mix.family_of_seed(s));
            make_instance(&family, s)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suites_are_reproducible_and_seeds_disjoint() {
        let suite = Suite::new(12, 7, 4);
        let a = suite.instances().unwrap();
        let b = suite.instances().unwrap();
        assert_eq!(a, b);
        assert_ne!(a[0].grid, a[1].grid);
        for k in 0..1000u64 {
            assert_eq!(instance_seed(Stream::Suite, 7, k) >> 63, 0);
            assert_eq!(instance_seed(Stream::Train, 7, k) >> 63, 1);
        }
    }

    #[test]
    fn reference_paths_connect_starts_to_targets() {
        let inst = make_instance(&WorldConfig::default(), 3).unwrap();
        for (i, p) in inst.ref_paths.iter().enumerate() {
            assert_eq!(p[0], inst.scenario.starts[i]);
            assert_eq!(*p.last().unwrap(), inst.scenario.targets[i]);
            assert_eq!(
                p.len() as u32 - 1,
                crate::astar::bfs_distances(&inst.grid, p[0])
                    [inst.grid.dims().index(*p.last().unwrap())]
            );
        }
    }

    #[test]
    fn a_training_mix_draws_every_family_reproducibly() {
        let world = WorldConfig::cube(10);
        let mix = WorldMix {
            placements: vec![Placement::Uniform, Placement::Cross],
            densities: vec![0.05, 0.2],
            kinds: vec![ObstacleKind::Urban, ObstacleKind::Clutter],
        };
        assert_eq!(mix.families(), 8);
        let f = mix.family(&world, 5); // cross (5 / 4 = 1), density 0.05 ((5 / 2) % 2 = 0), clutter
        assert_eq!(f.scenario.placement, Placement::Cross);
        assert_eq!(f.map.density, 0.05);
        assert_eq!(f.map.kind, ObstacleKind::Clutter);
        let draw = |n: usize| {
            let mut s = TrainStream::with_mix(world.clone(), mix.clone(), 3).unwrap();
            (0..n)
                .map(|_| s.next_instance().unwrap())
                .collect::<Vec<_>>()
        };
        let (a, b) = (draw(48), draw(48));
        assert_eq!(a, b, "the same seed gives the same instances");
        let mut seen = std::collections::HashSet::new();
        for inst in &a {
            let i = mix.family_of_seed(inst.seed.unwrap());
            seen.insert(i);
            // Each instance is exactly its family's instance of that seed.
            let fam = mix.family(&world, i);
            assert_eq!(*inst, make_instance(&fam, inst.seed.unwrap()).unwrap());
        }
        assert_eq!(seen.len(), 8, "48 draws cover the 8 families");
    }

    #[test]
    fn an_empty_mix_is_the_world_alone() {
        let world = WorldConfig::cube(10);
        let mut plain = TrainStream::new(world.clone(), 5).unwrap();
        let mut mixed = TrainStream::with_mix(world, WorldMix::default(), 5).unwrap();
        for _ in 0..4 {
            assert_eq!(
                plain.next_instance().unwrap(),
                mixed.next_instance().unwrap()
            );
        }
    }

    #[test]
    fn a_bad_mix_names_the_field() {
        let mix = WorldMix {
            densities: vec![0.1, -0.5],
            ..WorldMix::default()
        };
        let e = TrainStream::with_mix(WorldConfig::cube(10), mix, 1).unwrap_err();
        assert!(e.to_string().contains("train_mix.densities"), "{e}");
        assert!(e.to_string().contains("-0.5"), "{e}");
    }

    #[test]
    fn from_parts_rejects_bad_scenarios() {
        let mut g = Grid::empty(Dims::new(3, 1, 1));
        g.set_blocked(Pos::new(1, 0, 0), true);
        let sc = Scenario {
            starts: vec![Pos::new(0, 0, 0)],
            targets: vec![Pos::new(2, 0, 0)],
        };
        assert!(matches!(
            Instance::from_parts(g.clone(), sc, AstarOptions::default()),
            Err(EnvError::Unreachable { .. })
        ));
        let sc = Scenario {
            starts: vec![Pos::new(1, 0, 0)],
            targets: vec![Pos::new(2, 0, 0)],
        };
        assert!(matches!(
            Instance::from_parts(g, sc, AstarOptions::default()),
            Err(EnvError::NotFree { .. })
        ));
    }
}
