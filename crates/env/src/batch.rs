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
//! - **train** ([`BatchEnv::new_train`]): an environment whose episode ends in a step is reset
//!   in the same step; `obs`/`state`/`avail` then show the new episode's first observation and
//!   `final_obs`/`final_state`/`final_avail` hold the last observation of the ended one (valid
//!   only where `terminated || truncated`). Instances come from a cached pool of `train_pool_size`
//!   instances of the [`TrainStream`] (disjoint from every suite). Each reset draws a random
//!   pool slot; every `train_pool_refresh_steps` environment steps (summed over the batch), the
//!   oldest slot is replaced by a fresh instance. The cost of fresh instances (map, distance
//!   field, placement, N A* searches) is thus bounded per step, whatever the episode length
//!   (a random policy collides within a few steps and would otherwise pay for a new map every
//!   few steps), and a reset itself is only a pointer copy. The price: a slot lives
//!   `train_pool_size · train_pool_refresh_steps` env steps, and as every slot is equally
//!   likely to be drawn, each instance serves about `train_pool_refresh_steps` env steps,
//!   i.e. `train_pool_refresh_steps / mean episode length` episodes. It is the honest fast
//!   option; smaller values give more diversity.
//! - **eval** ([`BatchEnv::new_eval`]): one environment per given instance, no auto-reset.
//!   An ended environment stays done: its flags stay true, its actions are ignored, its reward
//!   is 0 and its buffers keep the last observation. Trajectories are recorded.
//!
//! A train-mode batch can switch its auto-reset off ([`BatchEnv::set_auto_reset`]): an ended
//! environment then stays done as in eval mode until the next [`BatchEnv::reset`], which draws
//! new pool instances. A single-episode API (the Python binding's PettingZoo environment) needs
//! this: its caller, not the step, decides when the next episode starts, and the last positions
//! stay visible until then.

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::EnvConfig;
use crate::env::{Env, EpisodeStats};
use crate::error::EnvError;
use crate::grid::Action;
use crate::obs::ObsLayout;
use crate::reward::N_TERMS;
use crate::trajectory::EpisodeTrajectory;
use crate::world::{Instance, TrainStream};

/// The cached pool of training instances (see the module doc).
#[derive(Clone, Debug)]
struct TrainPool {
    stream: TrainStream,
    slots: Vec<Arc<Instance>>,
    rng: ChaCha8Rng,
    /// Environment steps since the last slot replacement.
    steps: u64,
    refresh_steps: u64,
    next_slot: usize,
}

impl TrainPool {
    fn new(cfg: &EnvConfig, seed: u64) -> Result<Self, EnvError> {
        let mut stream = TrainStream::with_mix(cfg.world.clone(), cfg.train_mix.clone(), seed)?;
        let slots = (0..cfg.train_pool_size)
            .map(|_| stream.next_instance().map(Arc::new))
            .collect::<Result<_, _>>()?;
        Ok(Self {
            stream,
            slots,
            // A different stream than the instances' (those use the instance seeds).
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_F00D_7001),
            steps: 0,
            refresh_steps: cfg.train_pool_refresh_steps as u64,
            next_slot: 0,
        })
    }

    /// Counts `n` environment steps; replaces the oldest slot(s) when due.
    fn tick(&mut self, n: u64) -> Result<(), EnvError> {
        self.steps += n;
        while self.steps >= self.refresh_steps {
            self.steps -= self.refresh_steps;
            self.slots[self.next_slot] = Arc::new(self.stream.next_instance()?);
            self.next_slot = (self.next_slot + 1) % self.slots.len();
        }
        Ok(())
    }

    /// The instance for a new episode: a uniformly drawn slot.
    fn draw(&mut self) -> Arc<Instance> {
        self.slots[self.rng.gen_range(0..self.slots.len())].clone()
    }
}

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
}

