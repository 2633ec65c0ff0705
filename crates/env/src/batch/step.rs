//! [`BatchEnv::step`] and [`BatchEnv::reset`] on the batch's [`Crew`](super::crew::Crew), in
//! three phases:
//!
//! 1. **In parallel**, every environment steps and writes its own rows: reward, terms, flags,
//!    and either its next observation or, when its episode ended, the final one.
//! 2. **In order** `k = 0 … B−1`, the ended episodes' statistics are recorded and their new
//!    instances drawn from the pool: the only state the environments share.
//! 3. **In parallel**, the ended environments reset to their drawn instances and write their
//!    first observation.
//!
//! An environment's step reads and writes only its own state and rows, and the pool sees the
//! same draws in the same order, so every output is that of stepping the environments one after
//! the other, for any thread count (tested in `batch/tests.rs`).

use std::sync::Arc;

use super::BatchEnv;
use crate::env::Env;
use crate::error::EnvError;
use crate::grid::Action;
use crate::obs::ObsLayout;
use crate::reward::N_TERMS;
use crate::world::Instance;

/// Per-environment results of a step's first phase, kept between steps (no allocation per
/// step). Its contents mean nothing between calls, so a clone starts empty.
#[derive(Debug, Default)]
pub(super) struct Scratch {
    ended: Vec<bool>,
    draws: Vec<Option<Arc<Instance>>>,
    errors: Vec<Option<EnvError>>,
}

impl Scratch {
    pub(super) fn new(b: usize) -> Self {
        Self {
            ended: vec![false; b],
            draws: vec![None; b],
            errors: (0..b).map(|_| None).collect(),
        }
    }

    /// The error of the lowest environment index, if any, clearing all (so none is left for
    /// the next step).
    fn first_error(&mut self) -> Option<EnvError> {
        let mut first = None;
        for e in &mut self.errors {
            if let Some(e) = e.take() {
                first.get_or_insert(e);
            }
        }
        first
    }
}

impl Clone for Scratch {
    fn clone(&self) -> Self {
        Self::new(self.ended.len())
    }
}

/// Raw row access to one of the batch's buffers, for threads that each write the rows of their
/// own environments.
#[derive(Clone, Copy)]
struct Rows<T> {
    ptr: *mut T,
    len: usize,
    width: usize,
}

// SAFETY: `Rows` only crosses threads inside a `Crew::for_chunks` call, whose chunks are
// disjoint: every environment index, hence every row, is claimed by exactly one thread, and the
// buffers outlive the call.
unsafe impl<T: Send> Send for Rows<T> {}
unsafe impl<T: Send> Sync for Rows<T> {}

impl<T> Rows<T> {
    fn new(v: &mut [T], width: usize) -> Self {
        Self {
            ptr: v.as_mut_ptr(),
            len: v.len(),
            width,
        }
    }

    /// Row `k`.
    ///
    /// # Safety
    /// No other reference to row `k` may be alive while the returned one is.
    #[allow(clippy::mut_from_ref)]
    unsafe fn row(&self, k: usize) -> &mut [T] {
        assert!((k + 1) * self.width <= self.len, "Rows::row out of bounds");
        std::slice::from_raw_parts_mut(self.ptr.add(k * self.width), self.width)
    }
}

/// The rows of one observation buffer triple (`obs`, `state`, `avail`, or their `final_`
/// versions): what an environment writes of itself.
#[derive(Clone, Copy)]
struct ObsRows {
    obs: Rows<f32>,
    state: Rows<f32>,
    avail: Rows<f32>,
}

impl ObsRows {
    fn new(layout: &ObsLayout, obs: &mut [f32], state: &mut [f32], avail: &mut [f32]) -> Self {
        let n = layout.n_agents;
        Self {
            obs: Rows::new(obs, n * layout.obs_dim),
            state: Rows::new(state, layout.state_dim),
            avail: Rows::new(avail, n * Action::COUNT),
        }
    }

