//! `pglqmix sweep`: run a sweep file's runs (algorithms × grids × seeds × experiment
//! overrides) as child processes of this binary, at most `--jobs` at a time, resumably; or,
//! with `--slurm`, write the manifest and Slurm array scripts whose tasks call `pglqmix sweep
//! run-one`. Parsing and display only; the sweep itself is `pgl_sweep`.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::Context;
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use pgl_sweep::manifest::{read_manifest, try_lock};
use pgl_sweep::runner::threads_per_job;
use pgl_sweep::slurm::{write_scripts, RawSlurmOptions};
use pgl_sweep::{
    prepare, run_sweep, Action, Event, Layout, Outcome, RunState, RunnerConfig, Sweep, SweepRecord,
};

use super::train::INTERRUPTED;

#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    command: Option<SweepCommand>,
    /// The sweep file (e.g. experiments/paper.toml; format in docs/SWEEP.md).
    #[arg(required = true)]
    file: Option<PathBuf>,
    /// A few thousand steps per learner run (`quick_steps`), to see the whole pipeline in
    /// minutes.
    #[arg(long)]
    quick: bool,
    /// The sweep directory [default: runs/<sweep file name>, with -quick under --quick].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Runs at a time; each gets an even share of the cores as its training threads
    /// (PGL_NN_THREADS, unless set).
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Run failed runs again (from the step that failed).
    #[arg(long)]
    retry_failed: bool,
    /// Run only the runs of these algorithms (comma-separated, e.g. qmix,vdn,mappo,cbs); the
    /// others stay pending for a later call (the same sweep, without --only, runs them).
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "ALGOS",
        conflicts_with = "slurm"
    )]
    only: Vec<String>,
    /// Replace a different sweep in --out (unchanged runs are kept, changed ones start
    /// afresh).
    #[arg(long)]
    force: bool,
    /// Do not run: write the manifest and Slurm array scripts (sweep.sbatch) to submit.
    #[arg(long)]
    slurm: bool,
    /// Slurm partition.
    #[arg(long, requires = "slurm")]
    partition: Option<String>,
    /// Slurm time limit per run, HH:MM:SS or D-HH:MM:SS.
    #[arg(long, requires = "slurm")]
    time: Option<String>,
    /// Slurm CPUs per run (also its training threads).
    #[arg(long, requires = "slurm")]
    cpus_per_task: Option<String>,
    /// Slurm memory per run (e.g. 4G).
    #[arg(long, requires = "slurm")]
    mem: Option<String>,
    /// Array tasks running at once (`--array=0-N%K`).
    #[arg(long, requires = "slurm")]
    array_limit: Option<String>,
    /// The cluster's MaxArraySize: larger sweeps are split into several array scripts.
    #[arg(long, requires = "slurm")]
    max_array_size: Option<String>,
}

#[derive(Subcommand, Debug)]
enum SweepCommand {
    /// Run one run of a prepared sweep (what each Slurm array task calls).
    RunOne(RunOneArgs),
}

#[derive(Args, Debug)]
struct RunOneArgs {
    /// The sweep's manifest.jsonl.
    #[arg(long)]
    manifest: PathBuf,
    /// The run's index in the manifest ($SLURM_ARRAY_TASK_ID plus the script's offset).
    #[arg(long)]
    index: usize,
    /// Run it again if it failed before.
    #[arg(long)]
    retry_failed: bool,
}

/// The default sweep directory of `file`.
fn default_out(file: &Path, quick: bool) -> PathBuf {
    let stem = file
        .file_stem()
        .map_or_else(|| "sweep".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("runs").join(if quick { format!("{stem}-quick") } else { stem })
}

fn stop_flag() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, Ordering::Relaxed))
        .context("installing the Ctrl-C / SIGTERM handler")?;
    Ok(stop)
}

fn secs(s: f64) -> String {
    if s < 120.0 {
        format!("{s:.1} s")
    } else {
        format!("{:.1} min", s / 60.0)
    }
}

/// One line per state change (printed above the bar on a terminal).
fn line(ev: &Event) -> Option<String> {
    match *ev {
        Event::Skipped { run, action } => match action {
            Action::SkipDone => None,
            Action::SkipFailed => Some(format!(
                "skipped {}: it failed before (--retry-failed runs it again)",
                run.name
            )),
            _ => Some(format!(
                "skipped {}: another process is running it",
                run.name
            )),
        },
        Event::Started { run, action, log } => Some(format!(
            "{} {} (log {})",
            match action {
                Action::Resume => "resumed",
                Action::Retry => "retrying",
                _ => "started",
            },
            run.name,
            log.display()
        )),
        Event::Ended { run, status, log } => Some(match status.state {
            RunState::Done => format!("done {} in {}", run.name, secs(status.wall_s)),
            RunState::Failed => format!(
                "failed {}: step {} exited with {} (see {})",
                run.name,
                status.step.as_deref().unwrap_or("?"),
                status
                    .exit_code
                    .map_or("a signal".to_string(), |c| format!("status {c}")),
                log.display()
            ),
            _ => format!(
                "interrupted {} at step {} (the same command resumes it)",
                run.name,
                status.step.as_deref().unwrap_or("?")
            ),
        }),
    }
}

