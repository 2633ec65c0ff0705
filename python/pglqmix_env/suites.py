"""Suites, planners and the validator from Python, exactly as the CLI runs them
(``pglqmix suite export``, ``plan``, ``validate --json``): the Rust side generates, decodes,
plans and validates; this module only wraps the documents (docs/FORMATS.md) in Python
objects. A Python learner's trajectories are thus scored by the same rules as ours."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

from . import _args
from ._core import DEFAULT_MAX_STEPS, SuiteCore

PathLike = Union[str, "os.PathLike[str]"]


class Suite:
    """An evaluation suite: ``count`` instances (map, starts, targets, A* reference paths)
    that are the same forever for the same ``(size, seed, count, world)``; ``Suite(20, 7,
    128)`` is ``pglqmix suite export --size 20 --seed 7 --count 128``. ``world`` overrides
    fields of the world config (``{"map": {"kind": "urban"}, "scenario": {"n_uavs": 8}}``,
    docs/ENV.md); the cube side is ``size``."""

    def __init__(
        self,
        size: int = 20,
        seed: int = 7,
        count: int = 128,
        world: Optional[Mapping[str, Any]] = None,
    ) -> None:
        self._core = SuiteCore.generate(
            _args.as_int("size", size, 1),
            _args.as_int("seed", seed, 0, 2**64 - 1),
            _args.as_int("count", count, 1),
            _args.as_json("world", world),
        )

    @classmethod
    def _wrap(cls, core: SuiteCore) -> "Suite":
        me = cls.__new__(cls)
        me._core = core
        return me

    @property
    def size(self) -> int:
        return self._core.size

    @property
    def seed(self) -> int:
        return self._core.seed

    @property
    def count(self) -> int:
        return self._core.count

    @property
    def n_uavs(self) -> int:
        return self._core.n_uavs

    @property
    def fingerprint(self) -> str:
        """16 hex digits pinning the exact instances (trajectory files refer to it)."""
        return self._core.fingerprint

    @property
    def world(self) -> Dict[str, Any]:
        return json.loads(self._core.world_json())

    def to_dict(self) -> Dict[str, Any]:
        """The suite document (format ``pgl-qmix-suite``)."""
        return json.loads(self._core.to_json())

    def save(self, path: PathLike) -> None:
        """Writes the suite file (atomically), as ``pglqmix suite export`` does."""
        self._core.write(os.fspath(path))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Suite) and self._core == other._core

    def __len__(self) -> int:
        return self.count

    def __repr__(self) -> str:
        return (
            f"Suite(size={self.size}, seed={self.seed}, count={self.count}, "
            f"n_uavs={self.n_uavs}, fingerprint={self.fingerprint!r})"
        )


def load_suite(path: PathLike) -> Suite:
    """Reads a suite file and checks it (format, version, invariants, fingerprint)."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path: expected a str or os.PathLike, got {type(path).__name__}")
    return Suite._wrap(SuiteCore.load(os.fspath(path)))


@dataclass
class Trajectories:
    """A trajectory file (format ``pgl-qmix-trajectories``): ``episodes`` is a list of
    ``{"instance", "paths", "outcome", "claimed"}`` dicts, each path a list of ``[x, y, z]``
    per step. ``stats`` holds the planner's per-instance statistics (``plan --stats``)."""

    document: Dict[str, Any]
    stats: Optional[List[Dict[str, Any]]] = None

    @property
    def algo(self) -> str:
        return self.document["algo"]

    @property
    def episodes(self) -> List[Dict[str, Any]]:
        return self.document["episodes"]

    @classmethod
    def from_json(cls, text: str) -> "Trajectories":
        return cls(json.loads(text))

    @classmethod
    def load(cls, path: PathLike) -> "Trajectories":
        with open(path, encoding="utf-8") as f:
            return cls(json.load(f))

    @classmethod
    def from_episodes(cls, suite: Suite, algo: str, episodes: Sequence[Mapping[str, Any]]) -> "Trajectories":
        """A file for ``suite`` from your own episodes (``instance``, ``paths``, ``outcome``
        and optionally ``claimed``; docs/FORMATS.md)."""
        if not isinstance(suite, Suite):
            raise TypeError(f"suite: expected a pglqmix_env.Suite, got {type(suite).__name__}")
        doc = {
            "format": "pgl-qmix-trajectories",
            "version": 1,
            "suite": {
                "size": suite.size,
                "seed": suite.seed,
                "count": suite.count,
                "fingerprint": suite.fingerprint,
            },
            "algo": algo,
            "episodes": [dict({"claimed": None}, **e) for e in episodes],
        }
        return cls(doc)

    def to_json(self) -> str:
        return json.dumps(self.document)

    def save(self, path: PathLike) -> None:
        """Writes the file (temporary file and rename, never half a file)."""
        path = os.fspath(path)
        tmp = f"{path}.tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(self.to_json())
        os.replace(tmp, path)


