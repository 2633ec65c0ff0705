//! The typed configuration of the environment: one source of truth for every number of the
//! POMDP (episode limits, perception, collision rules, prior, reward, training-map pool). Every
//! struct is `#[serde(default)]`, so an experiment TOML overrides only the fields it names, and
//! unknown fields are errors (a typo must not silently fall back to a default).

use serde::{Deserialize, Serialize};

use crate::error::EnvError;
use crate::world::{WorldConfig, WorldMix};

/// The environment configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvConfig {
    /// The world instances are drawn from (map, scenario, reference-path A*).
    pub world: WorldConfig,
    /// Table 1: max episode length, 200 steps (truncation, not a terminal state).
    pub max_steps: usize,
    /// Section 4: perception radius r_o = 3 voxels (visibility of other UAVs, prior segment Ω,
    /// clearance rays, cap of distance features).
    pub perception_radius: f32,
    /// Section 4: minimum safety distance d_min = 1 voxel (the collision rule; 1 = same voxel).
    pub d_min: f32,
    /// A collision ends the episode (default true: a collision is a mission failure). When false
    /// the colliding moves are cancelled and the episode goes on, but can no longer succeed.
    pub terminate_on_collision: bool,
    /// Flight-distance limit d_Lmax per UAV in voxels (None: no limit). Exceeding it truncates.
    pub d_lmax: Option<f32>,
    /// The A* prior (PGL-QMIX) or its removal (No-Prior).
    pub prior: PriorConfig,
    /// Reward coefficients.
    pub reward: RewardConfig,
    /// When true (default, ours) `avail` masks moves into obstacles or off the grid, as SMAC
    /// masks moves into unpathable terrain; the paper does not say. False: the agents must learn
    /// it from the clearance features, and a blocked move is a collision.
    pub mask_blocked_moves: bool,
    /// Write the straight-line target offset and distance features of the observation (ours;
    /// default true). False leaves those four floats zero (same layout): the agent still has
    /// its own and its target's positions (the paper's observation) and the prior, but no
    /// ready-made straight-line direction, which competes with the prior where the path
    /// detours (docs/ENV.md, "Observation").
    pub target_offset: bool,
    /// Other UAVs in the observation (ours; default absent = the paper's layout). Absent: one
    /// 5-float slot per other UAV in index order, 5·(N−1) floats, so the observation depends
    /// on N. `neighbours = K`: K slots holding the K nearest visible UAVs, nearest first (ties:
    /// lower index), zeros beyond, 5·K floats for any N. With `agent_id = false` as well, one
    /// policy then runs on suites with another number of UAVs (docs/ENV.md, "Traffic").
    pub neighbours: Option<usize>,
    /// Each other-UAV slot also says what that UAV is doing (ours; default false = the paper's
    /// 5-float slot): 4 more floats, its arrival flag (a UAV parked on its target stays there)
    /// and its intended move, the unit step towards the first node ahead on its current
    /// reference path (zeros once arrived), as broadcast by a neighbour within r_o. Needs the
    /// prior (the reference paths). docs/ENV.md, "Observation".
    pub neighbour_intent: bool,
    /// A UAV parked on its target counts as an obstacle for the others (ours; default false =
    /// the paper's rules, where it is a UAV to collide with like any other). With
    /// `mask_blocked_moves` the moves into its voxel are masked; with the prior, a reference
    /// path that crosses its voxel ahead of its UAV is re-planned around it by A* when it
    /// parks, and so is every later re-plan while it stays (where no path avoids the parked
    /// UAVs, the re-plan of [`PriorConfig::replan_by`]). It stays a collision to fly into it.
    /// docs/ENV.md, "Parked UAVs".
    pub parked_as_obstacles: bool,
    /// Right of way between UAVs (ours; default false = the paper's free choice of moves): a
    /// flying UAV's move is masked when another UAV occupies the voxel it leads to, or when a
    /// flying UAV of lower index is next to that voxel (and so could enter it in the same
    /// step). The rule is local: it reads only the UAVs within two voxels. With `d_min <= 1`
    /// and `mask_blocked_moves` no two UAVs can then meet in a voxel or swap, so episodes end
    /// in success or timeout; the collision rules themselves do not change. docs/ENV.md,
    /// "Right of way".
    pub right_of_way: bool,
    /// Tell each flying UAV, without masking anything, which of its six moves the rule of
    /// `right_of_way` would forbid (ours; default true; false up to commit ce3b17b and in the
    /// paper's observation): 6 more observation floats, 1 where another UAV
    /// is in the voxel the move leads to or a flying UAV of lower index is next to it. The
    /// policy may still take such a move (and collide); it learns whether to give way.
    /// docs/ENV.md, "Right of way".
    pub give_way_hint: bool,
    /// Write the one-hot of the UAV's own index (default true: N floats, the paper's QMIX
    /// agent input). False leaves it out (0 floats), for an observation that does not depend
    /// on N.
    pub agent_id: bool,
    /// Training maps: size of the cached pool of instances (see `batch.rs`; default 128).
    pub train_pool_size: usize,
    /// Training maps: one pool slot is replaced by a fresh instance every this many
    /// environment steps, summed over the batch (default 400: each instance serves about 400
    /// env steps, i.e. ~8 episodes of 50 steps). Counting steps, not resets, bounds the cost of
    /// fresh instances per step (a fresh 40³ instance costs milliseconds, docs/perf/env.md)
    /// even when a random early policy ends episodes within a few steps.
    pub train_pool_refresh_steps: usize,
    /// Training maps from several world families (ours; default empty = the world alone, as
    /// the paper trains): `train_mix.placements`, `.densities` and `.kinds` are drawn per
    /// training instance (see `WorldMix`). The evaluation suite keeps the world's family.
    pub train_mix: WorldMix,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            world: WorldConfig::default(),
            max_steps: 200,
            perception_radius: 3.0,
            d_min: 1.0,
            terminate_on_collision: true,
            d_lmax: None,
            prior: PriorConfig::default(),
            reward: RewardConfig::default(),
            mask_blocked_moves: true,
            target_offset: true,
            neighbours: None,
            neighbour_intent: false,
            parked_as_obstacles: false,
            right_of_way: false,
            give_way_hint: true,
            agent_id: true,
            train_pool_size: 128,
            train_pool_refresh_steps: 400,
            train_mix: WorldMix::default(),
        }
    }
}

