//! Criterion benchmarks of the environment's hot paths, each checking what it times first:
//! batched stepping with observations and priors (20³, 30³, 40³; B = 128, N = 4), instance
//! generation (the reset cost of a fresh map: map + distance field + placement + 4 A*), the
//! distance transform and A* on 40³ (ours and the `pathfinding` crate's, on the same queries).
//!
//! Run: `CARGO_TARGET_DIR=... cargo bench -p pgl-env --bench env -- --warm-up-time 1 --measurement-time 3`

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use pgl_env::{
    bfs_distances, make_instance, AstarOptions, AstarSearcher, BatchEnv, DistanceField, EnvConfig,
    WorldConfig,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const B: usize = 128;

fn batch_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("batch_step");
    for size in [20usize, 30, 40] {
        let cfg = EnvConfig {
            train_pool_size: 32,
            ..EnvConfig::cube(size)
        };
        let mut env = BatchEnv::new_train(&cfg, B, 1).unwrap();
        let n = env.n_agents();
        // Random joint actions, pre-drawn so the timing is the environment's alone. Random
        // policies collide within a few steps, which also exercises auto-reset.
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let actions: Vec<Vec<u8>> = (0..64)
            .map(|_| (0..B * n).map(|_| rng.gen_range(0..7)).collect())
            .collect();
        // Check: outputs are finite and have the documented sizes.
        env.step(&actions[0]).unwrap();
        assert_eq!(env.obs().len(), B * n * env.obs_dim());
        assert!(env.obs().iter().all(|v| v.is_finite()));
        g.throughput(Throughput::Elements((B * n) as u64));
        let mut k = 0;
        g.bench_function(
            BenchmarkId::new("random_policy", format!("{size}^3")),
            |b| {
                b.iter(|| {
                    env.step(&actions[k % actions.len()]).unwrap();
                    k += 1;
                    black_box(env.obs()[0])
                })
            },
        );
        // A policy that hovers, with no time limit and no pool refresh: pure stepping
        // (observations with priors, state, avail, reward), no resets, no new instances.
        let hover_cfg = EnvConfig {
            max_steps: usize::MAX,
            train_pool_refresh_steps: usize::MAX,
            ..cfg.clone()
        };
        let mut env = BatchEnv::new_train(&hover_cfg, B, 1).unwrap();
        let stay = vec![6u8; B * n];
        g.bench_function(BenchmarkId::new("hover", format!("{size}^3")), |b| {
            b.iter(|| {
                env.step(&stay).unwrap();
                black_box(env.obs()[0])
            })
        });
    }
    g.finish();
}

fn reset_cost(c: &mut Criterion) {
    let mut g = c.benchmark_group("make_instance");
    for size in [20usize, 40] {
        let world = WorldConfig::cube(size);
        let inst = make_instance(&world, 0).unwrap();
        assert_eq!(inst.ref_paths.len(), 4);
        let mut seed = 0u64;
        g.bench_function(format!("{size}^3"), |b| {
            b.iter(|| {
                seed += 1;
                black_box(make_instance(&world, seed).unwrap())
            })
        });
    }
    g.finish();
}

fn geometry(c: &mut Criterion) {
    let inst = make_instance(&WorldConfig::cube(40), 3).unwrap();
    let grid = &inst.grid;
    let mut g = c.benchmark_group("geometry_40^3");
    g.bench_function("distance_field", |b| {
        b.iter(|| black_box(DistanceField::new(grid)))
    });
    // Long queries between opposite corners' neighbourhoods; check optimality against BFS.
    let d = grid.dims();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut pairs = Vec::new();
    while pairs.len() < 16 {
        let a = d.pos(rng.gen_range(0..d.len()));
        let t = d.pos(rng.gen_range(0..d.len()));
        if grid.is_free(a) && grid.is_free(t) && a.manhattan(t) > 40 {
            let bfs = bfs_distances(grid, a)[d.index(t)];
            if bfs != u32::MAX {
                pairs.push((a, t, bfs));
            }
        }
    }
    let mut s = AstarSearcher::new(d);
    let mut out = Vec::new();
    for &(a, t, bfs) in &pairs {
        assert!(s.search(grid, None, a, t, AstarOptions::default(), &mut out));
        assert_eq!(out.len() as u32 - 1, bfs);
    }
    let mut k = 0;
    g.bench_function("astar_long_query", |b| {
        b.iter(|| {
            let (a, t, _) = pairs[k % pairs.len()];
            k += 1;
            black_box(s.search(grid, None, a, t, AstarOptions::default(), &mut out))
        })
    });
    // The same queries with the `pathfinding` crate (successors built from the grid, same
    // Manhattan heuristic); check first that it finds the same lengths.
    let pf = |a: pgl_env::Pos, t: pgl_env::Pos| {
        pathfinding::directed::astar::astar(
            &a,
            |p| {
                grid.free_neighbours(*p)
                    .map(|q| (q, 1u32))
                    .collect::<Vec<_>>()
            },
            |p| p.manhattan(t) as u32,
            |p| *p == t,
        )
    };
    for &(a, t, bfs) in &pairs {
        assert_eq!(pf(a, t).unwrap().1, bfs);
    }
    g.bench_function("pathfinding_crate_long_query", |b| {
        b.iter(|| {
            let (a, t, _) = pairs[k % pairs.len()];
            k += 1;
            black_box(pf(a, t))
        })
    });
    let opts = AstarOptions {
        clearance_weight: 1.0,
        clearance_radius: 3.0,
    };
    g.bench_function("astar_long_query_clearance", |b| {
        b.iter(|| {
            let (a, t, _) = pairs[k % pairs.len()];
            k += 1;
            black_box(s.search(grid, Some(&inst.distance), a, t, opts, &mut out))
        })
    });
    g.finish();
}

criterion_group!(benches, batch_step, reset_cost, geometry);
criterion_main!(benches);
