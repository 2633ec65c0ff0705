"""Every bad argument a user can pass raises ValueError (wrong value) or TypeError (wrong
type), naming the argument, the value and what is allowed; nothing is stepped or written."""

from __future__ import annotations

import json

import numpy as np
import pytest

import pglqmix_env as pe


@pytest.mark.parametrize("make", [
    lambda **kw: pe.parallel_env(**kw),
    lambda **kw: pe.VecEnv(2, **kw),
    lambda **kw: pe.EPyMARLEnv(**kw),
])
def test_constructor_arguments(make):
    with pytest.raises(ValueError, match=r"grid: 25 .*allowed: 20, 30, 40"):
        make(grid=25)
    with pytest.raises(TypeError, match=r"grid: expected an int, got str '20'"):
        make(grid="20")
    with pytest.raises(ValueError, match=r"n_uavs: 0 is not allowed; it must be >= 1"):
        make(n_uavs=0)
    with pytest.raises(ValueError, match=r"seed: -1 is not allowed; it must be >= 0"):
        make(seed=-1)
    with pytest.raises(ValueError, match=r"config\.max_step: unknown field `max_step`, expected one of .*`max_steps`, .*`prior`, [^\n]*`train_pool_refresh_steps`, `train_mix`$"):
        make(config={"max_step": 5})
    with pytest.raises(ValueError, match=r"config\.reward\.gamma: invalid type: string \"high\""):
        make(config={"reward": {"gamma": "high"}})
    with pytest.raises(ValueError, match=r"config\.prior\.kk: unknown field `kk`"):
        make(config={"prior": {"kk": 3}})
    with pytest.raises(ValueError, match=r"config: .*`max_steps`: must be >= 1"):
        make(config={"max_steps": 0})
    with pytest.raises(ValueError, match=r"config: `world.map.dims` is set by the `grid` argument"):
        make(config={"world": {"map": {"dims": {"nx": 5, "ny": 5, "nz": 5}}}})
    with pytest.raises(ValueError, match=r"config: `world.scenario.n_uavs` is set by the `n_uavs` argument"):
        make(config={"world": {"scenario": {"n_uavs": 2}}})
    with pytest.raises(TypeError, match=r"config: expected a dict of fields"):
        make(config="max_steps=5")


def test_vec_env_actions():
    v = pe.VecEnv(2, seed=1)
    before = v.obs.copy()
    with pytest.raises(ValueError, match=r"actions: shape \[2, 3\] is not allowed; expected \[2, 4\]"):
        v.step(np.zeros((2, 3), dtype=np.int64))
    with pytest.raises(ValueError, match=r"actions: shape \[8\] is not allowed"):
        v.step(np.zeros(8, dtype=np.int64))
    with pytest.raises(TypeError, match=r"actions: dtype float64 is not allowed; use an integer dtype"):
        v.step(np.zeros((2, 4)))
    with pytest.raises(TypeError, match=r"actions: dtype bool is not allowed"):
        v.step(np.zeros((2, 4), dtype=bool))
    a = np.full((2, 4), 6)
    a[1, 2] = 7
    with pytest.raises(ValueError, match=r"actions\[1, 2\]: 7 is not an action; allowed: 0..=6"):
        v.step(a)
    a[1, 2] = -1
    with pytest.raises(ValueError, match=r"actions\[1, 2\]: -1 is not an action"):
        v.step(a.astype(np.int8))
    with pytest.raises(TypeError, match=r"actions: expected a numpy integer array of shape \[2, 4\], got"):
        v._core.step("north")
    np.testing.assert_array_equal(v.obs, before)  # nothing was stepped
    with pytest.raises(ValueError, match=r"num_envs: 0 is not allowed; it must be >= 1"):
        pe.VecEnv(0)
    with pytest.raises(ValueError, match=r"trajectories: only an environment made on a suite"):
        v.trajectories()


