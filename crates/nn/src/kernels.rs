//! Elementwise math of the hot path: `exp`, `sigmoid` and `tanh` over slices, the functions
//! behind the LSTM/GRU gates and the softplus mixer weights. Scalar `expf`/`tanhf` were a
//! quarter to a third of the time of the Rust frameworks we measured (issue 5), so these are
//! branch-free polynomial approximations written so that LLVM vectorises them; on x86-64 the
//! slice functions are compiled twice, once generic and once with AVX2+FMA enabled, and the
//! faster one is picked at run time (`is_x86_feature_detected!`, cached).
//!
//! Accuracy: `exp` has a relative error below 2e-7 on [-87, 88] (Cephes-style range reduction
//! x = n·ln2 + r and a degree-6 polynomial on |r| ≤ ln2/2); `sigmoid` and `tanh` built on it have
//! absolute errors below 3e-7. Both dispatch paths evaluate the same operations in the same order,
//! so results are identical whichever is taken (FMA contraction is not applied implicitly).

/// exp(x) for one value, branch-free (clamped to the finite f32 range).
#[inline(always)]
pub fn exp_approx(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    // ln 2 split in a high part exact in f32 and a low correction (Cody–Waite).
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    let x = x.clamp(-87.0, 88.0);
    // Round to nearest with the 1.5·2^23 trick: vectorises, unlike `round`.
    const MAGIC: f32 = 12_582_912.0;
    let n = (x * LOG2E + MAGIC) - MAGIC;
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
    let scale = f32::from_bits(((n as i32 + 127) as u32) << 23);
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

macro_rules! dispatch_slice_fn {
    ($(#[$doc:meta])* $name:ident, $scalar:ident) => {
        $(#[$doc])*
        pub fn $name(xs: &mut [f32]) {
            #[cfg(target_arch = "x86_64")]
            {
                if has_avx2_fma() {
                    #[target_feature(enable = "avx2,fma")]
                    unsafe fn wide(xs: &mut [f32]) {
                        for x in xs.iter_mut() {
                            *x = $scalar(*x);
                        }
                    }
                    // SAFETY: the CPU supports AVX2 and FMA (checked at run time).
                    unsafe { wide(xs) };
                    return;
                }
            }
            for x in xs.iter_mut() {
                *x = $scalar(*x);
            }
        }
    };
}

dispatch_slice_fn!(
    /// In place: `x ← e^x` for every element.
    exp_inplace,
    exp_approx
);
dispatch_slice_fn!(
    /// In place: `x ← σ(x)` for every element.
    sigmoid_inplace,
    sigmoid_approx
);
dispatch_slice_fn!(
    /// In place: `x ← tanh(x)` for every element.
    tanh_inplace,
    tanh_approx
);

/// `out[i] = tanh(x[i])` (not in place), for the cell-state nonlinearity.
pub fn tanh_into(x: &[f32], out: &mut [f32]) {
    out.copy_from_slice(x);
    tanh_inplace(out);
}

#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn has_avx2_fma() -> bool {
    use std::sync::atomic::{AtomicU8, Ordering};
    // 0 = unknown, 1 = no, 2 = yes. Detection is cheap but not free; cache it.
    static STATE: AtomicU8 = AtomicU8::new(0);
    match STATE.load(Ordering::Relaxed) {
        1 => false,
        2 => true,
        _ => {
            let yes = is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma");
            STATE.store(if yes { 2 } else { 1 }, Ordering::Relaxed);
            yes
        }
    }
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

    #[test]
    fn slice_path_equals_scalar_path() {
        let xs: Vec<f32> = (0..1037).map(|i| (i as f32 * 0.731).sin() * 20.0).collect();
        let mut v = xs.clone();
        sigmoid_inplace(&mut v);
        for (x, v) in xs.iter().zip(&v) {
            assert_eq!(*v, sigmoid_approx(*x));
        }
    }

    #[test]
    fn softplus_is_stable_at_extremes() {
        assert_eq!(softplus(100.0), 100.0);
        assert!(softplus(-100.0) > 0.0 && softplus(-100.0) < 1e-40);
        assert!((softplus(0.0) - std::f32::consts::LN_2).abs() < 1e-7);
    }
}
