//! `pglqmix plan` (placeholder until its crate lands).

use clap::Args;

#[derive(Args, Debug)]
pub struct PlanArgs {}

pub fn run(_args: PlanArgs) -> anyhow::Result<()> {
    anyhow::bail!("`pglqmix plan` is not available in this build yet")
}
