//! The FMA peak of one core on the day's host: independent chains of fused multiply-adds on
//! registers only (no memory traffic), 16 of 512 bits and 12 of 256 bits, in GFLOP/s of the
//! calling thread. (Without AVX-512 there are only 16 ymm registers: 16 chains of 256 bits plus
//! the two operands spilled to the stack and read about half the peak; 12 chains still cover
//! the FMA latency times the FMA ports of current x86 cores, 4 × 2.) It bounds what any f32 product can reach here; docs/perf/nn.md compares the update
//! with it. Needs AVX-512F (and AVX2 + FMA for the second line); prints why not otherwise.
//!
//!   cargo run --release -p pgl-nn --example fma_peak [SECONDS]   (default 1 per width)

use std::time::Instant;

#[cfg(target_arch = "x86_64")]
mod chains {
    use std::arch::x86_64::*;

    /// Chains of the 256-bit line: 12 accumulators and the two operands fit the 16 ymm
    /// registers that AVX2 code has.
    pub const YMM_CHAINS: usize = 12;

    /// `iters` rounds of 16 independent 512-bit FMAs; returns a sum so nothing is elided. Each
    /// chain is `a = a·b + c` with `b < 1`, so it converges (to `c / (1 − b)`) and stays finite
    /// however long it runs.
    #[target_feature(enable = "avx512f")]
    pub unsafe fn zmm(iters: u64) -> f32 {
        let (b, c) = (_mm512_set1_ps(0.999_999_9), _mm512_set1_ps(1e-7));
        let mut acc: [__m512; 16] = std::array::from_fn(|i| _mm512_set1_ps(i as f32));
        for _ in 0..iters {
            for a in acc.iter_mut() {
                *a = _mm512_fmadd_ps(*a, b, c);
            }
        }
        acc.iter().map(|&a| _mm512_reduce_add_ps(a)).sum()
    }

    /// `iters` rounds of 12 independent 256-bit FMAs (`YMM_CHAINS`), all in registers.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn ymm(iters: u64) -> f32 {
        let (b, c) = (_mm256_set1_ps(0.999_999_9), _mm256_set1_ps(1e-7));
        let mut acc: [__m256; YMM_CHAINS] = std::array::from_fn(|i| _mm256_set1_ps(i as f32));
        for _ in 0..iters {
            for a in acc.iter_mut() {
                *a = _mm256_fmadd_ps(*a, b, c);
            }
        }
        let mut out = [0f32; 8];
        let mut s = 0.0;
        for a in acc {
            _mm256_storeu_ps(out.as_mut_ptr(), a);
            s += out.iter().sum::<f32>();
        }
        s
    }
}

/// GFLOP/s of `f` run for about `secs` seconds, `flops_per_iter` per iteration.
fn rate(secs: f64, flops_per_iter: f64, f: impl Fn(u64) -> f32) -> f64 {
    let mut iters = 1u64 << 16;
    loop {
        let t = Instant::now();
        let s = f(iters);
        let el = t.elapsed().as_secs_f64();
        assert!(s.is_finite());
        if el >= secs {
            return iters as f64 * flops_per_iter / el / 1e9;
        }
        iters = (iters as f64 * (secs / el.max(1e-3)).clamp(1.5, 100.0)) as u64;
    }
}

fn main() {
    let secs: f64 = std::env::args()
        .nth(1)
        .map(|s| {
            s.parse()
                .unwrap_or_else(|_| panic!("SECONDS must be a number, got {s}"))
        })
        .unwrap_or(1.0);
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: AVX-512F detected.
            let g = rate(secs, 16.0 * 32.0, |n| unsafe { chains::zmm(n) });
            println!("512-bit FMA, 16 chains: {g:.1} GFLOP/s");
        } else {
            println!("512-bit FMA: skipped, this CPU has no AVX-512F");
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: AVX2 and FMA detected.
            let flops = chains::YMM_CHAINS as f64 * 16.0;
            let g = rate(secs, flops, |n| unsafe { chains::ymm(n) });
            println!("256-bit FMA, {} chains: {g:.1} GFLOP/s", chains::YMM_CHAINS);
        } else {
            println!("256-bit FMA: skipped, this CPU has no AVX2 + FMA");
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    println!("fma_peak: x86-64 only");
}
