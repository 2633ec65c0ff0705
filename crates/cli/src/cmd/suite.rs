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
    /// Cube side in voxels (the paper uses 20, 30, 40).
    #[arg(long, default_value_t = 20)]
    size: usize,
    /// Suite seed.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Number of instances (the paper evaluates on 128 maps).
    #[arg(long, default_value_t = 128)]
    count: usize,
    /// Output file.
    #[arg(long)]
    out: PathBuf,
    /// World configuration (TOML, fields of `pgl_env::WorldConfig`); flags below override it.
    #[arg(long)]
    world: Option<PathBuf>,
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
    let mut world = match &a.world {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            toml::from_str::<WorldConfig>(&text)
                .with_context(|| format!("parsing {}", p.display()))?
        }
        None => WorldConfig::default(),
    };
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
    let suite = Suite::with_world(a.size, a.seed, a.count, world);
    let start = std::time::Instant::now();
    let file = SuiteFile::generate(&suite)?;
    file.write(&a.out)?;
    outln!(
        "wrote {} ({}³, seed {}, fingerprint {}) in {:.2} s: {}",
        a.out.display(),
        a.size,
        a.seed,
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
