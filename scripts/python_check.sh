#!/usr/bin/env bash
# CI step for the Python package (python/, docs/PYTHON.md): creates a venv under
# target/py-venv, installs the pinned test stack (python/requirements-dev.txt), builds and
# installs the package exactly as the README says (pip install ./python, a maturin + pyo3
# build), then runs pytest on python/tests (PettingZoo's parallel_api_test included; the tests
# that compare with the CLI use target/release/pglqmix). Without python3, venv or pip, or
# when the package index cannot be reached, it prints "skipped: <why>" and exits 0.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
VENV="$ROOT/target/py-venv"
start=$(date +%s)

skip() { echo "skipped: $*"; exit 0; }

command -v python3 >/dev/null || skip "python3 not found"
python3 -c 'import sys; sys.exit(sys.version_info < (3, 9))' || skip "python3 is older than 3.9"
python3 -c 'import venv, ensurepip' 2>/dev/null || skip "python3 has no venv/ensurepip module (Debian: apt-get install python3-venv)"

echo "== python: venv $VENV"
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV" || skip "python3 -m venv failed"
PY="$VENV/bin/python"
export PATH="$VENV/bin:$PATH"  # maturin, for the pip build
"$PY" -m pip --version >/dev/null 2>&1 || skip "pip is not available in the venv"

# Reachability of the package index, probed with pip itself (its configured index).
probe=$(mktemp -d)
trap 'rm -rf "$probe"' EXIT
if ! "$PY" -m pip download -q --no-deps --dest "$probe" pytest==9.2.0 >/dev/null 2>&1; then
    skip "the Python package index is unreachable (pip download failed)"
fi

echo "== python: pip install -r python/requirements-dev.txt"
"$PY" -m pip install -q --disable-pip-version-check -r python/requirements-dev.txt

echo "== python: cargo fmt --check (python/)"
cargo fmt --manifest-path python/Cargo.toml -- --check

echo "== python: pip install ./python (maturin, release build)"
# The workspace's target dir: the same release profile, so pgl-env and pgl-planners builds can
# be reused; the CLI binary is what the tests compare with.
export CARGO_TARGET_DIR="$ROOT/target"
cargo build --release -q -p pglqmix
# --no-build-isolation: the maturin just installed builds it (no second download).
"$PY" -m pip install -q --disable-pip-version-check --no-build-isolation ./python

echo "== python: pytest python/tests"
PGLQMIX_BIN="$ROOT/target/release/pglqmix" "$PY" -m pytest -q -p no:cacheprovider python/tests
echo "python check took $(( $(date +%s) - start )) s"
