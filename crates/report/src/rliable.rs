//! Aggregate statistics over seeds the way rliable (Agarwal et al., "Deep Reinforcement
//! Learning at the Edge of the Statistical Precipice", NeurIPS 2021) computes them, so that a
//! success rate is reported with its uncertainty and not only as mean ± std:
//!
//! - the interquartile mean (IQM): `scipy.stats.trim_mean(scores, 0.25)` over every run of
//!   every task pooled — sort, drop ⌊0.25·n⌋ scores at each end, average the rest (with 3
//!   seeds nothing is dropped and the IQM is the mean; from 4 seeds on it discards extremes);
//! - a stratified bootstrap confidence interval: each replicate resamples, with replacement,
//!   the runs *within* each task (here a grid) and recomputes the statistic; the interval is
//!   the percentile interval of the replicates (numpy's linear interpolation), rliable's
//!   defaults being 50,000 replicates and 95% coverage.
//!
//! Replicates are drawn from ChaCha8 with a fixed seed, so a report is the same every time.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Scores of one task (a grid): one value per run (seed).
pub type TaskScores = Vec<f64>;

/// How the bootstrap is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BootstrapSpec {
    /// Replicates (rliable: 50,000).
    pub reps: usize,
    /// Coverage of the interval (rliable: 0.95).
    pub size: f64,
    /// Seed of the ChaCha8 stream of resampling indices.
    pub seed: u64,
}

impl Default for BootstrapSpec {
    fn default() -> Self {
        Self {
            reps: 50_000,
            size: 0.95,
            seed: 0,
        }
    }
}

/// `scipy.stats.trim_mean(xs, 0.25)`: the mean after dropping ⌊n/4⌋ values at each end of
/// the sorted scores (NaN for none).
pub fn iqm(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let cut = v.len() / 4;
    let kept = &v[cut..v.len() - cut];
    kept.iter().sum::<f64>() / kept.len() as f64
}

/// The IQM of every run of every task, pooled (rliable's `aggregate_iqm`).
pub fn aggregate_iqm(tasks: &[TaskScores]) -> f64 {
    let pooled: Vec<f64> = tasks.iter().flatten().copied().collect();
    iqm(&pooled)
}

/// The `q`-quantile (`q` in [0, 1]) of sorted `xs` with linear interpolation between order
/// statistics (numpy's default `method="linear"`).
pub fn percentile_sorted(xs: &[f64], q: f64) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    let pos = q.clamp(0.0, 1.0) * (xs.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    xs[lo] + (xs[hi] - xs[lo]) * (pos - lo as f64)
}

/// The stratified-bootstrap percentile interval of `stat` over `tasks`: every replicate
/// resamples each task's runs with replacement, keeping the number of runs per task.
/// Returns `(lower, upper)`; NaN for no scores. A task with one run contributes that run to
/// every replicate (its interval is a point when it is the only task).
pub fn stratified_bootstrap_ci(
    tasks: &[TaskScores],
    stat: impl Fn(&[TaskScores]) -> f64,
    spec: &BootstrapSpec,
) -> (f64, f64) {
    if tasks.iter().all(|t| t.is_empty()) || spec.reps == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let mut sample: Vec<TaskScores> = tasks.iter().map(|t| vec![0.0; t.len()]).collect();
    let mut reps = Vec::with_capacity(spec.reps);
    for _ in 0..spec.reps {
        for (task, out) in tasks.iter().zip(sample.iter_mut()) {
            for o in out.iter_mut() {
                *o = task[rng.gen_range(0..task.len())];
            }
        }
        reps.push(stat(&sample));
    }
    reps.sort_by(f64::total_cmp);
    let alpha = (1.0 - spec.size) / 2.0;
    (
        percentile_sorted(&reps, alpha),
        percentile_sorted(&reps, 1.0 - alpha),
    )
}

/// Everything a report shows for one success rate over seeds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeedStats {
    /// Mean ± sample std over the runs pooled.
    pub mean_std: crate::stats::MeanStd,
    /// Interquartile mean ([`aggregate_iqm`]).
    pub iqm: f64,
    /// Stratified bootstrap interval of the IQM.
    pub ci: (f64, f64),
}

