//! The typed training configuration: every hyperparameter of a run, declared once with its
//! default and where that default comes from. Experiment TOML files (`experiments/*.toml`) and
//! command-line flags only override fields of this struct; nothing else holds a number that a
//! run depends on. The resolved config is written into every run directory (`config.toml`).

use crate::algo::Algo;
use crate::mappo::MappoConfig;
use pgl_env::{Dims, EnvConfig};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Errors from loading or validating a [`TrainConfig`].
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    // The cause is part of the message and not also returned by `source()`, so a chained
    // report (`anyhow`'s `{:#}`) prints it once.
    #[error("cannot read config {path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("invalid TOML in {origin}: {error}")]
    Parse {
        origin: String,
        error: toml::de::Error,
    },
    #[error("invalid config value `{field}`: {reason}")]
    Invalid { field: &'static str, reason: String },
    /// A field of the environment configuration, named by its path (`env.…`).
    #[error("invalid config value `{field}`: {reason}")]
    InvalidEnv { field: String, reason: String },
}

/// Reads a config file's text.
/// Fields added to the run configuration after its first release, with the commit up to
/// which runs were made without them and the value that reproduces those runs. A run file
/// lacking one of these keys was written by such a build ([`TrainConfig::from_run_file`]).
pub const RUN_FILE_LEGACY: &[(&[&str], &str)] = &[
    // Up to 2923d9b: the first update once the buffer held one whole batch (PyMARL's rule),
    // no update floor.
    (
        &["learn_start_episodes"],
        "the file's batch_episodes (128 by default)",
    ),
    (&["min_updates_per_step"], "0"),
    // Up to 23a846f: re-planning by A*.
    (&["env", "prior", "replan_by"], "\"astar\""),
];

/// Inserts [`RUN_FILE_LEGACY`]'s values for the keys `doc` lacks.
fn fill_legacy(doc: &mut toml::Table) {
    use toml::Value;
    let batch = doc
        .get("batch_episodes")
        .cloned()
        .unwrap_or(Value::Integer(TrainConfig::default().batch_episodes as i64));
    doc.entry("learn_start_episodes").or_insert(batch);
    doc.entry("min_updates_per_step")
        .or_insert(Value::Float(0.0));
    let env = doc
        .entry("env")
        .or_insert_with(|| Value::Table(Default::default()));
    if let Some(env) = env.as_table_mut() {
        let prior = env
            .entry("prior")
            .or_insert_with(|| Value::Table(Default::default()));
        if let Some(prior) = prior.as_table_mut() {
            prior
                .entry("replan_by")
                .or_insert(Value::String("astar".into()));
        }
    }
}

fn read(path: &Path) -> Result<String, ConfigError> {
    std::fs::read_to_string(path).map_err(|error| ConfigError::Io {
        path: path.to_path_buf(),
        error,
    })
}

