//! The actor and critic networks of MAPPO: one shape, separate parameters,
//!
//! ```text
//! x ─► [LayerNorm] ─► FC ─► ReLU ─► GRU (or LSTM) ─► head      (actor: 7 logits, critic: 1 value)
//! ```
//!
//! initialised as rMAPPO does: orthogonal weights (gain √2 for the ReLU layer, 1 for the
//! recurrent cell, 0.01 for the policy head, 1 for the value head), zero biases. [`RecurrentNet::step`]
//! is the acting path (one step for many rows, state carried in an [`AgentState`]);
//! [`RecurrentNet::forward_seq`] / [`RecurrentNet::backward_seq`] train on chunks `[L, K, ·]`
//! starting from stored states, with a reset mask.

use pgl_nn::init::orthogonal;
use pgl_nn::{Activation, Gru, GruCache, LayerNorm, Linear, Lstm, LstmCache, ParamStore};
use rand_chacha::ChaCha8Rng;

use super::config::CellKind;
use crate::agent::AgentState;
use crate::error::LearnError;

#[derive(Clone, Debug)]
enum Cell {
    Gru(Gru),
    Lstm(Lstm),
}

/// `[LayerNorm] → FC → ReLU → cell → head`.
#[derive(Clone, Debug)]
pub struct RecurrentNet {
    ln: Option<LayerNorm>,
    fc: Linear,
    cell: Cell,
    head: Linear,
    pub in_dim: usize,
    pub hidden: usize,
    pub out_dim: usize,
}

/// Activations of one sequence forward, kept for the backward pass.
#[derive(Clone, Debug, Default)]
pub struct NetCache {
    rows: usize,
    x: Vec<f32>,
    x_ln: Vec<f32>,
    a1: Vec<f32>,
    gru: GruCache,
    lstm: LstmCache,
    mask: Vec<f32>,
    /// `[L, K, out]` outputs of the last forward.
    pub out: Vec<f32>,
}

impl RecurrentNet {
    /// Registers `{prefix}.ln`, `{prefix}.fc`, `{prefix}.rnn`, `{prefix}.head` in `ps`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        ps: &mut ParamStore,
        prefix: &str,
        in_dim: usize,
        hidden: usize,
        out_dim: usize,
        cell: CellKind,
        layer_norm: bool,
        head_gain: f32,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, LearnError> {
        let ln = if layer_norm {
            Some(LayerNorm::new(ps, &format!("{prefix}.ln"), in_dim, rng)?)
        } else {
            None
        };
        let fc = Linear::new(ps, &format!("{prefix}.fc"), in_dim, hidden, true, rng)?;
        orthogonal(ps, fc.weight, std::f32::consts::SQRT_2, rng)?;
        let name = format!("{prefix}.rnn");
        let cell = match cell {
            CellKind::Gru => {
                let g = Gru::new(ps, &name, hidden, hidden, rng)?;
                orthogonal(ps, g.weight_ih, 1.0, rng)?;
                orthogonal(ps, g.weight_hh, 1.0, rng)?;
                ps.value_mut(g.bias_ih).fill(0.0);
                ps.value_mut(g.bias_hh).fill(0.0);
                Cell::Gru(g)
            }
            CellKind::Lstm => {
                let l = Lstm::new(ps, &name, hidden, hidden, rng)?;
                orthogonal(ps, l.weight_ih, 1.0, rng)?;
                orthogonal(ps, l.weight_hh, 1.0, rng)?;
                ps.value_mut(l.bias_ih).fill(0.0);
                ps.value_mut(l.bias_hh).fill(0.0);
                Cell::Lstm(l)
            }
        };
        let head = Linear::new(ps, &format!("{prefix}.head"), hidden, out_dim, true, rng)?;
        orthogonal(ps, head.weight, head_gain, rng)?;
        for b in [fc.bias, head.bias].into_iter().flatten() {
            ps.value_mut(b).fill(0.0);
        }
        Ok(Self {
            ln,
            fc,
            cell,
            head,
            in_dim,
            hidden,
            out_dim,
        })
    }

    /// A zero recurrent state for `rows` rows (`c` empty for the GRU).
    pub fn initial_state(&self, rows: usize) -> AgentState {
        let c = match self.cell {
            Cell::Gru(_) => Vec::new(),
            Cell::Lstm(_) => vec![0.0; rows * self.hidden],
        };
        AgentState {
            rows,
            h: vec![0.0; rows * self.hidden],
            c,
        }
    }

    fn trunk_forward(
        &self,
        ps: &ParamStore,
        n: usize,
        x: &[f32],
        x_ln: &mut Vec<f32>,
        a1: &mut Vec<f32>,
    ) -> Result<(), LearnError> {
        a1.resize(n * self.hidden, 0.0);
        match &self.ln {
            Some(ln) => {
                x_ln.resize(x.len(), 0.0);
                ln.forward(ps, n, x, x_ln)?;
                self.fc.forward(ps, n, x_ln, a1)?;
            }
            None => self.fc.forward(ps, n, x, a1)?,
        }
        Activation::Relu.forward_inplace(a1);
        Ok(())
    }

