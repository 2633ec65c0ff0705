//! Weights-only checkpoints: what a trained policy is published as (`pglqmix export-weights`,
//! `results/*/weights/`). Such a directory has the layout of a checkpoint without the
//! optimiser state, the target network, the replay buffer and the acting state:
//!
//! ```text
//! config.toml, state.json   the run's TrainConfig and the progress record at that checkpoint
//! model.safetensors         online parameters only (MAPPO: the actor's)
//! critic.safetensors        MAPPO only: the critic's parameters
//! value_norm.json           MAPPO only: the value normaliser's statistics
//! ```
//!
//! The safetensors files carry the metadata `weights_only = "true"`. `pglqmix eval --checkpoint
//! DIR` scores such a directory on any suite (evaluation reads parameters only); training
//! cannot resume from it.

use std::collections::HashMap;
use std::path::Path;

use pgl_nn::io::{read_safetensors, write_safetensors};

use crate::checkpoint::{fresh_tmp, nn, readable, swap_in};
use crate::error::LearnError;
use crate::rundir::write_atomic;

/// Metadata key marking a weights-only safetensors file.
pub const WEIGHTS_ONLY: &str = "weights_only";

/// What [`export_weights`] wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Exported {
    /// Parameter tensors kept.
    pub tensors: usize,
    /// Scalars (f32 parameters) kept.
    pub scalars: usize,
    /// Bytes of the directory written.
    pub bytes: u64,
}

/// Whether `dir` holds a weights-only checkpoint.
pub fn is_weights_only(dir: &Path) -> bool {
    read_safetensors(&dir.join("model.safetensors"))
        .map(|(_, meta)| meta.get(WEIGHTS_ONLY).is_some_and(|v| v == "true"))
        .unwrap_or(false)
}

/// Writes the weights of the checkpoint `src` (a checkpoint directory, not a run directory)
/// into `out`, atomically: every tensor except the optimiser's (`optim.*`), plus the config,
/// the progress record and, for MAPPO, the value normaliser. An existing `out` is replaced
/// only when it is itself a weights-only checkpoint.
pub fn export_weights(src: &Path, out: &Path) -> Result<Exported, LearnError> {
    let src = readable(src)?;
    if out.exists() && !is_weights_only(out) {
        return Err(LearnError::Checkpoint(format!(
            "--out {} exists and is not a weights-only checkpoint; remove it or choose another directory",
            out.display()
        )));
    }
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| LearnError::io(parent, e))?;
    }
    let tmp = fresh_tmp(out)?;
    let written = write_into(&src, &tmp);
    if written.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    let (tensors, scalars) = written?;
    swap_in(&tmp, out)?;
    let mut bytes = 0;
    for e in std::fs::read_dir(out).map_err(|e| LearnError::io(out, e))? {
        let e = e.map_err(|e| LearnError::io(out, e))?;
        bytes += e
            .metadata()
            .map_err(|err| LearnError::io(e.path(), err))?
            .len();
    }
    Ok(Exported {
        tensors,
        scalars,
        bytes,
    })
}

/// The files of a weights-only checkpoint of `src`, written into `tmp`.
fn write_into(src: &Path, tmp: &Path) -> Result<(usize, usize), LearnError> {
    for name in ["config.toml", "state.json", "value_norm.json"] {
        let p = src.join(name);
        match std::fs::read(&p) {
            Ok(bytes) => write_atomic(&tmp.join(name), &bytes)?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound && name == "value_norm.json" => {}
            Err(e) => return Err(LearnError::io(&p, e)),
        }
    }
    let (mut tensors, mut scalars) = (0, 0);
    for name in ["model.safetensors", "critic.safetensors"] {
        let p = src.join(name);
        if name == "critic.safetensors" && !p.exists() {
            continue;
        }
        let (all, _) = read_safetensors(&p).map_err(nn(&p))?;
        let kept: Vec<_> = all
            .into_iter()
            .filter(|t| !t.name.starts_with("optim."))
            .collect();
        tensors += kept.len();
        scalars += kept
            .iter()
            .map(|t| t.shape.iter().product::<usize>())
            .sum::<usize>();
        let meta = HashMap::from([(WEIGHTS_ONLY.to_string(), "true".to_string())]);
        let q = tmp.join(name);
        write_safetensors(&q, &kept, Some(meta)).map_err(nn(&q))?;
    }
    Ok((tensors, scalars))
}
