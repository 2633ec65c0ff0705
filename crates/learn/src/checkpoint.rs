//! Checkpoints: a training run frozen on disk, so that `pglqmix train --resume DIR` continues it
//! exactly and `pglqmix eval` can act with its weights. A checkpoint is a directory:
//!
//! ```text
//! config.toml            the resolved TrainConfig
//! state.json             counters, ε/lr position, RNG state, best and last evaluation rows
//! model.safetensors      online parameters (PyTorch state_dict names) + Adam moments and step
//! target.safetensors     target-network parameters                     (last only)
//! acting.safetensors     recurrent state h, c of the rollout's agents   (last only)
//! replay.bin             the replay buffer, little-endian binary        (last only)
//! actions.bin            every joint action taken, [steps, n_envs, N]   (last only)
//! ```
//!
//! The environment is not serialised: replaying `actions.bin` through a fresh training
//! environment of the same seed rebuilds it exactly (see `rollout.rs`). A checkpoint is written
//! into `<name>.tmp/` and then swapped in by renames, so a crash leaves either the old or the new
//! one, never a half-written directory.

use std::collections::HashMap;
use std::io::{BufReader, BufWriter};
use std::path::{Path, PathBuf};

use pgl_nn::io::{
    load_checkpoint, read_safetensors, save_checkpoint, write_safetensors, NamedTensor,
};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::agent::AgentState;
use crate::config::TrainConfig;
use crate::error::LearnError;
use crate::q_learner::QLearner;
use crate::replay::ReplayBuffer;
use crate::rundir::{write_atomic, MetricsRow};

/// Version of the checkpoint layout above.
pub const CHECKPOINT_VERSION: u32 = 1;

/// The position of a ChaCha8 stream (seed, stream id, word position).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RngState {
    pub seed: Vec<u8>,
    pub stream: u64,
    /// `u128` word position as a decimal string (JSON numbers stop at 64 bits).
    pub word_pos: String,
}

impl RngState {
    pub fn of(rng: &ChaCha8Rng) -> Self {
        Self {
            seed: rng.get_seed().to_vec(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos().to_string(),
        }
    }

    pub fn restore(&self) -> Result<ChaCha8Rng, LearnError> {
        use rand::SeedableRng;
        let seed: [u8; 32] = self
            .seed
            .as_slice()
            .try_into()
            .map_err(|_| LearnError::Checkpoint("RNG seed must be 32 bytes".into()))?;
        let pos: u128 = self.word_pos.parse().map_err(|_| {
            LearnError::Checkpoint(format!("bad RNG word position {}", self.word_pos))
        })?;
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(pos);
        Ok(rng)
    }
}

/// Everything about a run's progress that is not a tensor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    pub version: u32,
    pub algo: String,
    pub env_steps: u64,
    pub episodes: u64,
    pub updates: u64,
    /// Training wall time so far, across resumes.
    pub wall_s: f64,
    /// Fractional learner updates owed (see `updates_per_episode`).
    pub update_credit: f64,
    /// Updates owed by `min_updates_per_step` beyond those owed by finished episodes, the
    /// largest that excess has been so far (0 in checkpoints written before the field).
    #[serde(default)]
    pub update_topup: f64,
    /// Sum and count of the TD losses since the last metrics row.
    pub loss_sum: f64,
    pub loss_count: u64,
    /// Exploration and replay-sampling stream.
    pub rng: RngState,
    /// Best evaluation so far (by success rate, then return), as its CSV row.
    pub best_row: Option<String>,
    pub last_row: Option<String>,
    pub time_rollout_s: f64,
    pub time_update_s: f64,
    pub time_eval_s: f64,
}

impl TrainState {
    /// The state of a run at step 0 of `algo`, with its exploration/sampling stream `rng`.
    pub fn fresh(algo: &str, rng: &ChaCha8Rng) -> Self {
        Self {
            version: CHECKPOINT_VERSION,
            algo: algo.to_string(),
            env_steps: 0,
            episodes: 0,
            updates: 0,
            wall_s: 0.0,
            update_credit: 0.0,
            update_topup: 0.0,
            loss_sum: 0.0,
            loss_count: 0,
            rng: RngState::of(rng),
            best_row: None,
            last_row: None,
            time_rollout_s: 0.0,
            time_update_s: 0.0,
            time_eval_s: 0.0,
        }
    }

    pub fn best(&self) -> Option<MetricsRow> {
        self.best_row.as_deref().and_then(MetricsRow::from_csv)
    }

    pub fn last(&self) -> Option<MetricsRow> {
        self.last_row.as_deref().and_then(MetricsRow::from_csv)
    }
}

