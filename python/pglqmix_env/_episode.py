"""One training environment played episode by episode (a Rust batch of one without
auto-reset), shared by the PettingZoo and the EPyMARL classes: argument checks, seeding and
the rule that a freshly made environment already stands at the start of its first episode
(so ``make(seed=s)`` then ``reset()`` and ``reset(seed=s)`` start the same episode)."""

from __future__ import annotations

from typing import Any, Mapping, Optional

import numpy as np

from . import _args
from ._core import BatchCore
from .render import render_rgb


class OneEnv:
    def __init__(self, grid: int, n_uavs: int, seed: Optional[int], config: Optional[Mapping[str, Any]]) -> None:
        self._grid = _args.as_int("grid", grid)
        self._n_uavs = _args.as_int("n_uavs", n_uavs, 1)
        self._config = _args.as_json("config", config)
        self.reseed(seed)

    def reseed(self, seed: Optional[int]) -> None:
        """A new environment on the training stream of ``seed`` (None: a fresh seed)."""
        self.core = BatchCore.train(self._config, self._grid, self._n_uavs, 1, _args.as_seed("seed", seed), False)
        self._fresh = True

    def restart(self, seed: Optional[int] = None) -> None:
        """Starts the next episode (``seed``: restart the stream from it)."""
        if seed is not None:
            self.reseed(seed)
        elif not self._fresh:
            self.core.reset()
        self._fresh = False

    def rgb(self) -> np.ndarray:
        return render_rgb(self.core.blocked(0), self.core.positions()[0], self.core.targets()[0])
