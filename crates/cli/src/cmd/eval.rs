//! `pglqmix eval` (placeholder until its crate lands).

use clap::Args;

#[derive(Args, Debug)]
pub struct EvalArgs {}

pub fn run(_args: EvalArgs) -> anyhow::Result<()> {
    anyhow::bail!("`pglqmix eval` is not available in this build yet")
}
