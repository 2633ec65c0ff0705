//! The LSTM's inference paths, which keep nothing for a backward pass: [`Lstm::step`], one
//! step that carries `(h, c)` for acting, and [`Lstm::infer_seq`], a whole sequence from a zero
//! state for passes that need only the outputs (the target network of a TD update).
//!
//! Both compute every element exactly as [`Lstm::forward_seq`] does — the same products with
//! the same packed operands, the same gate kernel, in the same order — so a target pass run
//! here gives the bits the training forward would have given. What they save is memory: the
//! training forward keeps `[T, B, 4H]` gates and five `[T, B, H]` buffers and projects the
//! inputs of all T steps in one product, whose output of `T·B·4H` floats streams through main
//! memory; here each block of rows runs both products and the gate kernel of a step on one
//! `[rows, 4H]` buffer that stays in cache, and only `h_t` is written out.

use crate::error::{check_len, NnError, Result};
use crate::gates::lstm_pointwise;
use crate::gemm::{sgemm_packed, Trans};
use crate::lstm::{grow, with_step_packs, Lstm};
use crate::par::{for_row_blocks, Shared};
use crate::params::ParamStore;

impl Lstm {
    /// Inference step for acting: `(h, c) ← LSTM(x, (h, c))` for `x [B, in]`, `h, c [B, H]`,
    /// in place. `scratch` is grown once to `[B, 5H]` and reused. The weights are packed once per
    /// call (into thread-local buffers, reused) and the rows are split over threads with one
    /// spawn per call, each thread running both products and the gate kernel for its rows.
    pub fn step(
        &self,
        ps: &ParamStore,
        batch: usize,
        x: &[f32],
        h: &mut [f32],
        c: &mut [f32],
        scratch: &mut Vec<f32>,
    ) -> Result<()> {
        let (hs, g, din) = (self.hidden, 4 * self.hidden, self.input);
        check_len("Lstm::step x", batch * din, x.len())?;
        check_len("Lstm::step h", batch * hs, h.len())?;
        check_len("Lstm::step c", batch * hs, c.len())?;
        grow(scratch, batch * (g + hs));
        let (gates, tanh_c) = scratch.split_at_mut(batch * g);
        with_step_packs(
            ps,
            [self.weight_ih, self.weight_hh],
            din,
            hs,
            g,
            |p_ih, p_hh| {
                let (gs, tcs, hsh, csh) = (
                    Shared::new(gates),
                    Shared::new(tanh_c),
                    Shared::new(h),
                    Shared::new(c),
                );
                for_row_blocks(batch, 64, |b0, b1| {
                    let nb = b1 - b0;
                    // SAFETY: rows b0..b1 only; the blocks of different threads are disjoint.
                    let (gt, tc, hr, cr) = unsafe {
                        (
                            gs.slice(b0 * g, nb * g),
                            tcs.slice(b0 * hs, nb * hs),
                            hsh.slice(b0 * hs, nb * hs),
                            csh.slice(b0 * hs, nb * hs),
                        )
                    };
                    let xr = &x[b0 * din..b1 * din];
                    self.project_input(ps, nb, xr, p_ih, gt);
                    sgemm_packed(nb, 1.0, hr, Trans::No, p_hh, 1.0, gt);
                    lstm_pointwise(hs, gt, cr, tc, hr);
                });
            },
        );
        Ok(())
    }
    /// Inference over a sequence from a zero state: `x [T, B, in]` (time-major) →
    /// `h_out [T, B, H]`, bit for bit the outputs of [`Lstm::forward_seq`] with no initial
    /// state and no mask. `scratch` is grown once to `[B, 6H]` and reused (no allocation in
    /// steady state); the weights are packed once per call and the rows are split over threads
    /// with one spawn per call.
    #[allow(clippy::too_many_arguments)]
    pub fn infer_seq(
        &self,
        ps: &ParamStore,
        t_len: usize,
        batch: usize,
        x: &[f32],
        h_out: &mut [f32],
        scratch: &mut Vec<f32>,
    ) -> Result<()> {
        let (hs, g, din) = (self.hidden, 4 * self.hidden, self.input);
        if t_len == 0 {
            return Err(NnError::InvalidArgument(
                "Lstm::infer_seq with T = 0".to_string(),
            ));
        }
        check_len("Lstm::infer_seq x", t_len * batch * din, x.len())?;
        check_len("Lstm::infer_seq h_out", t_len * batch * hs, h_out.len())?;
        grow(scratch, batch * (g + 2 * hs));
        let (gates, rest) = scratch.split_at_mut(batch * g);
        let (c, tanh_c) = rest.split_at_mut(batch * hs);
        let bhs = batch * hs;
        with_step_packs(
            ps,
            [self.weight_ih, self.weight_hh],
            din,
            hs,
            g,
            |p_ih, p_hh| {
                let (gs, cs, tcs, hsh) = (
                    Shared::new(gates),
                    Shared::new(c),
                    Shared::new(tanh_c),
                    Shared::new(h_out),
                );
                for_row_blocks(batch, 8, |b0, b1| {
                    let nb = b1 - b0;
                    // SAFETY: rows b0..b1 of every buffer only; the blocks of different threads
                    // are disjoint and the buffers outlive the scope.
                    let (gt, cr, tc) = unsafe {
                        (
                            gs.slice(b0 * g, nb * g),
                            cs.slice(b0 * hs, nb * hs),
                            tcs.slice(b0 * hs, nb * hs),
                        )
                    };
                    cr.fill(0.0);
                    for t in 0..t_len {
                        let xr = &x[(t * batch + b0) * din..(t * batch + b1) * din];
                        self.project_input(ps, nb, xr, p_ih, gt);
                        let s = t * bhs + b0 * hs;
                        if t > 0 {
                            // SAFETY: as above (rows b0..b1 of step t − 1, written last step).
                            let hp = unsafe { hsh.slice(s - bhs, nb * hs) };
                            sgemm_packed(nb, 1.0, hp, Trans::No, p_hh, 1.0, gt);
                        }
                        // SAFETY: as above (rows b0..b1 of step t).
                        let ho = unsafe { hsh.slice(s, nb * hs) };
                        lstm_pointwise(hs, gt, cr, tc, ho);
                    }
                });
            },
        );
        Ok(())
    }
}
