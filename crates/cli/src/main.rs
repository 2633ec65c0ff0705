//! `pglqmix`: the thin command-line front end. It parses raw arguments once (clap), turns them
//! into the typed configurations of the library crates and dispatches; it holds no logic that a
//! library test cannot reach. Each subcommand lives in its own file under `cmd/`.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// `println!` that returns the write's `io::Result` instead of panicking when stdout is closed
/// (`pglqmix … | head`); `main` treats a closed pipe as a quiet success.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout(), $($arg)*)
    }};
}

mod cmd;

/// Multi-UAV cooperative route planning in 3D voxel worlds with prior-guided MARL (PGL-QMIX),
/// its baselines, and classical multi-agent planners.
#[derive(Parser, Debug)]
#[command(name = "pglqmix", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Evaluation suites: generate, export, inspect.
    Suite(cmd::suite::SuiteArgs),
    /// Solve a suite with a classical planner (independent A*, prioritised planning, CBS).
    Plan(cmd::plan::PlanArgs),
    /// Check a trajectory file against its suite and recompute its metrics.
    Validate(cmd::validate::ValidateArgs),
    /// Train a learner (PGL-QMIX by default, on 20³ with the paper's Table 1 defaults).
    Train(cmd::train::TrainArgs),
    /// Greedy evaluation of a checkpoint on a suite, writing trajectories.
    Eval(cmd::eval::EvalArgs),
    /// Write a checkpoint's weights only (no optimiser or replay state), to publish a policy.
    ExportWeights(cmd::export::ExportArgs),
    /// Tables and plots from run directories and trajectory files.
    Report(cmd::report::ReportArgs),
    /// Write an offline 3D viewer page (HTML) of a suite's routes, or of a run's checkpoint.
    View(cmd::view::ViewArgs),
    /// Developer tools (e.g. dumping one training update for parity checks).
    Debug(cmd::debug::DebugArgs),
    /// Run a sweep file's runs (algorithms × grids × seeds), resumably, or as Slurm arrays.
    Sweep(cmd::sweep::SweepArgs),
}

/// Errors print as one line with every cause once (`error: …: …`), never as a backtrace: bad
/// input is the user's to fix, and the message names what is wrong. Exit status: 0 done, 1 an
/// error, 130 a training run stopped by Ctrl-C or SIGTERM (`cmd::train::INTERRUPTED`).
fn main() -> ExitCode {
    let cli = Cli::parse();
    // A bad kernel, thread or prefetch setting fails here, before any work, rather than being
    // ignored (or failing) later.
    let env_checks = [
        pgl_nn::simd::check_env().map(|_| ()),
        pgl_nn::gemm::check_threads_env(),
        pgl_env::step_threads()
            .and_then(pgl_env::prefetch_workers)
            .map(|_| ())
            .map_err(|e| e.to_string()),
    ];
    if let Some(Err(e)) = env_checks.into_iter().find(Result::is_err) {
        eprintln!("error: {e}");
        return ExitCode::FAILURE;
    }
    match dispatch(cli.command) {
        Ok(code) => code,
        // The reader went away (`| head`): whatever was asked for is done, files included.
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", report(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes joined by `: `, skipping a cause whose text an outer message already
/// shows (an error type that prints its source and also returns it from `source()`).
fn report(e: &anyhow::Error) -> String {
    let mut msg = e.to_string();
    for cause in e.chain().skip(1) {
        let text = cause.to_string();
        if !msg.contains(&text) {
            msg.push_str(": ");
            msg.push_str(&text);
        }
    }
    msg
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

fn dispatch(command: Command) -> anyhow::Result<ExitCode> {
    let done = |r: anyhow::Result<()>| r.map(|()| ExitCode::SUCCESS);
    match command {
        Command::Suite(a) => done(cmd::suite::run(a)),
        Command::Plan(a) => done(cmd::plan::run(a)),
        Command::Validate(a) => done(cmd::validate::run(a)),
        Command::Train(a) => cmd::train::run(a),
        Command::Eval(a) => done(cmd::eval::run(a)),
        Command::ExportWeights(a) => done(cmd::export::run(a)),
        Command::Report(a) => done(cmd::report::run(a)),
        Command::View(a) => done(cmd::view::run(a)),
        Command::Debug(a) => done(cmd::debug::run(a)),
        Command::Sweep(a) => cmd::sweep::run(a),
    }
}
