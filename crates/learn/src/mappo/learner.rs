//! The MAPPO learner: actor and critic with their own parameters and Adam optimisers, the value
//! normaliser, acting (sampling from the masked policy) and the PPO update over a rollout:
//! GAE on denormalised values, advantages normalised over active agents, the rollout cut into
//! chunks of `data_chunk_length` steps that start from the stored recurrent states, then
//! `ppo_epochs` passes of `num_mini_batch` minibatches of chunks, each one clipped-surrogate +
//! entropy step for the actor and one clipped Huber value step for the critic, gradients clipped
//! by global norm separately (rMAPPO's `r_mappo.py` update, written out).

use pgl_nn::heads::{gather, gather_backward};
use pgl_nn::par::join;
use pgl_nn::policy::{
    categorical_entropy, clipped_huber_value_loss, masked_log_softmax, masked_log_softmax_backward,
    ppo_clip_loss,
};
use pgl_nn::{Adam, AdamConfig, ParamStore};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::chunks::{build_chunks, normalise_advantages, Chunks};
use super::config::{CriticInput, MappoConfig};
use super::gae::gae;
use super::nets::{NetCache, RecurrentNet};
use super::storage::Storage;
use super::value_norm::ValueNorm;
use crate::agent::AgentState;
use crate::config::TrainConfig;
use crate::error::LearnError;
use crate::evaluate::GreedyActor;
use crate::q_learner::NetDims;
use crate::replay::N_ACTIONS;

/// Averages over the minibatch steps of one update.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStats {
    pub policy_loss: f32,
    pub value_loss: f32,
    pub entropy: f32,
    pub clip_fraction: f32,
    pub actor_grad_norm: f32,
    pub critic_grad_norm: f32,
}

/// Actor, critic, optimisers and value normaliser.
#[derive(Clone, Debug)]
pub struct MappoLearner {
    pub cfg: MappoConfig,
    pub gamma: f32,
    pub dims: NetDims,
    pub actor: RecurrentNet,
    pub critic: RecurrentNet,
    pub actor_ps: ParamStore,
    pub critic_ps: ParamStore,
    pub actor_opt: Adam,
    pub critic_opt: Adam,
    pub value_norm: ValueNorm,
    /// Gradient steps taken (minibatches × epochs × updates).
    pub updates: u64,
}

impl MappoLearner {
    /// Fresh networks for `dims` from `seed` (actor and critic from their own streams).
    pub fn new(cfg: &TrainConfig, dims: NetDims, seed: u64) -> Result<Self, LearnError> {
        let m = cfg.mappo.clone();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (mut actor_ps, mut critic_ps) = (ParamStore::new(), ParamStore::new());
        let actor = RecurrentNet::new(
            &mut actor_ps,
            "actor",
            dims.obs_dim,
            m.hidden,
            N_ACTIONS,
            m.cell,
            m.layer_norm,
            0.01,
            &mut rng,
        )?;
        let critic_dim = match m.critic_input {
            CriticInput::State => dims.state_dim,
            CriticInput::StateAndObs => dims.state_dim + dims.obs_dim,
        };
        let critic = RecurrentNet::new(
            &mut critic_ps,
            "critic",
            critic_dim,
            m.hidden,
            1,
            m.cell,
            m.layer_norm,
            1.0,
            &mut rng,
        )?;
        let adam = |lr| AdamConfig {
            lr,
            eps: m.adam_eps,
            ..AdamConfig::default()
        };
        Ok(Self {
            actor_opt: Adam::new(&actor_ps, adam(m.actor_lr))?,
            critic_opt: Adam::new(&critic_ps, adam(m.critic_lr))?,
            cfg: m,
            gamma: cfg.gamma,
            dims,
            actor,
            critic,
            actor_ps,
            critic_ps,
            value_norm: ValueNorm::default(),
            updates: 0,
        })
    }

    /// Width of a critic input row.
    pub fn critic_dim(&self) -> usize {
        self.critic.in_dim
    }

