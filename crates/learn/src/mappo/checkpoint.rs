//! MAPPO checkpoints, in the directory layout and with the atomic swap of `crate::checkpoint`:
//!
//! ```text
//! config.toml, state.json   as for the Q-learners (TrainConfig, TrainState)
//! model.safetensors         actor parameters (`actor.*`) + its Adam moments and step
//! critic.safetensors        critic parameters (`critic.*`) + its Adam state
//! value_norm.json           the value normaliser's running statistics
//! acting.safetensors        actor and critic recurrent states, reset masks    (last only)
//! actions.bin               every joint action taken, [steps, n_envs, N]      (last only)
//! ```
//!
//! A `last` checkpoint is written at a rollout boundary (the storage is empty there), so the
//! environment replayed from `actions.bin`, the carried states and the RNG are all a resume
//! needs.

use std::collections::HashMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use pgl_nn::io::{
    load_checkpoint, read_safetensors, save_checkpoint, write_safetensors, NamedTensor,
};

use super::learner::MappoLearner;
use super::value_norm::ValueNorm;
use crate::agent::AgentState;
use crate::checkpoint::{fresh_tmp, load_state, nn, readable, swap_in, TrainState};
use crate::config::TrainConfig;
use crate::error::LearnError;
use crate::rundir::write_atomic;

/// `value_norm.json`: the statistics in decimal for people and as f64 bit patterns for an exact
/// resume (a decimal round trip through JSON may change the last bit).
#[derive(Serialize, Deserialize)]
struct NormRecord {
    norm: ValueNorm,
    /// `beta, running_mean, running_mean_sq, debiasing_term` as `f64::to_bits`.
    bits: [u64; 4],
}

impl NormRecord {
    fn of(n: &ValueNorm) -> Self {
        let v = [n.beta, n.running_mean, n.running_mean_sq, n.debiasing_term];
        Self {
            norm: n.clone(),
            bits: v.map(f64::to_bits),
        }
    }

    fn restore(&self) -> ValueNorm {
        let [beta, running_mean, running_mean_sq, debiasing_term] = self.bits.map(f64::from_bits);
        ValueNorm {
            beta,
            running_mean,
            running_mean_sq,
            debiasing_term,
        }
    }
}

/// The acting side of a run at a rollout boundary.
#[derive(Clone, Debug, PartialEq)]
pub struct Acting {
    pub actor: AgentState,
    pub critic: AgentState,
    /// `[B·N]`: 0 where the next step starts a new episode.
    pub mask_next: Vec<f32>,
}

fn write_weights(
    tmp: &Path,
    cfg: &TrainConfig,
    learner: &MappoLearner,
    state: &TrainState,
) -> Result<(), LearnError> {
    write_atomic(&tmp.join("config.toml"), cfg.to_toml().as_bytes())?;
    let json = serde_json::to_vec_pretty(state).expect("TrainState serialises");
    write_atomic(&tmp.join("state.json"), &json)?;
    let json = serde_json::to_vec_pretty(&NormRecord::of(&learner.value_norm))
        .expect("ValueNorm serialises");
    write_atomic(&tmp.join("value_norm.json"), &json)?;
    let p = tmp.join("model.safetensors");
    save_checkpoint(&p, &learner.actor_ps, Some(&learner.actor_opt)).map_err(nn(&p))?;
    let p = tmp.join("critic.safetensors");
    save_checkpoint(&p, &learner.critic_ps, Some(&learner.critic_opt)).map_err(nn(&p))
}

/// Writes a weights-only checkpoint (the `best` one).
pub fn save_weights(
    dir: &Path,
    cfg: &TrainConfig,
    learner: &MappoLearner,
    state: &TrainState,
) -> Result<(), LearnError> {
    let tmp = fresh_tmp(dir)?;
    write_weights(&tmp, cfg, learner, state)?;
    swap_in(&tmp, dir)
}

