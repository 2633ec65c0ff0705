//! `pgl-env`: the pure environment of pgl-qmix. Voxel world, obstacle generators, scenarios and
//! evaluation suites, the Euclidean distance field, A* reference paths, the prior (visible
//! segment Ω and scores ω), observations, rewards, the multi-UAV POMDP and its batched form,
//! and the versioned JSON formats for suites and trajectories.
//!
//! It depends on nothing of ours and on no neural-network code: it is the first stage of the
//! data flow world → env → rollout → replay → learner → evaluation → report.

// Index loops over several parallel per-UAV arrays read better than zipped iterators here.
#![allow(clippy::needless_range_loop)]
#![warn(missing_docs)]

pub mod astar;
pub mod atomic;
pub mod batch;
pub mod bfs;
pub mod config;
pub mod descent;
pub mod distance;
pub mod env;
pub mod error;
pub mod format;
pub mod gen;
pub mod grid;
pub mod obs;
mod parked;
pub mod prior;
pub mod random_policy;
mod ref_path;
pub mod reward;
mod right_of_way;
pub mod rules;
pub mod scenario;
mod suite_check;
pub mod trajectory;
pub mod world;

pub use astar::{astar, astar_with, bfs_distances, AstarOptions, AstarSearcher};
pub use atomic::write_atomic;
pub use batch::{prefetch_workers, step_threads, BatchEnv, PREFETCH_VAR, THREADS_VAR};
pub use config::{
    EnvConfig, PriorConfig, ReplanBy, RewardConfig, ShapingAggregate, ShapingDistance,
};
pub use distance::DistanceField;
pub use env::{Env, EpisodeStats, StepInfo};
pub use error::EnvError;
pub use format::{
    fingerprint, InstanceRecord, SuiteFile, SuiteSummary, SUITE_FORMAT, SUITE_VERSION,
};
pub use gen::{generate_map, MapConfig, ObstacleKind};
pub use grid::{Action, Dims, Grid, Pos};
pub use obs::ObsLayout;
pub use prior::omega;
pub use rand_chacha::ChaCha8Rng;
pub use random_policy::random_available_actions;
pub use reward::{RewardTerms, N_TERMS, TERM_NAMES};
pub use rules::{
    check_paths, check_positions, check_transition, invalid_moves, Collision, CollisionKind,
};
pub use scenario::{components, place_scenario, Placement, Scenario, ScenarioConfig};
pub use trajectory::{
    ClaimedMetrics, EpisodeTrajectory, Outcome, SuiteRef, TrajectoryFile, TRAJECTORY_FORMAT,
    TRAJECTORY_VERSION,
};
pub use world::{
    instance_seed, make_instance, Instance, Stream, Suite, TrainStream, WorldConfig, WorldMix,
};
