//! The cached pool of training instances of a train-mode [`super::BatchEnv`] (see its module
//! doc): `train_pool_size` slots drawn uniformly for new episodes, the oldest slot replaced by
//! a fresh instance of the [`TrainStream`] every `train_pool_refresh_steps` environment steps.
//! The instances are made ahead by worker threads (`batch/prefetch.rs`), the very ones the
//! stream would make inline.

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::EnvConfig;
use crate::error::EnvError;
use crate::world::{Instance, TrainStream};

use super::prefetch::Prefetch;

#[derive(Clone, Debug)]
pub(super) struct TrainPool {
    pub(super) fresh: Prefetch,
    slots: Vec<Arc<Instance>>,
    rng: ChaCha8Rng,
    /// Environment steps since the last slot replacement.
    steps: u64,
    refresh_steps: u64,
    next_slot: usize,
}

impl TrainPool {
    /// The pool of the training stream of `seed`, fresh instances made by `workers` threads
    /// (see `batch/prefetch.rs`; the instances do not depend on it).
    pub(super) fn new(cfg: &EnvConfig, seed: u64, workers: usize) -> Result<Self, EnvError> {
        let stream = TrainStream::with_mix(cfg.world.clone(), cfg.train_mix.clone(), seed)?;
        // Two instances ahead per worker keeps every worker busy while the consumer waits.
        let mut fresh = Prefetch::new(stream, 0, workers, 2 * workers as u64);
        let slots = (0..cfg.train_pool_size)
            .map(|_| fresh.take().map(Arc::new))
            .collect::<Result<_, _>>()?;
        Ok(Self {
            fresh,
            slots,
            // A different stream than the instances' (those use the instance seeds).
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_F00D_7001),
            steps: 0,
            refresh_steps: cfg.train_pool_refresh_steps as u64,
            next_slot: 0,
        })
    }

    /// Counts `n` environment steps; replaces the oldest slot(s) when due.
    pub(super) fn tick(&mut self, n: u64) -> Result<(), EnvError> {
        self.steps += n;
        while self.steps >= self.refresh_steps {
            self.steps -= self.refresh_steps;
            self.slots[self.next_slot] = Arc::new(self.fresh.take()?);
            self.next_slot = (self.next_slot + 1) % self.slots.len();
        }
        Ok(())
    }

    /// The instance for a new episode: a uniformly drawn slot.
    pub(super) fn draw(&mut self) -> Arc<Instance> {
        self.slots[self.rng.gen_range(0..self.slots.len())].clone()
    }
}
