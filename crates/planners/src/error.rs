//! Typed errors at the boundary of the planners crate: what can be wrong with a problem handed
//! to a planner (before any search starts). Search outcomes that are not errors — a budget that
//! ran out, an instance with no collision-free solution within the step limit — are reported in
//! [`crate::PlanStats`], not here.

use pgl_env::Pos;

/// Why a multi-UAV problem cannot be planned at all.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    #[error("{starts} starts but {targets} targets")]
    AgentCount { starts: usize, targets: usize },
    #[error("UAV {agent}: {what} {pos:?} is outside the grid")]
    OutOfBounds {
        agent: usize,
        what: &'static str,
        pos: Pos,
    },
    #[error("UAV {agent}: {what} {pos:?} is an obstacle voxel")]
    Blocked {
        agent: usize,
        what: &'static str,
        pos: Pos,
    },
    #[error("UAVs {a} and {b} share the {what} {pos:?}")]
    Shared {
        a: usize,
        b: usize,
        what: &'static str,
        pos: Pos,
    },
    #[error("UAV {agent}: target {target:?} is unreachable from start {start:?}")]
    Unreachable {
        agent: usize,
        start: Pos,
        target: Pos,
    },
    #[error(
        "UAV {agent}: target {target:?} needs {needed} moves, more than the step limit {limit}"
    )]
    TooFar {
        agent: usize,
        target: Pos,
        needed: u32,
        limit: u32,
    },
    #[error("instance {instance}: {source}")]
    Instance {
        instance: usize,
        source: Box<PlanError>,
    },
    #[error("instance {instance} is not in the suite ({count} instances)")]
    NoSuchInstance { instance: usize, count: usize },
}