    /// Critic inputs `[B·N, critic_dim]` from observations `[B·N, obs]` and states `[B, state]`.
    pub fn critic_inputs(&self, obs: &[f32], state: &[f32], out: &mut Vec<f32>) {
        let (n, od, sd) = (self.dims.n_agents, self.dims.obs_dim, self.dims.state_dim);
        out.clear();
        for (k, s) in state.chunks_exact(sd).enumerate() {
            for i in 0..n {
                out.extend_from_slice(s);
                if self.cfg.critic_input == CriticInput::StateAndObs {
                    let r = k * n + i;
                    out.extend_from_slice(&obs[r * od..(r + 1) * od]);
                }
            }
        }
    }

    /// Actor step: logits `[rows, 7]`, advancing `state`.
    pub fn act_logits(
        &self,
        obs: &[f32],
        state: &mut AgentState,
        scratch: &mut Vec<f32>,
    ) -> Result<Vec<f32>, LearnError> {
        self.actor.step(&self.actor_ps, obs, state, scratch)
    }

    /// Critic step: one (normalised) value per row, advancing `state`.
    pub fn values(
        &self,
        critic_in: &[f32],
        state: &mut AgentState,
        scratch: &mut Vec<f32>,
    ) -> Result<Vec<f32>, LearnError> {
        self.critic.step(&self.critic_ps, critic_in, state, scratch)
    }

    /// PPO update on a full rollout; empties nothing (the trainer clears the storage).
    pub fn update(
        &mut self,
        st: &Storage,
        rng: &mut ChaCha8Rng,
    ) -> Result<UpdateStats, LearnError> {
        let (t_len, rows) = (st.t_len, st.rows);
        let tr = t_len * rows;
        if st.len != t_len || st.values.len() != tr + rows {
            return Err(LearnError::Shape(format!(
                "MAPPO update needs a full rollout of {t_len} steps with the last values, got {} steps and {} values",
                st.len,
                st.values.len()
            )));
        }
        let (mut values, mut finals) = (st.values.clone(), st.final_values.clone());
        if self.cfg.value_norm {
            self.value_norm.denormalize(&mut values);
            self.value_norm.denormalize(&mut finals);
        }
        let (mut adv, mut ret) = (vec![0.0; tr], vec![0.0; tr]);
        gae(
            t_len,
            rows,
            &st.rewards,
            &values,
            &st.ends,
            &finals,
            self.gamma,
            self.cfg.gae_lambda,
            &mut adv,
            &mut ret,
        );
        if self.cfg.value_norm {
            self.value_norm.update(&ret);
            self.value_norm.normalize(&mut ret);
        }
        normalise_advantages(&mut adv, &st.active);

        let l = self.cfg.data_chunk_length;
        let n_chunks = (t_len / l) * rows;
        let mut ids: Vec<usize> = (0..n_chunks).collect();
        let n_mb = self.cfg.num_mini_batch.min(n_chunks).max(1);
        let mut stats = UpdateStats::default();
        let mut steps = 0usize;
        for _ in 0..self.cfg.ppo_epochs {
            if n_mb > 1 {
                ids.shuffle(rng);
            }
            for mb in 0..n_mb {
                let part = &ids[mb * n_chunks / n_mb..(mb + 1) * n_chunks / n_mb];
                let ch = build_chunks(st, l, part, &adv, &ret);
                let s = self.step_on(&ch, l)?;
                stats.policy_loss += s.policy_loss;
                stats.value_loss += s.value_loss;
                stats.entropy += s.entropy;
                stats.clip_fraction += s.clip_fraction;
                stats.actor_grad_norm += s.actor_grad_norm;
                stats.critic_grad_norm += s.critic_grad_norm;
                steps += 1;
                self.updates += 1;
            }
        }
        let k = 1.0 / steps.max(1) as f32;
        stats.policy_loss *= k;
        stats.value_loss *= k;
        stats.entropy *= k;
        stats.clip_fraction *= k;
        stats.actor_grad_norm *= k;
        stats.critic_grad_norm *= k;
        Ok(stats)
    }