/// What a full (`last`) checkpoint restores besides the learner's tensors.
#[derive(Debug)]
pub struct Restored {
    pub state: TrainState,
    pub replay: ReplayBuffer,
    pub acting: AgentState,
    pub action_log: Vec<u8>,
}

pub(crate) fn nn(path: &Path) -> impl Fn(pgl_nn::NnError) -> LearnError + '_ {
    move |e| LearnError::Checkpoint(format!("{}: {e}", path.display()))
}

/// Replaces `dir` by the freshly written `dir.tmp` (rename dance; see the module doc).
pub(crate) fn swap_in(tmp: &Path, dir: &Path) -> Result<(), LearnError> {
    let old = dir.with_extension("old");
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(|e| LearnError::io(&old, e))?;
    }
    if dir.exists() {
        std::fs::rename(dir, &old).map_err(|e| LearnError::io(dir, e))?;
    }
    std::fs::rename(tmp, dir).map_err(|e| LearnError::io(dir, e))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(|e| LearnError::io(&old, e))?;
    }
    Ok(())
}

pub(crate) fn fresh_tmp(dir: &Path) -> Result<PathBuf, LearnError> {
    let tmp = dir.with_extension("tmp");
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| LearnError::io(&tmp, e))?;
    }
    std::fs::create_dir_all(&tmp).map_err(|e| LearnError::io(&tmp, e))?;
    Ok(tmp)
}

fn write_common(
    tmp: &Path,
    cfg: &TrainConfig,
    learner: &QLearner,
    state: &TrainState,
) -> Result<(), LearnError> {
    write_atomic(&tmp.join("config.toml"), cfg.to_toml().as_bytes())?;
    let json = serde_json::to_vec_pretty(state).expect("TrainState serialises");
    write_atomic(&tmp.join("state.json"), &json)?;
    let p = tmp.join("model.safetensors");
    save_checkpoint(&p, &learner.params, Some(&learner.opt)).map_err(nn(&p))
}

/// Writes a weights-only checkpoint (the `best` one): config, state, model.
pub fn save_weights(
    dir: &Path,
    cfg: &TrainConfig,
    learner: &QLearner,
    state: &TrainState,
) -> Result<(), LearnError> {
    let tmp = fresh_tmp(dir)?;
    discard_on_error(&tmp, write_common(&tmp, cfg, learner, state))?;
    swap_in(&tmp, dir)
}

/// Removes the half-written `tmp` when writing it failed (a full disk must not keep megabytes
/// of a checkpoint that will never be swapped in), and passes the result on.
fn discard_on_error(tmp: &Path, r: Result<(), LearnError>) -> Result<(), LearnError> {
    if r.is_err() {
        let _ = std::fs::remove_dir_all(tmp);
    }
    r
}

/// Writes a full checkpoint (the `last` one) from which training resumes exactly.
pub fn save_full(
    dir: &Path,
    cfg: &TrainConfig,
    learner: &QLearner,
    state: &TrainState,
    replay: &ReplayBuffer,
    acting: &AgentState,
    action_log: &[u8],
) -> Result<(), LearnError> {
    let tmp = fresh_tmp(dir)?;
    let write = || -> Result<(), LearnError> {
        write_common(&tmp, cfg, learner, state)?;
        write_rest(&tmp, learner, replay, acting, action_log)
    };
    discard_on_error(&tmp, write())?;
    swap_in(&tmp, dir)
}

/// The files only a full checkpoint has.
fn write_rest(
    tmp: &Path,
    learner: &QLearner,
    replay: &ReplayBuffer,
    acting: &AgentState,
    action_log: &[u8],
) -> Result<(), LearnError> {
    let p = tmp.join("target.safetensors");
    save_checkpoint(&p, &learner.target, None).map_err(nn(&p))?;
    let p = tmp.join("acting.safetensors");
    let mut meta = HashMap::new();
    meta.insert("rows".to_string(), acting.rows.to_string());
    let tensors = vec![
        NamedTensor::f32("h", &[acting.h.len()], acting.h.clone()),
        NamedTensor::f32("c", &[acting.c.len()], acting.c.clone()),
    ];
    write_safetensors(&p, &tensors, Some(meta)).map_err(nn(&p))?;
    let p = tmp.join("replay.bin");
    let f = std::fs::File::create(&p).map_err(|e| LearnError::io(&p, e))?;
    let mut w = BufWriter::new(f);
    replay.write_to(&mut w).map_err(|e| LearnError::io(&p, e))?;
    w.into_inner()
        .map_err(|e| LearnError::io(&p, e.into_error()))?
        .sync_all()
        .map_err(|e| LearnError::io(&p, e))?;
    write_atomic(&tmp.join("actions.bin"), action_log)
}

