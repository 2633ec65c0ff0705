//! Running normalisation of the value targets, as rMAPPO's `ValueNorm`: exponentially weighted
//! mean and mean square of the returns (β = 0.99999 per update) with a debiasing term, so that
//! early on the statistics are the plain average of the batches seen. The critic predicts
//! normalised values; GAE works on denormalised ones; the value loss compares the critic's
//! output with normalised returns.

use serde::{Deserialize, Serialize};

/// Running statistics of the value targets.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ValueNorm {
    /// Weight of the old statistics per update (rMAPPO 0.99999).
    pub beta: f64,
    pub running_mean: f64,
    pub running_mean_sq: f64,
    pub debiasing_term: f64,
}

impl Default for ValueNorm {
    fn default() -> Self {
        Self {
            beta: 0.99999,
            running_mean: 0.0,
            running_mean_sq: 0.0,
            debiasing_term: 0.0,
        }
    }
}

impl ValueNorm {
    /// Debiased mean and variance (variance clamped at 1e-2 like rMAPPO's).
    pub fn mean_var(&self) -> (f64, f64) {
        let d = self.debiasing_term.max(1e-5);
        let mean = self.running_mean / d;
        let sq = self.running_mean_sq / d;
        (mean, (sq - mean * mean).max(1e-2))
    }

    /// Folds one batch of targets into the statistics.
    pub fn update(&mut self, x: &[f32]) {
        if x.is_empty() {
            return;
        }
        let n = x.len() as f64;
        let m = x.iter().map(|&v| v as f64).sum::<f64>() / n;
        let sq = x.iter().map(|&v| (v as f64) * (v as f64)).sum::<f64>() / n;
        let b = self.beta;
        self.running_mean = b * self.running_mean + (1.0 - b) * m;
        self.running_mean_sq = b * self.running_mean_sq + (1.0 - b) * sq;
        self.debiasing_term = b * self.debiasing_term + (1.0 - b);
    }

    /// `(x − mean) / std` in place.
    pub fn normalize(&self, x: &mut [f32]) {
        let (m, v) = self.mean_var();
        let s = v.sqrt();
        x.iter_mut().for_each(|a| *a = ((*a as f64 - m) / s) as f32);
    }

    /// `x · std + mean` in place.
    pub fn denormalize(&self, x: &mut [f32]) {
        let (m, v) = self.mean_var();
        let s = v.sqrt();
        x.iter_mut().for_each(|a| *a = (*a as f64 * s + m) as f32);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_are_the_debiased_average_of_the_batches() {
        let mut n = ValueNorm::default();
        n.update(&[1.0, 3.0]);
        let (m, v) = n.mean_var();
        assert!((m - 2.0).abs() < 1e-9 && (v - 1.0).abs() < 1e-6, "{m} {v}");
        n.update(&[10.0, 10.0, 10.0, 10.0]);
        // Two batches of (almost) equal weight: mean (2 + 10)/2, mean square (5 + 100)/2.
        let (m, v) = n.mean_var();
        assert!((m - 6.0).abs() < 1e-3, "{m}");
        assert!((v - (52.5 - 36.0)).abs() < 1e-2, "{v}");
        let mut x = [6.0f32, 6.0 + (52.5f32 - 36.0).sqrt()];
        n.normalize(&mut x);
        assert!(x[0].abs() < 1e-3 && (x[1] - 1.0).abs() < 1e-3, "{x:?}");
        n.denormalize(&mut x);
        assert!((x[0] - 6.0).abs() < 1e-3);
        // A constant batch has its variance clamped, not zero.
        let mut c = ValueNorm::default();
        c.update(&[4.0; 8]);
        assert!((c.mean_var().1 - 1e-2).abs() < 1e-9);
    }
}