/// Runs `indices` with a progress display; returns the outcome.
fn run_with_display(
    layout: &Layout,
    record: &SweepRecord,
    indices: &[usize],
    cfg: &RunnerConfig,
    stop: &AtomicBool,
) -> anyhow::Result<Outcome> {
    let total = indices.len();
    let bar = if std::io::stderr().is_terminal() && total > 1 {
        let b = ProgressBar::new(total as u64);
        b.set_style(
            ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} runs {msg}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        b
    } else {
        ProgressBar::hidden()
    };
    let mut running: Vec<String> = Vec::new();
    let mut ended = 0usize;
    let outcome = run_sweep(layout, record, indices, cfg, stop, &mut |ev| {
        match ev {
            Event::Started { run, .. } => running.push(run.name.clone()),
            Event::Ended { run, .. } => {
                running.retain(|n| n != &run.name);
                ended += 1;
            }
            Event::Skipped { .. } => ended += 1,
        }
        if let Some(text) = line(&ev) {
            let text = format!("[{ended}/{total}] {text}");
            if bar.is_hidden() {
                eprintln!("{text}");
            } else {
                bar.println(text);
            }
        }
        bar.set_position(ended as u64);
        bar.set_message(running.join(", "));
    })?;
    bar.finish_and_clear();
    Ok(outcome)
}

/// The closing summary and the exit status.
fn finish(layout: &Layout, o: &Outcome, stopped: bool) -> anyhow::Result<ExitCode> {
    let rows = read_manifest(&layout.manifest())?;
    let count = |s: RunState| rows.iter().filter(|r| r.status.state == s).count();
    let wall: f64 = rows.iter().map(|r| r.status.wall_s).sum();
    outln!(
        "sweep {}: {} run(s): {} done ({} now, {} before), {} failed, {} interrupted, {} pending; \
         {} of run time in all",
        layout.root.display(),
        rows.len(),
        count(RunState::Done),
        o.done,
        o.already_done,
        count(RunState::Failed),
        count(RunState::Interrupted) + count(RunState::Running),
        count(RunState::Pending),
        secs(wall)
    )?;
    outln!("manifest: {}", layout.manifest().display())?;
    if o.busy > 0 {
        outln!("{} run(s) were left to the processes running them", o.busy)?;
    }
    if stopped || o.interrupted > 0 {
        outln!("stopped: the same command resumes the sweep")?;
        return Ok(ExitCode::from(INTERRUPTED));
    }
    let failed: Vec<String> = rows
        .iter()
        .filter(|r| r.status.state == RunState::Failed)
        .map(|r| format!("{} ({})", r.name, layout.log(&r.name).display()))
        .collect();
    if !failed.is_empty() {
        anyhow::bail!(
            "{} run(s) failed: {}; fix the cause and run again with --retry-failed",
            failed.len(),
            failed.join(", ")
        );
    }
    outln!(
        "report with: pglqmix report {} --out {}",
        layout.root.display(),
        layout.root.join("report").display()
    )?;
    Ok(ExitCode::SUCCESS)
}

fn this_binary() -> anyhow::Result<PathBuf> {
    std::env::current_exe().context("finding the pglqmix binary (current_exe)")
}

