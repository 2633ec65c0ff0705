//! Checkpoints and debug dumps in the safetensors format (the `safetensors` crate), readable by
//! `safetensors.torch.load_file`. This is where trained weights leave the learner (run
//! directories, resumption) and where `pglqmix debug dump-update` writes one update for parity
//! checks. Files are written to a temporary file in the same directory and renamed.
//!
//! Names: parameters keep their store names (PyTorch `state_dict` keys). A checkpoint with
//! optimiser state adds `optim.exp_avg.<name>` and `optim.exp_avg_sq.<name>` (PyTorch's Adam state
//! names) and a scalar I64 tensor `optim.step`; filter the `optim.` prefix before
//! `load_state_dict`. See docs/NN.md.

use std::collections::HashMap;
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use crate::error::{NnError, Result};
use crate::optim::Adam;
use crate::params::ParamStore;

/// Element data of a tensor in a file.
#[derive(Clone, Debug, PartialEq)]
pub enum TensorData {
    /// 32-bit floats.
    F32(Vec<f32>),
    /// 64-bit integers (action indices, step counters: PyTorch's `long`).
    I64(Vec<i64>),
}

/// One named tensor of a safetensors file.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedTensor {
    /// Tensor name.
    pub name: String,
    /// Shape (empty for a scalar).
    pub shape: Vec<usize>,
    /// Elements, row-major.
    pub data: TensorData,
}

impl NamedTensor {
    /// An `F32` tensor.
    pub fn f32(name: impl Into<String>, shape: &[usize], data: Vec<f32>) -> Self {
        Self {
            name: name.into(),
            shape: shape.to_vec(),
            data: TensorData::F32(data),
        }
    }

    /// An `I64` tensor.
    pub fn i64(name: impl Into<String>, shape: &[usize], data: Vec<i64>) -> Self {
        Self {
            name: name.into(),
            shape: shape.to_vec(),
            data: TensorData::I64(data),
        }
    }

