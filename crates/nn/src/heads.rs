//! Q-value heads and TD losses, the last stage of a value-decomposition update: pick the Q value
//! of the action taken (`gather`), take the greedy value over available actions for targets and
//! acting (`masked_max`), and reduce TD errors over valid (unpadded) timesteps with a masked MSE
//! or Huber loss. Q tensors are `[n, A]` row-major with actions in `pgl_env::Action` order;
//! `n` is usually `T·B·N` flattened.

use crate::error::{check_len, NnError, Result};

/// `out[i] = q[i, actions[i]]` for `q [n, A]`, `actions [n]`, `out [n]`.
pub fn gather(q: &[f32], n_actions: usize, actions: &[usize], out: &mut [f32]) -> Result<()> {
    let n = actions.len();
    check_len("gather q", n * n_actions, q.len())?;
    check_len("gather out", n, out.len())?;
    for (i, (&a, o)) in actions.iter().zip(out.iter_mut()).enumerate() {
        if a >= n_actions {
            return Err(NnError::ActionOutOfRange {
                index: a,
                n_actions,
            });
        }
        *o = q[i * n_actions + a];
    }
    Ok(())
}

/// Backward of [`gather`]: `dq [n, A]` is overwritten with zeros except `dq[i, actions[i]] = dout[i]`.
pub fn gather_backward(
    dout: &[f32],
    n_actions: usize,
    actions: &[usize],
    dq: &mut [f32],
) -> Result<()> {
    let n = actions.len();
    check_len("gather_backward dout", n, dout.len())?;
    check_len("gather_backward dq", n * n_actions, dq.len())?;
    dq.fill(0.0);
    for (i, (&a, &d)) in actions.iter().zip(dout).enumerate() {
        if a >= n_actions {
            return Err(NnError::ActionOutOfRange {
                index: a,
                n_actions,
            });
        }
        dq[i * n_actions + a] = d;
    }
    Ok(())
}

/// Greedy value and action per row over the available actions: for `q [n, A]` and an optional
/// availability mask `avail [n, A]` (all available when `None`), writes `max_val [n]` and
/// `argmax [n]` (lowest index on ties, like `torch.max`). A row with no available action is an
/// error rather than a silent −∞.
pub fn masked_max(
    q: &[f32],
    n_actions: usize,
    avail: Option<&[bool]>,
    max_val: &mut [f32],
    argmax: &mut [usize],
) -> Result<()> {
    let n = max_val.len();
    check_len("masked_max q", n * n_actions, q.len())?;
    check_len("masked_max argmax", n, argmax.len())?;
    if let Some(av) = avail {
        check_len("masked_max avail", n * n_actions, av.len())?;
    }
    for i in 0..n {
        let row = &q[i * n_actions..(i + 1) * n_actions];
        let mut best = None::<(usize, f32)>;
        for (a, &v) in row.iter().enumerate() {
            if avail.is_some_and(|av| !av[i * n_actions + a]) {
                continue;
            }
            if best.is_none_or(|(_, bv)| v > bv) {
                best = Some((a, v));
            }
        }
        let (a, v) = best.ok_or_else(|| {
            NnError::InvalidArgument(format!("row {i} of masked_max has no available action"))
        })?;
        max_val[i] = v;
        argmax[i] = a;
    }
    Ok(())
}

/// Which TD loss to use.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TdLoss {
    /// `Σ m·(p − y)² / Σ m` (PyMARL's masked MSE).
    Mse,
    /// Huber with threshold δ: `½d²` for |d| ≤ δ, else `δ(|d| − ½δ)`, averaged over Σ m.
    Huber {
        /// Threshold δ > 0.
        delta: f32,
    },
}

