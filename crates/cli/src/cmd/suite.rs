//! `pglqmix suite` (placeholder until its crate lands).

use clap::Args;

#[derive(Args, Debug)]
pub struct SuiteArgs {}

pub fn run(_args: SuiteArgs) -> anyhow::Result<()> {
    anyhow::bail!("`pglqmix suite` is not available in this build yet")
}