impl SeedStats {
    /// The statistics of `tasks` (one list of run scores per task).
    pub fn of(tasks: &[TaskScores], spec: &BootstrapSpec) -> Self {
        Self {
            mean_std: crate::stats::MeanStd::of_values(tasks.iter().flatten().copied()),
            iqm: aggregate_iqm(tasks),
            ci: stratified_bootstrap_ci(tasks, aggregate_iqm, spec),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iqm_trims_a_quarter_at_each_end_like_scipy() {
        // n = 8: ⌊8/4⌋ = 2 dropped at each end → mean of 3, 4, 5, 100 … sorted: 1 2 3 4 5 6 7 100
        // keeps 3 4 5 6 → 4.5.
        assert_eq!(iqm(&[100.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]), 4.5);
        // n = 3: nothing is dropped (scipy trims int(0.75) = 0): the mean.
        assert_eq!(iqm(&[0.9, 0.6, 0.3]), 0.6);
        // n = 5: one at each end → mean of 2, 3, 4.
        assert_eq!(iqm(&[5.0, 1.0, 4.0, 2.0, 3.0]), 3.0);
        assert!(iqm(&[]).is_nan());
        // Pooled over tasks: 4 values, one dropped at each end → (2 + 3) / 2.
        assert_eq!(aggregate_iqm(&[vec![1.0, 3.0], vec![2.0, 9.0]]), 2.5);
    }

    #[test]
    fn percentiles_interpolate_like_numpy() {
        let xs = [1.0, 2.0, 3.0, 4.0];
        // numpy.percentile([1, 2, 3, 4], 2.5) = 1 + 0.075 = 1.075; 97.5 → 3.925.
        assert!((percentile_sorted(&xs, 0.025) - 1.075).abs() < 1e-12);
        assert!((percentile_sorted(&xs, 0.975) - 3.925).abs() < 1e-12);
        assert_eq!(percentile_sorted(&xs, 0.5), 2.5);
        assert_eq!(percentile_sorted(&[7.0], 0.3), 7.0);
    }

    #[test]
    fn the_bootstrap_interval_is_within_the_scores_seeded_and_stratified() {
        let spec = BootstrapSpec {
            reps: 20_000,
            ..Default::default()
        };
        let tasks = vec![vec![0.2, 0.4, 0.9]];
        let (lo, hi) = stratified_bootstrap_ci(&tasks, aggregate_iqm, &spec);
        // The mean of a resample of 3 lies between the extremes, and both extremes are reached
        // (all three draws equal) with probability 1/27 each, more than the 2.5% tails.
        assert!(
            (lo - 0.2).abs() < 1e-12 && (hi - 0.9).abs() < 1e-12,
            "{lo} {hi}"
        );
        // Deterministic for a seed.
        let again = stratified_bootstrap_ci(&tasks, aggregate_iqm, &spec);
        assert_eq!((lo, hi), again);
        // A single run per task: every replicate is the data itself.
        let point = stratified_bootstrap_ci(&[vec![0.5], vec![0.7]], aggregate_iqm, &spec);
        assert_eq!(point, (0.6, 0.6));
        // Stratification keeps each task's runs in its task: task A is always 0, task B
        // always 1, so every replicate's mean is exactly 0.5 (an unstratified bootstrap of
        // the pooled four values would spread from 0 to 1).
        let mean = |t: &[TaskScores]| {
            let v: Vec<f64> = t.iter().flatten().copied().collect();
            v.iter().sum::<f64>() / v.len() as f64
        };
        let strat = stratified_bootstrap_ci(&[vec![0.0, 0.0], vec![1.0, 1.0]], mean, &spec);
        assert_eq!(strat, (0.5, 0.5));
        assert!(stratified_bootstrap_ci(&[vec![]], aggregate_iqm, &spec)
            .0
            .is_nan());
    }

    #[test]
    fn a_two_run_interval_by_hand() {
        // Runs {0, 1}: a resample of two is {0,0} (p 1/4, mean 0), mixed (1/2, mean 0.5) or
        // {1,1} (1/4, mean 1). The 2.5% and 97.5% quantiles of that distribution are 0 and 1.
        let spec = BootstrapSpec {
            reps: 10_000,
            ..Default::default()
        };
        let (lo, hi) = stratified_bootstrap_ci(&[vec![0.0, 1.0]], aggregate_iqm, &spec);
        assert_eq!((lo, hi), (0.0, 1.0));
        let s = SeedStats::of(&[vec![0.0, 1.0]], &spec);
        assert_eq!(s.iqm, 0.5);
        assert_eq!((s.mean_std.mean, s.mean_std.n), (0.5, 2));
        // 40% coverage: the quantiles 30% and 70% fall in the middle half (mean 0.5).
        let narrow = BootstrapSpec { size: 0.4, ..spec };
        let (lo, hi) = stratified_bootstrap_ci(&[vec![0.0, 1.0]], aggregate_iqm, &narrow);
        assert_eq!((lo, hi), (0.5, 0.5));
    }
}
