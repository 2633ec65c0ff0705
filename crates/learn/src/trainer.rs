//! The training loop: the whole data flow of a run in one place,
//!
//! ```text
//! loop:  rollout.step (one network call, n_envs transitions)  →  finished episodes → replay
//!        every 1/updates_per_episode episodes: replay.sample_groups → learner.update_groups
//!        every eval_interval env steps: evaluator.run → metrics.csv row (+ best checkpoint)
//!        at the first evaluation, every checkpoint_interval env steps, on stop and at the
//!        end: last checkpoint
//! end:   an evaluation at total_steps when the last one was earlier
//! ```
//!
//! A run is created in a fresh run directory or resumed from one; a resumed run continues
//! exactly where its `last` checkpoint stood (same metrics rows apart from wall times), and a
//! run directory without a checkpoint yet restarts from step 0 with its `config.toml`. Every
//! network, environment and suite is built (and the memory estimate checked) before a file is
//! written, so a config that cannot run leaves nothing behind.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use pgl_env::EnvConfig;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::checkpoint::{self, RngState, TrainState};
use crate::config::TrainConfig;
use crate::error::LearnError;
use crate::evaluate::{EvalResult, Evaluator};
use crate::q_learner::{NetDims, QLearner};
use crate::replay::ReplayBuffer;
use crate::rollout::Rollout;
use crate::rundir::{self, MetricsRow, RunDir, Summary};
use crate::runlock::RunLock;

