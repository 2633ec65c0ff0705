//! The GRU cell (an alternative agent recurrence; PyMARL's default RNN agent is a GRU), unrolled
//! over T timesteps with explicit forward and backward. PyTorch `nn.GRUCell` layout and
//! semantics: `weight_ih [3H, in]`, `weight_hh [3H, H]`, `bias_ih`, `bias_hh [3H]`, gate order
//! r, z, n:
//!
//! ```text
//! r = σ(x·W_irᵀ + b_ir + h·W_hrᵀ + b_hr),   z = σ(x·W_izᵀ + b_iz + h·W_hzᵀ + b_hz)
//! n = tanh(x·W_inᵀ + b_in + r ⊙ (h·W_hnᵀ + b_hn)),   h' = (1 − z) ⊙ n + z ⊙ h
//! ```
//!
//! As for the LSTM ([`crate::lstm`]), each step runs its input projection `[B, in] × [in, 3H]`,
//! the recurrent product `[B, H] × [H, 3H]` and the gate kernel on cache-resident blocks, each
//! backward step its `dx_t`, the weight gradients are two GEMMs over all steps, and a
//! `state_mask [T, B]` multiplies the state entering each step. [`Gru::step`] is the inference path.

use rand_chacha::ChaCha8Rng;

use crate::error::{check_len, NnError, Result};
use crate::gates::{gru_pointwise, gru_pointwise_backward};
use crate::gemm::{sgemm_abt_packed, sgemm_packed, PackedB, Trans};
use crate::lstm::{accumulate_cell_grads, apply_row_mask, grow, with_step_packs};
use crate::par::{for_row_blocks, Shared};
use crate::params::{Init, ParamId, ParamStore};

/// A GRU cell; parameters live in a [`ParamStore`].
#[derive(Clone, Debug)]
pub struct Gru {
    /// `{prefix}.weight_ih`, `[3H, in]`.
    pub weight_ih: ParamId,
    /// `{prefix}.weight_hh`, `[3H, H]`.
    pub weight_hh: ParamId,
    /// `{prefix}.bias_ih`, `[3H]`.
    pub bias_ih: ParamId,
    /// `{prefix}.bias_hh`, `[3H]`.
    pub bias_hh: ParamId,
    /// Input features.
    pub input: usize,
    /// Hidden size H.
    pub hidden: usize,
}

/// Activations kept by [`Gru::forward_seq`] for [`Gru::backward_seq`], plus backward scratch.
#[derive(Clone, Debug, Default)]
pub struct GruCache {
    t: usize,
    b: usize,
    hidden: usize,
    /// `[T, B, 3H]`: input projections, then activated r, z, n.
    gates: Vec<f32>,
    /// `[T, B, 3H]`: recurrent projections `h_{t-1}·W_hhᵀ + b_hh`.
    hproj: Vec<f32>,
    /// `[T, B, H]`: (masked) state entering each step.
    h_prev: Vec<f32>,
    /// `[T, B, H]`: outputs.
    h: Vec<f32>,
    /// `[T, B, 3H]` ×2: gradients of the input and recurrent pre-activations.
    dx_gates: Vec<f32>,
    dh_gates: Vec<f32>,
    /// `[B, H]`: gradient into the previous state.
    dh_next: Vec<f32>,
    /// `W_ihᵀ`, `W_hhᵀ`, `W_hh` and `W_ih` packed for the per-step products of forward and
    /// backward.
    w_ih_t: PackedB,
    w_hh_t: PackedB,
    w_hh: PackedB,
    w_ih: PackedB,
}

impl GruCache {
    /// Outputs `h_t` of the last forward pass, `[T, B, H]`.
    pub fn h(&self) -> &[f32] {
        &self.h[..self.t * self.b * self.hidden]
    }

    /// The final state `h_T`, `[B, H]`.
    pub fn last_state(&self) -> &[f32] {
        let bh = self.b * self.hidden;
        let s = (self.t.max(1) - 1) * bh;
        &self.h[s..s + bh]
    }
}

