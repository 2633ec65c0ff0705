"""Argument checks shared by the classes of the package: a bad argument raises ``TypeError``
(wrong type) or ``ValueError`` (wrong value), naming the argument, the value and what is
allowed. The checks on configuration values are the Rust library's own (``EnvConfig::validate``);
only Python types are checked here."""

from __future__ import annotations

import json
import numbers
import secrets
from typing import Any, Mapping, Optional

import numpy as np


def as_int(name: str, value: Any, minimum: Optional[int] = None, maximum: Optional[int] = None) -> int:
    """``value`` as a Python int (NumPy integers included, bools refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name}: expected an int, got {type(value).__name__} {value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise ValueError(f"{name}: {v} is not allowed; it must be >= {minimum}")
    if maximum is not None and v > maximum:
        raise ValueError(f"{name}: {v} is not allowed; it must be <= {maximum}")
    return v


def as_seed(name: str, seed: Any) -> int:
    """A 64-bit seed; ``None`` draws a fresh one from the OS (as Gymnasium does)."""
    if seed is None:
        return secrets.randbits(63)
    return as_int(name, seed, 0, 2**64 - 1)


def as_json(name: str, value: Optional[Mapping[str, Any]]) -> str:
    """A dict of configuration fields as the JSON text the Rust side reads (``None``: {})."""
    if value is None:
        return "{}"
    if not isinstance(value, Mapping):
        raise TypeError(
            f"{name}: expected a dict of fields (e.g. {{'max_steps': 100}}), got {type(value).__name__}"
        )
    try:
        return json.dumps(value)
    except (TypeError, ValueError) as e:
        raise TypeError(f"{name}: not representable as JSON: {e}") from None
