//! The team reward of one step, term by term (the paper's Section 3 plus an explicit collision
//! term). The environment computes the inputs; this file holds the formulas so they can be
//! tested in isolation. See [`crate::config::RewardConfig`] for the coefficients.

use crate::config::{RewardConfig, ShapingAggregate};

/// Number of reward terms ([`RewardTerms::as_array`] order).
pub const N_TERMS: usize = 7;
/// Names of the terms in [`RewardTerms::as_array`] order.
pub const TERM_NAMES: [&str; N_TERMS] = [
    "shaping",
    "obstacle",
    "uav",
    "arrival",
    "success",
    "collision",
    "time",
];

/// Each term of a step's reward, already multiplied by its coefficient and signed: the reward
/// is their sum.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RewardTerms {
    /// `shaping_scale · (γ Φ(s') − Φ(s))`, Φ = −d_g (`mean`) or Φ = −N·d_g = −Σ_i d_i (`sum`);
    /// see [`potential`].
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
    /// `−step_penalty · (UAVs still flying during the step)`.
    pub time: f32,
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
            self.time,
        ]
    }
}

/// The soft violation `[(m − d) / m]_+` of the paper, with margin `m`.
#[inline]
pub fn soft_violation(d: f32, margin: f32) -> f32 {
    ((margin - d) / margin).max(0.0)
}

/// The shaping potential Φ of a state whose team-average distance to targets is `d_g`, for a
/// team of `n_uavs` UAVs: `−d_g` under [`ShapingAggregate::Mean`] (the paper), `−n_uavs · d_g`
/// = `−Σ_i d_i` under [`ShapingAggregate::Sum`].
#[inline]
pub fn potential(aggregate: ShapingAggregate, d_g: f32, n_uavs: usize) -> f32 {
    match aggregate {
        ShapingAggregate::Mean => -d_g,
        ShapingAggregate::Sum => -(n_uavs as f32) * d_g,
    }
}

/// Inputs of one step's reward.
#[derive(Clone, Copy, Debug)]
pub struct StepMeasures {
    /// Team-average distance to targets before and after the step (d_g(t), d_g(t+1)).
    pub d_g_before: f32,
    /// See `d_g_before`.
    pub d_g_after: f32,
    /// Number of UAVs N in the team (all of them, arrived or not): the factor between the mean
    /// and the sum potential.
    pub n_uavs: usize,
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
    /// UAVs that had not arrived before this step (the ones that flew or hovered in it).
    pub flying: usize,
}

/// The reward terms of one step.
pub fn reward_terms(cfg: &RewardConfig, m: &StepMeasures) -> RewardTerms {
    let phi_before = potential(cfg.shaping_aggregate, m.d_g_before, m.n_uavs);
    let phi_after = potential(cfg.shaping_aggregate, m.d_g_after, m.n_uavs);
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
        time: -cfg.step_penalty * m.flying as f32,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quiet(before: f32, after: f32) -> StepMeasures {
        StepMeasures {
            d_g_before: before,
            d_g_after: after,
            n_uavs: 1,
            min_obstacle_dist: 10.0,
            min_uav_dist: 10.0,
            arrivals: 0,
            success: false,
            collision: false,
            flying: 1,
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
        assert_eq!(t.obstacle, -0.05);
        assert_eq!(t.uav, -0.1);
        assert_eq!(t.arrival, 4.0);
        assert_eq!(t.success, 10.0);
        assert_eq!(t.collision, -5.0);
        assert_eq!(t.time, 0.0);
        assert!((t.shaping - (1.0 - 0.99)).abs() < 1e-6);
        let timed = RewardConfig {
            step_penalty: 0.25,
            ..RewardConfig::default()
        };
        let m = StepMeasures { flying: 3, ..m };
        assert_eq!(reward_terms(&timed, &m).time, -0.75);
        assert!((t.total() - t.as_array().iter().sum::<f32>()).abs() < 1e-6);
    }

    /// Discounted sum of the shaping terms along a trajectory of team-average distances.
    fn discounted_shaping(cfg: &RewardConfig, d: &[f32], n_uavs: usize) -> f64 {
        (0..d.len() - 1)
            .map(|t| {
                let m = StepMeasures {
                    n_uavs,
                    ..quiet(d[t], d[t + 1])
                };
                (cfg.gamma as f64).powi(t as i32) * reward_terms(cfg, &m).shaping as f64
            })
            .sum()
    }

    #[test]
    fn sum_shaping_telescopes_and_is_n_times_the_mean() {
        let mean = RewardConfig {
            shaping_aggregate: ShapingAggregate::Mean,
            ..RewardConfig::default()
        };
        let sum = RewardConfig {
            shaping_aggregate: ShapingAggregate::Sum,
            ..RewardConfig::default()
        };
        let d = [6.5f32, 6.0, 5.25, 5.25, 5.75, 3.0, 1.5, 0.0];
        let n = (d.len() - 1) as i32;
        let g = sum.gamma as f64;
        for n_uavs in [1usize, 2, 4] {
            // Telescoping: Σ_t γ^t F_t = γ^T Φ(s_T) − Φ(s_0) with Φ = −Σ_i d_i = −N·d_g.
            let disc = discounted_shaping(&sum, &d, n_uavs);
            let nf = n_uavs as f64;
            let expect = g.powi(n) * -(nf * d[n as usize] as f64) + nf * d[0] as f64;
            assert!(
                (disc - expect).abs() < 1e-4,
                "N={n_uavs}: {disc} vs {expect}"
            );
            // Step by step, the sum shaping is N times the mean shaping on the same states.
            for t in 0..d.len() - 1 {
                let m = StepMeasures {
                    n_uavs,
                    ..quiet(d[t], d[t + 1])
                };
                let (fs, fm) = (
                    reward_terms(&sum, &m).shaping,
                    reward_terms(&mean, &m).shaping,
                );
                assert!(
                    (fs - nf as f32 * fm).abs() < 1e-5,
                    "N={n_uavs} t={t}: {fs} vs {fm}"
                );
            }
        }
        // With one UAV both potentials are the same.
        assert_eq!(
            potential(ShapingAggregate::Sum, 2.5, 1),
            potential(ShapingAggregate::Mean, 2.5, 1)
        );
        // The mean potential ignores N (the paper's team-average distance).
        assert_eq!(potential(ShapingAggregate::Mean, 2.5, 4), -2.5);
        assert_eq!(potential(ShapingAggregate::Sum, 2.5, 4), -10.0);
    }
}
