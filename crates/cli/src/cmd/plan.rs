//! `pglqmix plan`: solve an exported suite (or one instance of it) with a classical planner —
//! independent A*, prioritised planning or CBS — and write the solutions as a trajectory file
//! (format `pgl-qmix-trajectories`, docs/FORMATS.md), optionally with per-instance MAPF
//! statistics (`soc`, `soc_lb`, `makespan`, `comp_time`, …). The outputs are checked first:
//! never the suite file itself, and writable, before anything is planned. An instance that a
//! UAV cannot finish within `--max-steps` is written as `unsolved`. Parsing only; the planners
//! and the encoding live in `pgl_planners` (`Planner`, `plan_suite`).

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, ValueEnum};
use pgl_env::SuiteFile;
use pgl_planners::{
    plan_suite, CbsConfig, PlanSummary, Planner, PpConfig, PriorityOrder, DEFAULT_MAX_STEPS,
};

#[derive(Clone, Copy, Debug, ValueEnum)]
enum AlgoArg {
    /// Independent A* per UAV (the paper's prior; collisions ignored).
    Astar,
    /// Prioritised planning with space-time A*.
    Pp,
    /// Conflict-based search (optimal sum of costs).
    Cbs,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum OrderArg {
    /// UAV 0 first, then 1, …
    Index,
    /// Longest independent shortest path first.
    Longest,
    /// Shortest independent path first.
    Shortest,
}

#[derive(Args, Debug)]
pub struct PlanArgs {
    /// Planner.
    #[arg(long, value_enum)]
    algo: AlgoArg,
    /// Suite file (from `pglqmix suite export`).
    #[arg(long)]
    suite: PathBuf,
    /// Plan only instance K of the suite.
    #[arg(long)]
    instance: Option<usize>,
    /// Output trajectory file.
    #[arg(long)]
    out: PathBuf,
    /// Also write per-instance statistics (JSON) here.
    #[arg(long)]
    stats: Option<PathBuf>,
    /// Latest allowed arrival (the environment's episode limit).
    #[arg(long, default_value_t = DEFAULT_MAX_STEPS)]
    max_steps: u32,
    /// CBS: high-level node budget per instance.
    #[arg(long, default_value_t = CbsConfig::default().max_nodes)]
    cbs_max_nodes: u64,
    /// CBS: time budget per instance in seconds (0 = unlimited).
    #[arg(long, default_value_t = CbsConfig::default().time_limit_s.unwrap_or(0.0))]
    cbs_time_limit: f64,
    /// CBS: split on the earliest conflict instead of cardinal ones first.
    #[arg(long)]
    cbs_no_prioritize: bool,
    /// CBS: disable bypassing.
    #[arg(long)]
    cbs_no_bypass: bool,
    /// PP: first priority order.
    #[arg(long, value_enum, default_value_t = OrderArg::Longest)]
    pp_order: OrderArg,
    /// PP: random restarts after the first order.
    #[arg(long, default_value_t = PpConfig::default().restarts)]
    pp_restarts: u32,
    /// PP: seed of the restart orders.
    #[arg(long, default_value_t = 0)]
    pp_seed: u64,
    /// PP: run every restart and keep the best instead of stopping at the first success.
    #[arg(long)]
    pp_keep_best: bool,
}

fn planner(a: &PlanArgs) -> Planner {
    match a.algo {
        AlgoArg::Astar => Planner::Astar,
        AlgoArg::Pp => Planner::Pp(PpConfig {
            order: match a.pp_order {
                OrderArg::Index => PriorityOrder::Index,
                OrderArg::Longest => PriorityOrder::LongestFirst,
                OrderArg::Shortest => PriorityOrder::ShortestFirst,
            },
            restarts: a.pp_restarts,
            seed: a.pp_seed,
            keep_best: a.pp_keep_best,
        }),
        AlgoArg::Cbs => Planner::Cbs(CbsConfig {
            max_nodes: a.cbs_max_nodes,
            time_limit_s: (a.cbs_time_limit > 0.0).then_some(a.cbs_time_limit),
            prioritize_conflicts: !a.cbs_no_prioritize,
            bypass: !a.cbs_no_bypass,
        }),
    }
}

/// Whether `a` and `b` name the same existing file.
fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// Refuses outputs that would overwrite the suite, and outputs that cannot be written, before
/// anything is planned.
fn check_outputs(args: &PlanArgs) -> anyhow::Result<()> {
    for (flag, path) in
        std::iter::once(("--out", &args.out)).chain(args.stats.iter().map(|p| ("--stats", p)))
    {
        anyhow::ensure!(
            !same_file(path, &args.suite),
            "{flag} {} is the suite file: refusing to overwrite the suite",
            path.display()
        );
        pgl_env::format::check_writable(path)?;
    }
    Ok(())
}

pub fn run(args: PlanArgs) -> anyhow::Result<()> {
    check_outputs(&args)?;
    let planner = planner(&args);
    let suite = SuiteFile::read(&args.suite)
        .with_context(|| format!("reading suite {}", args.suite.display()))?;
    let instances = suite
        .to_instances()
        .with_context(|| format!("decoding suite {}", args.suite.display()))?;
    let (traj, stats) = plan_suite(&suite, &instances, args.instance, &planner, args.max_steps)?;
    traj.write(&args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    if let Some(path) = &args.stats {
        pgl_env::format::write_json_atomic(path, &stats)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    outln!("{}", PlanSummary::new(planner.name(), &stats))?;
    outln!("wrote {}", args.out.display())?;
    Ok(())
}
