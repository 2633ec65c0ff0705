//! Two ways to step the same training batch, alternating in one process so that the host's
//! minute-to-minute swings hit both alike (docs/perf/env.md, "A stepping helper"):
//!
//! - **old**: one stepping thread, the pool's fresh instances made on two worker threads
//!   (`PGL_ENV_THREADS=1 PGL_ENV_PREFETCH=2`, the default before the stepping helper);
//! - **new**: the default, or `PGL_ENV_PREFETCH=<PF>` beside it: two stepping threads, the
//!   helper making the fresh instances between steps.
//!
//! B = 128 environments of `SIZE`³ with 4 UAVs, a pool of 32, "random" (uniformly among the
//! available actions, as `python/bench/bench_step.py`) or "guided" (the reference path's next
//! move with probability 0.9, as `env_timing`). Each round steps old, then new, for `MS`
//! milliseconds each; prints µs per batch step and new/old per round, then the median.
//!
//!   cargo run --release -p pgl-env --example stepping_ab [SIZE random|guided ROUNDS MS PF]
//!   (default 20 random 10 300)
use std::time::Instant;

use pgl_env::{BatchEnv, EnvConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

mod support;
use support::{guided_actions, random_actions};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let size: usize = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(20);
    let random = args.get(2).map(|s| s == "random").unwrap_or(true);
    let rounds: usize = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(10);
    let ms: u128 = args.get(4).map(|s| s.parse().unwrap()).unwrap_or(300);
    let b = 128;
    let cfg = EnvConfig {
        train_pool_size: 32,
        ..EnvConfig::cube(size)
    };
    let mk = |t: &str, pf: &str| {
        std::env::set_var("PGL_ENV_THREADS", t);
        if pf.is_empty() {
            std::env::remove_var("PGL_ENV_PREFETCH")
        } else {
            std::env::set_var("PGL_ENV_PREFETCH", pf)
        }
        BatchEnv::new_train(&cfg, b, 1).unwrap()
    };
    let bpf = args.get(5).cloned().unwrap_or_default();
    let mut envs = [mk("1", "2"), mk("2", &bpf)];
    let n = envs[0].n_agents();
    let mut rngs = [ChaCha8Rng::seed_from_u64(7), ChaCha8Rng::seed_from_u64(7)];
    let mut acts = vec![6u8; b * n];
    let mut ratios = vec![];
    for r in 0..rounds {
        let mut per = [0.0f64; 2];
        for w in [0usize, 1] {
            let e = &mut envs[w];
            let t0 = Instant::now();
            let mut steps = 0u64;
            while t0.elapsed().as_millis() < ms {
                if random {
                    random_actions(e.avail(), &mut rngs[w], &mut acts)
                } else {
                    guided_actions(e, &mut rngs[w], &mut acts)
                }
                e.step(&acts).unwrap();
                e.drain_episodes();
                steps += 1;
            }
            per[w] = t0.elapsed().as_secs_f64() * 1e6 / steps as f64;
        }
        ratios.push(per[1] / per[0]);
        println!(
            "round {r}: old {:.1} µs  new {:.1} µs  new/old {:.3}",
            per[0],
            per[1],
            per[1] / per[0]
        );
    }
    ratios.sort_by(|a, b| a.partial_cmp(b).unwrap());
    println!(
        "median new/old {:.3} (min {:.3} max {:.3})",
        ratios[ratios.len() / 2],
        ratios[0],
        ratios[ratios.len() - 1]
    );
}