    /// Actor and critic losses of one minibatch with their gradients in the stores (after
    /// `zero_grad`), before clipping. Returns (policy loss incl. entropy term, value loss,
    /// mean entropy, clip fraction). The two networks share nothing, so their passes run side
    /// by side (`pgl_nn::par::join`), with the bits of running them in turn.
    fn losses_and_grads(
        &mut self,
        ch: &Chunks,
        l: usize,
    ) -> Result<(f32, f32, f32, f32), LearnError> {
        let cfg = &self.cfg;
        let (actor, actor_ps) = (&self.actor, &mut self.actor_ps);
        let (critic, critic_ps) = (&self.critic, &mut self.critic_ps);
        let (policy, value) = join(
            || actor_loss_and_grads(actor, actor_ps, cfg, ch, l),
            || critic_loss_and_grads(critic, critic_ps, cfg, ch, l),
        );
        let (ploss, ent, clip_frac) = policy?;
        let vloss = value?;
        Ok((
            ploss - cfg.entropy_coef * ent,
            cfg.value_loss_coef * vloss,
            ent,
            clip_frac,
        ))
    }

    fn step_on(&mut self, ch: &Chunks, l: usize) -> Result<UpdateStats, LearnError> {
        let (ploss, vloss, ent, clip_fraction) = self.losses_and_grads(ch, l)?;
        let actor_grad_norm = self.actor_ps.clip_grad_norm(self.cfg.grad_clip)?;
        self.actor_opt.step(&mut self.actor_ps)?;
        let critic_grad_norm = self.critic_ps.clip_grad_norm(self.cfg.grad_clip)?;
        self.critic_opt.step(&mut self.critic_ps)?;
        Ok(UpdateStats {
            policy_loss: ploss,
            value_loss: vloss,
            entropy: ent,
            clip_fraction,
            actor_grad_norm,
            critic_grad_norm,
        })
    }
}

impl GreedyActor for MappoLearner {
    fn initial_state(&self, rows: usize) -> AgentState {
        self.actor.initial_state(rows)
    }

    /// The actor's logits: their argmax over the available actions is the masked policy's.
    fn act_scores(
        &self,
        obs: &[f32],
        state: &mut AgentState,
        scratch: &mut Vec<f32>,
    ) -> Result<Vec<f32>, LearnError> {
        self.act_logits(obs, state, scratch)
    }
}

/// Samples one action per row from the masked policy given by `logits [R, 7]` and `avail
/// [R, 7]` (1.0 / 0.0): writes the actions and their log-probabilities. An unavailable action
/// has probability exactly 0 and is never drawn; a row without an available action is an error.
pub fn sample_actions(
    logits: &[f32],
    avail: &[f32],
    rng: &mut ChaCha8Rng,
    actions: &mut Vec<usize>,
    logp: &mut Vec<f32>,
) -> Result<(), LearnError> {
    let av: Vec<bool> = avail.iter().map(|&a| a > 0.5).collect();
    let mut lp = vec![0.0; logits.len()];
    masked_log_softmax(logits, N_ACTIONS, Some(&av), &mut lp)?;
    actions.clear();
    logp.clear();
    for (r, row) in lp.chunks_exact(N_ACTIONS).enumerate() {
        let u: f32 = rng.gen();
        let mut acc = 0.0f32;
        let mut pick = None;
        for (a, &l) in row.iter().enumerate() {
            if av[r * N_ACTIONS + a] {
                acc += l.exp();
                pick = Some(a);
                if u < acc {
                    break;
                }
            }
        }
        // masked_log_softmax rejected rows without an available action, so `pick` is set.
        let a = pick.unwrap_or(pgl_env::Action::Stay as usize);
        actions.push(a);
        logp.push(row[a]);
    }
    Ok(())
}