/// Every knob of a training run. `TrainConfig::default()` is the paper's setup: PGL-QMIX on the
/// 20³ grid with the Table 1 hyperparameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Which member of the family to train. Default: the paper's method.
    pub algo: Algo,
    /// Side of the cubic voxel grid (the paper evaluates 20, 30 and 40).
    pub grid: usize,
    /// Master seed of the run: network initialisation, exploration, replay sampling and the
    /// training-map stream derive from it.
    pub seed: u64,
    /// Table 1: total training steps, counted in environment transitions (one per parallel
    /// environment per step).
    pub total_steps: u64,
    /// Table 1: discount factor γ.
    pub gamma: f32,
    /// Table 1: replay buffer size, counted in whole episodes (the PyMARL convention).
    pub buffer_episodes: usize,
    /// Table 1: batch size, counted in whole episodes.
    pub batch_episodes: usize,
    /// Episodes the buffer must hold before the first update (ours; values above
    /// `batch_episodes` act as `batch_episodes`). Until it holds `batch_episodes`, an update
    /// samples every episode it holds, so the batch grows to Table 1's size instead of the
    /// learner waiting for it. `learn_start_episodes = batch_episodes` is PyMARL's rule (no
    /// update before one full batch), which spends about 25,000 environment steps of ε ≈ 1
    /// timeouts on 20³ before the first update (docs/LEARN.md, "Learning early").
    pub learn_start_episodes: usize,
    /// Discount γ_F of the reward's shaping term F = γ_F Φ(s') − Φ(s) (ours; default 1.0).
    /// Set it equal to `gamma` (0.99) for the strictly policy-invariant form. With the learner's γ the shaping is potential-based and changes no
    /// action gap: the advantage of flying on over waiting a step stays about (1 − γ) times the
    /// value of the bonuses ahead (≈ 0.2 at γ = 0.99), far below the error of a Q network whose
    /// values are ~100. `1.0` makes F the plain progress Φ(s') − Φ(s): waiting earns nothing,
    /// each voxel of progress pays ≈ 1 now, and Σ_t F still telescopes to Φ(s_T) − Φ(s_0)
    /// undiscounted, so a run's reported (undiscounted) return ranks policies as their
    /// success does; with the learner's γ a UAV hovering for 200 steps collects
    /// 200·(1 − γ)·Σ_i d_i ≈ 2·Σ_i d_i, more than a successful flight's Σ_i d_i (docs/LEARN.md,
    /// "What made it learn").
    pub shaping_gamma: f32,
    /// ε-greedy start value (PyMARL default 1.0).
    pub epsilon_start: f32,
    /// Table 1: minimum exploration rate.
    pub epsilon_min: f32,
    /// Environment steps over which ε decays linearly from `epsilon_start` to `epsilon_min`
    /// (not in the paper; PyMARL anneals over 50,000 steps).
    pub epsilon_anneal_steps: u64,
    /// Table 1: initial learning rate of Adam.
    pub lr: f32,
    /// Learning rate at `total_steps`, reached by linear decay from `lr` (the paper says only
    /// "initial"; the decay is ours). Equal to `lr` for a constant rate. Unset: a tenth of `lr`
    /// (see [`TrainConfig::lr_end`]; 5e-5 for the default 5e-4).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lr_final: Option<f32>,
    /// Global-norm gradient clip (PyMARL's `grad_norm_clip` 10).
    pub grad_clip: f32,
    /// Soft target update rate per learner update: θ⁻ ← τθ + (1−τ)θ⁻ (the paper says "soft
    /// updates" without a rate). 0.005 tracks about as fast as PyMARL's hard copy every 200
    /// updates; 0.02 made the Q-values of a single-UAV 6³ task diverge (docs/LEARN.md).
    pub tau: f32,
    /// Environments stepped in parallel by the rollout, each with one network call per step for
    /// all agents of all environments.
    pub n_envs: usize,
    /// Episodes per sub-batch of an update (ours; 0 = one padded batch). The sampled batch is
    /// sorted by episode length and cut into groups of this many episodes, each padded only to
    /// its own longest episode ([`crate::replay::ReplayBuffer::sample_groups`]); the update is
    /// the same as on the whole batch padded to its longest episode (tested), but the padding
    /// is not computed. One 200-step timeout in a batch of 50-step episodes otherwise makes the
    /// whole batch 200 steps long (docs/perf/learn.md).
    pub update_group_episodes: usize,
    /// Learner updates per collected episode (fractional values accumulate: 0.25 = one update
    /// every four finished episodes).
    pub updates_per_episode: f64,
    /// The least number of learner updates per environment step (ours; 0 = none). Updates are
    /// owed per finished episode; while episodes are long (the 200-step timeouts of an early,
    /// exploring policy), that rate is low, so the learner is owed at least
    /// `min_updates_per_step × env_steps` updates in total. The default 0.005 is below the
    /// per-step rate `updates_per_episode` gives once the UAVs fly their routes (≈ 0.007 with
    /// 35-step episodes on 20³), so it only matters early (docs/LEARN.md, "Learning early").
    pub min_updates_per_step: f64,
    /// The paper's protocol: evaluate every this many environment steps.
    pub eval_interval: u64,
    /// The paper's protocol: evaluation on this many fixed maps, greedy, all batched.
    pub eval_count: usize,
    /// Seed of the fixed evaluation suite (its stream is disjoint from the training maps). 7 is
    /// also the default of `pglqmix suite export`, so the exported default suite is this one.
    pub eval_seed: u64,
    /// Table 1: LSTM hidden units (the prior LSTM of the agent and the mixing LSTM).
    pub lstm_hidden: usize,
    /// Table 1: width of every fully connected layer.
    pub fc_hidden: usize,
    /// Hidden size of the GRU agent of QMIX and VDN (PyMARL `rnn_hidden_dim` 64).
    pub gru_hidden: usize,
    /// QMIX mixing embedding (PyMARL `mixing_embed_dim` 32).
    pub qmix_embed: usize,
    /// QMIX hypernetwork hidden width (PyMARL `hypernet_embed` 64, two layers).
    pub hypernet_hidden: usize,
    /// Save the `last` checkpoint every this many environment steps (and always at the end).
    pub checkpoint_interval: u64,
    /// The environment (map, scenario, perception, collision rules, prior, reward). Table 1's
    /// max episode length (200) lives here as `env.max_steps`. Three fields are decided by the
    /// run, not by this table, see [`TrainConfig::env_config`]: the map size (`grid`), whether the
    /// prior is on (`algo`), and the shaping discount (`gamma`).
    pub env: EnvConfig,
    /// MAPPO's hyperparameters (used only by `algo = "mappo"`; defaults and sources in
    /// `crate::mappo::config`).
    pub mappo: MappoConfig,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            algo: Algo::PglQmix,
            grid: 20,
            seed: 1,
            total_steps: 150_000,
            gamma: 0.99,
            buffer_episodes: 10_000,
            batch_episodes: 128,
            learn_start_episodes: 16,
            shaping_gamma: 1.0,
            epsilon_start: 1.0,
            epsilon_min: 0.01,
            epsilon_anneal_steps: 50_000,
            lr: 5e-4,
            lr_final: None,
            grad_clip: 10.0,
            tau: 0.005,
            n_envs: 8,
            update_group_episodes: 16,
            updates_per_episode: 0.25,
            min_updates_per_step: 0.005,
            eval_interval: 200,
            eval_count: 128,
            eval_seed: 7,
            lstm_hidden: 128,
            fc_hidden: 128,
            gru_hidden: 64,
            qmix_embed: 32,
            hypernet_hidden: 64,
            checkpoint_interval: 10_000,
            env: EnvConfig::default(),
            mappo: MappoConfig::default(),
        }
        .resolved()
    }
}

