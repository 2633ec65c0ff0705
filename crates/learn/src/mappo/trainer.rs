//! The on-policy training loop of MAPPO, in the run directory, metrics and checkpoint formats
//! of the Q-learners' loop (`crate::trainer`):
//!
//! ```text
//! loop:  rollout_steps × (actor samples, critic values, one step of every environment)
//!        → GAE → PPO update (epochs × minibatches of chunks) → storage cleared
//!        every eval_interval env steps (also inside a rollout): evaluator.run → metrics.csv
//!        row (+ best checkpoint); at rollout boundaries: Ctrl-C check, `last` checkpoint
//! ```
//!
//! A stop request is honoured at the next rollout boundary (at most `rollout_steps · n_envs`
//! transitions later), where the `last` checkpoint needs no storage: a resumed run continues
//! exactly (same metrics rows apart from wall times, tested).

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use pgl_env::BatchEnv;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::checkpoint::{self as ck, Acting};
use super::gae::StepEnd;
use super::learner::{sample_actions, MappoLearner};
use super::storage::{StepRecord, Storage};
use crate::agent::AgentState;
use crate::checkpoint::{RngState, TrainState};
use crate::config::TrainConfig;
use crate::error::LearnError;
use crate::evaluate::{EvalResult, Evaluator};
use crate::q_learner::NetDims;
use crate::rundir::{self, RunDir, Summary};
use crate::runlock::RunLock;
use crate::trainer::{Event, Progress};

/// A MAPPO training run in progress.
#[derive(Debug)]
pub struct MappoTrainer {
    cfg: TrainConfig,
    learner: MappoLearner,
    env: BatchEnv,
    evaluator: Evaluator,
    rng: ChaCha8Rng,
    state: TrainState,
    run: RunDir,
    storage: Storage,
    acting: Acting,
    action_log: Vec<u8>,
    scratch: Vec<f32>,
    last_loss: f32,
    /// Whether [`MappoTrainer::resume`] found no checkpoint and restarted from step 0.
    restarted: bool,
}

impl MappoTrainer {
    fn build(
        cfg: &TrainConfig,
        open: impl FnOnce() -> Result<RunDir, LearnError>,
    ) -> Result<Self, LearnError> {
        cfg.validate()?;
        crate::memory::check(cfg)?;
        let env_cfg = cfg.env_config();
        let suite = Evaluator::suite_for(&env_cfg, cfg.grid, cfg.eval_seed, cfg.eval_count);
        let evaluator = Evaluator::from_suite(&env_cfg, &suite)?;
        let env_err = |e: pgl_env::EnvError| LearnError::Env(e.to_string());
        let env = BatchEnv::new_train(&env_cfg, cfg.n_envs, cfg.seed).map_err(env_err)?;
        let dims = NetDims {
            n_agents: env.n_agents(),
            obs_dim: env.obs_dim(),
            state_dim: env.state_dim(),
        };
        let learner = MappoLearner::new(cfg, dims, cfg.seed)?;
        let rows = cfg.n_envs * dims.n_agents;
        let storage = Storage::new(
            cfg.mappo.rollout_steps,
            rows,
            dims.obs_dim,
            learner.critic_dim(),
            cfg.mappo.hidden,
        );
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        rng.set_stream(1);
        let state = TrainState::fresh(&cfg.algo.to_string(), &rng);
        let run = open()?;
        let acting = Acting {
            actor: learner.actor.initial_state(rows),
            critic: learner.critic.initial_state(rows),
            mask_next: vec![0.0; rows],
        };
        Ok(Self {
            cfg: cfg.clone(),
            learner,
            env,
            evaluator,
            rng,
            state,
            run,
            storage,
            acting,
            action_log: Vec::new(),
            scratch: Vec::new(),
            last_loss: f32::NAN,
            restarted: false,
        })
    }

