"""``VecEnv``: B environments stepped in one call, for throughput. Observations, states,
masks, rewards and flags live in NumPy arrays allocated once; every step the Rust batch
(``pgl_env::BatchEnv``) copies its flat buffers into them, so a step creates no Python object.
The arrays returned by ``reset`` and ``step`` are those same arrays: copy what you keep."""

from __future__ import annotations

from typing import Any, Mapping, Optional, Sequence, Tuple

import numpy as np

from . import _args
from ._core import BatchCore
from .suites import Suite, Trajectories

Arrays = Tuple[np.ndarray, ...]


class VecEnv:
    """``num_envs`` environments of ``grid``³ with ``n_uavs`` UAVs each.

    Arrays (float32 unless noted; the same objects for the life of the env):
    ``obs [B, N, obs_dim]``, ``state [B, state_dim]``, ``avail [B, N, 7]`` int8 (1 = the
    action is available), ``reward [B]`` (team reward of the last step),
    ``reward_terms [B, 7]`` (``term_names`` order), ``terminated [B]`` / ``truncated [B]``
    bool, ``final_obs`` / ``final_state`` / ``final_avail`` (the last observation of the
    episodes that ended in the last step, valid where ``terminated | truncated``).

    With ``auto_reset`` (default), an environment whose episode ends is restarted in the same
    step on a new instance: ``obs`` then holds the new episode's first observation. Instances
    come from the training stream of ``seed``, disjoint from every evaluation suite.
    """

    def __init__(
        self,
        num_envs: int,
        grid: int = 20,
        n_uavs: int = 4,
        seed: Optional[int] = None,
        config: Optional[Mapping[str, Any]] = None,
        auto_reset: bool = True,
    ) -> None:
        b = _args.as_int("num_envs", num_envs, 1)
        core = BatchCore.train(
            _args.as_json("config", config),
            _args.as_int("grid", grid),
            _args.as_int("n_uavs", n_uavs, 1),
            b,
            _args.as_seed("seed", seed),
            bool(auto_reset),
        )
        self._bind(core)
        self.suite: Optional[Suite] = None

    @classmethod
    def from_suite(
        cls,
        suite: Suite,
        instances: Optional[Sequence[int]] = None,
        config: Optional[Mapping[str, Any]] = None,
    ) -> "VecEnv":
        """One environment per suite instance (all, or the suite indices ``instances``), no
        auto-reset: an ended episode stays done. Trajectories are recorded for
        :meth:`trajectories`, which :func:`pglqmix_env.validate` scores."""
        if not isinstance(suite, Suite):
            raise TypeError(f"suite: expected a pglqmix_env.Suite, got {type(suite).__name__}")
        which = None
        if instances is not None:
            which = [_args.as_int("instances[]", k, 0) for k in instances]
        me = cls.__new__(cls)
        me._bind(BatchCore.eval(_args.as_json("config", config), suite._core, which))
        me.suite = suite
        return me

    def _bind(self, core: BatchCore) -> None:
        self._core = core
        self.num_envs: int = core.n_envs
        self.n_agents: int = core.n_agents
        self.obs_dim: int = core.obs_dim
        self.state_dim: int = core.state_dim
        self.n_actions: int = 7
        self.episode_limit: int = core.max_steps
        self.term_names = BatchCore.term_names()
        self.obs: np.ndarray = core.obs
        self.state: np.ndarray = core.state
        self.avail: np.ndarray = core.avail
        self.reward: np.ndarray = core.reward
        self.reward_terms: np.ndarray = core.reward_terms
        self.terminated: np.ndarray = core.terminated
        self.truncated: np.ndarray = core.truncated
        self.final_obs: np.ndarray = core.final_obs
        self.final_state: np.ndarray = core.final_state
        self.final_avail: np.ndarray = core.final_avail

    def reset(self) -> Arrays:
        """Restarts every environment; returns ``(obs, state, avail)``."""
        self._core.reset()
        return self.obs, self.state, self.avail

    def step(self, actions: np.ndarray) -> Arrays:
        """Steps all environments with ``actions [B, N]`` (any integer dtype, values 0..=6 in
        the order +x, -x, +y, -y, +z, -z, stay). Returns ``(obs, state, avail, reward,
        terminated, truncated)``. A UAV at its target ignores its action; a move that
        ``avail`` forbids is executed (and collides)."""
        if type(actions) is not np.ndarray:
            actions = np.asarray(actions)
        self._core.step(actions)
        return self.obs, self.state, self.avail, self.reward, self.terminated, self.truncated

    def random_actions(self, rng: np.random.Generator) -> np.ndarray:
        """Uniformly random available actions ``[B, N]`` int64 (one draw per agent), sampled
        in Rust from one 64-bit seed drawn from ``rng``: the same ``rng`` state gives the
        same actions."""
        return self._core.random_actions(int(rng.integers(0, 2**63)))

    def obs_layout(self) -> dict:
        """Offsets of the observation fields by name (docs/ENV.md, "Observation")."""
        return self._core.obs_layout()

    def positions(self) -> np.ndarray:
        """``[B, N, 3]`` int32 current positions (x, y, z)."""
        return self._core.positions()

    def targets(self) -> np.ndarray:
        """``[B, N, 3]`` int32 targets."""
        return self._core.targets()

    def outcomes(self) -> list:
        """Per environment: "success", "collision", "timeout", or None while running."""
        return self._core.outcomes()

    def all_done(self) -> bool:
        """Whether every episode has ended (meaningful without auto-reset)."""
        return all(o is not None for o in self._core.outcomes())

    def drain_episodes(self) -> list:
        """Statistics (dicts) of the episodes that ended since the last call."""
        return self._core.drain_episodes()

    def trajectories(self, algo: str = "python") -> Trajectories:
        """Suite environments only: the recorded episodes as a trajectory file, with the
        environment's own claimed outcome and metrics (validated by :func:`validate`)."""
        if not isinstance(algo, str):
            raise TypeError(f"algo: expected a str, got {type(algo).__name__}")
        return Trajectories.from_json(self._core.trajectories_json(algo))

    def close(self) -> None:
        """Nothing to release (kept for the usual environment interface)."""