/// Writes a full checkpoint (the `last` one) from which training resumes exactly.
pub fn save_full(
    dir: &Path,
    cfg: &TrainConfig,
    learner: &MappoLearner,
    state: &TrainState,
    acting: &Acting,
    action_log: &[u8],
) -> Result<(), LearnError> {
    let tmp = fresh_tmp(dir)?;
    write_weights(&tmp, cfg, learner, state)?;
    let p = tmp.join("acting.safetensors");
    let mut meta = HashMap::new();
    meta.insert("rows".to_string(), acting.actor.rows.to_string());
    let t = |name: &str, v: &[f32]| NamedTensor::f32(name, &[v.len()], v.to_vec());
    let tensors = vec![
        t("actor.h", &acting.actor.h),
        t("actor.c", &acting.actor.c),
        t("critic.h", &acting.critic.h),
        t("critic.c", &acting.critic.c),
        t("mask_next", &acting.mask_next),
    ];
    write_safetensors(&p, &tensors, Some(meta)).map_err(nn(&p))?;
    write_atomic(&tmp.join("actions.bin"), action_log)?;
    swap_in(&tmp, dir)
}

/// Loads actor, critic, both Adam states and the value normaliser of the checkpoint in `dir`.
pub fn load_weights(dir: &Path, learner: &mut MappoLearner) -> Result<(), LearnError> {
    let d = readable(dir)?;
    let p = d.join("model.safetensors");
    load_checkpoint(&p, &mut learner.actor_ps, Some(&mut learner.actor_opt)).map_err(nn(&p))?;
    let p = d.join("critic.safetensors");
    load_checkpoint(&p, &mut learner.critic_ps, Some(&mut learner.critic_opt)).map_err(nn(&p))?;
    learner.value_norm = read_value_norm(&d.join("value_norm.json"))?;
    learner.updates = load_state(&d)?.updates;
    Ok(())
}

/// The value normaliser saved at `p`.
fn read_value_norm(p: &Path) -> Result<ValueNorm, LearnError> {
    let bytes = std::fs::read(p).map_err(|e| LearnError::io(p, e))?;
    Ok(serde_json::from_slice::<NormRecord>(&bytes)
        .map_err(|e| LearnError::Checkpoint(format!("{}: {e}", p.display())))?
        .restore())
}

/// Loads only the parameters (actor, and critic when present) and the value normaliser of the
/// checkpoint in `dir` (full or weights-only), for evaluation; the Adam states stay fresh.
pub fn load_params(dir: &Path, learner: &mut MappoLearner) -> Result<(), LearnError> {
    let d = readable(dir)?;
    let p = d.join("model.safetensors");
    load_checkpoint(&p, &mut learner.actor_ps, None).map_err(nn(&p))?;
    let p = d.join("critic.safetensors");
    if p.exists() {
        load_checkpoint(&p, &mut learner.critic_ps, None).map_err(nn(&p))?;
    }
    let p = d.join("value_norm.json");
    if p.exists() {
        learner.value_norm = read_value_norm(&p)?;
    }
    learner.updates = load_state(&d)?.updates;
    Ok(())
}

/// Loads the progress record, the acting states and the action log of a full checkpoint.
pub fn load_full(dir: &Path) -> Result<(TrainState, Acting, Vec<u8>), LearnError> {
    let d = readable(dir)?;
    let state = load_state(&d)?;
    let p = d.join("acting.safetensors");
    let (tensors, meta) = read_safetensors(&p).map_err(nn(&p))?;
    let get = |name: &str| -> Result<Vec<f32>, LearnError> {
        let t = tensors
            .iter()
            .find(|t| t.name == name)
            .ok_or_else(|| LearnError::Checkpoint(format!("{}: no tensor {name}", p.display())))?;
        Ok(t.as_f32().map_err(nn(&p))?.to_vec())
    };
    let rows: usize = meta
        .get("rows")
        .and_then(|r| r.parse().ok())
        .ok_or_else(|| LearnError::Checkpoint(format!("{}: no row count", p.display())))?;
    let st = |h, c| AgentState { rows, h, c };
    let acting = Acting {
        actor: st(get("actor.h")?, get("actor.c")?),
        critic: st(get("critic.h")?, get("critic.c")?),
        mask_next: get("mask_next")?,
    };
    let p = d.join("actions.bin");
    let log = std::fs::read(&p).map_err(|e| LearnError::io(&p, e))?;
    Ok((state, acting, log))
}
