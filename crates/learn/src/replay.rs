//! The episode replay buffer: the stage between rollout and learner. The rollout pushes whole
//! finished episodes; the learner samples a batch of episodes, padded to the longest one and
//! laid out time-major (`[T, B, N, …]`) with masks, so the recurrent networks unroll every
//! sequence from its start with zero state (the PyMARL convention; capacity and batch are
//! counted in episodes, Table 1: 10,000 and 128).

use crate::error::LearnError;
use rand::Rng;
use std::io::{Read, Write};

/// Number of actions per agent (`pgl_env::Action::COUNT`).
pub const N_ACTIONS: usize = 7;

/// One finished episode of `len` transitions, batch-free (`[T, N, …]`, `T = len`).
#[derive(Clone, Debug, PartialEq)]
pub struct Episode {
    /// Number of transitions `T` (at least 1).
    pub len: usize,
    /// Observations before every transition and after the last: `[T+1, N, obs_dim]`.
    pub obs: Vec<f32>,
    /// Global states: `[T+1, state_dim]`.
    pub state: Vec<f32>,
    /// Available actions (1 = allowed): `[T+1, N, 7]`.
    pub avail: Vec<u8>,
    /// Joint actions taken: `[T, N]`.
    pub actions: Vec<u8>,
    /// Team rewards: `[T]`.
    pub reward: Vec<f32>,
    /// Whether the last transition ended the episode for real (success, collision, distance
    /// limit) rather than by the step limit: a terminal transition does not bootstrap.
    pub terminated: bool,
}

/// Per-agent sizes every episode of a buffer shares.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EpisodeShape {
    pub n_agents: usize,
    pub obs_dim: usize,
    pub state_dim: usize,
}

impl Episode {
    /// Checks that every array has the length its shape implies.
    pub fn check(&self, s: EpisodeShape) -> Result<(), LearnError> {
        let t = self.len;
        let ok = t >= 1
            && self.obs.len() == (t + 1) * s.n_agents * s.obs_dim
            && self.state.len() == (t + 1) * s.state_dim
            && self.avail.len() == (t + 1) * s.n_agents * N_ACTIONS
            && self.actions.len() == t * s.n_agents
            && self.reward.len() == t;
        if ok {
            Ok(())
        } else {
            Err(LearnError::Shape(format!(
                "episode of length {t} does not match {s:?}"
            )))
        }
    }
}

/// A batch of `B` episodes padded to the longest, time-major.
/// Index helpers: `obs[(t * B + b) * N * obs_dim + i * obs_dim + f]`.
#[derive(Clone, Debug)]
pub struct EpisodeBatch {
    /// Longest episode in the batch (`T`); sequences of observations have `T + 1` steps.
    pub t_max: usize,
    pub batch: usize,
    pub shape: EpisodeShape,
    /// `[T+1, B, N, obs_dim]`, zero after an episode's end.
    pub obs: Vec<f32>,
    /// `[T+1, B, state_dim]`, zero after an episode's end.
    pub state: Vec<f32>,
    /// `[T+1, B, N, 7]`; padded steps allow every action so that a max over them is defined.
    pub avail: Vec<u8>,
    /// `[T, B, N]`; padded steps hold action 0.
    pub actions: Vec<u8>,
    /// `[T, B]`.
    pub reward: Vec<f32>,
    /// `[T, B]`: 1 where the transition bootstraps (not terminal), 0 at a terminal one.
    pub not_done: Vec<f32>,
    /// `[T, B]`: 1 for real transitions, 0 for padding.
    pub mask: Vec<f32>,
}

