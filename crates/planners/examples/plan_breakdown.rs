//! Where the time of `pglqmix plan` goes, per stage, on one suite file: reading the JSON, making
//! the instances (the distance field and one BFS target field per UAV, as loading a suite does),
//! building the planners' problems (padded graph, goal-distance tables copied from the target
//! fields), and each planner alone on the same problems (second of two rounds, so page faults of
//! first use are not counted). Wall seconds, single-threaded, for docs/perf/planners.md.
//!
//!   cargo run --release -p pgl-planners --example plan_breakdown -- SUITE.json

use std::time::Instant;

use pgl_env::SuiteFile;
use pgl_planners::{
    plan_cbs, plan_independent, plan_prioritized, CbsConfig, PpConfig, Problem, DEFAULT_MAX_STEPS,
};

fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: plan_breakdown SUITE.json");
        std::process::exit(2);
    };
    let clock = Instant::now();
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let file: SuiteFile = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"));
    let parse = clock.elapsed().as_secs_f64();
    let clock = Instant::now();
    let instances = file.to_instances().expect("a valid suite");
    let make = clock.elapsed().as_secs_f64();
    let (mut build, mut astar, mut pp, mut cbs) = (0.0, 0.0, 0.0, 0.0);
    for round in 0..2 {
        for inst in &instances {
            let clock = Instant::now();
            let problem = Problem::from_instance(inst, DEFAULT_MAX_STEPS).expect("solvable");
            let b = clock.elapsed().as_secs_f64();
            let clock = Instant::now();
            std::hint::black_box(plan_independent(&problem));
            let a = clock.elapsed().as_secs_f64();
            let clock = Instant::now();
            std::hint::black_box(plan_prioritized(&problem, &PpConfig::default()));
            let p = clock.elapsed().as_secs_f64();
            let clock = Instant::now();
            std::hint::black_box(plan_cbs(&problem, &CbsConfig::default()));
            let c = clock.elapsed().as_secs_f64();
            if round == 1 {
                (build, astar, pp, cbs) = (build + b, astar + a, pp + p, cbs + c);
            }
        }
    }
    println!(
        "{} instances: read JSON {parse:.3} s | make instances {make:.3} s | problems {build:.3} s | independent A* {astar:.3} s | PP {pp:.3} s | CBS {cbs:.3} s",
        instances.len()
    );
}
