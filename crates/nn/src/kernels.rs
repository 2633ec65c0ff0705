//! Elementwise math of the hot path: `exp`, `sigmoid` and `tanh` over slices, the functions
//! behind the LSTM/GRU gates and the softplus mixer weights. Scalar `expf`/`tanhf` were a
//! quarter to a third of the time of the Rust frameworks we measured (issue 5), so these are
//! branch-free polynomial approximations, with 16-wide AVX-512 and 8-wide AVX2 versions picked at
//! run time ([`crate::simd`]) and the scalar code as the portable fallback.
//!
//! Accuracy: `exp` has a relative error below 2e-7 on [-87, 88] (Cephes-style range reduction
//! x = n·ln2 + r and a degree-6 polynomial on |r| ≤ ln2/2); `sigmoid` and `tanh` built on it have
//! absolute errors below 3e-7. Every dispatch path evaluates the same operations in the same order,
//! so results are identical whichever is taken (FMA contraction is not applied implicitly).

use crate::simd::{simd, Simd};
#[cfg(target_arch = "x86_64")]
use crate::simd::{F32x16, F32x8, Lanes};

/// exp(x) for one value, branch-free (clamped to the finite f32 range).
#[inline(always)]
pub fn exp_approx(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    // ln 2 split in a high part exact in f32 and a low correction (Cody–Waite).
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // min/max rather than `clamp`, and the exponent taken from the bits of the rounded value
    // rather than an `as i32` cast (which is saturating and NaN-checked in Rust): both keep the
    // loop free of branches, so it vectorises.
    #[allow(clippy::manual_clamp)] // clamp's NaN/ordering checks would block vectorisation
    let x = x.max(-87.0).min(88.0);
    // Round to nearest with the 1.5·2^23 trick: `t`'s low mantissa bits then hold n.
    const MAGIC: f32 = 12_582_912.0;
    let t = x * LOG2E + MAGIC;
    let n = t - MAGIC;
    let r = x - n * LN2_HI - n * LN2_LO;
    // exp(r) on |r| <= ln2/2: Taylor-like minimax coefficients (Cephes expf).
    let p = 1.987_569_1e-4_f32;
    let p = p * r + 1.398_199_9e-3;
    let p = p * r + 8.333_452e-3;
    let p = p * r + 4.166_579_6e-2;
    let p = p * r + 1.666_666_5e-1;
    let p = p * r + 0.5;
    let er = p * r * r + r + 1.0;
    // 2^n via the exponent bits; n is in [-126, 127] after the clamp.
    let n_int = t.to_bits().wrapping_sub(MAGIC.to_bits()) as i32;
    let scale = f32::from_bits(((n_int + 127) as u32) << 23);
    er * scale
}

/// σ(x) = 1 / (1 + e^{-x}).
#[inline(always)]
pub fn sigmoid_approx(x: f32) -> f32 {
    1.0 / (1.0 + exp_approx(-x))
}

/// tanh(x) = 2σ(2x) − 1 (absolute error below 3e-7).
#[inline(always)]
pub fn tanh_approx(x: f32) -> f32 {
    2.0 / (1.0 + exp_approx(-2.0 * x)) - 1.0
}

/// softplus(x) = ln(1 + e^x), computed stably as max(x, 0) + ln(1 + e^{-|x|}).
#[inline(always)]
pub fn softplus(x: f32) -> f32 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

/// An element-wise function in its scalar and its vector form (the same operations).
pub(crate) trait Elementwise {
    fn scalar(x: f32) -> f32;
    /// # Safety
    /// As [`crate::simd::exp`].
    #[cfg(target_arch = "x86_64")]
    unsafe fn wide<V: Lanes>(v: V) -> V;
}

macro_rules! elementwise {
    ($t:ident, $scalar:ident, $wide:ident) => {
        pub(crate) struct $t;
        impl Elementwise for $t {
            #[inline(always)]
            fn scalar(x: f32) -> f32 {
                $scalar(x)
            }
            #[cfg(target_arch = "x86_64")]
            #[inline(always)]
            unsafe fn wide<V: Lanes>(v: V) -> V {
                // SAFETY: the caller's contract (the feature of `V` is enabled).
                unsafe { crate::simd::$wide(v) }
            }
        }
    };
}
elementwise!(Exp, exp_approx, exp);
elementwise!(Sigmoid, sigmoid_approx, sigmoid);
elementwise!(Tanh, tanh_approx, tanh);

