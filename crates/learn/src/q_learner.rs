//! The one Q-learner of the value-decomposition family: it takes a batch of padded episodes from
//! the replay buffer and makes one gradient step on the online network (agent + mixer in one
//! parameter store), then soft-updates the target network. PGL-QMIX, its ablations, QMIX and VDN
//! differ only in the agent body and the mixer they hand in; this file does not know which.
//!
//! The update, for a batch of `B` episodes padded to `T` transitions (`M = B·N` agent rows):
//!
//! ```text
//! Q, h   = agent(obs[0..=T])            online,  [T+1, M, 7], [T+1, M, H]
//! Q', h' = agent'(obs[0..=T])           target
//! q_t    = Q[t, a_t]                    chosen utilities,           t < T
//! a*     = argmax_{avail} Q[t+1]        double-Q: online net selects
//! q'_t+1 = Q'[t+1, a*]                  target net evaluates
//! Q_tot  = mixer(q, h, s)[t]            Q'_tot = mixer'(q', h', s)[t+1]
//! Y_t    = r_t + γ · (1 − terminal_t) · Q'_tot,t+1
//! L      = Σ_t mask_t (Q_tot,t − Y_t)² / Σ mask
//! ```
//!
//! followed by global-norm clipping, Adam, and `θ⁻ ← τθ + (1−τ)θ⁻`. Sequences are unrolled from
//! each episode's start with zero recurrent state; padded steps carry mask 0.

use pgl_nn::heads::{td_loss, TdLoss};
use pgl_nn::optim::{Adam, AdamConfig};
use pgl_nn::par::join;
use pgl_nn::{ParamId, ParamStore};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::agent::{AgentCache, AgentDims, AgentNet, AgentState};
use crate::algo::{AgentKind, AlgoSpec};
use crate::config::TrainConfig;
use crate::error::LearnError;
use crate::mixers::{self, MixInput, Mixer, MixerDims, MixerWidths};
use crate::replay::{EpisodeBatch, N_ACTIONS};

/// Sizes of the problem the networks are built for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NetDims {
    pub n_agents: usize,
    pub obs_dim: usize,
    pub state_dim: usize,
}

/// The online or target network: the agent and the mixer with their layer structure. The
/// parameters live apart, in a [`ParamStore`], so one structure drives both stores.
#[derive(Debug)]
pub struct Network {
    pub agent: AgentNet,
    pub mixer: Box<dyn Mixer>,
}

impl Network {
    /// Builds the network of `spec` and registers its parameters (`agent.*`, `mixer.*`) in a
    /// fresh store initialised from `seed`.
    pub fn build(
        spec: AlgoSpec,
        dims: NetDims,
        cfg: &TrainConfig,
        seed: u64,
    ) -> Result<(Self, ParamStore), LearnError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut ps = ParamStore::new();
        let rnn = match spec.agent {
            AgentKind::Gru => cfg.gru_hidden,
            AgentKind::Lstm | AgentKind::Feedforward => cfg.lstm_hidden,
        };
        let fc = match spec.agent {
            // PyMARL's RNN agent uses one width for its FC and GRU layers.
            AgentKind::Gru => cfg.gru_hidden,
            _ => cfg.fc_hidden,
        };
        let ad = AgentDims {
            obs_dim: dims.obs_dim,
            fc,
            rnn,
        };
        let agent = AgentNet::new(spec.agent, ad, &mut ps, &mut rng)?;
        let md = MixerDims {
            n_agents: dims.n_agents,
            hidden_dim: agent.hidden_dim(),
            state_dim: dims.state_dim,
        };
        let mw = MixerWidths {
            mix_hidden: cfg.lstm_hidden,
            qmix_embed: cfg.qmix_embed,
            hypernet_hidden: cfg.hypernet_hidden,
        };
        let mixer = mixers::build(spec.mixer, md, mw, &mut ps, &mut rng)?;
        Ok((Self { agent, mixer }, ps))
    }
}

/// Diagnostics of one update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UpdateStats {
    pub loss: f32,
    /// Global gradient norm before clipping.
    pub grad_norm: f32,
    /// Mean of the chosen Q_tot over real transitions.
    pub q_tot_mean: f32,
    /// Mean TD target over real transitions.
    pub target_mean: f32,
}

