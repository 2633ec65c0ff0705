//! `pglqmix train`: parse the flags, resolve them into a `pgl_learn::TrainConfig` (defaults ←
//! `--config` TOML ← flags), create or resume the run directory, and drive
//! `pgl_learn::launch::AnyTrainer` (the Q-learner loop or MAPPO's) with a progress bar. Ctrl-C
//! raises a flag the loop checks between steps (MAPPO: between rollouts), so the run stops with
//! a `last` checkpoint and a summary.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use pgl_learn::launch::AnyTrainer;
use pgl_learn::rundir::RunDir;
use pgl_learn::trainer::Event;
use pgl_learn::{Algo, TrainConfig};

#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Learner: pgl-qmix, no-prior, no-ilstm, no-slstm, qmix, vdn, mappo.
    #[arg(long)]
    pub algo: Option<Algo>,
    /// Side of the cubic grid (the paper: 20, 30, 40).
    #[arg(long)]
    pub grid: Option<usize>,
    /// Master seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Total environment steps (Table 1: 150,000).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Experiment TOML overriding fields of the defaults (see experiments/*.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Run directory (default runs/<algo>-<grid>-s<seed>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run in this directory from its last checkpoint (other flags are ignored).
    #[arg(long, conflicts_with_all = ["algo", "grid", "seed", "steps", "config", "out"])]
    pub resume: Option<PathBuf>,
    /// Log lines instead of a progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Defaults ← TOML ← flags.
fn resolve(args: &TrainArgs) -> anyhow::Result<TrainConfig> {
    let mut cfg = match &args.config {
        Some(p) => TrainConfig::from_file(p)?,
        None => TrainConfig::default(),
    };
    if let Some(a) = args.algo {
        cfg.algo = a;
    }
    if let Some(g) = args.grid {
        cfg.grid = g;
    }
    if let Some(s) = args.seed {
        cfg.seed = s;
    }
    if let Some(s) = args.steps {
        cfg.total_steps = s;
    }
    cfg.validate()?;
    Ok(cfg)
}

/// The run's key hyperparameters as a small table (CleanRL prints them the same way).
fn describe(cfg: &TrainConfig) -> String {
    let env = cfg.env_config();
    format!(
        "algo {} | grid {}³ | {} UAVs | seed {} | steps {} | γ {} | lr {}→{} | batch {} ep | buffer {} ep\n\
         ε {}→{} over {} | τ {} | clip {} | envs {} | updates/episode {} | eval every {} on {} maps | prior {}",
        cfg.algo.paper_name(),
        cfg.grid,
        env.world.scenario.n_uavs,
        cfg.seed,
        cfg.total_steps,
        cfg.gamma,
        cfg.lr,
        cfg.lr_final,
        cfg.batch_episodes,
        cfg.buffer_episodes,
        cfg.epsilon_start,
        cfg.epsilon_min,
        cfg.epsilon_anneal_steps,
        cfg.tau,
        cfg.grad_clip,
        cfg.n_envs,
        cfg.updates_per_episode,
        cfg.eval_interval,
        cfg.eval_count,
        if env.prior.enabled { "on" } else { "off" },
    )
}

pub fn run(args: TrainArgs) -> anyhow::Result<()> {
    let mut trainer = match &args.resume {
        Some(dir) => {
            AnyTrainer::resume(dir).with_context(|| format!("resuming {}", dir.display()))?
        }
        None => {
            let cfg = resolve(&args)?;
            let out = args
                .out
                .clone()
                .unwrap_or_else(|| RunDir::default_path(&cfg));
            AnyTrainer::create(&cfg, &out)
                .with_context(|| format!("creating run in {}", out.display()))?
        }
    };
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("installing the Ctrl-C handler")?;
    }
    let cfg = trainer.config().clone();
    eprintln!("{}", describe(&cfg));
    if cfg.algo == Algo::Mappo {
        eprintln!("{}", cfg.mappo.describe());
    }
    eprintln!("run directory: {}", trainer.run_dir().display());

    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(cfg.total_steps);
        b.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} steps ({per_sec}, eta {eta}) {msg}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        b
    };
    let quiet = args.quiet;
    let mut last_success = None;
    let summary = trainer.run(&stop, &mut |ev| match ev {
        Event::Step(p) => {
            bar.set_position(p.env_steps);
            if p.env_steps % 1000 < cfg.n_envs as u64 {
                bar.set_message(format!(
                    "ε {:.3} loss {:.4} success {}",
                    p.epsilon,
                    p.loss,
                    last_success.map_or("-".to_string(), |s: f64| format!("{:.1}%", 100.0 * s))
                ));
            }
        }
        Event::Eval(row) => {
            last_success = Some(row.eval_success_rate);
            // Log lines are best effort: a closed stdout must not stop a run whose results are
            // its run directory.
            if quiet {
                outln!(
                    "step {} episodes {} updates {} ε {:.3} loss {:.4} | eval return {:.2} success {:.1}% collision {:.1}% timeout {:.1}% ({:.2}s)",
                    row.env_steps,
                    row.episodes,
                    row.updates,
                    row.epsilon,
                    row.loss,
                    row.eval_return_mean,
                    100.0 * row.eval_success_rate,
                    100.0 * row.eval_collision_rate,
                    100.0 * row.eval_timeout_rate,
                    row.eval_wall_s
                ).ok();
            }
        }
        Event::Checkpoint(p) => {
            if quiet {
                outln!("checkpoint {}", p.display()).ok();
            }
        }
    })?;
    bar.finish_and_clear();
    let fmt_row = |r: &Option<pgl_learn::rundir::MetricsRow>| match r {
        Some(r) => format!(
            "success {:.1}%, return {:.2} at step {}",
            100.0 * r.eval_success_rate,
            r.eval_return_mean,
            r.env_steps
        ),
        None => "no evaluation yet".to_string(),
    };
    outln!(
        "{} after {} steps, {} episodes, {} updates in {:.0}s (rollout {:.0}s, updates {:.0}s, evaluation {:.0}s)",
        if summary.finished { "finished" } else { "stopped" },
        summary.env_steps,
        summary.episodes,
        summary.updates,
        summary.wall_s,
        summary.time_rollout_s,
        summary.time_update_s,
        summary.time_eval_s
    )?;
    outln!("last evaluation: {}", fmt_row(&summary.last_eval))?;
    outln!("best evaluation: {}", fmt_row(&summary.best_eval))?;
    outln!(
        "results in {} (metrics.csv, summary.json, checkpoints/best, checkpoints/last)",
        trainer.run_dir().display()
    )?;
    if !summary.finished {
        outln!(
            "continue with: pglqmix train --resume {}",
            trainer.run_dir().display()
        )?;
    }
    Ok(())
}
