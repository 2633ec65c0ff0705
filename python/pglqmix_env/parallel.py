"""The PettingZoo ``ParallelEnv`` (current API): all UAVs act at once, agents ``uav_0`` …
``uav_{N-1}``. One Rust environment (a batch of one, ``pgl_env::BatchEnv`` without
auto-reset) does the work; this class only builds the dicts PettingZoo expects.

The team reward of a step goes to every agent. The episode ends for all agents together (the
environment's terminal: all arrived, or a collision; truncation: the step or flight-distance
limit); a UAV that reached its target earlier stays in ``agents``, its action mask allowing
only "stay" (its action is ignored). Available actions are ``action_mask`` (int8, 1 =
available) both in the observation dict and in the infos, as PettingZoo and TorchRL read them.
"""

from __future__ import annotations

from typing import Any, Dict, Mapping, Optional

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv as _ParallelEnv

from ._core import BatchCore
from ._episode import OneEnv

ACTION_NAMES = ("+x", "-x", "+y", "-y", "+z", "-z", "stay")


def parallel_env(
    grid: int = 20,
    n_uavs: int = 4,
    seed: Optional[int] = None,
    config: Optional[Mapping[str, Any]] = None,
    render_mode: Optional[str] = "rgb_array",
) -> "ParallelEnv":
    """The environment on the ``grid``³ cube (20, 30 or 40) with ``n_uavs`` UAVs; ``config``
    overrides fields of the environment config (docs/ENV.md; e.g. ``{"max_steps": 100,
    "prior": {"enabled": False}}``). Episodes come from the training stream of ``seed``."""
    return ParallelEnv(grid=grid, n_uavs=n_uavs, seed=seed, config=config, render_mode=render_mode)


class ParallelEnv(_ParallelEnv):
    metadata = {"name": "pglqmix_v0", "render_modes": ["rgb_array"], "is_parallelizable": True}

    def __init__(
        self,
        grid: int = 20,
        n_uavs: int = 4,
        seed: Optional[int] = None,
        config: Optional[Mapping[str, Any]] = None,
        render_mode: Optional[str] = "rgb_array",
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: {render_mode!r} is not supported; allowed: None, 'rgb_array'")
        self.render_mode = render_mode
        self._env = OneEnv(grid, n_uavs, seed, config)
        n, od, sd = self._core.n_agents, self._core.obs_dim, self._core.state_dim
        self.possible_agents = [f"uav_{i}" for i in range(n)]
        self.agents: list = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        # One space object per agent, returned every time (PettingZoo requires the same object).
        self.observation_spaces = {
            a: spaces.Dict(
                {
                    "observation": spaces.Box(-np.inf, np.inf, (od,), np.float32),
                    "action_mask": spaces.Box(0, 1, (7,), np.int8),
                }
            )
            for a in self.possible_agents
        }
        self.action_spaces = {a: spaces.Discrete(7) for a in self.possible_agents}
        self.state_space = spaces.Box(-np.inf, np.inf, (sd,), np.float32)
        self.max_cycles = self._core.max_steps
        self._actions = np.full((1, n), 6, dtype=np.int64)

    @property
    def _core(self) -> BatchCore:
        return self._env.core

    def observation_space(self, agent: str) -> spaces.Space:
        return self.observation_spaces[self._agent(agent)]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[self._agent(agent)]

    def _agent(self, agent: Any) -> str:
        if agent not in self._index:
            raise ValueError(f"agent: {agent!r} is not an agent; allowed: {self.possible_agents}")
        return agent

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        """Starts a new episode (on a new instance of the training stream). ``seed`` restarts
        the stream from that seed; ``options`` is accepted and unused."""
        self._env.restart(seed)
        self.agents = list(self.possible_agents)
        obs, masks = self._observe()
        return obs, {a: {"action_mask": masks[i]} for i, a in enumerate(self.agents)}

    def _observe(self):
        core = self._env.core
        obs = core.obs[0].copy()
        masks = core.avail[0].copy()
        return {a: {"observation": obs[i], "action_mask": masks[i]} for i, a in enumerate(self.agents)}, masks

    def step(self, actions: Dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step: the episode has ended; call reset() first")
        if not isinstance(actions, Mapping):
            raise TypeError(f"actions: expected a dict agent -> action, got {type(actions).__name__}")
        for agent, a in actions.items():
            i = self._index.get(agent)
            if i is None:
                raise ValueError(f"actions: {agent!r} is not an agent; allowed: {self.possible_agents}")
            if isinstance(a, np.ndarray) and a.shape == ():
                a = a.item()
            if isinstance(a, (bool, np.bool_)) or not isinstance(a, (int, np.integer)):
                raise TypeError(f"actions[{agent!r}]: expected an int 0..=6, got {type(a).__name__} {a!r}")
            if not 0 <= a <= 6:
                raise ValueError(f"actions[{agent!r}]: {a} is not an action; allowed: 0..=6 {ACTION_NAMES}")
            self._actions[0, i] = a
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions: no action for {missing}; every agent in env.agents must act")
        core = self._env.core
        core.step(self._actions)
        obs, masks = self._observe()
        reward = float(core.reward[0])
        term = bool(core.terminated[0])
        trunc = bool(core.truncated[0])
        agents = self.agents
        rewards = dict.fromkeys(agents, reward)
        terminations = dict.fromkeys(agents, term)
        truncations = dict.fromkeys(agents, trunc)
        infos = {a: {"action_mask": masks[i]} for i, a in enumerate(agents)}
        if term or trunc:
            outcome = core.outcomes()[0]
            for a in agents:
                infos[a]["outcome"] = outcome
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """The global state ``[state_dim]`` float32 (a copy)."""
        return self._core.state[0].copy()

    def render(self) -> Optional[np.ndarray]:
        """An RGB image ``[H, W, 3]`` uint8: top view and side view (render.py)."""
        if self.render_mode is None:
            return None
        return self._env.rgb()

    def close(self) -> None:
        """Nothing to release."""

    def obs_layout(self) -> dict:
        """Offsets of the observation fields by name (docs/ENV.md, "Observation")."""
        return self._core.obs_layout()

