//! One entry point for every learner: [`AnyTrainer`] creates or resumes the right training loop
//! for a run's `algo` — the off-policy Q-learner loop ([`crate::trainer::Trainer`]) or MAPPO's
//! on-policy loop ([`crate::mappo::MappoTrainer`]) — so the CLI dispatches nowhere else.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use crate::algo::Algo;
use crate::config::TrainConfig;
use crate::error::LearnError;
use crate::mappo::MappoTrainer;
use crate::rundir::Summary;
use crate::trainer::{Event, Trainer};

/// A training run of any learner.
#[derive(Debug)]
pub enum AnyTrainer {
    Q(Box<Trainer>),
    Mappo(Box<MappoTrainer>),
}

impl AnyTrainer {
    /// A new run of `cfg.algo` in the fresh directory `root`.
    pub fn create(cfg: &TrainConfig, root: &Path) -> Result<Self, LearnError> {
        Ok(match cfg.algo {
            Algo::Mappo => AnyTrainer::Mappo(Box::new(MappoTrainer::create(cfg, root)?)),
            _ => AnyTrainer::Q(Box::new(Trainer::create(cfg, root)?)),
        })
    }

    /// Continues the run in `root` with the learner its `last` checkpoint names (its
    /// `config.toml` when it has no checkpoint yet: the loop then restarts from step 0).
    pub fn resume(root: &Path) -> Result<Self, LearnError> {
        if crate::weights::is_weights_only(root) {
            return Err(LearnError::Checkpoint(format!(
                "{} holds published weights only (pglqmix export-weights: no optimiser state, replay buffer or run directory); training cannot resume from it, `pglqmix eval --checkpoint {}` scores it",
                root.display(),
                root.display()
            )));
        }
        let last = root.join("checkpoints").join("last");
        let config = root.join("config.toml");
        let cfg = if crate::checkpoint::exists(&last) {
            crate::checkpoint::load_config(&last)?
        } else if config.is_file() {
            TrainConfig::from_run_file(&config)?
        } else {
            return Err(LearnError::Checkpoint(format!(
                "{} holds no run (no config.toml)",
                root.display()
            )));
        };
        Ok(match cfg.algo {
            Algo::Mappo => AnyTrainer::Mappo(Box::new(MappoTrainer::resume(root)?)),
            _ => AnyTrainer::Q(Box::new(Trainer::resume(root)?)),
        })
    }

    /// Whether [`AnyTrainer::resume`] found no checkpoint and restarted the run from step 0.
    pub fn restarted(&self) -> bool {
        match self {
            AnyTrainer::Q(t) => t.restarted(),
            AnyTrainer::Mappo(t) => t.restarted(),
        }
    }

    pub fn run_dir(&self) -> &Path {
        match self {
            AnyTrainer::Q(t) => t.run_dir(),
            AnyTrainer::Mappo(t) => t.run_dir(),
        }
    }

    pub fn config(&self) -> &TrainConfig {
        match self {
            AnyTrainer::Q(t) => t.config(),
            AnyTrainer::Mappo(t) => t.config(),
        }
    }

    /// Trains until the step budget or `stop` (see each loop's `run`).
    pub fn run(
        &mut self,
        stop: &AtomicBool,
        on_event: &mut dyn FnMut(Event<'_>),
    ) -> Result<Summary, LearnError> {
        match self {
            AnyTrainer::Q(t) => t.run(stop, on_event),
            AnyTrainer::Mappo(t) => t.run(stop, on_event),
        }
    }
}
