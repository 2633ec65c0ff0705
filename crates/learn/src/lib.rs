//! `pgl-learn`: the learners of pgl-qmix. It sits after the environment in the data flow
//! world → env → **rollout → replay → learner → evaluation** → report.
//!
//! - [`config`]: `TrainConfig`, every hyperparameter once, Table 1 defaults, TOML overrides.
//! - [`algo`]: PGL-QMIX, No-Prior, No-iLSTM, No-sLSTM, QMIX, VDN as one enum; `Algo::spec` is
//!   the one place that wires a variant to its agent body, mixer and prior switch.
//! - [`agent`], [`ff`]: the shared agent network (LSTM / FC / GRU bodies), stepping for acting and
//!   sequence forward/backward for learning.
//! - [`mixers`]: VDN, QMIX, the mixing LSTM and its FC ablation behind the `Mixer` trait.
//! - [`q_learner`]: the one Q-learner (double-Q TD on padded episode batches, Adam, clipping,
//!   soft target updates).
//! - [`replay`], [`rollout`], [`evaluate`]: episode replay, batched ε-greedy collection, batched
//!   greedy evaluation on a fixed suite.
//! - [`trainer`], [`rundir`], [`checkpoint`]: the training loop, run directories
//!   (config, metrics.csv, summary) and exact-resume checkpoints; [`runlock`]: one process per
//!   run directory; [`memory`]: the memory a config needs, checked before anything is built.
//! - [`weights`]: weights-only checkpoints, the form trained policies are published in.
//! - [`mappo`]: recurrent MAPPO, the on-policy baseline, with its own storage and loop;
//!   [`launch`]: `AnyTrainer`, which picks the loop of a run's `algo`.
//!
//! Formats and measured results: docs/LEARN.md.

pub mod agent;
pub mod algo;
pub mod checkpoint;
pub mod config;
pub mod env_override;
pub mod error;
pub mod evaluate;
pub mod ff;
pub mod init;
pub mod launch;
pub mod mappo;
pub mod memory;
pub mod mixers;
pub mod prior_policy;
pub mod q_learner;
pub mod replay;
pub mod rollout;
pub mod rundir;
pub mod runlock;
mod toml_float;
pub mod trainer;
pub mod weights;

pub use algo::{AgentKind, Algo, AlgoSpec, MixerKind};
pub use config::{ConfigError, RunOverrides, TrainConfig};
pub use error::LearnError;
pub use replay::{Episode, EpisodeBatch, EpisodeShape, ReplayBuffer};
