//! Property tests of the geometric core on random small worlds: the distance field against
//! brute force, A* against BFS, generation determinism, the RLE/suite round trip and the
//! symmetry of the collision rules; A* also against the `pathfinding` crate.

use pgl_env::format::{rle_decode, rle_encode};
use pgl_env::{
    astar, bfs_distances, check_transition, components, generate_map, place_scenario, ChaCha8Rng,
    Dims, DistanceField, EnvError, Grid, MapConfig, ObstacleKind, Placement, Pos, ScenarioConfig,
};
use proptest::prelude::*;
use rand::SeedableRng;

fn kind() -> impl Strategy<Value = ObstacleKind> {
    prop_oneof![
        Just(ObstacleKind::Urban),
        Just(ObstacleKind::Boxes),
        Just(ObstacleKind::Clutter),
        Just(ObstacleKind::Mixed),
    ]
}

fn world() -> impl Strategy<Value = (Grid, u64)> {
    (
        1usize..9,
        1usize..9,
        1usize..9,
        0.0f64..0.6,
        kind(),
        any::<u64>(),
    )
        .prop_map(|(nx, ny, nz, density, kind, seed)| {
            let cfg = MapConfig {
                dims: Dims::new(nx, ny, nz),
                kind,
                density,
                ..MapConfig::default()
            };
            (
                generate_map(&cfg, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap(),
                seed,
            )
        })
}

fn brute(grid: &Grid, p: Pos) -> f32 {
    let d = grid.dims();
    let faces = [
        p.x + 1,
        d.nx as i32 - p.x,
        p.y + 1,
        d.ny as i32 - p.y,
        p.z + 1,
        d.nz as i32 - p.z,
    ];
    let f = *faces.iter().min().unwrap() as i64;
    let mut best = f * f;
    for i in 0..d.len() {
        if grid.is_blocked_index(i) {
            best = best.min(p.dist2(d.pos(i)));
        }
    }
    (best as f32).sqrt()
}

proptest! {
    // No regression files in the source tree: failures print their minimal input instead.
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn distance_field_is_exact((grid, _) in world()) {
        let df = DistanceField::new(&grid);
        let d = grid.dims();
        for i in 0..d.len() {
            prop_assert_eq!(df.at_index(i), brute(&grid, d.pos(i)));
        }
    }

    #[test]
    fn astar_is_optimal((grid, seed) in world()) {
        let d = grid.dims();
        let a = d.pos(seed as usize % d.len());
        let b = d.pos((seed >> 20) as usize % d.len());
        let bfs = bfs_distances(&grid, a);
        match astar(&grid, a, b) {
            Some(path) => {
                prop_assert_eq!(path.len() as u32 - 1, bfs[d.index(b)]);
                prop_assert!(path.windows(2).all(|w| w[0].manhattan(w[1]) == 1));
                prop_assert!(path.iter().all(|&p| grid.is_free(p)));
            }
            None => prop_assert!(!grid.is_free(a) || !grid.is_free(b) || bfs[d.index(b)] == u32::MAX),
        }
    }

    #[test]
    fn astar_agrees_with_the_pathfinding_crate((grid, seed) in world()) {
        let d = grid.dims();
        let a = d.pos(seed as usize % d.len());
        let b = d.pos((seed >> 24) as usize % d.len());
        // The crate searches from any node; ours requires free endpoints (tested above).
        prop_assume!(grid.is_free(a) && grid.is_free(b));
        let theirs = pathfinding::directed::astar::astar(
            &a,
            |p| grid.free_neighbours(*p).map(|q| (q, 1u32)).collect::<Vec<_>>(),
            |p| p.manhattan(b) as u32,
            |p| *p == b,
        );
        let ours = astar(&grid, a, b);
        match (ours, theirs) {
            (Some(o), Some((_, cost))) => prop_assert_eq!(o.len() as u32 - 1, cost),
            (None, None) => {}
            (o, t) => prop_assert!(false, "ours {:?} theirs {:?}", o, t),
        }
    }

    #[test]
    fn generation_is_deterministic(density in 0.0f64..0.5, k in kind(), seed in any::<u64>()) {
        let cfg = MapConfig { dims: Dims::new(7, 6, 5), kind: k, density, ..MapConfig::default() };
        let a = generate_map(&cfg, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
        let b = generate_map(&cfg, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
        prop_assert_eq!(a, b);
    }

    #[test]
    fn rle_round_trips((grid, _) in world()) {
        prop_assert_eq!(rle_decode(grid.dims(), &rle_encode(&grid)).unwrap(), grid);
    }

    #[test]
    fn collision_rules_ignore_uav_order(
        moves in proptest::collection::vec((0i32..4, 0i32..4, 0i32..2, 0usize..7), 2..5),
    ) {
        let grid = Grid::empty(Dims::new(4, 4, 2));
        let prev: Vec<Pos> = moves.iter().map(|&(x, y, z, _)| Pos::new(x, y, z)).collect();
        let next: Vec<Pos> = moves
            .iter()
            .map(|&(x, y, z, a)| Pos::new(x, y, z).step(pgl_env::Action::ALL[a]))
            .collect();
        let mut fwd = Vec::new();
        check_transition(&grid, &prev, &next, 1.0, 1, &mut fwd);
        let rp: Vec<Pos> = prev.iter().rev().copied().collect();
        let rn: Vec<Pos> = next.iter().rev().copied().collect();
        let mut rev = Vec::new();
        check_transition(&grid, &rp, &rn, 1.0, 1, &mut rev);
        prop_assert_eq!(fwd.len(), rev.len());
        let n = prev.len();
        let mut a: Vec<_> = fwd.iter().map(|c| (c.kind, c.uav, c.other)).collect();
        let mut b: Vec<_> = rev
            .iter()
            .map(|c| {
                // Map reversed indices back and restore the `uav < other` order.
                let u = n - 1 - c.uav;
                match c.other.map(|o| n - 1 - o) {
                    Some(o) => (c.kind, u.min(o), Some(u.max(o))),
                    None => (c.kind, u, None),
                }
            })
            .collect();
        a.sort_by_key(|x| format!("{x:?}"));
        b.sort_by_key(|x| format!("{x:?}"));
        prop_assert_eq!(a, b);
    }

    #[test]
    fn placement_meets_its_guarantees_or_says_why(
        (grid, seed) in world(),
        n_uavs in 1usize..6,
        min_dist in 0.0f32..8.0,
        cross in any::<bool>(),
    ) {
        let cfg = ScenarioConfig {
            n_uavs,
            min_start_target_dist: min_dist,
            placement: if cross { Placement::Cross } else { Placement::Uniform },
            max_attempts: 2000,
            ..ScenarioConfig::default()
        };
        match place_scenario(&grid, &cfg, &mut ChaCha8Rng::seed_from_u64(seed)) {
            Ok(sc) => {
                let d = grid.dims();
                let label = components(&grid);
                let all: Vec<Pos> = sc.starts.iter().chain(&sc.targets).copied().collect();
                prop_assert_eq!(all.len(), 2 * n_uavs);
                for (k, &p) in all.iter().enumerate() {
                    prop_assert!(grid.is_free(p));
                    prop_assert!(all[k + 1..].iter().all(|&q| q != p));
                }
                for (s, t) in sc.starts.iter().zip(&sc.targets) {
                    prop_assert!(s.dist(*t) >= min_dist);
                    prop_assert_eq!(label[d.index(*s)], label[d.index(*t)]);
                }
            }
            Err(e) => prop_assert!(matches!(
                e,
                EnvError::TooManyUavs { .. }
                    | EnvError::ImpossibleDistance { .. }
                    | EnvError::PlacementFailed { .. }
            ), "unexpected error {e}"),
        }
    }
}

#[test]
fn grids_up_to_128_cubed_work() {
    let world = pgl_env::WorldConfig::cube(128);
    let inst = pgl_env::make_instance(&world, 1).unwrap();
    assert_eq!(inst.grid.dims().len(), 128 * 128 * 128);
    assert!((inst.grid.density() - 0.12).abs() < 1e-6);
    for (i, p) in inst.ref_paths.iter().enumerate() {
        assert_eq!(p[0], inst.scenario.starts[i]);
        assert_eq!(*p.last().unwrap(), inst.scenario.targets[i]);
    }
    // Spot-check the distance field against brute force on a few voxels.
    let d = inst.grid.dims();
    for i in (0..d.len()).step_by(d.len() / 7) {
        assert_eq!(inst.distance.at_index(i), brute(&inst.grid, d.pos(i)));
    }
}
