//! Typed errors at the boundary of the planners crate: what can be wrong with a problem handed
//! to a planner (before any search starts). Search outcomes that are not errors — a budget that
//! ran out, an instance with no collision-free solution within the step limit — are reported in
//! [`crate::PlanStats`], not here.

use pgl_env::Pos;

/// Why a multi-UAV problem cannot be planned at all. `agent`, `a`, `b` are UAV indices;
/// `what` is `"start"` or `"target"`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    /// Different numbers of starts and targets.
    #[error("{starts} starts but {targets} targets")]
    AgentCount {
        /// Number of starts.
        starts: usize,
        /// Number of targets.
        targets: usize,
    },
    /// A start or target outside the grid.
    #[error("UAV {agent}: {what} {pos} is outside the grid")]
    OutOfBounds {
        /// The UAV.
        agent: usize,
        /// `"start"` or `"target"`.
        what: &'static str,
        /// The offending position.
        pos: Pos,
    },
    /// A start or target on an obstacle voxel.
    #[error("UAV {agent}: {what} {pos} is an obstacle voxel")]
    Blocked {
        /// The UAV.
        agent: usize,
        /// `"start"` or `"target"`.
        what: &'static str,
        /// The offending position.
        pos: Pos,
    },
    /// Two UAVs share a start or a target.
    #[error("UAVs {a} and {b} share the {what} {pos}")]
    Shared {
        /// The first UAV.
        a: usize,
        /// The second UAV.
        b: usize,
        /// `"start"` or `"target"`.
        what: &'static str,
        /// The shared position.
        pos: Pos,
    },
    /// No path connects a UAV's start to its target.
    #[error("UAV {agent}: target {target} is unreachable from start {start}")]
    Unreachable {
        /// The UAV.
        agent: usize,
        /// Its start.
        start: Pos,
        /// Its target.
        target: Pos,
    },
    /// Even alone, a UAV cannot arrive within the step limit.
    #[error("UAV {agent}: target {target} needs {needed} moves, more than the step limit {limit}")]
    TooFar {
        /// The UAV.
        agent: usize,
        /// Its target.
        target: Pos,
        /// Its shortest-path length.
        needed: u32,
        /// The step limit.
        limit: u32,
    },
    /// One instance of a suite is not a valid problem.
    #[error("instance {instance}: {source}")]
    Instance {
        /// Index of the instance in the suite.
        instance: usize,
        /// What is wrong with it.
        source: Box<PlanError>,
    },
    /// A requested instance index beyond the suite.
    #[error("instance {instance} is not in the suite ({count} instances)")]
    NoSuchInstance {
        /// The requested index.
        instance: usize,
        /// Instances in the suite.
        count: usize,
    },
}
