//! The PPO update's data: advantages normalised over the active agents, and the rollout
//! `[T, B·N, ·]` cut into chunks of `data_chunk_length` steps gathered into one minibatch
//! `[L, K, ·]`, each chunk starting from the recurrent state stored at its first step
//! (rMAPPO's recurrent generator).

use super::storage::Storage;
use crate::replay::N_ACTIONS;

/// Training chunks of one minibatch, `[L, K, ·]`.
pub(super) struct Chunks {
    pub(super) k: usize,
    pub(super) actor_in: Vec<f32>,
    pub(super) critic_in: Vec<f32>,
    pub(super) avail: Vec<bool>,
    pub(super) actions: Vec<usize>,
    pub(super) logp: Vec<f32>,
    pub(super) values: Vec<f32>,
    pub(super) adv: Vec<f32>,
    pub(super) ret: Vec<f32>,
    pub(super) active: Vec<f32>,
    pub(super) mask: Vec<f32>,
    pub(super) actor_h: Vec<f32>,
    pub(super) actor_c: Vec<f32>,
    pub(super) critic_h: Vec<f32>,
    pub(super) critic_c: Vec<f32>,
}

/// `(A − mean) / (std + 1e-5)` with mean and std over the active entries (rMAPPO).
pub(super) fn normalise_advantages(adv: &mut [f32], active: &[f32]) {
    let n: f64 = active.iter().map(|&m| m as f64).sum();
    if n == 0.0 {
        return;
    }
    let mean = adv
        .iter()
        .zip(active)
        .map(|(&a, &m)| (a * m) as f64)
        .sum::<f64>()
        / n;
    let var = adv
        .iter()
        .zip(active)
        .map(|(&a, &m)| m as f64 * (a as f64 - mean).powi(2))
        .sum::<f64>()
        / n;
    let s = var.sqrt() + 1e-5;
    adv.iter_mut()
        .for_each(|a| *a = ((*a as f64 - mean) / s) as f32);
}

/// Gathers the chunks `ids` (chunk `c·R + r` = steps `c·L .. c·L + L` of row r) into `[L, K, ·]`.
pub(super) fn build_chunks(
    st: &Storage,
    l: usize,
    ids: &[usize],
    adv: &[f32],
    ret: &[f32],
) -> Chunks {
    let (rows, k) = (st.rows, ids.len());
    let src = |j: usize, s: usize| -> usize {
        let (c, r) = (ids[j] / rows, ids[j] % rows);
        (c * l + s) * rows + r
    };
    fn rows_of<T: Copy>(v: &[T], w: usize, idx: impl Iterator<Item = usize>) -> Vec<T> {
        let mut out = Vec::new();
        for i in idx {
            out.extend_from_slice(&v[i * w..(i + 1) * w]);
        }
        out
    }
    let all = || (0..l).flat_map(move |s| (0..k).map(move |j| src(j, s)));
    let starts = || (0..k).map(|j| src(j, 0));
    let hd = st.hidden;
    let cw = if st.actor_c.is_empty() { 0 } else { hd };
    let ccw = if st.critic_c.is_empty() { 0 } else { hd };
    let mut mask = rows_of(&st.masks, 1, all());
    // The stored initial states are already reset where an episode began.
    mask[..k].fill(1.0);
    Chunks {
        k,
        actor_in: rows_of(&st.actor_in, st.actor_dim, all()),
        critic_in: rows_of(&st.critic_in, st.critic_dim, all()),
        avail: rows_of(&st.avail, N_ACTIONS, all())
            .into_iter()
            .map(|a| a > 0.5)
            .collect(),
        actions: rows_of(&st.actions, 1, all()),
        logp: rows_of(&st.logp, 1, all()),
        values: rows_of(&st.values, 1, all()),
        adv: rows_of(adv, 1, all()),
        ret: rows_of(ret, 1, all()),
        active: rows_of(&st.active, 1, all()),
        mask,
        actor_h: rows_of(&st.actor_h, hd, starts()),
        actor_c: if cw == 0 {
            Vec::new()
        } else {
            rows_of(&st.actor_c, cw, starts())
        },
        critic_h: rows_of(&st.critic_h, hd, starts()),
        critic_c: if ccw == 0 {
            Vec::new()
        } else {
            rows_of(&st.critic_c, ccw, starts())
        },
    }
}
