"""A `VecEnv(128)` stepped with a policy network between steps, as a learner would step it: the
batch on one thread (PGL_ENV_THREADS=1, two pool workers) against the default (two threads: a
stepping helper that parks while the caller's gaps between steps are long), the two in one
process, alternating turns (docs/perf/env.md, "A stepping helper").

The policy is a NumPy MLP on the observations, `--layers` hidden 256 × 256 layers deep (0: one
256-wide layer and the Q head), greedy over the action mask. Reports per-step wall time
(policy + step) of each, and the median of helper ÷ one-thread over the rounds.

  python python/bench/bench_policy.py [--layers L] [--rounds R] [--seconds S]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np


def make(env_vars: dict):
    import pglqmix_env as pe

    saved = {k: os.environ.get(k) for k in env_vars}
    os.environ.update(env_vars)
    try:
        return pe.VecEnv(128, grid=20, n_uavs=4, seed=1)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--layers", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=0.75, help="wall time of one turn")
    args = ap.parse_args()
    if args.layers < 0 or args.rounds < 1 or args.seconds <= 0:
        ap.error("--layers must be >= 0, --rounds >= 1 and --seconds > 0")
    envs = {
        "one thread": make({"PGL_ENV_THREADS": "1", "PGL_ENV_PREFETCH": "2"}),
        "helper": make({}),
    }
    rng = np.random.default_rng(1)
    f = envs["helper"].obs.shape[-1]
    w1 = rng.standard_normal((f, 256)).astype(np.float32)
    hidden = np.eye(256, dtype=np.float32) * 0.5 + 0.01
    w2 = rng.standard_normal((256, 7)).astype(np.float32)

    def policy(env):
        h = np.maximum(env.obs.reshape(-1, f) @ w1, 0)
        for _ in range(args.layers):
            h = np.maximum(h @ hidden, 0)
        q = h @ w2 + (env.avail.reshape(-1, 7) - 1) * 1e9
        return q.argmax(axis=1).astype(np.uint8).reshape(env.num_envs, env.n_agents)

    per_step = {name: [] for name in envs}
    for _ in range(args.rounds):
        for name, env in envs.items():
            t0, n = time.perf_counter(), 0
            while time.perf_counter() - t0 < args.seconds:
                env.step(policy(env))
                n += 1
            per_step[name].append((time.perf_counter() - t0) / n * 1e6)
    ratios = sorted(h / o for h, o in zip(per_step["helper"], per_step["one thread"]))
    med = {name: statistics.median(v) for name, v in per_step.items()}
    print(
        f"layers {args.layers}: one thread {med['one thread']:.0f} µs, helper {med['helper']:.0f} µs "
        f"per policy + step; helper / one thread: median {ratios[len(ratios) // 2]:.3f} "
        f"(min {ratios[0]:.3f}, max {ratios[-1]:.3f}) over {args.rounds} rounds"
    )


if __name__ == "__main__":
    main()
