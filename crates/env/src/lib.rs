//! `pgl-env`: the pure environment of pgl-qmix. Voxel world, obstacle generators, scenarios and
//! evaluation suites, the Euclidean distance field, A* reference paths, the prior (visible
//! segment Ω and scores ω), observations, rewards, the multi-UAV POMDP and its batched form,
//! and the versioned JSON formats for suites and trajectories.
//!
//! It depends on nothing of ours and on no neural-network code: it is the first stage of the
//! data flow world → env → rollout → replay → learner → evaluation → report.

pub mod grid;

pub use grid::{Action, Dims, Grid, Pos};
