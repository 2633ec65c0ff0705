//! `pglqmix report`: tables and plots from exported files, the last step of the data flow.
//! Parses arguments into `pgl_report` types and calls its pipeline; all computation and file
//! output lives in the library (`pgl_report::pipeline`), where tests reach it.
//!
//! - `pglqmix report curves --runs DIR... [--out DIR]`: Tables 2 and 3 and learning curves
//!   from run directories (or folders of them).
//! - `pglqmix report paths --suite S --trajectories T... [--reference cbs.json] [--out DIR]`:
//!   Table 4 on raw and B-spline-smoothed routes, the optimality gap against the reference,
//!   and projections of one episode.
//! - `pglqmix report RUNS_DIR [--out DIR]`: all of it for a folder of runs (a sweep
//!   directory), with the success-rate statistics over seeds (`pgl_report::study`).

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Subcommand};
use pgl_report::paths::PathOptions;
use pgl_report::pipeline::{curves_report, paths_report, PathsRequest, ReportOutput};
use pgl_report::rliable::BootstrapSpec;
use pgl_report::study::{study_report, StudyRequest};
use pgl_report::CurveSpec;

#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct ReportArgs {
    #[command(subcommand)]
    command: Option<ReportCommand>,
    /// A folder of runs (a `pglqmix sweep` directory): every table, plot and success-rate
    /// statistic (mean ± std, IQM, bootstrap 95% CI) in one report.
    #[arg(required = true, value_name = "RUNS_DIR")]
    runs_dir: Option<PathBuf>,
    /// Output directory of the folder's report.
    #[arg(long, default_value = "report")]
    out: PathBuf,
    /// Bootstrap replicates of the confidence intervals (rliable: 50,000).
    #[arg(long, default_value_t = BootstrapSpec::default().reps)]
    bootstrap_reps: usize,
    /// Seed of the bootstrap's resampling.
    #[arg(long, default_value_t = BootstrapSpec::default().seed)]
    bootstrap_seed: u64,
}

#[derive(Subcommand, Debug)]
enum ReportCommand {
    /// Tables 2 and 3 (AUC, steady reward, convergence step, first-80%-success step, steady
    /// and max success) and reward/success curves from training run directories.
    Curves(CurvesArgs),
    /// Table 4 (obstacle and inter-UAV distances, path lengths; raw and smoothed), the
    /// optimality gap against a reference planner, and trajectory projections.
    Paths(PathsArgs),
}

#[derive(Args, Debug)]
struct CurvesArgs {
    /// Run directories (holding metrics.csv), or folders whose subdirectories are runs.
    #[arg(long, num_args = 1.., required = true)]
    runs: Vec<PathBuf>,
    /// Output directory for curves.md, table2.csv, table3.csv, runs.csv and the SVGs.
    #[arg(long, default_value = "report")]
    out: PathBuf,
    /// Fraction of the last evaluations averaged for steady values.
    #[arg(long, default_value_t = CurveSpec::default().steady_fraction)]
    steady_fraction: f64,
    /// Half-width (in evaluations) of the centred moving average of the convergence step.
    #[arg(long, default_value_t = CurveSpec::default().smoothing_half_width)]
    smooth_half_width: usize,
    /// Settling band of the convergence step, as a fraction of the curve's rise.
    #[arg(long, default_value_t = CurveSpec::default().convergence_tolerance)]
    tolerance: f64,
    /// Success-rate threshold of the "first X% success" step (a fraction in (0, 1]).
    #[arg(long, default_value_t = CurveSpec::default().success_threshold)]
    success_threshold: f64,
    /// Ignore evaluations after this many environment steps (a common horizon).
    #[arg(long)]
    max_step: Option<f64>,
    /// Unit of Δ in the AUC, in env steps (100 matches the scale of the paper's Table 2, by our
    /// inference: docs/REPORT.md).
    #[arg(long, default_value_t = CurveSpec::default().auc_step_unit)]
    auc_step_unit: f64,
}

#[derive(Args, Debug)]
struct PathsArgs {
    /// The suite file the trajectories were produced on (`pglqmix suite export`).
    #[arg(long)]
    suite: PathBuf,
    /// Trajectory files (learners' `pglqmix eval`, planners' `pglqmix plan`); files with the
    /// same algorithm are pooled into one row.
    #[arg(long, num_args = 1.., required = true)]
    trajectories: Vec<PathBuf>,
    /// Reference trajectories (CBS) on the same suite, for the optimality gap.
    #[arg(long)]
    reference: Option<PathBuf>,
    /// Output directory for paths.md, the CSVs and the SVGs.
    #[arg(long, default_value = "report")]
    out: PathBuf,
    /// Curve samples per time step of the B-spline smoothing.
    #[arg(long, default_value_t = PathOptions::default().samples_per_step)]
    samples_per_step: usize,
    /// Measure clearance to obstacle voxels only (default: the grid boundary counts too).
    #[arg(long)]
    no_boundary: bool,
    /// Include failed episodes in Table 4 (default: successful episodes only).
    #[arg(long)]
    all_episodes: bool,
    /// Instance whose routes are drawn for every algorithm.
    #[arg(long, default_value_t = 0)]
    plot_episode: usize,
    /// Draw no trajectory figure.
    #[arg(long)]
    no_plot: bool,
    /// Count only these instances (comma-separated suite indices, e.g. `3,5`); default: every
    /// instance of the suite, a missing episode being a failure.
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    instances: Option<Vec<usize>>,
}

fn show(o: &ReportOutput) -> std::io::Result<()> {
    outln!("{}", o.markdown)?;
    for f in &o.files {
        eprintln!("wrote {}", f.display());
    }
    Ok(())
}

pub fn run(args: ReportArgs) -> anyhow::Result<()> {
    let Some(command) = args.command else {
        let runs_dir = args.runs_dir.expect("clap requires RUNS_DIR");
        anyhow::ensure!(
            args.bootstrap_reps >= 1,
            "--bootstrap-reps 0: at least one replicate"
        );
        let req = StudyRequest {
            runs_dir: runs_dir.clone(),
            out: args.out,
            curves: CurveSpec::default(),
            paths: PathOptions::default(),
            bootstrap: BootstrapSpec {
                reps: args.bootstrap_reps,
                seed: args.bootstrap_seed,
                ..BootstrapSpec::default()
            },
        };
        let o = study_report(&req).with_context(|| format!("report {}", runs_dir.display()))?;
        return Ok(show(&o)?);
    };
    match command {
        ReportCommand::Curves(a) => {
            let spec = CurveSpec {
                steady_fraction: a.steady_fraction,
                smoothing_half_width: a.smooth_half_width,
                convergence_tolerance: a.tolerance,
                success_threshold: a.success_threshold,
                max_step: a.max_step,
                auc_step_unit: a.auc_step_unit,
            };
            let o = curves_report(&a.runs, &spec, &a.out).context("report curves")?;
            show(&o)?;
        }
        ReportCommand::Paths(a) => {
            anyhow::ensure!(
                a.samples_per_step >= 1,
                "--samples-per-step must be at least 1"
            );
            let req = PathsRequest {
                suite: a.suite,
                trajectories: a.trajectories,
                reference: a.reference,
                out: a.out,
                options: PathOptions {
                    samples_per_step: a.samples_per_step,
                    boundary_is_obstacle: !a.no_boundary,
                },
                include_failed: a.all_episodes,
                plot_episode: (!a.no_plot).then_some(a.plot_episode),
                instances: a.instances,
            };
            let o = paths_report(&req).context("report paths")?;
            show(&o)?;
        }
    }
    Ok(())
}