/// Online and target networks, their parameters, and the optimiser.
#[derive(Debug)]
pub struct QLearner {
    pub dims: NetDims,
    pub online: Network,
    pub target_net: Network,
    pub params: ParamStore,
    pub target: ParamStore,
    pub opt: Adam,
    pub updates: u64,
    gamma: f32,
    tau: f32,
    grad_clip: f32,
    /// Updates before which the agent network's gradients are dropped (`freeze_agent_updates`).
    freeze_agent: u64,
    /// The agent network's parameters (`agent.*`).
    agent_ids: Vec<ParamId>,
    cache: AgentCache,
    target_cache: AgentCache,
}

impl QLearner {
    /// Online and target networks start identical (same seed, same layout).
    pub fn new(
        spec: AlgoSpec,
        dims: NetDims,
        cfg: &TrainConfig,
        seed: u64,
    ) -> Result<Self, LearnError> {
        let (online, params) = Network::build(spec, dims, cfg, seed)?;
        let (target_net, target) = Network::build(spec, dims, cfg, seed)?;
        let opt = Adam::new(
            &params,
            AdamConfig {
                lr: cfg.lr,
                ..AdamConfig::default()
            },
        )?;
        let agent_ids = params
            .ids()
            .filter(|&id| params.name(id).starts_with("agent."))
            .collect();
        Ok(Self {
            dims,
            online,
            target_net,
            params,
            target,
            opt,
            updates: 0,
            gamma: cfg.gamma,
            tau: cfg.tau,
            grad_clip: cfg.grad_clip,
            freeze_agent: cfg.freeze_agent_updates,
            agent_ids,
            cache: AgentCache::default(),
            target_cache: AgentCache::default(),
        })
    }

    /// A zero acting state for `rows` agent rows.
    pub fn initial_state(&self, rows: usize) -> AgentState {
        self.online.agent.initial_state(rows)
    }

    /// Acting: `obs [M, obs_dim]` → `Q [M, 7]` with the online network, advancing `state`.
    pub fn act_q(
        &self,
        obs: &[f32],
        state: &mut AgentState,
        scratch: &mut Vec<f32>,
    ) -> Result<Vec<f32>, LearnError> {
        self.online.agent.step(&self.params, obs, state, scratch)
    }

    /// One gradient step on `batch` with learning rate `lr`.
    pub fn update(&mut self, batch: &EpisodeBatch, lr: f32) -> Result<UpdateStats, LearnError> {
        self.update_groups(std::slice::from_ref(batch), lr)
    }

    /// One gradient step on the union of `groups` (the sub-batches of one sampled batch, see
    /// [`crate::replay::ReplayBuffer::sample_groups`]). Every quantity of the update is per
    /// episode (agent rows, mixer sequences, TD errors), so running the groups one after the
    /// other, each padded only to its own longest episode, and weighting each group's loss by
    /// its share of the real transitions gives the loss and gradient of the whole batch padded
    /// to its longest episode, without computing the padding.
    pub fn update_groups(
        &mut self,
        groups: &[EpisodeBatch],
        lr: f32,
    ) -> Result<UpdateStats, LearnError> {
        if groups.is_empty() {
            return Err(LearnError::Shape(
                "an update needs at least one episode".into(),
            ));
        }
        let msums: Vec<f64> = groups
            .iter()
            .map(|g| g.mask.iter().map(|&m| m as f64).sum::<f64>())
            .collect();
        let total: f64 = msums.iter().sum();
        self.params.zero_grad();
        let mut acc = GroupSums::default();
        for (g, msum) in groups.iter().zip(msums) {
            let weight = if total > 0.0 { msum / total } else { 0.0 };
            self.accumulate(g, weight as f32, &mut acc)?;
        }
        if self.updates < self.freeze_agent {
            for &id in &self.agent_ids {
                self.params.grad_mut(id).fill(0.0);
            }
        }
        let grad_norm = self.params.clip_grad_norm(self.grad_clip)?;
        self.opt.step_with_lr(&mut self.params, lr)?;
        self.target.soft_update_from(&self.params, self.tau)?;
        self.updates += 1;
        let msum = total.max(1.0);
        Ok(UpdateStats {
            loss: acc.loss as f32,
            grad_norm,
            q_tot_mean: (acc.q_tot / msum) as f32,
            target_mean: (acc.target / msum) as f32,
        })
    }

