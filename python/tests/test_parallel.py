"""The PettingZoo ParallelEnv: PettingZoo's own API test, spaces, episode ends, seeding,
rendering, and that it is the Rust environment the vector API also steps."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import pglqmix_env as pe


def test_pettingzoo_parallel_api_test():
    parallel_api_test(pe.parallel_env(seed=1), num_cycles=1000)


def test_spaces_masks_and_state():
    env = pe.parallel_env(seed=2)
    obs, infos = env.reset()
    assert env.agents == env.possible_agents == ["uav_0", "uav_1", "uav_2", "uav_3"]
    for a in env.agents:
        assert env.observation_space(a).contains(obs[a])
        assert obs[a]["action_mask"].dtype == np.int8
        np.testing.assert_array_equal(obs[a]["action_mask"], infos[a]["action_mask"])
        assert env.action_space(a).n == 7
    assert env.state().shape == env.state_space.shape == (53,)
    assert env.state().dtype == np.float32


def _random_episode(env, rng):
    obs, _ = env.reset()
    steps, last = 0, None
    while env.agents:
        acts = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}
        obs, rew, term, trunc, infos = env.step(acts)
        steps += 1
        last = (rew, term, trunc, infos)
    return steps, last


def test_episode_ends_for_all_agents_together():
    env = pe.parallel_env(seed=3, config={"max_steps": 40})
    steps, (rew, term, trunc, infos) = _random_episode(env, np.random.default_rng(0))
    assert 1 <= steps <= 40
    assert len(set(rew.values())) == 1, "the team reward goes to every agent"
    assert len(set(term.values())) == 1 and len(set(trunc.values())) == 1
    done_kind = next(iter(term.values())) or next(iter(trunc.values()))
    assert done_kind
    outcomes = {i["outcome"] for i in infos.values()}
    assert len(outcomes) == 1 and outcomes <= {"success", "collision", "timeout"}
    if steps == 40:
        assert next(iter(trunc.values())) and outcomes == {"timeout"}
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_same_seed_same_episodes():
    def run(seed):
        env = pe.parallel_env(seed=seed)
        rng = np.random.default_rng(5)
        out = []
        for _ in range(3):
            obs, _ = env.reset()
            out.append(obs["uav_0"]["observation"].copy())
            while env.agents:
                acts = {a: int(rng.integers(7)) for a in env.agents}
                obs, rew, *_ = env.step(acts)
                out.append(np.float32(rew["uav_0"]))
        return out

    a, b, c = run(11), run(11), run(12)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not (len(a) == len(c) and all(np.array_equal(x, y) for x, y in zip(a, c)))
    # reset(seed=...) restarts the stream: the same first observation as a fresh env.
    env = pe.parallel_env(seed=99)
    obs, _ = env.reset(seed=11)
    np.testing.assert_array_equal(obs["uav_0"]["observation"], a[0])


def test_parallel_env_is_the_vector_envs_rust_environment():
    par = pe.parallel_env(seed=4)
    vec = pe.VecEnv(1, seed=4, auto_reset=False)
    obs, _ = par.reset(seed=4)
    rng = np.random.default_rng(1)
    np.testing.assert_array_equal(np.stack([obs[a]["observation"] for a in par.agents]), vec.obs[0])
    while par.agents:
        act = rng.integers(0, 7, size=(1, 4))
        obs, rew, term, trunc, _ = par.step({a: int(act[0, i]) for i, a in enumerate(par.agents)})
        vec.step(act)
        np.testing.assert_array_equal(np.stack([o["observation"] for o in obs.values()]), vec.obs[0])
        assert rew["uav_0"] == vec.reward[0] and term["uav_0"] == vec.terminated[0]
        np.testing.assert_array_equal(par.state(), vec.state[0])


def test_render_draws_the_uavs():
    env = pe.parallel_env(seed=6)
    env.reset()
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.shape[0] == 20 * 8
    # Each UAV's colour appears at its column of the top view (the last UAV drawn there)
    # and at its (x, z) cell of the side view, z upwards.
    pos = env._core.positions()[0]
    side_x0 = 20 * 8 + pe.render.GAP
    for view in ("top", "side"):
        last = {}
        for i, (x, y, z) in enumerate(pos):
            last[(x, y) if view == "top" else (x, z)] = i
        for (u, v), i in last.items():
            if view == "top":
                cell = img[v * 8 + 4, u * 8 + 4]
            else:
                cell = img[(19 - v) * 8 + 4, side_x0 + u * 8 + 4]
            np.testing.assert_array_equal(cell, pe.render.PALETTE[i])
    assert pe.parallel_env(seed=6, render_mode=None).render() is None