    /// Writes `env`'s observation, state and available actions into row `k`.
    ///
    /// # Safety
    /// As [`Rows::row`].
    unsafe fn write(&self, k: usize, env: &Env) {
        env.write_obs(self.obs.row(k));
        env.write_state(self.state.row(k));
        env.write_avail(self.avail.row(k));
    }
}

/// Where environment `k` writes the results of its step.
struct Out<'a> {
    reward: &'a mut f32,
    terms: &'a mut [f32],
    terminated: &'a mut bool,
    truncated: &'a mut bool,
}

/// Phase 1 for environment `k`: returns whether its episode ended in this step. An ended
/// environment writes its final observation into `last`, and into `now` too unless it will
/// reset; one that goes on writes its next observation into `now`.
///
/// # Safety
/// Rows `k` of `now` and `last` belong to the caller alone.
unsafe fn step_one(
    env: &mut Env,
    actions: &[u8],
    will_reset: bool,
    o: Out<'_>,
    (k, now, last): (usize, &ObsRows, &ObsRows),
) -> Result<bool, EnvError> {
    if env.is_done() {
        // Eval mode, or train mode without auto-reset: nothing happens any more.
        *o.reward = 0.0;
        o.terms.fill(0.0);
        return Ok(false);
    }
    let info = env.step(actions)?;
    *o.reward = info.reward;
    o.terms.copy_from_slice(&info.terms.as_array());
    *o.terminated = info.terminated;
    *o.truncated = info.truncated;
    let ended = info.terminated || info.truncated;
    if ended {
        last.write(k, env);
    }
    if !ended || !will_reset {
        now.write(k, env);
    }
    Ok(ended)
}

/// Environments per chunk a thread claims: small enough to balance two threads, large enough
/// that claiming costs nothing.
fn chunk(b: usize) -> usize {
    (b / 32).max(1)
}

impl BatchEnv {
    /// Threads that step the batch (1 or 2; see [`super::THREADS_VAR`]). Nothing a step
    /// returns depends on it.
    pub fn step_threads(&self) -> usize {
        self.crew.threads()
    }

    /// Steps the batch on `threads` threads from its next step on (1 or 2; more count as 2).
    pub fn set_step_threads(&mut self, threads: usize) {
        if threads.clamp(1, 2) != self.crew.threads() {
            self.crew = super::LazyCrew::new(threads);
        }
    }

    /// The crew, started on first use; its helper makes the pool's fresh instances.
    fn crew(&mut self) -> &mut super::crew::Crew {
        let pool = &mut self.pool;
        self.crew
            .get(|| pool.as_mut().map(|p| p.fresh.helper_work()))
    }

    /// Steps every environment with `actions` `[B, N]` (action indices, [`Action`] order).
    /// Finished UAVs ignore their action (they stay); a move the avail mask forbids is still
    /// executed (and collides). Checks every action before changing anything.
    pub fn step(&mut self, actions: &[u8]) -> Result<(), EnvError> {
        let n = self.layout.n_agents;
        let b = self.envs.len();
        if actions.len() != b * n {
            return Err(EnvError::LengthMismatch {
                what: "actions [B*N]",
                expected: b * n,
                got: actions.len(),
            });
        }
        for (k, e) in self.envs.iter().enumerate() {
            e.check_actions(&actions[k * n..(k + 1) * n], k)?;
        }
        let will_reset = self.auto_reset && self.pool.is_some();
        self.step_all(actions, will_reset);
        if let Some(e) = self.scratch.first_error() {
            return Err(e);
        }
        // Phase 2: statistics and pool draws, in environment order.
        for k in 0..b {
            if !self.scratch.ended[k] {
                continue;
            }
            self.finished.push(self.envs[k].stats(k));
            if will_reset {
                if let Some(pool) = self.pool.as_mut() {
                    self.scratch.draws[k] = Some(pool.draw());
                }
            }
        }
        if will_reset {
            self.reset_drawn();
            if let Some(e) = self.scratch.first_error() {
                return Err(e);
            }
        }
        if let Some(pool) = &mut self.pool {
            pool.tick(b as u64)?;
        }
        Ok(())
    }