    /// Adds `weight ×` the loss gradient of `batch` to the parameter gradients and its
    /// weighted loss and masked sums to `acc`.
    fn accumulate(
        &mut self,
        batch: &EpisodeBatch,
        weight: f32,
        acc: &mut GroupSums,
    ) -> Result<(), LearnError> {
        let s = batch.shape;
        if s.n_agents != self.dims.n_agents
            || s.obs_dim != self.dims.obs_dim
            || s.state_dim != self.dims.state_dim
        {
            return Err(LearnError::Shape(format!(
                "batch {s:?} for network {:?}",
                self.dims
            )));
        }
        let (t, b, n) = (batch.t_max, batch.batch, s.n_agents);
        let m = b * n;
        let a = N_ACTIONS;
        let t1 = t + 1;
        // The online and target passes share nothing: side by side, a thread each.
        let (online, params, cache) = (&self.online.agent, &self.params, &mut self.cache);
        let (target, tparams, tcache) =
            (&self.target_net.agent, &self.target, &mut self.target_cache);
        let (out, tout) = join(
            || online.forward_seq(params, t1, m, &batch.obs, cache),
            || target.infer_seq(tparams, t1, m, &batch.obs, tcache),
        );
        let (out, tout) = (out?, tout?);
        let h = self.online.agent.hidden_dim();

        // Chosen utilities q_t [T, B, N] and double-Q target utilities q'_{t+1} [T+1, B, N].
        let mut q_taken = vec![0.0; t * m];
        let mut q_next = vec![0.0; t1 * m];
        for step in 0..t {
            for r in 0..m {
                let act = batch.actions[step * m + r] as usize;
                q_taken[step * m + r] = out.q[(step * m + r) * a + act];
                let row = (step + 1) * m + r;
                let av = &batch.avail[row * a..(row + 1) * a];
                let qo = &out.q[row * a..(row + 1) * a];
                let mut best = usize::MAX;
                for k in 0..a {
                    if av[k] != 0 && (best == usize::MAX || qo[k] > qo[best]) {
                        best = k;
                    }
                }
                // A row with no available action (never produced by the env) bootstraps from 0.
                q_next[row] = if best == usize::MAX {
                    0.0
                } else {
                    tout.q[row * a + best]
                };
            }
        }
        let sd = s.state_dim;
        let (mixer, tmixer) = (&mut self.online.mixer, &mut self.target_net.mixer);
        let (q_tot, tq_tot) = join(
            || {
                let input = MixInput {
                    t,
                    b,
                    q: &q_taken,
                    hidden: &out.hidden[..t * m * h],
                    state: &batch.state[..t * b * sd],
                };
                mixer.forward(params, &input, true)
            },
            || {
                let input = MixInput {
                    t: t1,
                    b,
                    q: &q_next,
                    hidden: &tout.hidden,
                    state: &batch.state,
                };
                tmixer.forward(tparams, &input, false)
            },
        );
        let (q_tot, tq_tot) = (q_tot?, tq_tot?);
        let y: Vec<f32> = (0..t * b)
            .map(|k| batch.reward[k] + self.gamma * batch.not_done[k] * tq_tot[b + k])
            .collect();
        let mut dq_tot = vec![0.0; t * b];
        let loss = td_loss(TdLoss::Mse, &q_tot, &y, &batch.mask, Some(&mut dq_tot))?;
        if weight != 1.0 {
            dq_tot.iter_mut().for_each(|d| *d *= weight);
        }

        let g = self.online.mixer.backward(&mut self.params, &dq_tot)?;
        let mut dq_all = vec![0.0; t1 * m * a];
        for k in 0..t * m {
            dq_all[k * a + batch.actions[k] as usize] = g.dq[k];
        }
        let dh_all = g.dhidden.map(|dh| {
            let mut full = vec![0.0; t1 * m * h];
            full[..dh.len()].copy_from_slice(&dh);
            full
        });
        self.online.agent.backward_seq(
            &mut self.params,
            &mut self.cache,
            &dq_all,
            dh_all.as_deref(),
        )?;
        let masked = |v: &[f32]| {
            v.iter()
                .zip(&batch.mask)
                .map(|(x, m)| (x * m) as f64)
                .sum::<f64>()
        };
        acc.loss += loss as f64 * weight as f64;
        acc.q_tot += masked(&q_tot);
        acc.target += masked(&y);
        Ok(())
    }
}

/// Running sums of [`QLearner::update_groups`] over its groups.
#[derive(Default)]
struct GroupSums {
    /// Σ_groups weight · loss.
    loss: f64,
    /// Σ mask · Q_tot.
    q_tot: f64,
    /// Σ mask · y.
    target: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algo::Algo;
    use crate::replay::{Episode, EpisodeShape, ReplayBuffer};
    use rand::Rng;

