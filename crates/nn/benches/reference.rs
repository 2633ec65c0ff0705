//! Criterion benchmarks of the reference update (torch_reference.py's network and update) at
//! the two shapes of issue 5 — 32 episodes × 64 steps and 128 × 32 — and of one acting step for
//! 512 agents. Each benchmark first checks what it times: the update's loss is finite and falls
//! over a few steps on a fixed batch; the acting step returns valid actions and moves the state.
//!
//! Run: `CARGO_TARGET_DIR=... cargo bench -p pgl-nn --bench reference -- --warm-up-time 1 --measurement-time 3`
//! (threads: `PGL_NN_THREADS`, default the available parallelism).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use pgl_nn::reference::{
    ReferenceBatch, ReferenceDims, ReferenceHyper, ReferenceLearner, ReferenceWorkspace,
};

fn update(c: &mut Criterion) {
    let dims = ReferenceDims::default();
    let mut group = c.benchmark_group("reference_update");
    group.sample_size(10);
    for (b, t) in [(32usize, 64usize), (128, 32)] {
        let batch = ReferenceBatch::random(dims, b, t, 42);
        let mut learner = ReferenceLearner::new(dims, ReferenceHyper::default(), 0).unwrap();
        let first = learner.update(&batch).unwrap().loss;
        let mut last = first;
        for _ in 0..4 {
            last = learner.update(&batch).unwrap().loss;
        }
        assert!(
            first.is_finite() && last.is_finite() && last < first,
            "loss {first} -> {last}"
        );
        group.bench_with_input(
            BenchmarkId::new("BxT", format!("{b}x{t}")),
            &batch,
            |bench, batch| bench.iter(|| learner.update(batch).unwrap()),
        );
    }
    group.finish();
}

fn act(c: &mut Criterion) {
    let dims = ReferenceDims::default();
    let m = 512;
    let learner = ReferenceLearner::new(dims, ReferenceHyper::default(), 0).unwrap();
    let obs = ReferenceBatch::random(dims, m / dims.n_agents, 7, 1).obs;
    let (mut h, mut c_state) = (vec![0.0f32; m * dims.hidden], vec![0.0f32; m * dims.hidden]);
    let mut actions = vec![0usize; m];
    let mut ws = ReferenceWorkspace::default();
    let step_obs = |i: usize| &obs[(i % 8) * m * dims.obs..(i % 8 + 1) * m * dims.obs];
    learner
        .net
        .act(
            &learner.target,
            m,
            step_obs(0),
            &mut h,
            &mut c_state,
            &mut actions,
            &mut ws,
        )
        .unwrap();
    assert!(actions.iter().all(|&a| a < dims.actions));
    assert!(h.iter().any(|&v| v != 0.0), "state must move");
    let mut i = 0;
    c.bench_function("act_512_agents", |bench| {
        bench.iter(|| {
            i += 1;
            learner
                .net
                .act(
                    &learner.target,
                    m,
                    step_obs(i),
                    &mut h,
                    &mut c_state,
                    &mut actions,
                    &mut ws,
                )
                .unwrap();
            actions[0]
        })
    });
}

criterion_group!(benches, update, act);
criterion_main!(benches);
