"""Agent-steps per second through Python, side by side in one process (docs/PERFORMANCE.md,
"Python binding"):

  A  pglqmix_env.parallel_env: the PettingZoo ParallelEnv loop (20³, 4 UAVs), one env
  B  pglqmix_env.VecEnv with B = 128 (20³, 4 UAVs), auto-reset
  C  POGEMA (pogema_v0, 20 × 20, 4 agents), one env
  D  (context) B with the prior's re-planning off (prior.replan_off_path and replan_when_lost
     false): what the re-plans of a random walk cost
  E  (context) B stepped on one thread (PGL_ENV_THREADS=1), its pool's fresh instances made
     ahead on two worker threads (PGL_ENV_PREFETCH=2), instead of the default on 2+ CPUs: a
     stepping helper that shares each step and makes the fresh instances between steps

Every loop includes drawing its random actions (A, B, D: uniformly among the available
actions, from the action mask; C: uniformly among POGEMA's 5 actions) and resetting ended
episodes. The measurements run interleaved, A B C D E A B C D E ..., each for about
`--seconds` per turn, and the medians over `--rounds` turns are reported, both in wall time and
in process CPU time (the machine is shared: CPU time is the less distorted of the two).

  python python/bench/bench_step.py --rounds 7 --seconds 1.5 --out bench.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from importlib.metadata import version

import numpy as np


def parallel_loop(seed: int):
    import pglqmix_env as pe

    env = pe.parallel_env(grid=20, n_uavs=4, seed=seed, render_mode=None)
    rng = np.random.default_rng(seed)
    state = {"obs": env.reset()[0]}

    def run(steps: int) -> int:
        obs = state["obs"]
        agent_steps = 0
        for _ in range(steps):
            agents = env.agents
            masks = np.stack([obs[a]["action_mask"] for a in agents])
            acts = (rng.random(masks.shape, dtype=np.float32) + masks).argmax(axis=1)
            obs, _rew, _term, _trunc, _info = env.step(dict(zip(agents, acts.tolist())))
            agent_steps += len(agents)
            if not env.agents:
                obs, _ = env.reset()
        state["obs"] = obs
        return agent_steps

    return run


def vec_loop(seed: int, config=None, env_vars: dict | None = None):
    import pglqmix_env as pe

    # The stepping and pool threads are read from the environment when the VecEnv is made.
    saved = {k: os.environ.get(k) for k in env_vars or {}}
    os.environ.update(env_vars or {})
    try:
        env = pe.VecEnv(128, grid=20, n_uavs=4, seed=seed, config=config)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    rng = np.random.default_rng(seed)
    per_step = env.num_envs * env.n_agents

    def run(steps: int) -> int:
        for _ in range(steps):
            env.step(env.random_actions(rng))
        return steps * per_step

    return run


def pogema_loop(seed: int):
    from pogema import GridConfig, pogema_v0

    env = pogema_v0(grid_config=GridConfig(size=20, num_agents=4, seed=seed, max_episode_steps=200))
    rng = np.random.default_rng(seed)
    env.reset()

    def run(steps: int) -> int:
        agent_steps = 0
        for _ in range(steps):
            acts = rng.integers(0, 5, size=4).tolist()
            _obs, _rew, term, trunc, _info = env.step(acts)
            agent_steps += 4
            if all(t or u for t, u in zip(term, trunc)):
                env.reset()
        return agent_steps

    return run


def calibrate(run, seconds: float) -> int:
    """Steps per turn so that a turn lasts about `seconds` (wall)."""
    steps = 4
    while True:
        t = time.perf_counter()
        run(steps)
        dt = time.perf_counter() - t
        if dt > 0.2:
            return max(1, int(steps * seconds / dt))
        steps *= 2


def cpuinfo(key: str) -> str:
    """The first `key` line of /proc/cpuinfo ("flags", "model name")."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith(key):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--seconds", type=float, default=1.5, help="target wall time of one turn")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--no-context", action="store_true", help="skip D and E")
    ap.add_argument("--out", help="write the results as JSON here")
    args = ap.parse_args()
    if args.rounds < 1 or args.seconds <= 0:
        ap.error("--rounds must be >= 1 and --seconds > 0")

    loops = {
        "A parallel_env (PettingZoo loop)": parallel_loop(args.seed),
        "B VecEnv B=128": vec_loop(args.seed),
        "C POGEMA 1 env": pogema_loop(args.seed),
    }
    if not args.no_context:
        off = {"prior": {"replan_off_path": False, "replan_when_lost": False}}
        loops["D VecEnv B=128, no re-planning"] = vec_loop(args.seed, off)
        one = {"PGL_ENV_THREADS": "1", "PGL_ENV_PREFETCH": "2"}
        loops["E VecEnv B=128, one thread"] = vec_loop(args.seed, env_vars=one)
    load_before = os.getloadavg()
    steps = {name: calibrate(run, args.seconds) for name, run in loops.items()}
    wall = {name: [] for name in loops}
    cpu = {name: [] for name in loops}
    for _ in range(args.rounds):
        for name, run in loops.items():
            t, c = time.perf_counter(), time.process_time()
            n = run(steps[name])
            dt, dc = time.perf_counter() - t, time.process_time() - c
            wall[name].append(n / dt)
            cpu[name].append(n / dc)
    load_after = os.getloadavg()
    med = {n: (statistics.median(wall[n]), statistics.median(cpu[n])) for n in loops}
    pogema = med["C POGEMA 1 env"]
    print(f"{'':36} {'wall agent-steps/s':>20} {'CPU agent-steps/s':>20} {'vs POGEMA (wall / CPU)':>24}")
    for n, (w, c) in med.items():
        print(f"{n:36} {w:20,.0f} {c:20,.0f} {w / pogema[0]:11.2f}x / {c / pogema[1]:.2f}x")
    print(f"load average before {load_before}, after {load_after}; rounds {args.rounds}, steps per turn {steps}")
    result = {
        "medians": {n: {"wall": w, "cpu": c} for n, (w, c) in med.items()},
        "samples_wall": wall,
        "samples_cpu": cpu,
        "steps_per_turn": steps,
        "rounds": args.rounds,
        "load_before": load_before,
        "load_after": load_after,
        "python": platform.python_version(),
        "versions": {p: version(p) for p in ("pglqmix-env", "pogema", "pettingzoo", "gymnasium", "numpy")},
        "cpu_model": cpuinfo("model name"),
        "cpu_flags": cpuinfo("flags"),
    }
    if args.out:
        tmp = f"{args.out}.tmp"
        with open(tmp, "w") as f:
            json.dump(result, f, indent=1)
        os.replace(tmp, args.out)


if __name__ == "__main__":
    main()