/// Actor: clipped surrogate + entropy bonus over active agents, gradients into `ps` (zeroed
/// first). Returns (surrogate loss, mean entropy, clip fraction).
fn actor_loss_and_grads(
    actor: &RecurrentNet,
    ps: &mut ParamStore,
    cfg: &MappoConfig,
    ch: &Chunks,
    l: usize,
) -> Result<(f32, f32, f32), LearnError> {
    let n = l * ch.k;
    let a = N_ACTIONS;
    ps.zero_grad();
    let mut cache = NetCache::default();
    actor.forward_seq(
        ps,
        l,
        ch.k,
        &ch.actor_in,
        &ch.actor_h,
        &ch.actor_c,
        &ch.mask,
        &mut cache,
    )?;
    let mut lp = vec![0.0; n * a];
    masked_log_softmax(&cache.out, a, Some(&ch.avail), &mut lp)?;
    let mut chosen = vec![0.0; n];
    gather(&lp, a, &ch.actions, &mut chosen)?;
    let mut dchosen = vec![0.0; n];
    let (ploss, clip_frac) = ppo_clip_loss(
        &chosen,
        &ch.logp,
        &ch.adv,
        &ch.active,
        cfg.clip,
        &mut dchosen,
    )?;
    let mut dlp = vec![0.0; n * a];
    gather_backward(&dchosen, a, &ch.actions, &mut dlp)?;
    let mut dz = vec![0.0; n * a];
    masked_log_softmax_backward(&lp, a, &dlp, &mut dz)?;
    let msum: f32 = ch.active.iter().sum();
    let inv = if msum > 0.0 { 1.0 / msum } else { 0.0 };
    let w: Vec<f32> = ch
        .active
        .iter()
        .map(|m| -cfg.entropy_coef * m * inv)
        .collect();
    let mut h = vec![0.0; n];
    categorical_entropy(&lp, a, &mut h, Some((&w, &mut dz)))?;
    let ent = h.iter().zip(&ch.active).map(|(h, m)| h * m).sum::<f32>() * inv;
    actor.backward_seq(ps, &dz, &mut cache)?;
    Ok((ploss, ent, clip_frac))
}

