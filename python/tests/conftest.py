"""Shared fixtures: the `pglqmix` CLI (for the tests that compare with it) and small suites."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _find_cli():
    env = os.environ.get("PGLQMIX_BIN")
    if env:
        return env
    for cand in (ROOT / "target" / "release" / "pglqmix", ROOT / "target" / "debug" / "pglqmix"):
        if cand.exists():
            return str(cand)
    return shutil.which("pglqmix")


@pytest.fixture(scope="session")
def cli():
    """Runs the `pglqmix` binary (PGLQMIX_BIN, else target/release/pglqmix); returns the
    CompletedProcess. scripts/python_check.sh builds it; run alone, the tests that need it
    are skipped when it is absent."""
    exe = _find_cli()
    if exe is None:
        pytest.skip("pglqmix binary not found (cargo build --release, or set PGLQMIX_BIN)")

    def run(*args, check=True):
        p = subprocess.run([exe, *map(str, args)], capture_output=True, text=True)
        if check and p.returncode != 0:
            raise AssertionError(f"pglqmix {' '.join(map(str, args))} failed ({p.returncode}): {p.stderr}")
        return p

    return run


@pytest.fixture(scope="session")
def small_suite():
    import pglqmix_env as pe

    return pe.Suite(20, 7, 6)
