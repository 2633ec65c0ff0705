//! The optimiser stage of an update: Adam with PyTorch's exact semantics (bias correction,
//! `eps` added after the bias-corrected square root, optional L2 weight decay) over the flat
//! parameter buffer of a [`ParamStore`], and learning-rate schedules. Gradient clipping and
//! target updates live on the store itself ([`ParamStore::clip_grad_norm`],
//! [`ParamStore::soft_update_from`]).

use crate::error::{NnError, Result};
use crate::params::ParamStore;

/// Adam hyperparameters (PyTorch defaults except the learning rate).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdamConfig {
    /// Learning rate (the paper's Table 1 value is passed in by the learner).
    pub lr: f32,
    /// First-moment decay, default 0.9.
    pub beta1: f32,
    /// Second-moment decay, default 0.999.
    pub beta2: f32,
    /// Denominator epsilon, default 1e-8.
    pub eps: f32,
    /// L2 penalty added to the gradient (PyTorch `weight_decay`), default 0.
    pub weight_decay: f32,
}

impl Default for AdamConfig {
    fn default() -> Self {
        Self {
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.0,
        }
    }
}

/// Adam state: first and second moments per scalar parameter and the step count.
#[derive(Clone, Debug)]
pub struct Adam {
    /// Hyperparameters; `lr` is the base rate that schedules scale.
    pub config: AdamConfig,
    /// First moments (`exp_avg`), same layout as the store.
    pub m: Vec<f32>,
    /// Second moments (`exp_avg_sq`).
    pub v: Vec<f32>,
    /// Number of steps taken so far.
    pub step: u64,
}

impl Adam {
    /// Fresh state for the parameters of `ps`.
    pub fn new(ps: &ParamStore, config: AdamConfig) -> Result<Self> {
        let ok = config.lr >= 0.0
            && (0.0..1.0).contains(&config.beta1)
            && (0.0..1.0).contains(&config.beta2)
            && config.eps >= 0.0
            && config.weight_decay >= 0.0;
        if !ok {
            return Err(NnError::InvalidArgument(format!("Adam config {config:?}")));
        }
        Ok(Self {
            config,
            m: vec![0.0; ps.num_scalars()],
            v: vec![0.0; ps.num_scalars()],
            step: 0,
        })
    }

    /// One update with the configured learning rate.
    pub fn step(&mut self, ps: &mut ParamStore) -> Result<()> {
        self.step_with_lr(ps, self.config.lr)
    }

    /// One update with learning rate `lr` (for schedules), in PyTorch's order of operations:
    /// `m ← β1·m + (1−β1)·g`, `v ← β2·v + (1−β2)·g²`,
    /// `p ← p − (lr / (1−β1ᵗ)) · m / (√v / √(1−β2ᵗ) + eps)`.
    pub fn step_with_lr(&mut self, ps: &mut ParamStore, lr: f32) -> Result<()> {
        if self.m.len() != ps.num_scalars() {
            return Err(NnError::LayoutMismatch(format!(
                "Adam state has {} scalars, store {}",
                self.m.len(),
                ps.num_scalars()
            )));
        }
        self.step += 1;
        let c = self.config;
        let t = self.step as i32;
        let bc1 = 1.0 - c.beta1.powi(t);
        let bc2_sqrt = (1.0 - c.beta2.powi(t)).sqrt();
        let step_size = lr / bc1;
        let (values, grads) = ps.values_and_grads_mut();
        for (((p, &g), m), v) in values
            .iter_mut()
            .zip(grads.iter())
            .zip(self.m.iter_mut())
            .zip(self.v.iter_mut())
        {
            let g = if c.weight_decay != 0.0 {
                g + c.weight_decay * *p
            } else {
                g
            };
            *m = c.beta1 * *m + (1.0 - c.beta1) * g;
            *v = c.beta2 * *v + (1.0 - c.beta2) * g * g;
            let denom = v.sqrt() / bc2_sqrt + c.eps;
            *p -= step_size * *m / denom;
        }
        Ok(())
    }
}

/// A learning-rate schedule: the rate to use at a given update index (0-based).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LrSchedule {
    /// Always `lr`.
    Constant {
        /// The rate.
        lr: f32,
    },
    /// Linear interpolation from `start` to `end` over `steps` updates, then `end`.
    Linear {
        /// Rate at update 0.
        start: f32,
        /// Rate from update `steps` on.
        end: f32,
        /// Length of the ramp.
        steps: u64,
    },
    /// `lr · gamma^(update / every)` (PyTorch `StepLR`).
    Step {
        /// Initial rate.
        lr: f32,
        /// Multiplicative factor per period.
        gamma: f32,
        /// Period in updates (> 0).
        every: u64,
    },
}

impl LrSchedule {
    /// The learning rate at update `k`.
    pub fn at(&self, k: u64) -> f32 {
        match *self {
            LrSchedule::Constant { lr } => lr,
            LrSchedule::Linear { start, end, steps } => {
                if steps == 0 || k >= steps {
                    end
                } else {
                    start + (end - start) * (k as f32 / steps as f32)
                }
            }
            LrSchedule::Step { lr, gamma, every } => lr * gamma.powi((k / every.max(1)) as i32),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Init;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn first_adam_step_moves_each_parameter_by_lr() {
        // With bias correction the first step is lr·g/(|g| + eps') ≈ lr·sign(g).
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut ps = ParamStore::new();
        ps.add("p", &[3], Init::Constant(1.0), &mut rng).unwrap();
        ps.grads_mut().copy_from_slice(&[2.0, -0.5, 0.0]);
        let mut adam = Adam::new(
            &ps,
            AdamConfig {
                lr: 0.1,
                ..Default::default()
            },
        )
        .unwrap();
        adam.step(&mut ps).unwrap();
        let v = ps.values();
        assert!((v[0] - 0.9).abs() < 1e-6 && (v[1] - 1.1).abs() < 1e-6 && v[2] == 1.0);
        assert_eq!(adam.step, 1);
    }

    #[test]
    fn adam_minimises_a_quadratic() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut ps = ParamStore::new();
        let id = ps.add("x", &[2], Init::Constant(3.0), &mut rng).unwrap();
        let mut adam = Adam::new(
            &ps,
            AdamConfig {
                lr: 0.05,
                ..Default::default()
            },
        )
        .unwrap();
        for _ in 0..500 {
            let x = ps.value(id).to_vec();
            ps.grad_mut(id)
                .copy_from_slice(&[2.0 * (x[0] - 1.0), 2.0 * (x[1] + 2.0)]);
            adam.step(&mut ps).unwrap();
        }
        let x = ps.value(id);
        assert!(
            (x[0] - 1.0).abs() < 1e-2 && (x[1] + 2.0).abs() < 1e-2,
            "{x:?}"
        );
    }

    #[test]
    fn schedules() {
        let s = LrSchedule::Linear {
            start: 1.0,
            end: 0.0,
            steps: 4,
        };
        assert_eq!([s.at(0), s.at(2), s.at(4), s.at(9)], [1.0, 0.5, 0.0, 0.0]);
        let s = LrSchedule::Step {
            lr: 1.0,
            gamma: 0.5,
            every: 2,
        };
        assert_eq!([s.at(1), s.at(2), s.at(5)], [1.0, 0.5, 0.25]);
        assert_eq!(LrSchedule::Constant { lr: 0.3 }.at(7), 0.3);
    }
}
