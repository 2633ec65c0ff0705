"""The batched vector env: shapes and dtypes, preallocated arrays, auto-reset with final
observations, masks, determinism."""

from __future__ import annotations

import numpy as np
import pytest

import pglqmix_env as pe


def test_shapes_dtypes_and_the_same_arrays_every_step():
    v = pe.VecEnv(8, seed=1)
    obs, state, avail = v.reset()
    assert obs.shape == (8, 4, v.obs_dim) and obs.dtype == np.float32
    assert state.shape == (8, v.state_dim) and state.dtype == np.float32
    assert avail.shape == (8, 4, 7) and avail.dtype == np.int8
    out = v.step(np.full((8, 4), 6))
    assert out[0] is obs and out[1] is state and out[2] is avail
    assert out[3].shape == (8,) and out[3].dtype == np.float32
    assert out[4].dtype == np.bool_ and out[5].dtype == np.bool_
    assert v.reward_terms.shape == (8, 7) and len(v.term_names) == 7
    np.testing.assert_allclose(v.reward_terms.sum(axis=1), v.reward, rtol=1e-5, atol=1e-5)
    assert set(v.obs_layout()) >= {"pos", "target", "prior", "obs_dim"}
    assert v.obs_layout()["obs_dim"] == v.obs_dim
    # The default observation holds the six give-way flags after the last action.
    lay = v.obs_layout()
    assert (lay["give_way"], lay["give_way_len"]) == (lay["last_action"] + 7, 6)
    assert lay["prior_move"] == lay["give_way"] + 6 and lay["prior_move_len"] == 6
    off = pe.VecEnv(2, seed=1, config={"give_way_hint": False}).obs_layout()
    assert off["give_way_len"] == 0 and off["obs_dim"] == lay["obs_dim"] - 6


def test_auto_reset_keeps_the_final_observation():
    v = pe.VecEnv(3, seed=2, config={"max_steps": 5})
    stay = np.full((3, 4), 6, dtype=np.uint8)
    for t in range(1, 6):
        before = v.obs.copy()
        v.step(stay)
        assert v.truncated.all() == (t == 5)
        assert not v.terminated.any()
    t_idx = v.state_dim - 1  # the time feature: t / max_steps
    np.testing.assert_array_equal(v.final_state[:, t_idx], 1.0)
    np.testing.assert_array_equal(v.state[:, t_idx], 0.0)
    # Hovering changes only time-dependent features: the final obs is the hovering obs.
    assert v.final_obs.shape == before.shape
    eps = v.drain_episodes()
    assert len(eps) == 3 and {e["outcome"] for e in eps} == {"timeout"}
    assert all(e["steps"] == 5 for e in eps)


def test_random_actions_are_available_and_episodes_finish():
    v = pe.VecEnv(16, seed=3, config={"max_steps": 30})
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(60):
        a = v.random_actions(rng)
        assert a.shape == (16, 4)
        assert np.take_along_axis(v.avail, a[..., None], axis=-1).all()
        v.step(a)
        ended += int((v.terminated | v.truncated).sum())
    assert ended == len(v.drain_episodes()) >= 16


def test_random_actions_are_uniform_over_the_available_ones_and_follow_the_rng():
    v = pe.VecEnv(64, seed=5)
    a1 = v.random_actions(np.random.default_rng(11))
    a2 = v.random_actions(np.random.default_rng(11))
    assert a1.dtype == np.int64 and a1.shape == (64, 4)
    assert (a1 == a2).all()
    rng = np.random.default_rng(12)
    draws = 700
    counts = np.zeros((64, 4, 7))
    for _ in range(draws):
        counts += np.eye(7)[v.random_actions(rng)]
    avail = v.avail.astype(bool)
    assert (counts[~avail] == 0).all()
    expected = draws / avail.sum(axis=-1, keepdims=True)
    # Each available action about draws / (its agent's available count) times (>= 100 here,
    # so +-50% is beyond 5 standard deviations).
    ratio = (counts / expected)[avail]
    assert ratio.min() > 0.5 and ratio.max() < 1.5, (ratio.min(), ratio.max())


def test_same_seed_same_numbers():
    def run(seed):
        v = pe.VecEnv(4, seed=seed)
        rng = np.random.default_rng(7)
        acc = []
        for _ in range(50):
            v.step(rng.integers(0, 7, size=(4, 4)))
            acc.append(v.reward.copy())
            acc.append(v.obs.sum(dtype=np.float64))
        return np.array(acc, dtype=object)

    a, b, c = run(5), run(5), run(6)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_actions_in_any_integer_dtype_and_order():
    a = np.random.default_rng(1).integers(0, 7, size=(4, 4))
    ref = pe.VecEnv(4, seed=8)
    ref.step(a)
    for arr in (a.astype(np.uint8), a.astype(np.int32), np.asfortranarray(a), a.T.copy().T, a.tolist()):
        v = pe.VecEnv(4, seed=8)
        v.step(arr)
        np.testing.assert_array_equal(v.obs, ref.obs)


@pytest.mark.parametrize("n_envs, env_vars", [
    (4, {"PGL_ENV_PREFETCH": "2"}),
    (64, {"PGL_ENV_THREADS": "2"}),
])
def test_a_forked_child_steps_like_its_parent(n_envs, env_vars):
    # The pool's fresh instances are made on worker threads (4 environments: two workers) or by
    # the stepping helper, which also shares each step (64 environments on two threads); a fork
    # copies neither thread: the child steps alone and makes the instances inline, the same
    # ones, and neither process hangs.
    import os
    import time

    saved = {k: os.environ.get(k) for k in env_vars}
    os.environ.update(env_vars)
    try:
        v = pe.VecEnv(n_envs, seed=3, config={"train_pool_refresh_steps": 4, "train_pool_size": 4})
    finally:
        for k, old in saved.items():
            if old is None:
                os.environ.pop(k)
            else:
                os.environ[k] = old
    rng = np.random.default_rng(1)
    for _ in range(5):
        v.step(v.random_actions(rng))

    def walk() -> float:
        r = np.random.default_rng(2)
        total = 0.0
        for _ in range(60):  # 60 · n_envs env steps: a fresh instance every 4
            v.step(v.random_actions(r))
            total += float(v.obs.sum()) + float(v.reward.sum())
        return total

    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child
        try:
            os.write(write, repr(walk()).encode())
        finally:
            os._exit(0)
    os.close(write)
    mine = walk()
    deadline = time.monotonic() + 60
    while os.waitpid(pid, os.WNOHANG) == (0, 0):
        if time.monotonic() > deadline:
            os.kill(pid, 9)
            raise AssertionError("the forked child hung")
        time.sleep(0.05)
    theirs = float(os.read(read, 64).decode())
    os.close(read)
    assert theirs == mine
    del v  # the parent's threads stop and join
