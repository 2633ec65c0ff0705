//! Scaling table for docs/perf/planners.md: CBS (and PP, independent A*) on generated suites of
//! several sizes and UAV counts. Prints one Markdown row per (size, UAVs): instances solved and
//! proven optimal within the budget, total CBS time (building each `Problem`'s tables
//! included, and that part alone) and the worst instance's, mean gap of the optimum over the
//! independent lower bound, PP's success rate and its mean excess over the CBS optimum, and how
//! often the independent A* paths already collide.
//!
//! `cargo run --release -p pgl-planners --example cbs_scaling -- [COUNT] [TIME_LIMIT_S] [CASE ...]`
//! with each CASE `SIZE:UAVS[:PLACEMENT[:DENSITY]]`, e.g. `20:16:cross:0.2` (placement
//! `uniform` or `cross`, obstacle density; defaults: the suite defaults). A case `plain` turns
//! CBS's conflict prioritisation and bypass off (the ablation in docs/perf/planners.md).

use std::time::Instant;

use pgl_env::{Placement, Suite, WorldConfig};
use pgl_planners::{
    plan_cbs, plan_independent, plan_prioritized, CbsConfig, PpConfig, Problem, Status,
    DEFAULT_MAX_STEPS,
};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let count: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(128);
    let limit: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let mut cases: Vec<Case> = args.iter().skip(2).filter_map(|s| Case::parse(s)).collect();
    if cases.is_empty() {
        cases = [(20, 4), (30, 4), (40, 4), (20, 8), (20, 16)]
            .into_iter()
            .map(|(size, n)| Case {
                size,
                n,
                placement: None,
                density: None,
            })
            .collect();
    }
    // `plain` anywhere among the cases: CBS without conflict prioritisation and bypass.
    let plain = args.iter().any(|a| a == "plain");
    let cfg = CbsConfig {
        time_limit_s: Some(limit),
        prioritize_conflicts: !plain,
        bypass: !plain,
        ..CbsConfig::default()
    };
    println!(
        "suite seed 7, {count} instances each, CBS budget {limit} s / {} nodes per instance{}",
        cfg.max_nodes,
        if plain {
            ", plain CBS (no prioritisation, no bypass)"
        } else {
            ""
        }
    );
    println!();
    println!("| size | UAVs | placement | density | CBS optimal | CBS total s | of which tables s | CBS max s | CBS nodes | soc/soc_lb | PP solved | PP soc / CBS soc | A* paths collide |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for case in cases {
        let (size, n) = (case.size, case.n);
        let mut world = WorldConfig::cube(size);
        world.scenario.n_uavs = n;
        if let Some(p) = case.placement {
            world.scenario.placement = p;
        }
        if let Some(d) = case.density {
            world.map.density = d;
        }
        let insts = Suite::with_world(size, 7, count, world)
            .instances()
            .expect("suite generates");
        let (mut optimal, mut total, mut worst, mut tables) = (0usize, 0.0f64, 0.0f64, 0.0f64);
        let mut nodes = 0u64;
        let (mut soc_sum, mut lb_sum) = (0u64, 0u64);
        let (mut pp_solved, mut pp_soc, mut pp_ref) = (0usize, 0u64, 0u64);
        let mut collide = 0usize;
        for inst in &insts {
            let clock = Instant::now();
            let pr = Problem::new(
                &inst.grid,
                &inst.scenario.starts,
                &inst.scenario.targets,
                DEFAULT_MAX_STEPS,
            )
            .expect("valid instance");
            tables += clock.elapsed().as_secs_f64();
            let out = plan_cbs(&pr, &cfg);
            nodes += out.stats.high_level_generated;
            let dt = clock.elapsed().as_secs_f64();
            total += dt;
            worst = worst.max(dt);
            let pp = plan_prioritized(&pr, &PpConfig::default());
            if pp.stats.status == Status::Solved {
                pp_solved += 1;
            }
            if out.stats.status == Status::Solved {
                optimal += 1;
                soc_sum += out.stats.soc.unwrap();
                lb_sum += out.stats.soc_lb;
                if let Some(s) = pp.stats.soc {
                    pp_soc += s;
                    pp_ref += out.stats.soc.unwrap();
                }
            }
            if plan_independent(&pr).stats.status == Status::Collides {
                collide += 1;
            }
        }
        let ratio = |a: u64, b: u64| {
            if b == 0 {
                f64::NAN
            } else {
                a as f64 / b as f64
            }
        };
        println!(
            "| {size}³ | {n} | {:?} | {} | {optimal}/{count} | {total:.3} | {tables:.3} | {worst:.3} | {nodes} | {:.4} | {pp_solved}/{count} | {:.4} | {collide}/{count} |",
            world_placement(&case),
            case.density.map_or("default".to_string(), |d| d.to_string()),
            ratio(soc_sum, lb_sum),
            ratio(pp_soc, pp_ref),
        );
    }
}

/// One suite configuration to measure.
struct Case {
    size: usize,
    n: usize,
    placement: Option<Placement>,
    density: Option<f64>,
}

impl Case {
    fn parse(s: &str) -> Option<Case> {
        let mut it = s.split(':');
        let size = it.next()?.parse().ok()?;
        let n = it.next()?.parse().ok()?;
        let placement = match it.next() {
            Some("cross") => Some(Placement::Cross),
            Some("uniform") => Some(Placement::Uniform),
            Some(_) => return None,
            None => None,
        };
        let density = match it.next() {
            Some(d) => Some(d.parse().ok()?),
            None => None,
        };
        Some(Case {
            size,
            n,
            placement,
            density,
        })
    }
}

fn world_placement(c: &Case) -> Placement {
    c.placement.unwrap_or_default()
}
