//! What the validator can find wrong with a trajectory file, as typed values that print as one
//! line each (`instance 3: …`) and serialise with a `kind` tag for `pglqmix validate --json`.
//! Collisions are described by [`CollisionEvent`]: its kind (vertex, swap, obstacle,
//! out-of-grid), the step, the UAVs and the voxel, in the text and in the JSON alike.

use pgl_env::{Collision, CollisionKind, Outcome, Pos};
use serde::{Deserialize, Serialize};

/// `[x, y, z]`, as the files write positions.
pub(crate) fn show(p: [i32; 3]) -> String {
    format!("[{}, {}, {}]", p[0], p[1], p[2])
}

/// The word a file uses for an outcome.
pub(crate) fn outcome_name(o: Outcome) -> &'static str {
    match o {
        Outcome::Success => "success",
        Outcome::Collision => "collision",
        Outcome::Timeout => "timeout",
        Outcome::Unsolved => "unsolved",
    }
}

/// Instance indices as a short list: `3, 5, 9-20`.
pub fn index_list(xs: &[usize]) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut i = 0;
    while i < xs.len() {
        let mut j = i;
        while j + 1 < xs.len() && xs[j + 1] == xs[j] + 1 {
            j += 1;
        }
        parts.push(match j - i {
            0 => xs[i].to_string(),
            _ => format!("{}-{}", xs[i], xs[j]),
        });
        i = j + 1;
    }
    parts.join(", ")
}

/// The kind of a collision, named as the multi-agent path finding literature does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CollisionName {
    /// Two UAVs in the same voxel (closer than `d_min`).
    Vertex,
    /// Two UAVs exchange voxels in one step.
    Swap,
    /// A UAV enters an obstacle voxel.
    Obstacle,
    /// A UAV leaves the grid.
    OutOfGrid,
}

/// One collision of an episode, located.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CollisionEvent {
    /// The rule broken.
    pub kind: CollisionName,
    /// The step (time of the positions where it is observed).
    pub t: usize,
    /// The UAVs involved (one, or two for vertex and swap collisions).
    pub uavs: Vec<usize>,
    /// The voxel of the first UAV at `t`.
    pub at: [i32; 3],
}

impl CollisionEvent {
    /// Locates a collision of the environment's rules on `paths` (a finished UAV stays).
    pub fn new(c: &Collision, paths: &[Vec<Pos>]) -> Self {
        let at = paths
            .get(c.uav)
            .and_then(|p| p.get(c.t.min(p.len().saturating_sub(1))))
            .map_or([0; 3], |p| p.to_array());
        Self {
            kind: match c.kind {
                CollisionKind::SameVoxel => CollisionName::Vertex,
                CollisionKind::Swap => CollisionName::Swap,
                CollisionKind::Obstacle => CollisionName::Obstacle,
                CollisionKind::OutOfBounds => CollisionName::OutOfGrid,
            },
            t: c.t,
            uavs: std::iter::once(c.uav).chain(c.other).collect(),
            at,
        }
    }
}

impl std::fmt::Display for CollisionEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let who = match self.uavs[..] {
            [a, b] => format!("UAVs {a} and {b}"),
            _ => format!("UAV {}", self.uavs.first().copied().unwrap_or(0)),
        };
        let (kind, prep) = match self.kind {
            CollisionName::Vertex => ("vertex collision", "in"),
            CollisionName::Swap => ("swap collision", "from"),
            CollisionName::Obstacle => ("obstacle collision", "in"),
            CollisionName::OutOfGrid => ("out-of-grid collision", "at"),
        };
        write!(
            f,
            "{kind} of {who} at step {} {prep} {}",
            self.t,
            show(self.at)
        )
    }
}

fn collision_note(claimed: &Outcome, c: &Option<CollisionEvent>) -> String {
    match c {
        Some(c) => format!(": {c}"),
        None if *claimed == Outcome::Collision => " (the positions show no collision)".into(),
        None => String::new(),
    }
}

