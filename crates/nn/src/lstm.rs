//! The LSTM cell of the agent networks and of the system-level LSTM mixer, unrolled over T
//! timesteps with explicit forward and backward (backpropagation through time). PyTorch
//! `nn.LSTMCell` layout and semantics: `weight_ih [4H, in]`, `weight_hh [4H, H]`, `bias_ih`,
//! `bias_hh [4H]`, gate order i, f, g, o:
//!
//! ```text
//! i, f, g, o = σ(·), σ(·), tanh(·), σ(·)  of  x_t·W_ihᵀ + b_ih + h_{t-1}·W_hhᵀ + b_hh
//! c_t = f ⊙ c_{t-1} + i ⊙ g,   h_t = o ⊙ tanh(c_t)
//! ```
//!
//! Speed: the weights are packed once per sequence. Each forward step runs the input
//! projection `[B, in] × [in, 4H]` and the recurrent product `[B, H] × [H, 4H]` into one
//! `[B, 4H]` gate block and the fused gate kernel while that block is still in cache; each
//! backward step computes its gate gradients, `dx_t` and `dh_{t-1}` the same way; the T-step
//! loops run on blocks of batch rows in parallel. Only the weight gradients `dW_ih`, `dW_hh` are
//! batched over all steps (one k-ordered sum over T·B rows each). Every output row is the same
//! sum however the rows are grouped, so none of this changes a bit (tests/infer_seq.rs,
//! tests/determinism.rs). A `state_mask [T, B]` multiplies the state entering each step (0
//! resets an episode that ended, 1 carries), which also cuts the gradient there; a given initial
//! state plus no initial-state gradient is truncated BPTT. [`Lstm::step`] and
//! [`Lstm::infer_seq`] (crate::lstm_infer) are the inference paths, which keep nothing for a
//! backward pass.

use rand_chacha::ChaCha8Rng;

use crate::error::{check_len, NnError, Result};
use crate::gates::{lstm_pointwise, lstm_pointwise_backward};
use crate::gemm::{sgemm, sgemm_abt_packed, sgemm_packed, PackedB, Trans};
use crate::linear::add_column_sums;
use crate::par::{for_row_blocks, Shared};
use crate::params::{Init, ParamId, ParamStore};

/// An LSTM cell; parameters live in a [`ParamStore`].
#[derive(Clone, Debug)]
pub struct Lstm {
    /// `{prefix}.weight_ih`, `[4H, in]`.
    pub weight_ih: ParamId,
    /// `{prefix}.weight_hh`, `[4H, H]`.
    pub weight_hh: ParamId,
    /// `{prefix}.bias_ih`, `[4H]`.
    pub bias_ih: ParamId,
    /// `{prefix}.bias_hh`, `[4H]`.
    pub bias_hh: ParamId,
    /// Input features.
    pub input: usize,
    /// Hidden size H.
    pub hidden: usize,
}

/// Activations kept by [`Lstm::forward_seq`] for [`Lstm::backward_seq`], plus backward scratch.
/// Buffers grow on first use and are reused afterwards (no allocation in steady state).
#[derive(Clone, Debug, Default)]
pub struct LstmCache {
    t: usize,
    b: usize,
    hidden: usize,
    /// `[T, B, 4H]`: pre-activations during forward, then activated gates i, f, g, o.
    gates: Vec<f32>,
    /// `[T, B, H]`: the (masked) hidden state entering each step.
    h_prev: Vec<f32>,
    /// `[T, B, H]`: the (masked) cell state entering each step.
    c_prev: Vec<f32>,
    /// `[T, B, H]`: cell state after each step.
    c: Vec<f32>,
    /// `[T, B, H]`: tanh(c_t).
    tanh_c: Vec<f32>,
    /// `[T, B, H]`: outputs h_t.
    h: Vec<f32>,
    /// `[T, B, 4H]`: gate pre-activation gradients (backward scratch).
    dgates: Vec<f32>,
    /// `[B, H]` ×2: gradients flowing into the previous step's state.
    dh_next: Vec<f32>,
    dc_next: Vec<f32>,
    /// `W_ihᵀ`, `W_hhᵀ`, `W_hh` and `W_ih` packed for the per-step products of forward and
    /// backward.
    w_ih_t: PackedB,
    w_hh_t: PackedB,
    w_hh: PackedB,
    w_ih: PackedB,
}

