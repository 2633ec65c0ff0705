//! QMIX (Rashid et al. 2018) as in PyMARL's `modules/mixers/qmix.py`: hypernetworks conditioned
//! on the global state produce the weights of a two-layer mixing network,
//! `Q_tot = |W_2(s)|ᵀ · elu(|W_1(s)|ᵀ q + b_1(s)) + V(s)`, so that Q_tot is monotone in every
//! `Q^i`. Hypernetworks are two-layer (width 64) as PyMARL's `hypernet_layers = 2`; the state
//! bias `V(s)` is a two-layer net with a ReLU.

use pgl_nn::{Activation, ParamStore};
use rand_chacha::ChaCha8Rng;

use super::{MixGrad, MixInput, Mixer, MixerDims, MixerWidths};
use crate::error::LearnError;
use crate::ff::{FfCache, FfStack};

/// The hypernetwork mixer.
#[derive(Debug)]
pub struct QmixMixer {
    n: usize,
    embed: usize,
    state_dim: usize,
    hyper_w1: FfStack,
    hyper_b1: FfStack,
    hyper_w2: FfStack,
    v: FfStack,
    cache: Option<Cache>,
}

#[derive(Debug)]
struct Cache {
    rows: usize,
    q: Vec<f32>,
    w1: FfCache,
    b1: FfCache,
    w2: FfCache,
    v: FfCache,
    /// `[R, E]` before and after the ELU.
    pre: Vec<f32>,
    hid: Vec<f32>,
}

impl QmixMixer {
    pub fn new(
        dims: MixerDims,
        w: MixerWidths,
        ps: &mut ParamStore,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, LearnError> {
        let (s, e, h, n) = (
            dims.state_dim,
            w.qmix_embed,
            w.hypernet_hidden,
            dims.n_agents,
        );
        use Activation::{Identity, Relu};
        Ok(Self {
            n,
            embed: e,
            state_dim: s,
            hyper_w1: FfStack::new(
                ps,
                &[
                    ("mixer.hyper_w_1.0", s, h, Relu),
                    ("mixer.hyper_w_1.2", h, e * n, Identity),
                ],
                rng,
            )?,
            hyper_b1: FfStack::new(ps, &[("mixer.hyper_b_1", s, e, Identity)], rng)?,
            hyper_w2: FfStack::new(
                ps,
                &[
                    ("mixer.hyper_w_final.0", s, h, Relu),
                    ("mixer.hyper_w_final.2", h, e, Identity),
                ],
                rng,
            )?,
            v: FfStack::new(
                ps,
                &[("mixer.V.0", s, e, Relu), ("mixer.V.2", e, 1, Identity)],
                rng,
            )?,
            cache: None,
        })
    }
}

impl Mixer for QmixMixer {
    /// `q [T, B, N]`, `state [T, B, S]` → `Q_tot [T, B]`.
    fn forward(
        &mut self,
        ps: &ParamStore,
        x: &MixInput<'_>,
        keep: bool,
    ) -> Result<Vec<f32>, LearnError> {
        let (rows, n, e) = (x.t * x.b, self.n, self.embed);
        if x.q.len() != rows * n || x.state.len() != rows * self.state_dim {
            return Err(LearnError::Shape(format!(
                "QMIX: q {} / state {} for {rows} rows of {n} agents, state {}",
                x.q.len(),
                x.state.len(),
                self.state_dim
            )));
        }
        let w1 = self.hyper_w1.forward(ps, rows, x.state)?; // [R, N·E] (raw)
        let b1 = self.hyper_b1.forward(ps, rows, x.state)?; // [R, E]
        let w2 = self.hyper_w2.forward(ps, rows, x.state)?; // [R, E] (raw)
        let v = self.v.forward(ps, rows, x.state)?; // [R, 1]
        let mut pre = b1.out.clone();
        for r in 0..rows {
            for i in 0..n {
                let qi = x.q[r * n + i];
                let wrow = &w1.out[(r * n + i) * e..(r * n + i + 1) * e];
                for (p, w) in pre[r * e..(r + 1) * e].iter_mut().zip(wrow) {
                    *p += qi * w.abs();
                }
            }
        }
        let mut hid = pre.clone();
        Activation::Elu { alpha: 1.0 }.forward_inplace(&mut hid);
        let out: Vec<f32> = (0..rows)
            .map(|r| {
                let h = &hid[r * e..(r + 1) * e];
                let w = &w2.out[r * e..(r + 1) * e];
                h.iter().zip(w).map(|(a, b)| a * b.abs()).sum::<f32>() + v.out[r]
            })
            .collect();
        self.cache = keep.then(|| Cache {
            rows,
            q: x.q.to_vec(),
            w1,
            b1,
            w2,
            v,
            pre,
            hid,
        });
        Ok(out)
    }

