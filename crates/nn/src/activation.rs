//! Pointwise nonlinearities with their derivatives: ReLU after the observation encoder, tanh
//! and sigmoid inside recurrent cells, softplus and abs for the monotonic mixing weights of
//! QMIX-style mixers, ELU in hypernetworks. Forward and backward work in place on flat buffers of
//! any shape.

use crate::error::{check_len, Result};
use crate::kernels;

/// A pointwise activation function.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Activation {
    /// f(x) = x.
    Identity,
    /// f(x) = max(x, 0).
    Relu,
    /// f(x) = tanh(x).
    Tanh,
    /// f(x) = 1 / (1 + e^{-x}).
    Sigmoid,
    /// f(x) = ln(1 + e^x) (PyTorch's `softplus` with β = 1; computed stably).
    Softplus,
    /// f(x) = |x| (QMIX's monotonic hypernetwork weights); f'(0) = 0 like PyTorch.
    Abs,
    /// f(x) = x for x > 0, α(e^x − 1) otherwise (PyTorch's `elu`, default α = 1).
    Elu {
        /// Saturation value for negative inputs.
        alpha: f32,
    },
}

impl Activation {
    /// In place: `x ← f(x)`, any shape.
    pub fn forward_inplace(self, x: &mut [f32]) {
        match self {
            Activation::Identity => {}
            Activation::Relu => x.iter_mut().for_each(|v| *v = v.max(0.0)),
            Activation::Tanh => kernels::tanh_inplace(x),
            Activation::Sigmoid => kernels::sigmoid_inplace(x),
            Activation::Softplus => x.iter_mut().for_each(|v| *v = kernels::softplus(*v)),
            Activation::Abs => x.iter_mut().for_each(|v| *v = v.abs()),
            Activation::Elu { alpha } => x.iter_mut().for_each(|v| {
                if *v <= 0.0 {
                    *v = alpha * v.exp_m1();
                }
            }),
        }
    }

    /// `y ← f(x)`; `x` and `y` have the same length.
    pub fn forward(self, x: &[f32], y: &mut [f32]) -> Result<()> {
        check_len("Activation::forward y", x.len(), y.len())?;
        y.copy_from_slice(x);
        self.forward_inplace(y);
        Ok(())
    }

    /// Backward in place: `grad ← grad ⊙ f'(x)`, given the forward input `x` and output `y`
    /// (whichever is cheaper is used: tanh and sigmoid use `y`, abs uses `x`).
    pub fn backward(self, x: &[f32], y: &[f32], grad: &mut [f32]) -> Result<()> {
        check_len("Activation::backward x", grad.len(), x.len())?;
        check_len("Activation::backward y", grad.len(), y.len())?;
        match self {
            Activation::Identity => {}
            // Selects with an unconditional store instead of `if x <= 0 { *g = 0 }`: the
            // compiler vectorises them, and the signs of real pre-activations are random, so the
            // branchy form mispredicted about every other element (≈14 ms vs ≈1 ms for 26112×128
            // values, docs/perf/nn.md). Same results element for element, NaN included.
            Activation::Relu => {
                for (g, &x) in grad.iter_mut().zip(x) {
                    *g = if x <= 0.0 { 0.0 } else { *g };
                }
            }
            Activation::Tanh => {
                for (g, &y) in grad.iter_mut().zip(y) {
                    *g *= 1.0 - y * y;
                }
            }
            Activation::Sigmoid => {
                for (g, &y) in grad.iter_mut().zip(y) {
                    *g *= y * (1.0 - y);
                }
            }
            Activation::Softplus => {
                for (g, &x) in grad.iter_mut().zip(x) {
                    *g *= kernels::sigmoid_approx(x);
                }
            }
            Activation::Abs => {
                for (g, &x) in grad.iter_mut().zip(x) {
                    *g *= if x > 0.0 {
                        1.0
                    } else if x < 0.0 {
                        -1.0
                    } else {
                        0.0
                    };
                }
            }
            Activation::Elu { alpha } => {
                for ((g, &x), &y) in grad.iter_mut().zip(x).zip(y) {
                    *g = if x <= 0.0 { *g * (y + alpha) } else { *g };
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_at_known_points() {
        let x = [-1.0f32, 0.0, 2.0];
        let mut y = [0.0; 3];
        Activation::Relu.forward(&x, &mut y).unwrap();
        assert_eq!(y, [0.0, 0.0, 2.0]);
        Activation::Abs.forward(&x, &mut y).unwrap();
        assert_eq!(y, [1.0, 0.0, 2.0]);
        Activation::Elu { alpha: 1.0 }.forward(&x, &mut y).unwrap();
        assert!((y[0] - ((-1.0f32).exp() - 1.0)).abs() < 1e-7 && y[2] == 2.0);
        Activation::Softplus.forward(&x, &mut y).unwrap();
        assert!((y[2] - (1.0 + 2.0f32.exp()).ln()).abs() < 1e-6);
        assert!(Activation::Relu.forward(&x, &mut [0.0; 2]).is_err());
    }

    #[test]
    fn relu_and_elu_backward_gate_exactly_where_the_input_is_not_positive() {
        let x = [-2.0f32, -0.0, 0.0, 1e-30, 3.0, f32::NAN];
        let mut y = [0.0; 6];
        let mut g = [1.5f32; 6];
        Activation::Relu.backward(&x, &x, &mut g).unwrap();
        // x <= 0 (both zeros included) blocks the gradient; a NaN input passes it, as before.
        assert_eq!(&g[..5], &[0.0, 0.0, 0.0, 1.5, 1.5]);
        assert_eq!(g[5], 1.5);
        let elu = Activation::Elu { alpha: 0.5 };
        elu.forward(&x, &mut y).unwrap();
        let mut g = [2.0f32; 6];
        elu.backward(&x, &y, &mut g).unwrap();
        for k in 0..5 {
            let want = if x[k] <= 0.0 { 2.0 * (y[k] + 0.5) } else { 2.0 };
            assert_eq!(g[k], want, "elu x = {}", x[k]);
        }
    }
}