/// Critic: clipped Huber loss against the (normalised) returns, gradients (scaled by the value
/// loss coefficient) into `ps` (zeroed first). Returns the unscaled loss.
fn critic_loss_and_grads(
    critic: &RecurrentNet,
    ps: &mut ParamStore,
    cfg: &MappoConfig,
    ch: &Chunks,
    l: usize,
) -> Result<f32, LearnError> {
    let n = l * ch.k;
    ps.zero_grad();
    let mut cache = NetCache::default();
    critic.forward_seq(
        ps,
        l,
        ch.k,
        &ch.critic_in,
        &ch.critic_h,
        &ch.critic_c,
        &ch.mask,
        &mut cache,
    )?;
    let mut dv = vec![0.0; n];
    let vloss = clipped_huber_value_loss(
        &cache.out,
        &ch.values,
        &ch.ret,
        &vec![1.0; n],
        cfg.clip,
        cfg.huber_delta,
        &mut dv,
    )?;
    dv.iter_mut().for_each(|d| *d *= cfg.value_loss_coef);
    critic.backward_seq(ps, &dv, &mut cache)?;
    Ok(vloss)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mappo::gae::StepEnd;
    use crate::mappo::storage::StepRecord;
    use crate::mappo::CellKind;
    use pgl_nn::gradcheck::{check_params, GradCheckConfig};
    use rand::Rng;

    fn randv(rng: &mut ChaCha8Rng, n: usize, s: f32) -> Vec<f32> {
        (0..n).map(|_| rng.gen_range(-s..s)).collect()
    }

    /// A random full rollout (T = 4, 3 agent rows, a reset in the middle) for a tiny learner.
    fn setup(cell: CellKind) -> (MappoLearner, Chunks) {
        let mut cfg = TrainConfig::default();
        cfg.mappo.hidden = 6;
        cfg.mappo.cell = cell;
        cfg.mappo.critic_input = CriticInput::StateAndObs;
        cfg.mappo.data_chunk_length = 2;
        cfg.mappo.huber_delta = 0.5;
        let dims = NetDims {
            n_agents: 3,
            obs_dim: 5,
            state_dim: 4,
        };
        let learner = MappoLearner::new(&cfg, dims, 9).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let (t, rows, h) = (4, 3, 6);
        let mut st = Storage::new(t, rows, 5, 9, h);
        let lstm = cell == CellKind::Lstm;
        for step in 0..t {
            let mut avail: Vec<f32> = (0..rows * N_ACTIONS)
                .map(|_| (rng.gen::<f32>() < 0.7) as u8 as f32)
                .collect();
            avail[N_ACTIONS - 1..]
                .iter_mut()
                .step_by(N_ACTIONS)
                .for_each(|a| *a = 1.0);
            let logits = randv(&mut rng, rows * N_ACTIONS, 1.0);
            let (mut actions, mut logp) = (Vec::new(), Vec::new());
            sample_actions(&logits, &avail, &mut rng, &mut actions, &mut logp).unwrap();
            // Old log-probabilities off the current policy, so that some ratios are clipped.
            let logp: Vec<f32> = logp.iter().map(|l| l + rng.gen_range(-0.4..0.4)).collect();
            let state = |rng: &mut ChaCha8Rng| AgentState {
                rows,
                h: randv(rng, rows * h, 0.5),
                c: if lstm {
                    randv(rng, rows * h, 0.5)
                } else {
                    Vec::new()
                },
            };
            let (a, c) = (state(&mut rng), state(&mut rng));
            st.push_step(&StepRecord {
                actor_in: &randv(&mut rng, rows * 5, 1.0),
                critic_in: &randv(&mut rng, rows * 9, 1.0),
                avail: &avail,
                actions: &actions,
                logp: &logp,
                values: &randv(&mut rng, rows, 1.0),
                masks: &[1.0, if step == 1 { 0.0 } else { 1.0 }, 1.0],
                actor_state: &a,
                critic_state: &c,
            });
            st.push_outcome(&[0.1; 3], &[StepEnd::Continue; 3], &[0.0; 3]);
        }
        st.push_last_values(&[0.0; 3]);
        let n = t * rows;
        let adv = randv(&mut rng, n, 1.0);
        let ret = randv(&mut rng, n, 2.0);
        let ids: Vec<usize> = (0..(t / 2) * rows).collect();
        (learner, build_chunks(&st, 2, &ids, &adv, &ret))
    }

    /// The whole actor loss (clipped surrogate + entropy through log-softmax, head, GRU/LSTM over
    /// chunks with a reset, ReLU, FC, LayerNorm) and the whole critic loss (clipped Huber)
    /// against central differences of every parameter.
    #[test]
    fn update_gradients_match_finite_differences() {
        for cell in [CellKind::Gru, CellKind::Lstm] {
            let (mut l, ch) = setup(cell);
            // Some ratios are clipped and some are not: both branches are checked.
            let (_, _, _, frac) = l.losses_and_grads(&ch, 2).unwrap();
            assert!(frac > 0.05 && frac < 0.95, "clip fraction {frac}");
            let cfg = GradCheckConfig {
                eps: 1e-3,
                max_per_tensor: 12,
                ..GradCheckConfig::default()
            };
            let mut ps = l.actor_ps.clone();
            let r = check_params(&mut ps, cfg, |ps, _| {
                std::mem::swap(&mut l.actor_ps, ps);
                let (p, _, _, _) = l.losses_and_grads(&ch, 2).unwrap();
                std::mem::swap(&mut l.actor_ps, ps);
                p as f64
            });
            assert!(
                r.passed(),
                "{cell:?} actor: {:?}",
                &r.mismatches[..r.mismatches.len().min(4)]
            );
            let mut ps = l.critic_ps.clone();
            let r = check_params(&mut ps, cfg, |ps, _| {
                std::mem::swap(&mut l.critic_ps, ps);
                let (_, v, _, _) = l.losses_and_grads(&ch, 2).unwrap();
                std::mem::swap(&mut l.critic_ps, ps);
                v as f64
            });
            assert!(
                r.passed(),
                "{cell:?} critic: {:?}",
                &r.mismatches[..r.mismatches.len().min(4)]
            );
        }
    }

    /// Over many draws, an unavailable action is never sampled, and the available ones come
    /// with the frequencies of the masked softmax.
    #[test]
    fn masked_actions_are_never_sampled() {
        let logits = [0.0, 3.0, 0.5, 0.5, 9.0, 0.0, 0.0];
        let avail = [1.0, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut seen = [0usize; 7];
        let (mut a, mut lp) = (Vec::new(), Vec::new());
        for _ in 0..20_000 {
            sample_actions(&logits, &avail, &mut rng, &mut a, &mut lp).unwrap();
            seen[a[0]] += 1;
        }
        assert_eq!((seen[1], seen[4]), (0, 0), "{seen:?}");
        // p(2) = e^0.5 / (3 + 2e^0.5) ≈ 0.262.
        let z = 3.0 + 2.0 * 0.5f64.exp();
        let p2 = seen[2] as f64 / 20_000.0;
        assert!((p2 - 0.5f64.exp() / z).abs() < 0.015, "{p2}");
        assert!(sample_actions(&logits, &[0.0; 7], &mut rng, &mut a, &mut lp).is_err());
    }
}
