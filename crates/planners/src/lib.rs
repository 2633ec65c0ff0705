//! `pgl-planners`: classical multi-UAV planners on the environment's voxel grids and collision
//! rules — independent A* (the paper's prior, collisions ignored), space-time A* with
//! reservations, prioritised planning, conflict-based search (CBS) — plus a brute-force
//! joint-state search that certifies CBS on tiny maps, and the trajectory validator that every
//! planner and learner's output goes through.
//!
//! Data flow: `pgl_env` suite instance → [`Problem`] (flat graph + exact goal distances) →
//! planner → [`PlanOutcome`] (paths + MAPF statistics) → trajectory file → validator → report.
//! See `docs/PLANNERS.md` for the algorithms, the cost convention and measured speed.

#![warn(missing_docs)]

pub mod cbs;
pub mod conflicts;
pub mod constraints;
pub mod error;
pub mod graph;
mod hash;
pub mod independent;
pub mod joint;
pub mod mdd;
pub mod prioritized;
pub mod problem;
pub mod solve;
pub mod st_astar;
pub mod validate;

pub use cbs::{plan_cbs, CbsConfig};
pub use error::PlanError;
pub use graph::{Cell, GoalDistances, Graph};
pub use independent::plan_independent;
pub use prioritized::{plan_prioritized, PpConfig, PriorityOrder};
pub use problem::{Algo, PlanOutcome, PlanStats, Problem, Status, DEFAULT_MAX_STEPS, D_MIN};
pub use solve::{episode, plan_suite, InstanceStats, PlanSummary, Planner};
pub use validate::{
    validate, validate_files, CollisionEvent, Coverage, Report, ValidateConfig, ValidateError,
    Violation,
};
