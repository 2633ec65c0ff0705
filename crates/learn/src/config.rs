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
    #[error("cannot read config {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("invalid TOML in {origin}: {source}")]
    Parse {
        origin: String,
        source: toml::de::Error,
    },
    #[error("invalid config value `{field}`: {reason}")]
    Invalid { field: &'static str, reason: String },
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
    /// "initial"; the decay is ours). Equal to `lr` for a constant rate.
    pub lr_final: f32,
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
            shaping_gamma: 1.0,
            epsilon_start: 1.0,
            epsilon_min: 0.01,
            epsilon_anneal_steps: 50_000,
            lr: 5e-4,
            lr_final: 5e-5,
            grad_clip: 10.0,
            tau: 0.005,
            n_envs: 8,
            update_group_episodes: 16,
            updates_per_episode: 0.25,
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
    }
}

impl TrainConfig {
    /// Parses a TOML document that overrides fields of the defaults; unknown keys are errors.
    /// `origin` names the source in error messages.
    ///
    /// MAPPO's prior switch is `mappo.prior`; a document that sets `env.prior.enabled` but not
    /// `mappo.prior` sets it too, so `env.prior.enabled = true` gives MAPPO the prior (the
    /// Q-learners' prior stays decided by their `algo`).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let mut cfg: TrainConfig = toml::from_str(text).map_err(|source| ConfigError::Parse {
            origin: origin.to_string(),
            source,
        })?;
        if let Ok(doc) = text.parse::<toml::Table>() {
            let get = |path: &[&str]| {
                let mut v = doc.get(path[0])?;
                for k in &path[1..] {
                    v = v.get(k)?;
                }
                Some(v.clone())
            };
            if get(&["mappo", "prior"]).is_none() {
                if let Some(on) = get(&["env", "prior", "enabled"]).and_then(|v| v.as_bool()) {
                    cfg.mappo.prior = on;
                }
            }
        }
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads and validates a TOML experiment file.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// The resolved config as TOML (what `config.toml` of a run directory holds).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("TrainConfig always serialises to TOML")
    }

    /// Checks every field's range; the error names the field.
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
            return bad("total_steps", "must be positive");
        }
        if !(0.0..=1.0).contains(&self.shaping_gamma) {
            return bad(
                "shaping_gamma",
                format!("must be in [0, 1], got {}", self.shaping_gamma),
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
        let unit = 0.0..=1.0;
        if !unit.contains(&self.epsilon_start)
            || !unit.contains(&self.epsilon_min)
            || self.epsilon_min > self.epsilon_start
        {
            return bad(
                "epsilon_min",
                "need 0 <= epsilon_min <= epsilon_start <= 1".to_string(),
            );
        }
        if !(self.lr > 0.0 && self.lr_final > 0.0 && self.lr_final <= self.lr) {
            return bad("lr_final", "need 0 < lr_final <= lr");
        }
        if self.grad_clip.is_nan() || self.grad_clip <= 0.0 {
            return bad("grad_clip", "must be positive");
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return bad("tau", format!("{} is outside (0, 1]", self.tau));
        }
        if self.n_envs == 0 {
            return bad("n_envs", "must be positive");
        }
        if !(self.updates_per_episode >= 0.0 && self.updates_per_episode.is_finite()) {
            return bad("updates_per_episode", "must be a finite number >= 0");
        }
        if self.eval_interval == 0 || self.eval_count == 0 {
            return bad(
                "eval_interval",
                "eval_interval and eval_count must be positive",
            );
        }
        for (field, v) in [
            ("lstm_hidden", self.lstm_hidden),
            ("fc_hidden", self.fc_hidden),
            ("gru_hidden", self.gru_hidden),
            ("qmix_embed", self.qmix_embed),
            ("hypernet_hidden", self.hypernet_hidden),
        ] {
            if v == 0 {
                return bad(field, "must be positive");
            }
        }
        if self.checkpoint_interval == 0 {
            return bad("checkpoint_interval", "must be positive");
        }
        if let Err((field, reason)) = self.mappo.check() {
            return bad(field, reason);
        }
        self.env_config()
            .validate()
            .map_err(|e| ConfigError::Invalid {
                field: "env",
                reason: e.to_string(),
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

    /// Learning rate at `env_steps`: linear from `lr` to `lr_final` over `total_steps`.
    pub fn lr_at(&self, env_steps: u64) -> f32 {
        let frac = (env_steps as f64 / self.total_steps as f64).min(1.0) as f32;
        self.lr + (self.lr_final - self.lr) * frac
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
}
