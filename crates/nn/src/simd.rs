//! Which vector instructions the element-wise kernels use, and those kernels written once for
//! every vector width. The gate nonlinearities of the LSTM/GRU steps and the slice functions of
//! [`crate::kernels`] run 16 lanes wide with AVX-512F, 8 lanes wide with AVX2 (+FMA on the CPU,
//! which the GEMM fallback uses), or scalar. The level is the best the CPU has, detected once at
//! run time, unless `PGL_NN_SIMD` asks for a lower one (`avx512`, `avx2`, `scalar`, or `auto`),
//! which is how every path is measured and tested on one machine (docs/perf/nn.md).
//!
//! Every level evaluates the same operations in the same order as the scalar code (no FMA
//! contraction), so an element-wise kernel gives the same bits on every level. The GEMM is
//! another matter: without AVX-512 it is `matrixmultiply`'s (docs/perf/nn.md), whose sums are
//! grouped differently, so whole updates agree across levels only to rounding.

use std::sync::atomic::{AtomicU8, Ordering};

/// An instruction-set level of the element-wise kernels, lowest first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Simd {
    /// Plain Rust, on every CPU.
    Scalar,
    /// 8 lanes (x86-64 with AVX2 and FMA).
    Avx2,
    /// 16 lanes (x86-64 with AVX-512F); also selects the crate's own GEMM kernel.
    Avx512,
}

/// The environment variable that caps the level.
pub const SIMD_ENV: &str = "PGL_NN_SIMD";

impl Simd {
    /// Every level, lowest first.
    pub const ALL: [Simd; 3] = [Simd::Scalar, Simd::Avx2, Simd::Avx512];

    /// The value `PGL_NN_SIMD` takes for this level.
    pub fn name(self) -> &'static str {
        match self {
            Simd::Scalar => "scalar",
            Simd::Avx2 => "avx2",
            Simd::Avx512 => "avx512",
        }
    }

    /// The best level this CPU supports.
    pub fn detected() -> Simd {
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx512f") {
                return Simd::Avx512;
            }
            if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                return Simd::Avx2;
            }
        }
        Simd::Scalar
    }

    /// The levels this CPU can run, lowest first.
    pub fn available() -> Vec<Simd> {
        let best = Simd::detected();
        Simd::ALL.into_iter().filter(|l| *l <= best).collect()
    }
}

/// The level `value` (a `PGL_NN_SIMD` setting; `None`, empty or `auto` for the CPU's best) selects on
/// this CPU, or an error naming the variable, the value and the values allowed here.
pub fn simd_from_setting(value: Option<&str>) -> Result<Simd, String> {
    let best = Simd::detected();
    let allowed = || {
        let mut names = vec!["auto"];
        names.extend(Simd::available().into_iter().rev().map(Simd::name));
        names.join(", ")
    };
    let Some(v) = value.map(str::trim) else {
        return Ok(best);
    };
    if v.is_empty() || v.eq_ignore_ascii_case("auto") {
        return Ok(best);
    }
    match Simd::ALL.into_iter().find(|l| l.name().eq_ignore_ascii_case(v)) {
        Some(l) if l <= best => Ok(l),
        Some(l) => Err(format!(
            "{SIMD_ENV} = {v:?}: this CPU cannot run the {} kernels (its best is {}); allowed here: {}",
            l.name(),
            best.name(),
            allowed()
        )),
        None => Err(format!(
            "{SIMD_ENV} = {v:?} is not a level; allowed here: {}",
            allowed()
        )),
    }
}

/// Checks `PGL_NN_SIMD` as the process sees it (binaries call this at start to fail early with
/// a clear message; [`simd`] itself falls back to the CPU's best on a bad value).
pub fn check_env() -> Result<Simd, String> {
    simd_from_setting(std::env::var(SIMD_ENV).ok().as_deref())
}

