//! `pglqmix debug` (placeholder until its crate lands).

use clap::Args;

#[derive(Args, Debug)]
pub struct DebugArgs {}

pub fn run(_args: DebugArgs) -> anyhow::Result<()> {
    anyhow::bail!("`pglqmix debug` is not available in this build yet")
}