impl LstmCache {
    /// Outputs `h_t` of the last forward pass, `[T, B, H]`.
    pub fn h(&self) -> &[f32] {
        &self.h[..self.t * self.b * self.hidden]
    }

    /// Cell states `c_t` of the last forward pass, `[T, B, H]`.
    pub fn c(&self) -> &[f32] {
        &self.c[..self.t * self.b * self.hidden]
    }

    /// The final state `(h_T, c_T)`, each `[B, H]`, to carry into the next chunk.
    pub fn last_state(&self) -> (&[f32], &[f32]) {
        let bh = self.b * self.hidden;
        let s = (self.t.max(1) - 1) * bh;
        (&self.h[s..s + bh], &self.c[s..s + bh])
    }
}

/// Grows a reusable buffer to at least `n` elements (never shrinks it).
pub(crate) fn grow(v: &mut Vec<f32>, n: usize) {
    if v.len() < n {
        v.resize(n, 0.0);
    }
}

/// The parameter gradients of a recurrent cell (LSTM or GRU) over all `n` rows of a sequence
/// at once, `n = dx_gates.len() / g`: `dW_ih += dx_gatesᵀ · x`, `dW_hh += dh_gatesᵀ · h_prev`,
/// `db_ih += Σ_rows dx_gates`, `db_hh += Σ_rows dh_gates`, for `g` gate columns and
/// `ids = [weight_ih, weight_hh, bias_ih, bias_hh]`. The LSTM passes the same gate gradient
/// twice; the GRU's differ (the reset gate scales the recurrent part of the candidate).
#[allow(clippy::too_many_arguments)]
pub(crate) fn accumulate_cell_grads(
    ps: &mut ParamStore,
    ids: [ParamId; 4],
    g: usize,
    input: usize,
    hidden: usize,
    dx_gates: &[f32],
    dh_gates: &[f32],
    x: &[f32],
    h_prev: &[f32],
) {
    let [weight_ih, weight_hh, bias_ih, bias_hh] = ids;
    let n = dx_gates.len() / g;
    let (d_ih, d_hh) = ps.two_grads_mut(weight_ih, weight_hh);
    let mut w_ih = || {
        sgemm(
            g,
            n,
            input,
            1.0,
            dx_gates,
            Trans::Yes,
            x,
            Trans::No,
            1.0,
            d_ih,
        )
    };
    let mut w_hh = || {
        sgemm(
            g,
            n,
            hidden,
            1.0,
            dh_gates,
            Trans::Yes,
            h_prev,
            Trans::No,
            1.0,
            d_hh,
        )
    };
    // Products of about the same size (the agents' cells: input = hidden) run side by side,
    // one thread each, instead of each split over the threads; a 4× larger one (the mixer's
    // N·H inputs) would leave the other thread idle, so those run in turn. Same bits either
    // way: no product depends on the thread count.
    if input <= 2 * hidden && hidden <= 2 * input {
        crate::par::join(w_ih, w_hh);
    } else {
        w_ih();
        w_hh();
    }
    add_column_sums(dx_gates, g, ps.grad_mut(bias_ih));
    let same_gates = std::ptr::eq(dx_gates, dh_gates);
    if same_gates && same_bits(ps.grad(bias_ih), ps.grad(bias_hh)) {
        // The LSTM's two bias gradients receive the same sums from the same start: the second
        // is a copy of the first, bit for bit, without a second pass over `[rows, 4H]`.
        ps.copy_grad(bias_ih, bias_hh);
    } else {
        add_column_sums(dh_gates, g, ps.grad_mut(bias_hh));
    }
}

