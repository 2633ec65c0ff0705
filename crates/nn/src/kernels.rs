//! Elementwise math of the hot path: `exp`, `sigmoid` and `tanh` over slices, the functions
//! behind the LSTM/GRU gates and the softplus mixer weights. Scalar `expf`/`tanhf` were a
//! quarter to a third of the time of the Rust frameworks we measured (issue 5), so these are
//! branch-free polynomial approximations, with explicit 16-wide AVX-512 versions picked at run
//! time (`is_x86_feature_detected!`, cached) and the scalar code as the portable fallback.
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

macro_rules! dispatch_slice_fn {
    ($(#[$doc:meta])* $name:ident, $scalar:ident, $wide:ident) => {
        $(#[$doc])*
        pub fn $name(xs: &mut [f32]) {
            #[cfg(target_arch = "x86_64")]
            if has_avx512() {
                // SAFETY: AVX-512F is available (checked at run time).
                unsafe { avx512::map_inplace(xs, avx512::$wide, $scalar) };
                return;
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
    exp_approx,
    exp
);
dispatch_slice_fn!(
    /// In place: `x ← σ(x)` for every element.
    sigmoid_inplace,
    sigmoid_approx,
    sigmoid
);
dispatch_slice_fn!(
    /// In place: `x ← tanh(x)` for every element.
    tanh_inplace,
    tanh_approx,
    tanh
);

/// True when the AVX-512F versions of the kernels run (checked once, then cached).
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn has_avx512() -> bool {
    use std::sync::atomic::{AtomicU8, Ordering};
    // 0 = unknown, 1 = no, 2 = yes.
    static STATE: AtomicU8 = AtomicU8::new(0);
    match STATE.load(Ordering::Relaxed) {
        1 => false,
        2 => true,
        _ => {
            let yes = is_x86_feature_detected!("avx512f");
            STATE.store(if yes { 2 } else { 1 }, Ordering::Relaxed);
            yes
        }
    }
}

/// 16-wide AVX-512 versions of the scalar functions above, with the same operations in the same
/// order (no FMA contraction), so both paths give bit-identical results. The compiler did not
/// vectorise the scalar loops (measured: the LSTM gate kernel ran scalar and took 45% of an
/// update), hence explicit intrinsics.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_op_in_unsafe_fn)]
pub(crate) mod avx512 {
    use std::arch::x86_64::*;

    /// e^x, lane-wise; see [`super::exp_approx`].
    #[target_feature(enable = "avx512f")]
    #[inline]
    pub unsafe fn exp(x: __m512) -> __m512 {
        let s = _mm512_set1_ps;
        let x = _mm512_min_ps(_mm512_max_ps(x, s(-87.0)), s(88.0));
        let magic = s(12_582_912.0);
        let t = _mm512_add_ps(_mm512_mul_ps(x, s(std::f32::consts::LOG2_E)), magic);
        let n = _mm512_sub_ps(t, magic);
        let r = _mm512_sub_ps(
            _mm512_sub_ps(x, _mm512_mul_ps(n, s(0.693_359_4))),
            _mm512_mul_ps(n, s(-2.121_944_4e-4)),
        );
        let mut p = s(1.987_569_1e-4);
        for c in [
            1.398_199_9e-3,
            8.333_452e-3,
            4.166_579_6e-2,
            1.666_666_5e-1,
            0.5,
        ] {
            p = _mm512_add_ps(_mm512_mul_ps(p, r), s(c));
        }
        let er = _mm512_add_ps(
            _mm512_add_ps(_mm512_mul_ps(_mm512_mul_ps(p, r), r), r),
            s(1.0),
        );
        let n_int = _mm512_sub_epi32(
            _mm512_castps_si512(t),
            _mm512_set1_epi32(12_582_912.0f32.to_bits() as i32),
        );
        let scale = _mm512_castsi512_ps(_mm512_slli_epi32::<23>(_mm512_add_epi32(
            n_int,
            _mm512_set1_epi32(127),
        )));
        _mm512_mul_ps(er, scale)
    }

    /// σ(x), lane-wise.
    #[target_feature(enable = "avx512f")]
    #[inline]
    pub unsafe fn sigmoid(x: __m512) -> __m512 {
        let one = _mm512_set1_ps(1.0);
        let e = exp(_mm512_sub_ps(_mm512_setzero_ps(), x));
        _mm512_div_ps(one, _mm512_add_ps(one, e))
    }

    /// tanh(x) = 2σ(2x) − 1, lane-wise.
    #[target_feature(enable = "avx512f")]
    #[inline]
    pub unsafe fn tanh(x: __m512) -> __m512 {
        let one = _mm512_set1_ps(1.0);
        let e = exp(_mm512_mul_ps(_mm512_set1_ps(-2.0), x));
        _mm512_sub_ps(
            _mm512_div_ps(_mm512_set1_ps(2.0), _mm512_add_ps(one, e)),
            one,
        )
    }

    /// Applies `wide` to full 16-lane chunks and `scalar` to the tail.
    #[target_feature(enable = "avx512f")]
    pub unsafe fn map_inplace(
        xs: &mut [f32],
        wide: unsafe fn(__m512) -> __m512,
        scalar: fn(f32) -> f32,
    ) {
        let mut chunks = xs.chunks_exact_mut(16);
        for c in &mut chunks {
            let v = _mm512_loadu_ps(c.as_ptr());
            _mm512_storeu_ps(c.as_mut_ptr(), wide(v));
        }
        for x in chunks.into_remainder() {
            *x = scalar(*x);
        }
    }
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
