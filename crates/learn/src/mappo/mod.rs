//! Recurrent MAPPO (rMAPPO as in marlbenchmark/on-policy), the paper's on-policy baseline, as
//! its own learner with its own on-policy storage. It shares the environment, the evaluation
//! (through [`crate::evaluate::GreedyActor`]), the run directory, the metrics columns, the
//! checkpoint layout and resume, and the CLI with the Q-learners (`pglqmix train --algo mappo`).
//!
//! - [`config`]: `MappoConfig`, the `[mappo]` table, each default with its source.
//! - [`nets`]: actor and critic, `[LayerNorm] → FC → ReLU → GRU/LSTM → head`, orthogonal init.
//! - [`storage`]: the rollout `[T, B·N, ·]` with masks, ends, truncation values, states.
//! - [`gae`]: advantages and returns with termination and truncation bootstrapping.
//! - [`value_norm`]: running mean/std of the value targets.
//! - [`chunks`]: normalised advantages and the recurrent minibatch chunks.
//! - [`learner`]: acting, sampling, the PPO update over those chunks.
//! - [`trainer`], [`checkpoint`]: the on-policy loop and its checkpoints.

pub mod checkpoint;
pub mod chunks;
pub mod config;
pub mod gae;
pub mod learner;
pub mod nets;
pub mod storage;
pub mod trainer;
pub mod value_norm;

pub use config::{CellKind, CriticInput, MappoConfig};
pub use learner::MappoLearner;
pub use trainer::MappoTrainer;
