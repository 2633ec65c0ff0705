//! Observation and global-state layouts: how one UAV's view o_i(t) and the centralised state
//! S_t are laid out as flat `f32` vectors. The environment (`env.rs`) writes them straight into
//! the batch buffers; docs/ENV.md documents every field. All features are O(1):
//!
//! | offset | len | feature | normalisation |
//! |---|---|---|---|
//! | `pos` | 3 | own position | `/ (n_axis − 1)` → [0, 1] |
//! | `target` | 3 | own target | `/ (n_axis − 1)` → [0, 1] |
//! | `rel_target` | 3 | target − position | `/ (max side − 1)` → [−1, 1] |
//! | `target_dist` | 1 | ‖target − position‖ | `/` grid diagonal → [0, 1] |
//! | `arrived` | 1 | own UAV at its target | 0/1 |
//! | `obstacle_dist` | 1 | distance field at own voxel | `min(d, r_o) / r_o` |
//! | `clearance` | 6 | free voxels along +x,−x,+y,−y,+z,−z before an obstacle or the boundary | `min(c, ⌊r_o⌋) / ⌊r_o⌋` |
//! | `others` | 5(N−1) | per other UAV (index order, self skipped): visible, dx, dy, dz, dist | flag; `/ r_o`; zeros when not visible (dist > r_o) |
//! | `agent_id` | N | one-hot of own index | 0/1 |
//! | `last_action` | 7 | one-hot of the previous action (zeros at t = 0) | 0/1 |
//! | `prior` | 5K | prior entries (see `prior.rs`), only when the prior is enabled | see `prior.rs` |
//!
//! State S_t: per UAV `[pos(3), target(3), rel_target(3), target_dist, arrived, obstacle_dist,
//! flight/max_steps]` (13 floats, same normalisations), then `t / max_steps`.

use crate::prior::PRIOR_ENTRY;

/// Number of floats of the per-UAV part of the state.
pub const STATE_PER_UAV: usize = 13;
/// Floats per other UAV in the observation.
pub const OTHER_ENTRY: usize = 5;

/// Offsets of every observation field (see the module table).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ObsLayout {
    /// N, the number of UAVs.
    pub n_agents: usize,
    /// K, or 0 when the prior is disabled.
    pub prior_k: usize,
    /// Own position (3).
    pub pos: usize,
    /// Own target (3).
    pub target: usize,
    /// Target − position (3).
    pub rel_target: usize,
    /// Distance to target (1).
    pub target_dist: usize,
    /// Own arrival flag (1).
    pub arrived: usize,
    /// Nearest-obstacle distance (1).
    pub obstacle_dist: usize,
    /// Clearance along the six moves (6).
    pub clearance: usize,
    /// Other UAVs, [`OTHER_ENTRY`] floats each (5·(N−1)).
    pub others: usize,
    /// Agent id one-hot (N).
    pub agent_id: usize,
    /// Last action one-hot (7).
    pub last_action: usize,
    /// Prior entries (5·K; empty when the prior is disabled).
    pub prior: usize,
    /// Total length.
    pub obs_dim: usize,
    /// Length of the global state.
    pub state_dim: usize,
}

impl ObsLayout {
    /// The layout for `n_agents` UAVs and `prior_k` prior entries (0 = no prior).
    pub fn new(n_agents: usize, prior_k: usize) -> Self {
        let pos = 0;
        let target = pos + 3;
        let rel_target = target + 3;
        let target_dist = rel_target + 3;
        let arrived = target_dist + 1;
        let obstacle_dist = arrived + 1;
        let clearance = obstacle_dist + 1;
        let others = clearance + 6;
        let agent_id = others + OTHER_ENTRY * n_agents.saturating_sub(1);
        let last_action = agent_id + n_agents;
        let prior = last_action + crate::Action::COUNT;
        let obs_dim = prior + PRIOR_ENTRY * prior_k;
        Self {
            n_agents,
            prior_k,
            pos,
            target,
            rel_target,
            target_dist,
            arrived,
            obstacle_dist,
            clearance,
            others,
            agent_id,
            last_action,
            prior,
            obs_dim,
            state_dim: STATE_PER_UAV * n_agents + 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_for_the_paper_setup() {
        let l = ObsLayout::new(4, 8);
        assert_eq!(l.others, 18);
        assert_eq!(l.agent_id, 33);
        assert_eq!(l.last_action, 37);
        assert_eq!(l.prior, 44);
        assert_eq!(l.obs_dim, 84);
        assert_eq!(l.state_dim, 53);
        // No-Prior ablation: the prior block disappears.
        assert_eq!(ObsLayout::new(4, 0).obs_dim, 44);
        assert_eq!(ObsLayout::new(1, 0).obs_dim, 10 + 1 + 1 + 6 + 1 + 7);
    }
}
