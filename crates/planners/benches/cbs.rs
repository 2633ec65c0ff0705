//! CBS on the paper's evaluation suites: the speed target is the whole 128-map 20³
//! suite with 4 UAVs solved optimally in under a second in total. Each iteration solves every
//! instance of a suite and checks what it timed: every instance solved and proven optimal,
//! with a sum of costs no lower than the independent lower bound. Instance generation (maps,
//! scenarios, distance fields) happens once, outside the timed loop; building each
//! [`Problem`] (neighbour table, BFS goal distances) is inside it, as a user would pay it.
//! Also prioritised planning on the same suite, for comparison.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use pgl_env::{Instance, Suite, WorldConfig};
use pgl_planners::{
    plan_cbs, plan_prioritized, CbsConfig, PpConfig, Problem, Status, DEFAULT_MAX_STEPS,
};

/// The benchmark suite seed (any fixed value; 7 is the README's export example).
const SEED: u64 = 7;

fn instances(size: usize, n_uavs: usize, count: usize) -> Vec<Instance> {
    let mut world = WorldConfig::cube(size);
    world.scenario.n_uavs = n_uavs;
    Suite::with_world(size, SEED, count, world)
        .instances()
        .expect("the default world generates")
}

fn problem(inst: &Instance) -> Problem {
    Problem::new(
        &inst.grid,
        &inst.scenario.starts,
        &inst.scenario.targets,
        DEFAULT_MAX_STEPS,
    )
    .expect("suite instances are valid problems")
}

/// Solves every instance with CBS; panics unless all are solved optimally.
fn solve_all(insts: &[Instance], cfg: &CbsConfig) -> u64 {
    let mut total = 0;
    for inst in insts {
        let pr = problem(inst);
        let out = plan_cbs(&pr, cfg);
        assert_eq!(
            out.stats.status,
            Status::Solved,
            "CBS must solve every instance"
        );
        assert!(out.stats.optimal);
        let soc = out.stats.soc.unwrap();
        assert!(soc >= pr.soc_lb());
        total += soc;
    }
    total
}

fn bench(c: &mut Criterion) {
    let cfg = CbsConfig::default();
    let mut g = c.benchmark_group("cbs_suite");
    g.sample_size(10);
    for (size, n) in [(20, 4), (30, 4), (40, 4), (20, 8)] {
        let insts = instances(size, n, 128);
        g.bench_function(format!("{size}^3_{n}uav_128maps"), |b| {
            b.iter(|| black_box(solve_all(&insts, &cfg)))
        });
    }
    let insts = instances(20, 4, 128);
    g.bench_function("pp_20^3_4uav_128maps", |b| {
        b.iter(|| {
            let mut solved = 0;
            for inst in &insts {
                let out = plan_prioritized(&problem(inst), &PpConfig::default());
                solved += (out.stats.status == Status::Solved) as usize;
            }
            assert!(solved > 0);
            black_box(solved)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
