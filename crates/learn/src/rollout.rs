//! Rollout: the stage between the environment and the replay buffer. `n_envs` training
//! environments (a [`BatchEnv`] in auto-reset mode) are stepped together; each step makes one
//! batched network call for all agents of all environments, picks ε-greedy actions among the
//! available ones, and appends the transition to each environment's episode under construction.
//! An episode that ends is handed out whole, ready for [`crate::ReplayBuffer::push`].
//!
//! Every joint action taken is appended to an action log. Because the environment is a
//! deterministic function of its seed and the actions, replaying the log through a fresh
//! environment rebuilds the exact mid-episode state (positions, pool, episodes under
//! construction) on resume, without serialising the environment.

use pgl_env::{BatchEnv, EnvConfig, EpisodeStats};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::agent::AgentState;
use crate::error::LearnError;
use crate::q_learner::QLearner;
use crate::replay::{Episode, EpisodeShape, N_ACTIONS};

/// The episode of one environment slot, as it is being collected.
#[derive(Clone, Debug, Default)]
struct EpisodeBuilder {
    obs: Vec<f32>,
    state: Vec<f32>,
    avail: Vec<u8>,
    actions: Vec<u8>,
    reward: Vec<f32>,
}

impl EpisodeBuilder {
    fn push_obs(&mut self, obs: &[f32], state: &[f32], avail: &[f32]) {
        self.obs.extend_from_slice(obs);
        self.state.extend_from_slice(state);
        self.avail.extend(avail.iter().map(|&a| (a > 0.5) as u8));
    }

    /// Closes the episode with its last observation, state and availability mask (the
    /// environment's `final_*` buffers). The mask matters for a truncated episode's bootstrap:
    /// with N > 1 a UAV that has already arrived can only stay, and the double-Q max at the
    /// last observation must not range over moves it can never make (their Q values are never
    /// trained).
    fn finish(&mut self, obs: &[f32], state: &[f32], avail: &[f32], terminated: bool) -> Episode {
        self.push_obs(obs, state, avail);
        let b = std::mem::take(self);
        Episode {
            len: b.reward.len(),
            obs: b.obs,
            state: b.state,
            avail: b.avail,
            actions: b.actions,
            reward: b.reward,
            terminated,
        }
    }
}

/// What one rollout step produced.
#[derive(Debug, Default)]
pub struct StepOutput {
    /// Episodes that ended in this step, in environment order.
    pub episodes: Vec<Episode>,
    /// Their statistics (return, outcome, path lengths).
    pub stats: Vec<EpisodeStats>,
}

/// `n_envs` training environments with their acting state and episodes under construction.
#[derive(Debug)]
pub struct Rollout {
    env: BatchEnv,
    /// The recurrent state of all `n_envs · N` agent rows.
    pub acting: AgentState,
    builders: Vec<EpisodeBuilder>,
    actions: Vec<u8>,
    scratch: Vec<f32>,
    /// Every joint action taken so far, `[steps, n_envs, N]`.
    pub action_log: Vec<u8>,
}

impl Rollout {
    /// Fresh training environments from the training stream of `seed`.
    pub fn new(
        cfg: &EnvConfig,
        n_envs: usize,
        seed: u64,
        learner: &QLearner,
    ) -> Result<Self, LearnError> {
        let env =
            BatchEnv::new_train(cfg, n_envs, seed).map_err(|e| LearnError::Env(e.to_string()))?;
        let rows = n_envs * env.n_agents();
        let mut me = Self {
            acting: learner.initial_state(rows),
            builders: vec![EpisodeBuilder::default(); n_envs],
            actions: vec![0; rows],
            scratch: Vec::new(),
            action_log: Vec::new(),
            env,
        };
        me.begin_all();
        Ok(me)
    }

    fn begin_all(&mut self) {
        for k in 0..self.env.n_envs() {
            self.begin(k);
        }
    }

    /// Starts slot `k`'s episode from the environment's current observation.
    fn begin(&mut self, k: usize) {
        let (n, od, sd) = (
            self.env.n_agents(),
            self.env.obs_dim(),
            self.env.state_dim(),
        );
        let b = &mut self.builders[k];
        *b = EpisodeBuilder::default();
        b.push_obs(
            &self.env.obs()[k * n * od..(k + 1) * n * od],
            &self.env.state()[k * sd..(k + 1) * sd],
            &self.env.avail()[k * n * N_ACTIONS..(k + 1) * n * N_ACTIONS],
        );
    }

