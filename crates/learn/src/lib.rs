//! `pgl-learn`: the learners of pgl-qmix. It sits after the environment in the data flow
//! world → env → **rollout → replay → learner → evaluation** → report: a typed training
//! configuration with the paper's Table 1 defaults ([`config`]), the family of value-decomposition
//! methods as one enum ([`algo`]), the episode replay buffer ([`replay`]), and the run directory
//! with its metrics and summary ([`rundir`]).

pub mod agent;
pub mod algo;
pub mod checkpoint;
pub mod config;
pub mod error;
pub mod evaluate;
pub mod ff;
pub mod mixers;
pub mod q_learner;
pub mod replay;
pub mod rollout;
pub mod rundir;
pub mod trainer;

pub use algo::{AgentKind, Algo, AlgoSpec, MixerKind};
pub use config::{ConfigError, TrainConfig};
pub use error::LearnError;
pub use replay::{Episode, EpisodeBatch, EpisodeShape, ReplayBuffer};
