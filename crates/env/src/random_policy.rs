//! The uniform random policy over the action masks: each agent takes one of its available
//! actions, all equally likely. What `pglqmix_env.VecEnv.random_actions` draws, and the walk
//! of the stepping benchmarks.
//!
//! One draw per agent, `rng.gen_range(0..count)` over its `count` available actions, then the
//! draw's rank among them is read from a table by the 7-bit mask: the same actions as scanning
//! the mask for the k-th available one, without that scan's unpredictable branches (about half
//! the cost on a random walk).

use rand::Rng;

use crate::grid::Action;

/// `KTH[m][k]`: the index of the `k`-th set bit of the 7-bit mask `m` (7 where there is none).
const KTH: [[u8; 8]; 128] = {
    let mut t = [[7u8; 8]; 128];
    let mut m = 0;
    while m < 128 {
        let (mut k, mut bit) = (0, 0);
        while bit < 7 {
            if m & (1 << bit) != 0 {
                t[m][k] = bit as u8;
                k += 1;
            }
            bit += 1;
        }
        m += 1;
    }
    t
};

/// The mask bits of one agent's row of `[7]` availabilities (> 0.5 = available).
#[inline]
fn mask_bits(row: &[f32]) -> usize {
    row.iter()
        .enumerate()
        .fold(0, |m, (k, &a)| m | (usize::from(a > 0.5) << k))
}

/// Writes one uniformly drawn available action per agent of `avail` (`[agents, 7]`, 1.0 =
/// available) into `out` (`[agents]`, as `u8` action indices), drawing from `rng` once per
/// agent that has an available action; an agent with none (never produced by the
/// environment, where staying is always available) stays without a draw.
pub fn random_available_actions<R: Rng>(avail: &[f32], rng: &mut R, out: &mut [u8]) {
    let na = Action::COUNT;
    assert_eq!(avail.len(), out.len() * na, "avail must be [agents, 7]");
    for (a, row) in out.iter_mut().zip(avail.chunks_exact(na)) {
        let m = mask_bits(row);
        let count = m.count_ones() as usize;
        *a = if count == 0 {
            Action::Stay as u8
        } else {
            KTH[m][rng.gen_range(0..count)]
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// The scan the table replaces: the k-th available action.
    fn by_scan(avail: &[f32], rng: &mut ChaCha8Rng, out: &mut [u8]) {
        for (a, row) in out.iter_mut().zip(avail.chunks_exact(7)) {
            let count = row.iter().filter(|&&x| x > 0.5).count();
            if count == 0 {
                *a = 6;
                continue;
            }
            let k = rng.gen_range(0..count);
            *a = row
                .iter()
                .enumerate()
                .filter(|(_, &x)| x > 0.5)
                .nth(k)
                .map(|(i, _)| i as u8)
                .unwrap();
        }
    }

    #[test]
    fn every_mask_and_rank_picks_the_kth_available_action() {
        for m in 0..128usize {
            let set: Vec<u8> = (0..7).filter(|b| m & (1 << b) != 0).collect();
            for (k, &bit) in set.iter().enumerate() {
                assert_eq!(KTH[m][k], bit, "mask {m:#09b}, rank {k}");
            }
        }
    }

    #[test]
    fn the_same_actions_and_stream_as_the_scan() {
        let mut masks = ChaCha8Rng::seed_from_u64(1);
        for round in 0..50u64 {
            let agents = 1 + (round as usize * 37) % 600;
            let avail: Vec<f32> = (0..agents * 7)
                .map(|_| f32::from(u8::from(masks.gen_bool(0.6))))
                .collect();
            let (mut a, mut b) = (vec![0u8; agents], vec![0u8; agents]);
            let (mut ra, mut rb) = (
                ChaCha8Rng::seed_from_u64(round),
                ChaCha8Rng::seed_from_u64(round),
            );
            random_available_actions(&avail, &mut ra, &mut a);
            by_scan(&avail, &mut rb, &mut b);
            assert_eq!(a, b);
            // Both consumed the same draws.
            assert_eq!(ra.gen::<u64>(), rb.gen::<u64>());
        }
    }

    #[test]
    #[should_panic(expected = "avail must be [agents, 7]")]
    fn a_short_mask_is_refused() {
        random_available_actions(&[1.0; 6], &mut ChaCha8Rng::seed_from_u64(0), &mut [0u8]);
    }
}
