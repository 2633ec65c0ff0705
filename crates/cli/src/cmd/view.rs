//! `pglqmix view`: the offline 3D viewer page (`pgl_view`, docs/VIEW.md). Two forms:
//!
//! - `pglqmix view --suite S --trajectories A.json [B.json …] --out view.html`: files made on
//!   one suite (planners' `plan`, learners' `eval`);
//! - `pglqmix view RUN_DIR --out view.html`: the greedy trajectories of a run's checkpoint on
//!   its evaluation suite (or `--suite`), picked as `pglqmix eval` picks them
//!   (`cmd::eval::pick`), evaluated with `pgl_learn::evaluate`; `--trajectories` adds files
//!   made on the same suite, e.g. CBS's routes to compare with.
//!
//! Every input is checked (the output writable, the files made on the suite, the instance in
//! range) before the evaluation, which can take a while.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use pgl_env::{SuiteFile, SuiteRef};
use pgl_view::scene::{build_scene, check_instance, Layer, SuiteInput, ViewOptions};
use pgl_view::{load_layer, page_from_files, render, write_page, ViewRequest};

use super::eval::{pick, Which};

#[derive(Args, Debug)]
pub struct ViewArgs {
    /// A run directory (or a checkpoint directory): show the greedy trajectories of its
    /// checkpoint (best, else last; see --which) on the run's evaluation suite (or --suite).
    pub run: Option<PathBuf>,
    /// The suite file the trajectories were made on (`pglqmix suite export`).
    #[arg(long)]
    pub suite: Option<PathBuf>,
    /// Trajectory files made on the suite (`pglqmix plan`, `pglqmix eval`); the page switches
    /// between them.
    #[arg(long, num_args = 1..)]
    pub trajectories: Vec<PathBuf>,
    /// With a run directory: its `best` or its `last` checkpoint.
    #[arg(long, value_enum)]
    pub which: Option<Which>,
    /// Show only this instance (suite index; default: every instance).
    #[arg(long)]
    pub instance: Option<usize>,
    /// Include the suite's A* reference paths (the priors).
    #[arg(long)]
    pub reference_paths: bool,
    /// Curve samples per step of the B-spline smoothing drawn.
    #[arg(long, default_value_t = ViewOptions::default().samples_per_step)]
    pub samples_per_step: usize,
    /// Where to write the HTML page.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: ViewArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        (1..=100).contains(&args.samples_per_step),
        "--samples-per-step {}: must be 1 to 100",
        args.samples_per_step
    );
    pgl_env::format::check_writable(&args.out)?;
    let options = ViewOptions {
        instance: args.instance,
        reference_paths: args.reference_paths,
        samples_per_step: args.samples_per_step,
    };
    let html = match &args.run {
        None => {
            if let Some(w) = args.which {
                anyhow::bail!("--which {} needs a run directory", w.name());
            }
            let Some(suite) = args.suite.clone() else {
                anyhow::bail!(
                    "give --suite SUITE.json with --trajectories FILE.json…, or a run directory"
                );
            };
            anyhow::ensure!(
                !args.trajectories.is_empty(),
                "--suite {} needs --trajectories FILE.json… (files made on that suite)",
                suite.display()
            );
            page_from_files(&ViewRequest {
                suite,
                trajectories: args.trajectories.clone(),
                options,
            })?
        }
        Some(dir) => run_page(dir, &args, &options)?,
    };
    write_page(&args.out, &html)?;
    outln!(
        "wrote {} ({:.1} MB)",
        args.out.display(),
        html.len() as f64 / 1e6
    )?;
    Ok(())
}

/// The page of a run directory's checkpoint (and any extra files made on its suite).
fn run_page(
    dir: &std::path::Path,
    args: &ViewArgs,
    options: &ViewOptions,
) -> anyhow::Result<String> {
    let (ck, note) = pick(dir, args.which)?;
    let (suite_file, instances, name) = match &args.suite {
        Some(path) => {
            let file = SuiteFile::read(path).map_err(|e| pgl_view::files::env_error(path, e))?;
            let inst = file
                .to_instances()
                .map_err(|e| pgl_view::files::env_error(path, e))?;
            (file, inst, path.display().to_string())
        }
        None => {
            let suite = pgl_learn::evaluate::checkpoint_suite(&ck)?;
            let inst = suite
                .instances()
                .with_context(|| format!("generating the evaluation suite of {}", dir.display()))?;
            let file = SuiteFile::new(&suite, &inst);
            let name = format!("the evaluation suite of {}", dir.display());
            (file, inst, name)
        }
    };
    let suite = SuiteInput {
        name,
        file: &suite_file,
        instances: &instances,
    };
    if let Some(k) = options.instance {
        check_instance(&suite, k)?;
    }
    let extra = args
        .trajectories
        .iter()
        .map(|t| load_layer(t, &suite))
        .collect::<Result<Vec<_>, _>>()?;
    eprintln!("evaluating {note}");
    let suite_ref: SuiteRef = suite_file.suite_ref();
    let (r, file) =
        pgl_learn::evaluate::evaluate_checkpoint_on(&ck, instances.clone(), suite_ref, None)
            .with_context(|| format!("evaluating {}", ck.display()))?;
    eprintln!(
        "{} episodes: success {:.1}%, collision {:.1}%, timeout {:.1}%",
        r.episodes,
        100.0 * r.success_rate,
        100.0 * r.collision_rate,
        100.0 * r.timeout_rate
    );
    let mut layers = vec![Layer {
        name: format!("{} (greedy)", ck.display()),
        file,
    }];
    layers.extend(extra);
    Ok(render(&build_scene(&suite, &layers, options)?))
}