/// One thing wrong with a trajectory file. `instance` is the suite index of the episode,
/// `uav` a UAV index, `t` a time step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Violation {
    /// The file was written for another suite.
    #[error("the file refers to suite {claimed}, the suite file is {actual}")]
    SuiteMismatch {
        /// The file's suite reference.
        claimed: String,
        /// The suite file's.
        actual: String,
    },
    /// An episode (or a requested instance) beyond the suite's real instances.
    #[error("instance {instance} is not in the suite, which has {count} instances")]
    NoSuchInstance {
        /// The instance index.
        instance: usize,
        /// Instances in the suite file (not its header's count).
        count: usize,
    },
    /// Instances of the suite (or of the requested subset) without an episode: failures.
    #[error(
        "{} of {expected} instances have no episode: {} (each counts as a failure; \
         --instances validates a subset)",
        .instances.len(), index_list(.instances)
    )]
    MissingEpisodes {
        /// The instances without an episode.
        instances: Vec<usize>,
        /// Instances that should have one.
        expected: usize,
    },
    /// An instance appears more than once.
    #[error("instance {instance} appears more than once")]
    DuplicateEpisode {
        /// The instance.
        instance: usize,
    },
    /// Not one path per UAV.
    #[error("instance {instance}: {got} paths for {expected} UAVs")]
    UavCount {
        /// The instance.
        instance: usize,
        /// UAVs in the instance.
        expected: usize,
        /// Paths in the episode.
        got: usize,
    },
    /// A UAV without any position.
    #[error("instance {instance}: UAV {uav} has an empty path")]
    EmptyPath {
        /// The instance.
        instance: usize,
        /// The UAV.
        uav: usize,
    },
    /// A path that does not begin at its UAV's start.
    #[error("instance {instance}: UAV {uav} starts at {}, not at its start {}", show(*.got), show(*.expected))]
    WrongStart {
        /// The instance.
        instance: usize,
        /// The UAV.
        uav: usize,
        /// The scenario's start.
        expected: [i32; 3],
        /// The path's first position.
        got: [i32; 3],
    },
    /// A position outside the grid that no single move from inside the grid leads to (a move
    /// off the grid is an out-of-grid collision; a path cannot go on out there).
    #[error("instance {instance}: UAV {uav} is off the grid at step {t}: {} is outside {}", show(*.pos), .dims)]
    OffGrid {
        /// The instance.
        instance: usize,
        /// The UAV.
        uav: usize,
        /// The step.
        t: usize,
        /// The position.
        pos: [i32; 3],
        /// The grid, `NXxNYxNZ`.
        dims: String,
    },
    /// A step `t - 1 → t` that is not one of the seven actions.
    #[error(
        "instance {instance}: UAV {uav} jumps {voxels} voxels at step {t}, from {} to {} \
         (an action moves one voxel along one axis, or waits)",
        show(*.from), show(*.to)
    )]
    IllegalMove {
        /// The instance.
        instance: usize,
        /// The UAV.
        uav: usize,
        /// Time of the position after the jump.
        t: usize,
        /// Position at `t - 1`.
        from: [i32; 3],
        /// Position at `t`.
        to: [i32; 3],
        /// Manhattan length of the jump.
        voxels: i32,
    },
    /// A UAV moves away from its target after reaching it.
    #[error("instance {instance}: UAV {uav} leaves its target at step {t} after reaching it")]
    LeftTarget {
        /// The instance.
        instance: usize,
        /// The UAV.
        uav: usize,
        /// First time it is elsewhere again.
        t: usize,
    },
    /// More steps than the episode limit.
    #[error("instance {instance}: {steps} steps, more than the limit {limit}")]
    StepLimit {
        /// The instance.
        instance: usize,
        /// The episode's steps.
        steps: usize,
        /// The limit.
        limit: usize,
    },
    /// The claimed outcome is not what the paths give (a claimed collision that the positions
    /// do not show included).
    #[error(
        "instance {instance}: claimed outcome {}, the paths give {}{}",
        outcome_name(*.claimed), outcome_name(*.actual), collision_note(.claimed, .collision)
    )]
    OutcomeMismatch {
        /// The instance.
        instance: usize,
        /// What the file says.
        claimed: Outcome,
        /// What the validator recomputes.
        actual: Outcome,
        /// The first collision of the paths, when they give one.
        collision: Option<CollisionEvent>,
    },
    /// Not a success although success is required.
    #[error("instance {instance}: outcome {} where success is required{}", outcome_name(*.actual), collision_note(.actual, .collision))]
    NotSolved {
        /// The instance.
        instance: usize,
        /// The recomputed outcome.
        actual: Outcome,
        /// The first collision of the paths, when they give one.
        collision: Option<CollisionEvent>,
    },
    /// A claimed metric differs from the recomputed one by more than the tolerance.
    #[error("instance {instance}: claimed {metric} = {claimed}, recomputed {actual}")]
    MetricMismatch {
        /// The instance.
        instance: usize,
        /// Which metric (`steps`, `path_lengths[i]`, `min_obstacle_dist`, `min_uav_dist`).
        metric: String,
        /// What the file says.
        claimed: f64,
        /// What the validator recomputes.
        actual: f64,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_and_collisions_print_as_one_line() {
        assert_eq!(index_list(&[1, 3, 4, 5, 9]), "1, 3-5, 9");
        assert_eq!(index_list(&[]), "");
        let paths = vec![
            vec![Pos::new(0, 0, 0), Pos::new(1, 0, 0)],
            vec![Pos::new(2, 0, 0), Pos::new(1, 0, 0)],
        ];
        let c = Collision {
            kind: CollisionKind::SameVoxel,
            uav: 0,
            other: Some(1),
            t: 1,
        };
        let e = CollisionEvent::new(&c, &paths);
        assert_eq!(
            e.to_string(),
            "vertex collision of UAVs 0 and 1 at step 1 in [1, 0, 0]"
        );
        let v = Violation::OutcomeMismatch {
            instance: 4,
            claimed: Outcome::Success,
            actual: Outcome::Collision,
            collision: Some(e),
        };
        assert_eq!(
            v.to_string(),
            "instance 4: claimed outcome success, the paths give collision: vertex collision \
             of UAVs 0 and 1 at step 1 in [1, 0, 0]"
        );
        let json = serde_json::to_value(&v).unwrap();
        assert_eq!(json["kind"], "outcome_mismatch");
        assert_eq!(json["collision"]["kind"], "vertex");
        assert_eq!(json["collision"]["uavs"], serde_json::json!([0, 1]));
        assert_eq!(json["collision"]["t"], 1);
    }
}