    /// A new run in the fresh directory `root` (nothing is written before everything is built).
    pub fn create(cfg: &TrainConfig, root: &Path) -> Result<Self, LearnError> {
        cfg.validate()?;
        RunDir::check_fresh(root)?;
        Self::build(cfg, || RunDir::create(root, cfg))
    }

    /// Continues the run in `root` from its `last` checkpoint, or restarts it from step 0 with
    /// its `config.toml` when it has none yet (as [`crate::trainer::Trainer::resume`]).
    pub fn resume(root: &Path) -> Result<Self, LearnError> {
        let lock = RunLock::acquire(root)?;
        let dir = root.join("checkpoints").join("last");
        if !crate::checkpoint::exists(&dir) {
            let cfg = TrainConfig::from_run_file(&root.join("config.toml"))?;
            let mut me = Self::build(&cfg, || {
                rundir::discard_progress(root)?;
                RunDir::reopen(lock, root, 0)
            })?;
            me.restarted = true;
            return Ok(me);
        }
        let cfg = crate::checkpoint::load_config(&dir)?;
        let (state, acting, log) = ck::load_full(&dir)?;
        let steps = state.env_steps;
        let mut me = Self::build(&cfg, || RunDir::reopen(lock, root, steps))?;
        ck::load_weights(&dir, &mut me.learner)?;
        if acting.actor.h.len() != me.acting.actor.h.len()
            || acting.critic.h.len() != me.acting.critic.h.len()
            || acting.mask_next.len() != me.acting.mask_next.len()
        {
            return Err(LearnError::Checkpoint(format!(
                "{}: acting state does not fit the network",
                dir.display()
            )));
        }
        let rows = me.acting.mask_next.len();
        if !log.len().is_multiple_of(rows) {
            return Err(LearnError::Checkpoint(format!(
                "{}: action log of {} bytes is not a multiple of {rows} agent rows",
                dir.display(),
                log.len()
            )));
        }
        for chunk in log.chunks_exact(rows) {
            me.env
                .step(chunk)
                .map_err(|e| LearnError::Env(e.to_string()))?;
            me.env.drain_episodes();
        }
        me.action_log = log;
        me.acting = acting;
        me.rng = state.rng.restore()?;
        me.state = state;
        Ok(me)
    }

    /// Whether [`MappoTrainer::resume`] found no checkpoint and restarted the run from step 0.
    pub fn restarted(&self) -> bool {
        self.restarted
    }

    pub fn run_dir(&self) -> &Path {
        self.run.root()
    }

    pub fn config(&self) -> &TrainConfig {
        &self.cfg
    }

    pub fn learner(&self) -> &MappoLearner {
        &self.learner
    }

