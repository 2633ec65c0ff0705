//! A stack of fully connected layers with their activations, keeping what the backward pass
//! needs. Agent encoders and heads, the QMIX hypernetworks and the FC mixer are all such stacks;
//! this file is the one place that chains `pgl_nn::Linear` forward and backward passes.

use pgl_nn::{Activation, Linear, ParamStore};
use rand_chacha::ChaCha8Rng;

use crate::error::LearnError;

/// Layers `x → act_0(L_0 x) → act_1(L_1 ·) → …`, all rows processed at once (`[n, in]`).
#[derive(Clone, Debug)]
pub struct FfStack {
    layers: Vec<(Linear, Activation)>,
}

/// The activations of one forward pass: per layer its input and pre-activation, and the output.
#[derive(Clone, Debug, Default)]
pub struct FfCache {
    pub n: usize,
    inputs: Vec<Vec<f32>>,
    pre: Vec<Vec<f32>>,
    /// `[n, out_dim]`.
    pub out: Vec<f32>,
}

impl FfStack {
    /// Registers `{name}.weight`/`{name}.bias` for each `(name, in, out, activation)`.
    pub fn new(
        ps: &mut ParamStore,
        spec: &[(&str, usize, usize, Activation)],
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, LearnError> {
        let mut layers = Vec::with_capacity(spec.len());
        for &(name, i, o, act) in spec {
            layers.push((Linear::new(ps, name, i, o, true, rng)?, act));
        }
        Ok(Self { layers })
    }

    pub fn in_dim(&self) -> usize {
        self.layers[0].0.in_dim
    }

    pub fn out_dim(&self) -> usize {
        self.layers.last().map(|l| l.0.out_dim).unwrap_or(0)
    }

    /// Forward only: `x [n, in] → [n, out]`.
    pub fn infer(&self, ps: &ParamStore, n: usize, x: &[f32]) -> Result<Vec<f32>, LearnError> {
        let mut cur: Option<Vec<f32>> = None;
        for (lin, act) in &self.layers {
            let mut y = vec![0.0; n * lin.out_dim];
            lin.forward(ps, n, cur.as_deref().unwrap_or(x), &mut y)?;
            act.forward_inplace(&mut y);
            cur = Some(y);
        }
        Ok(cur.unwrap_or_else(|| x.to_vec()))
    }

    /// Forward keeping activations: `x [n, in] → cache.out [n, out]` (`x` is copied into the
    /// cache; [`FfStack::forward_owned`] takes it without a copy).
    pub fn forward(&self, ps: &ParamStore, n: usize, x: &[f32]) -> Result<FfCache, LearnError> {
        self.forward_owned(ps, n, x.to_vec())
    }

    /// [`FfStack::forward`] with the input handed over: it becomes the cache's first layer
    /// input. A ReLU layer's output is computed from its pre-activation in one pass, and an
    /// identity layer keeps no pre-activation (its backward reads none), so no layer copies
    /// its output; the values are those of `forward_inplace`, bit for bit.
    pub fn forward_owned(
        &self,
        ps: &ParamStore,
        n: usize,
        x: Vec<f32>,
    ) -> Result<FfCache, LearnError> {
        let mut cache = FfCache {
            n,
            inputs: Vec::with_capacity(self.layers.len()),
            pre: Vec::with_capacity(self.layers.len()),
            out: Vec::new(),
        };
        let mut cur = x;
        for (lin, act) in &self.layers {
            let mut pre = vec![0.0; n * lin.out_dim];
            lin.forward(ps, n, &cur, &mut pre)?;
            let (pre, y) = match act {
                Activation::Identity => (Vec::new(), pre),
                Activation::Relu => {
                    let y = pre.iter().map(|v| v.max(0.0)).collect();
                    (pre, y)
                }
                _ => {
                    let mut y = pre.clone();
                    act.forward_inplace(&mut y);
                    (pre, y)
                }
            };
            cache.inputs.push(std::mem::replace(&mut cur, y));
            cache.pre.push(pre);
        }
        cache.out = cur;
        Ok(cache)
    }

    /// Backward of [`FfStack::forward`]: accumulates parameter gradients and returns
    /// `dx [n, in]` when `want_dx`.
    pub fn backward(
        &self,
        ps: &mut ParamStore,
        cache: &FfCache,
        dy: &[f32],
        want_dx: bool,
    ) -> Result<Option<Vec<f32>>, LearnError> {
        let n = cache.n;
        // The gradient w.r.t. the current layer's output; `None` while it is still `dy`
        // (an identity layer on top leaves it unchanged, so it is not copied).
        let mut grad: Option<Vec<f32>> = None;
        for (k, (lin, act)) in self.layers.iter().enumerate().rev() {
            if *act != Activation::Identity {
                let post = if k + 1 < self.layers.len() {
                    &cache.inputs[k + 1]
                } else {
                    &cache.out
                };
                let g = grad.get_or_insert_with(|| dy.to_vec());
                act.backward(&cache.pre[k], post, g)?;
            }
            let g = grad.as_deref().unwrap_or(dy);
            if k > 0 || want_dx {
                let mut dx = vec![0.0; n * lin.in_dim];
                lin.backward(ps, n, &cache.inputs[k], g, Some(&mut dx))?;
                grad = Some(dx);
            } else {
                lin.backward(ps, n, &cache.inputs[k], g, None)?;
                return Ok(None);
            }
        }
        Ok(Some(grad.unwrap_or_else(|| dy.to_vec())))
    }
}
