//! `pglqmix eval`: greedy evaluation of a checkpoint (or a run directory's best checkpoint) on
//! a suite, writing trajectories in the format the planners and the validator share. All logic
//! is `pgl_learn::evaluate::evaluate_checkpoint`.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Checkpoint directory, or a run directory (its checkpoints/best, else checkpoints/last).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// Suite file (`pglqmix suite export`); default: the run's own evaluation suite.
    #[arg(long)]
    pub suite: Option<PathBuf>,
    /// Where to write the trajectory JSON.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: EvalArgs) -> anyhow::Result<()> {
    // Before the evaluation, which can take minutes.
    pgl_env::format::check_writable(&args.out)?;
    let (r, file) =
        pgl_learn::evaluate::evaluate_checkpoint(&args.checkpoint, args.suite.as_deref())
            .with_context(|| format!("evaluating {}", args.checkpoint.display()))?;
    file.write(&args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    outln!(
        "{} episodes: success {:.1}%, collision {:.1}%, timeout {:.1}%, return {:.2} ± {:.2}, path length mean {:.2} max {:.0} ({:.2}s)",
        r.episodes,
        100.0 * r.success_rate,
        100.0 * r.collision_rate,
        100.0 * r.timeout_rate,
        r.return_mean,
        r.return_std,
        r.path_len_mean,
        r.path_len_max,
        r.wall_s
    )?;
    outln!("trajectories written to {}", args.out.display())?;
    Ok(())
}
