//! `MappoConfig`: every MAPPO hyperparameter once, with its default and where that default
//! comes from (marlbenchmark/on-policy's rMAPPO `config.py` and SMAC scripts, EPyMARL's
//! `mappo.yaml`). It is the `[mappo]` table of a `TrainConfig`; the discount (`gamma`), the
//! number of parallel environments (`n_envs`), the step budget and the evaluation protocol are
//! the run's own fields, shared with the Q-learners.

use serde::{Deserialize, Serialize};

/// The recurrent cell of the actor and the critic.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CellKind {
    /// rMAPPO's `nn.GRU` (the default).
    Gru,
    /// An LSTM of the same width (selectable; not in rMAPPO).
    Lstm,
}

/// What the centralised critic sees.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CriticInput {
    /// The global state (on-policy's `use_centralized_V` with the environment's state).
    State,
    /// The global state followed by the agent's own observation (on-policy's SMAC default,
    /// the "agent-specific global state").
    StateAndObs,
}

/// MAPPO's hyperparameters (the `[mappo]` table of an experiment file).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MappoConfig {
    /// Whether the observations carry the prior features (Ω, ω). Off by default: the paper's
    /// MAPPO sees what QMIX and VDN see. An experiment that sets `env.prior.enabled = true` and
    /// `algo = "mappo"` without naming this field turns it on (see `TrainConfig::from_toml_str`);
    /// `env.prior.enabled` itself defaults to true, so it cannot be MAPPO's switch alone.
    pub prior: bool,
    /// Transitions per environment between updates (on-policy `episode_length`: 200 in
    /// config.py, 400 in its SMAC scripts; ours: 50, so that 150k steps give 375 updates with 8
    /// environments). Must be a multiple of `data_chunk_length`.
    pub rollout_steps: usize,
    /// Actor learning rate (rMAPPO `lr` 5e-4; EPyMARL 3e-4).
    pub actor_lr: f32,
    /// Critic learning rate (rMAPPO `critic_lr` 5e-4).
    pub critic_lr: f32,
    /// Adam ε (rMAPPO `opti_eps` 1e-5).
    pub adam_eps: f32,
    /// Passes over each rollout (rMAPPO `ppo_epoch` 15 in config.py, 5 in its SMAC scripts;
    /// EPyMARL 4).
    pub ppo_epochs: usize,
    /// Minibatches per pass (rMAPPO `num_mini_batch` 1; EPyMARL: the whole batch).
    pub num_mini_batch: usize,
    /// PPO clip ε, also the value clip (rMAPPO `clip_param` 0.2; EPyMARL `eps_clip` 0.2).
    pub clip: f32,
    /// GAE λ (rMAPPO `gae_lambda` 0.95).
    pub gae_lambda: f32,
    /// Entropy bonus coefficient (rMAPPO `entropy_coef` 0.01; EPyMARL 0.001).
    pub entropy_coef: f32,
    /// Value-loss coefficient (rMAPPO `value_loss_coef` 1).
    pub value_loss_coef: f32,
    /// Huber threshold of the value loss (rMAPPO `huber_delta` 10).
    pub huber_delta: f32,
    /// Running mean/std normalisation of the value targets (rMAPPO `use_valuenorm` true).
    pub value_norm: bool,
    /// Sequence chunk length of recurrent training (rMAPPO `data_chunk_length` 10).
    pub data_chunk_length: usize,
    /// Width of the FC layer and the recurrent cell (rMAPPO `hidden_size` 64; EPyMARL 128).
    pub hidden: usize,
    /// GRU (rMAPPO) or LSTM.
    pub cell: CellKind,
    /// LayerNorm on the network inputs (rMAPPO `use_feature_normalization` true).
    pub layer_norm: bool,
    /// What the critic sees.
    pub critic_input: CriticInput,
    /// Global-norm gradient clip, actor and critic separately (rMAPPO `max_grad_norm` 10;
    /// EPyMARL 10).
    pub grad_clip: f32,
}

impl Default for MappoConfig {
    fn default() -> Self {
        Self {
            prior: false,
            rollout_steps: 50,
            actor_lr: 5e-4,
            critic_lr: 5e-4,
            adam_eps: 1e-5,
            ppo_epochs: 5,
            num_mini_batch: 1,
            clip: 0.2,
            gae_lambda: 0.95,
            entropy_coef: 0.01,
            value_loss_coef: 1.0,
            huber_delta: 10.0,
            value_norm: true,
            data_chunk_length: 10,
            hidden: 64,
            cell: CellKind::Gru,
            layer_norm: true,
            critic_input: CriticInput::State,
            grad_clip: 10.0,
        }
    }
}

impl MappoConfig {
    /// Checks every field; returns the offending field's name and why.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        let pos = |f: f32| f.is_finite() && f > 0.0;
        if self.rollout_steps == 0 || self.data_chunk_length == 0 {
            return Err((
                "mappo.rollout_steps",
                "rollout_steps and data_chunk_length must be positive".into(),
            ));
        }
        if !self.rollout_steps.is_multiple_of(self.data_chunk_length) {
            return Err((
                "mappo.rollout_steps",
                format!(
                    "{} is not a multiple of data_chunk_length {}",
                    self.rollout_steps, self.data_chunk_length
                ),
            ));
        }
        for (f, v) in [
            ("mappo.actor_lr", self.actor_lr),
            ("mappo.critic_lr", self.critic_lr),
            ("mappo.adam_eps", self.adam_eps),
            ("mappo.huber_delta", self.huber_delta),
            ("mappo.grad_clip", self.grad_clip),
        ] {
            if !pos(v) {
                return Err((f, format!("{v} must be a positive number")));
            }
        }
        for (f, v) in [
            ("mappo.clip", self.clip),
            ("mappo.entropy_coef", self.entropy_coef),
            ("mappo.value_loss_coef", self.value_loss_coef),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((f, format!("{v} must be a finite number >= 0")));
            }
        }
        if !(0.0..=1.0).contains(&self.gae_lambda) {
            return Err((
                "mappo.gae_lambda",
                format!("{} is outside [0, 1]", self.gae_lambda),
            ));
        }
        if self.ppo_epochs == 0 || self.num_mini_batch == 0 || self.hidden == 0 {
            return Err((
                "mappo.ppo_epochs",
                "ppo_epochs, num_mini_batch and hidden must be positive".into(),
            ));
        }
        Ok(())
    }

    /// One line for the training log.
    pub fn describe(&self) -> String {
        format!(
            "MAPPO: rollout {} | epochs {} × {} minibatch | clip {} | λ {} | entropy {} | lr {}/{} ε {} | Huber δ {} | value norm {} | chunk {} | {} {} | LayerNorm {} | critic {:?} | grad clip {}",
            self.rollout_steps, self.ppo_epochs, self.num_mini_batch, self.clip, self.gae_lambda,
            self.entropy_coef, self.actor_lr, self.critic_lr, self.adam_eps, self.huber_delta,
            self.value_norm, self.data_chunk_length, match self.cell { CellKind::Gru => "GRU", CellKind::Lstm => "LSTM" },
            self.hidden, self.layer_norm, self.critic_input, self.grad_clip
        )
    }
}
