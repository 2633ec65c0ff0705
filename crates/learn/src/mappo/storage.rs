//! On-policy rollout storage: `T` steps of `R = B·N` agent rows (environments' agents
//! contiguous), everything the PPO update needs, time-major `[T, R, ·]`:
//! actor and critic inputs, availability, actions, their log-probabilities, the critic's
//! (normalised) values `[T + 1, R]`, the team reward broadcast to every agent, how each step
//! ended (continue / terminated / truncated) with the final value of truncated episodes, the
//! reset masks, and the recurrent states entering every step (the initial states of the
//! training chunks). It is filled by the trainer, emptied by every update.

use super::gae::StepEnd;
use crate::agent::AgentState;
use crate::replay::N_ACTIONS;

/// One rollout.
#[derive(Clone, Debug)]
pub struct Storage {
    pub t_len: usize,
    pub rows: usize,
    pub actor_dim: usize,
    pub critic_dim: usize,
    pub hidden: usize,
    /// Steps stored so far.
    pub len: usize,
    pub actor_in: Vec<f32>,
    pub critic_in: Vec<f32>,
    /// `[T, R, 7]`, 1.0 / 0.0.
    pub avail: Vec<f32>,
    pub actions: Vec<usize>,
    pub logp: Vec<f32>,
    /// `[T + 1, R]` critic outputs (normalised when value normalisation is on).
    pub values: Vec<f32>,
    pub rewards: Vec<f32>,
    pub ends: Vec<StepEnd>,
    /// `[T, R]` critic output for the final observation of a truncated episode (0 elsewhere).
    pub final_values: Vec<f32>,
    /// `[T, R]`: 0 where a new episode starts at t (the state entering t was reset).
    pub masks: Vec<f32>,
    /// `[T, R]`: 1 where the agent had a choice (more than one available action), the
    /// policy loss's mask (rMAPPO's `active_masks`: an arrived UAV can only stay).
    pub active: Vec<f32>,
    /// `[T, R, H]` states entering each step (`c` empty for the GRU).
    pub actor_h: Vec<f32>,
    pub actor_c: Vec<f32>,
    pub critic_h: Vec<f32>,
    pub critic_c: Vec<f32>,
}

/// What the trainer records for one step of all rows.
pub struct StepRecord<'a> {
    pub actor_in: &'a [f32],
    pub critic_in: &'a [f32],
    pub avail: &'a [f32],
    pub actions: &'a [usize],
    pub logp: &'a [f32],
    pub values: &'a [f32],
    pub masks: &'a [f32],
    pub actor_state: &'a AgentState,
    pub critic_state: &'a AgentState,
}

impl Storage {
    pub fn new(
        t_len: usize,
        rows: usize,
        actor_dim: usize,
        critic_dim: usize,
        hidden: usize,
    ) -> Self {
        let tr = t_len * rows;
        Self {
            t_len,
            rows,
            actor_dim,
            critic_dim,
            hidden,
            len: 0,
            actor_in: Vec::with_capacity(tr * actor_dim),
            critic_in: Vec::with_capacity(tr * critic_dim),
            avail: Vec::with_capacity(tr * N_ACTIONS),
            actions: Vec::with_capacity(tr),
            logp: Vec::with_capacity(tr),
            values: Vec::with_capacity(tr + rows),
            rewards: Vec::with_capacity(tr),
            ends: Vec::with_capacity(tr),
            final_values: Vec::with_capacity(tr),
            masks: Vec::with_capacity(tr),
            active: Vec::with_capacity(tr),
            actor_h: Vec::new(),
            actor_c: Vec::new(),
            critic_h: Vec::new(),
            critic_c: Vec::new(),
        }
    }

    /// Empties the storage for the next rollout (capacity is kept).
    pub fn clear(&mut self) {
        self.len = 0;
        for v in [
            &mut self.actor_in,
            &mut self.critic_in,
            &mut self.avail,
            &mut self.logp,
            &mut self.values,
            &mut self.rewards,
            &mut self.final_values,
            &mut self.masks,
            &mut self.active,
            &mut self.actor_h,
            &mut self.actor_c,
            &mut self.critic_h,
            &mut self.critic_c,
        ] {
            v.clear();
        }
        self.actions.clear();
        self.ends.clear();
    }

    /// True when `t_len` steps are stored.
    pub fn is_full(&self) -> bool {
        self.len == self.t_len
    }

    /// Appends the inputs, decisions and states of one step (its outcome follows with
    /// [`Storage::push_outcome`]).
    pub fn push_step(&mut self, s: &StepRecord<'_>) {
        self.actor_in.extend_from_slice(s.actor_in);
        self.critic_in.extend_from_slice(s.critic_in);
        self.avail.extend_from_slice(s.avail);
        self.actions.extend_from_slice(s.actions);
        self.logp.extend_from_slice(s.logp);
        self.values.extend_from_slice(s.values);
        self.masks.extend_from_slice(s.masks);
        self.active.extend(
            s.avail
                .chunks_exact(N_ACTIONS)
                .map(|a| (a.iter().filter(|&&v| v > 0.5).count() > 1) as u8 as f32),
        );
        self.actor_h.extend_from_slice(&s.actor_state.h);
        self.actor_c.extend_from_slice(&s.actor_state.c);
        self.critic_h.extend_from_slice(&s.critic_state.h);
        self.critic_c.extend_from_slice(&s.critic_state.c);
    }

    /// The step's rewards `[R]`, ends `[R]` and final values `[R]`.
    pub fn push_outcome(&mut self, rewards: &[f32], ends: &[StepEnd], final_values: &[f32]) {
        self.rewards.extend_from_slice(rewards);
        self.ends.extend_from_slice(ends);
        self.final_values.extend_from_slice(final_values);
        self.len += 1;
    }

    /// The critic's value after the last step (row T of `values`).
    pub fn push_last_values(&mut self, values: &[f32]) {
        self.values.extend_from_slice(values);
    }
}