/// Command-line values that override fields of an experiment: `pglqmix train --algo --grid
/// --seed --steps`, and each run of a sweep. `None` keeps the experiment's (or the default)
/// value.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RunOverrides {
    /// `algo`.
    pub algo: Option<Algo>,
    /// `grid`.
    pub grid: Option<usize>,
    /// `seed`.
    pub seed: Option<u64>,
    /// `total_steps`.
    pub total_steps: Option<u64>,
    /// `eval_interval`.
    pub eval_interval: Option<u64>,
}

impl TrainConfig {
    /// Defaults ← the experiment file `config` (when given) ← `overrides`, resolved and
    /// validated: the configuration `pglqmix train` runs with.
    pub fn load_with(config: Option<&Path>, overrides: &RunOverrides) -> Result<Self, ConfigError> {
        let mut cfg = match config {
            Some(p) => Self::from_file(p)?,
            None => Self::default(),
        };
        if let Some(a) = overrides.algo {
            cfg.algo = a;
        }
        if let Some(g) = overrides.grid {
            cfg.grid = g;
        }
        if let Some(s) = overrides.seed {
            cfg.seed = s;
        }
        if let Some(s) = overrides.total_steps {
            cfg.total_steps = s;
        }
        if let Some(k) = overrides.eval_interval {
            cfg.eval_interval = k;
        }
        let cfg = cfg.resolved();
        cfg.validate()?;
        Ok(cfg)
    }
}

