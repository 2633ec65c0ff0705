//! Wall-clock and CPU-time figures of the environment's hot paths, for docs/perf/env.md.
//! Criterion's wall-clock numbers are unreliable on a machine shared by several busy
//! processes; this reports both the wall time and the process CPU time (from
//! `/proc/self/stat`, 10 ms resolution, so every measurement runs for about two seconds) per
//! operation. CPU time is what the operation costs on a core it has to itself (up to cache
//! contention with the neighbours).
//!
//! Run: `cargo run --release -p pgl-env --example env_timing [FILTER]`: only the lines whose
//! name contains FILTER when given (e.g. `guided 40`). The batches of 128 step on
//! `PGL_ENV_THREADS` threads (default 2 on two or more CPUs: a helper shares each step and makes
//! the training pool's fresh instances between steps; with 1 they are made on
//! `PGL_ENV_PREFETCH` worker threads, default 2, 0 = inline); CPU time counts every thread of
//! the process.

use std::time::Instant;

use pgl_env::{make_instance, BatchEnv, DistanceField, EnvConfig, ReplanBy, WorldConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

mod support;
use support::{guided_actions, random_actions};

/// Process user + system CPU time in seconds (Linux; `None` elsewhere).
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0) // USER_HZ is 100 on Linux
}

/// Runs `op` repeatedly for about `secs` seconds; returns (wall, cpu) seconds per call.
fn time(secs: f64, mut op: impl FnMut()) -> (f64, Option<f64>) {
    op(); // warm-up
    let (t0, c0) = (Instant::now(), cpu_seconds());
    let mut n = 0u64;
    while t0.elapsed().as_secs_f64() < secs {
        op();
        n += 1;
    }
    let wall = t0.elapsed().as_secs_f64() / n as f64;
    let cpu = match (c0, cpu_seconds()) {
        (Some(a), Some(b)) => Some((b - a) / n as f64),
        _ => None,
    };
    (wall, cpu)
}

fn report(name: &str, (wall, cpu): (f64, Option<f64>), per: Option<(f64, &str)>) {
    let cpu_s = cpu.map_or("n/a".to_string(), |c| format!("{:.1} µs", c * 1e6));
    let mut line = format!(
        "{name:<40} wall {:>10.1} µs   cpu {:>10}",
        wall * 1e6,
        cpu_s
    );
    if let Some((items, unit)) = per {
        let rate = |t: f64| items / t / 1e6;
        line += &format!("   {:.2} M{unit}/s wall", rate(wall));
        if let Some(c) = cpu.filter(|&c| c > 0.0) {
            line += &format!(", {:.2} M{unit}/s cpu", rate(c));
        }
    }
    println!("{line}");
}

fn main() {
    let secs = 2.0;
    let filter = std::env::args().nth(1).unwrap_or_default();
    let wants = |name: &str| name.contains(filter.as_str());
    for size in [20usize, 30, 40] {
        let world = WorldConfig::cube(size);
        let mut seed = 0u64;
        if !wants(&format!("make_instance {size}^3")) {
            continue;
        }
        report(
            &format!("make_instance {size}^3"),
            time(secs, || {
                seed += 1;
                std::hint::black_box(make_instance(&world, seed).unwrap());
            }),
            None,
        );
    }
    let inst = make_instance(&WorldConfig::cube(40), 1).unwrap();
    if wants("distance_field 40^3") {
        report(
            "distance_field 40^3",
            time(secs, || {
                std::hint::black_box(DistanceField::new(&inst.grid));
            }),
            None,
        );
    }
    if wants("target_fields 40^3 (4 BFS)") {
        report(
            "target_fields 40^3 (4 BFS)",
            time(secs, || {
                std::hint::black_box(pgl_env::world::target_fields(&inst.grid, &inst.scenario));
            }),
            None,
        );
    }
    const B: usize = 128;
    for size in [20usize, 30, 40] {
        if wants(&format!("batch step hover {size}^3 (B=128,N=4)")) {
            // Pure stepping: hovering UAVs, no time limit and no pool refresh, so no resets
            // and no new instances.
            let cfg = EnvConfig {
                max_steps: usize::MAX,
                train_pool_refresh_steps: usize::MAX,
                train_pool_size: 32,
                ..EnvConfig::cube(size)
            };
            let mut env = BatchEnv::new_train(&cfg, B, 1).unwrap();
            let n = env.n_agents();
            let stay = vec![6u8; B * n];
            report(
                &format!("batch step hover {size}^3 (B=128,N=4)"),
                time(secs, || {
                    env.step(&stay).unwrap();
                }),
                Some(((B * n) as f64, "agent-steps")),
            );
        }
        {
            // Moving policies with resets and the default pool refresh (one new instance per
            // 400 env steps). "guided": follow the UAV's current reference path (the
            // re-planned one) with probability 0.9, otherwise a random action (episodes end
            // by success or collision), with and without re-planning after every step off the
            // path. "random": uniformly among the available actions, as the Python
            // benchmark's random walk (python/bench/bench_step.py).
            for (policy, off_path, by) in [
                (Policy::Guided, true, ReplanBy::Field),
                (Policy::Guided, true, ReplanBy::Astar),
                (Policy::Guided, false, ReplanBy::Field),
                (Policy::Random, true, ReplanBy::Field),
            ] {
                let tag = match (policy, off_path, by) {
                    (Policy::Random, ..) => "random valid, re-plan off path (field)",
                    (_, true, ReplanBy::Field) => "re-plan off path (field)",
                    (_, true, ReplanBy::Astar) => "re-plan off path (A*)",
                    _ => "re-plan lost only (field)",
                };
                let name = if policy == Policy::Random {
                    format!("{size}^3, {tag}")
                } else {
                    format!("guided {size}^3, {tag}")
                };
                if !wants(&name) {
                    continue;
                }
                let mut cfg = EnvConfig {
                    train_pool_size: 32,
                    ..EnvConfig::cube(size)
                };
                cfg.prior.replan_off_path = off_path;
                cfg.prior.replan_by = by;
                let mut env = BatchEnv::new_train(&cfg, B, 1).unwrap();
                let n = env.n_agents();
                let mut rng = ChaCha8Rng::seed_from_u64(7);
                let mut actions = vec![6u8; B * n];
                let mut episodes = 0usize;
                let t = time(secs, || {
                    match policy {
                        Policy::Guided => guided_actions(&env, &mut rng, &mut actions),
                        Policy::Random => random_actions(env.avail(), &mut rng, &mut actions),
                    }
                    env.step(&actions).unwrap();
                    episodes += env.drain_episodes().len();
                });
                report(&name, t, Some(((B * n) as f64, "agent-steps")));
                println!("{:<40} ({episodes} episodes ended, with pool resets)", "");
            }
        }
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Policy {
    Guided,
    Random,
}