impl Gru {
    /// Registers `{prefix}.weight_ih` ... with PyTorch's init (±1/√H).
    pub fn new(
        ps: &mut ParamStore,
        prefix: &str,
        input: usize,
        hidden: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self> {
        let k = Init::Uniform(1.0 / (hidden.max(1) as f32).sqrt());
        let g = 3 * hidden;
        Ok(Self {
            weight_ih: ps.add(&format!("{prefix}.weight_ih"), &[g, input], k, rng)?,
            weight_hh: ps.add(&format!("{prefix}.weight_hh"), &[g, hidden], k, rng)?,
            bias_ih: ps.add(&format!("{prefix}.bias_ih"), &[g], k, rng)?,
            bias_hh: ps.add(&format!("{prefix}.bias_hh"), &[g], k, rng)?,
            input,
            hidden,
        })
    }

    /// Overwrites the `[rows, 3H]` buffer `out` with `x·W_ihᵀ + b_ih` for `rows` rows of
    /// `x [rows, in]`, `w_ih_t` being `W_ihᵀ` packed; each output row is the same sum whatever
    /// `rows`, so one step's rows at a time give the bits of one product over all steps.
    fn project_input(
        &self,
        ps: &ParamStore,
        rows: usize,
        x: &[f32],
        w_ih_t: &PackedB,
        out: &mut [f32],
    ) {
        let g = 3 * self.hidden;
        let b = ps.value(self.bias_ih);
        for row in out[..rows * g].chunks_exact_mut(g) {
            row.copy_from_slice(b);
        }
        sgemm_abt_packed(rows, 1.0, x, ps.value(self.weight_ih), w_ih_t, 1.0, out);
    }

    /// Training forward over a sequence: `x [T, B, in]`, optional `h_0 [B, H]`, optional
    /// `state_mask [T, B]`. Outputs `h_t` are in `cache.h()`, `[T, B, H]`.
    #[allow(clippy::too_many_arguments)]
    pub fn forward_seq(
        &self,
        ps: &ParamStore,
        t_len: usize,
        batch: usize,
        x: &[f32],
        h0: Option<&[f32]>,
        state_mask: Option<&[f32]>,
        cache: &mut GruCache,
    ) -> Result<()> {
        let (h, g) = (self.hidden, 3 * self.hidden);
        let (bh, n) = (batch * h, t_len * batch);
        if t_len == 0 {
            return Err(NnError::InvalidArgument(
                "Gru::forward_seq with T = 0".to_string(),
            ));
        }
        check_len("Gru::forward_seq x", n * self.input, x.len())?;
        if let Some(h0) = h0 {
            check_len("Gru::forward_seq h0", bh, h0.len())?;
        }
        if let Some(m) = state_mask {
            check_len("Gru::forward_seq state_mask", n, m.len())?;
        }
        cache.t = t_len;
        cache.b = batch;
        cache.hidden = h;
        grow(&mut cache.gates, n * g);
        grow(&mut cache.hproj, n * g);
        grow(&mut cache.h_prev, n * h);
        grow(&mut cache.h, n * h);
        // W_ihᵀ and W_hhᵀ are packed once for all T steps; each step projects its own input
        // rows, so a step's gates stay in cache from the products to the gate kernel.
        cache
            .w_ih_t
            .pack_param(ps, self.weight_ih, self.input, g, Trans::Yes);
        cache
            .w_hh_t
            .pack_param(ps, self.weight_hh, h, g, Trans::Yes);
        let (packed_ih, packed, b_hh) = (&cache.w_ih_t, &cache.w_hh_t, ps.value(self.bias_hh));
        let din = self.input;
        let (gates, hproj, hp_all, h_all) = (
            Shared::new(&mut cache.gates),
            Shared::new(&mut cache.hproj),
            Shared::new(&mut cache.h_prev),
            Shared::new(&mut cache.h),
        );
        for_row_blocks(batch, 8, |b0, b1| {
            let (nb, rh) = (b1 - b0, (b1 - b0) * h);
            for t in 0..t_len {
                let s = t * bh + b0 * h;
                let gs = (t * batch + b0) * g;
                // SAFETY: this closure touches only rows b0..b1 of every buffer; the blocks of
                // different threads are disjoint and the buffers outlive the scope.
                let (hp, gt, hpj, ho) = unsafe {
                    (
                        hp_all.slice(s, rh),
                        gates.slice(gs, nb * g),
                        hproj.slice(gs, nb * g),
                        h_all.slice(s, rh),
                    )
                };
                match (t, h0) {
                    (0, Some(h0)) => hp.copy_from_slice(&h0[b0 * h..b1 * h]),
                    (0, None) => hp.fill(0.0),
                    // SAFETY: rows b0..b1 of step t-1, as above.
                    _ => hp.copy_from_slice(unsafe { h_all.slice(s - bh, rh) }),
                }
                if let Some(m) = state_mask {
                    apply_row_mask(&m[t * batch + b0..t * batch + b1], h, hp);
                }
                let xr = &x[(t * batch + b0) * din..(t * batch + b1) * din];
                self.project_input(ps, nb, xr, packed_ih, gt);
                for row in hpj.chunks_exact_mut(g) {
                    row.copy_from_slice(b_hh);
                }
                sgemm_packed(nb, 1.0, hp, Trans::No, packed, 1.0, hpj);
                gru_pointwise(h, gt, hpj, hp, ho);
            }
        });
        Ok(())
    }

    /// Backward of the last [`Gru::forward_seq`]: `dh [T, B, H]` is the gradient with respect to
    /// each output. Accumulates parameter gradients; optionally overwrites `dx [T, B, in]` and
    /// `dh0 [B, H]`.
    #[allow(clippy::too_many_arguments)]
    pub fn backward_seq(
        &self,
        ps: &mut ParamStore,
        x: &[f32],
        dh: &[f32],
        cache: &mut GruCache,
        dx: Option<&mut [f32]>,
        dh0: Option<&mut [f32]>,
        state_mask: Option<&[f32]>,
    ) -> Result<()> {
        let (t_len, batch, h) = (cache.t, cache.b, self.hidden);
        let g = 3 * h;
        let (bh, n) = (batch * h, t_len * batch);
        check_len("Gru::backward_seq hidden", h, cache.hidden)?;
        check_len("Gru::backward_seq x", n * self.input, x.len())?;
        check_len("Gru::backward_seq dh", n * h, dh.len())?;
        if let Some(m) = state_mask {
            check_len("Gru::backward_seq state_mask", n, m.len())?;
        }
        grow(&mut cache.dx_gates, n * g);
        grow(&mut cache.dh_gates, n * g);
        grow(&mut cache.dh_next, bh);
        cache.dh_next[..bh].fill(0.0);
        let need_dh0 = dh0.is_some();
        if let Some(dx) = dx.as_deref() {
            check_len("Gru::backward_seq dx", n * self.input, dx.len())?;
        }
        // W_hh and W_ih are packed once for all T steps (dL/dh_{t-1} gets dh_gates_t · W_hh,
        // and dL/dx_t = dx_gates_t · W_ih is computed while dx_gates_t is still in cache).
        cache.w_hh.pack_param(ps, self.weight_hh, g, h, Trans::No);
        if dx.is_some() {
            cache
                .w_ih
                .pack_param(ps, self.weight_ih, g, self.input, Trans::No);
        }
        let (packed, packed_ih) = (&cache.w_hh, &cache.w_ih);
        let din = self.input;
        let dx_all = dx.map(Shared::new);
        let (gates, hproj, h_prev) = (&cache.gates, &cache.hproj, &cache.h_prev);
        let (dxg_all, dhg_all, dhn_all) = (
            Shared::new(&mut cache.dx_gates),
            Shared::new(&mut cache.dh_gates),
            Shared::new(&mut cache.dh_next),
        );
        for_row_blocks(batch, 8, |b0, b1| {
            let (nb, rh) = (b1 - b0, (b1 - b0) * h);
            // SAFETY: rows b0..b1 only; blocks of different threads are disjoint.
            let dhn = unsafe { dhn_all.slice(b0 * h, rh) };
            for t in (0..t_len).rev() {
                let s = t * bh + b0 * h;
                let gs = (t * batch + b0) * g;
                // SAFETY: as above.
                let (dxg, dhg) = unsafe { (dxg_all.slice(gs, nb * g), dhg_all.slice(gs, nb * g)) };
                gru_pointwise_backward(
                    h,
                    &gates[gs..gs + nb * g],
                    &hproj[gs..gs + nb * g],
                    &h_prev[s..s + rh],
                    &dh[s..s + rh],
                    dhn,
                    dxg,
                    dhg,
                );
                if let Some(dxs) = &dx_all {
                    // SAFETY: as above (rows b0..b1 of step t).
                    let dxr = unsafe { dxs.slice((t * batch + b0) * din, nb * din) };
                    sgemm_packed(nb, 1.0, dxg, Trans::No, packed_ih, 0.0, dxr);
                }
                // dhn holds the direct path z ⊙ dh; add the path through W_hh.
                if t > 0 || need_dh0 {
                    sgemm_packed(nb, 1.0, dhg, Trans::No, packed, 1.0, dhn);
                    if let Some(m) = state_mask {
                        apply_row_mask(&m[t * batch + b0..t * batch + b1], h, dhn);
                    }
                }
            }
        });
        if let Some(dh0) = dh0 {
            check_len("Gru::backward_seq dh0", bh, dh0.len())?;
            dh0.copy_from_slice(&cache.dh_next[..bh]);
        }
        let (dxg, dhg) = (&cache.dx_gates[..n * g], &cache.dh_gates[..n * g]);
        let ids = [self.weight_ih, self.weight_hh, self.bias_ih, self.bias_hh];
        let h_prev = &cache.h_prev[..n * h];
        accumulate_cell_grads(ps, ids, g, self.input, h, dxg, dhg, x, h_prev);
        Ok(())
    }

    /// Inference step: `h ← GRU(x, h)` in place for `x [B, in]`, `h [B, H]`; `scratch` grows once
    /// to `[B, 7H]` and is reused. Weights are packed once per call (thread-local buffers) and
    /// rows are split over threads with one spawn per call, as in [`crate::Lstm::step`].
    pub fn step(
        &self,
        ps: &ParamStore,
        batch: usize,
        x: &[f32],
        h: &mut [f32],
        scratch: &mut Vec<f32>,
    ) -> Result<()> {
        let (hs, g, din) = (self.hidden, 3 * self.hidden, self.input);
        check_len("Gru::step x", batch * din, x.len())?;
        check_len("Gru::step h", batch * hs, h.len())?;
        grow(scratch, 2 * batch * g + batch * hs);
        let (xg, rest) = scratch.split_at_mut(batch * g);
        let (hg, hprev) = rest.split_at_mut(batch * g);
        let (bi, bh) = (ps.value(self.bias_ih), ps.value(self.bias_hh));
        with_step_packs(
            ps,
            [self.weight_ih, self.weight_hh],
            din,
            hs,
            g,
            |p_ih, p_hh| {
                let (xs, hgs, hps, hsh) = (
                    Shared::new(xg),
                    Shared::new(hg),
                    Shared::new(hprev),
                    Shared::new(h),
                );
                for_row_blocks(batch, 64, |b0, b1| {
                    let nb = b1 - b0;
                    // SAFETY: rows b0..b1 only; the blocks of different threads are disjoint.
                    let (xr, hr, hp, ho) = unsafe {
                        (
                            xs.slice(b0 * g, nb * g),
                            hgs.slice(b0 * g, nb * g),
                            hps.slice(b0 * hs, nb * hs),
                            hsh.slice(b0 * hs, nb * hs),
                        )
                    };
                    for row in xr.chunks_exact_mut(g) {
                        row.copy_from_slice(bi);
                    }
                    for row in hr.chunks_exact_mut(g) {
                        row.copy_from_slice(bh);
                    }
                    sgemm_packed(nb, 1.0, &x[b0 * din..b1 * din], Trans::No, p_ih, 1.0, xr);
                    sgemm_packed(nb, 1.0, ho, Trans::No, p_hh, 1.0, hr);
                    // The pointwise kernel reads h_prev while writing h: keep a copy of the old state.
                    hp.copy_from_slice(ho);
                    gru_pointwise(hs, xr, hr, hp, ho);
                });
            },
        );
        Ok(())
    }
}