impl BatchEnv {
    /// `n_envs` training environments, instances from the training stream of `seed`.
    pub fn new_train(cfg: &EnvConfig, n_envs: usize, seed: u64) -> Result<Self, EnvError> {
        cfg.validate()?;
        if n_envs == 0 {
            return Err(EnvError::config("n_envs", "must be >= 1, got 0"));
        }
        let mut pool = TrainPool::new(cfg, seed)?;
        let envs = (0..n_envs)
            .map(|_| Env::new(cfg, pool.draw(), false))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self::assemble(envs, Some(pool)))
    }

    /// One evaluation environment per instance (in order), recording trajectories.
    pub fn new_eval(cfg: &EnvConfig, instances: Vec<Instance>) -> Result<Self, EnvError> {
        cfg.validate()?;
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
        Ok(Self::assemble(envs, None))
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

    /// Restarts every environment: train mode draws new instances, eval mode restarts the
    /// same ones. Clears flags, rewards and finished-episode statistics.
    pub fn reset(&mut self) -> Result<(), EnvError> {
        for k in 0..self.envs.len() {
            let inst = self.pool.as_mut().map(TrainPool::draw);
            self.envs[k].reset(inst)?;
            self.write_env(k);
        }
        self.reward.fill(0.0);
        self.terms.fill(0.0);
        self.terminated.fill(false);
        self.truncated.fill(false);
        self.finished.clear();
        Ok(())
    }

    /// Steps every environment with `actions` `[B, N]` (action indices, [`Action`] order).
    /// Finished UAVs ignore their action (they stay); a move the avail mask forbids is still
    /// executed (and collides). Checks every action before changing anything.
    pub fn step(&mut self, actions: &[u8]) -> Result<(), EnvError> {
        let n = self.layout.n_agents;
        if actions.len() != self.envs.len() * n {
            return Err(EnvError::LengthMismatch {
                what: "actions [B*N]",
                expected: self.envs.len() * n,
                got: actions.len(),
            });
        }
        for (k, e) in self.envs.iter().enumerate() {
            e.check_actions(&actions[k * n..(k + 1) * n], k)?;
        }
        let (od, sd) = (self.layout.obs_dim, self.layout.state_dim);
        for k in 0..self.envs.len() {
            if self.envs[k].is_done() {
                // Eval mode, or train mode without auto-reset: nothing happens any more.
                self.reward[k] = 0.0;
                self.terms[k * N_TERMS..(k + 1) * N_TERMS].fill(0.0);
                continue;
            }
            let info = self.envs[k].step(&actions[k * n..(k + 1) * n])?;
            self.reward[k] = info.reward;
            self.terms[k * N_TERMS..(k + 1) * N_TERMS].copy_from_slice(&info.terms.as_array());
            self.terminated[k] = info.terminated;
            self.truncated[k] = info.truncated;
            let ended = info.terminated || info.truncated;
            if ended {
                self.finished.push(self.envs[k].stats(k));
            }
            if ended {
                let e = &self.envs[k];
                e.write_obs(&mut self.final_obs[k * n * od..(k + 1) * n * od]);
                e.write_state(&mut self.final_state[k * sd..(k + 1) * sd]);
                let na = n * Action::COUNT;
                e.write_avail(&mut self.final_avail[k * na..(k + 1) * na]);
                if let Some(pool) = self.pool.as_mut().filter(|_| self.auto_reset) {
                    let inst = pool.draw();
                    self.envs[k].reset(Some(inst))?;
                }
            }
            self.write_env(k);
        }
        if let Some(pool) = &mut self.pool {
            pool.tick(self.envs.len() as u64)?;
        }
        Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::Suite;

    fn small_cfg() -> EnvConfig {
        let mut cfg = EnvConfig::cube(10);
        cfg.train_pool_size = 4;
        cfg.max_steps = 30;
        cfg
    }

    #[test]
    fn shapes_and_auto_reset() {
        // Unmasked moves: then only arrival restricts `avail`.
        let cfg = EnvConfig {
            mask_blocked_moves: false,
            ..small_cfg()
        };
        let mut b = BatchEnv::new_train(&cfg, 3, 1).unwrap();
        let (n, od, sd) = (b.n_agents(), b.obs_dim(), b.state_dim());
        assert_eq!((n, od, sd), (4, 96, 53));
        assert_eq!(b.obs().len(), 3 * n * od);
        assert_eq!(b.state().len(), 3 * sd);
        assert_eq!(b.avail().len(), 3 * n * 7);
        let stay = vec![6u8; 3 * n];
        let mut ended = 0;
        for t in 1..=30 {
            b.step(&stay).unwrap();
            for k in 0..3 {
                assert_eq!(
                    b.truncated()[k],
                    t == 30,
                    "only the time limit ends a hovering episode"
                );
                assert!(!b.terminated()[k]);
            }
            ended += b.drain_episodes().len();
        }
        assert_eq!(ended, 3);
        // After the auto-reset the time feature is back to 0 and final_state holds t = 30.
        assert_eq!(b.state()[sd - 1], 0.0);
        assert_eq!(b.final_state()[sd - 1], 1.0);
        assert_eq!(b.final_avail().len(), 3 * n * 7);
        assert!(
            b.final_avail().iter().all(|&a| a == 1.0),
            "nobody finished, nothing masked"
        );
        assert!(b.step(&stay[1..]).is_err());
    }

    #[test]
    fn without_auto_reset_an_ended_episode_waits_for_reset() {
        let cfg = small_cfg();
        let mut b = BatchEnv::new_train(&cfg, 2, 1).unwrap();
        b.set_auto_reset(false);
        assert!(!b.auto_resets());
        let stay = vec![6u8; 2 * b.n_agents()];
        for _ in 0..30 {
            b.step(&stay).unwrap();
        }
        assert!(b.truncated().iter().all(|&t| t));
        let sd = b.state_dim();
        // Still the ended episode: its last state (t = 30 of 30), and it stays done.
        assert_eq!(b.state()[sd - 1], 1.0);
        assert_eq!(b.state(), b.final_state());
        let before = b.envs()[0].positions().to_vec();
        b.step(&stay).unwrap();
        assert!(b.truncated().iter().all(|&t| t));
        assert_eq!(b.reward(), &[0.0, 0.0]);
        assert_eq!(b.envs()[0].positions(), &before[..]);
        assert_eq!(b.drain_episodes().len(), 2, "each episode ended once");
        b.reset().unwrap();
        assert!(b.truncated().iter().all(|&t| !t));
        assert_eq!(b.state()[sd - 1], 0.0);
    }

    #[test]
    fn pool_refreshes_by_env_steps() {
        let cfg = EnvConfig {
            train_pool_refresh_steps: 10,
            ..small_cfg()
        };
        let mut b = BatchEnv::new_train(&cfg, 3, 1).unwrap();
        let drawn = |b: &BatchEnv| b.pool.as_ref().unwrap().stream.drawn();
        assert_eq!(drawn(&b), 4);
        // Random actions end episodes quickly; the refresh rate does not depend on it.
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..20 {
            let a: Vec<u8> = (0..12).map(|_| rng.gen_range(0..7)).collect();
            b.step(&a).unwrap();
        }
        assert_eq!(drawn(&b), 4 + 60 / 10);
    }

    #[test]
    fn same_seed_same_numbers() {
        let cfg = small_cfg();
        let run = |seed| {
            let mut b = BatchEnv::new_train(&cfg, 2, seed).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let mut acc = Vec::new();
            for _ in 0..100 {
                let a: Vec<u8> = (0..8).map(|_| rng.gen_range(0..7)).collect();
                b.step(&a).unwrap();
                acc.extend_from_slice(b.reward());
                acc.push(b.obs().iter().sum());
            }
            acc
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
    }

    #[test]
    fn eval_mode_stays_done_and_records() {
        let cfg = small_cfg();
        let suite = Suite::new(10, 2, 2);
        let mut b = BatchEnv::new_eval(&cfg, suite.instances().unwrap()).unwrap();
        // Drive UAV 0 of env 0 off the grid: move −x until it leaves.
        let mut a = vec![6u8; 8];
        a[0] = 1;
        let mut steps = 0;
        while !b.terminated()[0] {
            b.step(&a).unwrap();
            steps += 1;
        }
        let obs0 = b.obs()[..b.obs_dim()].to_vec();
        b.step(&a).unwrap();
        assert!(b.terminated()[0] && b.reward()[0] == 0.0);
        assert_eq!(&b.obs()[..b.obs_dim()], &obs0[..]);
        let tr = b.trajectories();
        assert_eq!(tr[0].outcome, crate::trajectory::Outcome::Collision);
        assert_eq!(tr[0].paths[0].len(), steps + 1);
        assert!(!b.all_done());
    }
}