    /// One step for `state.rows` rows: `x [rows, in]` → `[rows, out]`, advancing `state`.
    pub fn step(
        &self,
        ps: &ParamStore,
        x: &[f32],
        state: &mut AgentState,
        scratch: &mut Vec<f32>,
    ) -> Result<Vec<f32>, LearnError> {
        let n = state.rows;
        let (mut x_ln, mut a1) = (Vec::new(), Vec::new());
        self.trunk_forward(ps, n, x, &mut x_ln, &mut a1)?;
        match &self.cell {
            Cell::Gru(g) => g.step(ps, n, &a1, &mut state.h, scratch)?,
            Cell::Lstm(l) => l.step(ps, n, &a1, &mut state.h, &mut state.c, scratch)?,
        }
        let mut out = vec![0.0; n * self.out_dim];
        self.head.forward(ps, n, &state.h, &mut out)?;
        Ok(out)
    }

    /// Training forward over `t_len` steps of `k` rows: `x [L, K, in]`, initial state `h0`, `c0`
    /// `[K, H]` (`c0` empty for the GRU), `state_mask [L, K]` (0 resets the state entering
    /// that step). Outputs land in `cache.out`, `[L, K, out]`.
    #[allow(clippy::too_many_arguments)]
    pub fn forward_seq(
        &self,
        ps: &ParamStore,
        t_len: usize,
        k: usize,
        x: &[f32],
        h0: &[f32],
        c0: &[f32],
        state_mask: &[f32],
        cache: &mut NetCache,
    ) -> Result<(), LearnError> {
        let n = t_len * k;
        cache.rows = n;
        cache.x.clear();
        cache.x.extend_from_slice(x);
        cache.mask.clear();
        cache.mask.extend_from_slice(state_mask);
        let (mut x_ln, mut a1) = (
            std::mem::take(&mut cache.x_ln),
            std::mem::take(&mut cache.a1),
        );
        self.trunk_forward(ps, n, x, &mut x_ln, &mut a1)?;
        let h = match &self.cell {
            Cell::Gru(g) => {
                g.forward_seq(
                    ps,
                    t_len,
                    k,
                    &a1,
                    Some(h0),
                    Some(state_mask),
                    &mut cache.gru,
                )?;
                cache.gru.h()
            }
            Cell::Lstm(l) => {
                l.forward_seq(
                    ps,
                    t_len,
                    k,
                    &a1,
                    Some((h0, c0)),
                    Some(state_mask),
                    &mut cache.lstm,
                )?;
                cache.lstm.h()
            }
        };
        cache.out.resize(n * self.out_dim, 0.0);
        self.head.forward(ps, n, h, &mut cache.out)?;
        cache.x_ln = x_ln;
        cache.a1 = a1;
        Ok(())
    }

    /// Backward of the last [`RecurrentNet::forward_seq`] given `dout [L, K, out]`; accumulates
    /// parameter gradients (the stored initial states are constants: truncated BPTT per chunk).
    pub fn backward_seq(
        &self,
        ps: &mut ParamStore,
        dout: &[f32],
        cache: &mut NetCache,
    ) -> Result<(), LearnError> {
        let n = cache.rows;
        let mut dh = vec![0.0; n * self.hidden];
        let mut da1 = vec![0.0; n * self.hidden];
        let a1 = std::mem::take(&mut cache.a1);
        match &self.cell {
            Cell::Gru(g) => {
                self.head
                    .backward(ps, n, cache.gru.h(), dout, Some(&mut dh))?;
                g.backward_seq(
                    ps,
                    &a1,
                    &dh,
                    &mut cache.gru,
                    Some(&mut da1),
                    None,
                    Some(&cache.mask),
                )?;
            }
            Cell::Lstm(l) => {
                self.head
                    .backward(ps, n, cache.lstm.h(), dout, Some(&mut dh))?;
                l.backward_seq(
                    ps,
                    &a1,
                    &dh,
                    &mut cache.lstm,
                    Some(&mut da1),
                    None,
                    Some(&cache.mask),
                )?;
            }
        }
        Activation::Relu.backward(&a1, &a1, &mut da1)?;
        match &self.ln {
            Some(ln) => {
                let mut dxln = vec![0.0; cache.x.len()];
                self.fc
                    .backward(ps, n, &cache.x_ln, &da1, Some(&mut dxln))?;
                ln.backward(ps, n, &cache.x, &dxln, None)?;
            }
            None => self.fc.backward(ps, n, &cache.x, &da1, None)?,
        }
        cache.a1 = a1;
        Ok(())
    }
}
