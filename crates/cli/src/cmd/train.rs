//! `pglqmix train`: parse the flags, resolve them into a `pgl_learn::TrainConfig` (defaults ←
//! `--config` TOML ← flags), create or resume the run directory, and drive
//! `pgl_learn::launch::AnyTrainer` (the Q-learner loop or MAPPO's) with a progress bar (a
//! terminal) or progress lines (no terminal, e.g. a batch job's log). Ctrl-C, SIGTERM and
//! SIGHUP raise a flag the loop checks between steps (MAPPO: between rollouts), so the run
//! stops with a `last` checkpoint and a summary, and the process exits with [`INTERRUPTED`] so
//! that a scheduler can tell it from a finished run.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressState, ProgressStyle};
use pgl_learn::launch::AnyTrainer;
use pgl_learn::rundir::RunDir;
use pgl_learn::trainer::{Event, Progress};
use pgl_learn::{Algo, RunOverrides, TrainConfig};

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
    /// Evaluate every this many environment steps (Table 1's protocol: 200).
    #[arg(long)]
    pub eval_interval: Option<u64>,
    /// Experiment TOML overriding fields of the defaults (see experiments/*.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Run directory (default runs/<algo>-<grid>-s<seed>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Warm start: begin from the parameters of this checkpoint, weights-only checkpoint or run
    /// directory (`init_weights`; the agent network must match, the mixer is copied where its
    /// shapes fit). Default: a fresh initialisation, as the paper.
    #[arg(long, value_name = "DIR")]
    pub init_weights: Option<PathBuf>,
    /// Continue the run in this directory from its last checkpoint (other flags are ignored).
    #[arg(long, conflicts_with_all = ["algo", "grid", "seed", "steps", "eval_interval", "config", "out", "init_weights"])]
    pub resume: Option<PathBuf>,
    /// Log lines on stdout (one per evaluation) instead of a progress bar or progress lines.
    #[arg(long)]
    pub quiet: bool,
    /// Without a terminal (and without --quiet): seconds between progress lines on stderr.
    #[arg(long, default_value_t = 30.0, value_name = "SECONDS")]
    pub progress_every: f64,
}

/// The exit status of a run stopped by Ctrl-C, SIGTERM or SIGHUP (128 + SIGINT, as shells
/// report a Ctrl-C), after its `last` checkpoint and summary were written.
pub const INTERRUPTED: u8 = 130;

/// How often the progress bar's status message is refreshed.
const STATUS_REFRESH: Duration = Duration::from_millis(500);

/// `n` with a comma every three digits: 3452 → "3,452".
fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// A loss for the log: `-` when no update has produced one (`no_update`), else its value, so a
/// NaN shown is always a loss that an update really computed.
fn loss_text(loss: f32, no_update: bool) -> String {
    if no_update && loss.is_nan() {
        "-".to_string()
    } else {
        format!("{loss:.4}")
    }
}

/// The status message: ε, loss and the latest success rate.
fn status(p: &Progress) -> String {
    format!(
        "ε {:.3} loss {} success {}",
        p.epsilon,
        loss_text(p.loss, p.updates == 0),
        p.last_success
            .map_or("-".to_string(), |s| format!("{:.1}%", 100.0 * s))
    )
}

/// One progress line for logs without a terminal; `done` steps of `p.env_steps` were taken in
/// `elapsed` (a resumed run started at the difference).
fn progress_line(p: &Progress, done: u64, elapsed: Duration) -> String {
    let secs = elapsed.as_secs_f64().max(1e-9);
    let rate = done as f64 / secs;
    let eta = if rate > 0.0 {
        format!(
            "{:.0}s",
            p.total_steps.saturating_sub(p.env_steps) as f64 / rate
        )
    } else {
        "-".to_string()
    };
    format!(
        "progress: step {}/{} ({:.1}%) | {}/s | {:.0}s elapsed, eta {eta} | {}",
        thousands(p.env_steps),
        thousands(p.total_steps),
        100.0 * p.env_steps as f64 / p.total_steps.max(1) as f64,
        thousands(rate.round() as u64),
        elapsed.as_secs_f64(),
        status(p)
    )
}

/// What the run's `init.json` says of its warm start, in one line.
fn warm_start_line(src: &std::path::Path, run: &std::path::Path) -> String {
    let rec: Option<serde_json::Value> = std::fs::read(run.join("init.json"))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok());
    match rec {
        Some(r) => format!(
            "warm start from {} ({} trained with {} UAVs on {}³ for {} steps): {} tensors copied, mixer {}",
            src.display(),
            r["source_algo"].as_str().unwrap_or("?"),
            r["source_n_uavs"],
            r["source_grid"],
            r["source_env_steps"],
            r["tensors_copied"],
            match r["mixer_fresh_because"].as_str() {
                Some(why) => format!("fresh: {why}"),
                None => "copied".to_string(),
            }
        ),
        None => format!("warm start from {} (resumed: the run's own checkpoint is loaded)", src.display()),
    }
}

