//! The parameter store: every trainable tensor of a model, by stable name, in one flat `f32`
//! buffer with a gradient buffer of the same layout. Layers hold only [`ParamId`]s and read their
//! weights from whichever store they are given, so the online and the target network are two
//! stores of one layout driven by the same layer structs. Flat storage makes the whole-model
//! operations (zero_grad, global-norm clipping, Adam, Polyak and hard target updates,
//! checkpointing) single loops over contiguous memory.
//!
//! Names follow PyTorch's `state_dict` keys (`agent.fc1.weight`, `agent.cell.weight_ih`, ...), so
//! a checkpoint written by [`crate::io`] loads into the equivalent `torch.nn.Module` unchanged.

use std::collections::HashMap;

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::error::{NnError, Result};

/// Handle to one parameter tensor of a [`ParamStore`]; valid for every store of the same layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ParamId(pub(crate) usize);

/// How a new parameter is initialised.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Init {
    /// All zeros.
    Zeros,
    /// A constant value.
    Constant(f32),
    /// Uniform on `[-bound, bound]`. PyTorch's default for `nn.Linear` (weight and bias) is
    /// `bound = 1/sqrt(fan_in)`; for `nn.LSTMCell`/`nn.GRUCell` it is `1/sqrt(hidden)`.
    Uniform(f32),
}

#[derive(Clone, Debug)]
struct Entry {
    name: String,
    shape: Vec<usize>,
    offset: usize,
    len: usize,
}

/// Named `f32` parameters and their gradients, stored flat in registration order.
#[derive(Debug)]
pub struct ParamStore {
    entries: Vec<Entry>,
    by_name: HashMap<String, usize>,
    values: Vec<f32>,
    grads: Vec<f32>,
    /// Which values these are: see [`ValuesStamp`].
    stamp: ValuesStamp,
}

/// Names one state of a store's values: a process-unique id of the store (a clone gets a new
/// one) and how many times its values have been handed out for writing. Every method that can
/// change a value moves the stamp, so two equal stamps mean the same values and anything
/// derived from them (the packed weights of [`crate::gemm::PackedB::pack_param`]) is still
/// valid. Gradients do not move it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ValuesStamp {
    store: u64,
    generation: u64,
}

impl ValuesStamp {
    fn fresh() -> Self {
        static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
        Self {
            store: NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            generation: 0,
        }
    }
}

impl Default for ParamStore {
    fn default() -> Self {
        Self {
            entries: Vec::new(),
            by_name: HashMap::new(),
            values: Vec::new(),
            grads: Vec::new(),
            stamp: ValuesStamp::fresh(),
        }
    }
}

impl Clone for ParamStore {
    fn clone(&self) -> Self {
        Self {
            entries: self.entries.clone(),
            by_name: self.by_name.clone(),
            values: self.values.clone(),
            grads: self.grads.clone(),
            stamp: ValuesStamp::fresh(),
        }
    }
}

impl ParamStore {
    /// An empty store.
    pub fn new() -> Self {
        Self::default()
    }

    /// The current state of the values (see [`ValuesStamp`]).
    pub fn stamp(&self) -> ValuesStamp {
        self.stamp
    }

    /// Marks the values as (possibly) changed: called by every method that lends them out
    /// mutably or writes them.
    fn touch(&mut self) {
        self.stamp.generation += 1;
    }

    /// Registers a parameter `name` of `shape`, initialised with `init` drawn from `rng`.
    pub fn add(
        &mut self,
        name: &str,
        shape: &[usize],
        init: Init,
        rng: &mut ChaCha8Rng,
    ) -> Result<ParamId> {
        if self.by_name.contains_key(name) {
            return Err(NnError::DuplicateParam(name.to_string()));
        }
        let len: usize = shape.iter().product();
        let offset = self.values.len();
        self.touch();
        match init {
            Init::Zeros => self.values.resize(offset + len, 0.0),
            Init::Constant(c) => self.values.resize(offset + len, c),
            Init::Uniform(bound) => {
                if !(bound.is_finite() && bound >= 0.0) {
                    return Err(NnError::InvalidArgument(format!(
                        "uniform init bound {bound} for `{name}`"
                    )));
                }
                self.values.reserve(len);
                for _ in 0..len {
                    self.values.push(rng.gen_range(-bound..=bound));
                }
            }
        }
        self.grads.resize(offset + len, 0.0);
        let idx = self.entries.len();
        self.entries.push(Entry {
            name: name.to_string(),
            shape: shape.to_vec(),
            offset,
            len,
        });
        self.by_name.insert(name.to_string(), idx);
        Ok(ParamId(idx))
    }

    /// Number of parameter tensors.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True when no parameter is registered.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Total number of scalar parameters.
    pub fn num_scalars(&self) -> usize {
        self.values.len()
    }

