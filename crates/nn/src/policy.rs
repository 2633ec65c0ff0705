//! Policy-gradient heads for an on-policy learner (MAPPO): a categorical policy over the
//! available actions (masked log-softmax and entropy), PPO's clipped surrogate objective and the
//! clipped value loss, each with its gradient. Logits are `[n, A]` row-major in
//! `pgl_env::Action` order; the chosen-action log-probability is `heads::gather` of the
//! log-softmax. Losses are means over valid (mask = 1) elements, like the TD losses.

use crate::error::{check_len, NnError, Result};

fn avail_at(avail: Option<&[bool]>, i: usize) -> bool {
    avail.is_none_or(|a| a[i])
}

/// Log-probabilities of a categorical policy restricted to the available actions:
/// `logp[i, a] = logits[i, a] − logsumexp_{available} logits[i, ·]` for available `a`, and −∞
/// for unavailable ones (probability exactly 0). A row without an available action is an error.
pub fn masked_log_softmax(
    logits: &[f32],
    n_actions: usize,
    avail: Option<&[bool]>,
    logp: &mut [f32],
) -> Result<()> {
    check_len("masked_log_softmax logp", logits.len(), logp.len())?;
    if n_actions == 0 || !logits.len().is_multiple_of(n_actions) {
        return Err(NnError::InvalidArgument(format!(
            "masked_log_softmax: {} logits for {n_actions} actions",
            logits.len()
        )));
    }
    if let Some(a) = avail {
        check_len("masked_log_softmax avail", logits.len(), a.len())?;
    }
    for (r, (row, out)) in logits
        .chunks_exact(n_actions)
        .zip(logp.chunks_exact_mut(n_actions))
        .enumerate()
    {
        let base = r * n_actions;
        let mx = (0..n_actions)
            .filter(|&a| avail_at(avail, base + a))
            .map(|a| row[a])
            .fold(f32::NEG_INFINITY, f32::max);
        if mx == f32::NEG_INFINITY {
            return Err(NnError::InvalidArgument(format!(
                "row {r} has no available action"
            )));
        }
        let sum: f64 = (0..n_actions)
            .filter(|&a| avail_at(avail, base + a))
            .map(|a| ((row[a] - mx) as f64).exp())
            .sum();
        let lse = mx + sum.ln() as f32;
        for a in 0..n_actions {
            out[a] = if avail_at(avail, base + a) {
                row[a] - lse
            } else {
                f32::NEG_INFINITY
            };
        }
    }
    Ok(())
}

/// Backward of [`masked_log_softmax`]: given `logp` and `dlogp` (same shape), overwrites
/// `dlogits[i, a] = dlogp[i, a] − p[i, a] · Σ_b dlogp[i, b]` (sums over available actions;
/// unavailable actions get 0).
pub fn masked_log_softmax_backward(
    logp: &[f32],
    n_actions: usize,
    dlogp: &[f32],
    dlogits: &mut [f32],
) -> Result<()> {
    check_len("masked_log_softmax_backward dlogp", logp.len(), dlogp.len())?;
    check_len(
        "masked_log_softmax_backward dlogits",
        logp.len(),
        dlogits.len(),
    )?;
    for ((lp, dl), dz) in logp
        .chunks_exact(n_actions)
        .zip(dlogp.chunks_exact(n_actions))
        .zip(dlogits.chunks_exact_mut(n_actions))
    {
        let s: f32 = lp
            .iter()
            .zip(dl)
            .filter(|(l, _)| l.is_finite())
            .map(|(_, d)| *d)
            .sum();
        for a in 0..n_actions {
            dz[a] = if lp[a].is_finite() {
                dl[a] - lp[a].exp() * s
            } else {
                0.0
            };
        }
    }
    Ok(())
}