impl EnvConfig {
    /// The default configuration on a cube of side `n`.
    pub fn cube(n: usize) -> Self {
        Self {
            world: WorldConfig::cube(n),
            ..Self::default()
        }
    }

    /// Whether the observation (and so an agent network trained on it) is the same for any
    /// number of UAVs: K-nearest neighbour slots and no agent id.
    pub fn obs_independent_of_n(&self) -> bool {
        self.neighbours.is_some() && !self.agent_id
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), EnvError> {
        self.world.map.validate()?;
        self.world.scenario.validate()?;
        if self.max_steps == 0 {
            return Err(EnvError::config("max_steps", "must be >= 1, got 0"));
        }
        if !(self.perception_radius >= 1.0 && self.perception_radius.is_finite()) {
            return Err(EnvError::config(
                "perception_radius",
                format!("must be >= 1 voxel, got {}", self.perception_radius),
            ));
        }
        if !(self.d_min > 0.0 && self.d_min.is_finite()) {
            return Err(EnvError::config(
                "d_min",
                format!("must be positive, got {}", self.d_min),
            ));
        }
        if self.world.scenario.d_min < self.d_min {
            return Err(EnvError::config(
                "world.scenario.d_min",
                format!("placement spacing {} is below the collision distance d_min {}: start states would collide", self.world.scenario.d_min, self.d_min),
            ));
        }
        if let Some(l) = self.d_lmax {
            if l.is_nan() || l <= 0.0 {
                return Err(EnvError::config(
                    "d_lmax",
                    format!("must be positive, got {l}"),
                ));
            }
        }
        if self.prior.enabled && self.prior.k == 0 {
            return Err(EnvError::config(
                "prior.k",
                "must be >= 1 when the prior is enabled",
            ));
        }
        let replans =
            self.prior.enabled && (self.prior.replan_when_lost || self.prior.replan_off_path);
        if replans
            && self.prior.replan_by == ReplanBy::Field
            && self.world.astar.clearance_weight > 0.0
        {
            return Err(EnvError::config(
                "prior.replan_by",
                format!(
                    "\"field\" re-plans plain shortest paths, but world.astar.clearance_weight is {}: set replan_by = \"astar\" to re-plan with the clearance cost",
                    self.world.astar.clearance_weight
                ),
            ));
        }
        if self.neighbours == Some(0) {
            return Err(EnvError::config(
                "neighbours",
                "must be >= 1 (leave it out for one slot per other UAV, the paper's layout)",
            ));
        }
        if self.neighbour_intent && !self.prior.enabled {
            return Err(EnvError::config(
                "neighbour_intent",
                "needs prior.enabled = true: the intended moves come from the reference paths",
            ));
        }
        if self.right_of_way && self.d_min > 1.0 {
            return Err(EnvError::config(
                "right_of_way",
                format!(
                    "keeps UAVs out of each other's voxels, which is the collision rule only for d_min <= 1; got d_min {}",
                    self.d_min
                ),
            ));
        }
        self.reward.validate()?;
        if self.train_pool_size == 0 {
            return Err(EnvError::config("train_pool_size", "must be >= 1, got 0"));
        }
        if self.train_pool_refresh_steps == 0 {
            return Err(EnvError::config(
                "train_pool_refresh_steps",
                "must be >= 1, got 0",
            ));
        }
        self.train_mix.validate(&self.world)?;
        Ok(())
    }
}

