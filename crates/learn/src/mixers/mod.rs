//! Mixers: the stage of the learner that turns the per-agent utilities `Q^i` of the chosen (or
//! target-greedy) actions into the team value `Q_tot`. All of them sit behind one trait, so the
//! Q-learner does not know which one it drives; each lives in its own small file:
//!
//! - [`vdn`]: `Q_tot = Σ_i Q^i`.
//! - [`qmix`]: the PyMARL hypernetwork mixer conditioned on the global state.
//! - [`lstm_mix`]: PGL-QMIX's system-level mixing LSTM on the concatenated agent hidden states,
//!   `W(t) = softplus(W_z z_t + b_z)`, `b(t) = W_b z_t + b_b`, `Q_tot = Σ W_i(t) Q^i + b(t)`.
//! - [`fc_mix`]: the No-sLSTM ablation, the mixing LSTM replaced by one FC + ReLU layer.
//!
//! Every mixer is monotone in every `Q^i` by construction (non-negative mixing weights).

pub mod fc_mix;
pub mod lstm_mix;
pub mod qmix;
pub mod vdn;

use pgl_nn::{Activation, Linear, ParamStore};
use rand_chacha::ChaCha8Rng;

use crate::algo::MixerKind;
use crate::error::LearnError;

/// What a mixer sees for `T` time steps of `B` episodes of `N` agents (time-major).
#[derive(Clone, Copy, Debug)]
pub struct MixInput<'a> {
    pub t: usize,
    pub b: usize,
    /// `[T, B, N]`: the utilities to mix.
    pub q: &'a [f32],
    /// `[T, B, N, H]`: the agents' hidden states (empty when the mixer does not use them).
    pub hidden: &'a [f32],
    /// `[T, B, S]`: the global state (empty when the mixer does not use it).
    pub state: &'a [f32],
}

/// Gradients of the loss with respect to a mixer's inputs.
#[derive(Clone, Debug)]
pub struct MixGrad {
    /// `[T, B, N]`.
    pub dq: Vec<f32>,
    /// `[T, B, N, H]`, when the mixer reads the agents' hidden states.
    pub dhidden: Option<Vec<f32>>,
}

/// The sizes a mixer is built for.
#[derive(Clone, Copy, Debug)]
pub struct MixerDims {
    pub n_agents: usize,
    /// Width `H` of one agent's hidden state.
    pub hidden_dim: usize,
    pub state_dim: usize,
}

/// A value-decomposition mixer. `forward` with `keep = true` stores what the following
/// `backward` needs; a target network calls `forward` with `keep = false`.
pub trait Mixer: std::fmt::Debug + Send + Sync {
    /// `Q_tot [T, B]` from `x`.
    fn forward(
        &mut self,
        ps: &ParamStore,
        x: &MixInput<'_>,
        keep: bool,
    ) -> Result<Vec<f32>, LearnError>;

    /// Backward of the last kept `forward`: accumulates parameter gradients into `ps` and
    /// returns the gradients of its inputs. `dq_tot` is `[T, B]`.
    fn backward(&mut self, ps: &mut ParamStore, dq_tot: &[f32]) -> Result<MixGrad, LearnError>;

    /// Whether `MixInput::hidden` is read (and gradients flow back into the agents through it).
    fn uses_hidden(&self) -> bool;

    /// Whether `MixInput::state` is read.
    fn uses_state(&self) -> bool;
}

/// Widths a mixer needs from the run's config.
#[derive(Clone, Copy, Debug)]
pub struct MixerWidths {
    /// Mixing LSTM / FC width (Table 1: 128).
    pub mix_hidden: usize,
    /// QMIX embedding (32).
    pub qmix_embed: usize,
    /// QMIX hypernetwork width (64).
    pub hypernet_hidden: usize,
}

