//! GFLOP/s of `pgl_nn::gemm::sgemm` on the products of the reference update (set
//! `PGL_NN_GEMM=matrixmultiply` to time the fallback, `PGL_NN_THREADS` for the thread count).
//! The numbers behind the GEMM choice in docs/perf/nn.md.
//!
//! Usage: `cargo run --release -p pgl-nn --example gemm_probe`

use std::time::Instant;

use pgl_nn::gemm::{sgemm, sgemm_packed, PackedB, Trans};

/// Nanoseconds this thread has run on a CPU (/proc/thread-self/schedstat, field 1): unlike wall
/// time it does not grow while other processes hold the cores.
fn thread_cpu_s() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| {
            s.split_whitespace()
                .next()
                .and_then(|v| v.parse::<f64>().ok())
        })
        .map_or(0.0, |ns| ns * 1e-9)
}

fn main() {
    // (label, m, k, n, ta, tb)
    let shapes = [
        (
            "input projection  x·W_ihᵀ  [8192,128]x[128,512]",
            8192,
            128,
            512,
            Trans::No,
            Trans::Yes,
        ),
        (
            "mixer projection  [2048,512]x[512,512]",
            2048,
            512,
            512,
            Trans::No,
            Trans::Yes,
        ),
        (
            "weight grad  dGᵀ·x  [512,8192]x[8192,128]",
            512,
            8192,
            128,
            Trans::Yes,
            Trans::No,
        ),
        (
            "input grad  dG·W_ih  [8192,512]x[512,128]",
            8192,
            512,
            128,
            Trans::No,
            Trans::No,
        ),
        (
            "recurrent step  h·W_hhᵀ  [128,128]x[128,512]",
            128,
            128,
            512,
            Trans::No,
            Trans::Yes,
        ),
    ];
    println!(
        "backend avx512={} threads={}",
        pgl_nn::gemm::uses_avx512(),
        pgl_nn::gemm::threads()
    );
    for (label, m, k, n, ta, tb) in shapes {
        let a: Vec<f32> = (0..m * k)
            .map(|i| ((i % 97) as f32 - 48.0) / 97.0)
            .collect();
        let b: Vec<f32> = (0..k * n)
            .map(|i| ((i % 89) as f32 - 44.0) / 89.0)
            .collect();
        let mut c = vec![0.0f32; m * n];
        let flops = 2.0 * (m * k * n) as f64;
        let reps = (2e9 / flops).ceil() as usize;
        let (mut best, mut best_cpu) = (f64::MAX, f64::MAX);
        for _ in 0..5 {
            let (t0, c0) = (Instant::now(), thread_cpu_s());
            for _ in 0..reps {
                sgemm(m, k, n, 1.0, &a, ta, &b, tb, 0.0, &mut c);
            }
            best = best.min(t0.elapsed().as_secs_f64() / reps as f64);
            best_cpu = best_cpu.min((thread_cpu_s() - c0) / reps as f64);
        }
        let mut pb = PackedB::default();
        pb.pack(k, n, &b, tb);
        let mut bestp = f64::MAX;
        for _ in 0..5 {
            let c0 = thread_cpu_s();
            for _ in 0..reps {
                sgemm_packed(m, 1.0, &a, ta, &pb, 0.0, &mut c);
            }
            bestp = bestp.min((thread_cpu_s() - c0) / reps as f64);
        }
        println!(
            "{label:50} wall {:6.1} GFLOP/s | per CPU-second of the calling thread: {:6.1}, prepacked {:6.1}",
            flops / best / 1e9,
            flops / best_cpu / 1e9,
            flops / bestp / 1e9
        );
    }
}