    /// Shape of the episodes this rollout produces.
    pub fn shape(&self) -> EpisodeShape {
        EpisodeShape {
            n_agents: self.env.n_agents(),
            obs_dim: self.env.obs_dim(),
            state_dim: self.env.state_dim(),
        }
    }

    pub fn n_envs(&self) -> usize {
        self.env.n_envs()
    }

    /// One step of every environment: a single network call for all `n_envs · N` agents,
    /// ε-greedy among available actions, then the environment step.
    pub fn step(
        &mut self,
        learner: &QLearner,
        epsilon: f32,
        rng: &mut ChaCha8Rng,
    ) -> Result<StepOutput, LearnError> {
        let q = learner.act_q(self.env.obs(), &mut self.acting, &mut self.scratch)?; // [B·N, 7]
        select_actions(&q, self.env.avail(), epsilon, rng, &mut self.actions);
        let actions = std::mem::take(&mut self.actions);
        let out = self.apply(&actions);
        self.actions = actions;
        out
    }

    /// Steps the environment with `actions [B·N]` and records the transitions.
    fn apply(&mut self, actions: &[u8]) -> Result<StepOutput, LearnError> {
        self.env
            .step(actions)
            .map_err(|e| LearnError::Env(e.to_string()))?;
        self.action_log.extend_from_slice(actions);
        let (n, od, sd) = (
            self.env.n_agents(),
            self.env.obs_dim(),
            self.env.state_dim(),
        );
        let mut out = StepOutput::default();
        for k in 0..self.env.n_envs() {
            let b = &mut self.builders[k];
            b.actions.extend_from_slice(&actions[k * n..(k + 1) * n]);
            b.reward.push(self.env.reward()[k]);
            let (term, trunc) = (self.env.terminated()[k], self.env.truncated()[k]);
            if term || trunc {
                let ep = b.finish(
                    &self.env.final_obs()[k * n * od..(k + 1) * n * od],
                    &self.env.final_state()[k * sd..(k + 1) * sd],
                    &self.env.final_avail()[k * n * N_ACTIONS..(k + 1) * n * N_ACTIONS],
                    term,
                );
                out.episodes.push(ep);
                self.acting.reset_rows(k * n, n);
                self.begin(k);
            } else {
                b.push_obs(
                    &self.env.obs()[k * n * od..(k + 1) * n * od],
                    &self.env.state()[k * sd..(k + 1) * sd],
                    &self.env.avail()[k * n * N_ACTIONS..(k + 1) * n * N_ACTIONS],
                );
            }
        }
        out.stats = self.env.drain_episodes();
        Ok(out)
    }

    /// Rebuilds the environment state of a checkpoint by replaying its action log through this
    /// (fresh) rollout; the episodes that end during the replay are already in the restored
    /// replay buffer and are dropped. The acting state is restored separately.
    pub fn replay_log(&mut self, log: &[u8]) -> Result<(), LearnError> {
        let rows = self.actions.len();
        if !log.len().is_multiple_of(rows) {
            return Err(LearnError::Checkpoint(format!(
                "action log of {} bytes is not a multiple of {rows} agent rows",
                log.len()
            )));
        }
        for chunk in log.chunks_exact(rows) {
            self.apply(chunk)?;
        }
        Ok(())
    }
}

/// ε-greedy over available actions for every row: with probability ε a uniformly random
/// available action, otherwise the available action of highest Q (lowest index on ties).
/// `q [R, 7]`, `avail [R, 7]` (1.0 / 0.0), `out [R]`. A row without any available action
/// (which the environment never produces) stays put.
pub fn select_actions(
    q: &[f32],
    avail: &[f32],
    epsilon: f32,
    rng: &mut ChaCha8Rng,
    out: &mut [u8],
) {
    for (r, o) in out.iter_mut().enumerate() {
        let qa = &q[r * N_ACTIONS..(r + 1) * N_ACTIONS];
        let av = &avail[r * N_ACTIONS..(r + 1) * N_ACTIONS];
        let n_avail = av.iter().filter(|&&a| a > 0.5).count();
        if n_avail == 0 {
            *o = pgl_env::Action::Stay as u8;
            continue;
        }
        // Draw the exploration coin for every row, greedy or not, so that the random stream
        // does not depend on the network's outputs' ties.
        let explore = rng.gen::<f32>() < epsilon;
        let pick = rng.gen_range(0..n_avail);
        *o = if explore {
            av.iter()
                .enumerate()
                .filter(|(_, &a)| a > 0.5)
                .nth(pick)
                .map(|(i, _)| i)
                .unwrap_or(6) as u8
        } else {
            greedy(qa, av) as u8
        };
    }
}