impl TrainConfig {
    /// Parses a TOML document that overrides fields of the defaults; unknown keys are errors,
    /// and so is an `env` setting that the run decides itself (map size, prior, shaping
    /// discount) unless it equals what the run sets. `origin` names the source in error
    /// messages.
    ///
    /// MAPPO's prior switch is `mappo.prior`; a document that sets `env.prior.enabled` but not
    /// `mappo.prior` sets it too, so `env.prior.enabled = true` gives MAPPO the prior (the
    /// Q-learners' prior stays decided by their `algo`).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let mut cfg = Self::parse(text, origin)?;
        let doc: toml::Table = toml::from_str(text).map_err(|error| ConfigError::Parse {
            origin: origin.to_string(),
            error,
        })?;
        let given = |path: &[&str]| {
            let mut v = doc.get(path[0])?;
            for k in &path[1..] {
                v = v.get(k)?;
            }
            Some(v.clone())
        };
        if given(&["mappo", "prior"]).is_none() {
            if let Some(on) = given(&["env", "prior", "enabled"]).and_then(|v| v.as_bool()) {
                cfg.mappo.prior = on;
            }
        }
        cfg.check_overrides(&doc)?;
        let cfg = cfg.resolved();
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads and validates a TOML experiment file.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        Self::from_toml_str(&read(path)?, &path.display().to_string())
    }

    /// Reads the `config.toml` a run or checkpoint directory holds. Files written before the
    /// overridden `env` fields were resolved on save carry stale values there (e.g. a 20³
    /// `env.world.map.dims` beside `grid = 30`); the run always overrode them, so they are
    /// ignored here instead of rejected. A field added after the file was written takes the
    /// value that reproduces the run ([`RUN_FILE_LEGACY`]), not today's default, so `--resume`
    /// and `eval` of an old run give its own numbers.
    pub fn from_run_file(path: &Path) -> Result<Self, ConfigError> {
        let origin = path.display().to_string();
        let mut doc: toml::Table =
            toml::from_str(&read(path)?).map_err(|error| ConfigError::Parse {
                origin: origin.clone(),
                error,
            })?;
        fill_legacy(&mut doc);
        let cfg = Self::parse(&doc.to_string(), &origin)?.resolved();
        cfg.validate()?;
        Ok(cfg)
    }

    fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|error| ConfigError::Parse {
            origin: origin.to_string(),
            error,
        })
    }

    /// `self` with `env` holding what the run uses ([`TrainConfig::env_config`]), so that
    /// `config.toml` shows the real map size, prior switch and shaping discount.
    pub fn resolved(mut self) -> Self {
        self.env = self.env_config();
        self
    }

    /// Rejects an `env` setting in `doc` that [`TrainConfig::env_config`] would override with a
    /// different value.
    fn check_overrides(&self, doc: &toml::Table) -> Result<(), ConfigError> {
        let given = |path: &[&str]| {
            let mut v = doc.get(path[0]);
            for key in &path[1..] {
                v = v.and_then(|t| t.get(*key));
            }
            v.is_some()
        };
        let run = self.env_config();
        let conflict =
            |field: &'static str, reason: String| Err(ConfigError::Invalid { field, reason });
        let dims = self.env.world.map.dims;
        if given(&["env", "world", "map", "dims"]) && dims != run.world.map.dims {
            return conflict(
                "env.world.map.dims",
                format!(
                    "{dims} conflicts with grid = {} (the run's map is {}); set only grid",
                    self.grid, run.world.map.dims
                ),
            );
        }
        let prior = self.env.prior.enabled;
        if given(&["env", "prior", "enabled"]) && prior != run.prior.enabled {
            return conflict(
                "env.prior.enabled",
                format!(
                    "{prior} conflicts with algo = \"{}\" (which sets it to {}); set only algo",
                    self.algo, run.prior.enabled
                ),
            );
        }
        let g = self.env.reward.gamma;
        if given(&["env", "reward", "gamma"]) && g != run.reward.gamma {
            return conflict(
                "env.reward.gamma",
                format!(
                    "{g} conflicts with shaping_gamma = {} (which sets it); set only shaping_gamma",
                    self.shaping_gamma
                ),
            );
        }
        Ok(())
    }

    /// The resolved config as TOML (what `config.toml` of a run directory holds). Every number
    /// that came from an `f32` is written in its shortest decimal form (`gamma = 0.99`, not
    /// `0.9900000095367432`); the text reads back to an equal config.
    pub fn to_toml(&self) -> String {
        let me = self.clone().resolved();
        let plain = toml::to_string(&me).expect("TrainConfig always serialises to TOML");
        let mut value = toml::Table::try_from(&me).expect("TrainConfig is a TOML table");
        crate::toml_float::shorten_floats(&mut value);
        let short = toml::to_string(&value).expect("a TOML table serialises");
        // A field of type f64 that happens to hold an f32 value would be shortened too; keep
        // the exact text in that (unseen) case.
        match Self::parse(&short, "") {
            Ok(back) if back == me => short,
            _ => plain,
        }
    }

    /// The learning rate at the end of the schedule: `lr_final`, or a tenth of `lr` (taken in
    /// decimal, so 5e-4 gives exactly the `f32` 5e-5).
    pub fn lr_end(&self) -> f32 {
        self.lr_final
            .unwrap_or_else(|| format!("{}e-1", self.lr).parse().unwrap_or(self.lr / 10.0))
    }

    /// Checks every field's range; the error names the field and shows its value.
    pub fn validate(&self) -> Result<(), ConfigError> {
        fn bad(field: &'static str, reason: impl Into<String>) -> Result<(), ConfigError> {
            Err(ConfigError::Invalid {
                field,
                reason: reason.into(),
            })
        }
        if self.grid < 4 {
            return bad("grid", format!("{} is too small (at least 4)", self.grid));
        }
        if self.total_steps == 0 {
            return bad("total_steps", "0 must be positive");
        }
        if !(0.0..=1.0).contains(&self.shaping_gamma) {
            return bad(
                "shaping_gamma",
                format!("{} is outside [0, 1]", self.shaping_gamma),
            );
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad("gamma", format!("{} is outside [0, 1]", self.gamma));
        }
        if self.batch_episodes == 0 || self.buffer_episodes < self.batch_episodes {
            return bad(
                "batch_episodes",
                format!(
                    "{} must be positive and at most buffer_episodes ({})",
                    self.batch_episodes, self.buffer_episodes
                ),
            );
        }
        if self.learn_start_episodes == 0 {
            return bad("learn_start_episodes", "0 is not allowed (at least 1)");
        }
        let unit = 0.0..=1.0;
        if !unit.contains(&self.epsilon_start) {
            return bad(
                "epsilon_start",
                format!("{} is outside [0, 1]", self.epsilon_start),
            );
        }
        if !unit.contains(&self.epsilon_min) || self.epsilon_min > self.epsilon_start {
            return bad(
                "epsilon_min",
                format!(
                    "{} is outside [0, epsilon_start = {}]",
                    self.epsilon_min, self.epsilon_start
                ),
            );
        }
        if !(self.lr > 0.0 && self.lr.is_finite()) {
            return bad("lr", format!("{} must be a positive number", self.lr));
        }
        let end = self.lr_end();
        if !(end > 0.0 && end <= self.lr) {
            return bad(
                "lr_final",
                format!("{end} is outside (0, lr = {}]", self.lr),
            );
        }
        if self.grad_clip.is_nan() || self.grad_clip <= 0.0 {
            return bad("grad_clip", format!("{} must be positive", self.grad_clip));
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return bad("tau", format!("{} is outside (0, 1]", self.tau));
        }
        if self.n_envs == 0 {
            return bad("n_envs", "0 must be positive");
        }
        if !(self.updates_per_episode >= 0.0 && self.updates_per_episode.is_finite()) {
            return bad(
                "updates_per_episode",
                format!("{} must be a finite number >= 0", self.updates_per_episode),
            );
        }
        if !(self.min_updates_per_step >= 0.0 && self.min_updates_per_step.is_finite()) {
            return bad(
                "min_updates_per_step",
                format!("{} must be a finite number >= 0", self.min_updates_per_step),
            );
        }
        for (field, v) in [
            ("total_steps", self.total_steps),
            ("eval_interval", self.eval_interval),
            ("eval_count", self.eval_count as u64),
            ("lstm_hidden", self.lstm_hidden as u64),
            ("fc_hidden", self.fc_hidden as u64),
            ("gru_hidden", self.gru_hidden as u64),
            ("qmix_embed", self.qmix_embed as u64),
            ("hypernet_hidden", self.hypernet_hidden as u64),
            ("checkpoint_interval", self.checkpoint_interval),
        ] {
            if v == 0 {
                return bad(field, "0 must be positive");
            }
        }
        if let Err((field, reason)) = self.mappo.check() {
            return bad(field, reason);
        }
        self.env_config().validate().map_err(|e| match e {
            pgl_env::EnvError::InvalidConfig { field, reason } => ConfigError::InvalidEnv {
                field: format!("env.{field}"),
                reason,
            },
            pgl_env::EnvError::InvalidDensity(d) => ConfigError::InvalidEnv {
                field: "env.world.map.density".into(),
                reason: format!("{d} must satisfy 0 <= density < 1"),
            },
            e => ConfigError::Invalid {
                field: "env",
                reason: e.to_string(),
            },
        })
    }

    /// The environment configuration of this run: `env` with the map set to the `grid`³ cube,
    /// the prior switched on or off by the algorithm (No-Prior, QMIX and VDN see no prior; MAPPO
    /// sees it when `mappo.prior` is on, by default not), and
    /// the potential-based shaping using the learner's discount (so that shaping leaves the
    /// optimal policy unchanged).
    pub fn env_config(&self) -> EnvConfig {
        let mut env = self.env.clone();
        env.world.map.dims = Dims::cube(self.grid);
        env.prior.enabled = match self.algo {
            Algo::Mappo => self.mappo.prior,
            a => a.spec().prior,
        };
        env.reward.gamma = self.shaping_gamma;
        env
    }

    /// ε at `env_steps` environment transitions: linear from `epsilon_start` to `epsilon_min`
    /// over `epsilon_anneal_steps`, then constant.
    pub fn epsilon_at(&self, env_steps: u64) -> f32 {
        if env_steps >= self.epsilon_anneal_steps {
            return self.epsilon_min;
        }
        let frac = env_steps as f32 / self.epsilon_anneal_steps as f32;
        self.epsilon_start + (self.epsilon_min - self.epsilon_start) * frac
    }

    /// Learning rate at `env_steps`: linear from `lr` to [`TrainConfig::lr_end`] over
    /// `total_steps`.
    pub fn lr_at(&self, env_steps: u64) -> f32 {
        let frac = (env_steps as f64 / self.total_steps as f64).min(1.0) as f32;
        self.lr + (self.lr_end() - self.lr) * frac
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pins the paper's Table 1 (and the protocol of its evaluation section).
    #[test]
    fn defaults_are_table_1() {
        let c = TrainConfig::default();
        assert_eq!(c.algo, Algo::PglQmix);
        assert_eq!(c.grid, 20);
        assert_eq!(c.gamma, 0.99);
        assert_eq!(c.buffer_episodes, 10_000);
        assert_eq!(c.batch_episodes, 128);
        assert_eq!(c.total_steps, 150_000);
        assert_eq!(c.epsilon_min, 0.01);
        assert_eq!(c.lr, 5e-4);
        assert_eq!(c.lstm_hidden, 128);
        assert_eq!(c.fc_hidden, 128);
        assert_eq!(c.eval_interval, 200);
        assert_eq!(c.eval_count, 128);
        assert_eq!(c.grad_clip, 10.0);
        assert_eq!(c.env.max_steps, 200, "Table 1: max episode length");
        assert_eq!(c.env.perception_radius, 3.0);
        assert_eq!(c.env.d_min, 1.0);
        assert_eq!(c.env.world.scenario.n_uavs, 4);
        c.validate().unwrap();
        // Ours, not the paper's: the early-learning schedule (docs/LEARN.md, "Learning early").
        assert_eq!(c.learn_start_episodes, 16);
        assert_eq!(c.min_updates_per_step, 0.005);
        assert_eq!(c.updates_per_episode, 0.25);
    }

    #[test]
    fn toml_overrides_only_named_fields_and_round_trips() {
        let c =
            TrainConfig::from_toml_str("algo = \"qmix\"\ngrid = 30\ntau = 0.05\n", "test").unwrap();
        assert_eq!(c.algo, Algo::Qmix);
        assert_eq!(c.grid, 30);
        assert_eq!(c.tau, 0.05);
        assert_eq!(c.batch_episodes, 128);
        let back = TrainConfig::from_toml_str(&c.to_toml(), "round trip").unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn env_config_follows_grid_algo_and_gamma() {
        let c = TrainConfig::from_toml_str(
            "algo = \"no-prior\"\ngrid = 30\ngamma = 0.95\nshaping_gamma = 0.95\n[env]\nmax_steps = 50\n",
            "t",
        )
        .unwrap();
        let e = c.env_config();
        assert_eq!(e.world.map.dims, Dims::cube(30));
        assert!(!e.prior.enabled);
        assert_eq!(e.reward.gamma, 0.95);
        assert_eq!(e.max_steps, 50);
        assert!(TrainConfig::default().env_config().prior.enabled);
        // The shaping discount is its own field (default 1.0, the plain progress reward).
        let c = TrainConfig::from_toml_str("gamma = 0.95\n", "t").unwrap();
        assert_eq!(c.env_config().reward.gamma, 1.0);
        assert!(TrainConfig::from_toml_str("shaping_gamma = 1.5\n", "t").is_err());
    }

    #[test]
    fn every_experiment_file_loads() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let text = std::fs::read_to_string(&path).unwrap();
                // Sweep files (`pglqmix sweep`, a top-level `[sweep]` table) list runs, not
                // a run's fields.
                let doc: toml::Table = toml::from_str(&text).unwrap();
                if doc.contains_key("sweep") {
                    continue;
                }
                TrainConfig::from_toml_str(&text, &path.display().to_string())
                    .unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
        assert!(n >= 6, "found {n} experiment files in {}", dir.display());
        // The paper's environment really switches our additions off.
        let text = std::fs::read_to_string(dir.join("paper_env_20.toml")).unwrap();
        let e = TrainConfig::from_toml_str(&text, "paper_env_20")
            .unwrap()
            .env_config();
        assert!(!e.mask_blocked_moves && !e.prior.replan_when_lost && !e.prior.move_hint);
        assert!(!e.prior.replan_off_path);
        assert_eq!(e.reward.gamma, 0.99);
    }

    #[test]
    fn unknown_keys_and_bad_values_are_clear_errors() {
        let e = TrainConfig::from_toml_str("gama = 0.9\n", "x.toml").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("x.toml") && msg.contains("gama"), "{msg}");
        let e = TrainConfig::from_toml_str("gamma = 1.5\n", "x.toml").unwrap_err();
        assert!(
            matches!(e, ConfigError::Invalid { field: "gamma", .. }),
            "{e}"
        );
        let e = TrainConfig::from_toml_str("algo = \"ippo\"\n", "x.toml").unwrap_err();
        assert!(matches!(e, ConfigError::Parse { .. }), "{e}");
    }

    /// MAPPO sees no prior by default; `env.prior.enabled = true` (or `mappo.prior`) turns it
    /// on, and the choice survives the config.toml round trip of a run directory.
    #[test]
    fn mappo_prior_is_off_by_default_and_switchable() {
        let c = TrainConfig::from_toml_str("algo = \"mappo\"\n", "t").unwrap();
        assert!(!c.env_config().prior.enabled);
        let back = TrainConfig::from_toml_str(&c.to_toml(), "round trip").unwrap();
        assert!(!back.env_config().prior.enabled);
        let on = "algo = \"mappo\"\n[env.prior]\nenabled = true\n";
        let c = TrainConfig::from_toml_str(on, "t").unwrap();
        assert!(c.mappo.prior && c.env_config().prior.enabled);
        let back = TrainConfig::from_toml_str(&c.to_toml(), "round trip").unwrap();
        assert!(back.env_config().prior.enabled);
        let c =
            TrainConfig::from_toml_str("algo = \"mappo\"\n[mappo]\nprior = true\n", "t").unwrap();
        assert!(c.env_config().prior.enabled);
        // The Q-learners' prior is still their algorithm's.
        let c =
            TrainConfig::from_toml_str("algo = \"qmix\"\n[mappo]\nprior = true\n", "t").unwrap();
        assert!(!c.env_config().prior.enabled);
        let e = TrainConfig::from_toml_str("[mappo]\nrollout_steps = 15\n", "t").unwrap_err();
        assert!(e.to_string().contains("mappo.rollout_steps"), "{e}");
    }

    #[test]
    fn schedules_are_linear_and_clamped() {
        let c = TrainConfig::default();
        assert_eq!(c.epsilon_at(0), 1.0);
        assert!((c.epsilon_at(25_000) - 0.505).abs() < 1e-6);
        assert_eq!(c.epsilon_at(50_000), 0.01);
        assert_eq!(c.epsilon_at(1_000_000), 0.01);
        assert_eq!(c.lr_at(0), 5e-4);
        assert!((c.lr_at(150_000) - 5e-5).abs() < 1e-9);
        assert!((c.lr_at(300_000) - 5e-5).abs() < 1e-9);
    }

    #[test]
    fn a_bad_lr_names_lr_and_its_value_and_lr_final_follows_lr() {
        for (text, value) in [("lr = -0.001\n", "-0.001"), ("lr = nan\n", "NaN")] {
            let e = TrainConfig::from_toml_str(text, "x.toml").unwrap_err();
            assert!(matches!(e, ConfigError::Invalid { field: "lr", .. }), "{e}");
            let msg = e.to_string();
            assert!(msg.contains("`lr`") && msg.contains(value), "{msg}");
        }
        // The schedule's end defaults to a tenth of lr, so a small lr is valid.
        let c = TrainConfig::from_toml_str("lr = 1e-5\n", "x.toml").unwrap();
        assert_eq!(c.lr_end(), 1e-6);
        // The default's end is exactly the f32 5e-5 (the default run's numbers are unchanged).
        assert_eq!(TrainConfig::default().lr_end(), 5e-5);
        assert_eq!(TrainConfig::default().lr_final, None);
        let e = TrainConfig::from_toml_str("lr = 1e-5\nlr_final = 1e-4\n", "x").unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("`lr_final`") && msg.contains("0.0001"),
            "{msg}"
        );
        // A written lr_final round-trips; an unset one stays unset.
        let c = TrainConfig::from_toml_str("lr_final = 5e-4\n", "x").unwrap();
        assert_eq!(TrainConfig::from_toml_str(&c.to_toml(), "x").unwrap(), c);
        assert!(!TrainConfig::default().to_toml().contains("lr_final"));
    }

    #[test]
    fn settings_the_run_overrides_conflict_unless_equal() {
        let e = TrainConfig::from_toml_str(
            "grid = 20\n[env.world.map.dims]\nnx = 30\nny = 30\nnz = 30\n",
            "x.toml",
        )
        .unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("env.world.map.dims")
                && msg.contains("30×30×30")
                && msg.contains("grid = 20"),
            "{msg}"
        );
        TrainConfig::from_toml_str(
            "grid = 30\n[env.world.map.dims]\nnx = 30\nny = 30\nnz = 30\n",
            "x",
        )
        .unwrap();
        let e = TrainConfig::from_toml_str("algo = \"vdn\"\n[env.prior]\nenabled = true\n", "x")
            .unwrap_err();
        assert!(
            e.to_string().contains("env.prior.enabled") && e.to_string().contains("vdn"),
            "{e}"
        );
        let e = TrainConfig::from_toml_str("[env.reward]\ngamma = 0.99\n", "x").unwrap_err();
        assert!(e.to_string().contains("shaping_gamma = 1"), "{e}");
        TrainConfig::from_toml_str("shaping_gamma = 0.99\n[env.reward]\ngamma = 0.99\n", "x")
            .unwrap();
        // A run directory's config.toml from before this check (20³ dims beside grid = 30)
        // still loads as a run file.
        let old = "grid = 30\n[env.world.map.dims]\nnx = 20\nny = 20\nnz = 20\n";
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("config.toml");
        std::fs::write(&p, old).unwrap();
        let c = TrainConfig::from_run_file(&p).unwrap();
        assert_eq!(c.env.world.map.dims, Dims::cube(30));
    }

    #[test]
    fn run_files_without_later_fields_get_the_values_they_were_made_with() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("config.toml");
        std::fs::write(&p, "grid = 20\nbatch_episodes = 64\n").unwrap();
        let old = TrainConfig::from_run_file(&p).unwrap();
        assert_eq!(old.learn_start_episodes, 64);
        assert_eq!(old.min_updates_per_step, 0.0);
        assert_eq!(old.env.prior.replan_by, pgl_env::ReplanBy::Astar);
        // A file of today's build keeps its own values, and an experiment file its defaults.
        let now = TrainConfig::default();
        std::fs::write(&p, now.to_toml()).unwrap();
        let back = TrainConfig::from_run_file(&p).unwrap();
        assert_eq!(back.learn_start_episodes, now.learn_start_episodes);
        assert_eq!(back.min_updates_per_step, now.min_updates_per_step);
        assert_eq!(back.env.prior.replan_by, pgl_env::ReplanBy::Field);
        let exp = TrainConfig::from_toml_str("grid = 20\n", "x").unwrap();
        assert_eq!(exp.env.prior.replan_by, pgl_env::ReplanBy::Field);
        assert_eq!(exp.learn_start_episodes, 16);
    }

    #[test]
    fn config_toml_has_no_f32_noise_and_round_trips() {
        let c = TrainConfig {
            grid: 30,
            tau: 0.007,
            ..TrainConfig::default()
        };
        let text = c.to_toml();
        assert!(text.contains("\ngamma = 0.99\n"), "{text}");
        assert!(text.contains("\ntau = 0.007\n"), "{text}");
        assert!(!text.contains("00000"), "{text}");
        let back = TrainConfig::from_toml_str(&text, "round trip").unwrap();
        assert_eq!(back, c.resolved());
    }
}
