//! The No-sLSTM ablation of PGL-QMIX: the system-level mixing LSTM replaced by one FC + ReLU
//! layer of the same width on `m_t = concat(h_t^1 … h_t^N)`, feeding the same monotone read-out
//! (`W(t) = softplus(W_z z_t + b_z)`, `b(t) = W_b z_t + b_b`). Each time step is mixed on its
//! own, without memory.

use pgl_nn::{Activation, ParamStore};
use rand_chacha::ChaCha8Rng;

use super::{HeadCache, MixGrad, MixInput, Mixer, MixerDims, MixerWidths, MonotoneHead};
use crate::error::LearnError;
use crate::ff::{FfCache, FfStack};

/// FC mixer on the agents' hidden states.
#[derive(Debug)]
pub struct FcMixer {
    dims: MixerDims,
    fc: FfStack,
    head: MonotoneHead,
    cache: Option<(FfCache, HeadCache)>,
}

impl FcMixer {
    pub fn new(
        dims: MixerDims,
        w: MixerWidths,
        ps: &mut ParamStore,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, LearnError> {
        let m_dim = dims.n_agents * dims.hidden_dim;
        Ok(Self {
            dims,
            fc: FfStack::new(
                ps,
                &[("mixer.fc", m_dim, w.mix_hidden, Activation::Relu)],
                rng,
            )?,
            head: MonotoneHead::new(ps, w.mix_hidden, dims.n_agents, rng)?,
            cache: None,
        })
    }
}

impl Mixer for FcMixer {
    /// `q [T, B, N]`, `hidden [T, B, N·H]` → `Q_tot [T, B]`.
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
                "FC mixer: q {} / hidden {} for {rows} rows",
                x.q.len(),
                x.hidden.len()
            )));
        }
        let fc = self.fc.forward(ps, rows, x.hidden)?; // z [R, Z]
        let (out, hc) = self.head.forward(ps, rows, fc.out.clone(), x.q)?;
        self.cache = keep.then_some((fc, hc));
        Ok(out)
    }

    fn backward(&mut self, ps: &mut ParamStore, dy: &[f32]) -> Result<MixGrad, LearnError> {
        let (fc, hc) = self
            .cache
            .take()
            .ok_or_else(|| LearnError::Shape("FC mixer backward without a kept forward".into()))?;
        let (dq, dz) = self.head.backward(ps, &hc, dy)?;
        let dh = self.fc.backward(ps, &fc, &dz, true)?;
        Ok(MixGrad { dq, dhidden: dh })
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
    fn fc_mixer_is_monotone_and_differentiable() {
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
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let mut m = FcMixer::new(dims, widths, &mut ps, &mut rng).unwrap();
        check_mixer(&mut m, &mut ps, &case(dims, 2, 3, 4));
    }
}