fn same_bits(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

impl Lstm {
    /// Registers the four tensors under `{prefix}.weight_ih` ... with PyTorch's init (±1/√H).
    pub fn new(
        ps: &mut ParamStore,
        prefix: &str,
        input: usize,
        hidden: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self> {
        let k = Init::Uniform(1.0 / (hidden.max(1) as f32).sqrt());
        let g = 4 * hidden;
        Ok(Self {
            weight_ih: ps.add(&format!("{prefix}.weight_ih"), &[g, input], k, rng)?,
            weight_hh: ps.add(&format!("{prefix}.weight_hh"), &[g, hidden], k, rng)?,
            bias_ih: ps.add(&format!("{prefix}.bias_ih"), &[g], k, rng)?,
            bias_hh: ps.add(&format!("{prefix}.bias_hh"), &[g], k, rng)?,
            input,
            hidden,
        })
    }

    /// Overwrites the `[rows, 4H]` gate buffer `out` with `x·W_ihᵀ + b_ih + b_hh` for `rows`
    /// rows of `x [rows, in]`, `w_ih_t` being `W_ihᵀ` packed: the first part of every step of
    /// [`Lstm::forward_seq`], [`Lstm::infer_seq`] and [`Lstm::step`]. Each output row is the
    /// same sum whatever `rows`, so projecting one step's rows at a time gives the bits of one
    /// product over all steps.
    pub(crate) fn project_input(
        &self,
        ps: &ParamStore,
        rows: usize,
        x: &[f32],
        w_ih_t: &PackedB,
        out: &mut [f32],
    ) {
        let g = 4 * self.hidden;
        let (bi, bh) = (ps.value(self.bias_ih), ps.value(self.bias_hh));
        for row in out[..rows * g].chunks_exact_mut(g) {
            for ((o, a), b) in row.iter_mut().zip(bi).zip(bh) {
                *o = a + b;
            }
        }
        sgemm_abt_packed(rows, 1.0, x, ps.value(self.weight_ih), w_ih_t, 1.0, out);
    }

    /// Training forward over a sequence.
    ///
    /// * `x`: `[T, B, in]`, time-major.
    /// * `init`: optional initial `(h_0, c_0)`, each `[B, H]` (zeros when `None`).
    /// * `state_mask`: optional `[T, B]` factors applied to the state entering step t.
    ///
    /// Outputs `h_t` are in `cache.h()`, `[T, B, H]`.
    #[allow(clippy::too_many_arguments)]
    pub fn forward_seq(
        &self,
        ps: &ParamStore,
        t_len: usize,
        batch: usize,
        x: &[f32],
        init: Option<(&[f32], &[f32])>,
        state_mask: Option<&[f32]>,
        cache: &mut LstmCache,
    ) -> Result<()> {
        let (h, g) = (self.hidden, 4 * self.hidden);
        let bh = batch * h;
        if t_len == 0 {
            return Err(NnError::InvalidArgument(
                "Lstm::forward_seq with T = 0".to_string(),
            ));
        }
        check_len("Lstm::forward_seq x", t_len * batch * self.input, x.len())?;
        if let Some((h0, c0)) = init {
            check_len("Lstm::forward_seq h0", bh, h0.len())?;
            check_len("Lstm::forward_seq c0", bh, c0.len())?;
        }
        if let Some(m) = state_mask {
            check_len("Lstm::forward_seq state_mask", t_len * batch, m.len())?;
        }
        cache.t = t_len;
        cache.b = batch;
        cache.hidden = h;
        let tbh = t_len * bh;
        grow(&mut cache.gates, t_len * batch * g);
        for v in [
            &mut cache.h_prev,
            &mut cache.c_prev,
            &mut cache.c,
            &mut cache.tanh_c,
            &mut cache.h,
        ] {
            grow(v, tbh);
        }
        // W_ihᵀ and W_hhᵀ are packed once for all T steps; each step projects its own input
        // rows, so a step's gates stay in cache from the products to the gate kernel.
        cache
            .w_ih_t
            .pack_param(ps, self.weight_ih, self.input, g, Trans::Yes);
        cache
            .w_hh_t
            .pack_param(ps, self.weight_hh, h, g, Trans::Yes);
        let (packed_ih, packed) = (&cache.w_ih_t, &cache.w_hh_t);
        let (gates, hp_all, cp_all) = (
            Shared::new(&mut cache.gates),
            Shared::new(&mut cache.h_prev),
            Shared::new(&mut cache.c_prev),
        );
        let (c_all, tc_all, h_all) = (
            Shared::new(&mut cache.c),
            Shared::new(&mut cache.tanh_c),
            Shared::new(&mut cache.h),
        );
        for_row_blocks(batch, 8, |b0, b1| {
            let nb = b1 - b0;
            let rh = nb * h;
            for t in 0..t_len {
                let s = t * bh + b0 * h;
                // SAFETY: this closure touches only rows b0..b1 of every buffer, and the blocks
                // of different threads are disjoint; the buffers outlive the scope.
                let (hp, cp) = unsafe { (hp_all.slice(s, rh), cp_all.slice(s, rh)) };
                // State entering step t: the initial state, or the previous step's output.
                if t == 0 {
                    match init {
                        Some((h0, c0)) => {
                            hp.copy_from_slice(&h0[b0 * h..b1 * h]);
                            cp.copy_from_slice(&c0[b0 * h..b1 * h]);
                        }
                        None => {
                            hp.fill(0.0);
                            cp.fill(0.0);
                        }
                    }
                } else {
                    // SAFETY: as above (rows b0..b1 of step t-1).
                    unsafe {
                        hp.copy_from_slice(h_all.slice(s - bh, rh));
                        cp.copy_from_slice(c_all.slice(s - bh, rh));
                    }
                }
                if let Some(m) = state_mask {
                    apply_row_mask(&m[t * batch + b0..t * batch + b1], h, hp);
                    apply_row_mask(&m[t * batch + b0..t * batch + b1], h, cp);
                }
                // SAFETY: as above.
                let (gt, c, tc, ho) = unsafe {
                    (
                        gates.slice((t * batch + b0) * g, nb * g),
                        c_all.slice(s, rh),
                        tc_all.slice(s, rh),
                        h_all.slice(s, rh),
                    )
                };
                let xr = &x[(t * batch + b0) * self.input..(t * batch + b1) * self.input];
                self.project_input(ps, nb, xr, packed_ih, gt);
                if !(t == 0 && init.is_none()) {
                    sgemm_packed(nb, 1.0, hp, Trans::No, packed, 1.0, gt);
                }
                c.copy_from_slice(cp);
                lstm_pointwise(h, gt, c, tc, ho);
            }
        });
        Ok(())
    }

    /// Backward of the last [`Lstm::forward_seq`] (same `x`, same cache).
    ///
    /// * `dh`: `[T, B, H]`, the loss gradient with respect to each output `h_t`.
    /// * `dx`: when given, overwritten with the gradient with respect to `x`, `[T, B, in]`.
    /// * `dinit`: when given, overwritten with the gradients with respect to `(h_0, c_0)`.
    ///
    /// Parameter gradients are accumulated into `ps`.
    #[allow(clippy::too_many_arguments)]
    pub fn backward_seq(
        &self,
        ps: &mut ParamStore,
        x: &[f32],
        dh: &[f32],
        cache: &mut LstmCache,
        dx: Option<&mut [f32]>,
        dinit: Option<(&mut [f32], &mut [f32])>,
        state_mask: Option<&[f32]>,
    ) -> Result<()> {
        let (t_len, batch, h) = (cache.t, cache.b, self.hidden);
        let g = 4 * h;
        let bh = batch * h;
        let n = t_len * batch;
        check_len("Lstm::backward_seq hidden", h, cache.hidden)?;
        check_len("Lstm::backward_seq x", n * self.input, x.len())?;
        check_len("Lstm::backward_seq dh", n * h, dh.len())?;
        if let Some(m) = state_mask {
            check_len("Lstm::backward_seq state_mask", n, m.len())?;
        }
        grow(&mut cache.dgates, n * g);
        grow(&mut cache.dh_next, bh);
        grow(&mut cache.dc_next, bh);
        cache.dh_next[..bh].fill(0.0);
        cache.dc_next[..bh].fill(0.0);
        let need_dinit = dinit.is_some();
        if let Some(dx) = dx.as_deref() {
            check_len("Lstm::backward_seq dx", n * self.input, dx.len())?;
        }
        // W_hh and W_ih are packed once for all T steps (dL/dh_{t-1} = dgates_t · W_hh and
        // dL/dx_t = dgates_t · W_ih, the latter computed while dgates_t is still in cache).
        cache.w_hh.pack_param(ps, self.weight_hh, g, h, Trans::No);
        if dx.is_some() {
            cache
                .w_ih
                .pack_param(ps, self.weight_ih, g, self.input, Trans::No);
        }
        let (packed, packed_ih) = (&cache.w_hh, &cache.w_ih);
        let din = self.input;
        let dx_all = dx.map(Shared::new);
        let (gates, c_prev, tanh_c) = (&cache.gates, &cache.c_prev, &cache.tanh_c);
        let (dgates_all, dhn_all, dcn_all) = (
            Shared::new(&mut cache.dgates),
            Shared::new(&mut cache.dh_next),
            Shared::new(&mut cache.dc_next),
        );
        for_row_blocks(batch, 8, |b0, b1| {
            let (nb, rh) = (b1 - b0, (b1 - b0) * h);
            // SAFETY: rows b0..b1 only; blocks of different threads are disjoint.
            let (dhn, dcn) = unsafe { (dhn_all.slice(b0 * h, rh), dcn_all.slice(b0 * h, rh)) };
            for t in (0..t_len).rev() {
                let s = t * bh + b0 * h;
                let gs = (t * batch + b0) * g;
                // SAFETY: as above.
                let dg = unsafe { dgates_all.slice(gs, nb * g) };
                lstm_pointwise_backward(
                    h,
                    &gates[gs..gs + nb * g],
                    &c_prev[s..s + rh],
                    &tanh_c[s..s + rh],
                    &dh[s..s + rh],
                    dhn,
                    dcn,
                    dg,
                );
                if let Some(dxs) = &dx_all {
                    // SAFETY: as above (rows b0..b1 of step t).
                    let dxr = unsafe { dxs.slice((t * batch + b0) * din, nb * din) };
                    sgemm_packed(nb, 1.0, dg, Trans::No, packed_ih, 0.0, dxr);
                }
                // dcn now holds dL/dc_{t-1} (before the mask); dh_{t-1} comes from W_hh.
                if t > 0 || need_dinit {
                    sgemm_packed(nb, 1.0, dg, Trans::No, packed, 0.0, dhn);
                    if let Some(m) = state_mask {
                        apply_row_mask(&m[t * batch + b0..t * batch + b1], h, dhn);
                        apply_row_mask(&m[t * batch + b0..t * batch + b1], h, dcn);
                    }
                }
            }
        });
        if let Some((dh0, dc0)) = dinit {
            check_len("Lstm::backward_seq dh0", bh, dh0.len())?;
            check_len("Lstm::backward_seq dc0", bh, dc0.len())?;
            dh0.copy_from_slice(&cache.dh_next[..bh]);
            dc0.copy_from_slice(&cache.dc_next[..bh]);
        }
        let dgates = &cache.dgates[..n * g];
        let ids = [self.weight_ih, self.weight_hh, self.bias_ih, self.bias_hh];
        let h_prev = &cache.h_prev[..n * h];
        accumulate_cell_grads(ps, ids, g, self.input, h, dgates, dgates, x, h_prev);
        Ok(())
    }
}

/// Cells whose packed weights a thread keeps between calls: a TD update's target passes
/// read two (the agent's and the mixer's), acting reads one.
const STEP_PACK_SLOTS: usize = 4;

thread_local! {
    /// `(W_ihᵀ, W_hhᵀ)` packed by the acting steps and inference passes ([`Lstm::step`],
    /// [`Lstm::infer_seq`], [`crate::Gru::step`]), most recently used first.
    static STEP_PACKS: std::cell::RefCell<Vec<(PackedB, PackedB)>> =
        const { std::cell::RefCell::new(Vec::new()) };
}

/// Packs `W_ihᵀ [in, g]` and `W_hhᵀ [hidden, g]` of a recurrent cell (`ids = [weight_ih,
/// weight_hh]`, `g` gate columns) and runs `f` on them: the shared preamble of the LSTM and GRU
/// acting steps and inference passes. The packs of the last [`STEP_PACK_SLOTS`] cells stay in
/// this thread, and a cell whose weights have not been written since it was packed
/// ([`PackedB::pack_param`]) is not packed again.
pub(crate) fn with_step_packs<R>(
    ps: &ParamStore,
    ids: [ParamId; 2],
    input: usize,
    hidden: usize,
    g: usize,
    f: impl FnOnce(&PackedB, &PackedB) -> R,
) -> R {
    STEP_PACKS.with(|cell| {
        let mut packs = cell.borrow_mut();
        let hit = packs.iter().position(|(p_ih, p_hh)| {
            p_ih.holds(ps, ids[0], Trans::Yes) && p_hh.holds(ps, ids[1], Trans::Yes)
        });
        match hit {
            Some(i) => packs[..=i].rotate_right(1),
            None if packs.len() < STEP_PACK_SLOTS => {
                packs.insert(0, (PackedB::default(), PackedB::default()))
            }
            None => packs.rotate_right(1),
        }
        let (p_ih, p_hh) = &mut packs[0];
        p_ih.pack_param(ps, ids[0], input, g, Trans::Yes);
        p_hh.pack_param(ps, ids[1], hidden, g, Trans::Yes);
        f(p_ih, p_hh)
    })
}

/// `v[b, :] *= mask[b]` for a `[B, width]` buffer.
pub(crate) fn apply_row_mask(mask: &[f32], width: usize, v: &mut [f32]) {
    for (row, &m) in v.chunks_exact_mut(width).zip(mask) {
        if m != 1.0 {
            row.iter_mut().for_each(|x| *x *= m);
        }
    }
}
