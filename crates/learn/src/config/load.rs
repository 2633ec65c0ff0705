//! Reading a [`TrainConfig`]: experiment TOML over the defaults, command-line overrides, and
//! run files written by older builds (fields they did not have get the values they ran with).

use super::{ConfigError, TrainConfig};
use crate::algo::Algo;
use std::path::Path;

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
    // Before 0ac03c1 the field did not exist (no give-way flags); its default was false up to
    // ce3b17b, and files written from 0ac03c1 on always name it.
    (&["env", "give_way_hint"], "false"),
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
        env.entry("give_way_hint").or_insert(Value::Boolean(false));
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

    pub(super) fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|error| ConfigError::Parse {
            origin: origin.to_string(),
            error,
        })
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
}
