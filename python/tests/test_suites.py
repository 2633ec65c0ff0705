"""Suites, planners and the validator against the CLI: the same seed gives the same suite as
`pglqmix suite export`, `plan` the same trajectories as `pglqmix plan`, and `validate` the same
report as `pglqmix validate --json`, including for episodes stepped from Python."""

from __future__ import annotations

import json

import numpy as np
import pytest

import pglqmix_env as pe


def test_suite_equals_the_cli_export(cli, tmp_path):
    path = tmp_path / "suite.json"
    cli("suite", "export", "--size", 20, "--seed", 7, "--count", 6, "--out", path)
    loaded = pe.load_suite(path)
    made = pe.Suite(20, 7, 6)
    assert loaded == made
    assert loaded.fingerprint == made.fingerprint
    assert made.to_dict() == json.loads(path.read_text())
    assert (made.size, made.seed, made.count, made.n_uavs) == (20, 7, 6, 4)
    assert pe.Suite(20, 8, 6) != made


def test_saved_suite_verifies_with_the_cli(cli, tmp_path):
    s = pe.Suite(20, 3, 3, world={"map": {"kind": "urban"}, "scenario": {"n_uavs": 3}})
    s.save(tmp_path / "s.json")
    out = cli("suite", "show", tmp_path / "s.json", "--verify").stdout
    assert s.fingerprint in out
    assert s.n_uavs == 3 and s.world["map"]["kind"] == "urban"


def _without_time(stats):
    return [{k: v for k, v in s.items() if k != "comp_time"} for s in stats]


@pytest.mark.parametrize("algo", ["astar", "pp", "cbs"])
def test_plan_equals_the_cli(cli, tmp_path, small_suite, algo):
    small_suite.save(tmp_path / "suite.json")
    cli("plan", "--algo", algo, "--suite", tmp_path / "suite.json", "--out", tmp_path / "t.json",
        "--stats", tmp_path / "st.json")
    ours = pe.plan(small_suite, algo)
    assert ours.document == json.loads((tmp_path / "t.json").read_text())
    assert _without_time(ours.stats) == _without_time(json.loads((tmp_path / "st.json").read_text()))
    one = pe.plan(small_suite, algo, instance=2)
    assert [e["instance"] for e in one.episodes] == [2]


def _validate_both(cli, tmp_path, suite, traj, *flags):
    suite.save(tmp_path / "suite.json")
    traj.save(tmp_path / "traj.json")
    p = cli("validate", "--suite", tmp_path / "suite.json", "--trajectories", tmp_path / "traj.json",
            "--json", *flags, check=False)
    return json.loads(p.stdout), p.returncode


def test_python_episodes_validate_like_the_cli(cli, tmp_path, small_suite):
    """A fixed action sequence stepped from Python: the environment's recorded outcome and
    metrics agree with the validator's replay under the rules, and the report equals the CLI's."""
    env = pe.VecEnv.from_suite(small_suite)
    rng = np.random.default_rng(42)
    while not env.all_done():
        env.step(env.random_actions(rng))
    traj = env.trajectories("python-random")
    report = pe.validate(small_suite, traj)
    cli_doc, rc = _validate_both(cli, tmp_path, small_suite, traj)
    assert report.document == cli_doc and rc == 0
    assert report.valid and report.algo == "python-random"
    assert report.summary["episodes"] == 6
    outcomes = env.outcomes()
    assert [e["outcome"] for e in traj.episodes] == outcomes


def test_cbs_is_valid_and_a_tampered_file_is_not(cli, tmp_path, small_suite):
    traj = pe.plan(small_suite, "cbs")
    report = pe.validate(small_suite, traj, require_success=True)
    assert report.valid and report.summary["success_rate"] == 1.0
    # Teleport UAV 0 of episode 0 two voxels: an illegal move the validator must name.
    doc = json.loads(traj.to_json())
    p = doc["episodes"][0]["paths"][0]
    p[1] = [p[1][0] + 2, p[1][1], p[1][2]] if len(p) > 1 else p[1]
    bad = pe.Trajectories(doc)
    report = pe.validate(small_suite, bad)
    cli_doc, rc = _validate_both(cli, tmp_path, small_suite, bad)
    assert not report.valid and rc == 1
    assert report.document == cli_doc
    sub = pe.validate(small_suite, traj, instances=[1, 3])
    sub_cli, _ = _validate_both(cli, tmp_path, small_suite, traj, "--instances", "1,3")
    assert sub.document == sub_cli and sub.coverage["counted"] == [1, 3]


def test_eval_env_on_a_subset_and_own_episodes(small_suite):
    env = pe.VecEnv.from_suite(small_suite, instances=[4, 1])
    while not env.all_done():
        env.step(np.full((2, env.n_agents), 6))
    traj = env.trajectories()
    assert [e["instance"] for e in traj.episodes] == [4, 1]
    report = pe.validate(small_suite, traj, instances=[1, 4])
    assert report.valid and report.summary["timeouts"] == 2
    # Episodes written by hand in the file format validate the same way.
    own = pe.Trajectories.from_episodes(small_suite, "mine", [
        {"instance": e["instance"], "paths": e["paths"], "outcome": e["outcome"]} for e in traj.episodes
    ])
    assert pe.validate(small_suite, own, instances=[1, 4]).summary == report.summary
    # Missing instances count as failures when the whole suite is scored.
    full = pe.validate(small_suite, own)
    assert not full.valid and full.coverage["missing"] == [0, 2, 3, 5]