    /// The ids of all parameters, in registration order.
    pub fn ids(&self) -> impl Iterator<Item = ParamId> + '_ {
        (0..self.entries.len()).map(ParamId)
    }

    /// Looks a parameter up by name.
    pub fn id(&self, name: &str) -> Result<ParamId> {
        self.by_name
            .get(name)
            .map(|&i| ParamId(i))
            .ok_or_else(|| NnError::MissingParam(name.to_string()))
    }

    /// The parameter's name.
    pub fn name(&self, id: ParamId) -> &str {
        &self.entries[id.0].name
    }

    /// The parameter's shape.
    pub fn shape(&self, id: ParamId) -> &[usize] {
        &self.entries[id.0].shape
    }

    /// Where the parameter lies in the flat [`ParamStore::values`] / [`ParamStore::grads`]
    /// buffers (and in any per-scalar state of the same layout, such as Adam's moments).
    pub fn range(&self, id: ParamId) -> std::ops::Range<usize> {
        let e = &self.entries[id.0];
        e.offset..e.offset + e.len
    }

    /// The parameter's values (row-major).
    pub fn value(&self, id: ParamId) -> &[f32] {
        &self.values[self.range(id)]
    }

    /// Mutable values of one parameter.
    pub fn value_mut(&mut self, id: ParamId) -> &mut [f32] {
        self.touch();
        let r = self.range(id);
        &mut self.values[r]
    }

    /// The parameter's accumulated gradient (same shape as the value).
    pub fn grad(&self, id: ParamId) -> &[f32] {
        &self.grads[self.range(id)]
    }

    /// Mutable gradient of one parameter.
    pub fn grad_mut(&mut self, id: ParamId) -> &mut [f32] {
        let r = self.range(id);
        &mut self.grads[r]
    }

    /// The gradients of two different parameters at once, mutable (for two products that
    /// accumulate into them side by side). Panics when `a == b`.
    pub fn two_grads_mut(&mut self, a: ParamId, b: ParamId) -> (&mut [f32], &mut [f32]) {
        let (ra, rb) = (self.range(a), self.range(b));
        assert!(
            ra.end <= rb.start || rb.end <= ra.start,
            "two_grads_mut: the same parameter twice"
        );
        if ra.start < rb.start {
            let (lo, hi) = self.grads.split_at_mut(rb.start);
            (&mut lo[ra], &mut hi[..rb.len()])
        } else {
            let (lo, hi) = self.grads.split_at_mut(ra.start);
            (&mut hi[..ra.len()], &mut lo[rb])
        }
    }

    /// Copies the gradient of `from` onto that of `to` (same length; panics otherwise).
    pub fn copy_grad(&mut self, from: ParamId, to: ParamId) {
        let (rf, rt) = (self.range(from), self.range(to));
        assert_eq!(rf.len(), rt.len(), "copy_grad: lengths differ");
        self.grads.copy_within(rf, rt.start);
    }

    /// The value of one parameter and the gradient of another (or the same) at once: what a
    /// backward pass needs (read the weight, accumulate into a gradient).
    pub fn value_and_grad_mut(&mut self, value: ParamId, grad: ParamId) -> (&[f32], &mut [f32]) {
        let rv = self.range(value);
        let rg = self.range(grad);
        (&self.values[rv], &mut self.grads[rg])
    }

    /// All values, flat, in registration order.
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// All values, flat and mutable.
    pub fn values_mut(&mut self) -> &mut [f32] {
        self.touch();
        &mut self.values
    }

    /// All gradients, flat.
    pub fn grads(&self) -> &[f32] {
        &self.grads
    }

    /// All gradients, flat and mutable.
    pub fn grads_mut(&mut self) -> &mut [f32] {
        &mut self.grads
    }

    /// Values and gradients together (for optimisers).
    pub fn values_and_grads_mut(&mut self) -> (&mut [f32], &mut [f32]) {
        self.touch();
        (&mut self.values, &mut self.grads)
    }

    /// Sets every gradient to zero. Backward passes accumulate (`+=`), so call this once per update.
    pub fn zero_grad(&mut self) {
        self.grads.fill(0.0);
    }

    /// The global L2 norm of all gradients (accumulated in f64).
    pub fn grad_norm(&self) -> f32 {
        self.grads
            .iter()
            .map(|&g| (g as f64) * (g as f64))
            .sum::<f64>()
            .sqrt() as f32
    }

    /// Global-norm clipping with PyTorch's `clip_grad_norm_` semantics: with the total norm `n`,
    /// gradients are scaled by `min(1, max_norm / (n + 1e-6))`. Returns `n` (before clipping).
    pub fn clip_grad_norm(&mut self, max_norm: f32) -> Result<f32> {
        if max_norm.is_nan() || max_norm <= 0.0 {
            return Err(NnError::InvalidArgument(format!(
                "max_norm {max_norm} must be > 0"
            )));
        }
        let norm = self.grad_norm();
        let coef = max_norm / (norm + 1e-6);
        if coef < 1.0 {
            for g in &mut self.grads {
                *g *= coef;
            }
        }
        Ok(norm)
    }

    /// True when `other` has the same names and shapes in the same order.
    pub fn same_layout(&self, other: &ParamStore) -> bool {
        self.entries.len() == other.entries.len()
            && self
                .entries
                .iter()
                .zip(&other.entries)
                .all(|(a, b)| a.name == b.name && a.shape == b.shape)
    }

    fn check_layout(&self, other: &ParamStore) -> Result<()> {
        if self.same_layout(other) {
            Ok(())
        } else {
            Err(NnError::LayoutMismatch(format!(
                "{} tensors / {} scalars vs {} tensors / {} scalars (or names differ)",
                self.len(),
                self.num_scalars(),
                other.len(),
                other.num_scalars()
            )))
        }
    }

    /// Hard target update: copies every value of `source` into `self` (layouts must match).
    pub fn copy_values_from(&mut self, source: &ParamStore) -> Result<()> {
        self.check_layout(source)?;
        self.touch();
        self.values.copy_from_slice(&source.values);
        Ok(())
    }

    /// Soft (Polyak) target update: `self ← (1 − τ)·self + τ·source`, with τ in [0, 1].
    pub fn soft_update_from(&mut self, source: &ParamStore, tau: f32) -> Result<()> {
        self.check_layout(source)?;
        if !(0.0..=1.0).contains(&tau) {
            return Err(NnError::InvalidArgument(format!(
                "tau {tau} must be in [0, 1]"
            )));
        }
        self.touch();
        for (t, s) in self.values.iter_mut().zip(&source.values) {
            *t += tau * (*s - *t);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn store() -> ParamStore {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut ps = ParamStore::new();
        ps.add("a.weight", &[2, 3], Init::Uniform(0.5), &mut rng)
            .unwrap();
        ps.add("a.bias", &[2], Init::Constant(1.0), &mut rng)
            .unwrap();
        ps
    }

    #[test]
    fn names_shapes_and_duplicates() {
        let mut ps = store();
        let w = ps.id("a.weight").unwrap();
        assert_eq!(ps.shape(w), &[2, 3]);
        assert_eq!(ps.value(ps.id("a.bias").unwrap()), &[1.0, 1.0]);
        assert!(ps.value(w).iter().all(|v| v.abs() <= 0.5));
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        assert!(matches!(
            ps.add("a.bias", &[1], Init::Zeros, &mut rng),
            Err(NnError::DuplicateParam(_))
        ));
        assert!(matches!(ps.id("nope"), Err(NnError::MissingParam(_))));
        assert_eq!(ps.num_scalars(), 8);
    }

    #[test]
    fn two_grads_are_each_parameters_own_in_either_order() {
        let mut ps = store();
        let (w, b) = (ps.id("a.weight").unwrap(), ps.id("a.bias").unwrap());
        let (gw, gb) = ps.two_grads_mut(w, b);
        assert_eq!((gw.len(), gb.len()), (6, 2));
        gw.fill(1.0);
        gb.fill(2.0);
        let (gb, gw) = ps.two_grads_mut(b, w);
        assert_eq!((gb.len(), gw.len()), (2, 6));
        gb[1] += 1.0;
        gw[0] += 1.0;
        assert_eq!(ps.grad(w), &[2.0, 1.0, 1.0, 1.0, 1.0, 1.0]);
        assert_eq!(ps.grad(b), &[2.0, 3.0]);
        let same = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            ps.two_grads_mut(w, w);
        }));
        assert!(same.is_err(), "the same parameter twice panics");
    }

    #[test]
    fn clip_scales_to_max_norm_and_leaves_small_gradients() {
        let mut ps = store();
        ps.grads_mut()
            .copy_from_slice(&[3.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let n = ps.clip_grad_norm(1.0).unwrap();
        assert!((n - 5.0).abs() < 1e-6);
        assert!((ps.grad_norm() - 1.0).abs() < 1e-5);
        let n2 = ps.clip_grad_norm(10.0).unwrap();
        assert!((n2 - 1.0).abs() < 1e-5);
        assert!((ps.grad_norm() - 1.0).abs() < 1e-5);
        assert!(ps.clip_grad_norm(0.0).is_err());
    }

    #[test]
    fn target_updates_hard_and_polyak() {
        let online = store();
        let mut target = online.clone();
        target.values_mut().fill(0.0);
        target.soft_update_from(&online, 0.25).unwrap();
        for (t, o) in target.values().iter().zip(online.values()) {
            assert!((t - 0.25 * o).abs() < 1e-7);
        }
        target.copy_values_from(&online).unwrap();
        assert_eq!(target.values(), online.values());
        assert!(target.soft_update_from(&online, 1.5).is_err());
        let other = ParamStore::new();
        assert!(target.copy_values_from(&other).is_err());
    }
}
