//! The agent network, shared by all UAVs (the agent id is part of the observation). It runs in
//! two places of the data flow: in the rollout and the evaluation, one step at a time with a
//! carried recurrent state for all agents of all environments in one call ([`AgentNet::step`]);
//! and in the learner, over whole padded episode batches `[T, B·N, obs_dim]` with a backward pass
//! ([`AgentNet::forward_seq`], [`AgentNet::backward_seq`]).
//!
//! Bodies ([`AgentKind`]):
//! - `Lstm` (PGL-QMIX's individual prior LSTM): FC 128 + ReLU → LSTM 128 → FC 128 + ReLU → Q.
//! - `Feedforward` (No-iLSTM): the LSTM replaced by FC 128 + ReLU.
//! - `Gru` (PyMARL's RNN agent of QMIX and VDN): FC + ReLU → GRU → Q.
//!
//! The "hidden state" handed to the mixer is the recurrent layer's output (the FC layer in its
//! place for `Feedforward`).

use pgl_nn::{Activation, Gru, GruCache, Lstm, LstmCache, ParamStore};
use rand_chacha::ChaCha8Rng;

use crate::algo::AgentKind;
use crate::error::LearnError;
use crate::ff::{FfCache, FfStack};
use crate::replay::N_ACTIONS;

/// Widths of the agent network.
#[derive(Clone, Copy, Debug)]
pub struct AgentDims {
    pub obs_dim: usize,
    /// FC width (Table 1: 128).
    pub fc: usize,
    /// Recurrent width (LSTM: Table 1's 128; GRU: PyMARL's 64).
    pub rnn: usize,
}

#[derive(Clone, Debug)]
enum Rec {
    None,
    Lstm(Lstm),
    Gru(Gru),
}

/// The shared agent network; parameters live under `agent.*` in a [`ParamStore`].
#[derive(Clone, Debug)]
pub struct AgentNet {
    kind: AgentKind,
    pre: FfStack,
    rec: Rec,
    post: FfStack,
    hidden_dim: usize,
}

/// What [`AgentNet::backward_seq`] needs from the training forward.
#[derive(Debug, Default)]
pub struct AgentCache {
    t: usize,
    m: usize,
    pre: FfCache,
    lstm: LstmCache,
    gru: GruCache,
    post: FfCache,
    /// Scratch of [`AgentNet::infer_seq`]'s LSTM.
    infer: Vec<f32>,
}

/// Outputs of a sequence forward.
#[derive(Clone, Debug)]
pub struct AgentOut {
    /// `[T, M, 7]` utilities of every action.
    pub q: Vec<f32>,
    /// `[T, M, H]` hidden states (the mixer's input).
    pub hidden: Vec<f32>,
}

/// The carried recurrent state of `M` agent rows during acting.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentState {
    pub rows: usize,
    /// `[M, H]` (empty for the feedforward agent).
    pub h: Vec<f32>,
    /// `[M, H]` LSTM cell state (empty otherwise).
    pub c: Vec<f32>,
}

impl AgentState {
    /// Zeroes the state of rows `[start, start + len)` (an episode that just reset).
    pub fn reset_rows(&mut self, start: usize, len: usize) {
        for v in [&mut self.h, &mut self.c] {
            if !v.is_empty() {
                let hd = v.len() / self.rows;
                v[start * hd..(start + len) * hd].fill(0.0);
            }
        }
    }
}

