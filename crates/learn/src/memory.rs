//! What a training config needs before anything is built: room on the map for its UAVs and
//! memory for its replay buffer, batch and networks. [`check`] runs in microseconds from the
//! config alone, so a config that cannot run (`n_uavs = 500` on 20³: terabytes of replay) fails
//! at once with the estimate instead of generating maps and growing until the machine swaps.
//!
//! The estimate is a lower bound of the worst case: every stored episode at `env.max_steps`,
//! the batch padded to it, and the recurrent activations of one update. The limit is the
//! machine's available memory (`MemAvailable` of `/proc/meminfo`), or `PGLQMIX_MEMORY_LIMIT_GB`
//! when set; where neither is known, only the placement check runs.

use crate::config::TrainConfig;
use crate::error::LearnError;
use crate::replay::N_ACTIONS;
use pgl_env::{ObsLayout, Placement};

/// The environment variable that sets the memory limit in GiB (overrides `MemAvailable`).
pub const LIMIT_ENV: &str = "PGLQMIX_MEMORY_LIMIT_GB";

const GIB: f64 = (1u64 << 30) as f64;

/// Bytes a config needs at least, by part.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// `buffer_episodes` full-length episodes.
    pub replay: f64,
    /// One sampled batch padded to `max_steps`, with the networks' activations.
    pub batch: f64,
}

impl Estimate {
    /// The whole estimate in bytes.
    pub fn total(&self) -> f64 {
        self.replay + self.batch
    }
}

/// The memory estimate of `cfg` (see the module doc).
pub fn estimate(cfg: &TrainConfig) -> Estimate {
    let env = cfg.env_config();
    let n = env.world.scenario.n_uavs as f64;
    let layout = ObsLayout::of(&env, env.world.scenario.n_uavs);
    let (obs, state) = (layout.obs_dim as f64, layout.state_dim as f64);
    let t = env.max_steps as f64;
    // Per step: f32 observations and state, u8 action masks; per transition: u8 actions and
    // an f32 reward.
    let per_step = n * obs * 4.0 + state * 4.0 + n * N_ACTIONS as f64;
    let episode = (t + 1.0) * per_step + t * (n + 4.0);
    if cfg.algo == crate::Algo::Mappo {
        // On-policy storage of `rollout_steps` steps of every environment (actor and critic
        // inputs, about twice the observation), replayed whole by each epoch; no replay buffer.
        let rows = cfg.mappo.rollout_steps as f64 * cfg.n_envs as f64;
        let hidden = cfg.mappo.hidden as f64 * 16.0;
        return Estimate {
            replay: 0.0,
            batch: rows * (2.0 * per_step + state * 4.0 * n + n * hidden * 4.0),
        };
    }
    let hidden = cfg.lstm_hidden.max(cfg.gru_hidden) as f64 * 8.0 + cfg.fc_hidden as f64 * 4.0;
    let rows = cfg.batch_episodes as f64 * (t + 1.0);
    Estimate {
        replay: cfg.buffer_episodes as f64 * episode,
        batch: rows * (per_step + n * hidden * 4.0),
    }
}

/// The memory limit in bytes: [`LIMIT_ENV`] if set, else the machine's available memory.
pub fn limit() -> Result<Option<f64>, LearnError> {
    if let Ok(v) = std::env::var(LIMIT_ENV) {
        return match v.trim().parse::<f64>() {
            Ok(gb) if gb > 0.0 && gb.is_finite() => Ok(Some(gb * GIB)),
            _ => Err(LearnError::Memory(format!(
                "{LIMIT_ENV}={v} is not a positive number of GiB"
            ))),
        };
    }
    let Ok(text) = std::fs::read_to_string("/proc/meminfo") else {
        return Ok(None);
    };
    Ok(text
        .lines()
        .find_map(|l| l.strip_prefix("MemAvailable:"))
        .and_then(|rest| {
            rest.trim()
                .trim_end_matches("kB")
                .trim()
                .parse::<f64>()
                .ok()
        })
        .map(|kb| kb * 1024.0))
}

/// Rejects a config whose UAVs cannot be placed on an empty map of its size, or whose memory
/// estimate exceeds `limit` bytes (when known).
pub fn check_with(cfg: &TrainConfig, limit: Option<f64>) -> Result<(), LearnError> {
    let env = cfg.env_config();
    let d = env.world.map.dims;
    let n = env.world.scenario.n_uavs;
    let (room, what) = match env.world.scenario.placement {
        Placement::Uniform => (d.len() / 2, "half the grid's voxels"),
        Placement::Cross => (
            (d.nx / 5).max(1) * d.ny * d.nz,
            "the voxels of the start slab",
        ),
    };
    if n > room {
        return Err(LearnError::Memory(format!(
            "env.world.scenario.n_uavs: {n} UAVs cannot be placed on a {d} map (at most {room}, {what}, even without obstacles)"
        )));
    }
    let e = estimate(cfg);
    if let Some(limit) = limit {
        if e.total() > limit {
            return Err(LearnError::Memory(format!(
                "this config needs at least {:.1} GiB (replay buffer of {} episodes of up to {} steps with {n} UAVs: {:.1} GiB, batch and networks: {:.1} GiB), more than the {:.1} GiB available (set {LIMIT_ENV} to change the limit); lower buffer_episodes, env.max_steps or env.world.scenario.n_uavs",
                e.total() / GIB,
                cfg.buffer_episodes,
                env.max_steps,
                e.replay / GIB,
                e.batch / GIB,
                limit / GIB
            )));
        }
    }
    Ok(())
}

/// [`check_with`] against [`limit`].
pub fn check(cfg: &TrainConfig) -> Result<(), LearnError> {
    check_with(cfg, limit()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_fits_and_500_uavs_on_20_cubed_do_not() {
        let cfg = TrainConfig::default();
        let e = estimate(&cfg);
        // 10,000 episodes of up to 201 steps of four ~90-float observations: a few GiB.
        assert!(e.replay > 1.0 * GIB && e.replay < 8.0 * GIB, "{e:?}");
        check_with(&cfg, Some(64.0 * GIB)).unwrap();
        let mut big = cfg.clone();
        big.env.world.scenario.n_uavs = 500;
        let msg = check_with(&big, Some(64.0 * GIB)).unwrap_err().to_string();
        assert!(
            msg.contains("needs at least") && msg.contains("GiB"),
            "{msg}"
        );
        let mut crowded = cfg;
        crowded.env.world.scenario.n_uavs = 5000;
        let msg = check_with(&crowded, None).unwrap_err().to_string();
        assert!(
            msg.contains("5000 UAVs cannot be placed on a 20×20×20 map"),
            "{msg}"
        );
    }
}
