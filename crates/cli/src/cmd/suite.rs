//! `pglqmix suite`: generate and export an evaluation suite as versioned JSON (format
//! `pgl-qmix-suite`, docs/FORMATS.md), or inspect and verify an exported one. Parsing only;
//! generation, encoding and checks live in `pgl_env` (`Suite`, `SuiteFile`).

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Subcommand};
use pgl_env::{ObstacleKind, Placement, Suite, SuiteFile, WorldConfig};

#[derive(Args, Debug)]
pub struct SuiteArgs {
    #[command(subcommand)]
    command: SuiteCommand,
}

#[derive(Subcommand, Debug)]
enum SuiteCommand {
    /// Generate a suite and write it as JSON (maps, scenarios, reference paths).
    Export(ExportArgs),
    /// Decode, check and summarise a suite file.
    Show(ShowArgs),
}

#[derive(Args, Debug)]
struct ExportArgs {
    /// Cube side in voxels (the paper uses 20, 30, 40) [default: 20, or the --train-config's
    /// grid].
    #[arg(long)]
    size: Option<usize>,
    /// Suite seed [default: 7, or the --train-config's eval_seed].
    #[arg(long)]
    seed: Option<u64>,
    /// Number of instances (the paper evaluates on 128 maps) [default: 128, or the
    /// --train-config's eval_count].
    #[arg(long)]
    count: Option<usize>,
    /// Output file.
    #[arg(long)]
    out: PathBuf,
    /// World configuration (TOML, fields of `pgl_env::WorldConfig`); flags below override it.
    #[arg(long, conflicts_with = "train_config")]
    world: Option<PathBuf>,
    /// The evaluation suite of a training configuration (an experiment TOML or a run's
    /// config.toml): its world, eval_seed and eval_count, on its grid (the suite the trainer
    /// evaluates on); the flags override them.
    #[arg(long)]
    train_config: Option<PathBuf>,
    /// Obstacle kind: urban, boxes, clutter, mixed.
    #[arg(long)]
    kind: Option<String>,
    /// Obstacle density in [0, 1).
    #[arg(long)]
    density: Option<f64>,
    /// Number of UAVs.
    #[arg(long)]
    n_uavs: Option<usize>,
    /// Placement: uniform or cross.
    #[arg(long)]
    placement: Option<String>,
}

#[derive(Args, Debug)]
struct ShowArgs {
    /// Suite file to read.
    suite: PathBuf,
    /// Also print instance K in detail.
    #[arg(long)]
    instance: Option<usize>,
    /// Regenerate the suite from its seed and check that it is identical.
    #[arg(long)]
    verify: bool,
}

pub fn run(args: SuiteArgs) -> anyhow::Result<()> {
    match args.command {
        SuiteCommand::Export(a) => export(a),
        SuiteCommand::Show(a) => show(a),
    }
}

fn export(a: ExportArgs) -> anyhow::Result<()> {
    // (world, size, seed, count) before the flags.
    let (mut world, size, seed, count) = match (&a.world, &a.train_config) {
        (Some(p), _) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            let w = toml::from_str::<WorldConfig>(&text)
                .with_context(|| format!("parsing {}", p.display()))?;
            (w, 20, 7, 128)
        }
        (None, Some(p)) => {
            let overrides = pgl_learn::RunOverrides {
                grid: a.size,
                ..Default::default()
            };
            let cfg = pgl_learn::TrainConfig::load_with(Some(p), &overrides)?;
            let s = pgl_learn::evaluate::Evaluator::suite_for(
                &cfg.env_config(),
                cfg.grid,
                cfg.eval_seed,
                cfg.eval_count,
            );
            (s.world, s.size, s.seed, s.count)
        }
        (None, None) => (WorldConfig::default(), 20, 7, 128),
    };
    let size = a.size.unwrap_or(size);
    let seed = a.seed.unwrap_or(seed);
    let count = a.count.unwrap_or(count);
    if let Some(k) = &a.kind {
        world.map.kind = k.parse::<ObstacleKind>()?;
    }
    if let Some(d) = a.density {
        world.map.density = d;
    }
    if let Some(n) = a.n_uavs {
        world.scenario.n_uavs = n;
    }
    if let Some(p) = &a.placement {
        world.scenario.placement = p.parse::<Placement>()?;
    }
    let suite = Suite::with_world(size, seed, count, world);
    let start = std::time::Instant::now();
    let file = SuiteFile::generate(&suite).with_context(|| {
        format!(
            "cannot generate the suite ({size}³, seed {seed}, {count} maps, {} obstacles at density {}, {} UAVs, {} placement)",
            format!("{:?}", suite.world.map.kind).to_lowercase(),
            suite.world.map.density,
            suite.world.scenario.n_uavs,
            format!("{:?}", suite.world.scenario.placement).to_lowercase(),
        )
    })?;
    file.write(&a.out)?;
    outln!(
        "wrote {} ({}³, seed {}, fingerprint {}) in {:.2} s: {}",
        a.out.display(),
        size,
        seed,
        file.fingerprint,
        start.elapsed().as_secs_f64(),
        file.summary()
    )?;
    Ok(())
}

fn show(a: ShowArgs) -> anyhow::Result<()> {
    let file = SuiteFile::read(&a.suite)?;
    let instances = file.to_instances()?;
    outln!(
        "{} v{}: {}³, seed {}, fingerprint {} (checked)",
        file.format,
        file.version,
        file.size,
        file.seed,
        file.fingerprint
    )?;
    outln!("{}", file.summary())?;
    if let Some(k) = a.instance {
        let inst = instances.get(k).with_context(|| {
            format!("instance {k} out of range (suite has {})", instances.len())
        })?;
        outln!(
            "instance {k}: seed {}, density {:.3}",
            inst.seed.map_or("none".to_string(), |s| s.to_string()),
            inst.grid.density()
        )?;
        for (i, p) in inst.ref_paths.iter().enumerate() {
            let (s, t) = (inst.scenario.starts[i], inst.scenario.targets[i]);
            outln!(
                "  UAV {i}: start {:?} target {:?}, reference path {} moves",
                s.to_array(),
                t.to_array(),
                p.len() - 1
            )?;
        }
    }
    if a.verify {
        anyhow::ensure!(
            file.regenerates()?,
            "regenerating the suite from its seed with this build gives different instances"
        );
        outln!("regenerated from seed: identical")?;
    }
    Ok(())
}