/// The level in use (checked once, then cached): the CPU's best, capped by `PGL_NN_SIMD`.
#[inline]
pub fn simd() -> Simd {
    // 0 = unknown, else 1 + the level's index in `Simd::ALL`.
    static STATE: AtomicU8 = AtomicU8::new(0);
    match STATE.load(Ordering::Relaxed) {
        0 => {
            let l = check_env().unwrap_or_else(|_| Simd::detected());
            STATE.store(1 + l as u8, Ordering::Relaxed);
            l
        }
        s => Simd::ALL[(s - 1) as usize],
    }
}

/// The kernels in use, for run provenance: `simd LEVEL, gemm avx512|avx2|matrixmultiply`.
pub fn kernels_in_use() -> String {
    format!(
        "simd {}, gemm {}",
        simd().name(),
        crate::gemm::kernel_name()
    )
}

#[cfg(target_arch = "x86_64")]
pub(crate) use lanes::{F32x16, F32x8, Lanes};

/// A vector of `f32` lanes and the handful of operations the kernels need, implemented for
/// AVX-512 (`F32x16`) and AVX2 (`F32x8`). The methods are `#[inline(always)]` so that, inlined
/// into a function compiled with the matching `#[target_feature]`, each becomes one instruction.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_op_in_unsafe_fn)]
mod lanes {
    use std::arch::x86_64::*;

    /// # Safety
    /// Every method needs the CPU feature of its type and is only called from functions
    /// compiled with that feature enabled; `load`/`store` need `N` valid floats at the pointer.
    pub(crate) trait Lanes: Copy {
        /// Lanes per vector.
        const N: usize;
        unsafe fn load(p: *const f32) -> Self;
        unsafe fn store(self, p: *mut f32);
        unsafe fn splat(x: f32) -> Self;
        unsafe fn add(self, o: Self) -> Self;
        unsafe fn sub(self, o: Self) -> Self;
        unsafe fn mul(self, o: Self) -> Self;
        unsafe fn div(self, o: Self) -> Self;
        unsafe fn min(self, o: Self) -> Self;
        unsafe fn max(self, o: Self) -> Self;
        /// 2^n for `t = n + 1.5·2^23` (the rounding trick of [`super::exp`]): the low mantissa
        /// bits of `t` hold n, which becomes the exponent field.
        unsafe fn pow2_of_rounded(t: Self) -> Self;
    }

    #[derive(Clone, Copy)]
    pub(crate) struct F32x16(__m512);
    #[derive(Clone, Copy)]
    pub(crate) struct F32x8(__m256);

    macro_rules! impl_lanes {
        ($t:ident, $n:expr, $ps:ident, $si:ident,
         $load:ident, $store:ident, $set1:ident, $add:ident, $sub:ident, $mul:ident, $div:ident,
         $min:ident, $max:ident, $cast_si:ident, $cast_ps:ident, $sub_i:ident, $add_i:ident,
         $set1_i:ident, $slli:ident) => {
            impl Lanes for $t {
                const N: usize = $n;
                #[inline(always)]
                unsafe fn load(p: *const f32) -> Self {
                    $t($load(p))
                }
                #[inline(always)]
                unsafe fn store(self, p: *mut f32) {
                    $store(p, self.0)
                }
                #[inline(always)]
                unsafe fn splat(x: f32) -> Self {
                    $t($set1(x))
                }
                #[inline(always)]
                unsafe fn add(self, o: Self) -> Self {
                    $t($add(self.0, o.0))
                }
                #[inline(always)]
                unsafe fn sub(self, o: Self) -> Self {
                    $t($sub(self.0, o.0))
                }
                #[inline(always)]
                unsafe fn mul(self, o: Self) -> Self {
                    $t($mul(self.0, o.0))
                }
                #[inline(always)]
                unsafe fn div(self, o: Self) -> Self {
                    $t($div(self.0, o.0))
                }
                #[inline(always)]
                unsafe fn min(self, o: Self) -> Self {
                    $t($min(self.0, o.0))
                }
                #[inline(always)]
                unsafe fn max(self, o: Self) -> Self {
                    $t($max(self.0, o.0))
                }
                #[inline(always)]
                unsafe fn pow2_of_rounded(t: Self) -> Self {
                    let magic = $set1_i(12_582_912.0f32.to_bits() as i32);
                    let n = $sub_i($cast_si(t.0), magic);
                    $t($cast_ps($slli::<23>($add_i(n, $set1_i(127)))))
                }
            }
        };
    }