    /// The elements as `f32`, or a dtype error.
    pub fn as_f32(&self) -> Result<&[f32]> {
        match &self.data {
            TensorData::F32(v) => Ok(v),
            TensorData::I64(_) => Err(NnError::Dtype {
                name: self.name.clone(),
                expected: "F32",
                found: "I64".into(),
            }),
        }
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> NnError + '_ {
    move |source| NnError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Serialises tensors (and optional string metadata) to safetensors bytes.
pub fn to_bytes(
    tensors: &[NamedTensor],
    metadata: Option<HashMap<String, String>>,
) -> Result<Vec<u8>> {
    let bytes: Vec<Vec<u8>> = tensors
        .iter()
        .map(|t| match &t.data {
            TensorData::F32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            TensorData::I64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        })
        .collect();
    let mut views = Vec::with_capacity(tensors.len());
    for (t, b) in tensors.iter().zip(&bytes) {
        let dtype = match t.data {
            TensorData::F32(_) => Dtype::F32,
            TensorData::I64(_) => Dtype::I64,
        };
        views.push((t.name.clone(), TensorView::new(dtype, t.shape.clone(), b)?));
    }
    Ok(safetensors::serialize(views, &metadata)?)
}

/// Parses safetensors bytes into tensors (F32 and I64 only) and metadata, in file order.
pub fn from_bytes(bytes: &[u8]) -> Result<(Vec<NamedTensor>, HashMap<String, String>)> {
    let st = SafeTensors::deserialize(bytes)?;
    let (_, meta) = SafeTensors::read_metadata(bytes)?;
    let metadata = meta.metadata().clone().unwrap_or_default();
    let mut out = Vec::new();
    let mut names: Vec<String> = st.names().into_iter().cloned().collect();
    names.sort();
    for name in names {
        let view = st.tensor(&name)?;
        let shape = view.shape().to_vec();
        // The payload may be unaligned inside the file: decode bytewise.
        let data = match view.dtype() {
            Dtype::F32 => TensorData::F32(
                view.data()
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect(),
            ),
            Dtype::I64 => TensorData::I64(
                view.data()
                    .chunks_exact(8)
                    .map(|c| i64::from_le_bytes(c.try_into().expect("chunk of 8")))
                    .collect(),
            ),
            other => {
                return Err(NnError::Dtype {
                    name,
                    expected: "F32 or I64",
                    found: format!("{other:?}"),
                })
            }
        };
        out.push(NamedTensor { name, shape, data });
    }
    Ok((out, metadata))
}

/// Writes tensors to `path` atomically (temporary file in the same directory, then rename).
pub fn write_safetensors(
    path: &Path,
    tensors: &[NamedTensor],
    metadata: Option<HashMap<String, String>>,
) -> Result<()> {
    let bytes = to_bytes(tensors, metadata)?;
    let file_name = path.file_name().ok_or_else(|| {
        NnError::InvalidArgument(format!("{} is not a file path", path.display()))
    })?;
    let tmp = path.with_file_name(format!(".{}.tmp", file_name.to_string_lossy()));
    std::fs::write(&tmp, &bytes).map_err(io_err(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io_err(path))?;
    Ok(())
}

/// Reads every tensor of a safetensors file.
pub fn read_safetensors(path: &Path) -> Result<(Vec<NamedTensor>, HashMap<String, String>)> {
    let bytes = std::fs::read(path).map_err(io_err(path))?;
    from_bytes(&bytes)
}

/// The store's parameters as named tensors (`grads = true` takes the gradients instead, under
/// the same names).
pub fn param_tensors(ps: &ParamStore, grads: bool) -> Vec<NamedTensor> {
    ps.ids()
        .map(|id| {
            let data = if grads { ps.grad(id) } else { ps.value(id) };
            NamedTensor::f32(ps.name(id), ps.shape(id), data.to_vec())
        })
        .collect()
}

/// Saves the parameters, plus the Adam state when given, to `path`.
pub fn save_checkpoint(path: &Path, ps: &ParamStore, adam: Option<&Adam>) -> Result<()> {
    let mut tensors = param_tensors(ps, false);
    if let Some(adam) = adam {
        if adam.m.len() != ps.num_scalars() {
            return Err(NnError::LayoutMismatch(
                "Adam state vs parameter store".into(),
            ));
        }
        for id in ps.ids() {
            let r = ps.range(id);
            tensors.push(NamedTensor::f32(
                format!("optim.exp_avg.{}", ps.name(id)),
                ps.shape(id),
                adam.m[r.clone()].to_vec(),
            ));
            tensors.push(NamedTensor::f32(
                format!("optim.exp_avg_sq.{}", ps.name(id)),
                ps.shape(id),
                adam.v[r].to_vec(),
            ));
        }
        tensors.push(NamedTensor::i64("optim.step", &[], vec![adam.step as i64]));
    }
    write_safetensors(path, &tensors, None)
}

fn find<'a>(tensors: &'a [NamedTensor], name: &str, shape: &[usize]) -> Result<&'a [f32]> {
    let t = tensors
        .iter()
        .find(|t| t.name == name)
        .ok_or_else(|| NnError::MissingParam(name.to_string()))?;
    if t.shape != shape {
        return Err(NnError::ParamShape {
            name: name.to_string(),
            expected: shape.to_vec(),
            found: t.shape.clone(),
        });
    }
    t.as_f32()
}

/// Loads parameter values from named tensors into `ps` (every parameter must be present with its
/// shape; extra tensors are ignored).
pub fn load_params_from(ps: &mut ParamStore, tensors: &[NamedTensor]) -> Result<()> {
    let ids: Vec<_> = ps.ids().collect();
    for id in ids {
        let v = find(tensors, ps.name(id), ps.shape(id))?.to_vec();
        ps.value_mut(id).copy_from_slice(&v);
    }
    Ok(())
}

/// Loads a checkpoint written by [`save_checkpoint`]; restores the Adam state too when `adam` is
/// given (then the file must hold it).
pub fn load_checkpoint(path: &Path, ps: &mut ParamStore, adam: Option<&mut Adam>) -> Result<()> {
    let (tensors, _) = read_safetensors(path)?;
    load_params_from(ps, &tensors)?;
    if let Some(adam) = adam {
        if adam.m.len() != ps.num_scalars() {
            return Err(NnError::LayoutMismatch(
                "Adam state vs parameter store".into(),
            ));
        }
        for id in ps.ids() {
            let r = ps.range(id);
            let m = find(
                &tensors,
                &format!("optim.exp_avg.{}", ps.name(id)),
                ps.shape(id),
            )?;
            adam.m[r.clone()].copy_from_slice(m);
            let v = find(
                &tensors,
                &format!("optim.exp_avg_sq.{}", ps.name(id)),
                ps.shape(id),
            )?;
            adam.v[r].copy_from_slice(v);
        }
        let step = tensors
            .iter()
            .find(|t| t.name == "optim.step")
            .ok_or_else(|| NnError::MissingParam("optim.step".into()))?;
        adam.step = match &step.data {
            TensorData::I64(v) if v.len() == 1 && v[0] >= 0 => v[0] as u64,
            _ => {
                return Err(NnError::Dtype {
                    name: "optim.step".into(),
                    expected: "I64 scalar >= 0",
                    found: format!("{:?}", step.shape),
                })
            }
        };
    }
    Ok(())
}