/// Builds the mixer of `kind`, registering its parameters under `mixer.*` in `ps`.
pub fn build(
    kind: MixerKind,
    dims: MixerDims,
    widths: MixerWidths,
    ps: &mut ParamStore,
    rng: &mut ChaCha8Rng,
) -> Result<Box<dyn Mixer>, LearnError> {
    Ok(match kind {
        MixerKind::Vdn => Box::new(vdn::VdnMixer::new(dims)),
        MixerKind::Qmix => Box::new(qmix::QmixMixer::new(dims, widths, ps, rng)?),
        MixerKind::LstmMix => Box::new(lstm_mix::LstmMixer::new(dims, widths, ps, rng)?),
        MixerKind::FcMix => Box::new(fc_mix::FcMixer::new(dims, widths, ps, rng)?),
        MixerKind::None => {
            return Err(LearnError::Shape(
                "MAPPO has no mixer: it is trained by pgl_learn::mappo, not the Q-learner".into(),
            ))
        }
    })
}

/// The monotone read-out shared by the LSTM and FC mixers: from a mixing feature `z [R, Z]`,
/// `W = softplus(W_z z + b_z) [R, N]`, `b = W_b z + b_b [R]`, `Q_tot = Σ_i W_i Q^i + b`.
#[derive(Clone, Debug)]
pub struct MonotoneHead {
    w: Linear,
    b: Linear,
    n: usize,
}

/// What [`MonotoneHead::backward`] needs from its forward pass.
#[derive(Clone, Debug, Default)]
pub struct HeadCache {
    rows: usize,
    z: Vec<f32>,
    w_pre: Vec<f32>,
    w: Vec<f32>,
    q: Vec<f32>,
}

impl MonotoneHead {
    pub fn new(
        ps: &mut ParamStore,
        z_dim: usize,
        n: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, LearnError> {
        Ok(Self {
            w: Linear::new(ps, "mixer.w_z", z_dim, n, true, rng)?,
            b: Linear::new(ps, "mixer.w_b", z_dim, 1, true, rng)?,
            n,
        })
    }

    /// `z [R, Z]`, `q [R, N]` → `Q_tot [R]` and the cache for backward.
    pub fn forward(
        &self,
        ps: &ParamStore,
        rows: usize,
        z: Vec<f32>,
        q: &[f32],
    ) -> Result<(Vec<f32>, HeadCache), LearnError> {
        let n = self.n;
        let mut w_pre = vec![0.0; rows * n];
        self.w.forward(ps, rows, &z, &mut w_pre)?;
        let mut w = w_pre.clone();
        Activation::Softplus.forward_inplace(&mut w);
        let mut out = vec![0.0; rows];
        self.b.forward(ps, rows, &z, &mut out)?;
        for r in 0..rows {
            let (wr, qr) = (&w[r * n..(r + 1) * n], &q[r * n..(r + 1) * n]);
            out[r] += wr.iter().zip(qr).map(|(a, b)| a * b).sum::<f32>();
        }
        let cache = HeadCache {
            rows,
            z,
            w_pre,
            w,
            q: q.to_vec(),
        };
        Ok((out, cache))
    }

    /// Backward: returns `(dq [R, N], dz [R, Z])`.
    pub fn backward(
        &self,
        ps: &mut ParamStore,
        c: &HeadCache,
        dy: &[f32],
    ) -> Result<(Vec<f32>, Vec<f32>), LearnError> {
        let (rows, n) = (c.rows, self.n);
        let mut dq = vec![0.0; rows * n];
        let mut dw = vec![0.0; rows * n];
        for r in 0..rows {
            for i in 0..n {
                dq[r * n + i] = dy[r] * c.w[r * n + i];
                dw[r * n + i] = dy[r] * c.q[r * n + i];
            }
        }
        Activation::Softplus.backward(&c.w_pre, &c.w, &mut dw)?;
        let z_dim = self.w.in_dim;
        let mut dz = vec![0.0; rows * z_dim];
        self.w.backward(ps, rows, &c.z, &dw, Some(&mut dz))?;
        let mut dz_b = vec![0.0; rows * z_dim];
        self.b.backward(ps, rows, &c.z, dy, Some(&mut dz_b))?;
        for (a, b) in dz.iter_mut().zip(&dz_b) {
            *a += b;
        }
        Ok((dq, dz))
    }
}

#[cfg(test)]
pub(crate) mod testutil {
    //! Checks every mixer must pass: monotonicity in each `Q^i` (from the backward pass and by
    //! finite differences) and gradients that agree with finite differences.
    use super::*;
    use rand::{Rng, SeedableRng};

