"""pglqmix_env: pgl-qmix's multi-UAV voxel environment, evaluation suites, classical planners
(A*, prioritised planning, CBS) and trajectory validator from Python, as a PettingZoo
``ParallelEnv`` (:func:`parallel_env`), a batched NumPy vector env (:class:`VecEnv`) and an
EPyMARL ``MultiAgentEnv`` (:class:`EPyMARLEnv`). Everything runs in the Rust crates
``pgl-env`` and ``pgl-planners``; docs/PYTHON.md documents the API."""

from ._core import GRIDS, N_ACTIONS
from .epymarl import EPyMARLEnv
from .parallel import ACTION_NAMES, ParallelEnv, parallel_env
from .suites import Suite, Trajectories, ValidationReport, load_suite, plan, validate
from .vec import VecEnv

__all__ = [
    "ACTION_NAMES",
    "EPyMARLEnv",
    "GRIDS",
    "N_ACTIONS",
    "ParallelEnv",
    "Suite",
    "Trajectories",
    "ValidationReport",
    "VecEnv",
    "load_suite",
    "parallel_env",
    "plan",
    "validate",
]
