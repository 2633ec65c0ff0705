//! `pgl-nn`: a small neural-network core for recurrent multi-agent RL on CPU, in the spirit of
//! llm.c — every layer's forward and backward written out in plain Rust, checked against finite
//! differences and PyTorch. It sits between the replay buffer and the learner in the data flow
//! (see ARCHITECTURE.md): the learner (`pgl-learn`) builds its agent networks and mixers from these
//! layers, runs forward/backward on padded episode batches `[T, B, F]`, and steps Adam. It knows
//! nothing of UAVs.
//!
//! Pieces: [`ParamStore`] (named parameters + gradients, target updates, clipping),
//! [`Linear`], [`LayerNorm`], [`init::orthogonal`], [`Activation`], [`Lstm`] and [`Gru`]
//! unrolled over time, [`heads`] (gather, masked
//! max, TD losses), [`policy`] (masked categorical policy, PPO losses), [`Adam`] and [`LrSchedule`],
//! [`io`] (safetensors), [`gradcheck`], and [`reference`] (the recurrent QMIX update of
//! `torch_reference.py`, used by the parity test, the benchmarks and `pglqmix debug dump-update`).
//! Conventions: row-major `f32`, time-major sequences, PyTorch weight layouts; see docs/NN.md.

pub mod activation;
pub mod error;
mod gates;
pub mod gemm;
#[cfg(target_arch = "x86_64")]
mod gemm_avx2;
#[cfg(target_arch = "x86_64")]
mod gemm_avx512;
pub mod gradcheck;
pub mod gru;
pub mod heads;
pub mod init;
pub mod io;
pub mod kernels;
pub mod layernorm;
pub mod linear;
pub mod lstm;
mod lstm_infer;
pub mod optim;
pub mod par;
pub mod params;
pub mod policy;
pub mod reference;
pub mod simd;

pub use activation::Activation;
pub use error::{NnError, Result};
pub use gru::{Gru, GruCache};
pub use heads::TdLoss;
pub use layernorm::LayerNorm;
pub use linear::Linear;
pub use lstm::{Lstm, LstmCache};
pub use optim::{Adam, AdamConfig, LrSchedule};
pub use params::{Init, ParamId, ParamStore, ValuesStamp};
