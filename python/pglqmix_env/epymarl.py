"""An EPyMARL ``MultiAgentEnv`` (the interface of EPyMARL's ``src/envs/multiagentenv.py``:
``step -> (obs, reward, terminated, truncated, info)``, ``reset -> (obs, info)``, ``get_obs``,
``get_state``, ``get_avail_actions``, ``get_env_info``, ...). EPyMARL is not imported: the
class has the methods its runners call, so registering it (docs/PYTHON.md) is one line.
One Rust environment without auto-reset does the work, as for the PettingZoo env."""

from __future__ import annotations

from typing import Any, Dict, List, Mapping, Optional

import numpy as np

from . import _args
from ._core import BatchCore
from ._episode import OneEnv


class EPyMARLEnv:
    """``grid``³ (20, 30, 40) with ``n_uavs`` UAVs. EPyMARL passes ``env_args`` as keyword
    arguments: ``common_reward`` (True: one team reward; False: the team reward per agent, a
    list) and ``reward_scalarisation`` are accepted as EPyMARL sends them; ``seed`` seeds the
    training stream of instances; ``config`` overrides environment fields (docs/ENV.md)."""

    def __init__(
        self,
        grid: int = 20,
        n_uavs: int = 4,
        seed: Optional[int] = None,
        config: Optional[Mapping[str, Any]] = None,
        common_reward: bool = True,
        reward_scalarisation: str = "sum",
    ) -> None:
        if reward_scalarisation not in ("sum", "mean"):
            raise ValueError(
                f"reward_scalarisation: {reward_scalarisation!r} is not allowed; allowed: 'sum', 'mean'"
            )
        self.common_reward = bool(common_reward)
        self._env = OneEnv(grid, n_uavs, seed, config)
        self.n_agents: int = self._core.n_agents
        self.episode_limit: int = self._core.max_steps
        self._actions = np.full((1, self.n_agents), 6, dtype=np.int64)
        self._ended = False

    @property
    def _core(self) -> BatchCore:
        return self._env.core

    def step(self, actions):
        """``actions``: N integers (list, array or tensor). Returns ``(obs, reward,
        terminated, truncated, info)``; ``info`` holds the outcome once the episode ends."""
        if self._ended:
            raise RuntimeError("step: the episode has ended; call reset() first")
        a = np.asarray(actions)
        if a.shape != (self.n_agents,):
            raise ValueError(f"actions: shape {a.shape} is not allowed; expected ({self.n_agents},)")
        self._core.step(a.reshape(1, self.n_agents))
        r = float(self._core.reward[0])
        term, trunc = bool(self._core.terminated[0]), bool(self._core.truncated[0])
        info: Dict[str, Any] = {}
        if term or trunc:
            self._ended = True
            info["outcome"] = self._core.outcomes()[0]
            info["success"] = info["outcome"] == "success"
        reward = r if self.common_reward else [r] * self.n_agents
        return self.get_obs(), reward, term, trunc, info

    def get_obs(self) -> List[np.ndarray]:
        return list(self._core.obs[0].copy())

    def get_obs_agent(self, agent_id: int) -> np.ndarray:
        return self._core.obs[0, self._agent(agent_id)].copy()

    def get_obs_size(self) -> int:
        return self._core.obs_dim

    def get_state(self) -> np.ndarray:
        return self._core.state[0].copy()

    def get_state_size(self) -> int:
        return self._core.state_dim

    def get_avail_actions(self) -> List[List[int]]:
        return self._core.avail[0].tolist()

    def get_avail_agent_actions(self, agent_id: int) -> List[int]:
        return self._core.avail[0, self._agent(agent_id)].tolist()

    def get_total_actions(self) -> int:
        return 7

    def _agent(self, agent_id: Any) -> int:
        return _args.as_int("agent_id", agent_id, 0, self.n_agents - 1)

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        """A new episode (``seed``: restart the instance stream). Returns ``(obs, info)``."""
        self._env.restart(seed)
        self._ended = False
        return self.get_obs(), {}

    def render(self) -> np.ndarray:
        return self._env.rgb()

    def close(self) -> None:
        """Nothing to release."""

    def seed(self, seed: Optional[int] = None) -> None:
        """Restarts the instance stream from ``seed``; the next reset() starts its first episode."""
        self._env.reseed(seed)
        self._ended = False

    def save_replay(self) -> None:
        """No replays (use render() or the trajectory files of VecEnv.from_suite)."""

    def get_env_info(self) -> Dict[str, Any]:
        return {
            "state_shape": self.get_state_size(),
            "obs_shape": self.get_obs_size(),
            "n_actions": self.get_total_actions(),
            "n_agents": self.n_agents,
            "episode_limit": self.episode_limit,
        }

    def get_stats(self) -> Dict[str, Any]:
        return {}
