"""The EPyMARL MultiAgentEnv contract, as EPyMARL's runners use it (EPyMARL itself is not
installed: this is the interface of its src/envs/multiagentenv.py)."""

from __future__ import annotations

import numpy as np

import pglqmix_env as pe


def test_env_info_matches_the_arrays():
    env = pe.EPyMARLEnv(grid=20, n_uavs=4, seed=1, config={"max_steps": 50})
    obs, info = env.reset()
    assert info == {}
    ei = env.get_env_info()
    assert ei == {
        "state_shape": env.get_state_size(),
        "obs_shape": env.get_obs_size(),
        "n_actions": 7,
        "n_agents": 4,
        "episode_limit": 50,
    }
    assert len(obs) == env.n_agents and all(o.shape == (ei["obs_shape"],) for o in obs)
    assert env.get_state().shape == (ei["state_shape"],)
    avail = env.get_avail_actions()
    assert len(avail) == 4 and all(len(a) == 7 and set(a) <= {0, 1} for a in avail)
    for i in range(4):
        np.testing.assert_array_equal(env.get_obs_agent(i), obs[i])
        assert env.get_avail_agent_actions(i) == avail[i]
    assert env.get_total_actions() == 7 and env.episode_limit == 50


def test_runner_loop_until_the_episode_ends():
    """What EPyMARL's episode runner does: reset, then act on the avail mask until
    terminated or truncated, summing the common reward."""
    env = pe.EPyMARLEnv(seed=2, config={"max_steps": 60})
    rng = np.random.default_rng(0)
    for _ in range(3):
        env.reset()
        total, t, done = 0.0, 0, False
        while not done:
            avail = np.array(env.get_avail_actions())
            actions = [int(rng.choice(np.flatnonzero(a))) for a in avail]
            obs, reward, terminated, truncated, info = env.step(actions)
            assert isinstance(reward, float) and len(obs) == 4
            total += reward
            t += 1
            done = terminated or truncated
        assert t <= env.episode_limit
        assert info["outcome"] in ("success", "collision", "timeout")
        assert info["success"] == (info["outcome"] == "success")
        assert truncated == (info["outcome"] == "timeout")


def test_per_agent_rewards_and_seeding():
    a = pe.EPyMARLEnv(seed=3, common_reward=False)
    b = pe.EPyMARLEnv(seed=3)
    a.reset(), b.reset()
    _, ra, *_ = a.step([0, 1, 2, 6])
    _, rb, *_ = b.step(np.array([0, 1, 2, 6]))
    assert ra == [rb] * 4
    a.reset(seed=10)
    b.seed(10)
    b.reset(seed=10)
    np.testing.assert_array_equal(a.get_state(), b.get_state())
    assert a.render().shape[2] == 3
