//! `pglqmix validate`: check a trajectory file (from a planner or a learner's evaluation)
//! against its suite — every instance covered (or the `--instances` subset), legal actions,
//! starts, arrival, the environment's collision rules, the step limit, claimed outcome and
//! metrics — and print which instances were counted and the recomputed metrics. Exits non-zero
//! on any violation. Parsing only; the checks live in `pgl_planners::validate`.

use std::path::PathBuf;

use clap::Args;
use pgl_planners::{validate_files, ValidateConfig, ValidateError, DEFAULT_MAX_STEPS, D_MIN};

#[derive(Args, Debug)]
pub struct ValidateArgs {
    /// Suite file the trajectories refer to.
    #[arg(long)]
    suite: PathBuf,
    /// Trajectory file to check.
    #[arg(long)]
    trajectories: PathBuf,
    /// Every episode must be a success (for planners that claim to solve everything).
    #[arg(long)]
    require_success: bool,
    /// Longest allowed episode.
    #[arg(long, default_value_t = DEFAULT_MAX_STEPS as usize)]
    max_steps: usize,
    /// Absolute tolerance for claimed real-valued metrics.
    #[arg(long, default_value_t = 1e-4)]
    tolerance: f64,
    /// Count only these instances (comma-separated suite indices, e.g. `3,5`); default: every
    /// instance of the suite, a missing one being a failure.
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    instances: Option<Vec<usize>>,
    /// Print the full report (per-episode metrics and violations) as JSON.
    #[arg(long)]
    json: bool,
}

/// How many violations are listed before the rest are counted.
const SHOWN: usize = 20;

pub fn run(args: ValidateArgs) -> anyhow::Result<()> {
    let cfg = ValidateConfig {
        max_steps: args.max_steps,
        d_min: D_MIN,
        tolerance: args.tolerance,
        require_success: args.require_success,
        instances: args.instances,
    };
    let (report, result) = match validate_files(&args.suite, &args.trajectories, &cfg) {
        Ok(r) => (r, Ok(())),
        Err(ValidateError::Violations(r)) => {
            let n = r.violations.len();
            (
                *r,
                Err(anyhow::anyhow!(
                    "{n} violation(s) in {}",
                    args.trajectories.display()
                )),
            )
        }
        Err(e) => return Err(e.into()),
    };
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?)?;
    } else {
        outln!("algo                  {}", report.algo)?;
        outln!("{}", report.coverage)?;
        outln!("{}", report.summary)?;
        for v in report.violations.iter().take(SHOWN) {
            outln!("violation: {v}")?;
        }
        if report.violations.len() > SHOWN {
            outln!("… and {} more", report.violations.len() - SHOWN)?;
        }
        if report.is_valid() {
            outln!("valid")?;
        }
    }
    result
}