    pub struct Case {
        pub t: usize,
        pub b: usize,
        pub q: Vec<f32>,
        pub hidden: Vec<f32>,
        pub state: Vec<f32>,
    }

    pub fn case(dims: MixerDims, t: usize, b: usize, seed: u64) -> Case {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut v = |n: usize| {
            (0..n)
                .map(|_| rng.gen_range(-1.0f32..1.0))
                .collect::<Vec<_>>()
        };
        Case {
            t,
            b,
            q: v(t * b * dims.n_agents),
            hidden: v(t * b * dims.n_agents * dims.hidden_dim),
            state: v(t * b * dims.state_dim),
        }
    }

    fn eval(m: &mut dyn Mixer, ps: &ParamStore, c: &Case, q: &[f32], h: &[f32]) -> f32 {
        let x = MixInput {
            t: c.t,
            b: c.b,
            q,
            hidden: h,
            state: &c.state,
        };
        m.forward(ps, &x, false).unwrap().iter().sum()
    }

    /// ∂Q_tot/∂Q^i ≥ 0 everywhere, and the analytic input gradients match central differences
    /// of the summed output (the mixers run in f32, so the tolerance is loose but meaningful).
    pub fn check_mixer(m: &mut dyn Mixer, ps: &mut ParamStore, c: &Case) {
        let x = MixInput {
            t: c.t,
            b: c.b,
            q: &c.q,
            hidden: &c.hidden,
            state: &c.state,
        };
        let out = m.forward(ps, &x, true).unwrap();
        assert_eq!(out.len(), c.t * c.b);
        ps.zero_grad();
        let g = m.backward(ps, &vec![1.0; c.t * c.b]).unwrap();
        assert_eq!(g.dq.len(), c.q.len());
        assert!(
            g.dq.iter().all(|&d| d >= 0.0),
            "mixer is not monotone: {:?}",
            g.dq
        );
        let eps = 1e-2;
        for k in (0..c.q.len()).step_by(3) {
            let (mut qp, mut qm) = (c.q.clone(), c.q.clone());
            qp[k] += eps;
            qm[k] -= eps;
            let fd =
                (eval(m, ps, c, &qp, &c.hidden) - eval(m, ps, c, &qm, &c.hidden)) / (2.0 * eps);
            assert!(fd >= -1e-4, "finite difference not monotone at {k}: {fd}");
            assert!(
                (fd - g.dq[k]).abs() < 2e-2 * (1.0 + fd.abs()),
                "dq[{k}]: {} vs fd {fd}",
                g.dq[k]
            );
        }
        if let Some(dh) = &g.dhidden {
            assert_eq!(dh.len(), c.hidden.len());
            for k in (0..c.hidden.len()).step_by(c.hidden.len() / 7 + 1) {
                let (mut hp, mut hm) = (c.hidden.clone(), c.hidden.clone());
                hp[k] += eps;
                hm[k] -= eps;
                let fd = (eval(m, ps, c, &c.q, &hp) - eval(m, ps, c, &c.q, &hm)) / (2.0 * eps);
                assert!(
                    (fd - dh[k]).abs() < 2e-2 * (1.0 + fd.abs()),
                    "dh[{k}]: {} vs fd {fd}",
                    dh[k]
                );
            }
        }
    }
}