impl EpisodeBatch {
    /// Pads and transposes `episodes` into one time-major batch.
    pub fn from_episodes(episodes: &[&Episode], shape: EpisodeShape) -> Self {
        let b_n = episodes.len();
        let t_max = episodes.iter().map(|e| e.len).max().unwrap_or(0);
        let (n, od, sd) = (shape.n_agents, shape.obs_dim, shape.state_dim);
        let mut obs = vec![0.0; (t_max + 1) * b_n * n * od];
        let mut state = vec![0.0; (t_max + 1) * b_n * sd];
        let mut avail = vec![1u8; (t_max + 1) * b_n * n * N_ACTIONS];
        let mut actions = vec![0u8; t_max * b_n * n];
        let mut reward = vec![0.0; t_max * b_n];
        let mut not_done = vec![0.0; t_max * b_n];
        let mut mask = vec![0.0; t_max * b_n];
        for (b, e) in episodes.iter().enumerate() {
            for t in 0..=e.len {
                let (src, dst) = (t * n * od, (t * b_n + b) * n * od);
                obs[dst..dst + n * od].copy_from_slice(&e.obs[src..src + n * od]);
                let (src, dst) = (t * sd, (t * b_n + b) * sd);
                state[dst..dst + sd].copy_from_slice(&e.state[src..src + sd]);
                let w = n * N_ACTIONS;
                let (src, dst) = (t * w, (t * b_n + b) * w);
                avail[dst..dst + w].copy_from_slice(&e.avail[src..src + w]);
            }
            for t in 0..e.len {
                let (src, dst) = (t * n, (t * b_n + b) * n);
                actions[dst..dst + n].copy_from_slice(&e.actions[src..src + n]);
                reward[t * b_n + b] = e.reward[t];
                mask[t * b_n + b] = 1.0;
                let terminal = e.terminated && t + 1 == e.len;
                not_done[t * b_n + b] = if terminal { 0.0 } else { 1.0 };
            }
        }
        Self {
            t_max,
            batch: b_n,
            shape,
            obs,
            state,
            avail,
            actions,
            reward,
            not_done,
            mask,
        }
    }
}

/// A ring buffer of whole episodes. When full, a new episode replaces the oldest.
#[derive(Clone, Debug)]
pub struct ReplayBuffer {
    capacity: usize,
    shape: EpisodeShape,
    episodes: Vec<Episode>,
    /// Slot the next episode goes to once the buffer is full.
    next: usize,
    /// Episodes ever pushed.
    pushed: u64,
}

