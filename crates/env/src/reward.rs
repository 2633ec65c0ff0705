//! The team reward of one step, term by term (the paper's Section 3 plus an explicit collision
//! term). The environment computes the inputs; this file holds the formulas so they can be
//! tested in isolation. See [`crate::config::RewardConfig`] for the coefficients.

use crate::config::RewardConfig;

/// Number of reward terms ([`RewardTerms::as_array`] order).
pub const N_TERMS: usize = 6;
/// Names of the terms in [`RewardTerms::as_array`] order.
pub const TERM_NAMES: [&str; N_TERMS] = [
    "shaping",
    "obstacle",
    "uav",
    "arrival",
    "success",
    "collision",
];

/// Each term of a step's reward, already multiplied by its coefficient and signed: the reward
/// is their sum.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RewardTerms {
    /// `shaping_scale · (γ Φ(s') − Φ(s))`, Φ = −d_g.
    pub shaping: f32,
    /// `−obstacle_penalty · ρ_o`.
    pub obstacle: f32,
    /// `−uav_penalty · ρ_u`.
    pub uav: f32,
    /// `arrival_bonus · (UAVs arriving this step)`.
    pub arrival: f32,
    /// `success_bonus` on the step the mission succeeds.
    pub success: f32,
    /// `−collision_penalty` on a step with a collision.
    pub collision: f32,
}

impl RewardTerms {
    /// The step's reward: the sum of the terms.
    pub fn total(&self) -> f32 {
        self.as_array().iter().sum()
    }

    /// The terms in [`TERM_NAMES`] order.
    pub fn as_array(&self) -> [f32; N_TERMS] {
        [
            self.shaping,
            self.obstacle,
            self.uav,
            self.arrival,
            self.success,
            self.collision,
        ]
    }
}

/// The soft violation `[(m − d) / m]_+` of the paper, with margin `m`.
#[inline]
pub fn soft_violation(d: f32, margin: f32) -> f32 {
    ((margin - d) / margin).max(0.0)
}

/// Inputs of one step's reward.
#[derive(Clone, Copy, Debug)]
pub struct StepMeasures {
    /// Team-average distance to targets before and after the step (d_g(t), d_g(t+1)).
    pub d_g_before: f32,
    /// See `d_g_before`.
    pub d_g_after: f32,
    /// Smallest distance to an obstacle over the UAVs still flying after the step
    /// (`f32::INFINITY` when none is flying).
    pub min_obstacle_dist: f32,
    /// Smallest distance between two UAVs, over pairs where at least one is still flying.
    pub min_uav_dist: f32,
    /// UAVs arriving at their targets in this step.
    pub arrivals: usize,
    /// The last UAV arrived in this step and no collision ever happened.
    pub success: bool,
    /// A collision happened in this step.
    pub collision: bool,
}

/// The reward terms of one step.
pub fn reward_terms(cfg: &RewardConfig, m: &StepMeasures) -> RewardTerms {
    let phi_before = -m.d_g_before;
    let phi_after = -m.d_g_after;
    RewardTerms {
        shaping: cfg.shaping_scale * (cfg.gamma * phi_after - phi_before),
        obstacle: -cfg.obstacle_penalty * soft_violation(m.min_obstacle_dist, cfg.safety_margin),
        uav: -cfg.uav_penalty * soft_violation(m.min_uav_dist, cfg.safety_margin),
        arrival: cfg.arrival_bonus * m.arrivals as f32,
        success: if m.success { cfg.success_bonus } else { 0.0 },
        collision: if m.collision {
            -cfg.collision_penalty
        } else {
            0.0
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quiet(before: f32, after: f32) -> StepMeasures {
        StepMeasures {
            d_g_before: before,
            d_g_after: after,
            min_obstacle_dist: 10.0,
            min_uav_dist: 10.0,
            arrivals: 0,
            success: false,
            collision: false,
        }
    }

    #[test]
    fn shaping_telescopes() {
        // Σ_t γ^t F_t = γ^T Φ(s_T) − Φ(s_0) for any trajectory of potentials.
        let cfg = RewardConfig::default();
        let d = [9.0f32, 8.5, 8.5, 9.0, 7.0, 3.25, 0.0];
        let mut disc = 0.0f64;
        for t in 0..d.len() - 1 {
            let r = reward_terms(&cfg, &quiet(d[t], d[t + 1])).total() as f64;
            disc += (cfg.gamma as f64).powi(t as i32) * r;
        }
        let n = (d.len() - 1) as i32;
        let expect = (cfg.gamma as f64).powi(n) * -(d[n as usize] as f64) + d[0] as f64;
        assert!((disc - expect).abs() < 1e-4, "{disc} vs {expect}");
    }

    #[test]
    fn penalties_and_bonuses() {
        let cfg = RewardConfig::default();
        assert_eq!(soft_violation(1.0, 2.0), 0.5);
        assert_eq!(soft_violation(3.0, 2.0), 0.0);
        assert_eq!(soft_violation(0.0, 2.0), 1.0);
        let m = StepMeasures {
            min_obstacle_dist: 1.0,
            min_uav_dist: 0.0,
            arrivals: 2,
            success: true,
            collision: true,
            ..quiet(1.0, 1.0)
        };
        let t = reward_terms(&cfg, &m);
        assert_eq!(t.obstacle, -0.25);
        assert_eq!(t.uav, -0.5);
        assert_eq!(t.arrival, 4.0);
        assert_eq!(t.success, 10.0);
        assert_eq!(t.collision, -5.0);
        assert!((t.shaping - (1.0 - 0.99)).abs() < 1e-6);
        assert!((t.total() - t.as_array().iter().sum::<f32>()).abs() < 1e-6);
    }
}
