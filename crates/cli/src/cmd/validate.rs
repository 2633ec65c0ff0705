//! `pglqmix validate` (placeholder until its crate lands).

use clap::Args;

#[derive(Args, Debug)]
pub struct ValidateArgs {}

pub fn run(_args: ValidateArgs) -> anyhow::Result<()> {
    anyhow::bail!("`pglqmix validate` is not available in this build yet")
}