@dataclass
class ValidationReport:
    """What ``pglqmix validate --json`` prints, as a Python object: ``summary`` (success,
    collision and timeout rates, path lengths, ...; docs/REPORT.md), ``coverage`` (which
    instances were counted, which are missing), per-episode metrics in ``episodes`` and the
    ``violations`` found. ``valid`` is true when there are none. ``document`` is the whole
    JSON object."""

    algo: str
    coverage: Dict[str, Any]
    summary: Dict[str, Any]
    episodes: List[Dict[str, Any]]
    violations: List[Any]
    document: Dict[str, Any] = field(repr=False)

    @property
    def valid(self) -> bool:
        return not self.violations


_PLANNERS = ("astar", "pp", "cbs")


def plan(
    suite: Suite,
    algo: str = "cbs",
    max_steps: int = DEFAULT_MAX_STEPS,
    instance: Optional[int] = None,
    **options: Any,
) -> Trajectories:
    """Plans the suite (or one ``instance``) with ``"astar"`` (independent A*, collisions
    ignored), ``"pp"`` (prioritised planning) or ``"cbs"`` (optimal), as ``pglqmix plan``.
    ``options`` are the planner's settings (CBS: ``max_nodes``, ``time_limit_s``,
    ``prioritize_conflicts``, ``bypass``; PP: ``order``, ``restarts``, ``seed``,
    ``keep_best``; docs/PLANNERS.md)."""
    if not isinstance(suite, Suite):
        raise TypeError(f"suite: expected a pglqmix_env.Suite, got {type(suite).__name__}")
    if algo not in _PLANNERS:
        raise ValueError(f"algo: {algo!r} is not a planner; allowed: 'astar', 'pp', 'cbs'")
    if algo == "astar" and options:
        raise ValueError(f"options: independent A* has no settings, got {sorted(options)}")
    planner = _args.as_json("options", {"algo": algo, **options})
    k = None if instance is None else _args.as_int("instance", instance, 0)
    traj, stats = suite._core.plan(planner, _args.as_int("max_steps", max_steps, 1, 2**32 - 1), k)
    return Trajectories(json.loads(traj), json.loads(stats))


def validate(
    suite: Suite,
    trajectories: Union[Trajectories, Mapping[str, Any], PathLike],
    max_steps: int = DEFAULT_MAX_STEPS,
    require_success: bool = False,
    instances: Optional[Sequence[int]] = None,
    tolerance: float = 1e-4,
) -> ValidationReport:
    """Checks ``trajectories`` (a :class:`Trajectories`, a trajectory document, or a path to
    a trajectory file) against ``suite`` under the environment's rules and recomputes every
    metric: ``pglqmix validate --json``, same arguments (``--max-steps``,
    ``--require-success``, ``--instances``, ``--tolerance``)."""
    if not isinstance(suite, Suite):
        raise TypeError(f"suite: expected a pglqmix_env.Suite, got {type(suite).__name__}")
    if isinstance(trajectories, Trajectories):
        text = trajectories.to_json()
    elif isinstance(trajectories, Mapping):
        text = json.dumps(trajectories)
    elif isinstance(trajectories, (str, os.PathLike)):
        with open(trajectories, encoding="utf-8") as f:
            text = f.read()
    else:
        raise TypeError(
            "trajectories: expected a Trajectories, a trajectory document (dict) or a file path, "
            f"got {type(trajectories).__name__}"
        )
    if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or not tolerance >= 0:
        raise ValueError(f"tolerance: {tolerance!r} is not allowed; it must be a number >= 0")
    cfg = {
        "max_steps": _args.as_int("max_steps", max_steps, 1),
        "tolerance": float(tolerance),
        "require_success": bool(require_success),
        "instances": None if instances is None else [_args.as_int("instances[]", k, 0) for k in instances],
    }
    doc = json.loads(suite._core.validate(text, json.dumps(cfg)))
    return ValidationReport(
        algo=doc["algo"],
        coverage=doc["coverage"],
        summary=doc["summary"],
        episodes=doc["episodes"],
        violations=doc["violations"],
        document=doc,
    )