impl ReplayBuffer {
    pub fn new(capacity: usize, shape: EpisodeShape) -> Self {
        Self {
            capacity: capacity.max(1),
            shape,
            episodes: Vec::new(),
            next: 0,
            pushed: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.episodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.episodes.is_empty()
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    pub fn shape(&self) -> EpisodeShape {
        self.shape
    }

    /// Episodes ever pushed (also counts the overwritten ones).
    pub fn pushed(&self) -> u64 {
        self.pushed
    }

    /// Adds an episode, replacing the oldest when full.
    pub fn push(&mut self, e: Episode) -> Result<(), LearnError> {
        e.check(self.shape)?;
        if self.episodes.len() < self.capacity {
            self.episodes.push(e);
        } else {
            self.episodes[self.next] = e;
            self.next = (self.next + 1) % self.capacity;
        }
        self.pushed += 1;
        Ok(())
    }

    /// Samples `batch` distinct episodes uniformly, or `None` while fewer are stored.
    pub fn sample<R: Rng>(&self, batch: usize, rng: &mut R) -> Option<EpisodeBatch> {
        self.sample_groups(batch, 0, rng)?.pop()
    }

    /// Samples `batch` distinct episodes exactly like [`ReplayBuffer::sample`] (same draws
    /// from `rng`) and returns them as sub-batches of at most `group` episodes of similar
    /// length: sorted by length (longest first, ties in draw order), then cut into consecutive
    /// groups, each padded only to its own longest episode. `group == 0` or `group >= batch`
    /// gives the single padded batch of [`ReplayBuffer::sample`]. For
    /// [`crate::q_learner::QLearner::update_groups`], which gives the same update either way.
    pub fn sample_groups<R: Rng>(
        &self,
        batch: usize,
        group: usize,
        rng: &mut R,
    ) -> Option<Vec<EpisodeBatch>> {
        if batch == 0 || self.episodes.len() < batch {
            return None;
        }
        let idx = rand::seq::index::sample(rng, self.episodes.len(), batch);
        let mut chosen: Vec<&Episode> = idx.iter().map(|i| &self.episodes[i]).collect();
        if group == 0 || group >= batch {
            return Some(vec![EpisodeBatch::from_episodes(&chosen, self.shape)]);
        }
        chosen.sort_by_key(|e| std::cmp::Reverse(e.len));
        Some(
            chosen
                .chunks(group)
                .map(|c| EpisodeBatch::from_episodes(c, self.shape))
                .collect(),
        )
    }

    /// Serialises the whole buffer (for exact resume) in a little-endian binary layout.
    pub fn write_to<W: Write>(&self, w: &mut W) -> std::io::Result<()> {
        let s = self.shape;
        for v in [
            self.capacity as u64,
            s.n_agents as u64,
            s.obs_dim as u64,
            s.state_dim as u64,
            self.next as u64,
            self.pushed,
            self.episodes.len() as u64,
        ] {
            w.write_all(&v.to_le_bytes())?;
        }
        for e in &self.episodes {
            w.write_all(&(e.len as u64).to_le_bytes())?;
            w.write_all(&[e.terminated as u8])?;
            for arr in [&e.obs, &e.state, &e.reward] {
                for x in arr.iter() {
                    w.write_all(&x.to_le_bytes())?;
                }
            }
            w.write_all(&e.avail)?;
            w.write_all(&e.actions)?;
        }
        Ok(())
    }

    /// Inverse of [`ReplayBuffer::write_to`].
    pub fn read_from<R: Read>(r: &mut R) -> Result<Self, LearnError> {
        fn u64_of<R: Read>(r: &mut R) -> std::io::Result<u64> {
            let mut b = [0u8; 8];
            r.read_exact(&mut b)?;
            Ok(u64::from_le_bytes(b))
        }
        // Sizes come from the file: buffers grow with the bytes actually read (never with what
        // a corrupt header claims), and size arithmetic is checked.
        fn bytes<R: Read>(r: &mut R, n: Option<usize>) -> std::io::Result<Vec<u8>> {
            let short = || std::io::Error::new(std::io::ErrorKind::UnexpectedEof, "file too short");
            let n = n.ok_or_else(short)?;
            let mut v = Vec::new();
            r.by_ref().take(n as u64).read_to_end(&mut v)?;
            if v.len() != n {
                return Err(short());
            }
            Ok(v)
        }
        fn f32s<R: Read>(r: &mut R, n: Option<usize>) -> std::io::Result<Vec<f32>> {
            Ok(bytes(r, n.and_then(|n| n.checked_mul(4)))?
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect())
        }
        let prod = |xs: &[usize]| xs.iter().try_fold(1usize, |a, &x| a.checked_mul(x));
        let io = |e: std::io::Error| LearnError::Checkpoint(format!("replay buffer: {e}"));
        let mut head = [0u64; 7];
        for h in head.iter_mut() {
            *h = u64_of(r).map_err(io)?;
        }
        let [capacity, n_agents, obs_dim, state_dim, next, pushed, count] = head;
        let shape = EpisodeShape {
            n_agents: n_agents as usize,
            obs_dim: obs_dim as usize,
            state_dim: state_dim as usize,
        };
        if count > capacity || next >= capacity.max(1) {
            return Err(LearnError::Checkpoint(
                "replay buffer header is corrupt".into(),
            ));
        }
        let mut episodes = Vec::with_capacity(count.min(1024) as usize);
        for _ in 0..count {
            let t = u64_of(r).map_err(io)? as usize;
            if t == 0 || t > 1 << 20 {
                return Err(LearnError::Checkpoint(format!(
                    "replay episode length {t} is corrupt"
                )));
            }
            let mut term = [0u8; 1];
            r.read_exact(&mut term).map_err(io)?;
            let (n, od, sd) = (shape.n_agents, shape.obs_dim, shape.state_dim);
            let obs = f32s(r, prod(&[t + 1, n, od])).map_err(io)?;
            let state = f32s(r, prod(&[t + 1, sd])).map_err(io)?;
            let reward = f32s(r, Some(t)).map_err(io)?;
            let avail = bytes(r, prod(&[t + 1, n, N_ACTIONS])).map_err(io)?;
            let actions = bytes(r, prod(&[t, n])).map_err(io)?;
            episodes.push(Episode {
                len: t,
                obs,
                state,
                avail,
                actions,
                reward,
                terminated: term[0] != 0,
            });
        }
        Ok(Self {
            capacity: capacity as usize,
            shape,
            episodes,
            next: next as usize,
            pushed,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    const SHAPE: EpisodeShape = EpisodeShape {
        n_agents: 2,
        obs_dim: 3,
        state_dim: 2,
    };

    /// An episode whose every entry encodes (id, t) so that the layout can be checked.
    fn episode(id: usize, len: usize, terminated: bool) -> Episode {
        let (n, od, sd) = (SHAPE.n_agents, SHAPE.obs_dim, SHAPE.state_dim);
        let v = |t: usize, k: usize| (id * 1000 + t * 10 + k) as f32;
        Episode {
            len,
            obs: (0..=len)
                .flat_map(|t| (0..n * od).map(move |k| v(t, k)))
                .collect(),
            state: (0..=len)
                .flat_map(|t| (0..sd).map(move |k| v(t, k)))
                .collect(),
            avail: vec![1; (len + 1) * n * N_ACTIONS],
            actions: (0..len * n).map(|k| (k % 7) as u8).collect(),
            reward: (0..len).map(|t| v(t, 0)).collect(),
            terminated,
        }
    }

    #[test]
    fn batch_is_time_major_padded_and_masked() {
        let (a, b) = (episode(1, 3, true), episode(2, 5, false));
        let batch = EpisodeBatch::from_episodes(&[&a, &b], SHAPE);
        assert_eq!(batch.t_max, 5);
        let od = SHAPE.obs_dim * SHAPE.n_agents;
        // obs[t=2, b=1, agent 1, f 0] = id 2, t 2, k = 1*3+0.
        assert_eq!(batch.obs[(2 * 2 + 1) * od + 3], 2023.0);
        // Episode a ends after 3 transitions: obs at t=4 are zero padding, mask is 0.
        assert!(batch.obs[(4 * 2) * od..(4 * 2 + 1) * od]
            .iter()
            .all(|&x| x == 0.0));
        assert_eq!(
            (0..5).map(|t| batch.mask[t * 2]).collect::<Vec<_>>(),
            [1.0, 1.0, 1.0, 0.0, 0.0]
        );
        assert_eq!(batch.mask.iter().skip(1).step_by(2).sum::<f32>(), 5.0);
        // The terminal transition of a does not bootstrap; b was truncated, so all bootstrap.
        assert_eq!(batch.not_done[2 * 2], 0.0);
        assert_eq!(batch.not_done[4 * 2 + 1], 1.0);
        assert_eq!(batch.reward[2 * 2 + 1], 2020.0);
        assert!(batch.avail.iter().all(|&x| x == 1));
    }

    #[test]
    fn ring_buffer_wraps_around_replacing_the_oldest() {
        let mut buf = ReplayBuffer::new(3, SHAPE);
        for id in 0..5 {
            buf.push(episode(id, 1 + id, false)).unwrap();
        }
        assert_eq!(buf.len(), 3);
        assert_eq!(buf.pushed(), 5);
        let mut ids: Vec<usize> = buf.episodes.iter().map(|e| e.len - 1).collect();
        ids.sort();
        assert_eq!(ids, [2, 3, 4]);
    }

    #[test]
    fn sampling_is_seeded_distinct_and_waits_for_enough_episodes() {
        let mut buf = ReplayBuffer::new(10, SHAPE);
        for id in 0..4 {
            buf.push(episode(id, 2, false)).unwrap();
        }
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        assert!(buf.sample(5, &mut rng).is_none());
        let s1 = buf.sample(4, &mut ChaCha8Rng::seed_from_u64(9)).unwrap();
        let s2 = buf.sample(4, &mut ChaCha8Rng::seed_from_u64(9)).unwrap();
        assert_eq!(s1.obs, s2.obs);
        let mut firsts: Vec<f32> = (0..4).map(|b| s1.obs[b * 6]).collect();
        firsts.sort_by(f32::total_cmp);
        assert_eq!(firsts, [0.0, 1000.0, 2000.0, 3000.0]);
    }

    #[test]
    fn wrong_shapes_are_rejected() {
        let mut buf = ReplayBuffer::new(2, SHAPE);
        let mut e = episode(0, 2, false);
        e.reward.pop();
        assert!(matches!(buf.push(e), Err(LearnError::Shape(_))));
    }

    #[test]
    fn binary_round_trip_is_exact() {
        let mut buf = ReplayBuffer::new(2, SHAPE);
        for id in 0..3 {
            buf.push(episode(id, 2 + id, id == 1)).unwrap();
        }
        let mut bytes = Vec::new();
        buf.write_to(&mut bytes).unwrap();
        let back = ReplayBuffer::read_from(&mut bytes.as_slice()).unwrap();
        assert_eq!(back.episodes, buf.episodes);
        assert_eq!((back.next, back.pushed, back.capacity), (buf.next, 3, 2));
        assert!(ReplayBuffer::read_from(&mut &bytes[..20]).is_err());
    }
}
