//! PGL-QMIX's system-level mixing LSTM: the agents' hidden states are concatenated,
//! `m_t = concat(h_t^1 … h_t^N)`, and run through `LSTM_mix` over the episode (zero initial
//! state) to give `z_t`; then `W(t) = softplus(W_z z_t + b_z) ∈ R^N`, `b(t) = W_b z_t + b_b` and
//! `Q_tot = Σ_i W_i(t) Q^i + b(t)`. The softplus makes Q_tot monotone in every `Q^i`, and the
//! recurrence lets the mixing weights depend on the team's history, not on one time step.

use pgl_nn::{Lstm, LstmCache, ParamStore};
use rand_chacha::ChaCha8Rng;

use super::{HeadCache, MixGrad, MixInput, Mixer, MixerDims, MixerWidths, MonotoneHead};
use crate::error::LearnError;

/// The mixing LSTM with its monotone read-out.
#[derive(Debug)]
pub struct LstmMixer {
    dims: MixerDims,
    lstm: Lstm,
    head: MonotoneHead,
    /// Activations of the last kept forward (the hidden input, its LSTM cache and the head's).
    kept: Option<(Vec<f32>, HeadCache)>,
    cache: LstmCache,
    /// Scratch of the forwards that are not kept (target network), which run
    /// [`Lstm::infer_seq`] (same outputs, nothing kept for a backward pass).
    scratch: Vec<f32>,
}

impl LstmMixer {
    pub fn new(
        dims: MixerDims,
        w: MixerWidths,
        ps: &mut ParamStore,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, LearnError> {
        let m_dim = dims.n_agents * dims.hidden_dim;
        Ok(Self {
            dims,
            lstm: Lstm::new(ps, "mixer.lstm", m_dim, w.mix_hidden, rng)?,
            head: MonotoneHead::new(ps, w.mix_hidden, dims.n_agents, rng)?,
            kept: None,
            cache: LstmCache::default(),
            scratch: Vec::new(),
        })
    }
}

impl Mixer for LstmMixer {
    /// `q [T, B, N]`, `hidden [T, B, N·H]` → `Q_tot [T, B]`; the LSTM runs over T with the B
    /// episodes as its batch, from a zero state at t = 0.
    fn forward(
        &mut self,
        ps: &ParamStore,
        x: &MixInput<'_>,
        keep: bool,
    ) -> Result<Vec<f32>, LearnError> {
        let rows = x.t * x.b;
        let (n, h) = (self.dims.n_agents, self.dims.hidden_dim);
        if x.q.len() != rows * n || x.hidden.len() != rows * n * h {
            return Err(LearnError::Shape(format!(
                "LSTM mixer: q {} / hidden {} for {rows} rows",
                x.q.len(),
                x.hidden.len()
            )));
        }
        let z = if keep {
            self.lstm
                .forward_seq(ps, x.t, x.b, x.hidden, None, None, &mut self.cache)?;
            self.cache.h().to_vec() // [T, B, Z]
        } else {
            let mut z = vec![0.0; rows * self.lstm.hidden];
            self.lstm
                .infer_seq(ps, x.t, x.b, x.hidden, &mut z, &mut self.scratch)?;
            z
        };
        let (out, hc) = self.head.forward(ps, rows, z, x.q)?;
        self.kept = if keep {
            Some((x.hidden.to_vec(), hc))
        } else {
            self.kept.take()
        };
        Ok(out)
    }

    fn backward(&mut self, ps: &mut ParamStore, dy: &[f32]) -> Result<MixGrad, LearnError> {
        let (hidden, hc) = self.kept.take().ok_or_else(|| {
            LearnError::Shape("LSTM mixer backward without a kept forward".into())
        })?;
        let (dq, dz) = self.head.backward(ps, &hc, dy)?;
        let mut dh = vec![0.0; hidden.len()];
        self.lstm
            .backward_seq(ps, &hidden, &dz, &mut self.cache, Some(&mut dh), None, None)?;
        Ok(MixGrad {
            dq,
            dhidden: Some(dh),
        })
    }

    fn uses_hidden(&self) -> bool {
        true
    }

    fn uses_state(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mixers::testutil::{case, check_mixer};
    use rand::SeedableRng;

    #[test]
    fn lstm_mixer_is_monotone_and_differentiable_through_time() {
        let dims = MixerDims {
            n_agents: 3,
            hidden_dim: 4,
            state_dim: 2,
        };
        let widths = MixerWidths {
            mix_hidden: 6,
            qmix_embed: 2,
            hypernet_hidden: 2,
        };
        let mut ps = ParamStore::new();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut m = LstmMixer::new(dims, widths, &mut ps, &mut rng).unwrap();
        check_mixer(&mut m, &mut ps, &case(dims, 4, 2, 6));
    }

    #[test]
    fn mixing_weights_depend_on_history() {
        // Same q and hidden at the last step, different earlier hidden states: a recurrent
        // mixer must give different Q_tot there (the FC mixer would not).
        let dims = MixerDims {
            n_agents: 2,
            hidden_dim: 3,
            state_dim: 1,
        };
        let widths = MixerWidths {
            mix_hidden: 5,
            qmix_embed: 2,
            hypernet_hidden: 2,
        };
        let mut ps = ParamStore::new();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut m = LstmMixer::new(dims, widths, &mut ps, &mut rng).unwrap();
        let c = case(dims, 3, 1, 3);
        let mut h2 = c.hidden.clone();
        for v in &mut h2[..6] {
            *v += 0.7;
        }
        let run = |m: &mut LstmMixer, h: &[f32]| {
            let x = MixInput {
                t: 3,
                b: 1,
                q: &c.q,
                hidden: h,
                state: &[],
            };
            m.forward(&ps, &x, false).unwrap()[2]
        };
        let (a, b) = (run(&mut m, &c.hidden), run(&mut m, &h2));
        assert!((a - b).abs() > 1e-4, "{a} vs {b}");
    }
}