/// The available action of highest Q (lowest index on ties); 6 (stay) if none is available.
pub fn greedy(q: &[f32], avail: &[f32]) -> usize {
    let mut best = None;
    for k in 0..N_ACTIONS {
        if avail[k] > 0.5 && best.is_none_or(|b: usize| q[k] > q[b]) {
            best = Some(k);
        }
    }
    best.unwrap_or(pgl_env::Action::Stay as usize)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn greedy_respects_availability_and_epsilon_explores_only_available_actions() {
        let q = [0.0, 5.0, 1.0, 2.0, 3.0, 4.0, -1.0];
        let mut av = [1.0; 7];
        assert_eq!(greedy(&q, &av), 1);
        av[1] = 0.0;
        assert_eq!(greedy(&q, &av), 5);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut out = [0u8; 1];
        let mut seen = [0usize; 7];
        for _ in 0..2000 {
            select_actions(&q, &av, 1.0, &mut rng, &mut out);
            seen[out[0] as usize] += 1;
        }
        assert_eq!(seen[1], 0, "unavailable action chosen");
        assert!(
            seen.iter().enumerate().all(|(i, &c)| i == 1 || c > 200),
            "{seen:?}"
        );
        select_actions(&q, &av, 0.0, &mut rng, &mut out);
        assert_eq!(out[0], 5);
    }
}

/// Multi-UAV checks of the acting path (N = 2, several environments, auto-resets): the layout
/// bugs that a one-UAV run cannot show.
#[cfg(test)]
mod multi_uav_tests {
    use super::*;
    use crate::agent::AgentCache;
    use crate::config::TrainConfig;
    use crate::q_learner::NetDims;
    use rand::SeedableRng;

    fn two_uav_config(algo: &str) -> TrainConfig {
        TrainConfig::from_toml_str(
            &format!(
                "algo = \"{algo}\"\ngrid = 6\nlstm_hidden = 16\nfc_hidden = 16\ngru_hidden = 16\n\
                 [env]\nmax_steps = 12\n[env.world.scenario]\nn_uavs = 2\n\
                 min_start_target_dist = 3.0\n"
            ),
            "test",
        )
        .unwrap()
    }

    fn learner(c: &TrainConfig) -> QLearner {
        let env = BatchEnv::new_train(&c.env_config(), 1, 5).unwrap();
        let dims = NetDims {
            n_agents: env.n_agents(),
            obs_dim: env.obs_dim(),
            state_dim: env.state_dim(),
        };
        QLearner::new(c.algo.spec(), dims, c, 3).unwrap()
    }