/// The A* prior of PGL-QMIX (Section 3: visible segment Ω and scores ω).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PriorConfig {
    /// Include the prior in the observation (false = the No-Prior ablation; obs_dim shrinks).
    pub enabled: bool,
    /// Number of reference nodes K in the prior vector (default 8: a path crossing the r_o = 3
    /// ball ahead of the UAV has at most ~7 nodes in practice; the rest is zero-padded).
    pub k: usize,
    /// Re-plan a lost reference path (default true; ours, not the paper's). When after a step a flying UAV
    /// has no node of its reference path within r_o, its path is re-planned from its
    /// current voxel to its target ([`PriorConfig::replan_by`]), so the prior is
    /// never empty. False keeps the paper's fixed offline paths: a UAV that strays from its
    /// path sees an empty Ω until it finds the path again. Implied by `replan_off_path` (a lost
    /// UAV is off its path), so it only matters when that is false.
    pub replan_when_lost: bool,
    /// Re-plan whenever a flying UAV steps onto a voxel that is not on its reference path
    /// (default true; ours, a superset of `replan_when_lost`). The nearest node of an old path
    /// can lie behind an obstacle or back where the UAV came from, so after a deviation the
    /// prior (and its move hint) pointed at a move that costs geodesic progress; re-planned
    /// from the UAV's voxel, the first node ahead is always the next move of a shortest safe
    /// route (docs/ENV.md, "Prior").
    pub replan_off_path: bool,
    /// Add the prior's next move to the observation (default true; ours): a one-hot over the six moves of
    /// the move towards the first visible reference node, before the K entries (obs_dim + 6).
    /// The entries hold the same information as offsets; the hint lays it out per action, like
    /// the clearance rays, so that a Q head reads it directly (docs/ENV.md, "Prior").
    pub move_hint: bool,
    /// How a reference path is re-planned (TOML `replan_by = "field"` or `"astar"`; ours).
    /// Both give a shortest path from the UAV's voxel to its target; they differ only in which
    /// of several equally short paths they pick.
    pub replan_by: ReplanBy,
}

/// The search that re-plans a reference path ([`PriorConfig::replan_by`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReplanBy {
    /// Walk down the target's BFS distance field, which every instance already holds
    /// (default): O(path length), and the path A* returns with that exact heuristic and its tie
    /// rule (`crate::descent`). Needs plain shortest paths: `world.astar.clearance_weight = 0`.
    #[default]
    Field,
    /// A* with the offline paths' options (Manhattan heuristic), the re-planning up to
    /// commit 23a846f; it may pick another equally short path.
    Astar,
}

impl Default for PriorConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            k: 8,
            replan_when_lost: true,
            replan_off_path: true,
            move_hint: true,
            replan_by: ReplanBy::Field,
        }
    }
}

/// How the shaping potential Φ aggregates the UAVs' distances to their targets d_i
/// (TOML: `shaping_aggregate = "mean"` or `"sum"`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShapingAggregate {
    /// Φ = −d_g = −(1/N)·Σ_i d_i, the paper's team-average distance. A UAV's own progress of
    /// one voxel moves Φ by only 1/N.
    Mean,
    /// Φ = −Σ_i d_i (default, ours): every UAV's own progress is paid in full, whatever N
    /// (equal to `mean` for N = 1). Still potential-based, so the optimal policy is unchanged;
    /// it only restores the per-UAV size of the dense signal, which the mean divides by N
    /// (docs/ENV.md, "Reward").
    #[default]
    Sum,
}