    /// A two-step chain per agent, data from a uniformly random policy. The observation is a
    /// one-hot of the step, the agent id and the agent's previous action (the environment's
    /// convention). The team reward, paid only at the last step, counts the agents that played
    /// action `2 + i` at step 0 and then action 4: step 0 can only be learned by bootstrapping
    /// through the mixer from step 1.
    const OD: usize = 3 + 2 + 7;
    fn chain_episode(rng: &mut ChaCha8Rng, n: usize) -> Episode {
        let actions: Vec<u8> = (0..2 * n).map(|_| rng.gen_range(0..7)).collect();
        let mut obs = vec![0.0; 3 * n * OD];
        for t in 0..3 {
            for i in 0..n {
                let o = &mut obs[(t * n + i) * OD..(t * n + i + 1) * OD];
                o[t] = 1.0;
                o[3 + i] = 1.0;
                if t > 0 {
                    o[5 + actions[(t - 1) * n + i] as usize] = 1.0;
                }
            }
        }
        let r = (0..n)
            .filter(|&i| actions[i] as usize == 2 + i && actions[n + i] == 4)
            .count() as f32;
        Episode {
            len: 2,
            obs,
            state: vec![0.0; 3 * 2],
            avail: vec![1; 3 * n * N_ACTIONS],
            actions,
            reward: vec![0.0, r],
            terminated: true,
        }
    }