impl AgentNet {
    pub fn new(
        kind: AgentKind,
        d: AgentDims,
        ps: &mut ParamStore,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, LearnError> {
        use Activation::{Identity, Relu};
        let a = N_ACTIONS;
        let (pre, rec, post, hidden_dim) = match kind {
            AgentKind::Lstm => (
                FfStack::new(ps, &[("agent.fc1", d.obs_dim, d.fc, Relu)], rng)?,
                Rec::Lstm(Lstm::new(ps, "agent.rnn", d.fc, d.rnn, rng)?),
                FfStack::new(
                    ps,
                    &[
                        ("agent.fc2", d.rnn, d.fc, Relu),
                        ("agent.q", d.fc, a, Identity),
                    ],
                    rng,
                )?,
                d.rnn,
            ),
            AgentKind::Feedforward => (
                FfStack::new(
                    ps,
                    &[
                        ("agent.fc1", d.obs_dim, d.fc, Relu),
                        ("agent.fc_mid", d.fc, d.rnn, Relu),
                    ],
                    rng,
                )?,
                Rec::None,
                FfStack::new(
                    ps,
                    &[
                        ("agent.fc2", d.rnn, d.fc, Relu),
                        ("agent.q", d.fc, a, Identity),
                    ],
                    rng,
                )?,
                d.rnn,
            ),
            AgentKind::Gru => (
                FfStack::new(ps, &[("agent.fc1", d.obs_dim, d.fc, Relu)], rng)?,
                Rec::Gru(Gru::new(ps, "agent.rnn", d.fc, d.rnn, rng)?),
                FfStack::new(ps, &[("agent.q", d.rnn, a, Identity)], rng)?,
                d.rnn,
            ),
        };
        Ok(Self {
            kind,
            pre,
            rec,
            post,
            hidden_dim,
        })
    }

    pub fn kind(&self) -> AgentKind {
        self.kind
    }

    /// Width `H` of the hidden state handed to the mixer.
    pub fn hidden_dim(&self) -> usize {
        self.hidden_dim
    }

    pub fn obs_dim(&self) -> usize {
        self.pre.in_dim()
    }

    /// A zero state for `rows` agents.
    pub fn initial_state(&self, rows: usize) -> AgentState {
        let h = self.hidden_dim;
        let (hv, cv) = match self.rec {
            Rec::None => (vec![], vec![]),
            Rec::Lstm(_) => (vec![0.0; rows * h], vec![0.0; rows * h]),
            Rec::Gru(_) => (vec![0.0; rows * h], vec![]),
        };
        AgentState { rows, h: hv, c: cv }
    }

    /// One acting step for `M` rows: `obs [M, obs_dim]` → `Q [M, 7]`, advancing `state`.
    pub fn step(
        &self,
        ps: &ParamStore,
        obs: &[f32],
        state: &mut AgentState,
        scratch: &mut Vec<f32>,
    ) -> Result<Vec<f32>, LearnError> {
        let m = state.rows;
        let x = self.pre.infer(ps, m, obs)?;
        let h = match &self.rec {
            Rec::None => x,
            Rec::Lstm(l) => {
                l.step(ps, m, &x, &mut state.h, &mut state.c, scratch)?;
                state.h.clone()
            }
            Rec::Gru(g) => {
                g.step(ps, m, &x, &mut state.h, scratch)?;
                state.h.clone()
            }
        };
        self.post.infer(ps, m, &h)
    }

    /// Training forward over `T` steps of `M` rows from a zero state: `obs [T, M, obs_dim]` →
    /// `Q [T, M, 7]` and hidden `[T, M, H]`. Activations go to `cache` for the backward pass.
    pub fn forward_seq(
        &self,
        ps: &ParamStore,
        t: usize,
        m: usize,
        obs: &[f32],
        cache: &mut AgentCache,
    ) -> Result<AgentOut, LearnError> {
        let rows = t * m;
        cache.t = t;
        cache.m = m;
        cache.pre = self.pre.forward(ps, rows, obs)?;
        let hidden = match &self.rec {
            Rec::None => cache.pre.out.clone(),
            Rec::Lstm(l) => {
                l.forward_seq(ps, t, m, &cache.pre.out, None, None, &mut cache.lstm)?;
                cache.lstm.h().to_vec()
            }
            Rec::Gru(g) => {
                g.forward_seq(ps, t, m, &cache.pre.out, None, None, &mut cache.gru)?;
                cache.gru.h().to_vec()
            }
        };
        cache.post = self.post.forward(ps, rows, &hidden)?;
        Ok(AgentOut {
            q: cache.post.out.clone(),
            hidden,
        })
    }

    /// Inference over `T` steps of `M` rows from a zero state, for passes without a backward
    /// (the target network of a TD update): the outputs of [`AgentNet::forward_seq`] bit for
    /// bit, but an LSTM keeps none of its activations ([`Lstm::infer_seq`]) and the
    /// feedforward layers none of theirs. `cache` lends its buffers and is not valid for
    /// [`AgentNet::backward_seq`] afterwards.
    pub fn infer_seq(
        &self,
        ps: &ParamStore,
        t: usize,
        m: usize,
        obs: &[f32],
        cache: &mut AgentCache,
    ) -> Result<AgentOut, LearnError> {
        let rows = t * m;
        let x = self.pre.infer(ps, rows, obs)?;
        let hidden = match &self.rec {
            Rec::None => x,
            Rec::Lstm(l) => {
                let mut h = vec![0.0; rows * self.hidden_dim];
                l.infer_seq(ps, t, m, &x, &mut h, &mut cache.infer)?;
                h
            }
            Rec::Gru(g) => {
                g.forward_seq(ps, t, m, &x, None, None, &mut cache.gru)?;
                cache.gru.h().to_vec()
            }
        };
        let q = self.post.infer(ps, rows, &hidden)?;
        Ok(AgentOut { q, hidden })
    }

    /// Backward of the last [`AgentNet::forward_seq`] with `dq [T, M, 7]` and, when the mixer
    /// reads hidden states, `dhidden [T, M, H]`. Accumulates parameter gradients into `ps`.
    pub fn backward_seq(
        &self,
        ps: &mut ParamStore,
        cache: &mut AgentCache,
        dq: &[f32],
        dhidden: Option<&[f32]>,
    ) -> Result<(), LearnError> {
        let mut dh = self
            .post
            .backward(ps, &cache.post, dq, true)?
            .expect("dx requested");
        if let Some(extra) = dhidden {
            if extra.len() != dh.len() {
                return Err(LearnError::Shape(format!(
                    "agent dhidden {} != {}",
                    extra.len(),
                    dh.len()
                )));
            }
            for (a, b) in dh.iter_mut().zip(extra) {
                *a += b;
            }
        }
        let dpre = match &self.rec {
            Rec::None => dh,
            Rec::Lstm(l) => {
                let mut dx = vec![0.0; cache.pre.out.len()];
                l.backward_seq(
                    ps,
                    &cache.pre.out,
                    &dh,
                    &mut cache.lstm,
                    Some(&mut dx),
                    None,
                    None,
                )?;
                dx
            }
            Rec::Gru(g) => {
                let mut dx = vec![0.0; cache.pre.out.len()];
                g.backward_seq(
                    ps,
                    &cache.pre.out,
                    &dh,
                    &mut cache.gru,
                    Some(&mut dx),
                    None,
                    None,
                )?;
                dx
            }
        };
        self.pre.backward(ps, &cache.pre, &dpre, false)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn net(kind: AgentKind) -> (AgentNet, ParamStore) {
        let mut ps = ParamStore::new();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let d = AgentDims {
            obs_dim: 5,
            fc: 6,
            rnn: 4,
        };
        (AgentNet::new(kind, d, &mut ps, &mut rng).unwrap(), ps)
    }

    #[test]
    fn stepping_equals_the_sequence_forward() {
        for kind in [AgentKind::Lstm, AgentKind::Feedforward, AgentKind::Gru] {
            let (a, ps) = net(kind);
            let (t, m) = (4, 3);
            let mut rng = ChaCha8Rng::seed_from_u64(2);
            let obs: Vec<f32> = (0..t * m * 5).map(|_| rng.gen_range(-1.0..1.0)).collect();
            let mut cache = AgentCache::default();
            let out = a.forward_seq(&ps, t, m, &obs, &mut cache).unwrap();
            assert_eq!(out.q.len(), t * m * N_ACTIONS);
            assert_eq!(out.hidden.len(), t * m * 4);
            let mut st = a.initial_state(m);
            let mut scratch = Vec::new();
            for s in 0..t {
                let q = a
                    .step(&ps, &obs[s * m * 5..(s + 1) * m * 5], &mut st, &mut scratch)
                    .unwrap();
                for (x, y) in q.iter().zip(&out.q[s * m * 7..(s + 1) * m * 7]) {
                    assert!((x - y).abs() < 1e-4, "{kind:?} step {s}: {x} vs {y}");
                }
            }
        }
    }

    #[test]
    fn backward_matches_finite_differences_of_a_weighted_sum() {
        for kind in [AgentKind::Lstm, AgentKind::Feedforward, AgentKind::Gru] {
            let (a, mut ps) = net(kind);
            let (t, m) = (3, 2);
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let obs: Vec<f32> = (0..t * m * 5).map(|_| rng.gen_range(-1.0..1.0)).collect();
            let wq: Vec<f32> = (0..t * m * 7).map(|_| rng.gen_range(-1.0..1.0)).collect();
            let wh: Vec<f32> = (0..t * m * 4).map(|_| rng.gen_range(-1.0..1.0)).collect();
            let loss = |ps: &ParamStore| {
                let mut c = AgentCache::default();
                let o = a.forward_seq(ps, t, m, &obs, &mut c).unwrap();
                o.q.iter().zip(&wq).map(|(x, w)| x * w).sum::<f32>()
                    + o.hidden.iter().zip(&wh).map(|(x, w)| x * w).sum::<f32>()
            };
            let mut cache = AgentCache::default();
            a.forward_seq(&ps, t, m, &obs, &mut cache).unwrap();
            ps.zero_grad();
            a.backward_seq(&mut ps, &mut cache, &wq, Some(&wh)).unwrap();
            let grads = ps.grads().to_vec();
            let eps = 1e-2;
            for k in (0..grads.len()).step_by(grads.len() / 13 + 1) {
                let orig = ps.values()[k];
                ps.values_mut()[k] = orig + eps;
                let lp = loss(&ps);
                ps.values_mut()[k] = orig - eps;
                let lm = loss(&ps);
                ps.values_mut()[k] = orig;
                let fd = (lp - lm) / (2.0 * eps);
                assert!(
                    (fd - grads[k]).abs() < 3e-2 * (1.0 + fd.abs()),
                    "{kind:?} param {k}: {} vs {fd}",
                    grads[k]
                );
            }
        }
    }
}