    /// One step of every environment, recorded in the storage. Returns the episodes ended.
    fn collect_step(&mut self) -> Result<u64, LearnError> {
        let (n, od, sd) = (
            self.env.n_agents(),
            self.env.obs_dim(),
            self.env.state_dim(),
        );
        let rows = self.acting.mask_next.len();
        let obs = self.env.obs().to_vec();
        let avail = self.env.avail().to_vec();
        let mut cin = Vec::new();
        self.learner.critic_inputs(&obs, self.env.state(), &mut cin);
        let (actor_before, critic_before) = (self.acting.actor.clone(), self.acting.critic.clone());
        let logits = self
            .learner
            .act_logits(&obs, &mut self.acting.actor, &mut self.scratch)?;
        let (mut actions, mut logp) = (Vec::new(), Vec::new());
        sample_actions(&logits, &avail, &mut self.rng, &mut actions, &mut logp)?;
        let values = self
            .learner
            .values(&cin, &mut self.acting.critic, &mut self.scratch)?;
        self.storage.push_step(&StepRecord {
            actor_in: &obs,
            critic_in: &cin,
            avail: &avail,
            actions: &actions,
            logp: &logp,
            values: &values,
            masks: &self.acting.mask_next,
            actor_state: &actor_before,
            critic_state: &critic_before,
        });
        let joint: Vec<u8> = actions.iter().map(|&a| a as u8).collect();
        self.env
            .step(&joint)
            .map_err(|e| LearnError::Env(e.to_string()))?;
        self.action_log.extend_from_slice(&joint);
        let mut rewards = vec![0.0; rows];
        let mut ends = vec![StepEnd::Continue; rows];
        let mut finals = vec![0.0; rows];
        let mut ended = 0;
        for k in 0..self.env.n_envs() {
            let (term, trunc) = (self.env.terminated()[k], self.env.truncated()[k]);
            rewards[k * n..(k + 1) * n].fill(self.env.reward()[k]);
            self.acting.mask_next[k * n..(k + 1) * n].fill(if term || trunc { 0.0 } else { 1.0 });
            if !(term || trunc) {
                continue;
            }
            ended += 1;
            if term {
                ends[k * n..(k + 1) * n].fill(StepEnd::Terminated);
            } else {
                // The critic's value of the final observation, from the state it carries.
                ends[k * n..(k + 1) * n].fill(StepEnd::Truncated);
                let o = self.env.final_obs()[k * n * od..(k + 1) * n * od].to_vec();
                let s = &self.env.final_state()[k * sd..(k + 1) * sd];
                let mut fin_in = Vec::new();
                self.learner.critic_inputs(&o, s, &mut fin_in);
                let hd = self.learner.critic.hidden;
                let slice = |v: &Vec<f32>| {
                    if v.is_empty() {
                        Vec::new()
                    } else {
                        v[k * n * hd..(k + 1) * n * hd].to_vec()
                    }
                };
                let mut st = AgentState {
                    rows: n,
                    h: slice(&self.acting.critic.h),
                    c: slice(&self.acting.critic.c),
                };
                let v = self.learner.values(&fin_in, &mut st, &mut self.scratch)?;
                finals[k * n..(k + 1) * n].copy_from_slice(&v);
            }
            self.acting.actor.reset_rows(k * n, n);
            self.acting.critic.reset_rows(k * n, n);
        }
        self.storage.push_outcome(&rewards, &ends, &finals);
        self.env.drain_episodes();
        Ok(ended)
    }

    /// The PPO update on the full storage, then a fresh storage.
    fn update(&mut self) -> Result<(), LearnError> {
        let mut cin = Vec::new();
        self.learner
            .critic_inputs(self.env.obs(), self.env.state(), &mut cin);
        let mut st = self.acting.critic.clone();
        let last = self.learner.values(&cin, &mut st, &mut self.scratch)?;
        self.storage.push_last_values(&last);
        let s = self.learner.update(&self.storage, &mut self.rng)?;
        self.storage.clear();
        self.last_loss = s.policy_loss + s.value_loss;
        self.state.loss_sum += self.last_loss as f64;
        self.state.loss_count += 1;
        self.state.updates = self.learner.updates;
        Ok(())
    }

