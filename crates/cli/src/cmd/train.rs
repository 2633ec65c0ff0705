//! `pglqmix train` (placeholder until its crate lands).

use clap::Args;

#[derive(Args, Debug)]
pub struct TrainArgs {}

pub fn run(_args: TrainArgs) -> anyhow::Result<()> {
    anyhow::bail!("`pglqmix train` is not available in this build yet")
}