/// Which distance d_i to the target the shaping potential Φ reads
/// (TOML: `shaping_distance = "euclidean"` or `"geodesic"`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShapingDistance {
    /// The straight-line distance ‖p_i − TA_i‖ (the paper's d_i^g). Behind an obstacle it has
    /// local minima: the shaping pays a UAV for pressing against the obstacle face nearest its
    /// target, and charges it for every move of a detour.
    Euclidean,
    /// The number of 6-connected moves through free space to the target (default, ours;
    /// breadth-first distance field of the instance). No local minima: every move along a
    /// shortest route, the A* reference path included, pays exactly one voxel of progress.
    #[default]
    Geodesic,
}

/// Reward coefficients. The team reward of a step is
/// `shaping_scale·(γΦ(s') − Φ(s)) − obstacle_penalty·ρ_o − uav_penalty·ρ_u
///  + arrival_bonus·(#UAVs arriving) + success_bonus·[all arrived] − collision_penalty·[collision]`,
/// with Φ set by `shaping_aggregate`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// Table 1: discount factor γ = 0.99; must equal the learner's γ for the shaping to be
    /// potential-based (policy invariant).
    pub gamma: f32,
    /// Scale of F = γΦ(s') − Φ(s) (distances in voxels).
    pub shaping_scale: f32,
    /// How Φ aggregates the per-UAV distances: `mean` (Φ = −d_g, team-average distance, the
    /// paper) or `sum` (Φ = −Σ_i d_i, each UAV's progress paid in full; default).
    pub shaping_aggregate: ShapingAggregate,
    /// Which distance d_i Φ reads: `euclidean` (the paper) or `geodesic` (moves through free
    /// space; default). See [`ShapingDistance`].
    pub shaping_distance: ShapingDistance,
    /// Coefficient of the soft obstacle penalty ρ_o (default 0.1). It must stay below the
    /// value of flying on (about (1 − γ) times the bonuses ahead, ≈ 0.1–0.2): at 0.5 a UAV
    /// whose route hugs an obstacle or the ground earned more by hovering in the open
    /// (docs/LEARN.md, "What made it learn").
    pub obstacle_penalty: f32,
    /// Coefficient of the soft inter-UAV penalty ρ_u (default 0.1, as `obstacle_penalty`).
    pub uav_penalty: f32,
    /// Margin of the soft penalties, in voxels (default 2). The paper normalises by d_min, but
    /// with d_min = 1 every legal voxel has distance >= 1 and ρ would always be 0; this margin
    /// makes ρ = [(m − d)/m]_+ penalise flying next to obstacles or UAVs (ρ = 0.5 at distance 1).
    pub safety_margin: f32,
    /// Bonus per UAV on the step it reaches its target (default 2).
    pub arrival_bonus: f32,
    /// Team bonus on the step the last UAV arrives without any collision (default 10).
    pub success_bonus: f32,
    /// Penalty on a step with a collision (default 5): a mission failure must cost more than
    /// the shaping it cuts short.
    pub collision_penalty: f32,
    /// Cost per UAV and step while it has not arrived, hovering included (ours; default 0 =
    /// the paper's reward). The paper's objective is the total flight length; under a
    /// potential-based shaping with γ = 0.99 waiting a step costs only about 1% of the value
    /// ahead, so a Q network barely separates "fly on" from "wait". This cost makes every
    /// step of delay cost the same, whatever the value ahead.
    pub step_penalty: f32,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            gamma: 0.99,
            shaping_scale: 1.0,
            shaping_aggregate: ShapingAggregate::Sum,
            shaping_distance: ShapingDistance::Geodesic,
            obstacle_penalty: 0.1,
            uav_penalty: 0.1,
            safety_margin: 2.0,
            arrival_bonus: 2.0,
            success_bonus: 10.0,
            collision_penalty: 5.0,
            step_penalty: 0.0,
        }
    }
}

