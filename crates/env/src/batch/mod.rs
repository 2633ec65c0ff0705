//! The batched environment: B environments stepped in one call, their outputs laid into flat
//! `f32` buffers that the rollout hands to one network call per step. No allocation per step
//! (except the small [`EpisodeStats`] pushed when an episode ends).
//!
//! Layouts (row-major, agents of one environment contiguous): `obs [B, N, obs_dim]`,
//! `state [B, state_dim]`, `avail [B, N, 7]`, `reward [B]`, `terminated [B]`, `truncated [B]`,
//! `reward_terms [B, 7]` ([`crate::reward::TERM_NAMES`] order), `final_obs`/`final_state`/
//! `final_avail` like `obs`/`state`/`avail`.
//!
//! Two modes:
//! - **train** ([`BatchEnv::new_train`]): an environment whose episode ends in a step is reset in
//!   the same step; `obs`/`state`/`avail` then show the new episode's first observation and
//!   `final_obs`/`final_state`/`final_avail` hold the last observation of the ended one (valid only
//!   where `terminated || truncated`). Instances come from a cached pool of `train_pool_size`
//!   instances of the [`crate::world::TrainStream`] (disjoint from every suite; `batch/pool.rs`).
//!   Each reset draws a random pool slot; every `train_pool_refresh_steps` environment steps
//!   (summed over the batch), the oldest slot is replaced by a fresh instance. The cost of fresh
//!   instances (map, distance field, placement, N A* searches) is thus bounded per step, whatever
//!   the episode length (a random policy collides within a few steps and would otherwise pay for a
//!   new map every few steps), and a reset itself is only a pointer copy. The price: a slot lives
//!   `train_pool_size · train_pool_refresh_steps` env steps, and as every slot is equally likely to
//!   be drawn, each instance serves about `train_pool_refresh_steps` env steps, i.e.
//!   `train_pool_refresh_steps / mean episode length` episodes. It is the honest fast option;
//!   smaller values give more diversity.
//! - **eval** ([`BatchEnv::new_eval`]): one environment per given instance, no auto-reset.
//!   An ended environment stays done: its flags stay true, its actions are ignored, its reward
//!   is 0 and its buffers keep the last observation. Trajectories are recorded.
//!
//! A train-mode batch can switch its auto-reset off ([`BatchEnv::set_auto_reset`]): an ended
//! environment then stays done as in eval mode until the next [`BatchEnv::reset`], which draws
//! new pool instances. A single-episode API (the Python binding's PettingZoo environment) needs
//! this: its caller, not the step, decides when the next episode starts, and the last positions
//! stay visible until then.
//!
//! A step runs its environments on the batch's threads (`batch/step.rs`: in parallel, then the
//! pool draws in environment order, then the resets in parallel; `batch/crew.rs`: the calling
//! thread and, from 32 environments, a helper). Nothing it returns depends on the thread count.

use std::sync::Arc;

use crate::config::EnvConfig;
use crate::env::{Env, EpisodeStats};
use crate::error::EnvError;
use crate::grid::Action;
use crate::obs::ObsLayout;
use crate::reward::N_TERMS;
use crate::trajectory::EpisodeTrajectory;
use crate::world::Instance;

mod crew;
mod pool;
mod prefetch;
mod step;
pub use crew::{step_threads, THREADS_VAR};
pub use prefetch::{prefetch_workers, PREFETCH_VAR};
#[cfg(test)]
mod tests;

use crew::LazyCrew;
use pool::TrainPool;
use step::Scratch;

/// B environments stepped together into flat buffers.
#[derive(Clone, Debug)]
pub struct BatchEnv {
    layout: ObsLayout,
    envs: Vec<Env>,
    pool: Option<TrainPool>,
    /// Train mode: restart an ended episode in the same step (see the module doc).
    auto_reset: bool,
    obs: Vec<f32>,
    state: Vec<f32>,
    avail: Vec<f32>,
    reward: Vec<f32>,
    terms: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    final_obs: Vec<f32>,
    final_state: Vec<f32>,
    final_avail: Vec<f32>,
    finished: Vec<EpisodeStats>,
    /// The threads that step the batch ([`THREADS_VAR`]).
    crew: LazyCrew,
    /// Per-environment results of a step's parallel phase.
    scratch: Scratch,
}