/// Defaults ← TOML ← flags.
fn resolve(args: &TrainArgs) -> anyhow::Result<TrainConfig> {
    let overrides = RunOverrides {
        algo: args.algo,
        grid: args.grid,
        seed: args.seed,
        total_steps: args.steps,
        eval_interval: args.eval_interval,
    };
    let mut cfg = TrainConfig::load_with(args.config.as_deref(), &overrides)?;
    if let Some(dir) = &args.init_weights {
        cfg.init_weights = Some(dir.clone());
        cfg.validate()?;
    }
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
        cfg.lr_end(),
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

pub fn run(args: TrainArgs) -> anyhow::Result<ExitCode> {
    if !(args.progress_every >= 0.0 && args.progress_every.is_finite()) {
        anyhow::bail!(
            "--progress-every: {} is not a number of seconds >= 0",
            args.progress_every
        );
    }
    let mut trainer = match &args.resume {
        Some(dir) => {
            let t =
                AnyTrainer::resume(dir).with_context(|| format!("resuming {}", dir.display()))?;
            if t.restarted() {
                eprintln!(
                    "{} has no checkpoint yet: restarting the run from step 0 with its config.toml",
                    dir.display()
                );
            }
            t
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
        // With ctrlc's `termination` feature this also catches SIGTERM (Slurm, `timeout`) and
        // SIGHUP.
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("installing the Ctrl-C / SIGTERM handler")?;
    }
    let cfg = trainer.config().clone();
    eprintln!("{}", describe(&cfg));
    if cfg.algo == Algo::Mappo {
        eprintln!("{}", cfg.mappo.describe());
    }
    let n_envs = cfg.n_envs as u64;
    if !cfg.total_steps.is_multiple_of(n_envs) {
        eprintln!(
            "note: total_steps {} is not a multiple of n_envs {n_envs}: the run takes {} steps (every rollout step moves all environments)",
            cfg.total_steps,
            cfg.total_steps.div_ceil(n_envs) * n_envs
        );
    }
    eprintln!("run directory: {}", trainer.run_dir().display());
    if let Some(src) = &cfg.init_weights {
        eprintln!("{}", warm_start_line(src, trainer.run_dir()));
    }

    let tty = std::io::stderr().is_terminal();
    let bar = if args.quiet || !tty {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(cfg.total_steps);
        b.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} steps ({rate}, eta {eta}) {msg}",
            )
            .expect("valid template")
            .with_key("rate", |s: &ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "{}/s", thousands(s.per_sec().round() as u64));
            })
            .progress_chars("=> "),
        );
        b
    };
    let quiet = args.quiet;
    let lines = !quiet && !tty;
    let every = Duration::from_secs_f64(args.progress_every);
    let started = Instant::now();
    let mut last_status: Option<Instant> = None;
    let mut last_line = Instant::now();
    let mut first_step: Option<u64> = None;
    let mut last_row_updates: Option<u64> = None;
    let summary = trainer.run(&stop, &mut |ev| match ev {
        Event::Step(p) => {
            bar.set_position(p.env_steps);
            if last_status.is_none_or(|t| t.elapsed() >= STATUS_REFRESH) {
                bar.set_message(status(p));
                last_status = Some(Instant::now());
            }
            let base = *first_step.get_or_insert(p.env_steps.saturating_sub(n_envs));
            if lines && last_line.elapsed() >= every {
                let done = p.env_steps - base;
                eprintln!("{}", progress_line(p, done, started.elapsed()));
                last_line = Instant::now();
            }
        }
        Event::Eval(row) => {
            let prev_updates = last_row_updates.replace(row.updates);
            // Log lines are best effort: a closed stdout must not stop a run whose results are
            // its run directory.
            if quiet {
                outln!(
                    "step {} episodes {} updates {} ε {:.3} loss {} | eval return {:.2} success {:.1}% collision {:.1}% timeout {:.1}% ({:.2}s)",
                    row.env_steps,
                    row.episodes,
                    row.updates,
                    row.epsilon,
                    // The row's loss is the mean since the previous row: none without an update.
                    loss_text(row.loss, row.updates == 0 || prev_updates == Some(row.updates)),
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
        return Ok(ExitCode::from(INTERRUPTED));
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::loss_text;

    #[test]
    fn a_missing_loss_is_a_dash_and_a_computed_nan_stays_visible() {
        assert_eq!(loss_text(f32::NAN, true), "-");
        assert_eq!(loss_text(f32::NAN, false), "NaN");
        assert_eq!(loss_text(2.5, true), "2.5000");
        assert_eq!(loss_text(2.5, false), "2.5000");
    }
}