    #[test]
    fn a_frozen_agent_keeps_its_parameters_while_the_mixer_learns() {
        let n = 2;
        let shape = EpisodeShape {
            n_agents: n,
            obs_dim: OD,
            state_dim: 2,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut buf = ReplayBuffer::new(64, shape);
        for _ in 0..64 {
            buf.push(chain_episode(&mut rng, n)).unwrap();
        }
        let cfg = TrainConfig {
            lstm_hidden: 8,
            fc_hidden: 8,
            freeze_agent_updates: 2,
            ..TrainConfig::default()
        };
        let dims = NetDims {
            n_agents: n,
            obs_dim: OD,
            state_dim: 2,
        };
        let mut l = QLearner::new(Algo::PglQmix.spec(), dims, &cfg, 1).unwrap();
        let part = |l: &QLearner, agent: bool| -> Vec<f32> {
            l.params
                .ids()
                .filter(|&id| l.params.name(id).starts_with("agent.") == agent)
                .flat_map(|id| l.params.value(id).to_vec())
                .collect()
        };
        let (agent0, mixer0) = (part(&l, true), part(&l, false));
        for _ in 0..2 {
            let b = buf.sample(16, &mut rng).unwrap();
            l.update(&b, cfg.lr).unwrap();
        }
        assert_eq!(part(&l, true), agent0, "the agent moved while frozen");
        assert_ne!(part(&l, false), mixer0, "the mixer did not learn");
        let b = buf.sample(16, &mut rng).unwrap();
        l.update(&b, cfg.lr).unwrap();
        assert_ne!(
            part(&l, true),
            agent0,
            "the agent did not learn after the freeze"
        );
    }

    #[test]
    fn every_variant_learns_a_delayed_reward_chain() {
        let (n, od) = (2, OD);
        let shape = EpisodeShape {
            n_agents: n,
            obs_dim: od,
            state_dim: 2,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut buf = ReplayBuffer::new(4000, shape);
        for _ in 0..4000 {
            buf.push(chain_episode(&mut rng, n)).unwrap();
        }
        for algo in Algo::ALL {
            let cfg = TrainConfig {
                algo,
                lstm_hidden: 16,
                fc_hidden: 16,
                gru_hidden: 16,
                qmix_embed: 8,
                hypernet_hidden: 8,
                tau: 0.05,
                lr: 3e-3,
                ..TrainConfig::default()
            };
            let dims = NetDims {
                n_agents: n,
                obs_dim: od,
                state_dim: 2,
            };
            let mut l = QLearner::new(algo.spec(), dims, &cfg, 1).unwrap();
            for _ in 0..400 {
                let b = buf.sample(64, &mut rng).unwrap();
                l.update(&b, cfg.lr).unwrap();
            }
            // Acting greedily: step 0, then step 1 after the greedy step-0 actions.
            let mut ep = chain_episode(&mut rng, n);
            for i in 0..n {
                let o = &mut ep.obs[(n + i) * od..(n + i + 1) * od];
                o[5..].fill(0.0);
                o[5 + 2 + i] = 1.0;
            }
            let mut st = l.initial_state(n);
            let mut scratch = Vec::new();
            for (t, want) in [(0usize, [2usize, 3]), (1, [4, 4])] {
                let q = l
                    .act_q(&ep.obs[t * n * od..(t + 1) * n * od], &mut st, &mut scratch)
                    .unwrap();
                for i in 0..n {
                    let row = &q[i * 7..(i + 1) * 7];
                    let best = (0..7).max_by(|&a, &b| row[a].total_cmp(&row[b])).unwrap();
                    assert_eq!(best, want[i], "{algo}: step {t} agent {i} q {row:?}");
                }
            }
        }
    }

    /// An episode of random length 1..=6 with random observations, states, actions and
    /// rewards (terminated or truncated at random).
    fn random_episode(rng: &mut ChaCha8Rng, n: usize, od: usize, sd: usize) -> Episode {
        let len = rng.gen_range(1..=6);
        Episode {
            len,
            obs: (0..(len + 1) * n * od)
                .map(|_| rng.gen_range(-1.0..1.0))
                .collect(),
            state: (0..(len + 1) * sd)
                .map(|_| rng.gen_range(-1.0..1.0))
                .collect(),
            avail: (0..(len + 1) * n * N_ACTIONS)
                .map(|k| u8::from(k % N_ACTIONS == 6 || rng.gen_bool(0.7)))
                .collect(),
            actions: (0..len * n).map(|_| rng.gen_range(0..7)).collect(),
            reward: (0..len).map(|_| rng.gen_range(-1.0..1.0)).collect(),
            terminated: rng.gen_bool(0.5),
        }
    }

    #[test]
    fn grouped_updates_equal_the_padded_batch_for_every_variant() {
        let (n, od, sd) = (3, 9, 5);
        let shape = EpisodeShape {
            n_agents: n,
            obs_dim: od,
            state_dim: sd,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut buf = ReplayBuffer::new(64, shape);
        for _ in 0..64 {
            buf.push(random_episode(&mut rng, n, od, sd)).unwrap();
        }
        let dims = NetDims {
            n_agents: n,
            obs_dim: od,
            state_dim: sd,
        };
        for algo in Algo::ALL {
            let cfg = TrainConfig {
                algo,
                lstm_hidden: 8,
                fc_hidden: 8,
                gru_hidden: 8,
                qmix_embed: 4,
                hypernet_hidden: 4,
                ..TrainConfig::default()
            };
            let mut whole = QLearner::new(algo.spec(), dims, &cfg, 3).unwrap();
            let mut grouped = QLearner::new(algo.spec(), dims, &cfg, 3).unwrap();
            for round in 0..3u64 {
                let single = buf
                    .sample_groups(24, 0, &mut ChaCha8Rng::seed_from_u64(round))
                    .unwrap();
                let groups = buf
                    .sample_groups(24, 5, &mut ChaCha8Rng::seed_from_u64(round))
                    .unwrap();
                assert_eq!(single.len(), 1);
                assert_eq!(groups.len(), 5);
                // Same episodes: the same transitions, rewards and sums.
                let count =
                    |v: &[EpisodeBatch]| v.iter().map(|g| g.mask.iter().sum::<f32>()).sum::<f32>();
                assert_eq!(count(&single), count(&groups));
                assert!(groups.windows(2).all(|w| w[0].t_max >= w[1].t_max));
                let a = whole.update_groups(&single, cfg.lr).unwrap();
                let b = grouped.update_groups(&groups, cfg.lr).unwrap();
                let close = |x: f32, y: f32| (x - y).abs() <= 1e-5 * (1.0 + x.abs().max(y.abs()));
                assert!(
                    close(a.loss, b.loss),
                    "{algo} round {round}: loss {} vs {}",
                    a.loss,
                    b.loss
                );
                assert!(
                    close(a.grad_norm, b.grad_norm),
                    "{algo}: grad norm {} vs {}",
                    a.grad_norm,
                    b.grad_norm
                );
                assert!(close(a.q_tot_mean, b.q_tot_mean) && close(a.target_mean, b.target_mean));
                for (k, (x, y)) in whole
                    .params
                    .grads()
                    .iter()
                    .zip(grouped.params.grads())
                    .enumerate()
                {
                    assert!(
                        (x - y).abs() <= 1e-5 * (1.0 + x.abs()),
                        "{algo}: grad {k}: {x} vs {y}"
                    );
                }
            }
        }
    }
}