/// `x ← F(x)` over a slice on the given level (full vectors, then the scalar tail).
pub(crate) fn map_at<F: Elementwise>(level: Simd, xs: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    match level {
        // SAFETY: `level` is at most the CPU's (`simd()` / `Simd::available()`).
        Simd::Avx512 => return unsafe { map_avx512::<F>(xs) },
        Simd::Avx2 => return unsafe { map_avx2::<F>(xs) },
        Simd::Scalar => {}
    }
    let _ = level;
    for x in xs.iter_mut() {
        *x = F::scalar(*x);
    }
}

#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn map_lanes<V: Lanes, F: Elementwise>(xs: &mut [f32]) {
    let mut chunks = xs.chunks_exact_mut(V::N);
    for c in &mut chunks {
        // SAFETY: `c` holds exactly V::N floats; the feature is enabled by the caller.
        unsafe { F::wide(V::load(c.as_ptr())).store(c.as_mut_ptr()) };
    }
    for x in chunks.into_remainder() {
        *x = F::scalar(*x);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn map_avx512<F: Elementwise>(xs: &mut [f32]) {
    // SAFETY: AVX-512F is enabled here.
    unsafe { map_lanes::<F32x16, F>(xs) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn map_avx2<F: Elementwise>(xs: &mut [f32]) {
    // SAFETY: AVX2 is enabled here.
    unsafe { map_lanes::<F32x8, F>(xs) }
}

/// In place: `x ← e^x` for every element.
pub fn exp_inplace(xs: &mut [f32]) {
    map_at::<Exp>(simd(), xs)
}

/// In place: `x ← σ(x)` for every element.
pub fn sigmoid_inplace(xs: &mut [f32]) {
    map_at::<Sigmoid>(simd(), xs)
}

/// In place: `x ← tanh(x)` for every element.
pub fn tanh_inplace(xs: &mut [f32]) {
    map_at::<Tanh>(simd(), xs)
}

/// `out[i] = tanh(x[i])` (not in place), for the cell-state nonlinearity.
pub fn tanh_into(x: &[f32], out: &mut [f32]) {
    out.copy_from_slice(x);
    tanh_inplace(out);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_matches_std_to_relative_2e7() {
        let mut worst = 0.0f64;
        let mut x = -87.0f32;
        while x < 88.0 {
            let want = (x as f64).exp();
            let got = exp_approx(x) as f64;
            worst = worst.max(((got - want) / want).abs());
            x += 0.0137;
        }
        assert!(worst < 2e-7, "worst relative error {worst}");
    }

    #[test]
    fn sigmoid_and_tanh_match_std_and_saturate() {
        let xs: Vec<f32> = (-2000..=2000).map(|i| i as f32 * 0.01).collect();
        let mut s = xs.clone();
        sigmoid_inplace(&mut s);
        let mut t = xs.clone();
        tanh_inplace(&mut t);
        for ((x, s), t) in xs.iter().zip(&s).zip(&t) {
            let ws = 1.0 / (1.0 + (-(*x as f64)).exp());
            assert!(
                (*s as f64 - ws).abs() < 3e-7,
                "sigmoid({x}) = {s}, want {ws}"
            );
            let wt = (*x as f64).tanh();
            assert!((*t as f64 - wt).abs() < 3e-7, "tanh({x}) = {t}, want {wt}");
        }
        assert_eq!(sigmoid_approx(1e4), 1.0);
        assert!(sigmoid_approx(-1e4) < 1e-37);
        assert_eq!(tanh_approx(1e4), 1.0);
        assert_eq!(tanh_approx(-1e4), -1.0);
        assert!(exp_approx(f32::NEG_INFINITY) >= 0.0);
    }

    fn check_level<F: Elementwise>(level: Simd, xs: &[f32]) {
        let mut v = xs.to_vec();
        map_at::<F>(level, &mut v);
        for (x, v) in xs.iter().zip(&v) {
            assert_eq!(v.to_bits(), F::scalar(*x).to_bits(), "{level:?} at {x}");
        }
    }

    #[test]
    fn every_level_equals_the_scalar_path_bit_for_bit() {
        // 1037 = 64·16 + 13: full vectors of both widths and a scalar tail.
        let xs: Vec<f32> = (0..1037).map(|i| (i as f32 * 0.731).sin() * 90.0).collect();
        for level in Simd::available() {
            check_level::<Exp>(level, &xs);
            check_level::<Sigmoid>(level, &xs);
            check_level::<Tanh>(level, &xs);
        }
    }

    #[test]
    fn softplus_is_stable_at_extremes() {
        assert_eq!(softplus(100.0), 100.0);
        assert!(softplus(-100.0) > 0.0 && softplus(-100.0) < 1e-40);
        assert!((softplus(0.0) - std::f32::consts::LN_2).abs() < 1e-7);
    }
}