/// Entropy per row `H_i = −Σ_a p log p` of the policy given by `logp [n, A]`, written to
/// `entropy [n]`. With `grad = Some((weights [n], dlogits [n, A]))` it also **accumulates**
/// dL/dlogits for `L = Σ_i w_i · H_i` into `dlogits`, using `dH_i/dlogit_{i,a} = −p_a (log p_a + H_i)`
/// (accumulating, so the entropy bonus adds onto the surrogate's gradient).
pub fn categorical_entropy(
    logp: &[f32],
    n_actions: usize,
    entropy: &mut [f32],
    grad: Option<(&[f32], &mut [f32])>,
) -> Result<()> {
    let n = entropy.len();
    check_len("categorical_entropy logp", n * n_actions, logp.len())?;
    for (i, lp) in logp.chunks_exact(n_actions).enumerate() {
        entropy[i] = -lp
            .iter()
            .filter(|l| l.is_finite())
            .map(|&l| l.exp() * l)
            .sum::<f32>();
    }
    if let Some((w, dz)) = grad {
        check_len("categorical_entropy weights", n, w.len())?;
        check_len("categorical_entropy dlogits", n * n_actions, dz.len())?;
        for i in 0..n {
            for a in 0..n_actions {
                let l = logp[i * n_actions + a];
                if l.is_finite() {
                    dz[i * n_actions + a] += -w[i] * l.exp() * (l + entropy[i]);
                }
            }
        }
    }
    Ok(())
}

/// PPO's clipped surrogate, as a loss to minimise:
/// `L = −Σ m · min(ρ·A, clip(ρ, 1−ε, 1+ε)·A) / Σ m` with `ρ = exp(logp_new − logp_old)`.
/// Overwrites `dlogp_new` with dL/dlogp_new (zero where the clipped term is the minimum) and
/// returns `(loss, clip_fraction)`, the fraction of valid elements with |ρ − 1| > ε.
pub fn ppo_clip_loss(
    logp_new: &[f32],
    logp_old: &[f32],
    advantages: &[f32],
    mask: &[f32],
    clip_eps: f32,
    dlogp_new: &mut [f32],
) -> Result<(f32, f32)> {
    let n = logp_new.len();
    for (what, len) in [
        ("ppo_clip_loss logp_old", logp_old.len()),
        ("ppo_clip_loss advantages", advantages.len()),
        ("ppo_clip_loss mask", mask.len()),
        ("ppo_clip_loss dlogp_new", dlogp_new.len()),
    ] {
        check_len(what, n, len)?;
    }
    if clip_eps.is_nan() || clip_eps < 0.0 {
        return Err(NnError::InvalidArgument(format!("clip_eps {clip_eps}")));
    }
    let msum: f64 = mask.iter().map(|&m| m as f64).sum();
    let inv = if msum > 0.0 { 1.0 / msum } else { 0.0 };
    let (mut loss, mut clipped) = (0.0f64, 0.0f64);
    for i in 0..n {
        let ratio = (logp_new[i] - logp_old[i]).exp();
        let a = advantages[i];
        let s1 = ratio * a;
        let s2 = ratio.clamp(1.0 - clip_eps, 1.0 + clip_eps) * a;
        loss -= (mask[i] * s1.min(s2)) as f64;
        if (ratio - 1.0).abs() > clip_eps {
            clipped += mask[i] as f64;
        }
        // d(min)/dρ is A where the unclipped term is the minimum, 0 where the constant clipped
        // term is; dρ/dlogp_new = ρ.
        dlogp_new[i] = if s1 <= s2 {
            -(mask[i] * a * ratio) * inv as f32
        } else {
            0.0
        };
    }
    Ok(((loss * inv) as f32, (clipped * inv) as f32))
}

/// The clipped value loss of PPO/MAPPO:
/// `L = ½ Σ m · max((v − R)², (v_old + clip(v − v_old, −ε, ε) − R)²) / Σ m`.
/// Overwrites `dvalue` with dL/dv and returns the loss.
pub fn clipped_value_loss(
    value: &[f32],
    value_old: &[f32],
    returns: &[f32],
    mask: &[f32],
    clip_eps: f32,
    dvalue: &mut [f32],
) -> Result<f32> {
    let n = value.len();
    for (what, len) in [
        ("clipped_value_loss value_old", value_old.len()),
        ("clipped_value_loss returns", returns.len()),
        ("clipped_value_loss mask", mask.len()),
        ("clipped_value_loss dvalue", dvalue.len()),
    ] {
        check_len(what, n, len)?;
    }
    if clip_eps.is_nan() || clip_eps < 0.0 {
        return Err(NnError::InvalidArgument(format!("clip_eps {clip_eps}")));
    }
    let msum: f64 = mask.iter().map(|&m| m as f64).sum();
    let inv = if msum > 0.0 { 1.0 / msum } else { 0.0 };
    let mut loss = 0.0f64;
    for i in 0..n {
        let delta = value[i] - value_old[i];
        let vc = value_old[i] + delta.clamp(-clip_eps, clip_eps);
        let (e1, e2) = (value[i] - returns[i], vc - returns[i]);
        let (l1, l2) = (e1 * e1, e2 * e2);
        loss += 0.5 * (mask[i] * l1.max(l2)) as f64;
        dvalue[i] = if l1 >= l2 {
            mask[i] * e1 * inv as f32
        } else if delta.abs() < clip_eps {
            mask[i] * e2 * inv as f32
        } else {
            0.0
        };
    }
    Ok((loss * inv) as f32)
}