    /// Trains until `total_steps` or until `stop` is raised (honoured at a rollout boundary);
    /// saves the `last` checkpoint and the summary either way.
    pub fn run(
        &mut self,
        stop: &AtomicBool,
        on_event: &mut dyn FnMut(Event<'_>),
    ) -> Result<Summary, LearnError> {
        let session = Instant::now();
        let wall0 = self.state.wall_s;
        let wall = |s: &Instant| wall0 + s.elapsed().as_secs_f64();
        let n_envs = self.cfg.n_envs as u64;
        let mut progress = Progress {
            total_steps: self.cfg.total_steps,
            loss: self.last_loss,
            last_success: self.state.last().map(|r| r.eval_success_rate),
            ..Progress::default()
        };
        let mut finished = true;
        let mut rollout_start = self.state.env_steps;
        while self.state.env_steps < self.cfg.total_steps {
            if self.storage.len == 0 && stop.load(Ordering::Relaxed) {
                finished = false;
                break;
            }
            let before = self.state.env_steps;
            let t = Instant::now();
            self.state.episodes += self.collect_step()?;
            self.state.env_steps += n_envs;
            self.state.time_rollout_s += t.elapsed().as_secs_f64();

            let k = self.cfg.eval_interval;
            if self.state.env_steps / k > before / k {
                let r = self.evaluator.run(&self.learner)?;
                self.state.time_eval_s += r.wall_s;
                self.record_eval(&r, wall(&session), &mut progress, on_event)?;
            }
            if self.storage.is_full() {
                let t = Instant::now();
                self.update()?;
                self.state.time_update_s += t.elapsed().as_secs_f64();
                // The storage is empty only here, so `last` is saved at rollout boundaries:
                // every checkpoint_interval, and at the first boundary after the first
                // evaluation, so that a run killed early is resumable.
                let first = self.state.last_row.is_some()
                    && !crate::checkpoint::exists(&self.run.checkpoint_dir("last"));
                if rundir::last_checkpoint_due(
                    rollout_start,
                    self.state.env_steps,
                    self.cfg.checkpoint_interval,
                    self.cfg.total_steps,
                    first,
                ) {
                    self.save_last(wall(&session))?;
                    on_event(Event::Checkpoint(&self.run.checkpoint_dir("last")));
                }
                rollout_start = self.state.env_steps;
            }
            progress.env_steps = self.state.env_steps;
            progress.episodes = self.state.episodes;
            progress.updates = self.state.updates;
            progress.loss = self.last_loss;
            on_event(Event::Step(&progress));
        }
        // A total that is not a multiple of eval_interval still ends with an evaluation.
        let evaluated_here = self
            .state
            .last()
            .is_some_and(|r| r.env_steps == self.state.env_steps);
        if finished && !evaluated_here {
            let r = self.evaluator.run(&self.learner)?;
            self.state.time_eval_s += r.wall_s;
            self.record_eval(&r, wall(&session), &mut progress, on_event)?;
        }
        self.save_last(wall(&session))?;
        on_event(Event::Checkpoint(&self.run.checkpoint_dir("last")));
        let summary = crate::trainer::summary(&self.cfg, &self.state, finished);
        self.run.write_summary(&summary)?;
        Ok(summary)
    }

    /// Appends the metrics row of an evaluation and keeps the best checkpoint.
    fn record_eval(
        &mut self,
        r: &EvalResult,
        wall_s: f64,
        progress: &mut Progress,
        on_event: &mut dyn FnMut(Event<'_>),
    ) -> Result<(), LearnError> {
        // No ε-greedy exploration: the policy itself is stochastic (ε column 0).
        let row = crate::trainer::metrics_row(&mut self.state, r, 0.0, wall_s);
        self.run.append_metrics(&row)?;
        self.state.last_row = Some(row.to_csv());
        progress.last_success = Some(row.eval_success_rate);
        let better = self.state.best().is_none_or(|b| {
            (row.eval_success_rate, row.eval_return_mean)
                > (b.eval_success_rate, b.eval_return_mean)
        });
        if better {
            self.state.best_row = Some(row.to_csv());
            self.state.wall_s = wall_s;
            self.state.rng = RngState::of(&self.rng);
            ck::save_weights(
                &self.run.checkpoint_dir("best"),
                &self.cfg,
                &self.learner,
                &self.state,
            )?;
        }
        on_event(Event::Eval(&row));
        Ok(())
    }

    fn save_last(&mut self, wall_s: f64) -> Result<(), LearnError> {
        self.state.wall_s = wall_s;
        self.state.rng = RngState::of(&self.rng);
        ck::save_full(
            &self.run.checkpoint_dir("last"),
            &self.cfg,
            &self.learner,
            &self.state,
            &self.acting,
            &self.action_log,
        )
    }
}