    /// Phase 1 on the crew: `scratch.ended[k]` and `scratch.errors[k]` for every `k`.
    fn step_all(&mut self, actions: &[u8], will_reset: bool) {
        let (n, b) = (self.layout.n_agents, self.envs.len());
        let now = ObsRows::new(
            &self.layout,
            &mut self.obs,
            &mut self.state,
            &mut self.avail,
        );
        let last = ObsRows::new(
            &self.layout,
            &mut self.final_obs,
            &mut self.final_state,
            &mut self.final_avail,
        );
        let envs = Rows::new(&mut self.envs, 1);
        let reward = Rows::new(&mut self.reward, 1);
        let terms = Rows::new(&mut self.terms, N_TERMS);
        let terminated = Rows::new(&mut self.terminated, 1);
        let truncated = Rows::new(&mut self.truncated, 1);
        let ended = Rows::new(&mut self.scratch.ended, 1);
        let errors = Rows::new(&mut self.scratch.errors, 1);
        self.crew().for_chunks(b, chunk(b), &|k0, k1| {
            for k in k0..k1 {
                // SAFETY: environment `k` and its rows belong to this chunk alone.
                unsafe {
                    let out = Out {
                        reward: &mut reward.row(k)[0],
                        terms: terms.row(k),
                        terminated: &mut terminated.row(k)[0],
                        truncated: &mut truncated.row(k)[0],
                    };
                    let acts = &actions[k * n..(k + 1) * n];
                    let r = step_one(&mut envs.row(k)[0], acts, will_reset, out, (k, &now, &last));
                    match r {
                        Ok(end) => ended.row(k)[0] = end,
                        Err(err) => {
                            ended.row(k)[0] = false;
                            errors.row(k)[0] = Some(err);
                        }
                    }
                }
            }
        });
    }

    /// Phase 3 on the crew: every environment with a drawn instance resets to it and writes its
    /// first observation (errors into `scratch.errors`).
    fn reset_drawn(&mut self) {
        let b = self.envs.len();
        let now = ObsRows::new(
            &self.layout,
            &mut self.obs,
            &mut self.state,
            &mut self.avail,
        );
        let envs = Rows::new(&mut self.envs, 1);
        let draws = Rows::new(&mut self.scratch.draws, 1);
        let errors = Rows::new(&mut self.scratch.errors, 1);
        self.crew().for_chunks(b, chunk(b), &|k0, k1| {
            for k in k0..k1 {
                // SAFETY: environment `k` and its rows belong to this chunk alone.
                let (draw, env) = unsafe { (&mut draws.row(k)[0], &mut envs.row(k)[0]) };
                let Some(inst) = draw.take() else { continue };
                match env.reset(Some(inst)) {
                    // SAFETY: as above.
                    Ok(()) => unsafe { now.write(k, env) },
                    // SAFETY: as above.
                    Err(err) => unsafe { errors.row(k)[0] = Some(err) },
                }
            }
        });
    }

    /// Restarts every environment: train mode draws new instances (in environment order), eval
    /// mode restarts the same ones. Clears flags, rewards and finished-episode statistics.
    pub fn reset(&mut self) -> Result<(), EnvError> {
        let b = self.envs.len();
        match self.pool.as_mut() {
            Some(pool) => {
                for d in &mut self.scratch.draws {
                    *d = Some(pool.draw());
                }
                self.reset_drawn();
                if let Some(e) = self.scratch.first_error() {
                    return Err(e);
                }
            }
            None => {
                for k in 0..b {
                    self.envs[k].reset(None)?;
                    self.write_env(k);
                }
            }
        }
        self.reward.fill(0.0);
        self.terms.fill(0.0);
        self.terminated.fill(false);
        self.truncated.fill(false);
        self.finished.clear();
        Ok(())
    }
}
