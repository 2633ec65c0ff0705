//! `pglqmix debug`: developer tools. `dump-update --out DIR` writes one training update of the
//! reference recurrent-QMIX network (the network and update of `shared/bench/torch_reference.py`)
//! — weights, batch, loss, gradients and the weights after the step — as safetensors, so that
//! anyone can re-check pgl-nn's parity with their own PyTorch code
//! (`python3 scripts/torch_fixtures.py check DIR`). The work is `pgl_nn::reference::dump_update`;
//! this file only parses arguments. Format: docs/NN.md.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Subcommand};
use pgl_nn::reference::{dump_update, ReferenceDims};

/// Developer tools.
#[derive(Args, Debug)]
pub struct DebugArgs {
    #[command(subcommand)]
    command: DebugCommand,
}

#[derive(Subcommand, Debug)]
enum DebugCommand {
    /// Write one reference update (weights, batch, loss, gradients, weights after Adam) to DIR.
    DumpUpdate(DumpUpdateArgs),
}

#[derive(Args, Debug)]
struct DumpUpdateArgs {
    /// Output folder (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Episodes in the batch.
    #[arg(long, default_value_t = 32)]
    batch: usize,
    /// Steps per episode.
    #[arg(long, default_value_t = 64)]
    steps: usize,
    /// Seed of the weights and the batch.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Agents per episode.
    #[arg(long, default_value_t = ReferenceDims::default().n_agents)]
    agents: usize,
    /// Observation features.
    #[arg(long, default_value_t = ReferenceDims::default().obs)]
    obs: usize,
    /// Hidden width of the agent and mixer LSTMs.
    #[arg(long, default_value_t = ReferenceDims::default().hidden)]
    hidden: usize,
    /// Number of actions.
    #[arg(long, default_value_t = ReferenceDims::default().actions)]
    actions: usize,
}

/// Runs a `debug` subcommand.
pub fn run(args: DebugArgs) -> anyhow::Result<()> {
    match args.command {
        DebugCommand::DumpUpdate(a) => {
            anyhow::ensure!(
                a.batch > 0 && a.steps > 0,
                "--batch and --steps must be positive"
            );
            anyhow::ensure!(
                a.agents > 0 && a.obs > 0 && a.hidden > 0 && a.actions > 0,
                "network sizes must be positive"
            );
            let dims = ReferenceDims {
                n_agents: a.agents,
                obs: a.obs,
                hidden: a.hidden,
                actions: a.actions,
            };
            let s = dump_update(&a.out, dims, a.batch, a.steps, a.seed)
                .with_context(|| format!("dumping an update to {}", a.out.display()))?;
            outln!(
                "wrote {} to {}: loss {:.6}, gradient norm {:.6} (before clipping)",
                s.files.join(", "),
                a.out.display(),
                s.loss,
                s.grad_norm
            )?;
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        debug: DebugArgs,
    }

    #[test]
    fn dump_update_writes_three_files_and_rejects_empty_batches() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("dump");
        let args = [
            "x",
            "dump-update",
            "--out",
            out.to_str().unwrap(),
            "--batch",
            "2",
            "--steps",
            "3",
            "--hidden",
            "8",
            "--obs",
            "5",
        ];
        run(Cli::parse_from(args).debug).unwrap();
        for f in [
            "weights.safetensors",
            "batch.safetensors",
            "result.safetensors",
        ] {
            assert!(out.join(f).is_file(), "{f} missing");
        }
        let bad = [
            "x",
            "dump-update",
            "--out",
            out.to_str().unwrap(),
            "--batch",
            "0",
        ];
        assert!(run(Cli::parse_from(bad).debug).is_err());
    }
}