/// The directory to read a checkpoint `dir` from: itself, or the `.old` copy left by a crash in
/// the middle of [`swap_in`].
pub(crate) fn readable(dir: &Path) -> Result<PathBuf, LearnError> {
    if dir.join("state.json").exists() {
        return Ok(dir.to_path_buf());
    }
    let old = dir.with_extension("old");
    if old.join("state.json").exists() {
        return Ok(old);
    }
    Err(LearnError::Checkpoint(format!(
        "no checkpoint in {}",
        dir.display()
    )))
}

/// Whether `dir` (or its `.old` copy) holds a checkpoint.
pub fn exists(dir: &Path) -> bool {
    readable(dir).is_ok()
}

/// Reads the config of the checkpoint in `dir`.
pub fn load_config(dir: &Path) -> Result<TrainConfig, LearnError> {
    let d = readable(dir)?;
    Ok(TrainConfig::from_run_file(&d.join("config.toml"))?)
}

/// Reads the progress record of the checkpoint in `dir`.
pub fn load_state(dir: &Path) -> Result<TrainState, LearnError> {
    let d = readable(dir)?;
    let p = d.join("state.json");
    let bytes = std::fs::read(&p).map_err(|e| LearnError::io(&p, e))?;
    let state: TrainState = serde_json::from_slice(&bytes)
        .map_err(|e| LearnError::Checkpoint(format!("{}: {e}", p.display())))?;
    if state.version != CHECKPOINT_VERSION {
        return Err(LearnError::Checkpoint(format!(
            "{}: checkpoint version {} (this build reads {CHECKPOINT_VERSION})",
            p.display(),
            state.version
        )));
    }
    Ok(state)
}

/// Loads the online weights (and Adam state) of the checkpoint in `dir` into `learner`; the
/// target network gets the saved target weights when present, else a copy of the online ones.
pub fn load_weights(dir: &Path, learner: &mut QLearner) -> Result<(), LearnError> {
    let d = readable(dir)?;
    let p = d.join("model.safetensors");
    load_checkpoint(&p, &mut learner.params, Some(&mut learner.opt)).map_err(nn(&p))?;
    let t = d.join("target.safetensors");
    if t.exists() {
        load_checkpoint(&t, &mut learner.target, None).map_err(nn(&t))?;
    } else {
        learner.target.copy_values_from(&learner.params)?;
    }
    learner.updates = load_state(&d)?.updates;
    Ok(())
}

/// Loads only the online parameters of the checkpoint in `dir` (full or weights-only, see
/// `weights.rs`) into `learner`, for evaluation: the Adam state stays fresh and the target
/// network gets a copy of the online weights.
pub fn load_params(dir: &Path, learner: &mut QLearner) -> Result<(), LearnError> {
    let d = readable(dir)?;
    let p = d.join("model.safetensors");
    load_checkpoint(&p, &mut learner.params, None).map_err(nn(&p))?;
    learner.target.copy_values_from(&learner.params)?;
    learner.updates = load_state(&d)?.updates;
    Ok(())
}

/// Loads everything of a full checkpoint except the learner's tensors (see [`load_weights`]).
pub fn load_full(dir: &Path) -> Result<Restored, LearnError> {
    let d = readable(dir)?;
    let state = load_state(&d)?;
    let p = d.join("replay.bin");
    let f = std::fs::File::open(&p).map_err(|e| LearnError::io(&p, e))?;
    let replay = ReplayBuffer::read_from(&mut BufReader::new(f))?;
    let p = d.join("acting.safetensors");
    let (tensors, meta) = read_safetensors(&p).map_err(nn(&p))?;
    let get = |name: &str| -> Result<Vec<f32>, LearnError> {
        let t = tensors
            .iter()
            .find(|t| t.name == name)
            .ok_or_else(|| LearnError::Checkpoint(format!("{}: no tensor {name}", p.display())))?;
        Ok(t.as_f32().map_err(nn(&p))?.to_vec())
    };
    let rows = meta
        .get("rows")
        .and_then(|r| r.parse().ok())
        .ok_or_else(|| LearnError::Checkpoint(format!("{}: no row count", p.display())))?;
    let acting = AgentState {
        rows,
        h: get("h")?,
        c: get("c")?,
    };
    let p = d.join("actions.bin");
    let action_log = std::fs::read(&p).map_err(|e| LearnError::io(&p, e))?;
    Ok(Restored {
        state,
        replay,
        acting,
        action_log,
    })
}