    impl_lanes!(
        F32x16,
        16,
        __m512,
        __m512i,
        _mm512_loadu_ps,
        _mm512_storeu_ps,
        _mm512_set1_ps,
        _mm512_add_ps,
        _mm512_sub_ps,
        _mm512_mul_ps,
        _mm512_div_ps,
        _mm512_min_ps,
        _mm512_max_ps,
        _mm512_castps_si512,
        _mm512_castsi512_ps,
        _mm512_sub_epi32,
        _mm512_add_epi32,
        _mm512_set1_epi32,
        _mm512_slli_epi32
    );
    impl_lanes!(
        F32x8,
        8,
        __m256,
        __m256i,
        _mm256_loadu_ps,
        _mm256_storeu_ps,
        _mm256_set1_ps,
        _mm256_add_ps,
        _mm256_sub_ps,
        _mm256_mul_ps,
        _mm256_div_ps,
        _mm256_min_ps,
        _mm256_max_ps,
        _mm256_castps_si256,
        _mm256_castsi256_ps,
        _mm256_sub_epi32,
        _mm256_add_epi32,
        _mm256_set1_epi32,
        _mm256_slli_epi32
    );
}

/// e^x lane-wise: [`crate::kernels::exp_approx`] with the same operations in the same order.
///
/// # Safety
/// The CPU feature of `V` is available and the caller is compiled with it.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(unsafe_op_in_unsafe_fn)]
pub(crate) unsafe fn exp<V: Lanes>(x: V) -> V {
    let s = V::splat;
    let x = x.max(s(-87.0)).min(s(88.0));
    let magic = s(12_582_912.0);
    let t = x.mul(s(std::f32::consts::LOG2_E)).add(magic);
    let n = t.sub(magic);
    let r = x.sub(n.mul(s(0.693_359_4))).sub(n.mul(s(-2.121_944_4e-4)));
    let mut p = s(1.987_569_1e-4);
    for c in [
        1.398_199_9e-3,
        8.333_452e-3,
        4.166_579_6e-2,
        1.666_666_5e-1,
        0.5,
    ] {
        p = p.mul(r).add(s(c));
    }
    let er = p.mul(r).mul(r).add(r).add(s(1.0));
    er.mul(V::pow2_of_rounded(t))
}

/// σ(x) = 1 / (1 + e^{-x}) lane-wise.
///
/// # Safety
/// As [`exp`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(unsafe_op_in_unsafe_fn)]
pub(crate) unsafe fn sigmoid<V: Lanes>(x: V) -> V {
    let one = V::splat(1.0);
    one.div(one.add(exp(V::splat(0.0).sub(x))))
}

/// tanh(x) = 2σ(2x) − 1 lane-wise.
///
/// # Safety
/// As [`exp`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(unsafe_op_in_unsafe_fn)]
pub(crate) unsafe fn tanh<V: Lanes>(x: V) -> V {
    let one = V::splat(1.0);
    let e = exp(V::splat(-2.0).mul(x));
    V::splat(2.0).div(one.add(e)).sub(one)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_parse_and_refuse_with_the_allowed_values() {
        let best = Simd::detected();
        assert_eq!(simd_from_setting(None), Ok(best));
        assert_eq!(simd_from_setting(Some("auto")), Ok(best));
        assert_eq!(simd_from_setting(Some(" Scalar ")), Ok(Simd::Scalar));
        let e = simd_from_setting(Some("sse9")).unwrap_err();
        assert!(
            e.contains("PGL_NN_SIMD = \"sse9\"") && e.contains("auto"),
            "{e}"
        );
        assert!(e.contains("scalar"), "{e}");
        for l in Simd::ALL {
            let r = simd_from_setting(Some(l.name()));
            if l <= best {
                assert_eq!(r, Ok(l));
            } else {
                let e = r.unwrap_err();
                assert!(e.contains(l.name()) && e.contains(best.name()), "{e}");
            }
        }
        assert!(Simd::available().contains(&Simd::Scalar));
    }
}