pub fn run(args: SweepArgs) -> anyhow::Result<ExitCode> {
    if let Some(SweepCommand::RunOne(a)) = args.command {
        return run_one(a);
    }
    let file = args.file.clone().expect("clap requires the sweep file");
    anyhow::ensure!(args.jobs >= 1, "--jobs 0: at least one run at a time");
    let slurm = args
        .slurm
        .then(|| {
            RawSlurmOptions {
                partition: args.partition.clone(),
                time: args.time.clone(),
                cpus_per_task: args.cpus_per_task.clone(),
                mem: args.mem.clone(),
                array_limit: args.array_limit.clone(),
                max_array_size: args.max_array_size.clone(),
            }
            .check()
        })
        .transpose()?;
    let sweep = Sweep::from_file(&file, args.quick)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| default_out(&file, args.quick));
    let layout = Layout::new(&out);
    let exe = this_binary()?;
    // One local sweep per directory at a time (Slurm tasks lock runs, not the sweep).
    let lock_path = layout.sweep_lock();
    let Some(_lock) = try_lock(&lock_path)? else {
        anyhow::bail!(
            "{} is in use by another `pglqmix sweep` (lock {})",
            out.display(),
            lock_path.display()
        );
    };
    let record = SweepRecord::new(sweep, &file, std::env::args().collect());
    let p = prepare(&layout, record, args.force)?;
    for n in &p.notes {
        eprintln!("{n}");
    }
    if let Some(opts) = slurm {
        let abs =
            std::path::absolute(&out).with_context(|| format!("resolving {}", out.display()))?;
        let scripts = write_scripts(
            &Layout::new(&abs),
            p.rows.len(),
            &exe,
            &opts,
            args.retry_failed,
        )?;
        outln!(
            "{} run(s) in {}; submit with:",
            p.rows.len(),
            layout.manifest().display()
        )?;
        for s in &scripts {
            outln!("  sbatch {}", s.display())?;
        }
        outln!(
            "then report with: pglqmix report {} --out {}",
            out.display(),
            out.join("report").display()
        )?;
        return Ok(ExitCode::SUCCESS);
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = std::env::var_os("PGL_NN_THREADS")
        .is_none()
        .then(|| threads_per_job(cores, args.jobs));
    let cfg = RunnerConfig {
        exe,
        jobs: args.jobs,
        threads,
        retry_failed: args.retry_failed,
    };
    let indices = selected(&p.record.sweep.runs, &args.only)?;
    eprintln!(
        "sweep {}: {} run(s){}, {} at a time{}",
        out.display(),
        p.rows.len(),
        if args.only.is_empty() {
            String::new()
        } else {
            format!(
                " ({} of them with --only {})",
                indices.len(),
                args.only.join(",")
            )
        },
        args.jobs,
        threads.map_or(String::new(), |t| format!(", {t} training thread(s) each"))
    );
    let stop = stop_flag()?;
    let o = run_with_display(&layout, &p.record, &indices, &cfg, &stop)?;
    finish(&layout, &o, stop.load(Ordering::Relaxed))
}

/// The indices of the runs to run: all, or those of the algorithms `only` names, each of which
/// must be an algorithm of the sweep.
fn selected(runs: &[pgl_sweep::RunSpec], only: &[String]) -> anyhow::Result<Vec<usize>> {
    if only.is_empty() {
        return Ok((0..runs.len()).collect());
    }
    let mut have: Vec<&str> = Vec::new();
    for r in runs {
        if !have.contains(&r.kind.algo_name()) {
            have.push(r.kind.algo_name());
        }
    }
    for a in only {
        anyhow::ensure!(
            have.contains(&a.trim()),
            "--only {a:?}: not an algorithm of this sweep (it has: {})",
            have.join(", ")
        );
    }
    Ok(runs
        .iter()
        .enumerate()
        .filter(|(_, r)| only.iter().any(|a| a.trim() == r.kind.algo_name()))
        .map(|(i, _)| i)
        .collect())
}

fn run_one(a: RunOneArgs) -> anyhow::Result<ExitCode> {
    let root = a
        .manifest
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let layout = Layout::new(root);
    let rows = read_manifest(&a.manifest)?;
    let record = SweepRecord::read(&layout)?.with_context(|| {
        format!(
            "{} has no sweep.json beside it: not a sweep directory",
            a.manifest.display()
        )
    })?;
    let row = rows.iter().find(|r| r.index == a.index).with_context(|| {
        format!(
            "--index {}: {} has runs 0 to {}",
            a.index,
            a.manifest.display(),
            rows.len().saturating_sub(1)
        )
    })?;
    anyhow::ensure!(
        record
            .sweep
            .runs
            .get(a.index)
            .is_some_and(|r| r.name == row.name),
        "{} and sweep.json disagree about run {} ({}): prepare the sweep again",
        a.manifest.display(),
        a.index,
        row.name
    );
    let cfg = RunnerConfig {
        exe: this_binary()?,
        jobs: 1,
        threads: None,
        retry_failed: a.retry_failed,
    };
    let stop = stop_flag()?;
    let o = run_with_display(&layout, &record, &[a.index], &cfg, &stop)?;
    if o.interrupted > 0 || stop.load(Ordering::Relaxed) {
        return Ok(ExitCode::from(INTERRUPTED));
    }
    anyhow::ensure!(
        o.busy == 0,
        "run {} is held by another process (see {})",
        row.name,
        layout.state(&row.name).display()
    );
    anyhow::ensure!(
        o.failed == 0 && o.skipped_failed == 0,
        "run {} failed (see {})",
        row.name,
        layout.log(&row.name).display()
    );
    if o.already_done > 0 {
        eprintln!("{} is done already", row.name);
    }
    Ok(ExitCode::SUCCESS)
}