impl BatchEnv {
    /// `n_envs` training environments, instances from the training stream of `seed`. From 32
    /// environments its steps run on [`THREADS_VAR`] threads (default 2 where the process may
    /// use two or more CPUs), whose helper also makes the pool's fresh instances between
    /// steps; on one thread they are made ahead on [`PREFETCH_VAR`] worker threads (default 2
    /// where the process may use two or more CPUs). Nothing it returns depends on either.
    pub fn new_train(cfg: &EnvConfig, n_envs: usize, seed: u64) -> Result<Self, EnvError> {
        let threads = crew::threads_for(n_envs, step_threads()?);
        let mut me = Self::new_train_with(cfg, n_envs, seed, prefetch::prefetch_workers(threads)?)?;
        me.crew = LazyCrew::new(threads);
        Ok(me)
    }

    fn new_train_with(
        cfg: &EnvConfig,
        n_envs: usize,
        seed: u64,
        workers: usize,
    ) -> Result<Self, EnvError> {
        cfg.validate()?;
        if n_envs == 0 {
            return Err(EnvError::config("n_envs", "must be >= 1, got 0"));
        }
        let mut pool = TrainPool::new(cfg, seed, workers)?;
        let envs = (0..n_envs)
            .map(|_| Env::new(cfg, pool.draw(), false))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self::assemble(envs, Some(pool)))
    }

    /// One evaluation environment per instance (in order), recording trajectories. It steps on
    /// one thread unless [`THREADS_VAR`] says 2 (nothing it returns depends on it).
    pub fn new_eval(cfg: &EnvConfig, instances: Vec<Instance>) -> Result<Self, EnvError> {
        cfg.validate()?;
        let threads = crew::threads_for(instances.len(), crew::eval_step_threads()?);
        let Some(first) = instances.first() else {
            return Err(EnvError::config(
                "instances",
                "an evaluation batch needs at least one instance",
            ));
        };
        let n = first.n_uavs();
        if let Some(bad) = instances.iter().find(|i| i.n_uavs() != n) {
            return Err(EnvError::LengthMismatch {
                what: "UAVs per instance",
                expected: n,
                got: bad.n_uavs(),
            });
        }
        let envs = instances
            .into_iter()
            .map(|i| Env::new(cfg, Arc::new(i), true))
            .collect::<Result<Vec<_>, _>>()?;
        let mut me = Self::assemble(envs, None);
        me.crew = LazyCrew::new(threads);
        Ok(me)
    }

    fn assemble(envs: Vec<Env>, pool: Option<TrainPool>) -> Self {
        let layout = *envs[0].layout();
        let b = envs.len();
        let n = layout.n_agents;
        let mut me = Self {
            layout,
            envs,
            pool,
            auto_reset: true,
            obs: vec![0.0; b * n * layout.obs_dim],
            state: vec![0.0; b * layout.state_dim],
            avail: vec![0.0; b * n * Action::COUNT],
            reward: vec![0.0; b],
            terms: vec![0.0; b * N_TERMS],
            terminated: vec![false; b],
            truncated: vec![false; b],
            final_obs: vec![0.0; b * n * layout.obs_dim],
            final_state: vec![0.0; b * layout.state_dim],
            final_avail: vec![0.0; b * n * Action::COUNT],
            finished: Vec::new(),
            crew: LazyCrew::new(1),
            scratch: Scratch::new(b),
        };
        for k in 0..b {
            me.write_env(k);
        }
        me
    }

    fn write_env(&mut self, k: usize) {
        let (od, sd, n) = (
            self.layout.obs_dim,
            self.layout.state_dim,
            self.layout.n_agents,
        );
        let e = &self.envs[k];
        e.write_obs(&mut self.obs[k * n * od..(k + 1) * n * od]);
        e.write_state(&mut self.state[k * sd..(k + 1) * sd]);
        e.write_avail(&mut self.avail[k * n * Action::COUNT..(k + 1) * n * Action::COUNT]);
    }

    /// B, the number of environments.
    pub fn n_envs(&self) -> usize {
        self.envs.len()
    }

    /// N, the number of UAVs per environment.
    pub fn n_agents(&self) -> usize {
        self.layout.n_agents
    }

    /// Floats per agent observation.
    pub fn obs_dim(&self) -> usize {
        self.layout.obs_dim
    }

    /// Floats per global state.
    pub fn state_dim(&self) -> usize {
        self.layout.state_dim
    }

    /// Field offsets of the observation.
    pub fn layout(&self) -> &ObsLayout {
        &self.layout
    }

    /// Whether this batch auto-resets (train mode).
    pub fn is_train(&self) -> bool {
        self.pool.is_some()
    }

    /// Train mode: whether an ended episode restarts in the same step (default true). Off, an
    /// ended environment stays done (flags true, reward 0, actions ignored, buffers keep its
    /// last observation) until [`BatchEnv::reset`]. Eval mode never auto-resets.
    pub fn set_auto_reset(&mut self, on: bool) {
        self.auto_reset = on;
    }

    /// Whether an ended episode restarts in the same step (train mode with auto-reset on).
    pub fn auto_resets(&self) -> bool {
        self.auto_reset && self.pool.is_some()
    }

    /// `[B, N, obs_dim]` observations (the prior block is absent when the prior is disabled).
    pub fn obs(&self) -> &[f32] {
        &self.obs
    }

    /// `[B, state_dim]` global states.
    pub fn state(&self) -> &[f32] {
        &self.state
    }

    /// `[B, N, 7]` available actions, 1.0 / 0.0.
    pub fn avail(&self) -> &[f32] {
        &self.avail
    }

    /// `[B]` team reward of the last step.
    pub fn reward(&self) -> &[f32] {
        &self.reward
    }

    /// `[B, 7]` reward terms of the last step ([`crate::reward::TERM_NAMES`] order).
    pub fn reward_terms(&self) -> &[f32] {
        &self.terms
    }

    /// `[B]` true terminal (success, collision, all arrived): no bootstrap.
    pub fn terminated(&self) -> &[bool] {
        &self.terminated
    }

    /// `[B]` time or distance limit reached: bootstrap from `final_obs`.
    pub fn truncated(&self) -> &[bool] {
        &self.truncated
    }

    /// `[B, N, obs_dim]` last observation of episodes that ended in the last step.
    pub fn final_obs(&self) -> &[f32] {
        &self.final_obs
    }

    /// `[B, state_dim]` last state of episodes that ended in the last step.
    pub fn final_state(&self) -> &[f32] {
        &self.final_state
    }

    /// `[B, N, 7]` available actions at the last observation of episodes that ended in the
    /// last step (finished UAVs: stay only), for the bootstrap of truncated episodes.
    pub fn final_avail(&self) -> &[f32] {
        &self.final_avail
    }

    /// Takes the statistics of the episodes finished since the last call.
    pub fn drain_episodes(&mut self) -> Vec<EpisodeStats> {
        std::mem::take(&mut self.finished)
    }

    /// Eval mode: whether every environment has ended.
    pub fn all_done(&self) -> bool {
        self.envs.iter().all(Env::is_done)
    }

    /// The environments (positions, instances, outcomes).
    pub fn envs(&self) -> &[Env] {
        &self.envs
    }

    /// Eval mode: one trajectory-file episode per environment, `instance` = its index.
    pub fn trajectories(&self) -> Vec<EpisodeTrajectory> {
        self.envs
            .iter()
            .enumerate()
            .map(|(k, e)| e.episode_trajectory(k))
            .collect()
    }
}
