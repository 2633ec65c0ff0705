//! `pglqmix export-weights`: a checkpoint's weights without optimiser, target network, replay
//! buffer or acting state, the form trained policies are published in (`results/*/weights/`).
//! All logic is `pgl_learn::weights`; this file picks the checkpoint of a run directory the way
//! `pglqmix eval` does (`--which`).

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use super::eval::{pick, Which};

#[derive(Args, Debug)]
pub struct ExportArgs {
    /// Checkpoint directory, or a run directory (its checkpoints/best, else checkpoints/last;
    /// see --which).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// With a run directory: export its `best` or its `last` checkpoint.
    #[arg(long, value_enum)]
    pub which: Option<Which>,
    /// Directory to write (replaced only when it is itself a weights-only checkpoint).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: ExportArgs) -> anyhow::Result<()> {
    let (ck, note) = pick(&args.checkpoint, args.which)?;
    let e = pgl_learn::weights::export_weights(&ck, &args.out)
        .with_context(|| format!("exporting {}", ck.display()))?;
    outln!(
        "exported {note}: {} tensors, {} parameters, {:.2} MB in {} (score it with: pglqmix eval --checkpoint {} --suite SUITE --out TRAJ.json)",
        e.tensors,
        e.scalars,
        e.bytes as f64 / 1e6,
        args.out.display(),
        args.out.display()
    )?;
    Ok(())
}
