//! Times the reference update and the 512-agent acting step outside criterion, printing the
//! median and minimum wall time and the process CPU time per update — handy on a shared machine
//! (wall time suffers from other load; CPU time much less) and under `perf record`.
//!
//! Usage: `cargo run --release -p pgl-nn --example time_update -- B T ITERS`

use std::time::Instant;

use pgl_nn::reference::{
    ReferenceBatch, ReferenceDims, ReferenceHyper, ReferenceLearner, ReferenceWorkspace,
};

fn cpu_seconds() -> f64 {
    // /proc/self/stat fields 14 and 15: user and system time in clock ticks (100 Hz on Linux).
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let f: Vec<&str> = s
        .rsplit(')')
        .next()
        .unwrap_or("")
        .split_whitespace()
        .collect();
    let tick = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let (b, t, iters) = (
        *args.first().unwrap_or(&32),
        *args.get(1).unwrap_or(&64),
        *args.get(2).unwrap_or(&20),
    );
    let dims = ReferenceDims::default();
    let batch = ReferenceBatch::random(dims, b, t, 42);
    let mut l = ReferenceLearner::new(dims, ReferenceHyper::default(), 0).expect("learner");
    for _ in 0..3 {
        l.update(&batch).expect("update");
    }
    let mut ts = Vec::new();
    let cpu0 = cpu_seconds();
    for _ in 0..iters {
        let t0 = Instant::now();
        let s = l.update(&batch).expect("update");
        ts.push(t0.elapsed().as_secs_f64() * 1e3);
        assert!(s.loss.is_finite());
    }
    let cpu = (cpu_seconds() - cpu0) * 1e3 / iters as f64;
    ts.sort_by(|a, b| a.total_cmp(b));
    println!(
        "pgl-nn update B={b} T={t}: median {:.2} ms  min {:.2} ms  cpu {:.1} ms/update",
        ts[ts.len() / 2],
        ts[0],
        cpu
    );

    let m = 512;
    let obs = ReferenceBatch::random(dims, m / dims.n_agents, 7, 1).obs;
    let (mut h, mut c) = (vec![0.0; m * dims.hidden], vec![0.0; m * dims.hidden]);
    let mut actions = vec![0; m];
    let mut ws = ReferenceWorkspace::default();
    let mut ts = Vec::new();
    for i in 0..1000 {
        let o = &obs[(i % 8) * m * dims.obs..(i % 8 + 1) * m * dims.obs];
        let t0 = Instant::now();
        l.net
            .act(&l.target, m, o, &mut h, &mut c, &mut actions, &mut ws)
            .expect("act");
        if i >= 50 {
            ts.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    ts.sort_by(|a, b| a.total_cmp(b));
    println!(
        "pgl-nn act 512 agents: median {:.1} us  min {:.1} us",
        ts[ts.len() / 2],
        ts[0]
    );
}
