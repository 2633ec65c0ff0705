//! Warm starts (`init_weights`): a new run whose networks start from a trained policy's
//! parameters instead of a fresh initialisation, e.g. a policy trained with 8 UAVs fine-tuned
//! with 16. Not in the paper, which always starts fresh (the default).
//!
//! The source is a checkpoint directory, full or weights-only (`pglqmix export-weights`), or a
//! run directory (its `checkpoints/last`). Every tensor of the agent network (`agent.*`) is
//! copied and must exist there with the same shape: a different observation layout (other env
//! fields, another `neighbours`, `agent_id` with another N) or another architecture is an error
//! naming the tensor and both shapes. The mixer (`mixer.*`) is copied only when every one of its
//! tensors fits; it reads the global state, whose size grows with N, so a source trained with
//! another number of UAVs leaves it freshly initialised, and the report says why. The target
//! network starts as a copy of the online one, Adam and the progress counters start fresh, and
//! the run directory records the source in `init.json` (path, FNV-1a of its
//! `model.safetensors`, its algorithm, grid, UAVs, seed and steps).

use std::path::{Path, PathBuf};

use pgl_nn::io::read_safetensors;
use serde::Serialize;

use crate::checkpoint;
use crate::error::LearnError;
use crate::q_learner::QLearner;

/// What [`warm_start`] copied, written to the run directory as `init.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InitRecord {
    /// The directory as configured (`init_weights`).
    pub source: PathBuf,
    /// The checkpoint directory read.
    pub checkpoint: PathBuf,
    /// FNV-1a (64 bit, 16 hex digits) of its `model.safetensors`.
    pub model_fnv1a: String,
    /// The source run's algorithm, grid, UAVs and seed.
    pub source_algo: String,
    /// Grid side of the source run.
    pub source_grid: usize,
    /// UAVs of the source run.
    pub source_n_uavs: usize,
    /// Seed of the source run.
    pub source_seed: u64,
    /// Environment steps the source had trained for at that checkpoint.
    pub source_env_steps: u64,
    /// Tensors copied into the online network.
    pub tensors_copied: usize,
    /// Whether the mixer was copied too.
    pub mixer_copied: bool,
    /// Why not, when it was not.
    pub mixer_fresh_because: Option<String>,
}

/// FNV-1a, 64 bit.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn bad(dir: &Path, what: impl std::fmt::Display) -> LearnError {
    LearnError::Checkpoint(format!("`init_weights` = {}: {what}", dir.display()))
}

/// The checkpoint directory `dir` names: itself, or a run directory's `checkpoints/last`.
fn checkpoint_dir(dir: &Path) -> Result<PathBuf, LearnError> {
    if !dir.is_dir() {
        return Err(bad(
            dir,
            "not a directory (a checkpoint, a weights-only checkpoint or a run directory); a \
             relative path is relative to the working directory",
        ));
    }
    if checkpoint::exists(dir) {
        return Ok(dir.to_path_buf());
    }
    let last = dir.join("checkpoints").join("last");
    if checkpoint::exists(&last) {
        return Ok(last);
    }
    Err(bad(
        dir,
        "neither a checkpoint (full or weights-only) nor a run directory with checkpoints/last",
    ))
}

/// Copies the parameters of the checkpoint `dir` into `learner` (see the module doc).
pub fn warm_start(dir: &Path, learner: &mut QLearner) -> Result<InitRecord, LearnError> {
    let ck = checkpoint_dir(dir)?;
    let cfg = checkpoint::load_config(&ck).map_err(|e| bad(dir, e))?;
    if cfg.algo == crate::Algo::Mappo {
        return Err(bad(
            dir,
            "a MAPPO checkpoint: warm starts are for the Q-learners (PGL-QMIX, its ablations, QMIX, VDN)",
        ));
    }
    let state = checkpoint::load_state(&ck)?;
    let model = checkpoint::readable(&ck)?.join("model.safetensors");
    let bytes = std::fs::read(&model).map_err(|e| LearnError::io(&model, e))?;
    let (tensors, _) = read_safetensors(&model).map_err(checkpoint::nn(&model))?;
    let find = |name: &str| tensors.iter().find(|t| t.name == name);

    let ids: Vec<_> = learner.params.ids().collect();
    let mut mixer_fresh_because = None;
    for &id in &ids {
        let name = learner.params.name(id);
        if !name.starts_with("mixer.") {
            continue;
        }
        let shape = learner.params.shape(id);
        let why = match find(name) {
            None => Some(format!("the source has no {name} (another mixer)")),
            Some(t) if t.shape != shape => Some(format!(
                "{name} is {:?} there and {shape:?} here (the mixer reads the global state, \
                 whose size grows with the number of UAVs)",
                t.shape
            )),
            Some(_) => None,
        };
        if why.is_some() {
            mixer_fresh_because = why;
            break;
        }
    }
    let mut copied = 0;
    for &id in &ids {
        let name = learner.params.name(id).to_string();
        let mixer = name.starts_with("mixer.");
        if mixer && mixer_fresh_because.is_some() {
            continue;
        }
        let shape = learner.params.shape(id).to_vec();
        let t = find(&name).ok_or_else(|| {
            bad(
                dir,
                format!(
                    "it has no tensor {name}: it was trained as {}, another architecture",
                    cfg.algo
                ),
            )
        })?;
        if t.shape != shape {
            return Err(bad(
                dir,
                format!(
                    "{name} is {:?} there and {shape:?} here: the observation layouts or the \
                     network widths differ (env fields such as neighbours, agent_id, \
                     give_way_hint, the prior; lstm_hidden, fc_hidden)",
                    t.shape
                ),
            ));
        }
        let v = t.as_f32().map_err(checkpoint::nn(&model))?;
        learner.params.value_mut(id).copy_from_slice(v);
        copied += 1;
    }
    learner.target.copy_values_from(&learner.params)?;
    let env = cfg.env_config();
    Ok(InitRecord {
        source: dir.to_path_buf(),
        checkpoint: ck,
        model_fnv1a: format!("{:016x}", fnv1a(&bytes)),
        source_algo: cfg.algo.to_string(),
        source_grid: cfg.grid,
        source_n_uavs: env.world.scenario.n_uavs,
        source_seed: cfg.seed,
        source_env_steps: state.env_steps,
        tensors_copied: copied,
        mixer_copied: mixer_fresh_because.is_none(),
        mixer_fresh_because,
    })
}
