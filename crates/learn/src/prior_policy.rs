//! The A* prior flown without learning, through the environment: each UAV takes the move
//! towards the first node ahead on its reference path when that move is available, and stays
//! otherwise (`pglqmix eval --prior`). With the environment's default rules this is the blind
//! prior of `pglqmix plan --algo astar` flown step by step (with re-planning whenever a UAV is
//! off its path); with masks such as `env.right_of_way` or `env.parked_as_obstacles` it is the
//! hand-written baseline a learned policy under the same masks has to beat.
//!
//! It reads the move from the observation's prior-move one-hot (`prior.move_hint`), so it sees
//! exactly what a learned policy sees and needs no access to the environment's internals.

use pgl_env::{EnvConfig, Instance, ObsLayout, SuiteRef, TrajectoryFile};

use crate::agent::AgentState;
use crate::error::LearnError;
use crate::evaluate::{EvalResult, Evaluator, GreedyActor};
use crate::replay::N_ACTIONS;

/// Score of the prior's move; stay scores [`STAY`], every other move 0, so the greedy choice
/// is the prior's move when it is available, else stay (always available to a flying UAV
/// under `right_of_way`, and to a finished one), else the first available move.
const PRIOR: f32 = 1.0;
const STAY: f32 = 0.5;

/// Follows the prior's move of each agent row.
pub struct PriorPolicy {
    obs_dim: usize,
    prior_move: usize,
}

impl PriorPolicy {
    /// The policy for observations of `layout`, which must carry the prior move
    /// (`prior.enabled` and `prior.move_hint`).
    pub fn new(layout: &ObsLayout) -> Result<Self, LearnError> {
        if layout.prior_move_len != 6 {
            return Err(LearnError::Env(
                "flying the prior needs env.prior.enabled = true and env.prior.move_hint = true (the prior's move is read from the observation)".into(),
            ));
        }
        Ok(Self {
            obs_dim: layout.obs_dim,
            prior_move: layout.prior_move,
        })
    }
}

impl GreedyActor for PriorPolicy {
    fn initial_state(&self, rows: usize) -> AgentState {
        AgentState {
            rows,
            h: Vec::new(),
            c: Vec::new(),
        }
    }

    fn act_scores(
        &self,
        obs: &[f32],
        state: &mut AgentState,
        _scratch: &mut Vec<f32>,
    ) -> Result<Vec<f32>, LearnError> {
        let rows = obs.len() / self.obs_dim;
        state.rows = rows;
        let mut q = vec![0.0; rows * N_ACTIONS];
        for (r, o) in obs.chunks_exact(self.obs_dim).enumerate() {
            let s = &mut q[r * N_ACTIONS..(r + 1) * N_ACTIONS];
            s[pgl_env::Action::Stay.index()] = STAY;
            let hint = &o[self.prior_move..self.prior_move + 6];
            if let Some(m) = hint.iter().position(|&v| v > 0.5) {
                s[m] = PRIOR;
            }
        }
        Ok(q)
    }
}

/// Flies the prior on `instances` under `cfg` (its world's UAV count must be the suite's).
pub fn evaluate_prior(
    cfg: &EnvConfig,
    instances: Vec<Instance>,
    suite_ref: SuiteRef,
) -> Result<(EvalResult, TrajectoryFile), LearnError> {
    let n = instances
        .first()
        .map_or(cfg.world.scenario.n_uavs, |i| i.n_uavs());
    let mut cfg = cfg.clone();
    cfg.world.scenario.n_uavs = n;
    let policy = PriorPolicy::new(&ObsLayout::of(&cfg, n))?;
    let mut ev = Evaluator::new(&cfg, instances)?;
    let result = ev.run(&policy)?;
    Ok((
        result,
        TrajectoryFile::new(suite_ref, "prior", ev.trajectories()),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use pgl_env::Suite;

    fn flown(cfg: &EnvConfig, count: usize) -> (EvalResult, TrajectoryFile) {
        let suite = Suite::with_world(10, 11, count, cfg.world.clone());
        let inst = suite.instances().unwrap();
        let r = suite.suite_ref(&inst);
        evaluate_prior(cfg, inst, r).unwrap()
    }

    /// Alone on its map a UAV flying its prior arrives along its A* path: a shortest path.
    #[test]
    fn one_uav_flies_its_shortest_path() {
        let mut cfg = EnvConfig::cube(10);
        cfg.world.scenario.n_uavs = 1;
        let suite = Suite::with_world(10, 11, 8, cfg.world.clone());
        let inst = suite.instances().unwrap();
        let lens: Vec<usize> = inst.iter().map(|i| i.ref_paths[0].len() - 1).collect();
        let (r, file) = flown(&cfg, 8);
        assert_eq!(r.success_rate, 1.0);
        for (e, l) in file.episodes.iter().zip(lens) {
            assert_eq!(e.paths[0].len() - 1, l);
        }
    }

    /// Under right of way no two UAVs ever meet, so every episode is a success or a timeout.
    #[test]
    fn right_of_way_leaves_no_collisions() {
        let mut cfg = EnvConfig::cube(10);
        cfg.world.scenario.n_uavs = 8;
        cfg.max_steps = 60;
        let (plain, _) = flown(&cfg, 32);
        cfg.right_of_way = true;
        let (row, _) = flown(&cfg, 32);
        assert!(plain.collision_rate > 0.0, "the test needs crowded maps");
        assert_eq!(row.collision_rate, 0.0);
        assert!((row.success_rate + row.timeout_rate - 1.0).abs() < 1e-9);
    }

    #[test]
    fn without_the_move_hint_it_is_an_error() {
        let mut cfg = EnvConfig::cube(10);
        cfg.prior.move_hint = false;
        let suite = Suite::with_world(10, 3, 2, cfg.world.clone());
        let inst = suite.instances().unwrap();
        let r = suite.suite_ref(&inst);
        let e = evaluate_prior(&cfg, inst, r).err().unwrap().to_string();
        assert!(e.contains("prior.move_hint"), "{e}");
    }
}
