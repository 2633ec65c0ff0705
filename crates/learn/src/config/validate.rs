//! Range checks of every [`TrainConfig`] field: an error names the field and shows its value.

use super::{ConfigError, TrainConfig};

impl TrainConfig {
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
        if let (Some(p), crate::Algo::Mappo) = (&self.init_weights, self.algo) {
            // Whether the directory exists is checked when the run starts (`init.rs`), not
            // here: a run's config.toml must load wherever it is read from.
            return bad(
                "init_weights",
                format!(
                    "{}: warm starts are for the Q-learners (pgl-qmix, no-prior, no-ilstm, \
                     no-slstm, qmix, vdn), not mappo",
                    p.display()
                ),
            );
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
}