/// Huber loss `h(e) = ½e²` for |e| ≤ δ, `δ(|e| − ½δ)` beyond, and its derivative.
fn huber(e: f32, delta: f32) -> (f32, f32) {
    if e.abs() <= delta {
        (0.5 * e * e, e)
    } else {
        (delta * (e.abs() - 0.5 * delta), delta * e.signum())
    }
}

/// rMAPPO's clipped value loss with a Huber error (`use_huber_loss`, `huber_delta`):
/// `L = Σ m · max(h(v − R), h(v_old + clip(v − v_old, −ε, ε) − R)) / Σ m`, h the Huber loss
/// with threshold `delta`. Overwrites `dvalue` with dL/dv and returns the loss. With a large
/// `delta` it is [`clipped_value_loss`].
pub fn clipped_huber_value_loss(
    value: &[f32],
    value_old: &[f32],
    returns: &[f32],
    mask: &[f32],
    clip_eps: f32,
    delta: f32,
    dvalue: &mut [f32],
) -> Result<f32> {
    let n = value.len();
    for (what, len) in [
        ("clipped_huber_value_loss value_old", value_old.len()),
        ("clipped_huber_value_loss returns", returns.len()),
        ("clipped_huber_value_loss mask", mask.len()),
        ("clipped_huber_value_loss dvalue", dvalue.len()),
    ] {
        check_len(what, n, len)?;
    }
    if clip_eps.is_nan() || clip_eps < 0.0 || delta.is_nan() || delta <= 0.0 {
        return Err(NnError::InvalidArgument(format!(
            "clip_eps {clip_eps} must be >= 0 and huber delta {delta} > 0"
        )));
    }
    let msum: f64 = mask.iter().map(|&m| m as f64).sum();
    let inv = if msum > 0.0 { 1.0 / msum } else { 0.0 };
    let mut loss = 0.0f64;
    for i in 0..n {
        let d = value[i] - value_old[i];
        let vc = value_old[i] + d.clamp(-clip_eps, clip_eps);
        let (l1, g1) = huber(value[i] - returns[i], delta);
        let (l2, g2) = huber(vc - returns[i], delta);
        loss += (mask[i] * l1.max(l2)) as f64;
        dvalue[i] = if l1 >= l2 {
            mask[i] * g1 * inv as f32
        } else if d.abs() < clip_eps {
            mask[i] * g2 * inv as f32
        } else {
            0.0
        };
    }
    Ok((loss * inv) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_softmax_normalises_over_available_actions_only() {
        let logits = [1.0, 2.0, 3.0, 0.5, 0.5, 9.0];
        let avail = [true, true, false, true, true, false];
        let mut lp = [0.0; 6];
        masked_log_softmax(&logits, 3, Some(&avail), &mut lp).unwrap();
        let p0: f32 = lp[..3].iter().map(|l| l.exp()).sum();
        assert!((p0 - 1.0).abs() < 1e-6 && lp[2] == f32::NEG_INFINITY);
        assert!((lp[3] - 0.5f32.ln()).abs() < 1e-6);
        let mut h = [0.0; 2];
        categorical_entropy(&lp, 3, &mut h, None).unwrap();
        assert!((h[1] - std::f32::consts::LN_2).abs() < 1e-6);
        assert!(masked_log_softmax(&logits, 3, Some(&[false; 6]), &mut lp).is_err());
    }

    #[test]
    fn ppo_clip_zeroes_gradient_outside_the_trust_region() {
        let (new, old) = ([0.5f32, 0.0, -0.5], [0.0f32, 0.0, 0.0]);
        let adv = [1.0, 1.0, 1.0];
        let mut d = [0.0; 3];
        let (_, frac) = ppo_clip_loss(&new, &old, &adv, &[1.0; 3], 0.2, &mut d).unwrap();
        // ρ = e^0.5 > 1.2 with A > 0: clipped, no gradient; ρ = 1: gradient −A/3.
        assert_eq!(d[0], 0.0);
        assert!((d[1] + 1.0 / 3.0).abs() < 1e-6);
        assert!((frac - 2.0 / 3.0).abs() < 1e-6);
    }
}
