//! `pgl-sweep`: sweeps of runs, above the data flow (world → env → … → report) rather than a
//! stage of it. It reads a sweep file (algorithms × grids × seeds × experiment overrides),
//! resolves it into named runs, writes a manifest, and runs each run's commands as child
//! processes of the `pglqmix` binary (`train`, `suite export`, `eval`, `plan`, `validate`),
//! locally at most `--jobs` at a time or as Slurm array tasks. It holds no learning or
//! planning logic: a run is exactly the commands its manifest line shows.
//!
//! Modules: [`spec`] (the sweep file, run names) → [`steps`] (a run's commands) →
//! [`manifest`] (directory layout, `sweep.json`, `manifest.jsonl`, per-run state files,
//! locks) and [`state`] (states and what to do with each) → [`prepare`] (new, same or changed
//! sweep over a directory) → [`runner`] (child processes, signals) and [`slurm`] (array
//! scripts).

#![warn(missing_docs)]

pub mod error;
pub mod manifest;
pub mod prepare;
pub mod runner;
pub mod slurm;
pub mod spec;
pub mod state;
pub mod steps;

pub use error::{Result, SweepError};
pub use manifest::{Layout, ManifestRow, SweepRecord};
pub use prepare::{prepare, Prepared};
pub use runner::{run_sweep, Event, Outcome, RunnerConfig};
pub use spec::{RunKind, RunSpec, Sweep};
pub use state::{Action, RunState, RunStatus};