    /// The Q values the rollout acts on (carried state, rows `[B·N]`, resets of ended
    /// episodes) equal a fresh sequence forward of each stored episode, the stored
    /// observations are the ones acted on, and the last avail row is the environment's.
    #[test]
    fn acting_q_equals_the_sequence_forward_of_stored_episodes() {
        for algo in ["pgl-qmix", "vdn", "no-ilstm"] {
            let c = two_uav_config(algo);
            let l = learner(&c);
            let n_envs = 5;
            let mut ro = Rollout::new(&c.env_config(), n_envs, 11, &l).unwrap();
            let (n, od) = (ro.env.n_agents(), ro.env.obs_dim());
            let arrived_at = ro.env.layout().arrived;
            let mut rng = ChaCha8Rng::seed_from_u64(1);
            let mut qs: Vec<Vec<f32>> = vec![Vec::new(); n_envs];
            let mut seen: Vec<Vec<f32>> = vec![Vec::new(); n_envs];
            let mut checked = 0;
            for step in 0..120 {
                // The rollout's own network call, reproduced on a copy of its state.
                let mut st = ro.acting.clone();
                let q = l.act_q(ro.env.obs(), &mut st, &mut Vec::new()).unwrap();
                for k in 0..n_envs {
                    qs[k].extend_from_slice(&q[k * n * N_ACTIONS..(k + 1) * n * N_ACTIONS]);
                    seen[k].extend_from_slice(&ro.env.obs()[k * n * od..(k + 1) * n * od]);
                }
                let eps = if step % 2 == 0 { 0.5 } else { 0.0 };
                let out = ro.step(&l, eps, &mut rng).unwrap();
                let ended: Vec<usize> = (0..n_envs)
                    .filter(|&k| ro.env.terminated()[k] || ro.env.truncated()[k])
                    .collect();
                assert_eq!(ended.len(), out.episodes.len());
                for (ep, &k) in out.episodes.iter().zip(&ended) {
                    let t = ep.len;
                    assert_eq!(
                        &ep.obs[..t * n * od],
                        &seen[k][..],
                        "{algo}: obs of env {k}"
                    );
                    let mut cache = AgentCache::default();
                    let o = l
                        .online
                        .agent
                        .forward_seq(&l.params, t + 1, n, &ep.obs, &mut cache)
                        .unwrap();
                    for (i, (a, b)) in o.q[..t * n * N_ACTIONS].iter().zip(&qs[k]).enumerate() {
                        assert!(
                            (a - b).abs() < 1e-4,
                            "{algo} env {k} step {} agent {}: sequence {a} vs acting {b}",
                            i / (n * N_ACTIONS),
                            (i / N_ACTIONS) % n
                        );
                    }
                    for i in 0..n {
                        let row = t * n + i;
                        if ep.obs[row * od + arrived_at] > 0.5 {
                            assert_eq!(
                                &ep.avail[row * N_ACTIONS..(row + 1) * N_ACTIONS],
                                &[0, 0, 0, 0, 0, 0, 1],
                                "{algo}: arrived UAV {i} may move at the last observation"
                            );
                        }
                    }
                    qs[k].clear();
                    seen[k].clear();
                    checked += 1;
                }
            }
            assert!(checked > 10, "{algo}: only {checked} episodes ended");
        }
    }

    /// A truncated two-UAV episode in which UAV 0 has arrived stores the environment's final
    /// availability (stay only for UAV 0), so that its bootstrap does not take a max over moves
    /// the arrived UAV can never make. (Failed before the rollout used `final_avail`.)
    #[test]
    fn a_truncated_episode_keeps_the_final_avail_of_an_arrived_uav() {
        let c = two_uav_config("vdn");
        let l = learner(&c);
        let n_envs = 4;
        let mut ro = Rollout::new(&c.env_config(), n_envs, 11, &l).unwrap();
        let (od, arrived_at) = (ro.env.obs_dim(), ro.env.layout().arrived);
        let mut found = 0;
        for _ in 0..60 {
            // UAV 0 steps along the largest component of its target vector; UAV 1 stays, so
            // the episode runs into the step limit after UAV 0 has arrived.
            let mut acts = vec![pgl_env::Action::Stay as u8; n_envs * 2];
            for k in 0..n_envs {
                let e = &ro.env.envs()[k];
                let (p, g) = (e.positions()[0], e.instance().scenario.targets[0]);
                let d = [g.x - p.x, g.y - p.y, g.z - p.z];
                let ax = (0..3).max_by_key(|&a| d[a].abs()).unwrap();
                if d[ax] != 0 {
                    acts[k * 2] = (2 * ax + usize::from(d[ax] < 0)) as u8;
                }
            }
            for ep in ro.apply(&acts).unwrap().episodes {
                let t = ep.len;
                if !ep.terminated && ep.obs[t * 2 * od + arrived_at] > 0.5 {
                    assert_eq!(
                        &ep.avail[t * 2 * N_ACTIONS..t * 2 * N_ACTIONS + N_ACTIONS],
                        &[0, 0, 0, 0, 0, 0, 1]
                    );
                    found += 1;
                }
            }
        }
        assert!(found > 0, "no truncated episode with UAV 0 arrived");
    }
}
