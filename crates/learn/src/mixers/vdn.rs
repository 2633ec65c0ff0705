//! VDN (Sunehag et al. 2018): `Q_tot = Σ_i Q^i`. No parameters; the baseline every other mixer
//! must beat.

use pgl_nn::ParamStore;

use super::{MixGrad, MixInput, Mixer, MixerDims};
use crate::error::LearnError;

/// The additive mixer.
#[derive(Clone, Debug)]
pub struct VdnMixer {
    n: usize,
    rows: usize,
}

impl VdnMixer {
    pub fn new(dims: MixerDims) -> Self {
        Self {
            n: dims.n_agents,
            rows: 0,
        }
    }
}

impl Mixer for VdnMixer {
    /// `q [T, B, N] → Q_tot [T, B]`.
    fn forward(
        &mut self,
        _ps: &ParamStore,
        x: &MixInput<'_>,
        keep: bool,
    ) -> Result<Vec<f32>, LearnError> {
        let rows = x.t * x.b;
        if x.q.len() != rows * self.n {
            return Err(LearnError::Shape(format!(
                "VDN q: {} != {rows}·{}",
                x.q.len(),
                self.n
            )));
        }
        if keep {
            self.rows = rows;
        }
        Ok(x.q.chunks_exact(self.n).map(|r| r.iter().sum()).collect())
    }

    fn backward(&mut self, _ps: &mut ParamStore, dq_tot: &[f32]) -> Result<MixGrad, LearnError> {
        if dq_tot.len() != self.rows {
            return Err(LearnError::Shape(
                "VDN backward without matching forward".into(),
            ));
        }
        let dq = dq_tot
            .iter()
            .flat_map(|&d| std::iter::repeat_n(d, self.n))
            .collect();
        Ok(MixGrad { dq, dhidden: None })
    }

    fn uses_hidden(&self) -> bool {
        false
    }

    fn uses_state(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mixers::testutil::{case, check_mixer};

    #[test]
    fn vdn_sums_and_is_monotone() {
        let dims = MixerDims {
            n_agents: 3,
            hidden_dim: 2,
            state_dim: 4,
        };
        let c = case(dims, 2, 2, 1);
        let mut m = VdnMixer::new(dims);
        let mut ps = ParamStore::new();
        let x = MixInput {
            t: 2,
            b: 2,
            q: &c.q,
            hidden: &[],
            state: &[],
        };
        let out = m.forward(&ps, &x, false).unwrap();
        assert!((out[1] - (c.q[3] + c.q[4] + c.q[5])).abs() < 1e-6);
        check_mixer(&mut m, &mut ps, &c);
    }
}