def test_parallel_env_actions():
    env = pe.parallel_env(seed=1)
    env.reset()
    acts = {a: 6 for a in env.agents}
    with pytest.raises(ValueError, match=r"actions: 'uav_9' is not an agent; allowed: \['uav_0'"):
        env.step({**acts, "uav_9": 0})
    with pytest.raises(ValueError, match=r"actions: no action for \['uav_3'\]"):
        env.step({a: 6 for a in env.agents[:3]})
    with pytest.raises(TypeError, match=r"actions\['uav_1'\]: expected an int 0..=6, got float 1.5"):
        env.step({**acts, "uav_1": 1.5})
    with pytest.raises(ValueError, match=r"actions\['uav_2'\]: 9 is not an action; allowed: 0..=6"):
        env.step({**acts, "uav_2": 9})
    with pytest.raises(TypeError, match=r"actions: expected a dict"):
        env.step([6, 6, 6, 6])
    with pytest.raises(ValueError, match=r"agent: 'uav_7' is not an agent"):
        env.observation_space("uav_7")
    with pytest.raises(ValueError, match=r"render_mode: 'human' is not supported"):
        pe.parallel_env(render_mode="human")
    obs, *_ = env.step(acts)  # still usable
    assert set(obs) == set(env.possible_agents)


def test_epymarl_actions():
    env = pe.EPyMARLEnv(seed=1)
    env.reset()
    with pytest.raises(ValueError, match=r"actions: shape \(3,\) is not allowed; expected \(4,\)"):
        env.step([6, 6, 6])
    with pytest.raises(ValueError, match=r"actions\[0, 1\]: 8 is not an action"):
        env.step([6, 8, 6, 6])
    with pytest.raises(ValueError, match=r"agent_id: 4 is not allowed; it must be <= 3"):
        env.get_obs_agent(4)
    with pytest.raises(ValueError, match=r"reward_scalarisation: 'max' is not allowed"):
        pe.EPyMARLEnv(reward_scalarisation="max")


def test_suite_plan_validate_arguments(tmp_path, small_suite):
    with pytest.raises(ValueError, match=r"count: 0 is not allowed; it must be >= 1"):
        pe.Suite(20, 1, 0)
    with pytest.raises(ValueError, match=r"world: `map.dims` is set by the `size` argument"):
        pe.Suite(20, 1, 2, world={"map": {"dims": {"nx": 9, "ny": 9, "nz": 9}}})
    with pytest.raises(ValueError, match=r"world\.map\.knd: unknown field `knd`"):
        pe.Suite(20, 1, 2, world={"map": {"knd": "urban"}})
    with pytest.raises(FileNotFoundError, match=r"nowhere\.json"):
        pe.load_suite(tmp_path / "nowhere.json")
    (tmp_path / "bad.json").write_text('{"format": "something-else"}')
    with pytest.raises(ValueError, match=r"JSON error|format"):
        pe.load_suite(tmp_path / "bad.json")
    with pytest.raises(TypeError, match=r"path: expected a str or os.PathLike, got int"):
        pe.load_suite(3)
    with pytest.raises(ValueError, match=r"algo: 'dijkstra' is not a planner; allowed: 'astar', 'pp', 'cbs'"):
        pe.plan(small_suite, "dijkstra")
    with pytest.raises(ValueError, match=r"options: independent A\* has no settings, got \['max_nodes'\]"):
        pe.plan(small_suite, "astar", max_nodes=5)
    with pytest.raises(ValueError, match=r"options: unknown field `max_node`, expected one of `max_nodes`"):
        pe.plan(small_suite, "cbs", max_node=5)
    with pytest.raises(ValueError, match=r"instance 9 is not in the suite \(6 instances\)"):
        pe.plan(small_suite, "cbs", instance=9)
    with pytest.raises(TypeError, match=r"suite: expected a pglqmix_env.Suite, got str"):
        pe.plan("suite.json", "cbs")
    with pytest.raises(FileNotFoundError):
        pe.validate(small_suite, tmp_path / "none.json")
    with pytest.raises(TypeError, match=r"trajectories: expected a Trajectories"):
        pe.validate(small_suite, 5)
    doc = pe.plan(small_suite, "astar").document
    with pytest.raises(ValueError, match=r"wrong file format: expected `pgl-qmix-trajectories`"):
        pe.validate(small_suite, {**doc, "format": "x"})
    with pytest.raises(ValueError, match=r"instances: 6 is not in the suite; allowed: 0..6"):
        pe.VecEnv.from_suite(small_suite, instances=[6])
    with pytest.raises(ValueError, match=r"config: `world` is the suite's own"):
        pe.VecEnv.from_suite(small_suite, config={"world": {}})
    json.dumps(doc)  # the documents are plain JSON
