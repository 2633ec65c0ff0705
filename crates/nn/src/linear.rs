//! The fully connected layer `y = x·Wᵀ + b` with PyTorch's layout (`weight [out, in]`,
//! `bias [out]`) and default initialisation (uniform ±1/√in). It sits everywhere in the agent and
//! mixer networks: observation encoder, Q head, hypernetworks, mixer weight heads.
//!
//! Inputs are batches of rows `[n, in]`; for sequences pass all timesteps at once
//! (`n = T·B`), which turns T small products into one GEMM.

use rand_chacha::ChaCha8Rng;

use crate::error::{check_len, Result};
use crate::gemm::{sgemm, Trans};
use crate::params::{Init, ParamId, ParamStore};

/// A linear layer; the parameters live in a [`ParamStore`].
#[derive(Clone, Debug)]
pub struct Linear {
    /// `{prefix}.weight`, shape `[out, in]`.
    pub weight: ParamId,
    /// `{prefix}.bias`, shape `[out]` (absent for a bias-free layer).
    pub bias: Option<ParamId>,
    /// Input features.
    pub in_dim: usize,
    /// Output features.
    pub out_dim: usize,
}

impl Linear {
    /// Registers `{prefix}.weight` (and `{prefix}.bias` when `bias`) with PyTorch's default init.
    pub fn new(
        ps: &mut ParamStore,
        prefix: &str,
        in_dim: usize,
        out_dim: usize,
        bias: bool,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self> {
        let bound = 1.0 / (in_dim.max(1) as f32).sqrt();
        let weight = ps.add(
            &format!("{prefix}.weight"),
            &[out_dim, in_dim],
            Init::Uniform(bound),
            rng,
        )?;
        let bias = if bias {
            Some(ps.add(
                &format!("{prefix}.bias"),
                &[out_dim],
                Init::Uniform(bound),
                rng,
            )?)
        } else {
            None
        };
        Ok(Self {
            weight,
            bias,
            in_dim,
            out_dim,
        })
    }

    /// `y [n, out] = x [n, in] · Wᵀ + b`. `y` is overwritten.
    pub fn forward(&self, ps: &ParamStore, n: usize, x: &[f32], y: &mut [f32]) -> Result<()> {
        check_len("Linear::forward x", n * self.in_dim, x.len())?;
        check_len("Linear::forward y", n * self.out_dim, y.len())?;
        let beta = match self.bias {
            Some(b) => {
                let b = ps.value(b);
                for row in y.chunks_exact_mut(self.out_dim) {
                    row.copy_from_slice(b);
                }
                1.0
            }
            None => 0.0,
        };
        sgemm(
            n,
            self.in_dim,
            self.out_dim,
            1.0,
            x,
            Trans::No,
            ps.value(self.weight),
            Trans::Yes,
            beta,
            y,
        );
        Ok(())
    }

    /// Backward of [`Linear::forward`] for the same `x`: accumulates `dW += dyᵀ·x` and
    /// `db += Σ_rows dy` into the store's gradients and, when `dx` is given, overwrites
    /// `dx [n, in] = dy [n, out] · W`.
    pub fn backward(
        &self,
        ps: &mut ParamStore,
        n: usize,
        x: &[f32],
        dy: &[f32],
        dx: Option<&mut [f32]>,
    ) -> Result<()> {
        check_len("Linear::backward x", n * self.in_dim, x.len())?;
        check_len("Linear::backward dy", n * self.out_dim, dy.len())?;
        if let Some(dx) = dx {
            check_len("Linear::backward dx", n * self.in_dim, dx.len())?;
            sgemm(
                n,
                self.out_dim,
                self.in_dim,
                1.0,
                dy,
                Trans::No,
                ps.value(self.weight),
                Trans::No,
                0.0,
                dx,
            );
        }
        sgemm(
            self.out_dim,
            n,
            self.in_dim,
            1.0,
            dy,
            Trans::Yes,
            x,
            Trans::No,
            1.0,
            ps.grad_mut(self.weight),
        );
        if let Some(b) = self.bias {
            add_column_sums(dy, self.out_dim, ps.grad_mut(b));
        }
        Ok(())
    }
}

/// `acc[j] += Σ_i m[i, j]` for a row-major matrix `m` with `cols` columns (bias gradients).
pub(crate) fn add_column_sums(m: &[f32], cols: usize, acc: &mut [f32]) {
    for row in m.chunks_exact(cols) {
        for (a, v) in acc.iter_mut().zip(row) {
            *a += *v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn forward_matches_hand_computation_and_rejects_bad_shapes() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut ps = ParamStore::new();
        let l = Linear::new(&mut ps, "fc", 2, 2, true, &mut rng).unwrap();
        ps.value_mut(l.weight)
            .copy_from_slice(&[1.0, 2.0, 3.0, 4.0]);
        ps.value_mut(l.bias.unwrap()).copy_from_slice(&[0.5, -0.5]);
        let mut y = [0.0; 2];
        l.forward(&ps, 1, &[1.0, 1.0], &mut y).unwrap();
        assert_eq!(y, [3.5, 6.5]);
        assert!(l.forward(&ps, 2, &[1.0, 1.0], &mut y).is_err());
        assert!(l.backward(&mut ps, 1, &[1.0], &[1.0, 1.0], None).is_err());
    }
}
