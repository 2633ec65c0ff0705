//! Generalised advantage estimation and λ-returns over a rollout `[T, R]` (R = environments ×
//! agents), with the three ways a step can end: the episode goes on (bootstrap from the next
//! stored value), it terminated (no bootstrap), or it was truncated by the step limit (bootstrap
//! from the critic's value of the final observation, which the auto-reset environment would
//! otherwise lose). In the last two cases the advantage recursion stops, as on-policy's masks
//! stop it; the truncation bootstrap is what its `bad_masks` approximate by cutting the return.

/// How step t of a row ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepEnd {
    /// The episode continues at t + 1 (also the last step of a rollout).
    Continue,
    /// The episode ended for good (success, collision): V(s_{t+1}) = 0.
    Terminated,
    /// The episode hit the step limit: bootstrap from the stored final value.
    Truncated,
}

/// `advantages[t, r]` and `returns[t, r] = advantages + values[t, r]` for `rewards [T, R]`,
/// `values [T + 1, R]` (denormalised; row T is the value after the rollout), `ends [T, R]` and
/// `final_values [T, R]` (read only where truncated).
#[allow(clippy::too_many_arguments)]
pub fn gae(
    t_len: usize,
    rows: usize,
    rewards: &[f32],
    values: &[f32],
    ends: &[StepEnd],
    final_values: &[f32],
    gamma: f32,
    lambda: f32,
    advantages: &mut [f32],
    returns: &mut [f32],
) {
    let mut carry = vec![0.0f32; rows];
    for t in (0..t_len).rev() {
        for (r, c) in carry.iter_mut().enumerate() {
            let i = t * rows + r;
            let (next_v, go_on) = match ends[i] {
                StepEnd::Continue => (values[i + rows], 1.0),
                StepEnd::Terminated => (0.0, 0.0),
                StepEnd::Truncated => (final_values[i], 0.0),
            };
            let delta = rewards[i] + gamma * next_v - values[i];
            *c = delta + gamma * lambda * go_on * *c;
            advantages[i] = *c;
            returns[i] = *c + values[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use StepEnd::*;

    /// One row, T = 4, γ = 0.5, λ = 0.5: a termination at t = 1, a truncation at t = 3 with
    /// final value 8, computed by hand.
    #[test]
    fn matches_hand_computed_values_with_terminations_and_truncations() {
        let r = [1.0, 2.0, 3.0, 4.0];
        let v = [0.5, 1.0, 2.0, 4.0, 100.0];
        let ends = [Continue, Terminated, Continue, Truncated];
        let fin = [0.0, 0.0, 0.0, 8.0];
        let (mut a, mut ret) = ([0.0; 4], [0.0; 4]);
        gae(4, 1, &r, &v, &ends, &fin, 0.5, 0.5, &mut a, &mut ret);
        // t=3: δ = 4 + 0.5·8 − 4 = 4 (bootstrap from the final value, not from v[4] = 100).
        // t=2: δ = 3 + 0.5·4 − 2 = 3; A = 3 + 0.25·4 = 4.
        // t=1: terminated: δ = 2 − 1 = 1; A = 1 (the recursion stops).
        // t=0: δ = 1 + 0.5·1 − 0.5 = 1; A = 1 + 0.25·1 = 1.25.
        let want = [1.25, 1.0, 4.0, 4.0];
        for k in 0..4 {
            assert!(
                (a[k] - want[k]).abs() < 1e-6,
                "A[{k}] {} vs {}",
                a[k],
                want[k]
            );
            assert!((ret[k] - (want[k] + v[k])).abs() < 1e-6);
        }
    }

    /// Two rows are independent, and a rollout that ends mid-episode bootstraps from row T.
    #[test]
    fn rows_are_independent_and_the_rollout_end_bootstraps() {
        // Row 0: T = 2, all continue, v[2] = 10; row 1: terminates at t = 0.
        let r = [1.0, 0.0, 1.0, 0.0];
        let v = [0.0, 0.0, 0.0, 0.0, 10.0, 5.0];
        let ends = [Continue, Terminated, Continue, Continue];
        let (mut a, mut ret) = ([0.0; 4], [0.0; 4]);
        gae(2, 2, &r, &v, &ends, &[0.0; 4], 0.9, 1.0, &mut a, &mut ret);
        // Row 0: A1 = 1 + 0.9·10 = 10, A0 = 1 + 0.9·10 = 10 (λ = 1: the discounted return).
        assert!(
            (a[2] - 10.0).abs() < 1e-5 && (a[0] - 10.0).abs() < 1e-5,
            "{a:?}"
        );
        // Row 1: A1 = 0 + 0.9·5 = 4.5; A0 = 0 (terminated, no bootstrap, recursion cut).
        assert!((a[3] - 4.5).abs() < 1e-5 && a[1].abs() < 1e-6, "{a:?}");
    }
}