impl RewardConfig {
    /// Checks every coefficient.
    pub fn validate(&self) -> Result<(), EnvError> {
        if !(0.0..=1.0).contains(&self.gamma) {
            return Err(EnvError::config(
                "reward.gamma",
                format!("must be in [0, 1], got {}", self.gamma),
            ));
        }
        if self.safety_margin.is_nan() || self.safety_margin <= 0.0 {
            return Err(EnvError::config(
                "reward.safety_margin",
                format!("must be positive, got {}", self.safety_margin),
            ));
        }
        let coeffs = [
            ("reward.shaping_scale", self.shaping_scale),
            ("reward.obstacle_penalty", self.obstacle_penalty),
            ("reward.uav_penalty", self.uav_penalty),
            ("reward.arrival_bonus", self.arrival_bonus),
            ("reward.success_bonus", self.success_bonus),
            ("reward.collision_penalty", self.collision_penalty),
            ("reward.step_penalty", self.step_penalty),
        ];
        for (field, v) in coeffs {
            if !v.is_finite() {
                return Err(EnvError::config(field, format!("must be finite, got {v}")));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_defaults_are_pinned() {
        let c = EnvConfig::default();
        assert_eq!(c.max_steps, 200);
        assert_eq!(c.perception_radius, 3.0);
        assert_eq!(c.d_min, 1.0);
        assert_eq!(c.reward.gamma, 0.99);
        assert_eq!(c.world.scenario.n_uavs, 4);
        assert_eq!(c.world.map.dims, crate::Dims::cube(20));
        assert!(c.terminate_on_collision && c.prior.enabled);
        // Our additions to the paper's setup (docs/ENV.md, docs/LEARN.md "What made it learn").
        assert!(c.mask_blocked_moves && c.prior.replan_when_lost && c.prior.move_hint);
        assert!(c.prior.replan_off_path);
        assert_eq!(c.reward.shaping_aggregate, ShapingAggregate::Sum);
        assert_eq!(c.reward.shaping_distance, ShapingDistance::Geodesic);
        assert_eq!(c.reward.step_penalty, 0.0);
        c.validate().unwrap();
    }

    #[test]
    fn partial_json_overrides_and_typos_fail() {
        let c: EnvConfig =
            serde_json::from_str(r#"{"max_steps": 50, "reward": {"gamma": 0.9}}"#).unwrap();
        assert_eq!(c.max_steps, 50);
        assert_eq!(c.reward.gamma, 0.9);
        assert_eq!(c.reward.success_bonus, 10.0);
        assert!(serde_json::from_str::<EnvConfig>(r#"{"max_step": 50}"#).is_err());
    }

    #[test]
    fn shaping_aggregate_is_a_lowercase_string() {
        assert_eq!(
            RewardConfig::default().shaping_aggregate,
            ShapingAggregate::Sum
        );
        let c: RewardConfig = serde_json::from_str(r#"{"shaping_aggregate": "sum"}"#).unwrap();
        assert_eq!(c.shaping_aggregate, ShapingAggregate::Sum);
        assert_eq!(c.shaping_scale, 1.0);
        let c: RewardConfig = serde_json::from_str(r#"{"shaping_aggregate": "mean"}"#).unwrap();
        assert_eq!(c.shaping_aggregate, ShapingAggregate::Mean);
        for bad in [
            r#"{"shaping_aggregate": "Sum"}"#,
            r#"{"shaping_aggregate": "max"}"#,
        ] {
            assert!(serde_json::from_str::<RewardConfig>(bad).is_err(), "{bad}");
        }
        let s = serde_json::to_string(&ShapingAggregate::Sum).unwrap();
        assert_eq!(s, r#""sum""#);
    }

    #[test]
    fn bad_values_are_errors() {
        let mut c = EnvConfig::default();
        c.prior.k = 0;
        assert!(c.validate().is_err());
        let mut c = EnvConfig::default();
        c.world.map.density = 1.0;
        assert!(c.validate().is_err());
        let c = EnvConfig {
            d_min: 2.0,
            ..EnvConfig::default()
        };
        assert!(c.validate().is_err());
        // Right of way keeps UAVs out of each other's voxels: the collision rule only for
        // d_min <= 1 (placement spaced for d_min 1.5, so that only this check fails).
        let mut c = EnvConfig {
            d_min: 1.5,
            right_of_way: true,
            ..EnvConfig::default()
        };
        c.world.scenario.d_min = 2.0;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("right_of_way") && e.contains("1.5"), "{e}");
        c.right_of_way = false;
        c.validate().unwrap();
    }
}