    fn backward(&mut self, ps: &mut ParamStore, dy: &[f32]) -> Result<MixGrad, LearnError> {
        let c = self
            .cache
            .take()
            .ok_or_else(|| LearnError::Shape("QMIX backward without a kept forward".into()))?;
        let (rows, n, e) = (c.rows, self.n, self.embed);
        if dy.len() != rows {
            return Err(LearnError::Shape(format!(
                "QMIX dq_tot {} != {rows}",
                dy.len()
            )));
        }
        let sign = |w: f32| {
            if w > 0.0 {
                1.0
            } else if w < 0.0 {
                -1.0
            } else {
                0.0
            }
        };
        let mut dw2 = vec![0.0; rows * e];
        let mut dhid = vec![0.0; rows * e];
        for r in 0..rows {
            for k in 0..e {
                let w = c.w2.out[r * e + k];
                dw2[r * e + k] = dy[r] * c.hid[r * e + k] * sign(w);
                dhid[r * e + k] = dy[r] * w.abs();
            }
        }
        Activation::Elu { alpha: 1.0 }.backward(&c.pre, &c.hid, &mut dhid)?; // now d pre
        let mut dw1 = vec![0.0; rows * n * e];
        let mut dq = vec![0.0; rows * n];
        for r in 0..rows {
            let dp = &dhid[r * e..(r + 1) * e];
            for i in 0..n {
                let base = (r * n + i) * e;
                let qi = c.q[r * n + i];
                let mut acc = 0.0;
                for k in 0..e {
                    let w = c.w1.out[base + k];
                    acc += w.abs() * dp[k];
                    dw1[base + k] = qi * dp[k] * sign(w);
                }
                dq[r * n + i] = acc;
            }
        }
        self.hyper_w1.backward(ps, &c.w1, &dw1, false)?;
        self.hyper_b1.backward(ps, &c.b1, &dhid, false)?;
        self.hyper_w2.backward(ps, &c.w2, &dw2, false)?;
        self.v.backward(ps, &c.v, dy, false)?;
        Ok(MixGrad { dq, dhidden: None })
    }

    fn uses_hidden(&self) -> bool {
        false
    }

    fn uses_state(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mixers::testutil::{case, check_mixer};
    use rand::SeedableRng;

    #[test]
    fn qmix_is_monotone_and_its_gradients_match_finite_differences() {
        let dims = MixerDims {
            n_agents: 4,
            hidden_dim: 1,
            state_dim: 6,
        };
        let widths = MixerWidths {
            mix_hidden: 8,
            qmix_embed: 5,
            hypernet_hidden: 7,
        };
        let mut ps = ParamStore::new();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut m = QmixMixer::new(dims, widths, &mut ps, &mut rng).unwrap();
        let c = case(dims, 3, 2, 2);
        check_mixer(&mut m, &mut ps, &c);
        assert!(
            ps.grads().iter().any(|&g| g != 0.0),
            "hypernetworks received no gradient"
        );
    }
}