/// Something the loop reports to its caller (the CLI's progress bar or log lines).
#[derive(Debug)]
pub enum Event<'a> {
    /// After every rollout step.
    Step(&'a Progress),
    /// After every evaluation, with its row.
    Eval(&'a MetricsRow),
    /// After a `last` checkpoint was written.
    Checkpoint(&'a Path),
}

/// Counters for progress displays.
#[derive(Clone, Debug, Default)]
pub struct Progress {
    pub env_steps: u64,
    pub total_steps: u64,
    pub episodes: u64,
    pub updates: u64,
    pub epsilon: f32,
    /// Loss of the latest update (NaN before the first).
    pub loss: f32,
    /// Success rate of the latest evaluation.
    pub last_success: Option<f64>,
}

/// A training run in progress.
#[derive(Debug)]
pub struct Trainer {
    cfg: TrainConfig,
    learner: QLearner,
    replay: ReplayBuffer,
    rollout: Rollout,
    evaluator: Evaluator,
    rng: ChaCha8Rng,
    state: TrainState,
    run: RunDir,
    last_loss: f32,
    restarted: bool,
}

/// The seed of the exploration / replay-sampling stream, apart from the network's and the maps'.
fn rng_for(seed: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(1);
    r
}

impl Trainer {
    /// Builds networks, environments and the evaluation suite for `cfg`, then opens the run
    /// directory with `open` (so a failure to build writes nothing).
    /// With `warm`, a configured `init_weights` is applied before the directory is opened (a
    /// resumed run loads its own checkpoint instead).
    fn build(
        cfg: &TrainConfig,
        warm: bool,
        open: impl FnOnce() -> Result<RunDir, LearnError>,
    ) -> Result<Self, LearnError> {
        cfg.validate()?;
        crate::memory::check(cfg)?;
        let env_cfg: EnvConfig = cfg.env_config();
        let suite = Evaluator::suite_for(&env_cfg, cfg.grid, cfg.eval_seed, cfg.eval_count);
        let evaluator = Evaluator::from_suite(&env_cfg, &suite)?;
        let (n_agents, obs_dim, state_dim) = evaluator.dims();
        let dims = NetDims {
            n_agents,
            obs_dim,
            state_dim,
        };
        let mut learner = QLearner::new(cfg.algo.spec(), dims, cfg, cfg.seed)?;
        let init = match (&cfg.init_weights, warm) {
            (Some(dir), true) => Some(crate::init::warm_start(dir, &mut learner)?),
            _ => None,
        };
        let rollout = Rollout::new(&env_cfg, cfg.n_envs, cfg.seed, &learner)?;
        let replay = ReplayBuffer::new(cfg.buffer_episodes, rollout.shape());
        let rng = rng_for(cfg.seed);
        let state = TrainState::fresh(&cfg.algo.to_string(), &rng);
        let run = open()?;
        if let Some(init) = &init {
            let json = serde_json::to_vec_pretty(init).expect("the record serialises");
            rundir::write_atomic(&run.root().join("init.json"), &json)?;
        }
        Ok(Self {
            cfg: cfg.clone(),
            learner,
            replay,
            rollout,
            evaluator,
            rng,
            state,
            run,
            last_loss: f32::NAN,
            restarted: false,
        })
    }

    /// A new run in the fresh directory `root`.
    pub fn create(cfg: &TrainConfig, root: &Path) -> Result<Self, LearnError> {
        cfg.validate()?;
        RunDir::check_fresh(root)?;
        Self::build(cfg, true, || RunDir::create(root, cfg))
    }

    /// Continues the run in `root` from its `last` checkpoint, or restarts it from step 0 with
    /// its `config.toml` when it has none yet (a run stopped before its first checkpoint).
    pub fn resume(root: &Path) -> Result<Self, LearnError> {
        let config = root.join("config.toml");
        if !config.is_file() {
            return Err(LearnError::Checkpoint(format!(
                "{} holds no run (no config.toml)",
                root.display()
            )));
        }
        let lock = RunLock::acquire(root)?;
        let ck = root.join("checkpoints").join("last");
        if !checkpoint::exists(&ck) {
            let cfg = TrainConfig::from_run_file(&config)?;
            let mut me = Self::build(&cfg, true, || {
                rundir::discard_progress(root)?;
                RunDir::reopen(lock, root, 0)
            })?;
            me.restarted = true;
            return Ok(me);
        }
        let cfg = checkpoint::load_config(&ck)?;
        let restored = checkpoint::load_full(&ck)?;
        let steps = restored.state.env_steps;
        let mut me = Self::build(&cfg, false, || RunDir::reopen(lock, root, steps))?;
        checkpoint::load_weights(&ck, &mut me.learner)?;
        if restored.replay.shape() != me.rollout.shape() {
            return Err(LearnError::Checkpoint(
                "replay buffer shape differs from the environment's".into(),
            ));
        }
        me.rollout.replay_log(&restored.action_log)?;
        if restored.acting.rows != me.rollout.acting.rows
            || restored.acting.h.len() != me.rollout.acting.h.len()
            || restored.acting.c.len() != me.rollout.acting.c.len()
        {
            return Err(LearnError::Checkpoint(
                "acting state does not fit the network".into(),
            ));
        }
        me.rollout.acting = restored.acting;
        me.replay = restored.replay;
        me.rng = restored.state.rng.restore()?;
        me.learner.updates = restored.state.updates;
        me.state = restored.state;
        Ok(me)
    }

    /// Whether [`Trainer::resume`] found no checkpoint and restarted the run from step 0.
    pub fn restarted(&self) -> bool {
        self.restarted
    }

    pub fn run_dir(&self) -> &Path {
        self.run.root()
    }

    pub fn config(&self) -> &TrainConfig {
        &self.cfg
    }

    pub fn learner(&self) -> &QLearner {
        &self.learner
    }

    /// Trains until `total_steps` or until `stop` is raised; saves the `last` checkpoint and the
    /// summary either way.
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
        while self.state.env_steps < self.cfg.total_steps {
            if stop.load(Ordering::Relaxed) {
                finished = false;
                break;
            }
            let before = self.state.env_steps;
            let eps = self.cfg.epsilon_at(before);

            let t = Instant::now();
            let out = self.rollout.step(&self.learner, eps, &mut self.rng)?;
            self.state.time_rollout_s += t.elapsed().as_secs_f64();
            self.state.env_steps += n_envs;

            let t = Instant::now();
            for ep in out.episodes {
                self.replay.push(ep)?;
                self.state.episodes += 1;
                self.state.update_credit += self.cfg.updates_per_episode;
                self.run_owed_updates()?;
            }
            self.top_up_credit();
            self.run_owed_updates()?;
            self.state.time_update_s += t.elapsed().as_secs_f64();

            let k = self.cfg.eval_interval;
            let first_eval = self.state.last_row.is_none();
            let evaluated = self.state.env_steps / k > before / k;
            if evaluated {
                let row = self.evaluate(eps, wall(&session))?;
                progress.last_success = Some(row.eval_success_rate);
                on_event(Event::Eval(&row));
            }
            if rundir::last_checkpoint_due(
                before,
                self.state.env_steps,
                self.cfg.checkpoint_interval,
                self.cfg.total_steps,
                evaluated && first_eval,
            ) {
                self.save_last(wall(&session))?;
                on_event(Event::Checkpoint(&self.run.checkpoint_dir("last")));
            }
            progress.env_steps = self.state.env_steps;
            progress.episodes = self.state.episodes;
            progress.updates = self.state.updates;
            progress.epsilon = eps;
            progress.loss = self.last_loss;
            on_event(Event::Step(&progress));
        }
        // A total that is not a multiple of eval_interval still ends with an evaluation.
        let evaluated_here = self
            .state
            .last()
            .is_some_and(|r| r.env_steps == self.state.env_steps);
        if finished && !evaluated_here {
            let eps = self.cfg.epsilon_at(self.state.env_steps);
            let row = self.evaluate(eps, wall(&session))?;
            on_event(Event::Eval(&row));
        }
        self.save_last(wall(&session))?;
        on_event(Event::Checkpoint(&self.run.checkpoint_dir("last")));
        let summary = summary(&self.cfg, &self.state, finished);
        self.run.write_summary(&summary)?;
        Ok(summary)
    }

    /// Raises the credit so that at least `min_updates_per_step × env_steps` updates are owed
    /// in total: the excess over what finished episodes owe only ever grows, by what it grew.
    fn top_up_credit(&mut self) {
        let floor = self.cfg.min_updates_per_step * self.state.env_steps as f64;
        let excess = floor - self.cfg.updates_per_episode * self.state.episodes as f64;
        if excess > self.state.update_topup {
            self.state.update_credit += excess - self.state.update_topup;
            self.state.update_topup = excess;
        }
    }

    /// Makes every whole update owed by the credit. Updates owed before the buffer holds
    /// `learn_start_episodes` are dropped (PyMARL waits for `batch_size` episodes the same way);
    /// until it holds a whole batch, the batch is every episode held.
    fn run_owed_updates(&mut self) -> Result<(), LearnError> {
        while self.state.update_credit >= 1.0 {
            self.state.update_credit -= 1.0;
            let held = self.replay.len();
            if held < self.cfg.learn_start_episodes.min(self.cfg.batch_episodes) {
                continue;
            }
            if let Some(groups) = self.replay.sample_groups(
                self.cfg.batch_episodes.min(held),
                self.cfg.update_group_episodes,
                &mut self.rng,
            ) {
                let lr = self.cfg.lr_at(self.state.env_steps);
                let s = self.learner.update_groups(&groups, lr)?;
                self.last_loss = s.loss;
                self.state.loss_sum += s.loss as f64;
                self.state.loss_count += 1;
                self.state.updates += 1;
            }
        }
        Ok(())
    }

    /// Runs the evaluation suite, appends its row and saves `best` when it is the best so far.
    fn evaluate(&mut self, eps: f32, wall_s: f64) -> Result<MetricsRow, LearnError> {
        let r = self.evaluator.run(&self.learner)?;
        self.state.time_eval_s += r.wall_s;
        let row = self.metrics_row(&r, eps, wall_s);
        self.run.append_metrics(&row)?;
        self.state.last_row = Some(row.to_csv());
        let better = match self.state.best() {
            None => true,
            Some(b) => {
                (row.eval_success_rate, row.eval_return_mean)
                    > (b.eval_success_rate, b.eval_return_mean)
            }
        };
        if better {
            self.state.best_row = Some(row.to_csv());
            self.state.wall_s = wall_s;
            self.state.rng = RngState::of(&self.rng);
            checkpoint::save_weights(
                &self.run.checkpoint_dir("best"),
                &self.cfg,
                &self.learner,
                &self.state,
            )?;
        }
        Ok(row)
    }

    fn metrics_row(&mut self, r: &EvalResult, epsilon: f32, wall_s: f64) -> MetricsRow {
        metrics_row(&mut self.state, r, epsilon, wall_s)
    }

    fn save_last(&mut self, wall_s: f64) -> Result<(), LearnError> {
        self.state.wall_s = wall_s;
        self.state.rng = RngState::of(&self.rng);
        checkpoint::save_full(
            &self.run.checkpoint_dir("last"),
            &self.cfg,
            &self.learner,
            &self.state,
            &self.replay,
            &self.rollout.acting,
            &self.rollout.action_log,
        )
    }
}

/// The metrics row of evaluation `r` at `state`'s counters; takes the mean loss since the
/// previous row (NaN when no update was made) and starts a new mean. Shared by every loop.
pub(crate) fn metrics_row(
    state: &mut TrainState,
    r: &EvalResult,
    epsilon: f32,
    wall_s: f64,
) -> MetricsRow {
    let loss = if state.loss_count > 0 {
        (state.loss_sum / state.loss_count as f64) as f32
    } else {
        f32::NAN
    };
    state.loss_sum = 0.0;
    state.loss_count = 0;
    MetricsRow {
        env_steps: state.env_steps,
        episodes: state.episodes,
        updates: state.updates,
        wall_s,
        epsilon,
        loss,
        eval_return_mean: r.return_mean,
        eval_return_std: r.return_std,
        eval_success_rate: r.success_rate,
        eval_collision_rate: r.collision_rate,
        eval_timeout_rate: r.timeout_rate,
        eval_path_len_mean: r.path_len_mean,
        eval_path_len_max: r.path_len_max,
        eval_wall_s: r.wall_s,
    }
}

/// The run's `summary.json` at `state`. Shared by every loop.
pub(crate) fn summary(cfg: &TrainConfig, state: &TrainState, finished: bool) -> Summary {
    Summary {
        algo: cfg.algo.to_string(),
        grid: cfg.grid,
        seed: cfg.seed,
        env_steps: state.env_steps,
        episodes: state.episodes,
        updates: state.updates,
        wall_s: state.wall_s,
        finished,
        last_eval: state.last(),
        best_eval: state.best(),
        time_rollout_s: state.time_rollout_s,
        time_update_s: state.time_update_s,
        time_eval_s: state.time_eval_s,
    }
}
