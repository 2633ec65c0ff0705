//! `pglqmix eval`: greedy evaluation of a checkpoint (or a run directory's best checkpoint) on
//! a suite, writing trajectories in the format the planners and the validator share. All logic
//! is `pgl_learn::evaluate::evaluate_checkpoint`; this file only picks the checkpoint of a run
//! directory (`--which`) and says which one it used.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, ValueEnum};

/// Which checkpoint of a run directory to evaluate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Which {
    /// The best evaluation so far (by success rate, then return).
    Best,
    /// The latest checkpoint.
    Last,
}

impl Which {
    pub(crate) fn name(self) -> &'static str {
        match self {
            Which::Best => "best",
            Which::Last => "last",
        }
    }
}

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Checkpoint directory, or a run directory (its checkpoints/best, else checkpoints/last;
    /// see --which).
    #[arg(long, required_unless_present = "prior")]
    pub checkpoint: Option<PathBuf>,
    /// Fly the A* prior instead of a learned policy: each UAV takes its reference path's next
    /// move when that move is available, else stays (the baseline of a mask such as
    /// --env 'right_of_way = true'). Needs --suite; the environment is that of `pglqmix
    /// train`'s defaults (or of --train-config), with --env applied.
    #[arg(long, conflicts_with_all = ["checkpoint", "which"], requires = "suite")]
    pub prior: bool,
    /// With --prior: fly it in the environment of a training configuration (an experiment
    /// TOML or a run's config.toml), e.g. with its parked_as_obstacles or right_of_way masks,
    /// as the learners of that experiment were trained and evaluated.
    #[arg(long, requires = "prior", value_name = "FILE")]
    pub train_config: Option<PathBuf>,
    /// With a run directory: evaluate its `best` or its `last` checkpoint.
    #[arg(long, value_enum)]
    pub which: Option<Which>,
    /// Suite file (`pglqmix suite export`); default: the run's own evaluation suite.
    #[arg(long)]
    pub suite: Option<PathBuf>,
    /// Where to write the trajectory JSON.
    #[arg(long)]
    pub out: PathBuf,
    /// Fly the policy under changed environment settings: a TOML fragment of env fields
    /// replacing the checkpoint's, e.g. --env 'parked_as_obstacles = true' or
    /// --env 'max_steps = 400'. Unknown fields are errors; the observation must keep the
    /// layout the network was trained on.
    #[arg(long, value_name = "TOML")]
    pub env: Option<String>,
}

/// The checkpoint directory to evaluate and a note saying which one it is (also used by
/// `pglqmix view RUN_DIR`).
pub(crate) fn pick(dir: &Path, which: Option<Which>) -> anyhow::Result<(PathBuf, String)> {
    let ck = dir.join("checkpoints");
    if !ck.is_dir() {
        if let Some(w) = which {
            anyhow::bail!(
                "--which {}: {} is not a run directory (it has no checkpoints/)",
                w.name(),
                dir.display()
            );
        }
        let d = pgl_learn::evaluate::resolve_checkpoint(dir)?;
        return Ok((d.clone(), format!("checkpoint {}", d.display())));
    }
    let found = |w: Which| ck.join(w.name()).join("model.safetensors").exists();
    let w = match which {
        Some(w) if found(w) => w,
        Some(w) => anyhow::bail!(
            "--which {}: {} has no {} checkpoint",
            w.name(),
            dir.display(),
            w.name()
        ),
        None if found(Which::Best) => Which::Best,
        None if found(Which::Last) => Which::Last,
        None => anyhow::bail!("{} has no checkpoint yet", dir.display()),
    };
    let d = ck.join(w.name());
    Ok((
        d.clone(),
        format!("checkpoint {} (the run's {})", d.display(), w.name()),
    ))
}

/// Flies the prior on the suite file `suite` under the default environment with `env` applied.
fn fly_prior(
    suite: &Path,
    train_config: Option<&Path>,
    env: Option<&str>,
) -> anyhow::Result<(pgl_learn::evaluate::EvalResult, pgl_env::TrajectoryFile)> {
    // The environment the learners of that configuration (default: `pglqmix train`'s) train
    // and are evaluated in, so that returns compare too. The file first: a bad one is
    // reported before the suite is read.
    let mut trained = match train_config {
        Some(p) => pgl_learn::TrainConfig::load_with(Some(p), &pgl_learn::RunOverrides::default())
            .with_context(|| format!("--train-config {}", p.display()))?,
        None => pgl_learn::TrainConfig::default(),
    };
    let file = pgl_env::SuiteFile::read(suite)?;
    let instances = file.to_instances()?;
    let suite_ref = file.suite_ref();
    trained.grid = suite_ref.size;
    let mut cfg = trained.env_config();
    // Whatever learner the file names: the prior flown needs its reference paths.
    cfg.prior.enabled = true;
    if let Some(f) = instances.first() {
        cfg.world.scenario.n_uavs = f.n_uavs();
    }
    if let Some(fragment) = env {
        cfg = pgl_learn::env_override::override_env(&cfg, fragment)?;
    }
    Ok(pgl_learn::prior_policy::evaluate_prior(
        &cfg, instances, suite_ref,
    )?)
}

pub fn run(args: EvalArgs) -> anyhow::Result<()> {
    // Before the evaluation, which can take minutes.
    pgl_env::format::check_writable(&args.out)?;
    let (r, file) = match (&args.checkpoint, &args.suite) {
        (Some(dir), _) => {
            let (ck, note) = pick(dir, args.which)?;
            match &args.env {
                Some(f) => eprintln!("evaluating {note} with env fields {f:?}"),
                None => eprintln!("evaluating {note}"),
            }
            pgl_learn::evaluate::evaluate_checkpoint(
                &ck,
                args.suite.as_deref(),
                args.env.as_deref(),
            )
            .with_context(|| format!("evaluating {}", ck.display()))?
        }
        // A second or so: no progress note, so an error is the first line.
        (None, Some(suite)) => fly_prior(suite, args.train_config.as_deref(), args.env.as_deref())
            .with_context(|| format!("flying the prior on {}", suite.display()))?,
        (None, None) => anyhow::bail!("--checkpoint or --prior with --suite is required"),
    };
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
