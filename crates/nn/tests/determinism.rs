//! Determinism: the same seed gives bit-identical updates, whatever the thread count (the GEMM
//! splits only output rows and the recurrences split only batch rows, so every element is the
//! same k-ordered sum). Its own test binary, because the thread count is process-wide.

use pgl_nn::gemm::set_threads;
use pgl_nn::reference::{ReferenceBatch, ReferenceDims, ReferenceHyper, ReferenceLearner};

fn run(threads: usize) -> (Vec<f32>, Vec<f32>) {
    set_threads(threads);
    // Wide enough that the GEMMs and the recurrences really split (B·N = 64 rows, H = 64).
    let dims = ReferenceDims {
        n_agents: 4,
        obs: 16,
        hidden: 64,
        actions: 7,
    };
    let batch = ReferenceBatch::random(dims, 16, 12, 3);
    let mut l = ReferenceLearner::new(dims, ReferenceHyper::default(), 5).unwrap();
    let mut losses = Vec::new();
    for _ in 0..3 {
        losses.push(l.update(&batch).unwrap().loss);
    }
    (losses, l.online.values().to_vec())
}

#[test]
fn same_bits_for_one_two_and_three_threads() {
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
    assert_eq!(one, run(1), "repeatable within a process");
}
