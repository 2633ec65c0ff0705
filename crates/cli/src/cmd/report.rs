//! `pglqmix report` (placeholder until its crate lands).

use clap::Args;

#[derive(Args, Debug)]
pub struct ReportArgs {}

pub fn run(_args: ReportArgs) -> anyhow::Result<()> {
    anyhow::bail!("`pglqmix report` is not available in this build yet")
}
