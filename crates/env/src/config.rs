//! The typed configuration of the environment: one source of truth for every number of the
//! POMDP (episode limits, perception, collision rules, prior, reward, training-map pool). Every
//! struct is `#[serde(default)]`, so an experiment TOML overrides only the fields it names, and
//! unknown fields are errors (a typo must not silently fall back to a default).

use serde::{Deserialize, Serialize};

use crate::error::EnvError;
use crate::world::WorldConfig;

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
    /// When true `avail` masks moves into obstacles or off the grid (default false: the agents
    /// must learn it from the clearance features, as in the paper).
    pub mask_blocked_moves: bool,
    /// Training maps: size of the cached pool of instances (see `batch.rs`; default 128).
    pub train_pool_size: usize,
    /// Training maps: one pool slot is replaced by a fresh instance every this many
    /// environment steps, summed over the batch (default 400: each instance serves about 400
    /// env steps, i.e. ~8 episodes of 50 steps). Counting steps, not resets, bounds the cost of
    /// fresh instances per step (a fresh 40³ instance costs milliseconds, docs/perf/env.md)
    /// even when a random early policy ends episodes within a few steps.
    pub train_pool_refresh_steps: usize,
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
            mask_blocked_moves: false,
            train_pool_size: 128,
            train_pool_refresh_steps: 400,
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

    /// Checks every field.
    pub fn validate(&self) -> Result<(), EnvError> {
        self.world.map.validate()?;
        self.world.scenario.validate()?;
        if self.max_steps == 0 {
            return Err(EnvError::config("max_steps", "must be >= 1"));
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
        self.reward.validate()?;
        if self.train_pool_size == 0 {
            return Err(EnvError::config("train_pool_size", "must be >= 1"));
        }
        if self.train_pool_refresh_steps == 0 {
            return Err(EnvError::config("train_pool_refresh_steps", "must be >= 1"));
        }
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
}

impl Default for PriorConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            k: 8,
        }
    }
}

/// How the shaping potential Φ aggregates the UAVs' distances to their targets d_i
/// (TOML: `shaping_aggregate = "mean"` or `"sum"`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShapingAggregate {
    /// Φ = −d_g = −(1/N)·Σ_i d_i, the paper's team-average distance (default). A UAV's own
    /// progress of one voxel moves Φ by only 1/N.
    #[default]
    Mean,
    /// Φ = −Σ_i d_i: every UAV's own progress is paid in full, whatever N (equal to `mean` for
    /// N = 1). Still potential-based, so the optimal policy is unchanged; it only restores the
    /// per-UAV size of the dense signal, which the mean divides by N (docs/ENV.md, "Reward").
    Sum,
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
    /// paper; default) or `sum` (Φ = −Σ_i d_i, each UAV's progress paid in full).
    pub shaping_aggregate: ShapingAggregate,
    /// Coefficient of the soft obstacle penalty ρ_o (default 0.5).
    pub obstacle_penalty: f32,
    /// Coefficient of the soft inter-UAV penalty ρ_u (default 0.5).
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
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            gamma: 0.99,
            shaping_scale: 1.0,
            shaping_aggregate: ShapingAggregate::Mean,
            obstacle_penalty: 0.5,
            uav_penalty: 0.5,
            safety_margin: 2.0,
            arrival_bonus: 2.0,
            success_bonus: 10.0,
            collision_penalty: 5.0,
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
        assert!(c.terminate_on_collision && c.prior.enabled && !c.mask_blocked_moves);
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
            ShapingAggregate::Mean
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
    }
}
