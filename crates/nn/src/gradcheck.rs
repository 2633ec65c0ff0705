//! Finite-difference gradient checking, the proof behind every backward pass in this crate and
//! a tool for the learner's own networks. Central differences `(f(x+ε) − f(x−ε)) / 2ε` are
//! compared with the analytic gradient under a mixed tolerance `|a − n| ≤ atol + rtol·max(|a|, |n|)`.
//! The computations are f32, so ε is chosen large enough (default 5e-3) that rounding noise stays
//! well below the tolerance, and the loss should be accumulated in f64.

use crate::params::ParamStore;

/// Tolerances and sampling of a gradient check.
#[derive(Clone, Copy, Debug)]
pub struct GradCheckConfig {
    /// Perturbation ε.
    pub eps: f32,
    /// Absolute tolerance.
    pub atol: f64,
    /// Relative tolerance.
    pub rtol: f64,
    /// At most this many entries per tensor are checked (spread evenly), to bound the cost.
    pub max_per_tensor: usize,
}

impl Default for GradCheckConfig {
    fn default() -> Self {
        Self {
            eps: 5e-3,
            atol: 2e-3,
            rtol: 2e-2,
            max_per_tensor: 24,
        }
    }
}

/// One checked entry that violated the tolerance.
#[derive(Clone, Debug)]
pub struct GradMismatch {
    /// Tensor (parameter name or input label).
    pub tensor: String,
    /// Flat index inside it.
    pub index: usize,
    /// Analytic gradient.
    pub analytic: f64,
    /// Finite-difference estimate.
    pub numeric: f64,
}

/// Outcome of a check.
#[derive(Clone, Debug, Default)]
pub struct GradCheckReport {
    /// Number of entries compared.
    pub checked: usize,
    /// Largest `|a − n| / (atol + rtol·max(|a|, |n|))` seen (≤ 1 means within tolerance).
    pub worst_ratio: f64,
    /// Entries outside the tolerance.
    pub mismatches: Vec<GradMismatch>,
}

impl GradCheckReport {
    /// True when every checked entry is within tolerance.
    pub fn passed(&self) -> bool {
        self.mismatches.is_empty() && self.checked > 0
    }

    fn record(&mut self, cfg: &GradCheckConfig, tensor: &str, index: usize, a: f64, n: f64) {
        self.checked += 1;
        let ratio = (a - n).abs() / (cfg.atol + cfg.rtol * a.abs().max(n.abs()));
        self.worst_ratio = self.worst_ratio.max(ratio);
        if ratio > 1.0 {
            self.mismatches.push(GradMismatch {
                tensor: tensor.to_string(),
                index,
                analytic: a,
                numeric: n,
            });
        }
    }
}

fn sample_indices(len: usize, max: usize) -> Vec<usize> {
    if len <= max {
        (0..len).collect()
    } else {
        // Evenly spread, including the first and last entry.
        (0..max).map(|k| k * (len - 1) / (max - 1).max(1)).collect()
    }
}

/// Checks the parameter gradients of `loss`.
///
/// `loss(ps, backward)` must return the scalar loss for the current values of `ps`; when
/// `backward` is true it must also accumulate the analytic gradient into `ps` (the check calls
/// `zero_grad` first). It is then evaluated at perturbed values with `backward = false`.
pub fn check_params<F>(ps: &mut ParamStore, cfg: GradCheckConfig, mut loss: F) -> GradCheckReport
where
    F: FnMut(&mut ParamStore, bool) -> f64,
{
    ps.zero_grad();
    loss(ps, true);
    let analytic = ps.grads().to_vec();
    let mut report = GradCheckReport::default();
    let ids: Vec<_> = ps.ids().collect();
    let mut offset = 0;
    for id in ids {
        let len = ps.value(id).len();
        let name = ps.name(id).to_string();
        for i in sample_indices(len, cfg.max_per_tensor) {
            let orig = ps.value(id)[i];
            ps.value_mut(id)[i] = orig + cfg.eps;
            let lp = loss(ps, false);
            ps.value_mut(id)[i] = orig - cfg.eps;
            let lm = loss(ps, false);
            ps.value_mut(id)[i] = orig;
            let numeric = (lp - lm) / (2.0 * cfg.eps as f64);
            report.record(&cfg, &name, i, analytic[offset + i] as f64, numeric);
        }
        offset += len;
    }
    report
}

/// Checks an input gradient: `analytic` is dL/dx at `x`, `loss(x)` evaluates L.
pub fn check_input<F>(
    label: &str,
    x: &mut [f32],
    analytic: &[f32],
    cfg: GradCheckConfig,
    mut loss: F,
) -> GradCheckReport
where
    F: FnMut(&[f32]) -> f64,
{
    let mut report = GradCheckReport::default();
    for i in sample_indices(x.len(), cfg.max_per_tensor.max(1) * 4) {
        let orig = x[i];
        x[i] = orig + cfg.eps;
        let lp = loss(x);
        x[i] = orig - cfg.eps;
        let lm = loss(x);
        x[i] = orig;
        report.record(
            &cfg,
            label,
            i,
            analytic[i] as f64,
            (lp - lm) / (2.0 * cfg.eps as f64),
        );
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Init;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn store() -> ParamStore {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut ps = ParamStore::new();
        ps.add("x", &[3], Init::Uniform(1.0), &mut rng).unwrap();
        ps
    }

    /// L = Σ x³; the right gradient passes, an off-by-a-bit one is caught.
    #[test]
    fn accepts_correct_and_rejects_wrong_gradients() {
        let mut ps = store();
        let good = check_params(&mut ps, GradCheckConfig::default(), |ps, bw| {
            let x = ps.values().to_vec();
            if bw {
                for (g, v) in ps.grads_mut().iter_mut().zip(&x) {
                    *g += 3.0 * v * v;
                }
            }
            x.iter().map(|&v| (v as f64).powi(3)).sum()
        });
        assert!(good.passed() && good.checked == 3, "{good:?}");
        let bad = check_params(&mut ps, GradCheckConfig::default(), |ps, bw| {
            let x = ps.values().to_vec();
            if bw {
                for (g, v) in ps.grads_mut().iter_mut().zip(&x) {
                    *g += 3.0 * v * v * 1.1 + 0.01;
                }
            }
            x.iter().map(|&v| (v as f64).powi(3)).sum()
        });
        assert!(!bad.passed() && bad.worst_ratio > 1.0);
    }
}
