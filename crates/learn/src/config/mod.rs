//! The typed training configuration: every hyperparameter of a run, declared once with its
//! default and where that default comes from. Experiment TOML files (`experiments/*.toml`) and
//! command-line flags only override fields of this struct; nothing else holds a number that a
//! run depends on. The resolved config is written into every run directory (`config.toml`).
//! `load.rs` reads experiment files, run files and command-line overrides; `validate.rs` checks
//! every field's range.

use crate::algo::Algo;
use crate::mappo::MappoConfig;
use pgl_env::{Dims, EnvConfig};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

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
    /// Warm start (ours; not in the paper, which starts fresh): a checkpoint directory (full or
    /// weights-only) or a run directory whose parameters the new run's networks start from; the
    /// agent network must match it, the mixer is copied only where its shapes fit (another N
    /// leaves it fresh). Relative paths are relative to the working directory. Unset (the
    /// default): a fresh initialisation. See `init.rs` and docs/LEARN.md, "Warm starts".
    #[serde(skip_serializing_if = "Option::is_none")]
    pub init_weights: Option<std::path::PathBuf>,
    /// Learner updates during which only the mixer learns: the agent network's gradients are
    /// dropped (ours; default 0, none). For a warm start whose mixer starts fresh (another N),
    /// so that the new mixer fits the trained agents' Q-values before its gradients reach them.
    pub freeze_agent_updates: u64,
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
            init_weights: None,
            freeze_agent_updates: 0,
            env: EnvConfig::default(),
            mappo: MappoConfig::default(),
        }
        .resolved()
    }
}

impl TrainConfig {
    /// `self` with `env` holding what the run uses ([`TrainConfig::env_config`]), so that
    /// `config.toml` shows the real map size, prior switch and shaping discount.
    pub fn resolved(mut self) -> Self {
        self.env = self.env_config();
        self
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

mod load;
#[cfg(test)]
mod tests;
mod validate;

pub use load::{RunOverrides, RUN_FILE_LEGACY};
