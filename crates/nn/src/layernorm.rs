//! Layer normalisation over the feature axis of `[n, F]` rows (PyTorch `nn.LayerNorm(F)` with
//! its default `eps` 1e-5 and elementwise affine): `y = (x − μ) / √(σ² + eps) · γ + β`, where μ
//! and σ² are the row's mean and biased variance. rMAPPO normalises every network input this
//! way (`use_feature_normalization`). The backward pass recomputes the row statistics from `x`,
//! so no cache is kept.

use rand_chacha::ChaCha8Rng;

use crate::error::{check_len, Result};
use crate::params::{Init, ParamId, ParamStore};

/// A LayerNorm over `dim` features; `{prefix}.weight` (γ, init 1) and `{prefix}.bias` (β, init 0).
#[derive(Clone, Debug)]
pub struct LayerNorm {
    /// γ, `[dim]`.
    pub weight: ParamId,
    /// β, `[dim]`.
    pub bias: ParamId,
    /// Features per row.
    pub dim: usize,
    /// Added to the variance (PyTorch default 1e-5).
    pub eps: f32,
}

/// Mean and 1/√(σ² + eps) of one row, accumulated in f64.
fn row_stats(row: &[f32], eps: f32) -> (f32, f32) {
    let n = row.len().max(1) as f64;
    let mean = row.iter().map(|&v| v as f64).sum::<f64>() / n;
    let var = row
        .iter()
        .map(|&v| (v as f64 - mean) * (v as f64 - mean))
        .sum::<f64>()
        / n;
    (mean as f32, (1.0 / (var + eps as f64).sqrt()) as f32)
}

impl LayerNorm {
    /// Registers `{prefix}.weight` = 1 and `{prefix}.bias` = 0 (PyTorch's init).
    pub fn new(
        ps: &mut ParamStore,
        prefix: &str,
        dim: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self> {
        Ok(Self {
            weight: ps.add(
                &format!("{prefix}.weight"),
                &[dim],
                Init::Constant(1.0),
                rng,
            )?,
            bias: ps.add(&format!("{prefix}.bias"), &[dim], Init::Zeros, rng)?,
            dim,
            eps: 1e-5,
        })
    }

    /// `y [n, F] = LayerNorm(x [n, F])`.
    pub fn forward(&self, ps: &ParamStore, n: usize, x: &[f32], y: &mut [f32]) -> Result<()> {
        check_len("LayerNorm::forward x", n * self.dim, x.len())?;
        check_len("LayerNorm::forward y", n * self.dim, y.len())?;
        let (g, b) = (ps.value(self.weight), ps.value(self.bias));
        for (xr, yr) in x.chunks_exact(self.dim).zip(y.chunks_exact_mut(self.dim)) {
            let (mean, inv) = row_stats(xr, self.eps);
            for j in 0..self.dim {
                yr[j] = (xr[j] - mean) * inv * g[j] + b[j];
            }
        }
        Ok(())
    }

    /// Accumulates dγ, dβ from `dy` and, when given, overwrites `dx`:
    /// `dx = inv · (d̂ − mean(d̂) − x̂ · mean(d̂ ⊙ x̂))` with `d̂ = dy ⊙ γ`.
    pub fn backward(
        &self,
        ps: &mut ParamStore,
        n: usize,
        x: &[f32],
        dy: &[f32],
        mut dx: Option<&mut [f32]>,
    ) -> Result<()> {
        let f = self.dim;
        check_len("LayerNorm::backward x", n * f, x.len())?;
        check_len("LayerNorm::backward dy", n * f, dy.len())?;
        if let Some(dx) = dx.as_deref() {
            check_len("LayerNorm::backward dx", n * f, dx.len())?;
        }
        let g = ps.value(self.weight).to_vec();
        let mut dg = vec![0.0f32; f];
        let mut db = vec![0.0f32; f];
        let mut xhat = vec![0.0f32; f];
        for r in 0..n {
            let (xr, dyr) = (&x[r * f..(r + 1) * f], &dy[r * f..(r + 1) * f]);
            let (mean, inv) = row_stats(xr, self.eps);
            let (mut s1, mut s2) = (0.0f64, 0.0f64);
            for j in 0..f {
                xhat[j] = (xr[j] - mean) * inv;
                dg[j] += dyr[j] * xhat[j];
                db[j] += dyr[j];
                let d = (dyr[j] * g[j]) as f64;
                s1 += d;
                s2 += d * xhat[j] as f64;
            }
            if let Some(dx) = dx.as_deref_mut() {
                let (m1, m2) = ((s1 / f as f64) as f32, (s2 / f as f64) as f32);
                for j in 0..f {
                    dx[r * f + j] = inv * (dyr[j] * g[j] - m1 - xhat[j] * m2);
                }
            }
        }
        for (a, v) in ps.grad_mut(self.weight).iter_mut().zip(&dg) {
            *a += v;
        }
        for (a, v) in ps.grad_mut(self.bias).iter_mut().zip(&db) {
            *a += v;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn rows_come_out_with_zero_mean_and_unit_variance() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut ps = ParamStore::new();
        let ln = LayerNorm::new(&mut ps, "ln", 4, &mut rng).unwrap();
        let x = [1.0, 2.0, 3.0, 4.0, -5.0, 0.0, 5.0, 10.0];
        let mut y = [0.0; 8];
        ln.forward(&ps, 2, &x, &mut y).unwrap();
        for row in y.chunks(4) {
            let m: f32 = row.iter().sum::<f32>() / 4.0;
            let v: f32 = row.iter().map(|a| (a - m) * (a - m)).sum::<f32>() / 4.0;
            assert!(m.abs() < 1e-6 && (v - 1.0).abs() < 1e-4, "{row:?}");
        }
        // (1 − 2.5) / √1.25 for the first element.
        assert!((y[0] + 1.5 / 1.25f32.sqrt()).abs() < 1e-4);
        assert!(ln.forward(&ps, 3, &x, &mut y).is_err());
    }
}