/// Masked TD loss over `n` elements: `pred`, `target`, `mask` all `[n]` (mask 1 = valid step,
/// 0 = padding). Returns the loss; when `dpred` is given it is overwritten with dL/dpred (the
/// target is treated as a constant, as in a TD update). An all-zero mask gives loss 0 and zero
/// gradients.
///
/// For MSE the mask multiplies the error before squaring, exactly like
/// `((q - y) * mask) ** 2).sum() / mask.sum()`, so fractional masks behave as in PyMARL.
pub fn td_loss(
    kind: TdLoss,
    pred: &[f32],
    target: &[f32],
    mask: &[f32],
    dpred: Option<&mut [f32]>,
) -> Result<f32> {
    let n = pred.len();
    check_len("td_loss target", n, target.len())?;
    check_len("td_loss mask", n, mask.len())?;
    let msum: f64 = mask.iter().map(|&m| m as f64).sum();
    let inv = if msum > 0.0 { 1.0 / msum } else { 0.0 };
    let mut loss = 0.0f64;
    match kind {
        TdLoss::Mse => {
            for i in 0..n {
                let e = (pred[i] - target[i]) * mask[i];
                loss += (e as f64) * (e as f64);
            }
        }
        TdLoss::Huber { delta } => {
            if delta.is_nan() || delta <= 0.0 {
                return Err(NnError::InvalidArgument(format!("huber delta {delta}")));
            }
            for i in 0..n {
                let d = (pred[i] - target[i]) as f64;
                let h = if d.abs() <= delta as f64 {
                    0.5 * d * d
                } else {
                    delta as f64 * (d.abs() - 0.5 * delta as f64)
                };
                loss += mask[i] as f64 * h;
            }
        }
    }
    if let Some(dp) = dpred {
        check_len("td_loss dpred", n, dp.len())?;
        let inv = inv as f32;
        for i in 0..n {
            let d = pred[i] - target[i];
            dp[i] = match kind {
                TdLoss::Mse => 2.0 * d * mask[i] * mask[i] * inv,
                TdLoss::Huber { delta } => mask[i] * d.clamp(-delta, delta) * inv,
            };
        }
    }
    Ok((loss * inv) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gather_and_its_backward_are_transposes() {
        let q = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let mut out = [0.0; 2];
        gather(&q, 3, &[2, 0], &mut out).unwrap();
        assert_eq!(out, [3.0, 4.0]);
        let mut dq = [9.0; 6];
        gather_backward(&[0.5, -1.0], 3, &[2, 0], &mut dq).unwrap();
        assert_eq!(dq, [0.0, 0.0, 0.5, -1.0, 0.0, 0.0]);
        assert!(gather(&q, 3, &[3, 0], &mut out).is_err());
    }

    #[test]
    fn masked_max_respects_availability_and_ties() {
        let q = [1.0, 5.0, 5.0, 7.0, 0.0, -1.0];
        let avail = [true, true, true, false, true, true];
        let (mut v, mut a) = ([0.0; 2], [0; 2]);
        masked_max(&q, 3, Some(&avail), &mut v, &mut a).unwrap();
        assert_eq!((v, a), ([5.0, 0.0], [1, 1]));
        let none = [false; 6];
        assert!(masked_max(&q, 3, Some(&none), &mut v, &mut a).is_err());
    }

    #[test]
    fn td_losses_ignore_padding() {
        let (p, y, m) = ([1.0, 3.0, 100.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]);
        let mut d = [0.0; 3];
        let l = td_loss(TdLoss::Mse, &p, &y, &m, Some(&mut d)).unwrap();
        assert!((l - 2.5).abs() < 1e-6);
        assert_eq!(d, [1.0, 2.0, 0.0]);
        let l = td_loss(TdLoss::Huber { delta: 1.0 }, &p, &y, &m, Some(&mut d)).unwrap();
        assert!((l - (0.5 + 1.5) / 2.0).abs() < 1e-6);
        assert_eq!(d, [0.5, 0.5, 0.0]);
        let l = td_loss(TdLoss::Mse, &p, &y, &[0.0; 3], Some(&mut d)).unwrap();
        assert_eq!((l, d), (0.0, [0.0; 3]));
    }
}
