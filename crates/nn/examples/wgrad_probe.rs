//! GFLOP/s of the weight gradients `dYᵀ·X` of the default PGL-QMIX update (the shapes of
//! `update_b128_mixed_lengths/pgl-qmix_groups_of_16`: LSTM gates 512 × 128 and 512 × 512 over
//! one group's rows, the 128-wide fully connected layers), with a hash of each result's bits.
//! Run it once as is and once with `PGL_NN_GEMM=matrixmultiply` to compare the two backends: the
//! hashes must agree (both sum over the same 256-deep blocks with one FMA chain per block).
//!
//! Usage: `cargo run --release -p pgl-nn --example wgrad_probe` (`PGL_NN_THREADS` for threads).

use std::time::Instant;

use pgl_nn::gemm::{sgemm, Trans};

fn main() {
    // (m, k, n): m outputs, k = the group's rows (T + 1 steps × 64 agent rows), n inputs.
    let shapes = [
        (512usize, 3264usize, 128usize),
        (512, 12864, 128),
        (512, 800, 512),
        (512, 800, 128),
        (128, 3264, 128),
        (128, 3264, 80),
    ];
    println!(
        "backend avx512={} threads={}",
        pgl_nn::gemm::uses_avx512(),
        pgl_nn::gemm::threads()
    );
    for &(m, k, n) in &shapes {
        let a: Vec<f32> = (0..k * m)
            .map(|i| ((i % 97) as f32 - 48.0) / 97.0 * 1.37)
            .collect();
        let b: Vec<f32> = (0..k * n)
            .map(|i| ((i % 89) as f32 - 44.0) / 89.0 * 0.71)
            .collect();
        let mut c: Vec<f32> = (0..m * n).map(|i| ((i % 13) as f32 - 6.0) * 0.1).collect();
        // Accumulate into the gradient as the backward passes do (beta = 1).
        sgemm(m, k, n, 1.0, &a, Trans::Yes, &b, Trans::No, 1.0, &mut c);
        let hash = c
            .iter()
            .fold(0u64, |h, v| h.rotate_left(5) ^ u64::from(v.to_bits()));
        let flops = 2.0 * (m * k * n) as f64;
        let reps = (3e9 / flops).ceil() as usize;
        let mut best = f64::MAX;
        for _ in 0..3 {
            let t0 = Instant::now();
            for _ in 0..reps {
                sgemm(m, k, n, 1.0, &a, Trans::Yes, &b, Trans::No, 1.0, &mut c);
            }
            best = best.min(t0.elapsed().as_secs_f64() / reps as f64);
        }
        println!(
            "dYᵀ·X {m:4} x {k:5} x {n:3}: {:6.1} GFLOP/s  bits {hash:016x}",
            flops / best / 1e9
        );
    }
}
